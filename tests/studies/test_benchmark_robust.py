"""The benchmark's `robust` scenario: sealed vehicle draws, mean and worst draw, ended
episodes counted apart (never averaged in)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from capsule_gym.control.evaluate import EpisodeMetrics
from capsule_gym.envs.variation import variation_seeds
from capsule_gym.studies.benchmark import run_benchmark
from capsule_gym.studies.benchmark_report import robust_summary
from capsule_gym.studies.benchmark_spec import DEFAULT_SCENARIOS, Row, sealed_seeds


def test_robust_is_opt_in_and_runs_its_held_out_draws(tmp_path: Path) -> None:
    assert "robust" not in DEFAULT_SCENARIOS
    run_benchmark(tmp_path, designs=["A"], controllers=["passive"],
                  duration_s=0.2, coil_ripple=False, scenarios=["robust"])
    rows = list(csv.DictReader((tmp_path / "benchmark.csv").open()))
    seeds = sealed_seeds("vehicles")
    assert len(seeds) >= 30 and not set(seeds) & set(variation_seeds("validation"))
    assert {r["scenario"] for r in rows} == {"robust_paper", "robust_rough"}
    assert sorted({int(r["seed"]) for r in rows}) == seeds
    assert len(rows) == 2 * len(seeds)  # guideways x draws
    assert {r["speed_kmh"] for r in rows} == {"600.0"}
    md = (tmp_path / "benchmark.md").read_text()
    assert "## Scenario `robust_paper`" in md and "## Scenario `robust_rough`" in md
    assert f"| passive | sensors | no | A | 600 | 0/{len(seeds)} |" in md
    for part in ("robust_paper", "robust_rough"):
        assert (tmp_path / f"benchmark_{part}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the rough guideway is rougher than paper's on the same vehicles (the CSV's rows)
    pv = {sc: [float(r["rms_vertical_mm_s2"]) for r in rows
               if r["scenario"] == sc and r["controller"] == "passive"]
          for sc in ("robust_paper", "robust_rough")}
    assert sum(pv["robust_rough"]) > 2 * sum(pv["robust_paper"])


def _m(seed: int, v: float, lat: float, ended: bool = False, stroke: float = 0.1,
       force: float = 0.1) -> EpisodeMetrics:
    return EpisodeMetrics(seed, 600.0, 100, ended, "secondary_stroke_vertical" if ended
                          else "", v, lat, v, lat, 1.0, 1.0, force, stroke, 0.0)


def test_ended_episodes_are_counted_not_averaged() -> None:
    rows = [Row("lqr", "A", 600.0, _m(1, 1e-3, 2e-3), "robust_paper"),
            Row("lqr", "A", 600.0, _m(2, 3e-3, 1e-3), "robust_paper"),
            Row("lqr", "A", 600.0, _m(3, 50e-3, 40e-3, ended=True, stroke=1.0, force=0.3),
                "robust_paper"),
            Row("skyhook", "A", 600.0, _m(1, 2e-3, 2e-3, ended=True), "robust_paper")]
    s = robust_summary(rows)
    e = s[("lqr", "A", 600.0)]
    assert e["n"] == 3 and e["ended"] == 1 and e["seeds_ended"] == [3]
    assert e["rms_vertical_mean"] == 2e-3 and e["rms_vertical_worst"] == 3e-3
    assert e["rms_lateral_mean"] == 1.5e-3 and e["rms_lateral_worst"] == 2e-3
    assert e["stroke_use_max"] == 1.0 and e["peak_force_kN_max"] == 0.3  # ended included
    sky = s[("skyhook", "A", 600.0)]
    assert sky["ended"] == 1 and sky["rms_vertical_mean"] is None


def test_robust_chart_ties_the_tail_to_its_bar_and_keeps_the_endings_off_the_bars(
        tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Each tail marker sits on its bar's centre line; the n/N ended labels stand below the
    axes (in axes coordinates y < 0), so no bar, interval or marker is printed over."""
    from capsule_gym.studies import benchmark_plots as bp
    from capsule_gym.studies.benchmark_verdicts import verdict_stats

    rows = [Row(c, "A", 600.0, _m(k, f * (1 + 0.1 * k), f, ended=(c == "lqr" and k == 0)),
                "robust_paper")
            for c, f in (("passive", 3e-3), ("lqr", 1e-3), ("skyhook", 2e-3)) for k in range(5)]
    figs: list = []
    monkeypatch.setattr(bp, "save_figure", lambda fig, path: figs.append(fig))
    bp.plot_robust(verdict_stats(rows), tmp_path, ["A"], ["passive", "lqr", "skyhook"],
                   "robust_paper")
    for ax in figs[0].axes:
        centres = sorted(b.get_x() + b.get_width() / 2 for b in ax.patches)
        markers = sorted(float(line.get_xdata()[0]) for line in ax.lines
                         if line.get_marker() == "D")
        assert markers == pytest.approx(centres)
        labels = [t for t in ax.texts if t.get_text()]
        assert [t.get_text() for t in labels] == ["1/5"]
        assert labels[0].get_position()[1] < 0


def test_the_gap_closed_is_reported_when_the_known_vehicle_row_ran(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """With a (privileged, classical) known_lqg row, each row's share of the gap from
    robust_lqg to it: robust_lqg 2, known_lqg 1, a row at 1.5 closes half (by hand); without
    the row the column is absent."""
    import dataclasses

    from capsule_gym.control import registry
    from capsule_gym.studies import benchmark_spec
    from capsule_gym.studies.benchmark_verdicts import verdict_lines, verdict_stats

    known = dataclasses.replace(registry.BY_NAME["lqg"], name="known_lqg", privileged=True)
    monkeypatch.setitem(benchmark_spec._REG, "known_lqg", known)
    rows = [Row(c, "A", 600.0, _m(k, f * (1 + 0.05 * k), f * (1 + 0.05 * k)), "robust_paper")
            for c, f in (("robust_lqg", 2e-3), ("known_lqg", 1e-3), ("lqg", 1.5e-3))
            for k in range(6)]
    lines = verdict_lines(verdict_stats(rows), tail=True)
    assert "gap robust_lqg -> known_lqg closed" in lines[0]
    lqg = next(line for line in lines if line.startswith("| lqg |"))
    assert lqg.rstrip(" |").split("| ")[-1].startswith("0.50 [0.50, 0.50]; 0.50")
    known_row = next(line for line in lines if line.startswith("| known_lqg |"))
    assert "| privileged | no |" in known_row
    without = verdict_lines(verdict_stats([r for r in rows if r.controller != "known_lqg"]),
                            tail=True)
    assert "gap" not in without[0]
