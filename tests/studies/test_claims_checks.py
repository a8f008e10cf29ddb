"""The claim checks can see: C6's slow-oscillation detector on signals with and without a
12 s oscillation, and the bookkeeping of what each check can tell (calibrated, by
construction, repeats)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from capsule_gym.studies.claims import evaluate_claims
from capsule_gym.studies.readings import (
    DESIGNS,
    SLOW_BAND,
    SLOW_RECORD_S,
    SLOW_SHARE_MIN,
    SPEEDS_KMH,
)
from capsule_gym.studies.signals import band_share, slow_oscillation
from capsule_gym.studies.simulate import SimResult
from capsule_gym.studies.verdicts import BASES, CALIBRATED, CONSTRUCTION, REPEAT, Check, tally

FS = 100.0


def _t(duration_s: float = SLOW_RECORD_S) -> np.ndarray:
    return np.arange(1, int(duration_s * FS) + 1) / FS


def _noise(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal(n)


def test_band_share_of_a_two_tone_mix() -> None:
    t = _t()
    # equal amplitudes: half the power is the 12 s tone, half the 1 s tone
    x = np.sin(2 * np.pi * t / 12.0) + np.sin(2 * np.pi * t)
    share, period = band_share(t[t > 10], x[t > 10], 8.0, 16.0)
    assert share == pytest.approx(0.5, abs=0.03)
    assert period == pytest.approx(12.0, rel=0.1)


def test_amplitude_modulated_carrier_is_seen() -> None:
    t = _t()
    # a 1 Hz oscillation whose amplitude swells and fades with a 12 s period: its RMS in
    # the 8-16 s band is ~0 (no slow component), its envelope is all 12 s
    x = (1.0 + 0.6 * np.sin(2 * np.pi * t / 12.0)) * np.sin(2 * np.pi * 1.0 * t)
    x = x + 0.05 * _noise(t.size)
    so = slow_oscillation(t, x, SLOW_BAND)
    assert so.direct < 0.05
    assert so.kind == "envelope"
    assert so.share > 0.8 and so.share >= SLOW_SHARE_MIN
    assert so.period_s == pytest.approx(12.0, rel=0.1)


def test_beat_of_two_close_modes_is_seen() -> None:
    t = _t()
    # 0.5 Hz and 0.5 + 1/12 Hz: they beat with a 12 s period
    x = np.sin(2 * np.pi * 0.5 * t) + 0.8 * np.sin(2 * np.pi * (0.5 + 1 / 12) * t + 1.0)
    so = slow_oscillation(t, x, SLOW_BAND)
    assert so.kind == "envelope" and so.share >= SLOW_SHARE_MIN
    assert so.period_s == pytest.approx(12.0, rel=0.1)


def test_slow_sway_is_seen_directly() -> None:
    t = _t()
    x = np.sin(2 * np.pi * t / 11.0) + 0.3 * np.sin(2 * np.pi * 1.3 * t)
    so = slow_oscillation(t, x, SLOW_BAND)
    assert so.kind == "direct" and so.share > 0.8
    assert so.period_s == pytest.approx(11.0, rel=0.1)


@pytest.mark.parametrize("signal", ["steady", "noise", "fast_beat"])
def test_no_slow_oscillation_is_not_seen(signal: str) -> None:
    t = _t()
    if signal == "steady":  # constant amplitude carrier plus a little noise
        x = np.sin(2 * np.pi * 0.8 * t) + 0.05 * _noise(t.size, 1)
    elif signal == "noise":  # broadband random acceleration
        x = _noise(t.size, 2)
    else:  # a beat, but with a 2 s period (outside 8-16 s)
        x = np.sin(2 * np.pi * 1.0 * t) + np.sin(2 * np.pi * 1.5 * t)
    so = slow_oscillation(t, x, SLOW_BAND)
    assert so.share < SLOW_SHARE_MIN, so


def test_short_record_cannot_show_a_12_s_period() -> None:
    t = _t(30.0)  # 20 s after the onset: under two cycles of 16 s
    x = (1.0 + 0.6 * np.sin(2 * np.pi * t / 12.0)) * np.sin(2 * np.pi * t)
    so = slow_oscillation(t, x, SLOW_BAND)
    assert math.isnan(so.share) and so.kind == ""


def _run(t: np.ndarray, rng: np.random.Generator, slow: bool = False) -> SimResult:
    q = np.zeros((t.size, 15))
    acc = np.zeros_like(q)
    for col in range(15):
        q[:, col] = 1e-3 * rng.standard_normal(t.size)
    env = 1.0 + 0.7 * np.sin(2 * np.pi * t / 12.0) if slow else 1.0
    acc[:, 2] = 1e-3 * env * np.sin(2 * np.pi * t)
    acc[:, 5] = 1e-3 * env * np.sin(2 * np.pi * 0.6 * t)
    return SimResult(t, q, np.zeros_like(q), acc, {})


def _c6_slow_checks(slow_records: dict[str, SimResult] | None,
                    cases: dict[tuple[str, int], SimResult]) -> list[Check]:
    c6 = evaluate_claims(cases, 16.7, slow_records)[5]
    return [c for c in c6.checks if "envelope" in c.name]


def test_c6_slow_check_reads_the_long_records() -> None:
    rng = np.random.default_rng(5)
    cases = {(d, s): _run(_t(30.0), rng) for d in DESIGNS for s in SPEEDS_KMH}
    with_slow = _c6_slow_checks({d: _run(_t(), rng, slow=True) for d in DESIGNS}, cases)
    without = _c6_slow_checks({d: _run(_t(), rng) for d in DESIGNS}, cases)
    short = _c6_slow_checks(None, cases)  # the 30 s runs: not measurable
    assert len(with_slow) == len(without) == len(short) == 2 * len(DESIGNS)
    assert all(c.passed for c in with_slow)
    assert not any(c.passed for c in without)
    assert all(math.isnan(c.value) and not c.passed for c in short)
    with pytest.raises(ValueError, match="slow"):
        evaluate_claims(cases, 16.7, {"A": cases[("A", 900)]})


def test_bases_and_counts() -> None:
    rng = np.random.default_rng(6)
    cases = {(d, s): _run(_t(30.0), rng) for d in DESIGNS for s in SPEEDS_KMH}
    verdicts = evaluate_claims(cases, 16.7)
    by = {v.claim: v for v in verdicts}
    # the envelopes the guideway is fitted to: 3 bogie peaks (C2), 6 acceleration peaks (C6)
    assert [c.basis for c in by["C2"].checks].count(CALIBRATED) == 3
    assert [c.basis for c in by["C6"].checks].count(CALIBRATED) == 6
    # the 0.2 s lags the bogie spacing was derived from: 3 designs x 2 directions
    assert [c.basis for c in by["C1"].checks].count(CONSTRUCTION) == 6
    assert all(c.basis == REPEAT for c in by["C8"].checks)
    # each repeat is the same number as a C5 / C7 check (else it is not a repeat)
    others = [c.value for k in ("C5", "C7") for c in by[k].checks]
    for c in by["C8"].checks:
        assert any(math.isclose(c.value, o, rel_tol=1e-12) for o in others), c.name
    counts = tally(verdicts)
    n = sum(len(v.checks) for v in verdicts)
    assert counts["all"][1] == n
    assert counts["unique"][1] == n - len(by["C8"].checks)
    assert sum(counts[b][1] for b in BASES) == n
    assert counts["claims"] == (sum(v.holds for v in verdicts), 8)
    passed = sum(c.passed for v in verdicts for c in v.checks)
    assert counts["all"][0] == passed
    with pytest.raises(ValueError, match="basis"):
        Check("x", 1.0, "> 0", True, basis="guess")
