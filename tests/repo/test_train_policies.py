"""tools/regenerate/train_policies.py's bookkeeping, without training: which runs ``--keep-others``
keeps from an earlier summary, the refusal to ship a kept winner that is not the policy in
place, and the steps-to-50 % rule of the learning curves."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _module() -> Any:
    path = ROOT / "tools" / "regenerate" / "train_policies.py"
    spec = importlib.util.spec_from_file_location("train_policies", path)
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
    kept = TP._kept_runs(summary, ["A"], trained, tmp_path)
    got = {(r["design"], r["algo"], r["observation"]): r for r in kept}
    assert set(got) == {("A", "ppo", "full"), ("A", "ppo", "full_preview")}  # not B, not sac
    assert all(r["kept"] and r["run"] is None for r in kept)
    assert got[("A", "ppo", "full_preview")]["best_rms"] == (2e-3, 2e-3, 0)
    with pytest.raises(SystemExit, match="not found"):
        TP._kept_runs(tmp_path / "missing.json", ["A"], trained, tmp_path)


def test_a_kept_winner_must_be_the_policy_in_place(tmp_path: Path) -> None:
    dst = tmp_path / "A"
    dst.mkdir()
    (dst / "meta.json").write_text(json.dumps({"algo": "ppo"}))
    TP._ship_or_keep({"run": None, "algo": "ppo"}, dst)  # already shipped: nothing to do
    with pytest.raises(SystemExit, match="kept winner sac is not the policy"):
        TP._ship_or_keep({"run": None, "algo": "sac"}, dst)
    with pytest.raises(SystemExit, match="kept winner td3_residual is not the policy"):
        (dst / "meta.json").write_text(json.dumps({"algo": "td3"}))  # a plain TD3
        TP._ship_or_keep({"run": None, "algo": "td3_residual"}, dst)
    (dst / "meta.json").write_text(json.dumps({"algo": "td3", "residual": {}}))
    TP._ship_or_keep({"run": None, "algo": "td3_residual"}, dst)


def test_the_winner_has_the_lowest_worst_ratio_to_the_lqr_on_both_guideways() -> None:
    lev = {"lqr": (1.0, 0.5, 0), "lqr_rough": (4.0, 2.0, 0)}

    def run(algo: str, obs: str, paper: tuple[float, float, int],
            rough: tuple[float, float, int] | None) -> dict[str, Any]:
        return {"algo": algo, "observation": obs, "best_rms": paper, "best_rms_rough": rough}

    runs = [run("td3", "full", (0.2, 0.1, 0), (12.0, 6.0, 0)),        # ratios .2 .2 3 3
            run("td3_residual", "full", (0.5, 0.3, 0), (3.6, 1.8, 0)),  # worst 0.9
            run("sac", "full", (0.1, 0.05, 0), (2.0, 1.0, 1)),          # ended on rough
            run("ppo", "full", (0.1, 0.05, 0), None),                   # not evaluated
            run("td3", "full_preview", (0.1, 0.1, 0), (8.0, 2.0, 0)),   # worst 2.0
            run("ppo", "full_preview", (0.6, 0.2, 0), (6.0, 3.0, 0))]   # worst 1.5
    assert TP.score(runs[1], lev) == pytest.approx(0.9)
    assert TP.score(runs[0], lev) == pytest.approx(3.0)
    assert TP.score(runs[2], lev) is None and TP.score(runs[3], lev) is None
    assert TP._winner(runs, "full", lev)["algo"] == "td3_residual"
    assert TP._winner(runs, "full_preview", lev)["algo"] == "ppo"
    assert TP._winner(runs[2:4], "full", lev) is None


def test_a_kept_run_is_scored_on_rough_from_its_folder_or_not_at_all(tmp_path: Path) -> None:
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"designs": {"A": {"runs": {
        "td3_residual": {**_entry(1e-3), "selected_rms_rough": [3e-3, 1e-3, 0]},
        "sac": _entry(5e-3)}}}}))
    kept = {r["algo"]: r for r in TP._kept_runs(summary, ["A"], [], tmp_path / "runs")}
    assert kept["td3_residual"]["observation"] == "full"  # not read as a preview run
    assert kept["td3_residual"]["best_rms_rough"] == (3e-3, 1e-3, 0)
    assert kept["sac"]["best_rms_rough"] is None  # no folder left to evaluate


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
    with pytest.raises(SystemExit):  # the LQR base needs the full observation
        TP.main(["--preview-algo", "td3_residual"])
    with pytest.raises(SystemExit):  # and the preview LQR the preview
        TP.main(["--algos", "td3_residual_preview"])


def test_every_algorithm_has_its_hyperparameter_file() -> None:
    for algo in TP.ALGOS:
        assert (ROOT / "configs" / "agents" / f"{algo}.yml").is_file(), algo
        assert TP.ALGO_OF[algo] in ("sac", "td3", "ppo") and algo in TP.EVERY
