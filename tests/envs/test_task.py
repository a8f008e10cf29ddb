"""The default task: ending an episode early never pays, standard exploration is benign,
mismatched policies are refused, and a short SB3 SAC run learns on the defaults."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from capsule_gym.config import ConfigError, config_dir, load_yaml
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools" / "measure"))
from adversaries import adversaries, adversary_actions  # noqa: E402
from measure_rewards import EXPLORATION  # noqa: E402

ENV_YAML = load_yaml(config_dir() / "env.yaml")
RW = ENV_YAML["reward"]
#: C_max from configs/env.yaml by the documented formula (not the code's cost_bound)
C_MAX = ((RW["vertical_weight"] + RW["lateral_weight"])
         * math.log1p((RW["acc_max_m_s2"] / RW["comfort_knee_m_s2"]) ** 2)
         + RW["force_weight"] + RW["stroke_weight"])


def _run(design: str, speed: float, duration: float
         ) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray, list[np.ndarray], int]:
    """Passive (row 0) and every adversary on the same guideway; returns names, returns,
    episode lengths, terminated flags, the per-step rewards and the episode length."""
    advs = adversaries(int(round(duration * 100)), 100.0)
    n = 1 + len(advs)
    venv = CapsuleEDSVectorEnv(num_envs=n, design=design, speed_kmh=speed,
                               duration_s=duration, coil_ripple=False)
    venv.reset(seed=[11] * n)
    steps = venv.batch.steps_per_episode
    ret = np.zeros(n)
    length = np.full(n, steps)
    term = np.zeros(n, dtype=bool)
    alive = np.ones(n, dtype=bool)
    per_step: list[np.ndarray] = []
    strokes = [np.zeros((n, 6)), np.zeros((n, 6))]
    for k in range(steps):
        a = adversary_actions(advs, k, strokes[-1] - strokes[-2])
        _, r, te, tr, info = venv.step(a.astype(np.float32))
        strokes = [strokes[-1], np.asarray(info["secondary_stroke_m"]).copy()]
        per_step.append(np.where(alive, r, np.nan))
        ret += np.where(alive, r, 0.0)
        for i in map(int, np.nonzero(alive & (te | tr))[0]):
            alive[i] = False
            length[i] = k + 1
            term[i] = bool(te[i])
        if not alive.any():
            break
    venv.close()
    names = ["passive"] + [nm for nm, *_ in advs]
    return names, ret, length, term, per_step, steps


@pytest.mark.parametrize("design", ["A", "B", "C"])
@pytest.mark.parametrize("speed", [300.0, 600.0, 900.0])
def test_ending_early_never_beats_passive(design: str, speed: float) -> None:
    """Every adversary that ends its episode scores below passive on the same guideway, and
    every per-step reward lies in [0, 1] (1 - cost / C_max), which is
    what makes ending early unprofitable for any policy (the env docstring's proof)."""
    names, ret, length, term, per_step, steps = _run(design, speed, 10.0)
    r = np.array(per_step)
    assert np.nanmin(r) >= 0.0 and np.nanmax(r) <= 1.0
    assert not term[0] and length[0] == steps
    assert term.sum() >= 3, f"only {term.sum()} adversaries reached a limit: the test is void"
    for i in np.nonzero(term)[0]:
        assert ret[i] < ret[0], f"{names[i]} ended at step {length[i]} and scored " \
                                f"{ret[i]:.1f} >= passive {ret[0]:.1f}"
        # the bound of the proof: what it earned while running, nothing after
        assert ret[i] <= length[i]


def test_standard_exploration_is_benign() -> None:
    """Uniform random actions, PPO's initial Gaussian (std 1, clipped) and SAC's initial
    tanh-Gaussian run 10 s on design A at 600 km/h without ending the episode, at a
    per-step cost (C_max (1 - reward)) of at most 10x passive's."""
    n = 4
    kw: dict[str, Any] = {"design": "A", "speed_kmh": 600.0, "duration_s": 10.0,
                          "coil_ripple": False}
    rng = np.random.default_rng(0)
    costs = {}
    for name in ("passive", *EXPLORATION):
        venv = CapsuleEDSVectorEnv(num_envs=n, **kw)
        venv.reset(seed=[3] * n)
        total = np.zeros(n)
        for _ in range(venv.batch.steps_per_episode):
            a = np.zeros((n, 6)) if name == "passive" else EXPLORATION[name](rng, (n, 6))
            _, r, te, tr, _ = venv.step(a.astype(np.float32))
            assert not te.any(), f"{name}: an episode ended within 10 s"
            total += C_MAX * (1.0 - r)
        costs[name] = float(total.mean())
    for name in EXPLORATION:
        assert costs[name] <= 10 * costs["passive"], costs


def test_a_policy_trained_with_other_settings_is_refused(tmp_path: Any) -> None:
    """A policy records the env settings it was trained with; loading it into an env whose
    actuator limits or control rate differ (or, with ``check_reward``, whose reward
    differs) ends with a one-line error naming the setting (the shipped policies of before
    this task were trained at 0.5 / 0.25 kN, and the default env now has 0.3 kN)."""
    import json

    from stable_baselines3 import SAC

    from capsule_gym.control.policy import PolicyController
    from capsule_gym.control.policy_env import policy_meta
    from capsule_gym.control.sb3_export import export_policy
    from capsule_gym.envs.sb3 import make_sb3_vec_env
    from capsule_gym.envs.settings import make_settings

    old = {"design": "A", "duration_s": 1.0,
           "config": {"env": {"actuator": {"vertical_force_max_kN": 0.5,
                                           "lateral_force_max_kN": 0.25}}}}
    venv = make_sb3_vec_env(num_envs=1, **old)
    model = SAC("MlpPolicy", venv, device="cpu", policy_kwargs={"net_arch": [8]})
    export_policy(model, None, tmp_path)
    meta = {"algo": "sac", **policy_meta(make_settings(**old), old)}
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    PolicyController(tmp_path, make_settings(**old))  # its own settings: accepted
    with pytest.raises(ConfigError, match=r"env\.actuator\.vertical_force_max_kN=0\.5"):
        PolicyController(tmp_path, make_settings(design="A", duration_s=1.0))
    other = {"design": "A", "duration_s": 1.0,
             "config": {"env": {**old["config"]["env"],
                                "reward": {"stroke_weight": 5.0}}}}
    with pytest.raises(ConfigError, match=r"env\.reward\.stroke_weight=20\.0"):
        PolicyController(tmp_path, make_settings(**other), check_reward=True)
    with pytest.raises(ConfigError, match=r"control_hz=100\.0"):
        PolicyController(tmp_path, make_settings(**{**old, "control_hz": 50.0}))


#: irregularity seeds of the training promise's check: no other test, tool, training or
#: tuning uses 970000-970001 (the benchmark's are 900000-, its vehicle draws 910000-)
PROMISE_SEEDS = (970_000, 970_001)


@pytest.mark.long  # ~2.5 min of SAC updates, as the 50k-step run it replaced
def test_the_readme_sac_command_improves_on_passive(tmp_path: Any) -> None:
    """The README's training promise, as a user runs it: ``capsule-gym train --algo sac
    --design A --timesteps 50000`` (``configs/agents/sac.yml``, its learning-rate schedule
    over those 50k steps; the evaluation at the end, ``best/`` = the final model), then
    ``capsule-gym evaluate`` on seeds nothing else uses (600 km/h, the paper guideway, the
    nominal vehicle, 30 s): the policy cuts passive's RMS carbody acceleration on both axes,
    vertical by at least 3 % and lateral by at least 8 % (measured: 7 % and 14 % on these
    seeds, docs/experiments.md, 2026-12-24), and no episode ends early."""
    pytest.importorskip("stable_baselines3")
    from capsule_gym.control.training import train
    from capsule_gym.studies.policy_eval import evaluate

    # the CLI's call (capsule_gym.cli.cmd_train) with its defaults, selection left out: with
    # one evaluation, at the end, best/ is the final model
    run = train("sac", "A", tmp_path / "sac", timesteps=50_000, progress_bar=False,
                eval_freq=50_000, checkpoint_freq=50_000, n_eval_episodes=1, select=False,
                log_every=0)
    assert json.loads((run / "meta.json").read_text())["trained_timesteps"] == 50_000
    res = evaluate(run, episodes=len(PROMISE_SEEDS), seed=PROMISE_SEEDS[0])
    assert [e["seed"] for e in res["episodes"]] == list(PROMISE_SEEDS)
    assert not any(e["terminated"] for e in res["episodes"])
    for ax, cut in (("vertical", 0.03), ("lateral", 0.08)):
        got = res["summary"][f"rms_{ax}_mm_s2"]["mean"]
        ref = res["passive"][f"rms_{ax}_mm_s2"]["mean"]
        assert got < (1 - cut) * ref, (ax, got, ref)
