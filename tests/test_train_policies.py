"""agents/train_policies.py's bookkeeping, without training: which runs ``--keep-others``
keeps from an earlier summary, the refusal to ship a kept winner that is not the policy in
place, and the steps-to-50 % rule of the learning curves."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module() -> Any:
    spec = importlib.util.spec_from_file_location("train_policies",
                                                  ROOT / "agents" / "train_policies.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("train_policies", mod)
    spec.loader.exec_module(mod)
    return mod


TP = _module()


def _entry(rms: float) -> dict[str, Any]:
    return {"steps_to_50pct": 1000, "wall_s": 60.0, "final_rms": [rms, rms],
            "selected_rms": [rms, rms, 0], "selected": "checkpoint 1000",
            "curve": [{"steps": 0, "rms_vertical": rms, "rms_lateral": rms, "terminated": 0}]}


def test_keep_others_keeps_only_the_runs_not_trained_now(tmp_path: Path) -> None:
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"designs": {
        "A": {"runs": {"ppo": _entry(1e-3), "ppo_preview": _entry(2e-3), "sac": _entry(5e-3)}},
        "B": {"runs": {"ppo": _entry(3e-3)}}}}))
    trained = [{"design": "A", "algo": "sac", "observation": "full"}]
    kept = TP._kept_runs(summary, ["A"], trained)
    got = {(r["design"], r["algo"], r["observation"]): r for r in kept}
    assert set(got) == {("A", "ppo", "full"), ("A", "ppo", "full_preview")}  # not B, not sac
    assert all(r["kept"] and r["run"] is None for r in kept)
    assert got[("A", "ppo", "full_preview")]["best_rms"] == (2e-3, 2e-3, 0)
    with pytest.raises(SystemExit, match="not found"):
        TP._kept_runs(tmp_path / "missing.json", ["A"], trained)


def test_a_kept_winner_must_be_the_policy_in_place(tmp_path: Path) -> None:
    dst = tmp_path / "A"
    dst.mkdir()
    (dst / "meta.json").write_text(json.dumps({"algo": "ppo"}))
    TP._ship_or_keep({"run": None, "algo": "ppo"}, dst)  # already shipped: nothing to do
    with pytest.raises(SystemExit, match="kept winner sac is not the policy"):
        TP._ship_or_keep({"run": None, "algo": "sac"}, dst)


def test_the_winner_per_observation_has_the_lowest_rms_and_ended_no_episode() -> None:
    def run(algo: str, obs: str, v: float, lat: float, ended: int) -> dict[str, Any]:
        return {"algo": algo, "observation": obs, "best_rms": (v, lat, ended)}

    runs = [run("ppo", "full", 1.0, 1.0, 0), run("td3", "full", 0.5, 0.5, 1),  # td3 ended
            run("sac", "full", 0.9, 1.0, 0), run("ppo", "full_preview", 0.2, 0.2, 0),
            run("td3", "full_preview", 0.3, 0.05, 0)]
    assert TP._winner(runs, "full")["algo"] == "sac"
    assert TP._winner(runs, "full_preview")["algo"] == "td3"  # 0.35 < 0.4: the sum counts
    assert TP._winner(runs[:2][1:], "full") is None


def test_steps_to_half_needs_both_axes_and_no_episode_ended() -> None:
    passive = (4.0, 2.0, 0)
    curve = [{"steps": 10, "rms_vertical": 1.0, "rms_lateral": 1.5, "terminated": 0},  # lat
             {"steps": 20, "rms_vertical": 1.0, "rms_lateral": 0.9, "terminated": 1},  # ended
             {"steps": 30, "rms_vertical": 2.0, "rms_lateral": 1.0, "terminated": 0}]  # = half
    assert TP.steps_to_half(curve, passive) == 30
    assert TP.steps_to_half(curve[:2], passive) is None


def test_overrides_are_read_as_yaml_values_and_refused_with_ship() -> None:
    got = TP._overrides(["gamma=0.8", "learning_rate=3e-4", "lr2=lin_3e-4", "n=4"])
    assert got == {"gamma": 0.8, "learning_rate": 3e-4, "lr2": "lin_3e-4", "n": 4}
    with pytest.raises(SystemExit, match="KEY=VALUE"):
        TP._overrides(["gamma"])
    with pytest.raises(SystemExit):  # argparse's error, before any training
        TP.main(["--override", "gamma=0.8", "--ship"])
