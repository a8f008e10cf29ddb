"""The benchmark in a tiny configuration: files, columns, statistics, targets."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from capsule_gym.config import ConfigError
from capsule_gym.studies.benchmark import run_benchmark
from capsule_gym.studies.benchmark_report import ci95, targets
from capsule_gym.studies.benchmark_spec import CSV_COLUMNS


def test_tiny_benchmark(tmp_path: Path) -> None:
    info = run_benchmark(tmp_path, designs=["A"], speeds=[600.0], n_seeds=2,
                         controllers=["passive", "skyhook", "lqr", "preview_lqr"],
                         duration_s=2.0, coil_ripple=False)
    rows = list(csv.DictReader((tmp_path / "benchmark.csv").open()))
    assert len(rows) == 2 * 4 * 2  # scenarios x controllers x seeds (one speed each)
    assert set(CSV_COLUMNS) <= set(rows[0])
    for col in ("scenario", "controller", "design", "speed_kmh", "seed", "rms_vertical_mm_s2",
                "rms_lateral_mm_s2"):
        assert col in rows[0]
    assert {r["scenario"] for r in rows} == {"paper", "rough"}
    assert {r["controller"] for r in rows} == {"passive", "skyhook", "lqr", "preview_lqr"}
    assert {r["seed"] for r in rows} == {"900000", "900001"}
    md = (tmp_path / "benchmark.md").read_text()
    assert "## Scenario `paper`" in md and "## Scenario `rough`" in md
    assert "| lqr (oracle) | A | 600 |" in md and "±" in md
    for sc in ("paper", "rough"):
        for png in (f"benchmark_rms_{sc}.png", f"benchmark_iso_{sc}.png"):
            assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for sc in ("paper", "rough"):
        table = info["tables"][sc]
        assert table[("lqr", "A", 600.0)]["rms_acc_vertical"][0] < \
            table[("passive", "A", 600.0)]["rms_acc_vertical"][0]
    # the rough guideway is rougher: passive RMS several times paper's (independent of
    # the code path: the two rows of the CSV)
    pr = {r["scenario"]: float(r["rms_vertical_mm_s2"]) for r in rows
          if r["controller"] == "passive" and r["seed"] == "900000"}
    assert pr["rough"] > 3 * pr["paper"]


def test_targets_are_computed_from_the_table() -> None:
    """Each target compares the two controllers' RMS as the issue states it (strict beat,
    or within the factor), per cell, and reports the numbers."""
    def cell(v: float, lat: float) -> dict[str, object]:
        return {"rms_acc_vertical": (v, 0.0), "rms_acc_lateral": (lat, 0.0)}

    paper = {("passive", "A", 600.0): cell(5e-3, 4e-3),
             ("skyhook", "A", 600.0): cell(1e-3, 1e-3),
             ("lqr", "A", 600.0): cell(0.5e-3, 0.3e-3),
             ("policy", "A", 600.0): cell(0.6e-3, 0.9e-3),
             ("policy_preview", "A", 600.0): cell(0.4e-3, 0.2e-3)}
    rough = {("lqr", "A", 600.0): cell(9e-3, 5e-3), ("policy", "A", 600.0): cell(8e-3, 6e-3)}
    got = {name: ok for name, ok, _ in targets({"paper": paper, "rough": rough})}
    assert got == {
        "paper A 600 km/h: policy beats skyhook (vertical and lateral)": True,
        "paper A 600 km/h: policy within 1.25x of the LQR (vertical and lateral)": False,
        "paper A 600 km/h: learned policy with preview beats the LQR without preview": True,
        "rough A 600 km/h: policy beats the LQR (vertical and lateral)": False,
    }


def test_sensor_policy_targets_count_ended_episodes() -> None:
    """The sensor-based policy's nominal targets: it must end no episode, and a rival that
    ended one is beaten by a policy that ended none whatever the RMS of its partial runs."""
    def cell(v: float, lat: float, ended: int = 0) -> dict[str, object]:
        return {"rms_acc_vertical": (v, 0.0), "rms_acc_lateral": (lat, 0.0), "terminated": ended,
                "n": 5}

    sp = "sensor_policy"
    paper = {("skyhook", "A", 300.0): cell(1e-3, 1e-3), (sp, "A", 300.0): cell(0.9e-3, 0.8e-3),
             ("skyhook", "A", 600.0): cell(1e-3, 1e-3), (sp, "A", 600.0): cell(0.9e-3, 0.8e-3, 1)}
    rough = {("lqg", "A", 600.0): cell(4e-3, 2e-3, 5), (sp, "A", 600.0): cell(6e-3, 3e-3)}
    got = {name: ok for name, ok, _ in targets({"paper": paper, "rough": rough})}
    assert got == {
        f"paper A 300 km/h: {sp} ends no episode and beats skyhook (vertical and lateral)": True,
        f"paper A 600 km/h: {sp} ends no episode and beats skyhook (vertical and lateral)": False,
        f"rough A 600 km/h: {sp} ends no episode and beats lqg (vertical and lateral)": True,
    }


def test_ci95_matches_student_t() -> None:
    m, h = ci95([1.0, 2.0, 3.0])
    assert m == pytest.approx(2.0)
    assert h == pytest.approx(4.302653 * 1.0 / 3 ** 0.5, rel=1e-5)


def test_bad_benchmark_input(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="design"):
        run_benchmark(tmp_path, designs=["Q"])
    with pytest.raises(ConfigError, match="controllers: 'pid' is not known"):
        run_benchmark(tmp_path, designs=["A"], speeds=[600.0], n_seeds=2,
                      controllers=["pid"], duration_s=1.0)
    with pytest.raises(ConfigError, match="scenarios: 'moon' is not known"):
        run_benchmark(tmp_path, designs=["A"], scenarios=["moon"])
    with pytest.raises(ConfigError, match="no shipped policy for design A"):
        run_benchmark(tmp_path, designs=["A"], speeds=[600.0], n_seeds=2,
                      controllers=["policy"], duration_s=1.0, policy_dir=tmp_path)


def test_the_default_rows_leave_the_variation_tuned_controllers_to_the_robust_scenario(
        ) -> None:
    """A run of the nominal-vehicle scenarios leaves out exactly the controllers whose
    gains are the variation-tuned ones (the ``robust_*`` fields of the tuned gains) and the
    privileged ones (told the vehicle's draw); a run
    with a varied-vehicle scenario runs every controller, so that the robust targets have
    their rivals; the MPC rows are opt-in in both (a QP per vehicle per step)."""
    from capsule_gym.control.mpc import MPCController
    from capsule_gym.control.registry import CONTROLLERS as REGISTRY
    from capsule_gym.studies.benchmark_spec import CONTROLLERS, default_controllers

    nominal = default_controllers(["paper", "rough"])
    # the MPC rows (a QP per step, their class or its ``robust`` constructor) are opt-in
    # in every scenario
    made_by = {c.name: getattr(c.make, "__self__", c.make) for c in REGISTRY}
    slow = {n for n, k in made_by.items() if isinstance(k, type)
            and issubclass(k, MPCController)}
    assert slow == {"mpc", "robust_mpc", "preview_mpc", "robust_preview_mpc"}
    tuned = {c.name for c in REGISTRY if any(g.startswith("robust_") for g in c.gains)} - slow
    assert tuned == {"robust_lqr", "robust_lqg", "robust_preview_lqg"}
    # and the privileged references, which on the nominal vehicle are its designs
    privileged = {c.name for c in REGISTRY if c.privileged}
    assert privileged == {"known_lqg", "known_preview_lqg"}
    assert set(CONTROLLERS) - set(nominal) == tuned | privileged | slow
    assert list(nominal) == [c for c in CONTROLLERS
                             if c not in tuned | privileged | slow]  # the table's order
    for scenarios in (["robust"], ["paper", "robust"], ["robust_rough"]):
        assert default_controllers(scenarios) == tuple(c for c in CONTROLLERS
                                                       if c not in slow)


def test_rows_do_not_depend_on_the_number_of_processes(tmp_path: Path) -> None:
    """The cells spread over spawned worker processes give the very rows (bytes of the CSV)
    they give in this process, in the same order."""
    kw = dict(designs=["A"], speeds=[600.0], n_seeds=2, controllers=["passive", "lqr"],
              duration_s=0.5, scenarios=["paper", "rough"])
    run_benchmark(tmp_path / "one", jobs=1, **kw)
    run_benchmark(tmp_path / "two", jobs=2, **kw)
    one = (tmp_path / "one" / "benchmark.csv").read_bytes()
    assert one == (tmp_path / "two" / "benchmark.csv").read_bytes()
    assert one.count(b"\n") == 1 + 2 * 2 * 2


def test_jobs_must_be_a_positive_integer(tmp_path: Path) -> None:
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ConfigError, match="jobs: must be a positive integer"):
            run_benchmark(tmp_path, designs=["A"], speeds=[600.0], n_seeds=2,
                          controllers=["passive"], duration_s=0.5, jobs=bad)


def test_every_controller_of_a_figure_has_its_own_colour(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    """The benchmark's bar charts with all 19 controllers: 19 distinct bar colours (the
    RMS and ISO figures took matplotlib's 10-colour cycle, which repeats)."""
    from matplotlib.colors import to_rgba

    from capsule_gym.control.registry import NAMES
    from capsule_gym.studies import benchmark_report as br

    assert len(NAMES) == 19
    figs: list = []
    monkeypatch.setattr(br, "save_figure", lambda fig, path: figs.append(fig))
    entry = {f"{p}_{ax}": (1e-3, 1e-4) for p in ("rms_acc", "iso_acc")
             for ax in ("vertical", "lateral")}
    table = {(c, "A", 600.0): entry for c in NAMES}
    br.plot(table, tmp_path, ["A"], [600.0], list(NAMES))
    assert len(figs) == 2
    for fig in figs:
        for ax in fig.axes:
            colours = {to_rgba(p.get_facecolor()) for p in ax.patches}
            assert len(colours) == len(NAMES), len(colours)


def test_a_failed_cell_keeps_the_finished_ones(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """A cell that raises mid-run (here every 300 km/h cell's episodes) used to lose every
    finished cell: now the files hold the finished cells' rows, the failed cell is named in
    one line (benchmark.md, benchmark.json, the command's stderr) and the command exits 1.
    The 600 km/h rows are those of a benchmark run at 600 km/h alone."""
    import json

    from capsule_gym.cli import main
    from capsule_gym.studies import benchmark

    real = benchmark.run_episodes

    def diverges_at_300(act, seeds, kw, **more):  # type: ignore[no-untyped-def]
        if kw["speed_kmh"] == 300.0:
            raise FloatingPointError("the integrator diverged\nsecond line")
        return real(act, seeds, kw, **more)

    monkeypatch.setattr(benchmark, "run_episodes", diverges_at_300)
    common = ["--designs", "A", "--episodes", "2", "--controllers", "passive",
              "--scenarios", "paper", "--duration-s", "0.5", "--jobs", "1"]
    assert main(["benchmark", *common, "--speeds-kmh", "300,600",
                 "--out", str(tmp_path / "both")]) == 1
    err = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert err == ["capsule-gym benchmark: error: cell paper passive A 300 km/h: "
                   "FloatingPointError: the integrator diverged"]
    assert main(["benchmark", *common, "--speeds-kmh", "600",
                 "--out", str(tmp_path / "600")]) == 0
    got, want = ((tmp_path / f / "benchmark.csv").read_text().splitlines()
                 for f in ("both", "600"))
    assert got == want and len(got) == 3  # header and the 2 episodes at 600 km/h
    md = (tmp_path / "both" / "benchmark.md").read_text()
    assert "**failed cell** (no rows): paper passive A 300 km/h: FloatingPointError" in md
    assert json.loads((tmp_path / "both" / "benchmark.json").read_text())["failed_cells"] \
        == [err[0].split("cell ", 1)[1]]


def test_one_step_episodes_leave_benchmark_json_strict(tmp_path: Path) -> None:
    """Episodes ended at their first step (a 1 um magnet-gap limit) crashed the benchmark;
    now it writes its files, Sperling's Wz null in benchmark.json (strict JSON: no NaN) and
    the reason in benchmark.md."""
    import json
    import math

    run_benchmark(tmp_path, designs=["A"], speeds=[600.0], n_seeds=2,
                  controllers=["passive"], duration_s=0.5, scenarios=["paper"],
                  config={"env": {"limits": {"magnet_vertical_m": 1e-6}}})

    def strict(text: str) -> float:
        raise ValueError(f"{text} in benchmark.json")

    data = json.loads((tmp_path / "benchmark.json").read_text(), parse_constant=strict)
    rows = list(csv.DictReader((tmp_path / "benchmark.csv").open()))
    assert [r["steps"] for r in rows] == ["1", "1"]
    assert all(math.isnan(float(r["sperling_wz_vertical"])) for r in rows)
    assert float(rows[0]["rms_vertical_mm_s2"]) > 0
    assert "null" in json.dumps(data)
    assert "Sperling's Wz needs at least 2 samples" in (tmp_path / "benchmark.md").read_text()
