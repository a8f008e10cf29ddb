"""Claims C1-C8 on synthetic histories (so each verdict can be forced both ways), the
measurement helpers, and one short end-to-end reproduction."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.physics import core, layout
from capsule_gym.physics.params import KMH
from capsule_gym.studies.claims import evaluate_claims
from capsule_gym.studies.figures import FIGURES
from capsule_gym.studies.readings import DESIGNS, SLOW_BAND, SPEEDS_KMH
from capsule_gym.studies.reproduce import run_reproduction
from capsule_gym.studies.signals import bogie_rms_mm, delay, dominant_period_s, slow_oscillation
from capsule_gym.studies.simulate import SimResult, summarize
from capsule_gym.studies.verdicts import Check, ClaimVerdict, make_verdict

SPACING_M = 16.7
FS = 100.0
DURATION_S = 30.0

# Target RMS values chosen so that every claim holds with margin (see claims.py tolerances):
# bogie vertical / lateral displacement (mm) and carbody vertical / lateral acc (mm/s^2).
BOGIE_V = {300: {"A": 2.5, "B": 2.5, "C": 2.5}, 600: {"A": 3.0, "B": 3.0, "C": 3.0},
           900: {"A": 3.3, "B": 3.6, "C": 3.3}}
BOGIE_L = {300: {"A": 2.8, "B": 2.9, "C": 3.0}, 600: {"A": 4.5, "B": 4.8, "C": 5.0},
           900: {"A": 5.0, "B": 5.5, "C": 6.0}}
BODY_V = {300: 3.0, 600: 3.6, 900: 2.95}  # +0.6 then -0.65 mm/s^2
BODY_L = {300: {"A": 4.0, "B": 3.9, "C": 3.95}, 600: {"A": 3.5, "B": 3.2, "C": 3.3},
          900: {"A": 2.5, "B": 2.8, "C": 3.0}}

Cases = dict[tuple[str, int], SimResult]
#: The long 900 km/h records of C6's slow-oscillation check ride in the same dict under
#: (design, SLOW): evaluate_claims never reads that key, _evaluate hands them over.
SLOW = -1
SLOW_DURATION_S = 100.0


def _profile(seed: int) -> Callable[[np.ndarray], np.ndarray]:
    """A smooth random guideway shape u(x): a sum of sines in track position."""
    rng = np.random.default_rng(seed)
    lam = rng.uniform(8.0, 60.0, 24)  # wavelengths (m)
    ph = rng.uniform(0, 2 * np.pi, lam.size)

    def u(x: np.ndarray) -> np.ndarray:
        return np.sum(np.sin(2 * np.pi * x[:, None] / lam + ph), axis=1)

    return u


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.sqrt(np.mean(x * x))


def _case(design: str, speed: int, seed: int, duration_s: float = DURATION_S) -> SimResult:
    t = np.arange(1, int(duration_s * FS) + 1) / FS
    v = speed * KMH
    q = np.zeros((t.size, core.NQ))
    acc = np.zeros_like(q)
    for col_f, col_r, amp, s in ((core.ZF, layout.ZR, BOGIE_V, 0),
                                 (core.YF, layout.YR, BOGIE_L, 1)):
        u = _profile(seed + 10 * s)
        front, rear = u(v * t + SPACING_M), u(v * t)  # the rear meets the same track later
        scale = amp[speed][design] / np.sqrt(np.mean(front * front))
        q[:, col_f] = 1e-3 * scale * front
        q[:, col_r] = 1e-3 * scale * rear
    w_v, w_l, w_slow = 2 * np.pi * 1.0, 2 * np.pi * 0.5, 2 * np.pi / 12.0
    zc, yc = np.sin(w_v * t), np.sin(w_l * t + 0.3)
    if speed == 900:  # the slow ~12 s oscillation of C6: a sway and a swelling amplitude
        zc = zc + np.sin(w_slow * t)
        yc = yc * (1.0 + 0.7 * np.sin(w_slow * t + 1.0))
    acc[:, core.ZC] = 1e-3 * BODY_V[speed] * _unit(zc)
    acc[:, core.YC] = 1e-3 * BODY_L[speed][design] * _unit(yc)
    return SimResult(t, q, np.zeros_like(q), acc, summarize(q, acc))


@pytest.fixture(scope="module")
def good() -> Cases:
    cases = {(d, s): _case(d, s, 7) for d in DESIGNS for s in SPEEDS_KMH}
    cases.update({(d, SLOW): _case(d, 900, 7, SLOW_DURATION_S) for d in DESIGNS})
    return cases


def _evaluate(cases: Cases) -> list[ClaimVerdict]:
    return evaluate_claims(cases, SPACING_M, {d: cases[(d, SLOW)] for d in DESIGNS})


def _verdicts(cases: Cases) -> dict[str, bool]:
    return {v.claim: v.holds for v in _evaluate(cases)}


def _with(res: SimResult, col: int, values: np.ndarray, *, acc: bool = False) -> SimResult:
    q, a = res.q.copy(), res.acc.copy()
    (a if acc else q)[:, col] = values
    return SimResult(res.t, q, res.dq, a, summarize(q, a))


def test_synthetic_all_claims_hold(good: Cases) -> None:
    verdicts = _evaluate(good)
    assert [v.claim for v in verdicts] == [f"C{i}" for i in range(1, 9)]
    for v in verdicts:
        failed = [(c.name, c.value, c.criterion) for c in v.checks if not c.passed]
        assert v.holds, (v.claim, failed)
        assert v.checks and v.explanation.startswith("Holds")
        assert v.verdict == "holds"
    # sanity of the construction itself: C2's bound is met by the signals, not by luck
    assert max(good[(d, 300)].summary["peak"]["bogie_front_vertical_mm"] for d in DESIGNS) < 10


def _rear_uncorrelated(c: Cases) -> None:
    r = c[("B", 300)]
    noise = np.random.default_rng(3).standard_normal(r.t.size)
    c[("B", 300)] = _with(r, layout.ZR, 1e-3 * 2.5 * noise)


def _rear_late(c: Cases) -> None:
    r = c[("A", 300)]
    c[("A", 300)] = _with(r, layout.YR, np.roll(r.q[:, core.YF], 50))  # 0.5 s, not 0.2 s


def _vertical_too_big(c: Cases) -> None:
    r = c[("C", 300)]
    z = r.q[:, core.ZF].copy()
    z[1000] = 0.012  # a 12 mm excursion: outside +-10 mm
    c[("C", 300)] = _with(r, core.ZF, z)


def _lateral_600_not_much_larger(c: Cases) -> None:
    for d in DESIGNS:  # lateral grows by 1.1, less than the vertical's 1.2
        r = c[(d, 600)]
        k = BOGIE_L[300][d] * 1.1 / BOGIE_L[600][d]
        c[(d, 600)] = _with(_with(r, core.YF, k * r.q[:, core.YF]), layout.YR,
                            k * r.q[:, layout.YR])


def _b_not_highest_vertical_900(c: Cases) -> None:
    r = c[("B", 900)]
    k = 3.2 / 3.6
    c[("B", 900)] = _with(_with(r, core.ZF, k * r.q[:, core.ZF]), layout.ZR, k * r.q[:, layout.ZR])


def _c_lateral_below_a_900(c: Cases) -> None:
    r = c[("C", 900)]
    k = 0.9 * BOGIE_L[900]["A"] / BOGIE_L[900]["C"]
    c[("C", 900)] = _with(_with(r, core.YF, k * r.q[:, core.YF]), layout.YR, k * r.q[:, layout.YR])


def _acc_spike(c: Cases) -> None:
    r = c[("A", 600)]
    a = r.acc[:, core.YC].copy()
    a[500] = 0.025  # 25 mm/s^2
    c[("A", 600)] = _with(r, core.YC, a, acc=True)


def _no_slow_oscillation(c: Cases) -> None:
    r = c[("C", SLOW)]
    t = r.t
    c[("C", SLOW)] = _with(r, core.ZC, 1e-3 * BODY_V[900] * _unit(np.sin(2 * np.pi * t)),
                           acc=True)


def _lateral_acc_rises(c: Cases) -> None:
    r = c[("B", 900)]
    c[("B", 900)] = _with(r, core.YC, 2.0 * r.acc[:, core.YC], acc=True)


def _a_worst_lateral_600(c: Cases) -> None:
    r = c[("A", 600)]
    k = 1.3 * BOGIE_L[600]["C"] / BOGIE_L[600]["A"]
    c[("A", 600)] = _with(_with(r, core.YF, k * r.q[:, core.YF]), layout.YR, k * r.q[:, layout.YR])


@pytest.mark.parametrize(("claim", "mutate"), [
    ("C1", _rear_uncorrelated),
    ("C1", _rear_late),
    ("C2", _vertical_too_big),
    ("C3", _lateral_600_not_much_larger),
    ("C4", _c_lateral_below_a_900),
    ("C5", _b_not_highest_vertical_900),
    ("C6", _acc_spike),
    ("C6", _no_slow_oscillation),
    ("C7", _lateral_acc_rises),
    ("C8", _a_worst_lateral_600),
])
def test_synthetic_claim_fails(good: Cases, claim: str, mutate: Callable[[Cases], None]) -> None:
    cases = dict(good)
    mutate(cases)
    verdicts = {v.claim: v for v in _evaluate(cases)}
    v = verdicts[claim]
    assert not v.holds
    assert v.verdict == "does not hold"
    failed = [c for c in v.checks if not c.passed]
    assert failed
    assert v.explanation.startswith(f"Does not hold: {len(failed)} of {len(v.checks)}")
    assert failed[0].name in v.explanation


def test_mutation_only_breaks_what_it_touches(good: Cases) -> None:
    cases = dict(good)
    _acc_spike(cases)
    assert _verdicts(cases) == {f"C{i}": i != 6 for i in range(1, 9)}
    cases = dict(good)
    _b_not_highest_vertical_900(cases)  # B loses its lead: C4's "similar" still holds
    assert _verdicts(cases) == {f"C{i}": i != 5 for i in range(1, 9)}


def test_delay_recovers_subsample_lag() -> None:
    t = np.arange(3000) / FS
    u = _profile(1)
    lag = 0.2037
    front, rear = u(80 * t), u(80 * (t - lag))
    got = delay(t, front, rear, 1.0)
    assert got.lag_s == pytest.approx(lag, abs=2e-3)
    assert got.correlation > 0.99
    back = delay(t, rear, front, 1.0)  # the other way round: negative lag
    assert back.lag_s == pytest.approx(-lag, abs=2e-3)


def test_dominant_period_and_slow_oscillation() -> None:
    t = np.arange(1, 10001) / FS
    assert dominant_period_s(t, np.sin(2 * np.pi * 0.5 * t), 10.0) == pytest.approx(2.0)
    fast = np.sin(2 * np.pi * 1.0 * t)
    slow = np.sin(2 * np.pi * t / 12.0)
    assert slow_oscillation(t, fast, SLOW_BAND).share < 0.05
    so = slow_oscillation(t, fast + 0.5 * slow, SLOW_BAND)
    assert so.share == pytest.approx(0.25 / 1.25, abs=0.03)  # power share of the 12 s part
    assert so.period_s == pytest.approx(12.0, rel=0.1)
    assert math.isnan(slow_oscillation(t[:1500], fast[:1500], SLOW_BAND).share)  # 5 s after onset


def test_verdict_logic_edge_cases(good: Cases) -> None:
    assert not make_verdict("C0", "nothing", []).holds
    nan_check = Check("x", math.nan, "> 0", False)
    v = make_verdict("C0", "s", [nan_check])
    assert not v.holds and "NaN" in v.explanation
    assert v.as_dict()["checks"][0]["value"] is None  # valid JSON, no NaN
    cases = dict(good)
    del cases[("B", 600)]
    with pytest.raises(ValueError, match="missing"):
        _evaluate(cases)
    with pytest.raises(ValueError, match="spacing"):
        evaluate_claims(good, -1.0)
    assert bogie_rms_mm(good[("A", 300)], "vertical") == pytest.approx(2.5, rel=0.05)


def test_run_reproduction_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "repro"
    messages: list[str] = []
    res = run_reproduction(out, duration_s=12, irregularity="fra6", progress=messages.append,
                           slow_duration_s=12, period_duration_s=12, seeds=(0,),
                           variants=False)
    assert messages
    for name in FIGURES.values():
        p = out / name
        data = p.read_bytes()
        assert len(data) > 1000
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(res["figures"]) == set(FIGURES)
    report = (out / "report.md").read_text()
    for i in range(1, 9):
        assert f"### C{i}: " in report
    for name in FIGURES.values():
        assert f"]({name})" in report  # relative links
    assert "Table 2" in report and "Table 3" in report and "(†)" in report
    assert "fra6" in report and "force law" in report
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["cases"]) == 9
    assert [c["claim"] for c in summary["claims"]] == [f"C{i}" for i in range(1, 9)]
    assert set(res["verdicts"].values()) <= {"holds", "does not hold"}
    assert res["holds"] == {c["claim"]: c["holds"] for c in summary["claims"]}
    for c in summary["claims"]:
        assert (f"### {c['claim']}: {c['verdict']}") in report
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]  # atomic writes


def test_run_reproduction_rejects_bad_irregularity(tmp_path: Path) -> None:
    with pytest.raises(ConfigError):
        run_reproduction(tmp_path, duration_s=2, irregularity="no-such-preset", progress=None)
    assert not list(tmp_path.glob("*.png"))
