"""Ride-comfort metrics: ISO 2631-1 weightings, EN 12299 N_MV, Sperling Wz, streaming filter."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from capsule_gym.comfort import (
    WEIGHTINGS,
    StreamingWeighting,
    Weighting,
    rms,
    weighted,
    weighted_rms,
    weighted_rms_psd,
    weighting_response,
    weighting_sos,
)
from capsule_gym.ride_indices import (
    SperlingDirection,
    en12299_nmv,
    iso2631_av,
    iso2631_comfort_label,
    sperling_weighting,
    sperling_wz,
)

# --- analog weightings: test vectors of the notes (= ISO 2631-1 Table 3) -------------------

WK_F = [0.5, 1, 2, 4, 5, 8, 10, 16, 31.5, 63]
WK_MAG = [0.418, 0.482, 0.531, 0.967, 1.039, 1.036, 0.988, 0.769, 0.405, 0.186]
WD_F = [1, 2, 4, 8, 16]
WD_MAG = [1.011, 0.890, 0.512, 0.253, 0.125]


@pytest.mark.parametrize(("kind", "f", "mag"), [("Wk", WK_F, WK_MAG), ("Wd", WD_F, WD_MAG)])
def test_analog_magnitude_matches_the_notes_test_vectors(
    kind: Weighting, f: list[float], mag: list[float]
) -> None:
    h = np.abs(weighting_response(kind, np.array(f)))
    # the vectors are rounded to 3 decimals: allow the rounding (5e-4), well inside 0.003
    np.testing.assert_allclose(h, mag, rtol=0.0, atol=5.0001e-4)


def test_analog_response_shape_and_limits() -> None:
    f = np.array([[0.0, 1.0], [2.0, 1e5]])
    for kind in WEIGHTINGS:
        h = weighting_response(kind, f)
        assert h.shape == f.shape and h.dtype == np.complex128
        assert h[0, 0] == 0.0  # high-pass: no DC
        assert abs(h[1, 1]) < 1e-3  # low-pass beyond the band limit


# --- Sperling weighting: second, independent check -------------------------------------------


def _sperling_classical_b(f: np.ndarray, direction: SperlingDirection) -> np.ndarray:
    """B equivalent to Sperling's classical Wz = 0.896 (b^3 F(f) / f)^(1/10).

    F(f) is the piecewise frequency-correction factor (vertical 0.325 f^2 / 400 f^-2 / 1 with
    breaks at 5.9 and 20 Hz; lateral 0.8 f^2 / 650 f^-2 / 1 with breaks at 5.4 and 26 Hz),
    the form used by an independent ride-index script. For one sinusoid of amplitude b
    (cm/s^2), (B b)^0.3 = 0.896 (b^3 F / f)^0.1 gives B = 0.896^(10/3) (F / f)^(1/3).
    """
    if direction == "vertical":
        fc = np.where(f < 5.9, 0.325 * f**2, np.where(f < 20.0, 400.0 / f**2, 1.0))
    else:
        fc = np.where(f < 5.4, 0.8 * f**2, np.where(f < 26.0, 650.0 / f**2, 1.0))
    return np.asarray(0.896 ** (10.0 / 3.0) * (fc / f) ** (1.0 / 3.0))


def test_sperling_weighting_hand_values_and_asymptotes() -> None:
    # by hand from the formula: f = 1: sqrt(1.9735 / (0.723^2 + 1.5262^2)) * 0.588 = 0.4891;
    # f = 10: sqrt(816.1 / (26.7^2 + 21.17^2)) * 0.588 = 0.4930
    np.testing.assert_allclose(
        sperling_weighting([1.0, 10.0], "vertical"), [0.4891, 0.4930], atol=2e-4
    )
    # low f: 0.588 sqrt(1.911) f; high f: 0.588 * 0.25 / 0.0368 / f
    assert sperling_weighting(1e-3, "vertical") == pytest.approx(
        0.588 * math.sqrt(1.911) * 1e-3, rel=1e-4
    )
    assert sperling_weighting(1e4, "vertical") == pytest.approx(
        0.588 * 0.25 / 0.0368 / 1e4, rel=1e-4
    )
    f = np.linspace(0.1, 40.0, 397)
    np.testing.assert_allclose(
        sperling_weighting(f, "lateral"), 1.25 * sperling_weighting(f, "vertical"), rtol=1e-15
    )


def test_sperling_weighting_agrees_with_the_classical_correction_factor() -> None:
    f = np.linspace(0.01, 40.0, 40_000)
    b = sperling_weighting(f, "vertical")
    bc = _sperling_classical_b(f, "vertical")
    assert 5.0 < f[np.argmax(b)] < 6.0  # smooth B_z peaks at 5.17 Hz
    assert 5.0 < f[np.argmax(bc)] < 6.0  # piecewise form at its 5.9 Hz break
    assert np.max(b) == pytest.approx(np.max(bc), rel=0.08)
    # measured: vertical 8.0 % (at the 5.9 Hz break of F) up to 12 Hz, 13.3 % at 16 Hz;
    # lateral 10.1 % (at the 5.4 Hz break) up to 16 Hz. In Wz (power 0.3): 4.2 % and 3.2 %.
    cases: tuple[tuple[SperlingDirection, float, float], ...] = (
        ("vertical", 12.0, 0.09),
        ("lateral", 16.0, 0.11),
    )
    for direction, f_hi, tol_b in cases:
        band = (f >= 1.0) & (f <= f_hi)
        ratio = sperling_weighting(f[band], direction) / _sperling_classical_b(f[band], direction)
        assert np.max(np.abs(ratio - 1.0)) < tol_b, (direction, np.max(np.abs(ratio - 1.0)))
    band = (f >= 1.0) & (f <= 16.0)
    directions: tuple[SperlingDirection, ...] = ("vertical", "lateral")
    for direction in directions:
        ratio = sperling_weighting(f[band], direction) / _sperling_classical_b(f[band], direction)
        assert np.max(np.abs(ratio**0.3 - 1.0)) < 0.05


def test_sperling_wz_of_a_sinusoid() -> None:
    fs, t_s = 200.0, 20.0
    t = np.arange(round(fs * t_s)) / fs
    for f0 in (1.0, 3.0, 5.5, 10.0, 15.0):
        a = 0.3 * np.sin(2 * np.pi * f0 * t + 0.4)
        b = float(sperling_weighting(f0, "vertical"))
        # integer number of periods: Parseval gives exactly the B-weighted RMS
        assert sperling_wz(a, fs, "vertical") == pytest.approx(
            4.42 * (b * 0.3 / math.sqrt(2.0)) ** 0.3, rel=1e-9
        )
        # classical single-frequency form, A in m/s^2: Wz = 3.57 (A^3 F / f)^0.1
        fc = 0.325 * f0**2 if f0 < 5.9 else 400.0 / f0**2
        assert sperling_wz(a, fs, "vertical") == pytest.approx(
            3.57 * (0.3**3 * fc / f0) ** 0.1, rel=0.05
        )


# --- digital filter against the analog weighting -------------------------------------------


def _digital_error(kind: Weighting, fs: float, f_lo: float, f_hi: float) -> float:
    f = np.linspace(f_lo, f_hi, 2000)
    _, h = signal.sosfreqz(weighting_sos(kind, fs), worN=f, fs=fs)
    return float(np.max(np.abs(np.abs(h) / np.abs(weighting_response(kind, f)) - 1.0)))


@pytest.mark.parametrize("kind", WEIGHTINGS)
def test_digital_filter_matches_analog_at_1000_hz(kind: Weighting) -> None:
    assert weighting_sos(kind, 1000.0).shape[0] == (4 if kind in ("Wk", "Wb") else 3)
    err = _digital_error(kind, 1000.0, 0.5, 80.0)
    assert err < 0.02, err


# At 100 Hz the 100 Hz low-pass is dropped. The bilinear transform compresses frequencies as
# tan(pi f / fs): where |W| ~ 1/f the digital gain is (pi f/fs)/tan(pi f/fs) of the analog one
# (0.865 at 20 Hz), whatever the prewarp, so 3 % holds only up to these (measured) limits.
FS100_BAND_3PCT = {"Wk": 15.0, "Wd": 9.0, "Wc": 12.0, "Wb": 18.0}
FS100_ERR_AT_20HZ = {"Wk": 0.09, "Wd": 0.14, "Wc": 0.12, "Wb": 0.04}


@pytest.mark.parametrize("kind", WEIGHTINGS)
def test_digital_filter_at_100_hz(kind: Weighting) -> None:
    assert weighting_sos(kind, 100.0).shape[0] == (3 if kind in ("Wk", "Wb") else 2)
    err = _digital_error(kind, 100.0, 0.5, FS100_BAND_3PCT[kind])
    assert err < 0.03, err
    assert _digital_error(kind, 100.0, 0.5, 20.0) < FS100_ERR_AT_20HZ[kind]


def test_lowpass_dropped_below_250_hz() -> None:
    assert weighting_sos("Wd", 249.0).shape[0] == 2
    assert weighting_sos("Wd", 250.0).shape[0] == 3


# --- time domain against frequency domain ---------------------------------------------------


def _g(f: np.ndarray) -> np.ndarray:
    """A smooth one-sided acceleration PSD, (m/s^2)^2/Hz, vanishing outside 0.3-60 Hz."""
    taper = np.clip(np.sin(np.pi * (f - 0.3) / (60.0 - 0.3)), 0.0, None)
    return np.asarray(0.02 * taper**2 / (1.0 + (f / 8.0) ** 2) * ((f > 0.3) & (f < 60.0)))


@pytest.mark.parametrize("kind", ["Wk", "Wd"])
def test_time_and_frequency_routes_agree(kind: Weighting) -> None:
    fs, period_s = 1000.0, 100.0
    df = 1.0 / period_s
    fk = np.arange(1, round(60.0 / df)) * df  # lines on the record's FFT grid
    amp = np.sqrt(2.0 * _g(fk) * df)  # one-sided PSD G -> amplitude sqrt(2 G df)
    phase = np.random.default_rng(7).uniform(0.0, 2.0 * np.pi, fk.size)
    n = round(fs * period_s)
    # irfft synthesis of sum_k amp_k cos(2 pi f_k t + phi_k) over one period
    spec = np.zeros(n // 2 + 1, dtype=np.complex128)
    spec[1 : fk.size + 1] = 0.5 * n * amp * np.exp(1j * phase)
    one = np.fft.irfft(spec, n)
    a = np.tile(one, 2)  # periodic: the second period is in steady state
    aw = weighted(a, fs, kind)[n:]
    a_time = float(rms(aw))
    f = np.linspace(0.0, 80.0, 400_001)
    a_freq = weighted_rms_psd(f, _g(f), kind)
    assert rms(one) == pytest.approx(math.sqrt(float(np.sum(_g(fk) * df))), rel=1e-12)
    assert a_time == pytest.approx(a_freq, rel=0.03)


@pytest.mark.parametrize("kind", WEIGHTINGS)
@pytest.mark.parametrize("f0", [1.0, 4.0, 8.0, 16.0, 31.5])
def test_sinusoid_weighted_rms(kind: Weighting, f0: float) -> None:
    fs = 1000.0
    t = np.arange(round(40.0 * fs)) / fs
    amp = 0.7
    aw = weighted(amp * np.sin(2 * np.pi * f0 * t), fs, kind)
    steady = aw[round(20.0 * fs) :]  # discard the transient; 20 s = integer periods
    expected = abs(weighting_response(kind, f0)) * amp / math.sqrt(2.0)
    assert float(rms(steady)) == pytest.approx(float(expected), rel=0.01)


def test_weighted_along_axis() -> None:
    rng = np.random.default_rng(1)
    x = rng.standard_normal((3, 500))
    np.testing.assert_array_equal(weighted(x.T, 200.0, "Wk", axis=0).T, weighted(x, 200.0, "Wk"))
    np.testing.assert_allclose(
        weighted_rms(x, 200.0, "Wk"), [float(weighted_rms(r, 200.0, "Wk")) for r in x], rtol=1e-14
    )


# --- combined value and labels ----------------------------------------------------------------


def test_iso2631_av_and_label() -> None:
    assert iso2631_av(0.3, 0.4, 1.2) == pytest.approx(1.3)
    assert iso2631_av(0.3, 0.4, 0.0, k=(1.4, 1.4, 1.0)) == pytest.approx(0.7)
    cases = {
        0.0: "not uncomfortable",
        0.3: "not uncomfortable",
        0.315: "a little uncomfortable",
        0.6: "a little uncomfortable",  # also in 0.5-1 "fairly": first upper edge wins
        0.7: "fairly uncomfortable",
        1.2: "uncomfortable",
        2.2: "very uncomfortable",
        2.5: "extremely uncomfortable",
        10.0: "extremely uncomfortable",
    }
    for v, label in cases.items():
        assert iso2631_comfort_label(v) == label
    for bad in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="a_v"):
            iso2631_comfort_label(bad)


# --- EN 12299 and Sperling: scaling and bad input --------------------------------------------


def _floor_record(fs: float, t_s: float, seed: int = 3) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    sos = signal.butter(2, [0.5, 20.0], btype="bandpass", fs=fs, output="sos")
    n = round(fs * t_s)
    return tuple(signal.sosfilt(sos, rng.standard_normal(n)) * s for s in (0.05, 0.1, 0.2))


def test_en12299_nmv_of_a_vertical_sinusoid() -> None:
    fs = 200.0
    t = np.arange(round(fs * 300.0)) / fs
    az = 0.5 * np.sin(2 * np.pi * 4.0 * t)
    zero = np.zeros_like(t)
    expected = 6.0 * abs(weighting_response("Wb", 4.0)) * 0.5 / math.sqrt(2.0)
    assert en12299_nmv(zero, zero, az, fs) == pytest.approx(float(expected), rel=0.01)


def test_en12299_nmv_scales_linearly() -> None:
    fs = 100.0
    ax, ay, az = _floor_record(fs, 60.0)
    n1 = en12299_nmv(ax, ay, az, fs)
    assert n1 > 0.0
    assert en12299_nmv(2 * ax, 2 * ay, 2 * az, fs) == pytest.approx(2 * n1, rel=1e-12)
    assert en12299_nmv(ax, ay, az, fs, window_s=6.0) != n1


def test_sperling_and_weighted_rms_scaling() -> None:
    fs = 100.0
    _, ay, az = _floor_record(fs, 30.0)
    pairs: tuple[tuple[SperlingDirection, np.ndarray], ...] = (("vertical", az), ("lateral", ay))
    for direction, sig in pairs:
        w1 = sperling_wz(sig, fs, direction)
        assert sperling_wz(2 * sig, fs, direction) == pytest.approx(2**0.3 * w1, rel=1e-12)
    assert sperling_wz(az, fs, "lateral") == pytest.approx(
        1.25**0.3 * sperling_wz(az, fs, "vertical"), rel=1e-12
    )
    a1 = float(weighted_rms(az, fs, "Wk"))
    assert float(weighted_rms(2 * az, fs, "Wk")) == pytest.approx(2 * a1, rel=1e-12)


def test_bad_input_names_the_argument() -> None:
    fs = 100.0
    short = np.zeros(round(4.9 * fs))  # 4.9 s < one 5 s window
    with pytest.raises(ValueError, match="duration"):
        en12299_nmv(short, short, short, fs)
    ok = np.zeros(round(5.0 * fs))
    assert en12299_nmv(ok, ok, ok, fs) == 0.0
    with pytest.raises(ValueError, match="window_s"):
        en12299_nmv(ok, ok, ok, fs, window_s=0.0)
    with pytest.raises(ValueError, match="same length"):
        en12299_nmv(ok, ok, ok[:-1], fs)
    for bad_fs in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="fs_hz"):
            en12299_nmv(ok, ok, ok, bad_fs)
        with pytest.raises(ValueError, match="fs_hz"):
            sperling_wz(ok, bad_fs, "vertical")
        with pytest.raises(ValueError, match="fs_hz"):
            weighting_sos("Wk", bad_fs)
        with pytest.raises(ValueError, match="fs_hz"):
            StreamingWeighting("Wk", bad_fs, 2)
    with pytest.raises(ValueError, match="kind.*'Wk', 'Wd', 'Wc', 'Wb'"):
        weighting_sos("Wz", 100.0)  # type: ignore[arg-type]
    for call in (
        lambda: weighting_response("wk", 1.0),  # type: ignore[arg-type]
        lambda: weighted(ok, fs, "W"),  # type: ignore[arg-type]
        lambda: weighted_rms_psd([0.0, 1.0], [1.0, 1.0], "Wx"),  # type: ignore[arg-type]
        lambda: StreamingWeighting("X", fs, 2),  # type: ignore[arg-type]
    ):
        with pytest.raises(ValueError, match="kind"):
            call()
    with pytest.raises(ValueError, match="direction"):
        sperling_wz(ok, fs, "up")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="direction"):
        sperling_weighting(1.0, "longitudinal")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="a must be a 1-D"):
        sperling_wz(np.zeros((2, 10)), fs, "vertical")
    with pytest.raises(ValueError, match="psd"):
        weighted_rms_psd([0.0, 1.0], [1.0, -1.0], "Wk")
    with pytest.raises(ValueError, match="f_hz"):
        weighted_rms_psd([1.0, 0.0], [1.0, 1.0], "Wk")
    with pytest.raises(ValueError, match="n must"):
        StreamingWeighting("Wk", fs, 0)


# --- streaming filter -----------------------------------------------------------------------


@pytest.mark.parametrize("kind", WEIGHTINGS)
@pytest.mark.parametrize("fs", [100.0, 1000.0])
def test_streaming_equals_batch(kind: Weighting, fs: float) -> None:
    n, steps = 3, 600
    x = np.random.default_rng(5).standard_normal((n, steps))
    sw = StreamingWeighting(kind, fs, n)
    y = np.stack([sw(x[:, i]) for i in range(steps)], axis=1)
    np.testing.assert_allclose(y, weighted(x, fs, kind), rtol=1e-12, atol=1e-12)


def test_streaming_reset_per_channel() -> None:
    fs, n, steps, cut = 100.0, 4, 400, 150
    x = np.random.default_rng(6).standard_normal((n, steps))
    sw = StreamingWeighting("Wd", fs, n)
    y = np.empty_like(x)
    for i in range(steps):
        if i == cut:
            sw.reset([1, 3])
        y[:, i] = sw(x[:, i])
    full = weighted(x, fs, "Wd")
    np.testing.assert_allclose(y[[0, 2]], full[[0, 2]], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(y[[1, 3], :cut], full[[1, 3], :cut], rtol=1e-12, atol=1e-12)
    restarted = weighted(x[[1, 3], cut:], fs, "Wd")
    np.testing.assert_allclose(y[[1, 3], cut:], restarted, rtol=1e-12, atol=1e-12)
    sw.reset(2)
    assert np.all(sw.zi[:, 2, :] == 0.0) and np.any(sw.zi[:, 0, :] != 0.0)
    sw.reset()
    assert np.all(sw.zi == 0.0)
    with pytest.raises(ValueError, match="shape"):
        sw(np.zeros(n + 1))
