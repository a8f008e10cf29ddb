"""Verdict machinery of the claim checks: a check, a claim's verdict, and their tally.

A :class:`Check` is one measured number against one criterion, with its *basis* (whether
it tests the model). A :class:`ClaimVerdict` holds a claim's checks; it holds iff all of
them pass. Nothing here knows any claim or any threshold
(:mod:`capsule_gym.studies.claims` has those).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

#: What a check can tell. Only "prediction" checks test the model: "calibrated" ones were
#: made true by fitting the guideway amplitude to them (the C2 and C6 envelopes, fitted by
#: tools/regenerate/calibrate_paper_irregularity.py); "construction" ones by deriving an unpublished
#: parameter from them (the bogie spacing from C1's 0.2 s delay); "repeat" ones restate a
#: check of another claim (C8's ranking of A is C5's and C7's) and count only once.
PREDICTION = "prediction"
CALIBRATED = "calibrated"
CONSTRUCTION = "construction"
REPEAT = "repeat"
BASES: tuple[str, ...] = (PREDICTION, CALIBRATED, CONSTRUCTION, REPEAT)


# ---- result types -------------------------------------------------------------------------


@dataclass(frozen=True)
class Check:
    """One measured number against one criterion.

    Attributes
    ----------
    name : str
        What was measured, with design, speed and unit.
    value : float
        The measured number (NaN if it could not be measured; such a check fails).
    criterion : str
        The condition ``value`` must meet, in words and numbers.
    passed : bool
    basis : str
        One of :data:`BASES`: whether the check tests the model ("prediction") or holds
        by calibration, by construction, or repeats another claim's check.
    detail : str
        What this run's measurement found besides ``value`` (periods, which design); the
        ``name`` stays the same for every run, so checks can be counted over seeds.
    """

    name: str
    value: float
    criterion: str
    passed: bool
    basis: str = PREDICTION
    detail: str = ""

    def __post_init__(self) -> None:
        if self.basis not in BASES:
            raise ValueError(f"basis: {self.basis!r} is not allowed; allowed values: "
                             + ", ".join(BASES))

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "value": _finite_or_none(self.value),
                "criterion": self.criterion, "passed": self.passed, "basis": self.basis,
                "detail": self.detail}


@dataclass(frozen=True)
class ClaimVerdict:
    """A paper claim, its checks, and whether all of them pass.

    Build with :func:`make_verdict`, which computes ``holds`` and ``explanation``.
    """

    claim: str
    statement: str
    checks: list[Check] = field(default_factory=list)
    holds: bool = False
    explanation: str = ""

    @property
    def verdict(self) -> str:
        return "holds" if self.holds else "does not hold"

    def as_dict(self) -> dict[str, Any]:
        return {"claim": self.claim, "statement": self.statement, "holds": self.holds,
                "verdict": self.verdict, "explanation": self.explanation,
                "checks": [c.as_dict() for c in self.checks]}


#: Failed checks named in full in an explanation; the rest are counted.
EXPLAIN_MAX_FAILED = 4


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def fmt(x: float) -> str:
    """``x`` to 4 significant digits, or a note that it could not be measured."""
    return "NaN (not measurable)" if not math.isfinite(x) else f"{x:.4g}"


def explain(checks: Sequence[Check]) -> str:
    """One sentence: all checks pass, or which fail, with value and criterion."""
    if not checks:
        return "Does not hold: no checks could be evaluated."
    failed = [c for c in checks if not c.passed]
    if not failed:
        return f"Holds: all {len(checks)} checks pass."
    parts = [f"{c.name} = {fmt(c.value)}, needs {c.criterion}"
             for c in failed[:EXPLAIN_MAX_FAILED]]
    more = len(failed) - EXPLAIN_MAX_FAILED
    tail = f"; and {more} more" if more > 0 else ""
    return (f"Does not hold: {len(failed)} of {len(checks)} checks fail ("
            + "; ".join(parts) + tail + ").")


def make_verdict(claim: str, statement: str, checks: Sequence[Check]) -> ClaimVerdict:
    """The verdict of ``checks``: holds iff there is at least one check and all pass."""
    cs = list(checks)
    holds = bool(cs) and all(c.passed for c in cs)
    return ClaimVerdict(claim, statement, cs, holds, explain(cs))


def check(name: str, value: float, criterion: str, ok: Callable[[float], bool],
           basis: str = PREDICTION, detail: str = "") -> Check:
    """A :class:`Check` that passes iff ``value`` is finite and ``ok(value)``."""
    v = float(value)
    return Check(name, v, criterion, bool(math.isfinite(v) and ok(v)), basis, detail)


def tally(verdicts: Sequence[ClaimVerdict]) -> dict[str, tuple[int, int]]:
    """(passed, total) of the checks: ``all`` as listed, ``unique`` (repeats dropped),
    ``claims`` (claims holding, claims), and one entry per :data:`BASES` value."""
    checks = [c for v in verdicts for c in v.checks]
    out = {"all": (sum(c.passed for c in checks), len(checks))}
    uniq = [c for c in checks if c.basis != REPEAT]
    out["unique"] = (sum(c.passed for c in uniq), len(uniq))
    for b in BASES:
        cs = [c for c in checks if c.basis == b]
        out[b] = (sum(c.passed for c in cs), len(cs))
    out["claims"] = (sum(v.holds for v in verdicts), len(verdicts))
    return out
