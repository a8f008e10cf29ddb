"""The changed claim checks can see the effect they test, at the paper's size, on synthetic
signals with and without it; and the computations that class the misses agree with
independent references (the paper's Table 4 by hand, the guideway's band variance)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from capsule_gym.physics import core, layout
from capsule_gym.physics.guideway import band_variance, resolve_irregularity
from capsule_gym.studies.claims import evaluate_claims
from capsule_gym.studies.diagnosis import (
    CLASSES,
    Reason,
    base_excited_rms_m,
    beat_periods_s,
    family,
    levitation_stiffness_kN_m,
)
from capsule_gym.studies.diagnosis import reasons as reasons_of
from capsule_gym.studies.explained import check_key, pass_counts
from capsule_gym.studies.readings import (
    DESIGNS,
    FALL_OVER_RISE,
    PERIOD_RECORD_S,
    SPEEDS_KMH,
    WELCH_SEGMENT_S,
)
from capsule_gym.studies.signals import dominant_period_s
from capsule_gym.studies.simulate import SimResult

FS = 100.0
#: "somewhat shorter": Table 10's bounce against sway period, ~5 % apart (4.26 s / 4.55 s).
T_SHORT, T_LONG = 4.26, 4.55


def _narrow_band(period_s: float, duration_s: float, seed: int, zeta: float = 0.07
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Random response of a lightly damped mode (white noise through a 2nd-order filter)."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * FS)
    w = 2 * np.pi / period_s
    b, a = signal.bilinear([w * w], [1, 2 * zeta * w, w * w], fs=FS)
    x = signal.lfilter(b, a, rng.standard_normal(n + 6000))[6000:]  # settled
    return np.arange(1, n + 1) / FS, x


def test_period_estimator_orders_a_five_percent_difference() -> None:
    with_effect = without = 0
    for s in range(10):
        t, short = _narrow_band(T_SHORT, PERIOD_RECORD_S, s)
        _, long_ = _narrow_band(T_LONG, PERIOD_RECORD_S, 100 + s)
        tv, tl = (dominant_period_s(t, x, WELCH_SEGMENT_S) for x in (short, long_))
        with_effect += tv / tl < 1  # vertical shorter: the paper's order
        without += tl / tv < 1      # the order reversed: the check must fail
        assert tv == pytest.approx(T_SHORT, rel=0.05)
    assert with_effect == 10 and without == 0


def test_period_estimator_bins_cannot_split_the_periods_alone() -> None:
    # 10 s segments (0.1 Hz bins): both periods fall in the same bin, only the sub-bin
    # placement tells them apart; the 30 s segments' bins do it on their own
    t, x = _narrow_band(T_SHORT, PERIOD_RECORD_S, 3)
    f10 = 1 / dominant_period_s(t, x, 10.0)
    assert abs(f10 - 1 / T_SHORT) < 0.05
    assert abs(1 / T_SHORT - 1 / T_LONG) < 0.1 / 4  # a quarter of a 10 s-segment bin


def _cases(body_v: dict[int, float]) -> dict[tuple[str, int], SimResult]:
    t = np.arange(1, 3001) / FS
    rng = np.random.default_rng(0)
    out = {}
    for d in DESIGNS:
        for s in SPEEDS_KMH:
            q = 1e-3 * rng.standard_normal((t.size, 15))
            acc = np.zeros_like(q)
            zc = np.sin(2 * np.pi * t)
            acc[:, 2] = 1e-3 * body_v[s] * zc / np.sqrt(np.mean(zc * zc))
            acc[:, 5] = 1e-3 * np.sin(2 * np.pi * 0.5 * t)
            out[(d, s)] = SimResult(t, q, np.zeros_like(q), acc, {})
    return out


def _c7_vertical(body_v: dict[int, float]) -> list[bool]:
    c7 = evaluate_claims(_cases(body_v), 16.7)[6]
    return [c.passed for c in c7.checks if "vertical" in c.name]


def test_c7_reads_the_rise_and_fall_without_their_scale() -> None:
    # the paper's +0.6 / -0.65 mm/s^2 at two scales: both pass (scale-free reading)
    assert all(_c7_vertical({300: 3.0, 600: 3.6, 900: 2.95}))
    assert all(_c7_vertical({300: 30.0, 600: 36.0, 900: 29.5}))
    assert FALL_OVER_RISE == pytest.approx(0.65 / 0.6)
    # a rise and a further rise (the model's shape): rise passes, fall and ratio fail
    assert _c7_vertical({300: 3.0, 600: 3.6, 900: 5.4}) == [True, False, False] * 3
    # a fall three times the rise: the ratio is far from 1.08
    assert _c7_vertical({300: 3.0, 600: 3.6, 900: 1.8}) == [True, True, False] * 3


def test_stiffness_ranking_from_table_4_by_hand() -> None:
    k = levitation_stiffness_kN_m(900)  # 250 m/s
    assert k["A"] == pytest.approx(264.4 * math.exp(-14.22 / 250), rel=1e-9)
    assert k["A"] == pytest.approx(249.8, abs=0.1)
    assert k["B"] == pytest.approx(353.6, abs=0.2)
    assert k["C"] == pytest.approx(357.4, abs=0.1)
    assert k["A"] < k["B"] < k["C"]


def test_single_mass_is_the_guideway_when_rigid_and_bounded_by_sqrt2() -> None:
    spec = resolve_irregularity("paper")
    # a very stiff, damped mass follows the guideway: its RMS is the band's RMS
    rigid = base_excited_rms_m(spec, "lateral", 300, 1e4, 0.7)
    assert rigid == pytest.approx(math.sqrt(band_variance(spec, "lateral")), rel=1e-3)
    # doubling the speed with the mode fixed: at most ~sqrt(2) on an Omega^-2 spectrum
    for zeta in (0.005, 0.05):
        r = (base_excited_rms_m(spec, "lateral", 600, 3.0, zeta)
             / base_excited_rms_m(spec, "lateral", 300, 3.0, zeta))
        assert 1.0 < r < 1.5


def test_beats_families_and_reasons() -> None:
    assert beat_periods_s({"a": 0.5, "b": 0.5 + 1 / 12})["a/b"] == pytest.approx(12.0)
    assert family("C5", "900 km/h bogie vertical RMS B / max(A, C) (B highest)") \
        == "C5_B_highest"
    assert family("C1", "A 300 km/h vertical correlation after alignment") is None
    with pytest.raises(ValueError, match="kind"):
        Reason("a guess", "text")
    assert len(CLASSES) == 3


def test_pass_counts_over_seeds() -> None:
    per_seed = {s: evaluate_claims(_cases({300: 3.0, 600: 3.6, 900: 2.95 + s}), 16.7)
                for s in range(3)}
    counts = pass_counts(per_seed)
    key = check_key("C7", "A carbody vertical acc RMS change 600->900 km/h (mm/s^2)")
    assert counts[key] == 1  # only seed 0 falls from 600 to 900 km/h


def test_every_miss_gets_a_class_and_predictions_are_counted_apart() -> None:
    from capsule_gym.studies.diagnosis import UNDETERMINED
    from capsule_gym.studies.explained import misses_section, seeds_section, summary_section

    # seed 0: the model's shape (rise, rise); seed 1: the paper's (rise, fall)
    per_seed = {0: evaluate_claims(_cases({300: 3.0, 600: 3.6, 900: 5.4}), 16.7),
                1: evaluate_claims(_cases({300: 3.0, 600: 3.6, 900: 2.95}), 16.7)}
    why = {"C7_vertical": Reason(UNDETERMINED, "the guideway decides")}
    text = "\n".join(misses_section(per_seed, why))
    assert "C7_vertical" in text and "the guideway decides" in text
    # the fall passes on one of two seeds: decided by the realisation
    assert "the realisation decides (1 of 2 seeds pass)" in text
    table = "\n".join(seeds_section(per_seed))
    assert "Passes over 2 seeds" in table and "prediction" in table
    summary = "\n".join(summary_section(per_seed, why))
    assert "| C7 | does not hold | 0/2 |" in summary
    assert f"{UNDETERMINED} (C7_vertical)" in summary


def test_reasons_of_the_shipped_model() -> None:
    from capsule_gym.physics.linear import modes
    from capsule_gym.physics.params import load_model_config
    from capsule_gym.studies.explained import VARIANTS

    spec = resolve_irregularity("paper")
    cfgs = {d: load_model_config(d) for d in DESIGNS}
    tabs = {(d, s): modes(cfgs[d], s) for d in DESIGNS for s in SPEEDS_KMH}
    h0 = load_model_config("A", VARIANTS[1].config)
    why = reasons_of(spec, cfgs, tabs, {s: modes(h0, s) for s in (300, 900)})
    assert set(why) == {"C3_lateral", "C5_B_highest", "C6_period", "C6_slow", "C7_vertical",
                        "C7_lateral", "C7_A_highest"}
    assert all(r.kind in CLASSES for r in why.values())
    assert "249.8" in why["C5_B_highest"].text
    assert "3000 m" in why["C6_slow"].text  # 12 s at 250 m/s
    for v in VARIANTS:  # every variant is a valid config
        load_model_config("B", v.config)


def test_run_reproduction_rejects_bad_seeds(tmp_path: Path) -> None:
    from capsule_gym.studies.reproduce import run_reproduction

    with pytest.raises(ValueError, match="seeds"):
        run_reproduction(tmp_path, duration_s=2, seeds=[-1], progress=None)
    assert not list(tmp_path.glob("*.png"))


def _c3_significantly(lateral_600_factor: float) -> list[bool]:
    """C3's lateral-over-vertical checks when the lateral RMS grows by the factor and the
    vertical by 1.2 from 300 to 600 km/h."""
    cases = _cases({300: 3.0, 600: 3.6, 900: 2.95})
    for d in DESIGNS:
        base = cases[(d, 300)].q
        q = cases[(d, 600)].q.copy()
        for col in (core.ZF, layout.ZR):
            q[:, col] = 1.2 * base[:, col]
        for col in (core.YF, layout.YR):
            q[:, col] = lateral_600_factor * base[:, col]
        r = cases[(d, 600)]
        cases[(d, 600)] = SimResult(r.t, q, r.dq, r.acc, {})
    c3 = evaluate_claims(cases, 16.7)[2]
    return [c.passed for c in c3.checks if "over vertical" in c.name]


def test_c3_lateral_growth_against_the_vertical() -> None:
    assert _c3_significantly(1.3) == [True] * 3   # lateral grows more: "significantly"
    assert _c3_significantly(1.2) == [False] * 3  # the same growth: not
    assert _c3_significantly(1.1) == [False] * 3
