"""The sensor-based LQG rows of the benchmark, and the oracle label of full-state rows."""

from __future__ import annotations

import csv
from pathlib import Path

from capsule_gym.studies.benchmark import run_benchmark
from capsule_gym.studies.benchmark_spec import ORACLE, controller_label


def test_lqg_rows_run_and_are_not_oracle(tmp_path: Path) -> None:
    info = run_benchmark(tmp_path, designs=["A"], speeds=[600.0], n_seeds=2,
                         controllers=["passive", "lqr", "lqg", "robust_lqg"],
                         duration_s=2.0, scenarios=["paper"])
    rows = list(csv.DictReader((tmp_path / "benchmark.csv").open()))
    assert {r["controller"] for r in rows} == {"passive", "lqr", "lqg", "robust_lqg"}
    md = (tmp_path / "benchmark.md").read_text()
    assert "| lqr (oracle) | A | 600 |" in md
    assert "| lqg | A | 600 |" in md and "| robust_lqg | A | 600 |" in md
    table = info["tables"]["paper"]
    for c in ("lqg", "robust_lqg"):
        assert table[(c, "A", 600.0)]["terminated"] == 0
        assert table[(c, "A", 600.0)]["rms_acc_vertical"][0] < \
            table[("passive", "A", 600.0)]["rms_acc_vertical"][0]


def test_oracle_label_is_for_full_state_readers() -> None:
    from capsule_gym.control.registry import CONTROLLERS

    for spec in CONTROLLERS:
        if spec.name != "passive" and spec.observation is not None:
            assert (spec.name in ORACLE) == spec.observation.startswith("full"), spec.name
    assert "lqr" in ORACLE and "lqg" not in ORACLE and "passive" not in ORACLE
    assert controller_label("policy") == "policy (oracle)"
    assert controller_label("skyhook") == "skyhook"
