"""The benchmark in a tiny configuration: files, columns, statistics, targets."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control.evaluate import EpisodeMetrics
from capsule_gym.studies.benchmark import run_benchmark
from capsule_gym.studies.benchmark_report import ci95, targets
from capsule_gym.studies.benchmark_spec import CSV_COLUMNS, Row, sealed_seeds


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
    assert {int(r["seed"]) for r in rows} == set(sealed_seeds("guideway")[:2])
    cls = {r["controller"]: (r["information_class"], r["learned"]) for r in rows}
    assert cls == {"passive": ("sensors", "False"), "skyhook": ("sensors", "False"),
                   "lqr": ("privileged", "False"), "preview_lqr": ("privileged", "False")}
    md = (tmp_path / "benchmark.md").read_text()
    assert "## Scenario `paper`" in md and "## Scenario `rough`" in md
    assert "| lqr (privileged) | A | 600 |" in md and "±" in md
    assert "| lqr | privileged | no | A | 600 | 0/2 |" in md  # the verdict table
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
          if r["controller"] == "passive" and r["seed"] == rows[0]["seed"]}
    assert pr["rough"] > 3 * pr["paper"]


def _m(seed: int, v: float, lat: float, ended: bool = False) -> EpisodeMetrics:
    return EpisodeMetrics(seed, 600.0, 100, ended, "secondary_stroke_vertical" if ended
                          else "", v, lat, v, lat, 1.0, 1.0, 0.1, 0.1, 0.0)


def _rows(name: str, vert: list[float], lat: list[float], scenario: str = "paper",
          ended: tuple[int, ...] = ()) -> list[Row]:
    return [Row(name, "A", 600.0, _m(k, v, la, k in ended), scenario)
            for k, (v, la) in enumerate(zip(vert, lat, strict=True))]


BASE = [1.0e-3, 1.2e-3, 0.9e-3, 1.1e-3, 1.3e-3, 1.0e-3, 0.8e-3, 1.05e-3]


def _scaled(f: float, wobble: float = 0.0) -> list[float]:
    return [b * f * (1 + wobble * (-1) ** k) for k, b in enumerate(BASE)]


def test_targets_compare_each_learned_row_with_every_rival_of_its_class_or_less() -> None:
    """sensor_policy (sensors) is judged against skyhook and lqg (sensors), not against the
    full-state lqr or the preview LQG (more information), and passes only when it beats
    both; the privileged policy is judged against every row."""
    rows = (_rows("passive", _scaled(5), _scaled(5)) + _rows("skyhook", _scaled(2), _scaled(2))
            + _rows("lqg", _scaled(1.5), _scaled(1.5)) + _rows("lqr", _scaled(0.2), _scaled(0.2))
            + _rows("preview_lqg", _scaled(0.1), _scaled(0.1))
            + _rows("sensor_policy", _scaled(1.0), _scaled(1.0))
            + _rows("policy", _scaled(0.15), _scaled(0.15)))
    got = {n: (ok, t) for n, ok, t in targets(rows)}
    sp = "paper A 600 km/h: sensor_policy (sensors) beats every rival of class sensors or " \
         "less (mean, vertical and lateral)"
    assert got[sp][0] and got[sp][1].startswith("rivals: skyhook, lqg;")
    pol = "paper A 600 km/h: policy (privileged) beats every rival of class privileged or " \
          "less (mean, vertical and lateral)"
    assert not got[pol][0]  # the preview LQG (0.1) rides better than the policy (0.15)
    assert "rivals: skyhook, lqr, lqg, preview_lqg, sensor_policy;" in got[pol][1]
    assert "not beaten: preview_lqg" in got[pol][1]
    assert got["paper A 600 km/h: sensor_policy (sensors) ends no episode"][0]
    assert not any("passive (" in n or "lqg (" in n for n in got)  # classical rows: no target


def test_rows_without_a_learned_controller_have_no_targets() -> None:
    """Targets judge learned rows only: classical rows, however many, give none."""
    rows = (_rows("passive", _scaled(5), _scaled(5)) + _rows("skyhook", _scaled(2), _scaled(2))
            + _rows("lqg", _scaled(1.5), _scaled(1.5)))
    assert targets(rows) == []
    assert targets([]) == []


def test_a_target_is_met_by_the_interval_not_the_point_estimate() -> None:
    """A row 0.5 % better on average but +-5 % from seed to seed (paired) does not beat its
    rival: the ratio's interval reaches past 1; 10 % better with the same wobble does."""
    rival = _rows("skyhook", _scaled(1.0), _scaled(1.0))
    close = _rows("sensor_policy", _scaled(0.995, 0.05), _scaled(0.995, 0.05))
    clear = _rows("sensor_policy", _scaled(0.90, 0.05), _scaled(0.90, 0.05))
    name = "paper A 600 km/h: sensor_policy (sensors) beats every rival of class sensors or " \
           "less (mean, vertical and lateral)"
    point = sum(r.m.rms_acc_vertical for r in close) / sum(r.m.rms_acc_vertical for r in rival)
    assert point < 1.0
    assert not {n: ok for n, ok, _ in targets(rival + close)}[name]
    assert {n: ok for n, ok, _ in targets(rival + clear)}[name]


def test_ended_episodes_fail_the_targets_unless_the_rival_ended_them_too() -> None:
    name = "paper A 600 km/h: sensor_policy (sensors) beats every rival of class sensors or " \
           "less (mean, vertical and lateral)"
    ends = "paper A 600 km/h: sensor_policy (sensors) ends no episode"
    better = (_scaled(0.5), _scaled(0.5))
    rival = _rows("skyhook", _scaled(1.0), _scaled(1.0))
    got = {n: ok for n, ok, _ in targets(rival + _rows("sensor_policy", *better, ended=(3,)))}
    assert not got[ends] and not got[name]  # it ended a draw the rival ran through
    both = _rows("skyhook", _scaled(1.0), _scaled(1.0), ended=(3,))
    got = {n: ok for n, ok, _ in targets(both + _rows("sensor_policy", *better, ended=(3,)))}
    assert not got[ends] and got[name]  # the same draw ended both: compared on the others
    # the rival's endings do not stand in for the ride: compared on the seeds both completed
    worse = _rows("sensor_policy", _scaled(1.5), _scaled(1.5))
    assert not {n: ok for n, ok, _ in targets(both + worse)}[name]


def test_the_tail_is_judged_on_vehicle_draws() -> None:
    """On a vehicle-draw scenario the learned row must also beat the rival's tail (the mean of
    its worst 20 % of draws): better on the mean, worse on the worst draws, it fails there and
    passes the nominal scenario's mean-only target."""
    n = 30
    rival = [1e-3] * n
    mine = [0.7e-3] * (n - 6) + [1.4e-3] * 6  # mean 0.84 of the rival's, tail 1.4x
    for sc, met in (("paper", True), ("robust_paper", False)):
        rows = ([Row("skyhook", "A", 600.0, _m(k, v, v), sc) for k, v in enumerate(rival)]
                + [Row("sensor_policy", "A", 600.0, _m(k, v * (1 + 1e-3 * (k % 3)),
                                                       v * (1 + 1e-3 * (k % 3))), sc)
                   for k, v in enumerate(mine)])
        what = "mean and tail" if sc.startswith("robust") else "mean"
        name = (f"{sc} A 600 km/h: sensor_policy (sensors) beats every rival of class sensors "
                f"or less ({what}, vertical and lateral)")
        assert {n: ok for n, ok, _ in targets(rows)}[name] is met, sc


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


def test_the_charts_tell_every_row_and_class_apart(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """The benchmark's bar charts with all the registry's rows and a custom one: a distinct
    colour per row, the hatch of its class (privileged rows cross-hatched, sensor rows
    plain), a log scale, and the legend outside every axes (issue 33, item 7)."""
    from matplotlib.colors import to_rgba

    from capsule_gym.control.registry import NAMES
    from capsule_gym.studies import benchmark_plots as bp
    from capsule_gym.studies.benchmark_spec import row_class

    figs: list = []
    monkeypatch.setattr(bp, "save_figure", lambda fig, path: figs.append(fig))
    entry = {f"{p}_{ax}": (1e-3, 1e-4) for p in ("rms_acc", "iso_acc")
             for ax in ("vertical", "lateral")}
    names = [*NAMES, "mine"]
    table = {(c, "A", 600.0): entry for c in names}
    bp.plot(table, tmp_path, ["A"], [600.0], names, classes={"mine": "sensors"})
    assert len(figs) == 2
    want_hatch = {"sensors": "", "sensors_preview": "///", "privileged": "xxx"}
    for fig in figs:
        legend = fig.legends[0]
        fig.canvas.draw()
        right_of_axes = max(ax.get_window_extent().x1 for ax in fig.axes)
        assert legend.get_window_extent().x0 >= right_of_axes
        for ax in fig.axes:
            assert ax.get_yscale() == "log"
            bars = list(ax.patches)
            assert len(bars) == len(names)
            assert len({to_rgba(b.get_facecolor()) for b in bars}) == len(names)
            for b, c in zip(bars, names, strict=True):  # drawn in the rows' order
                cls = "sensors" if c == "mine" else row_class(c)
                assert (b.get_hatch() or "") == want_hatch[cls], c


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


@pytest.mark.skipif(not Path("/proc/self/environ").is_file(), reason="reads /proc (Linux)")
def test_benchmark_workers_start_with_their_share_of_blas_threads(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A spawned worker imports numpy (and so sizes OpenBLAS's pool) before its initializer
    runs: the thread limits must be in the environment it starts with (its
    /proc/self/environ, which later changes of os.environ do not touch), and the parent's
    environment is left as it was."""
    import os

    from capsule_gym.studies import benchmark

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        monkeypatch.delenv(var, raising=False)
    pool = benchmark._spawn_pool(2)
    try:
        start_env = pool.apply(Path("/proc/self/environ").read_bytes).split(b"\0")
    finally:
        pool.terminate()
        pool.join()
    want = benchmark.worker_threads(2)
    assert f"OPENBLAS_NUM_THREADS={want}".encode() in start_env
    assert f"OMP_NUM_THREADS={want}".encode() in start_env
    assert "OPENBLAS_NUM_THREADS" not in os.environ
