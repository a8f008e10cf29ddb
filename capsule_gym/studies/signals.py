"""Signal metrics of the claim checks, on uniformly sampled time histories.

RMS and peak of the bogie displacement and the carbody acceleration of one run, the
cross-correlation delay of two records, the dominant period of a record (Welch), the power
share of a period band and the slow-oscillation detector (direct and envelope). Each
estimator takes its resolution (segment length, band, onset) as an argument: the claims
(:mod:`capsule_gym.studies.claims`) choose them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from .simulate import SimResult


def rms(x: np.ndarray) -> float:
    """Root mean square of ``x`` (NaN if empty)."""
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def bogie_rms_mm(res: SimResult, direction: str) -> float:
    """RMS over the front and rear bogie of ``direction`` ("vertical" or "lateral"), mm."""
    ch = res.channels()
    both = np.concatenate([ch[f"bogie_front_{direction}_mm"], ch[f"bogie_rear_{direction}_mm"]])
    return rms(both)


def bogie_peak_mm(res: SimResult, direction: str) -> float:
    """Largest |displacement| of the front or rear bogie in ``direction``, mm."""
    ch = res.channels()
    return float(max(np.max(np.abs(ch[f"bogie_front_{direction}_mm"])),
                     np.max(np.abs(ch[f"bogie_rear_{direction}_mm"]))))


def carbody_acc_mm_s2(res: SimResult, direction: str) -> np.ndarray:
    """Carbody acceleration at the centre in ``direction``, mm/s^2."""
    return res.channels()[f"carbody_{direction}_acc_mm_s2"]


def sample_interval(t: np.ndarray) -> float:
    """Median step of the time samples ``t`` (s); ValueError unless they increase."""
    if t.size < 2:
        raise ValueError("need at least two samples")
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        raise ValueError("time samples must increase")
    return dt


@dataclass(frozen=True)
class Lag:
    """Delay of ``later`` behind ``earlier`` from their normalised cross-correlation."""

    lag_s: float          # sub-sample (parabolic) peak of the correlation curve
    correlation: float    # Pearson coefficient at the best integer lag (after alignment)


def delay(t: np.ndarray, earlier: np.ndarray, later: np.ndarray, max_lag_s: float) -> Lag:
    """Lag tau maximising corr(later(t), earlier(t - tau)) over |tau| <= ``max_lag_s``.

    The Pearson coefficient is computed on the overlapping part at every integer lag, so
    lags near the window edge are not favoured or penalised by the shrinking overlap.
    """
    dt = sample_interval(t)
    n = earlier.size
    kmax = min(round(max_lag_s / dt), n - 3)
    if kmax < 1:
        return Lag(math.nan, math.nan)
    ks = np.arange(-kmax, kmax + 1)
    r = np.full(ks.size, np.nan)
    for i, k in enumerate(ks):
        a = earlier[: n - k] if k >= 0 else earlier[-k:]
        b = later[k:] if k >= 0 else later[: n + k]
        sa, sb = float(np.std(a)), float(np.std(b))
        if sa > 0 and sb > 0:
            r[i] = float(np.mean((a - a.mean()) * (b - b.mean())) / (sa * sb))
    if not np.any(np.isfinite(r)):
        return Lag(math.nan, math.nan)
    i = int(np.nanargmax(r))
    frac = 0.0
    if 0 < i < ks.size - 1 and np.all(np.isfinite(r[i - 1: i + 2])):
        # parabola through the peak and its neighbours: the lag to a fraction of a sample
        den = r[i - 1] - 2 * r[i] + r[i + 1]
        if den < 0:
            frac = float(0.5 * (r[i - 1] - r[i + 1]) / den)
    return Lag(float((ks[i] + frac) * dt), float(r[i]))


def dominant_period_s(t: np.ndarray, x: np.ndarray, segment_s: float) -> float:
    """Period of the largest Welch power-spectrum peak of ``x`` (DC excluded), s.

    ``segment_s`` is the Welch segment length (Hann, half overlap): the bins are
    1 / segment_s apart. The peak is placed between bins by the parabola through the log
    power of the peak bin and its neighbours, so two periods whose frequencies differ by
    less than a bin can still be ordered when the record holds enough segments.
    """
    fs = 1.0 / sample_interval(t)
    nper = min(x.size, max(8, round(segment_s * fs)))
    f, p = signal.welch(x - np.mean(x), fs=fs, nperseg=nper)
    keep = f > 0
    if not np.any(keep) or not np.any(p[keep] > 0):
        return math.nan
    fk, pk = f[keep], p[keep]
    i = int(np.argmax(pk))
    peak = float(fk[i])
    if 0 < i < pk.size - 1 and np.all(pk[i - 1: i + 2] > 0):
        la, lb, lc = np.log(pk[i - 1: i + 2])
        den = la - 2 * lb + lc
        if den < 0:
            peak += float(0.5 * (la - lc) / den) * float(fk[1] - fk[0])
    return 1.0 / peak


def band_share(t: np.ndarray, x: np.ndarray, period_min_s: float, period_max_s: float
               ) -> tuple[float, float]:
    """Share of the power of ``x - mean`` in the period band, and the band's peak period.

    Hann-windowed periodogram: power in periods [period_min_s, period_max_s] over the
    power at all frequencies above DC. NaN, NaN for a constant record.
    """
    fs = 1.0 / sample_interval(t)
    xc = x - np.mean(x)
    if not np.any(xc != 0):
        return math.nan, math.nan
    f, p = signal.periodogram(xc, fs=fs, window="hann", detrend=False)
    above = f > 0
    total = float(np.sum(p[above]))
    if not total > 0:
        return math.nan, math.nan
    band = (f >= 1.0 / period_max_s) & (f <= 1.0 / period_min_s)
    if not np.any(band):
        return math.nan, math.nan
    k = int(np.argmax(np.where(band, p, -1.0)))
    return float(np.sum(p[band]) / total), float(1.0 / f[k])


@dataclass(frozen=True)
class PeriodBand:
    """A band of periods [period_min_s, period_max_s], judged after ``onset_s``.

    A record shows the band only if at least ``min_cycles`` of its longest period follow
    the onset.
    """

    period_min_s: float
    period_max_s: float
    onset_s: float
    min_cycles: float


@dataclass(frozen=True)
class SlowOscillation:
    """How strongly a record shows an oscillation in a :class:`PeriodBand` after its onset.

    ``direct``: power share of the record itself in the band (a slow sway);
    ``envelope``: power share of the fluctuation of its Hilbert envelope in the band (a
    beat, or a faster oscillation whose amplitude swells and fades with that period).
    ``share`` is the larger, ``period_s`` the band's peak period of that measure.
    """

    share: float
    period_s: float
    direct: float
    envelope: float
    kind: str  # "direct" or "envelope" (which measure gives ``share``), "" if NaN


def slow_oscillation(t: np.ndarray, x: np.ndarray, band: PeriodBand) -> SlowOscillation:
    """Detect a slow oscillation of ``x`` in ``band`` after ``band.onset_s``.

    The envelope is |analytic signal| of the whole mean-free record (so its start-up edge
    falls before the onset), then cut to t > onset like the record itself.
    Both measures are NaN (the check fails) when fewer than ``band.min_cycles`` of the
    longest period follow the onset: the record is too short to show the oscillation.
    """
    nan = SlowOscillation(math.nan, math.nan, math.nan, math.nan, "")
    late = t > band.onset_s
    tl = t[late]
    if tl.size < 3 or tl[-1] - tl[0] < band.min_cycles * band.period_max_s:
        return nan
    env = np.abs(signal.hilbert(x - np.mean(x)))
    direct, p_dir = band_share(tl, x[late], band.period_min_s, band.period_max_s)
    envelope, p_env = band_share(tl, env[late], band.period_min_s, band.period_max_s)
    if not (math.isfinite(direct) or math.isfinite(envelope)):
        return nan
    d = direct if math.isfinite(direct) else -1.0
    e = envelope if math.isfinite(envelope) else -1.0
    if e > d:
        return SlowOscillation(e, p_env, direct, envelope, "envelope")
    return SlowOscillation(d, p_dir, direct, envelope, "direct")
