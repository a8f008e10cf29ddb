"""Ride indices from weighted accelerations: ISO 2631-1 a_v, EN 12299 mean comfort, Sperling Wz.

Definitions come from the standards themselves: ISO 2631-1:1997 (the a_v total value and
the Annex C reactions), EN 12299:2009 (the standard-method mean comfort N_MV) and
Sperling's ride index Wz. Each formula below is commented with the standard it comes from.
The frequency weightings they use are those of :mod:`capsule_gym.comfort`.

* :func:`iso2631_av`, :func:`iso2631_comfort_label` -- combined value a_v and the
  ISO 2631-1 Annex C reactions text.
* :func:`en12299_nmv` -- EN 12299 mean comfort N_MV (standard method).
* :func:`sperling_weighting`, :func:`sperling_wz` -- Sperling ride index.

Verification status
-------------------
The notes mark the EN 12299 comfort scale and the Sperling scale "(unverified)". The
Sperling weighting B_z itself is checked (``tests/physics/test_comfort.py``) against an
independent form, Sperling's classical frequency-correction factor

    Wz_i = 3.57 * (A_i^3 F(f_i) / f_i)^(1/10)     (A_i amplitude in m/s^2)
    F(f) = 0.325 f^2 (0.5-5.9 Hz), 400 / f^2 (5.9-20 Hz), 1 (> 20 Hz)  (vertical)

(as used in an independent open-source ride-index script). For one sinusoid the two forms
agree when B(f) = 0.896^(10/3) * (F(f) / f)^(1/3) (derivation in
:func:`sperling_weighting`); between 1 and 16 Hz the smooth B_z stays within 14 % of this
piecewise curve (8 % up to 12 Hz, the largest gap there being at the 5.9 Hz break of F;
B_y within 11 % of the lateral F), i.e. within 5 % in Wz, and both peak near 5-6 Hz
(5.2 Hz and 5.9 Hz). The constant 4.42 of Wz = 4.42 a_w^0.3 is (100 sqrt 2)^0.3:
Sperling's Wz = (A B)^0.3 with the amplitude A in cm/s^2 rewritten for an RMS in m/s^2.
The scales in :func:`iso2631_comfort_label` (Annex C) and the EN 12299 / Sperling scales in
the notes are quoted, not independently verified.
"""

from __future__ import annotations

import math
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt
from scipy import fft as sp_fft

from .comfort import FloatArray, Weighting, check_fs, rms, weighted

SperlingDirection = Literal["vertical", "lateral"]
SPERLING_DIRECTIONS: tuple[SperlingDirection, ...] = get_args(SperlingDirection)

# ISO 2631-1:1997 Annex C, "comfort reactions to vibration environments" (public
# transport): (upper edge of the band in m/s^2, reaction). The published bands overlap
# (0.315-0.63, 0.5-1, 0.8-1.6, 1.25-2.5, > 2); the label is that of the first band whose
# upper edge exceeds the value.
ISO2631_ANNEX_C: tuple[tuple[float, str], ...] = (
    (0.315, "not uncomfortable"),
    (0.63, "a little uncomfortable"),
    (1.0, "fairly uncomfortable"),
    (1.6, "uncomfortable"),
    (2.5, "very uncomfortable"),
    (math.inf, "extremely uncomfortable"),
)


def iso2631_av(
    ax_w: float,
    ay_w: float,
    az_w: float,
    k: tuple[float, float, float] = (1.0, 1.0, 1.0),
) -> float:
    """Combined vibration total value a_v.

    a_v = sqrt(kx^2 a_wx^2 + ky^2 a_wy^2 + kz^2 a_wz^2) (ISO 2631-1:1997, 6.5, eq. 10);
    k = 1 on all axes for comfort (ISO 2631-1 8.2.3, notes).

    Parameters
    ----------
    ax_w, ay_w, az_w : float
        Weighted RMS accelerations (m/s^2) on x (Wd), y (Wd), z (Wk).
    k : tuple of float, optional
        Multiplying factors (kx, ky, kz).

    Returns
    -------
    float
        a_v in m/s^2.
    """
    kx, ky, kz = k
    return float(math.sqrt((kx * ax_w) ** 2 + (ky * ay_w) ** 2 + (kz * az_w) ** 2))


def iso2631_comfort_label(a_v: float) -> str:
    """Likely passenger reaction to a_v, ISO 2631-1:1997 Annex C (public transport).

    Bands (m/s^2): < 0.315 not uncomfortable; 0.315-0.63 a little uncomfortable; 0.5-1
    fairly uncomfortable; 0.8-1.6 uncomfortable; 1.25-2.5 very uncomfortable; > 2
    extremely uncomfortable. The published bands overlap; this returns the first band
    whose upper edge exceeds `a_v` (so 0.6 is "a little uncomfortable", 2.2 "very
    uncomfortable", 2.5 and above "extremely uncomfortable").

    Parameters
    ----------
    a_v : float
        Combined vibration total value (m/s^2), >= 0.

    Returns
    -------
    str
        The reaction text.

    Raises
    ------
    ValueError
        If `a_v` is negative or NaN.
    """
    v = float(a_v)
    if not v >= 0.0:
        raise ValueError(f"a_v must be >= 0, got {a_v!r}")
    for upper, label in ISO2631_ANNEX_C:
        if v < upper:
            return label
    return ISO2631_ANNEX_C[-1][1]


def _check_direction(direction: str) -> None:
    if direction not in SPERLING_DIRECTIONS:
        raise ValueError(f"direction must be one of {SPERLING_DIRECTIONS}, got {direction!r}")


def sperling_weighting(f_hz: npt.ArrayLike, direction: SperlingDirection) -> FloatArray:
    """Sperling frequency weighting B(f).

    Vertical (Sperling, as quoted in the notes)::

        B_z(f) = 0.588 sqrt((1.911 f^2 + (0.25 f^2)^2)
                            / ((1 - 0.277 f^2)^2 + (1.563 f - 0.0368 f^3)^2))

    lateral B_y = 1.25 B_z. B_z rises as 0.813 f at low frequency, peaks at 0.814 at
    5.17 Hz and falls as 3.99 / f at high frequency.

    Independent check (tests): Sperling's classical single-frequency form
    Wz = 0.896 (b^3 F(f) / f)^(1/10) (b amplitude in cm/s^2, F the piecewise correction
    factor, see the module docstring) equals 4.42 (B a_rms)^0.3 = (B b)^0.3 when
    B = 0.896^(10/3) (F / f)^(1/3).

    Parameters
    ----------
    f_hz : array_like
        Frequencies in Hz (>= 0).
    direction : {"vertical", "lateral"}
        Direction of the acceleration.

    Returns
    -------
    numpy.ndarray
        B(f) (real, >= 0), same shape as `f_hz`.
    """
    _check_direction(direction)
    f = np.asarray(f_hz, dtype=np.float64)
    f2 = f * f
    # Sperling B_z (notes): 0.588 sqrt((1.911 f^2 + (0.25 f^2)^2)
    #                        / ((1 - 0.277 f^2)^2 + (1.563 f - 0.0368 f^3)^2))
    num = 1.911 * f2 + (0.25 * f2) ** 2
    den = (1.0 - 0.277 * f2) ** 2 + (1.563 * f - 0.0368 * f2 * f) ** 2
    b = 0.588 * np.sqrt(num / den)
    if direction == "lateral":
        b = 1.25 * b  # Sperling (notes): B_y = 1.25 B_z
    return np.asarray(b, dtype=np.float64)


def _as_record(name: str, a: npt.ArrayLike) -> FloatArray:
    x = np.asarray(a, dtype=np.float64)
    if x.ndim != 1 or x.size < 2:
        raise ValueError(f"{name} must be a 1-D record of at least 2 samples, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite")
    return x


def sperling_wz(a: npt.ArrayLike, fs_hz: float, direction: SperlingDirection) -> float:
    """Sperling ride index Wz of an acceleration record.

    Wz = 4.42 a_w,rms^0.3 (Sperling, notes; a_w,rms in m/s^2 after B weighting). The weighting
    is applied in the frequency domain of the record: X = rfft(a), the bins are multiplied
    by B(f_k) (:func:`sperling_weighting`, f_k = k fs / N), and the RMS follows from
    Parseval, a_w,rms^2 = (|X_0|^2 + 2 sum_{0<k<N/2} |X_k|^2 + |X_{N/2}|^2) / N^2 (the
    Nyquist bin counted once, only for even N). The record is treated as one period of a
    periodic signal (no window, no detrending; B(0) = 0 removes the mean). For one sinusoid
    with an integer number of periods in the record this is exactly
    4.42 (B(f) A / sqrt 2)^0.3.

    The RMS form is the usual extension of Sperling's single-frequency index to broadband
    signals; it is not the 10th-power sum of per-frequency indices.

    Parameters
    ----------
    a : array_like
        1-D acceleration record (m/s^2).
    fs_hz : float
        Sample rate in Hz.
    direction : {"vertical", "lateral"}
        Direction (selects B_z or B_y).

    Returns
    -------
    float
        Wz (1 just noticeable ... 4 extremely unpleasant; < 2.5 "good", notes).

    Raises
    ------
    ValueError
        If `a` is not a finite 1-D record, `fs_hz` <= 0 or `direction` is unknown.
    """
    fs = check_fs(fs_hz)
    _check_direction(direction)
    x = _as_record("a", a)
    n = x.size
    spec = sp_fft.rfft(x)
    f = sp_fft.rfftfreq(n, d=1.0 / fs)
    power = np.abs(spec * sperling_weighting(f, direction)) ** 2
    # Parseval for the real FFT: interior bins stand for a +-f pair.
    weights = np.full(power.shape, 2.0)
    weights[0] = 1.0
    if n % 2 == 0:
        weights[-1] = 1.0
    a_w = math.sqrt(float(np.sum(weights * power)) / (n * n))
    # Sperling (notes): Wz = 4.42 a_w^0.3, 4.42 = (100 sqrt 2)^0.3 (m/s^2 RMS -> cm/s^2 peak)
    return 4.42 * a_w**0.3


def en12299_nmv(
    ax: npt.ArrayLike,
    ay: npt.ArrayLike,
    az: npt.ArrayLike,
    fs_hz: float,
    window_s: float = 5.0,
) -> float:
    """EN 12299 mean comfort index N_MV, standard method.

    The floor accelerations are weighted with Wd on x and y and Wb on z (whole record,
    zero initial state), the RMS of each axis is taken over consecutive non-overlapping
    windows of `window_s` (5 s in the standard; ``round(window_s * fs_hz)`` samples, an
    incomplete last window is discarded), and the 95th percentile of each axis over the
    windows (``numpy.percentile``, linear interpolation) enters

        N_MV = 6 sqrt(a_XP95^2 + a_YP95^2 + a_ZP95^2)        (EN 12299, notes)

    The standard's test zone is 5 min (60 windows); shorter records are accepted. Scale
    (notes, unverified): < 1 very comfortable, 1-2 comfortable, 2-4 medium, 4-5
    uncomfortable, >= 5 very uncomfortable.

    Parameters
    ----------
    ax, ay, az : array_like
        1-D floor accelerations (m/s^2) of equal length: longitudinal, lateral, vertical.
    fs_hz : float
        Sample rate in Hz.
    window_s : float, optional
        Window length in s.

    Returns
    -------
    float
        N_MV.

    Raises
    ------
    ValueError
        If `fs_hz` or `window_s` is not > 0, the records differ in length, or the record
        duration is shorter than one window.
    """
    fs = check_fs(fs_hz)
    win = float(window_s)
    if not (math.isfinite(win) and win > 0.0):
        raise ValueError(f"window_s must be a finite number > 0, got {window_s!r}")
    x, y, z = _as_record("ax", ax), _as_record("ay", ay), _as_record("az", az)
    if not x.size == y.size == z.size:
        raise ValueError(f"ax, ay, az must have the same length, got {x.size}, {y.size}, {z.size}")
    n_win = max(1, round(win * fs))
    n_windows = x.size // n_win
    if n_windows < 1:
        raise ValueError(
            f"record duration {x.size / fs:.6g} s is shorter than one window "
            f"(window_s = {win:.6g} s)"
        )
    p95 = []
    axes: tuple[tuple[FloatArray, Weighting], ...] = ((x, "Wd"), (y, "Wd"), (z, "Wb"))
    for sig, kind in axes:
        w = weighted(sig, fs, kind)[: n_windows * n_win].reshape(n_windows, n_win)
        p95.append(float(np.percentile(rms(w, axis=1), 95.0)))
    # EN 12299 (notes): N_MV = 6 sqrt(aXP95^2 + aYP95^2 + aZP95^2)
    return 6.0 * math.sqrt(sum(v * v for v in p95))
