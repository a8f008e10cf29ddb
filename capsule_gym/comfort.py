"""Ride-comfort frequency weightings: ISO 2631-1 Wk, Wd, Wc and EN 12299 Wb, and the
weighted RMS a_w.

Definitions come from the standards themselves: ISO 2631-1:1997 (Wk, Wd, Wc, Annex A) and
EN 12299:2009 (Wb); each formula below is commented with the standard it comes from. The
ride indices computed from the weighted accelerations (ISO 2631-1 a_v, EN 12299 N_MV,
Sperling's Wz) are in :mod:`capsule_gym.ride_indices`, which imports this module.

* :func:`weighting_response` -- analog frequency weightings Wk, Wd, Wc (ISO 2631-1:1997,
  Annex A) and Wb (EN 12299), as complex responses.
* :func:`weighting_sos` / :func:`weighted` / :func:`weighted_rms` -- their digital
  realisation (bilinear transform of each analog stage, prewarped) and the time-domain
  weighted RMS a_w.
* :func:`weighted_rms_psd` -- the frequency-domain route, from a one-sided PSD.
* :class:`StreamingWeighting` -- sample-by-sample weighting of ``n`` channels, for an
  environment stepping many vehicles at control rate.

Verification status
-------------------
The Wk and Wd magnitudes are checked in ``tests/physics/test_comfort.py`` against the test
vectors of the notes (which agree with the ISO 2631-1 Table 3 values); the Wb, Wc and
further Wk/Wd values in ``tests/physics/test_weighting_vectors.py``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt
from scipy import integrate, signal

Weighting = Literal["Wk", "Wd", "Wc", "Wb"]
FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

WEIGHTINGS: tuple[Weighting, ...] = get_args(Weighting)

# Minimum sample rate, as a multiple of the 100 Hz band limit f2, below which the low-pass
# stage Hl is dropped from the digital filter (see weighting_sos).
LOWPASS_MIN_FS_FACTOR = 2.5

# Prewarp frequencies are capped at this fraction of the sample rate (see weighting_sos).
PREWARP_MAX_FRACTION = 0.4



@dataclass(frozen=True)
class _WeightingParams:
    """Corner frequencies (Hz), quality factors and gain of one weighting (notes' table)."""

    f1: float  # high-pass corner
    f2: float  # low-pass corner (band limit)
    f3: float  # transition zero
    f4: float  # transition pole pair
    q4: float
    f5: float | None  # step zeros (None: no step stage)
    q5: float | None
    f6: float | None  # step poles
    q6: float | None
    k: float  # overall gain


# ISO 2631-1:1997 Annex A, Table A.2 (Wk, Wd, Wc) and EN 12299 (Wb), as quoted in the notes.
_PARAMS: dict[str, _WeightingParams] = {
    "Wk": _WeightingParams(0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91, 1.0),
    "Wd": _WeightingParams(0.4, 100.0, 2.0, 2.0, 0.63, None, None, None, None, 1.0),
    "Wc": _WeightingParams(0.4, 100.0, 8.0, 8.0, 0.63, None, None, None, None, 1.0),
    "Wb": _WeightingParams(0.4, 100.0, 16.0, 16.0, 0.55, 2.5, 0.9, 4.0, 0.95, 1.024),
}


@dataclass(frozen=True)
class _Stage:
    """One analog stage b(s)/a(s), polynomials in s in descending powers."""

    name: Literal["high-pass", "low-pass", "transition", "step"]
    b: tuple[float, ...]
    a: tuple[float, ...]
    f_warp_hz: float  # characteristic frequency, used for prewarping


def _check_kind(kind: str) -> _WeightingParams:
    if kind not in _PARAMS:
        raise ValueError(f"kind must be one of {WEIGHTINGS}, got {kind!r}")
    return _PARAMS[kind]


def check_fs(fs_hz: float) -> float:
    """``fs_hz`` as a float: a sample rate (Hz), finite and > 0, or a ValueError."""
    fs = float(fs_hz)
    if not (math.isfinite(fs) and fs > 0.0):
        raise ValueError(f"fs_hz must be a finite number > 0, got {fs_hz!r}")
    return fs


def _stages(kind: str) -> tuple[tuple[_Stage, ...], float]:
    """Analog stages of a weighting and its gain K (ISO 2631-1:1997 Annex A, notes)."""
    p = _check_kind(kind)
    w1, w2, w3, w4 = (2.0 * math.pi * f for f in (p.f1, p.f2, p.f3, p.f4))
    stages = [
        # ISO 2631-1 A.2: high-pass Hh = s^2 / (s^2 + sqrt(2) w1 s + w1^2)
        _Stage("high-pass", (1.0, 0.0, 0.0), (1.0, math.sqrt(2.0) * w1, w1**2), p.f1),
        # ISO 2631-1 A.2: low-pass Hl = w2^2 / (s^2 + sqrt(2) w2 s + w2^2)
        _Stage("low-pass", (w2**2,), (1.0, math.sqrt(2.0) * w2, w2**2), p.f2),
        # ISO 2631-1 A.2: transition Ht = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)
        _Stage("transition", (1.0 / w3, 1.0), (1.0 / w4**2, 1.0 / (p.q4 * w4), 1.0), p.f4),
    ]
    if p.f5 is not None and p.q5 is not None and p.f6 is not None and p.q6 is not None:
        w5, w6 = 2.0 * math.pi * p.f5, 2.0 * math.pi * p.f6
        g = (w5 / w6) ** 2
        # ISO 2631-1 A.2 (and EN 12299 for Wb): upward step
        # Hs = (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2) * (w5/w6)^2
        stages.append(
            _Stage(
                "step",
                (g / w5**2, g / (p.q5 * w5), g),
                (1.0 / w6**2, 1.0 / (p.q6 * w6), 1.0),
                math.sqrt(p.f5 * p.f6),  # geometric centre of the step
            )
        )
    return tuple(stages), p.k


def weighting_response(kind: Weighting, f_hz: npt.ArrayLike) -> ComplexArray:
    """Complex response of an analog frequency weighting.

    W(s) = K Hh(s) Hl(s) Ht(s) Hs(s) evaluated at s = j 2 pi f (ISO 2631-1:1997 Annex A for
    Wk, Wd, Wc; EN 12299 for Wb; parameters from the notes' table).

    Parameters
    ----------
    kind : {"Wk", "Wd", "Wc", "Wb"}
        Wk: vertical (z) seated/standing, Wd: horizontal (x, y), Wc: seat back (x),
        Wb: vertical, railway (EN 12299).
    f_hz : array_like
        Frequencies in Hz (any shape, >= 0).

    Returns
    -------
    numpy.ndarray
        Complex H(j 2 pi f), same shape as `f_hz`.

    Raises
    ------
    ValueError
        If `kind` is not one of the allowed weightings.
    """
    stages, k = _stages(kind)
    f = np.asarray(f_hz, dtype=np.float64)
    s = 2j * np.pi * f
    h = np.full(f.shape, k, dtype=np.complex128)
    for st in stages:
        h *= np.polyval(st.b, s) / np.polyval(st.a, s)
    return h


@lru_cache(maxsize=64)
def _sos_cached(kind: str, fs: float) -> FloatArray:
    stages, k = _stages(kind)
    sections = []
    for st in stages:
        if st.name == "low-pass" and fs < LOWPASS_MIN_FS_FACTOR * st.f_warp_hz:
            continue
        f_warp = min(st.f_warp_hz, PREWARP_MAX_FRACTION * fs)
        w_warp = 2.0 * math.pi * f_warp
        # Bilinear transform s = c (z - 1) / (z + 1) with c = w_p / tan(w_p / (2 fs)), so that
        # the analog frequency w_p maps exactly onto the digital frequency w_p (prewarping).
        # scipy's bilinear uses c = 2 fs, hence the effective rate c / 2.
        c = w_warp / math.tan(w_warp / (2.0 * fs))
        z, p, g = signal.tf2zpk(st.b, st.a)
        zd, pd, gd = signal.bilinear_zpk(z, p, g, c / 2.0)
        sections.append(signal.zpk2sos(zd, pd, gd))
    sos = np.vstack(sections).astype(np.float64)
    sos[0, :3] *= k
    sos.setflags(write=False)
    return sos


def weighting_sos(kind: Weighting, fs_hz: float) -> FloatArray:
    """Digital second-order sections of a frequency weighting.

    Each analog stage of :func:`weighting_response` (high-pass, low-pass, transition and,
    for Wk and Wb, step) is mapped by its own bilinear transform into one second-order
    section; the gain K is put into the first section.

    Prewarping: each stage is prewarped at its characteristic frequency (f1 for the
    high-pass, f2 for the low-pass, f4 for the transition, sqrt(f5 f6) for the step), so
    that corners and resonances sit at the right frequency; the bilinear transform
    compresses frequencies away from that point by tan(pi f / fs) / (pi f / fs). A
    prewarp frequency above 0.4 fs is capped at 0.4 fs (tan() diverges at Nyquist).

    The 100 Hz low-pass (band limit) is dropped when ``fs_hz < 2.5 * 100 Hz``: its corner
    then lies above or too close to the Nyquist frequency fs / 2 to be represented (below
    fs = 200 Hz it cannot even be prewarped, tan() passing pi / 2). In the band such a rate
    resolves accurately (below about fs / 5 <= 50 Hz) its analog gain
    1 / sqrt(1 + (f / 100)^4) is above 0.97 (above 0.99 up to 37 Hz), so leaving it out
    costs less than its distorted digital version would.

    Accuracy (measured in ``tests/physics/test_comfort.py``): at fs = 1000 Hz the digital magnitude
    is within 1.5 % of the analog one from 0.5 to 80 Hz. At low rates the bilinear
    compression near Nyquist dominates, and no choice of a single prewarp frequency removes
    it: where |W| falls as 1/f the digital magnitude is (pi f / fs) / tan(pi f / fs) of the
    analog one (0.87 at f = fs / 5). At fs = 100 Hz the error reaches 3 % at 16 Hz for Wk,
    9.7 Hz for Wd, 12.7 Hz for Wc and 19 Hz for Wb (8 %, 13 %, 12 % and 4 % at 20 Hz); keep
    fs >= about 10 times the highest frequency of interest for 3 % accuracy.

    Parameters
    ----------
    kind : {"Wk", "Wd", "Wc", "Wb"}
        Weighting.
    fs_hz : float
        Sample rate in Hz, > 0.

    Returns
    -------
    numpy.ndarray
        Array of shape (n_sections, 6) for :func:`scipy.signal.sosfilt` (a copy of a
        cached design).

    Raises
    ------
    ValueError
        If `kind` is unknown or `fs_hz` is not a finite number > 0.
    """
    _check_kind(kind)
    return _sos_cached(kind, check_fs(fs_hz)).copy()


def weighted(a: npt.ArrayLike, fs_hz: float, kind: Weighting, axis: int = -1) -> FloatArray:
    """Frequency-weighted acceleration in the time domain.

    Filters `a` with :func:`weighting_sos` (ISO 2631-1:1997 / EN 12299 weighting) from a zero
    initial state, so the first seconds carry the filter transient (the 0.4 Hz high-pass
    settles in a few seconds).

    Parameters
    ----------
    a : array_like
        Acceleration samples (m/s^2), any shape.
    fs_hz : float
        Sample rate in Hz.
    kind : {"Wk", "Wd", "Wc", "Wb"}
        Weighting.
    axis : int, optional
        Time axis of `a`.

    Returns
    -------
    numpy.ndarray
        Weighted acceleration, same shape as `a`.
    """
    sos = weighting_sos(kind, fs_hz)
    x = np.asarray(a, dtype=np.float64)
    return np.asarray(signal.sosfilt(sos, x, axis=axis), dtype=np.float64)


def rms(a: npt.ArrayLike, axis: int = -1) -> FloatArray:
    """Root mean square along `axis`: sqrt(mean(a^2)) (ISO 2631-1:1997, eq. 1).

    Parameters
    ----------
    a : array_like
        Samples.
    axis : int, optional
        Axis to reduce.

    Returns
    -------
    numpy.ndarray
        RMS values (a 0-d array for 1-D input).
    """
    x = np.asarray(a, dtype=np.float64)
    return np.asarray(np.sqrt(np.mean(x * x, axis=axis)))


def weighted_rms(a: npt.ArrayLike, fs_hz: float, kind: Weighting, axis: int = -1) -> FloatArray:
    """ISO 2631-1 frequency-weighted RMS acceleration a_w.

    a_w = sqrt(mean(a_w(t)^2)) with a_w(t) = :func:`weighted` (ISO 2631-1:1997, 6.1, eq. 1).
    The filter transient is included: discard the first seconds of `a` beforehand if the
    record starts from rest with a non-zero signal.

    Parameters
    ----------
    a : array_like
        Acceleration samples (m/s^2).
    fs_hz : float
        Sample rate in Hz.
    kind : {"Wk", "Wd", "Wc", "Wb"}
        Weighting.
    axis : int, optional
        Time axis.

    Returns
    -------
    numpy.ndarray
        a_w in m/s^2 (0-d for 1-D input).
    """
    return rms(weighted(a, fs_hz, kind, axis=axis), axis=axis)


def weighted_rms_psd(f_hz: npt.ArrayLike, psd: npt.ArrayLike, kind: Weighting) -> float:
    """Frequency-weighted RMS from a one-sided acceleration PSD.

    a_w = sqrt(integral |W(f)|^2 G_a(f) df) (ISO 2631-1:1997 / notes, frequency-domain
    route), by the trapezoidal rule on the given grid with the analog weighting of
    :func:`weighting_response`.

    Parameters
    ----------
    f_hz : array_like
        1-D strictly increasing frequencies in Hz (>= 0).
    psd : array_like
        One-sided PSD G_a(f) in (m/s^2)^2/Hz at `f_hz` (>= 0), so that the variance is
        integral G_a df.
    kind : {"Wk", "Wd", "Wc", "Wb"}
        Weighting.

    Returns
    -------
    float
        a_w in m/s^2.

    Raises
    ------
    ValueError
        On mismatched shapes, a non-increasing or negative grid, or a negative PSD.
    """
    _check_kind(kind)
    f = np.asarray(f_hz, dtype=np.float64)
    g = np.asarray(psd, dtype=np.float64)
    if f.ndim != 1 or f.shape != g.shape or f.size < 2:
        raise ValueError(
            f"f_hz and psd must be 1-D arrays of the same length >= 2, got shapes "
            f"{f.shape} and {g.shape}"
        )
    if not (np.all(np.diff(f) > 0.0) and f[0] >= 0.0):
        raise ValueError("f_hz must be strictly increasing and >= 0")
    if not np.all(g >= 0.0):
        raise ValueError("psd must be >= 0 (a one-sided power spectral density)")
    w2 = np.abs(weighting_response(kind, f)) ** 2
    return float(math.sqrt(integrate.trapezoid(w2 * g, f)))


class StreamingWeighting:
    """Frequency weighting of ``n`` channels, one sample per channel per call.

    Holds the state of the second-order sections of :func:`weighting_sos` for each channel
    (transposed direct form II, the recursion of :func:`scipy.signal.sosfilt`), so that
    feeding a record sample by sample gives the same output as :func:`weighted` on the
    whole record. Intended for an environment stepping ``n`` vehicles at control rate.

    Parameters
    ----------
    kind : {"Wk", "Wd", "Wc", "Wb"}
        Weighting.
    fs_hz : float
        Sample (control) rate in Hz; see :func:`weighting_sos` for accuracy at low rates.
    n : int
        Number of channels, >= 1.

    Examples
    --------
    >>> wk = StreamingWeighting("Wk", 100.0, n=4)
    >>> y = wk(np.zeros(4))       # one step of 4 vehicles
    >>> wk.reset([2])             # vehicle 2 was reset
    """

    def __init__(self, kind: Weighting, fs_hz: float, n: int) -> None:
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        self.kind = kind
        self.fs_hz = check_fs(fs_hz)
        self.n = int(n)
        self.sos = weighting_sos(kind, self.fs_hz)
        self._b = [np.float64(v) for v in self.sos[:, :3].ravel()]
        self._a = [np.float64(v) for v in self.sos[:, 4:].ravel()]
        # zi[section, channel, 0/1], the layout of scipy.signal.sosfilt's zi for axis=-1
        self.zi = np.zeros((self.sos.shape[0], self.n, 2), dtype=np.float64)

    def reset(self, idx: int | Sequence[int] | npt.NDArray[np.integer] | None = None) -> None:
        """Zero the filter state of all channels (``idx=None``) or of the given ones.

        Parameters
        ----------
        idx : int, sequence of int, integer or boolean array, optional
            Channels to reset.
        """
        if idx is None:
            self.zi[...] = 0.0
        else:
            self.zi[:, np.asarray(idx), :] = 0.0

    def __call__(self, x: npt.ArrayLike) -> FloatArray:
        """Filter one new sample per channel.

        Parameters
        ----------
        x : array_like
            Shape (n,): the new sample of each channel.

        Returns
        -------
        numpy.ndarray
            Shape (n,): the weighted sample of each channel.
        """
        cur = np.asarray(x, dtype=np.float64)
        if cur.shape != (self.n,):
            raise ValueError(f"x must have shape ({self.n},), got {cur.shape}")
        zi = self.zi
        for i in range(self.sos.shape[0]):
            b0, b1, b2 = self._b[3 * i : 3 * i + 3]
            a1, a2 = self._a[2 * i : 2 * i + 2]
            z0 = zi[i, :, 0]
            z1 = zi[i, :, 1]
            out = b0 * cur + z0
            zi[i, :, 0] = b1 * cur - a1 * out + z1
            zi[i, :, 1] = b2 * cur - a2 * out
            cur = out
        return cur
