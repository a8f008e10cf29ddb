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

ENV_YAML = load_yaml(config_dir() / "env.yaml")
RW = ENV_YAML["reward"]
#: C_max from configs/env.yaml by the documented formula (not the code's cost_bound)
C_MAX = ((RW["vertical_weight"] + RW["lateral_weight"])
         * math.log1p((RW["acc_max_m_s2"] / RW["acc_scale_m_s2"]) ** 2)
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
    for name in ("passive", "uniform", "ppo", "sac"):
        venv = CapsuleEDSVectorEnv(num_envs=n, **kw)
        venv.reset(seed=[3] * n)
        total = np.zeros(n)
        for _ in range(venv.batch.steps_per_episode):
            if name == "passive":
                a = np.zeros((n, 6))
            elif name == "uniform":
                a = rng.uniform(-1, 1, (n, 6))
            elif name == "ppo":
                a = np.clip(rng.normal(0.0, 1.0, (n, 6)), -1, 1)
            else:
                a = np.tanh(rng.normal(0.0, 1.0, (n, 6)))
            _, r, te, tr, _ = venv.step(a.astype(np.float32))
            assert not te.any(), f"{name}: an episode ended within 10 s"
            total += C_MAX * (1.0 - r)
        costs[name] = float(total.mean())
    for name in ("uniform", "ppo", "sac"):
        assert costs[name] <= 10 * costs["passive"], costs


def test_a_policy_trained_with_other_settings_is_refused(tmp_path: Any) -> None:
    """A policy records the env settings it was trained with; loading it into an env whose
    actuator limits or control rate differ (or, with ``check_reward``, whose reward
    differs) ends with a one-line error naming the setting (the shipped policies of before
    this task were trained at 0.5 / 0.25 kN, and the default env now has 0.3 kN)."""
    import json

    from stable_baselines3 import SAC

    from capsule_gym.control.policy import PolicyController
    from capsule_gym.control.policy_format import policy_meta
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


@pytest.mark.long  # ~2.5 min of SAC updates
def test_a_short_sb3_run_on_the_defaults_improves_on_passive(tmp_path: Any) -> None:
    """SB3 SAC with ``configs/agents/sac.yml`` on the default env arguments (speed drawn in
    300-900 km/h), stopped after the first 50k of its 150k steps (its learning-rate
    schedule runs over the file's 150k): the deterministic policy cuts the RMS carbody
    acceleration, vertical and lateral, by at least 30 % against passive at 600 km/h on
    held-out seeds, and no episode ends early."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.callbacks import BaseCallback

    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.control.policy import PolicyController
    from capsule_gym.control.policy_format import policy_env_kwargs
    from capsule_gym.control.training import train
    from capsule_gym.envs.settings import make_settings

    class StopAt(BaseCallback):
        def _on_step(self) -> bool:
            return bool(self.model.num_timesteps < 50_000)

    run = train("sac", "A", tmp_path / "sac", progress_bar=False, eval_freq=10**9,
                checkpoint_freq=10**9, select=False, n_eval_episodes=1,
                extra_callbacks=[StopAt()])
    assert 50_000 <= json.loads((run / "meta.json").read_text())["trained_timesteps"] < 51_000
    kw = policy_env_kwargs(run, speed_kmh=600.0, duration_s=30.0)
    pol = PolicyController(run, make_settings(**kw))
    seeds = [910_000, 910_001]
    ms = run_episodes(pol.act, seeds, kw)
    base = run_episodes(lambda o: np.zeros((o.shape[0], 0)), seeds,
                        {**kw, "control": "passive"})
    assert not any(m.terminated for m in ms)
    for ax in ("vertical", "lateral"):
        got = np.mean([getattr(m, f"rms_acc_{ax}") for m in ms])
        ref = np.mean([getattr(m, f"rms_acc_{ax}") for m in base])
        assert got < 0.7 * ref, (ax, got, ref)
