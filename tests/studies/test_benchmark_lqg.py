"""The sensor-based LQG rows of the benchmark, and the information class of every row."""

from __future__ import annotations

import csv
from pathlib import Path

from capsule_gym.studies.benchmark import run_benchmark
from capsule_gym.studies.benchmark_spec import ORACLE, controller_label, row_class


def test_lqg_rows_run_and_are_not_oracle(tmp_path: Path) -> None:
    info = run_benchmark(tmp_path, designs=["A"], speeds=[600.0], n_seeds=2,
                         controllers=["passive", "lqr", "lqg", "robust_lqg"],
                         duration_s=2.0, scenarios=["paper"])
    rows = list(csv.DictReader((tmp_path / "benchmark.csv").open()))
    assert {r["controller"] for r in rows} == {"passive", "lqr", "lqg", "robust_lqg"}
    md = (tmp_path / "benchmark.md").read_text()
    assert "| lqr (privileged) | A | 600 |" in md
    assert "| lqg | A | 600 |" in md and "| robust_lqg | A | 600 |" in md
    table = info["tables"]["paper"]
    for c in ("lqg", "robust_lqg"):
        assert table[(c, "A", 600.0)]["terminated"] == 0
        assert table[(c, "A", 600.0)]["rms_acc_vertical"][0] < \
            table[("passive", "A", 600.0)]["rms_acc_vertical"][0]


def test_every_registry_row_has_the_class_of_what_it_reads() -> None:
    """Independent of the classing code: the rows the issue names as privileged (full-state
    readers), the sensor rows, the preview rows; passive reads nothing (the least class)."""
    from capsule_gym.control.registry import CONTROLLERS

    want = {"passive": "sensors", "skyhook": "sensors", "lqr": "privileged",
            "preview_lqr": "privileged", "policy": "privileged",
            "policy_preview": "privileged", "lqg": "sensors",
            "preview_lqg": "sensors_preview", "robust_lqr": "privileged",
            "robust_lqg": "sensors", "robust_preview_lqg": "sensors_preview",
            "sensor_policy": "sensors", "sensor_policy_preview": "sensors_preview",
            "known_lqg": "privileged", "known_preview_lqg": "privileged"}
    for spec in CONTROLLERS:
        if spec.name in want:
            assert row_class(spec.name) == want[spec.name], spec.name
    assert ORACLE == {c for c, k in want.items() if k == "privileged"}
    assert controller_label("policy") == "policy (privileged)"
    assert controller_label("skyhook") == "skyhook"


def test_a_registry_row_flagged_privileged_is_privileged(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """A row on the sensors that knows the vehicle (the known-vehicle LQG's kind) is
    privileged by the registry's flag alone."""
    import dataclasses

    from capsule_gym.control import registry
    from capsule_gym.studies import benchmark_spec

    known = dataclasses.replace(registry.BY_NAME["lqg"], name="known_x", privileged=True)
    monkeypatch.setitem(benchmark_spec._REG, "known_x", known)
    assert row_class("known_x") == "privileged" and row_class("lqg") == "sensors"


def test_a_custom_policy_is_classed_by_its_observation(tmp_path: Path) -> None:
    """A --policy row trained on `full` is privileged in the CSV and the tables (issue 33,
    item 4), one on `sensors` is `sensors`; both are learned."""
    from capsule_gym.control.policy_format import shipped_policy_dir

    pdir = shipped_policy_dir()
    run_benchmark(tmp_path, designs=["A"], speeds=[600.0], n_seeds=2,
                  controllers=["passive", "skyhook"], duration_s=0.5, scenarios=["paper"],
                  policies={"mine_full": pdir / "A",
                            "mine_sensors": f"{pdir / 'A_sensors'},{pdir / 'A_sensors'}"})
    rows = list(csv.DictReader((tmp_path / "benchmark.csv").open()))
    # the second path is the row's second training run: reported apart, the same policy
    # giving the same episodes; the verdict rows are the first run's
    first = [r for r in rows if r["controller"] == "mine_sensors" and not r["policy_run"]]
    second = [r for r in rows if r["controller"] == "mine_sensors" and r["policy_run"]]
    assert len(first) == len(second) == 2
    assert [r["rms_vertical_mm_s2"] for r in first] == [r["rms_vertical_mm_s2"] for r in second]
    cls = {r["controller"]: (r["information_class"], r["learned"]) for r in rows}
    assert cls["mine_full"] == ("privileged", "True")
    assert cls["mine_sensors"] == ("sensors", "True")
    md = (tmp_path / "benchmark.md").read_text()
    assert "| mine_full | privileged | yes | A | 600 |" in md
    assert "mine_sensors (sensors) beats every rival of class sensors or less" in md
    assert "| mine_sensors | A | 600 | first, " in md  # the table over training runs
