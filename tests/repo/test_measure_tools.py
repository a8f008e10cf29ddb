"""Helpers of the measurement and tuning scripts (``tools/``) on constructed inputs.

The gap damper of ``tools/measure/magnet_gap_limit.py`` must average the magnet gaps under
each actuator in the actuators' order (front left, front right, rear left, rear right): the
reference here is the core's secondary strokes, which are in that order (the actuators act
on them), on bogie motions for which a bogie side's mean gap and its stroke are equal
(heave) or proportional (roll, magnet over secondary half track).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from capsule_gym.envs.settings import make_settings
from capsule_gym.physics import core, layout
from capsule_gym.physics.model import param_row

ROOT = Path(__file__).resolve().parents[2]


def _tool(rel: str) -> Any:
    path = ROOT / rel
    name = path.stem
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, mod)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("motion", ["heave", "roll"])
def test_the_gap_damper_reads_the_gaps_under_each_actuator(motion: str) -> None:
    """The bogies heave (roll) by different amounts: each bogie side's mean gap is minus its
    stroke (times magnet / secondary half track for roll), actuator by actuator (the first
    version swapped front right and rear left)."""
    mgl = _tool("tools/measure/magnet_gap_limit.py")
    p = param_row(make_settings(design="A", speed_kmh=600.0).model, 600.0, coil_ripple=False)
    states = np.zeros((1, core.NS))
    if motion == "heave":
        states[0, core.ZF], states[0, layout.ZR] = 1e-3, 3e-3
        ratio = 1.0
    else:
        states[0, core.RF], states[0, layout.RR] = 1e-3, -3e-3
        ratio = p[core.P_BM] / p[core.P_BS]
    exc = np.zeros((1, core.NPOS, 5))
    gz, gy = np.zeros((1, 2 * core.NPOS)), np.zeros((1, core.NPOS))
    sv, sl = np.zeros((1, 4)), np.zeros((1, 2))
    core.sense(states, p[None, :], exc, gz, gy, sv, sl)
    vertical, lateral = mgl.bogie_side_gaps(gz, gy)
    assert np.abs(sv).min() > 1e-5  # four distinct, nonzero strokes
    np.testing.assert_allclose(vertical, -ratio * sv, rtol=1e-9, atol=1e-12)
    assert lateral.shape == (1, 2)


def test_reward_ranking_recomputes_the_envs_reward() -> None:
    """``tools/measure/reward_ranking.py`` recomputes a reward variant from its per-interval
    record: with force and magnet-gap weights it is the reward the env itself returns under
    that variant (the force term was recovered as 0 / 0 once the default force weight was
    0, and the gap term was left out), and the force record has no NaN while running."""
    rr = _tool("tools/measure/reward_ranking.py")
    variant = {"force_weight": 0.5, "gap_weight": 20.0, "stroke_free_fraction": 0.0}
    r = rr.record("skyhook", "A", "paper", [3, 4], duration_s=1.0,
                  config={"env": {"reward": variant}})
    rec = r["rec"]
    assert not np.isnan(rec["force"][0]).any() and rec["force"].max() > 0.0
    assert rec["gap"].max() > 0.0
    want = float(np.nanmean(rec["reward"]))
    assert rr.reward_per_step(rec, variant) == pytest.approx(want, rel=1e-9, abs=1e-12)
    # configs/env.yaml's reward (force weight 0): the force term is still recorded
    rec0 = rr.record("skyhook", "A", "paper", [3], duration_s=0.5)["rec"]
    assert not np.isnan(rec0["force"]).any() and rec0["force"].max() > 0.0
    assert rr.reward_per_step(rec0, {}) == pytest.approx(float(np.nanmean(rec0["reward"])),
                                                         rel=1e-9, abs=1e-12)


def _regenerate(name: str) -> Any:
    """A script of tools/regenerate/ (its folder on sys.path, as when it runs)."""
    folder = str(ROOT / "tools" / "regenerate")
    if folder not in sys.path:
        sys.path.insert(0, folder)
    return _tool(f"tools/regenerate/{name}.py")


def _ep(seed: int, ended: bool, v: float = 1e-3, lat: float = 1e-3) -> Any:
    from types import SimpleNamespace

    return SimpleNamespace(seed=seed, terminated=ended, rms_acc_vertical=v,
                           rms_acc_lateral=lat)


def test_tuning_scores_when_every_episode_of_a_guideway_ends() -> None:
    """The tuning scores and summaries of tune_classical.py and tune_lqg.py on a guideway
    where every episode ends (they raised on max() of nothing, or scored inf / inf = NaN,
    which no comparison orders): a guideway without a passive reference is left out, a
    candidate that ends what passive runs scores inf."""
    td = _regenerate("tuning_draws")
    tc, tl = _regenerate("tune_classical"), _regenerate("tune_lqg")
    ref = {"paper": [_ep(1, False, 2e-3, 4e-3), _ep(2, False, 1e-3, 1e-3)],
           "german-low": [_ep(1, True), _ep(2, True)]}
    runs = {"paper": [_ep(1, False, 1e-3, 1e-3), _ep(2, False, 0.5e-3, 2e-3)],
            "german-low": [_ep(1, True), _ep(2, True)]}
    assert tc._sky_score(runs, ref, "vertical") == pytest.approx(0.5)
    assert tc._sky_score(runs, ref, "lateral") == pytest.approx(0.5)
    extra, ratio = tl._draw_score(runs, ref)
    assert extra == 0 and ratio == pytest.approx((0.25e-6 + 4e-6) / (4e-6 + 16e-6))
    assert "german-low: all 2 ended" in td.draw_summary(runs)
    # the candidate ends a paper draw passive runs: inf (not NaN), and counted
    worse = {**runs, "paper": [_ep(1, True), _ep(2, True)]}
    assert tc._sky_score(worse, ref, "vertical") == float("inf")
    assert tl._draw_score(worse, ref) == (2, float("inf"))
    # no guideway with a passive reference: no comparison (as passive), never NaN
    none = {"paper": ref["german-low"], "german-low": ref["german-low"]}
    assert tl._draw_score(none, none) == (0, 1.0)
    assert td.draw_summary(none) == "paper: all 2 ended; german-low: all 2 ended"


def test_tune_lqg_header_is_the_files() -> None:
    """configs/controllers.yaml's header lines of the LQG entries are tune_lqg.py's."""
    tl = _regenerate("tune_lqg")
    lines = (ROOT / "configs" / "controllers.yaml").read_text().splitlines()
    for key in tl.KEYS:
        assert tl.HEADER[key] in lines, key


def test_sensor_policy_evaluation_runs_the_recorded_base(tmp_path: Path,
                                                         monkeypatch: Any) -> None:
    """train_sensor_policies.py's evaluation runs the policy's base with the gains its
    meta.json records (it built the base from the current configs/controllers.yaml): a
    shipped sensor policy whose record has other gains than the file's."""
    import json
    import shutil

    from capsule_gym.control import evaluate as ev
    from capsule_gym.control.controllers import load_gains

    tsp = _regenerate("train_sensor_policies")
    best = tmp_path / "best"
    shutil.copytree(ROOT / "policies" / "A_sensors", best)
    meta = json.loads((best / "meta.json").read_text())
    assert meta["residual"]["controller"] == "skyhook"
    c_file = load_gains("A").skyhook.c_vertical_N_s_m
    meta["residual"]["weights"]["c_vertical_N_s_m"] = 3.0 * c_file
    (best / "meta.json").write_text(json.dumps(meta))
    seen: list[float] = []

    def fake_run_episodes(act: Any, seeds: Any, kw: Any, reset: Any = None) -> list[Any]:
        owner = getattr(act, "__self__", None)
        if getattr(owner, "name", None) == "skyhook":
            seen.append(owner.gains.c_vertical_N_s_m)
        return []

    monkeypatch.setattr(ev, "run_episodes", fake_run_episodes)
    out = tsp.evaluate(best, "A")
    assert out["base"] == "skyhook"
    assert seen and all(c == 3.0 * c_file for c in seen), seen


def test_the_pilot_window_holds_the_last_frames_in_order() -> None:
    """``tools/measure/adaptive_pilot.py``'s history: after each push the features are the
    last ``window`` frames, oldest first, each its observation and the action that led to
    it, then the base's action; a reset restarts only the vehicles it names, with their
    first frame and no past action (written out here frame by frame)."""
    ap = _tool("tools/measure/adaptive_pilot.py")
    h = ap.History(n=2, window=3, obs_dim=2, act_dim=1)
    obs = [np.array([[10.0 * t, 1.0], [10.0 * t + 5, 2.0]]) for t in range(5)]
    act = [np.array([[100.0 + t], [200.0 + t]]) for t in range(5)]
    h.reset(obs[0])
    for t in range(1, 5):
        h.push(obs[t], act[t - 1])
    base = np.array([[-1.0], [-2.0]])
    for i in range(2):
        want = np.concatenate([obs[2][i], act[1][i], obs[3][i], act[2][i], obs[4][i],
                               act[3][i], base[i]])
        np.testing.assert_array_equal(h.features(base)[i], want)
    assert h.size == 3 * 3 + 1
    h.reset(obs[0], np.array([False, True]))
    np.testing.assert_array_equal(h.features(base)[1],
                                  np.concatenate([obs[0][1], [0.0]] * 3 + [base[1]]))
    np.testing.assert_array_equal(h.features(base)[0][:3], np.concatenate([obs[2][0],
                                                                            act[1][0]]))


def test_the_pilot_paired_ratio_is_the_geometric_mean_over_draws_both_ran() -> None:
    """``paired_ratio``: a row at 2x and 0.5x its reference on two draws has geometric mean
    ratio 1 (an arithmetic mean would say 1.25); a draw either row ended is left out."""
    ap = _tool("tools/measure/adaptive_pilot.py")
    ref = [{"seed": s, "ended": e, "vertical": 1.0} for s, e in ((1, False), (2, False),
                                                                  (3, True))]
    row = [{"seed": 1, "ended": False, "vertical": 2.0},
           {"seed": 2, "ended": False, "vertical": 0.5},
           {"seed": 3, "ended": False, "vertical": 9.0}]
    out = ap.paired_ratio(row, ref, "vertical")
    assert out["pairs"] == 2 and out["lower_on"] == 1
    assert abs(out["ratio"] - 1.0) < 1e-12
    assert 0.5 - 1e-12 <= out["ci95"][0] <= 1.0 <= out["ci95"][1] <= 2.0 + 1e-12


def test_the_shipped_adaptive_verdicts_are_what_their_command_writes(tmp_path: Path) -> None:
    """``results/adaptive/verdicts.md`` is what ``tools/measure/adaptive_verdicts.py`` writes
    from the committed benchmark files (seeded bootstrap): a README or note that quotes it
    quotes a measurement, not an edit."""
    tool = _tool("tools/measure/adaptive_verdicts.py")
    out = tmp_path / "verdicts.md"
    assert tool.main(["--out", str(out)]) == 0
    shipped = (ROOT / "results" / "adaptive" / "verdicts.md").read_text().splitlines()
    mine = out.read_text().splitlines()
    assert mine[3:] == shipped[3:]  # line 3 names the command, with this run's --out


def test_the_saturation_diagnosis_runs_on_a_shipped_policy() -> None:
    """``tools/measure/diagnose_saturation.py`` on one episode: the LQR's row is its own
    reference (ratio 1), the LQR rebuilt from its tuned weights by ``--lqr-weights`` gives
    the same row, all controllers are reported, and a bad episode count is refused in one
    line before any work."""
    import subprocess

    from capsule_gym.control.controllers import load_gains

    script = str(ROOT / "tools" / "measure" / "diagnose_saturation.py")
    tuned = load_gains("A").lqr
    same = f"{tuned.force_weight:g}:{tuned.stroke_weight:g}"  # the LQR by another route
    out = subprocess.run([sys.executable, script, "--design", "A", "--episodes", "1",
                          "--lqr-weights", same], capture_output=True, text=True,
                         check=True).stdout
    rows = {line.split("|")[1].strip(): line for line in out.splitlines()
            if line.startswith("| ") and "controller" not in line}
    variant = f"lqr, force {tuned.force_weight:g}, stroke {tuned.stroke_weight:g}"
    assert set(rows) == {"lqr", "policy", "policy, LQR's lateral", "policy, LQR's vertical",
                         variant}
    assert "| 1.000 / 1.000 |" in rows["lqr"]
    assert rows[variant].split("|")[2:4] == rows["lqr"].split("|")[2:4]
    assert "of the intervals" in out and "of it in those intervals" in out
    bad = subprocess.run([sys.executable, script, "--design", "A", "--episodes", "0"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--episodes: must be a positive integer" in bad.stderr
