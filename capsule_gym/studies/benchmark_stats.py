"""The benchmark's verdict statistics: bootstrap intervals of each row's mean and tail, paired
ratios between rows on the same seeds, the share of a gap a row closes, and the rule for
episodes that ended.

Every interval is a 95 % percentile bootstrap (:func:`scipy.stats.bootstrap`,
:data:`N_RESAMPLES` resamples, the generator seeded with :data:`BOOT_SEED`, so a report is
reproduced byte for byte). Paired statistics resample the seeds, not each row apart: a
resample of a ratio takes the same draws for both rows (Efron & Tibshirani 1993, ch. 13).

Ended episodes (the rule every verdict follows)
-----------------------------------------------
An episode that ended (a stroke or magnet-gap limit passed) is a failure: it is counted
(``ended``), never averaged in, since its RMS covers only the time before the end.

* a row's mean and tail are over the episodes it ran to the end;
* a paired ratio of rows A and B is over the seeds *both* ran to the end;
* "A beats B" holds when A ended no episode that B ran to the end, and the upper bound of
  every ratio's interval (A over B) is below 1. B's own endings are reported beside it;
  they do not replace the ride comparison on the seeds both completed;
* "A ends no episode" holds when A ended none.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy import stats

#: bootstrap resamples per interval
N_RESAMPLES = 4999
#: the seed of the bootstrap's generator (every interval draws from a generator seeded
#: afresh with it, so each interval is reproducible on its own)
BOOT_SEED = 20_240_530
#: the share of the worst seeds the tail statistic averages (the worst 20 %)
TAIL_SHARE = 0.2
#: the confidence level of every interval
LEVEL = 0.95

Interval = tuple[float, float]
#: values: a sequence of numbers or a 1-D array
Values = Sequence[float] | np.ndarray


def tail_count(n: int) -> int:
    """How many of ``n`` values the tail statistic averages: the worst
    ``ceil(TAIL_SHARE * n)``, at least one (5 seeds: the worst; 30 draws: the worst 6)."""
    return max(1, math.ceil(TAIL_SHARE * n - 1e-9))


def tail_mean(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """The mean of the largest :func:`tail_count` values along ``axis``."""
    x = np.asarray(x, dtype=float)
    k = tail_count(x.shape[axis])
    return np.sort(x, axis=axis).take(range(x.shape[axis] - k, x.shape[axis]),
                                      axis=axis).mean(axis=axis)


def _mean(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis)


STATISTICS: dict[str, Callable[..., np.ndarray]] = {"mean": _mean, "tail": tail_mean}


def bootstrap_interval(samples: Sequence[Values],
                       statistic: Callable[..., np.ndarray],
                       n_resamples: int = N_RESAMPLES, seed: int = BOOT_SEED
                       ) -> Interval | None:
    """The 95 % percentile bootstrap interval of ``statistic(*samples, axis=-1)``, the
    samples resampled together (paired: one index set per resample for all of them).

    Returns None when the samples hold fewer than 2 values (no interval)."""
    data = tuple(np.asarray(s, dtype=float) for s in samples)
    if data[0].size < 2:
        return None
    res = stats.bootstrap(data, statistic, paired=True, vectorized=True,
                          n_resamples=n_resamples, confidence_level=LEVEL,
                          method="percentile", rng=np.random.default_rng(seed))
    lo, hi = res.confidence_interval
    return float(lo), float(hi)


def summary(values: Values, n_resamples: int = N_RESAMPLES) -> dict[str, Any]:
    """Mean and tail of ``values`` (the episodes a row ran to the end), each with its
    interval, and the worst value; None throughout for no values."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return {"mean": None, "mean_ci": None, "tail": None, "tail_ci": None, "worst": None}
    return {"mean": float(x.mean()),
            "mean_ci": bootstrap_interval([x], _mean, n_resamples),
            "tail": float(tail_mean(x)),
            "tail_ci": bootstrap_interval([x], tail_mean, n_resamples),
            "worst": float(x.max())}


def paired_ratio(a: Values, b: Values, stat: str = "mean",
                 n_resamples: int = N_RESAMPLES) -> dict[str, Any]:
    """``stat`` of ``a`` over ``stat`` of ``b`` (paired values: the same seeds), with the
    interval of the ratio over paired resamples (a ratio of means, not a mean of ratios)."""
    f = STATISTICS[stat]
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired_ratio: a and b must be paired, got {x.size} and {y.size}")
    if x.size == 0:
        return {"ratio": None, "ci": None, "n": 0}

    def ratio(u: np.ndarray, v: np.ndarray, axis: int = -1) -> np.ndarray:
        return f(u, axis=axis) / f(v, axis=axis)

    return {"ratio": float(ratio(x, y)), "ci": bootstrap_interval([x, y], ratio, n_resamples),
            "n": int(x.size)}


def gap_closed(x: Values, start: Values, reference: Values,
               n_resamples: int = N_RESAMPLES) -> dict[str, Any]:
    """The share of the gap between ``start`` and ``reference`` (means over the same seeds)
    that ``x`` closes: ``(mean(start) - mean(x)) / (mean(start) - mean(reference))``; 1 =
    as good as the reference, 0 = no better than ``start``, negative = worse. With its
    interval over paired resamples of the three."""
    u, s, r = (np.asarray(v, dtype=float) for v in (x, start, reference))
    if u.size == 0:
        return {"share": None, "ci": None, "n": 0}

    def share(a: np.ndarray, b: np.ndarray, c: np.ndarray, axis: int = -1) -> np.ndarray:
        ms = b.mean(axis=axis)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (ms - a.mean(axis=axis)) / (ms - c.mean(axis=axis))

    val = float(share(u, s, r))
    if not math.isfinite(val):
        return {"share": None, "ci": None, "n": int(u.size)}
    ci = bootstrap_interval([u, s, r], share, n_resamples)
    if ci is not None and not all(math.isfinite(c) for c in ci):
        ci = None
    return {"share": val, "ci": ci, "n": int(u.size)}


def beats(a_ended: set[int], b_ended: set[int], ratios: Sequence[dict[str, Any]]) -> bool:
    """The rule "A beats B" (module docstring): A ended no seed that B ran to the end, and
    every ratio (A over B, over the seeds both completed) has an interval whose upper bound
    is below 1."""
    if not a_ended <= b_ended:
        return False
    return all(r["ci"] is not None and r["ci"][1] < 1.0 for r in ratios)
