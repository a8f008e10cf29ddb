"""Frequency weightings Wb, Wc, Wd, Wk against the standards' printed test vectors.

The reference is the standard's table, not the code's parameter table: ISO 8041-1:2017
Annex B prints the design-goal weighting factor (4 significant figures) and phase of every
weighting at the true one-third-octave band centres f = 10^(n/10) Hz, n = -10 ... 26
(0.1 Hz ... 398 Hz): Table B.1 (Wb, the weighting of ISO 2631-4:2001 and EN 12299),
Table B.2 (Wc), Table B.3 (Wd) and Table B.8 (Wk). For Wk and Wd these are the values of
ISO 2631-1:1997 Table 3 (x 1000, 3 significant figures there), for Wc of its Table 4.

A wrong corner frequency, quality factor or gain (e.g. Wb f4 16 -> 12 Hz, Q4 0.55 -> 0.65,
gain 1.024 -> 1.0; Wc f3 = f4 8 -> 7 Hz) moves the factors by far more than the printed
rounding, at the analog response and at the digital filter the metrics use.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from capsule_gym.comfort import Weighting, weighted, weighting_response, weighting_sos

N_BANDS = tuple(range(-10, 27))

# ISO 8041-1:2017 Annex B, "Factor" column, band numbers n = -10 ... 26 in order.
FACTORS: dict[str, tuple[float, ...]] = {
    # Table B.1 (Wb)
    "Wb": (0.02494, 0.03941, 0.06198, 0.09645, 0.1464, 0.2113, 0.28, 0.3347, 0.3666,
           0.3808, 0.3853, 0.3864, 0.3916, 0.4168, 0.496, 0.6653, 0.885, 1.026, 1.054,
           1.026, 0.9745, 0.9042, 0.8144, 0.7088, 0.5973, 0.4906, 0.395, 0.3118, 0.2389,
           0.1734, 0.1154, 0.06929, 0.03818, 0.01999, 0.0102, 0.005154, 0.002591),
    # Table B.2 (Wc)
    "Wc": (0.06238, 0.09858, 0.1551, 0.2415, 0.3669, 0.5302, 0.7042, 0.8442, 0.9292,
           0.9716, 0.991, 1.0, 1.006, 1.012, 1.017, 1.023, 1.024, 1.013, 0.9739, 0.8941,
           0.7762, 0.6425, 0.5166, 0.4098, 0.3236, 0.2549, 0.2002, 0.1557, 0.1182,
           0.08538, 0.05665, 0.03394, 0.01868, 0.009772, 0.004987, 0.002518, 0.001266),
    # Table B.3 (Wd)
    "Wd": (0.06242, 0.09867, 0.1553, 0.242, 0.3682, 0.533, 0.7097, 0.854, 0.9443, 0.9914,
           1.011, 1.007, 0.9707, 0.8913, 0.7733, 0.6398, 0.5143, 0.4081, 0.3226, 0.255,
           0.2017, 0.1597, 0.1266, 0.1004, 0.07958, 0.06299, 0.04965, 0.03872, 0.02946,
           0.0213, 0.01414, 0.008478, 0.004668, 0.002442, 0.001246, 0.0006293, 0.0003164),
    # Table B.8 (Wk)
    "Wk": (0.03121, 0.04931, 0.07756, 0.1207, 0.1832, 0.2644, 0.3504, 0.4188, 0.4588,
           0.4767, 0.4825, 0.4846, 0.4935, 0.5308, 0.6335, 0.8071, 0.9648, 1.039, 1.054,
           1.037, 0.9884, 0.8989, 0.7743, 0.6373, 0.5103, 0.4031, 0.316, 0.2451, 0.1857,
           0.1339, 0.08873, 0.05311, 0.02922, 0.01528, 0.007795, 0.003935, 0.001978),
}

# ISO 8041-1:2017 Annex B, "Phase" column (degrees, one continuous branch), same bands.
PHASES_DEG: dict[str, tuple[float, ...]] = {
    "Wb": (160.0, 154.5, 147.4, 138.1, 126.0, 110.7, 93.14, 75.73, 60.94, 49.84, 42.42,
           38.51, 38.27, 41.76, 46.57, 45.79, 34.64, 17.75, 1.77, -11.94, -24.56, -37.1,
           -49.93, -62.89, -75.75, -88.55, -101.7, -116.0, -132.2, -150.9, -171.3, -191.3,
           -208.5, -222.2, -232.8, -240.8, -247.1),
    "Wc": (158.8, 153.1, 145.6, 135.8, 123.0, 107.0, 88.38, 69.65, 53.11, 39.64, 28.88,
           20.11, 12.66, 5.957, -0.5318, -7.327, -15.0, -24.1, -34.91, -47.06, -59.37,
           -70.7, -80.61, -89.43, -97.78, -106.4, -115.9, -127.3, -141.2, -158.0, -177.0,
           -195.8, -212.1, -225.1, -235.0, -242.6, -248.5),
    "Wd": (157.6, 151.5, 143.6, 133.2, 119.8, 102.8, 83.11, 62.84, 44.21, 27.86, 13.09,
           -1.131, -15.55, -30.06, -43.71, -55.44, -64.89, -72.34, -78.34, -83.39, -87.9,
           -92.2, -96.59, -101.3, -106.8, -113.3, -121.3, -131.4, -144.4, -160.6, -179.0,
           -197.4, -213.4, -226.1, -235.8, -243.3, -249.0),
    "Wk": (159.8, 154.3, 147.1, 137.7, 125.4, 109.9, 92.2, 74.54, 59.44, 47.96, 40.06,
           35.55, 34.48, 36.45, 37.98, 32.73, 20.35, 6.309, -6.841, -19.73, -33.3, -47.62,
           -61.84, -75.03, -87.02, -98.35, -109.9, -122.7, -137.6, -155.2, -174.8, -194.1,
           -210.7, -224.0, -234.2, -241.9, -247.9),
}

KINDS: tuple[Weighting, ...] = ("Wb", "Wc", "Wd", "Wk")


def _bands() -> np.ndarray:
    return 10.0 ** (np.array(N_BANDS) / 10.0)


@pytest.mark.parametrize("kind", KINDS)
def test_magnitude_equals_iso8041_annex_b(kind: Weighting) -> None:
    h = np.abs(weighting_response(kind, _bands()))
    ref = np.array(FACTORS[kind])
    # 4 significant figures: half a unit of the last printed digit is < 5e-4 relative
    np.testing.assert_allclose(h, ref, rtol=6e-4, atol=0.0)


@pytest.mark.parametrize("kind", KINDS)
def test_phase_equals_iso8041_annex_b(kind: Weighting) -> None:
    ph = np.angle(weighting_response(kind, _bands()))
    ref = np.radians(PHASES_DEG[kind])
    # compare on the circle (the tables print one continuous branch)
    err_deg = np.degrees(np.abs(np.angle(np.exp(1j * (ph - ref)))))
    assert err_deg.max() < 0.06, err_deg


@pytest.mark.parametrize("kind", KINDS)
def test_digital_filter_of_a_sinusoid_equals_the_table(kind: Weighting) -> None:
    """The digital weighting (what the metrics use) at fs = 2000 Hz, on steady sinusoids
    at the band centres 0.5 ... 31.5 Hz: weighted RMS / input RMS = the table's factor."""
    fs = 2000.0
    idx = [N_BANDS.index(n) for n in range(-3, 16)]  # 0.5 Hz ... 31.6 Hz
    for i in idx:
        f = 10.0 ** (N_BANDS[i] / 10.0)
        periods = max(20, int(np.ceil(20 * f)))  # at least 20 s of steady state
        t = np.arange(int(round((periods / f + 12.0) * fs))) / fs
        x = np.sin(2 * np.pi * f * t)
        y = signal.sosfilt(weighting_sos(kind, fs), x)
        n_ss = int(round(periods / f * fs))  # a whole number of periods after 12 s
        gain = float(np.sqrt(np.mean(y[-n_ss:] ** 2)) / np.sqrt(0.5))
        # the bilinear transform at fs = 2000 Hz is within 0.3 % of analog below 32 Hz
        assert gain == pytest.approx(FACTORS[kind][i], rel=5e-3), (kind, f)


def test_weighted_uses_the_standard_factor() -> None:
    """comfort.weighted (the metrics' route) on a 3.98 Hz sinusoid of 1 m/s^2 amplitude at
    fs = 1000 Hz: steady-state RMS = factor / sqrt(2)."""
    fs = 1000.0
    t = np.arange(int(60 * fs)) / fs
    x = np.sin(2 * np.pi * 10 ** 0.6 * t)  # band n = 6 (3.98 Hz)
    i = N_BANDS.index(6)
    for kind in KINDS:
        y = weighted(x, fs, kind)[int(20 * fs):]
        assert float(np.sqrt(np.mean(y * y))) == pytest.approx(
            FACTORS[kind][i] / np.sqrt(2), rel=5e-3), kind
