"""The env ids: CapsuleEDS-v1 (the current one, ENV_ID) with the reward that ranks like the
benchmark's RMS, and CapsuleEDS-v0 kept registered with its logarithmic reward.

The expected rewards are written here from the documented formulas and values
(docs/reward.md, docs/env.md), not read from configs/: the interval mean squares come from
probe envs whose reward is the mean square itself, and the strokes and forces from ``info``.
"""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from _reward_formulas import mean_square_cost

import capsule_gym
from capsule_gym import ENV_ID, OLD_ENV_IDS
from capsule_gym.config import ConfigError
from capsule_gym.control.hyperparams import load_hyperparams
from capsule_gym.envs.versions import version_config

V0 = "CapsuleEDS-v0"
KW = {"duration_s": 1.0, "coil_ripple": False}
ACTIONS = np.array([[0.5, -0.25, 0.1, 0.75, -0.6, 0.3], [-0.8, 0.9, 0.2, -0.4, 1.0, -1.0],
                    [0.0, 0.3, -0.7, 0.6, 0.2, 0.8], [1.0, 1.0, -1.0, -1.0, 0.5, -0.5]],
                   dtype=np.float32)
F_MAX_N = 300.0        # both actuators' limit, 0.3 kN
STROKE_LIMIT_M = 0.05  # vertical and lateral


def _make(env_id: str, **kw: object) -> gym.Env:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make(env_id, **{**KW, **kw})


def _v1_cost(ms_v: float, ms_l: float, force: np.ndarray, ratio: float) -> float:
    """v1: mean_square comfort with the knee a_ref = 5 mm/s^2, a_max = 0.1 m/s^2, no force
    term, w_s = 20 on the strokes above half their limit."""
    def c(ms: float) -> float:
        return mean_square_cost(ms, a_ref=5e-3, a_max=0.1)
    stroke = min((max(ratio - 0.5, 0.0) / 0.5) ** 2, 1.0)
    return c(ms_v) + c(ms_l) + 20.0 * stroke


def _v0_cost(ms_v: float, ms_l: float, force: np.ndarray, ratio: float) -> float:
    """v0: log(1 + ms / a_ref^2), a_ref = 0.2 mm/s^2, a_max = 0.1 m/s^2, w_f = 0.5 on the
    mean of (F / F_max)^2, w_s = 20 on (stroke / limit)^2 from zero."""
    def c(ms: float) -> float:
        return math.log1p(min(ms, 0.1 ** 2) / 2e-4 ** 2)
    f = float(np.mean(np.minimum((force / F_MAX_N) ** 2, 1.0)))
    return c(ms_v) + c(ms_l) + 0.5 * f + 20.0 * min(ratio ** 2, 1.0)


C_MAX = {ENV_ID: 2 * (1 + math.log((0.1 / 5e-3) ** 2)) + 0.0 + 20.0,
         V0: 2 * math.log1p((0.1 / 2e-4) ** 2) + 0.5 + 20.0}
COST = {ENV_ID: _v1_cost, V0: _v0_cost}


def _rollout(env: gym.Env) -> list[tuple[float, dict]]:
    """Steps from a constructed state: the carbody 30 mm sideways and 20 mm down (0.6 and
    0.4 of the stroke limits), the seeded actions after."""
    env.reset(seed=5)
    env.unwrapped.batch.fleet.states[0, [2, 5]] = [-0.02, 0.03]
    return [(float(r), info) for r, info in
            ((s[1], s[4]) for s in (env.step(a) for a in ACTIONS))]


@pytest.mark.parametrize("env_id", [ENV_ID, V0])
def test_reward_is_the_documented_formula(env_id: str) -> None:
    """Each step's reward is 1 - cost / C_max with the id's documented cost, from the
    interval mean squares (probe envs: reward = 1 - ms of one axis) and the strokes and
    applied forces in ``info``; the trajectory is the same under either id."""
    probe = {"comfort_form": "mean_square", "comfort_knee_m_s2": 1.0, "acc_max_m_s2": 1.0,
             "force_weight": 0.0, "stroke_weight": 0.0, "stroke_free_fraction": 0.0}
    ms = {ax: [1.0 - r for r, _ in _rollout(_make(ENV_ID, config={"env": {"reward": {
        **probe, "vertical_weight": float(ax == "v"), "lateral_weight": float(ax == "l")}}}))]
        for ax in ("v", "l")}
    steps = _rollout(_make(env_id))
    ratios = []
    for k, (r, info) in enumerate(steps):
        ratio = float(np.max(np.abs(info["secondary_stroke_m"]))) / STROKE_LIMIT_M
        ratios.append(ratio)
        cost = COST[env_id](ms["v"][k], ms["l"][k], info["actuator_force_N"], ratio)
        assert r == pytest.approx(1.0 - cost / C_MAX[env_id], rel=1e-9, abs=1e-12), k
    assert max(ratios) > 0.55 and max(ms["v"]) > 0.0 and max(ms["l"]) > 0.0  # terms not void
    other = _rollout(_make(V0 if env_id == ENV_ID else ENV_ID))
    for (_, a), (_, b) in zip(steps, other, strict=True):
        np.testing.assert_array_equal(a["secondary_stroke_m"], b["secondary_stroke_m"])


def test_ids_registered_single_and_vector() -> None:
    for env_id in (ENV_ID, *OLD_ENV_IDS):
        assert gym.spec(env_id).vector_entry_point is not None
        env = _make(env_id)
        env.reset(seed=0)
        assert np.isfinite(env.step(env.action_space.sample())[1])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            venv = gym.make_vec(env_id, num_envs=2, **KW)
        venv.reset(seed=0)
        _, r, *_ = venv.step(np.zeros(venv.action_space.shape, dtype=np.float32))
        assert r.shape == (2,) and np.isfinite(r).all()
        form = {ENV_ID: "mean_square", V0: "log"}[env_id]
        assert venv.unwrapped.batch.settings.env.reward.comfort_form == form
        venv.close()


def test_old_id_warns_in_one_line_and_the_current_one_does_not() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym.make(V0, **KW)
    msgs = [str(w.message) for w in caught if issubclass(w.category, DeprecationWarning)]
    assert len(msgs) == 1 and "out of date" in msgs[0] and "\n" not in msgs[0], msgs
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym.make(ENV_ID, **KW)
    assert not [w for w in caught if "out of date" in str(w.message)]


def test_old_id_merges_a_config_over_its_reward() -> None:
    """A config given to v0 changes only what it sets: the rest stays v0's reward."""
    env = _make(V0, config={"env": {"reward": {"stroke_weight": 10.0},
                                    "actuator": {"bandwidth_hz": 0.0}}})
    rew = env.unwrapped.settings.env.reward
    assert (rew.comfort_form, rew.comfort_knee_m_s2, rew.force_weight, rew.stroke_weight) == (
        "log", 2e-4, 0.5, 10.0)
    assert env.unwrapped.settings.env.actuator.bandwidth_hz == 0.0
    with pytest.raises(ConfigError, match="older id"):
        version_config(ENV_ID, None)


def test_hyperparameter_file_of_the_old_id_trains_on_its_reward(tmp_path) -> None:
    """A file keyed CapsuleEDS-v0 (as the privileged policies' was before they were retrained
    on v1: here td3_residual.yml's entry under the old key, without its training knee) gets
    v0's reward under its env_kwargs; a file with two ids is refused."""
    from pathlib import Path

    from capsule_gym.envs.settings import make_settings

    root = Path(capsule_gym.__file__).resolve().parents[1]
    text = (root / "configs" / "agents" / "td3_residual.yml").read_text()
    assert f"{ENV_ID}:" in text
    old_file = tmp_path / "td3_residual_v0.yml"
    old_file.write_text("\n".join(line for line in text.replace(f"{ENV_ID}:", f"{V0}:")
                                   .splitlines() if "config:" not in line) + "\n")
    hp = load_hyperparams("td3", old_file)
    rew = make_settings(**hp["env_kwargs"]).env.reward
    assert (rew.comfort_form, rew.force_weight, rew.stroke_free_fraction) == ("log", 0.5, 0.0)
    hp1 = load_hyperparams("td3", root / "configs" / "agents" / "td3.yml")
    assert make_settings(**hp1["env_kwargs"]).env.reward.comfort_form == "mean_square"
    pytest.importorskip("stable_baselines3")
    from capsule_gym.control.training import _plan

    plan = _plan("td3", "A", old_file, 10, None, None)
    assert plan.env_id == V0 and plan.settings.env.reward.comfort_form == "log"
    # a config given on top (capsule-gym train --config) is merged over v0's reward, not
    # over v1's (it replaced the file's config, v0's preset with it)
    plan = _plan("td3", "A", old_file, 10, None,
                 {"config": {"env": {"reward": {"stroke_weight": 7.0},
                                     "sensors": {"gap_noise_m": 2e-4}}}})
    rew = plan.settings.env.reward
    assert plan.env_id == V0
    assert (rew.comfort_form, rew.comfort_knee_m_s2, rew.force_weight, rew.stroke_free_fraction,
            rew.stroke_weight) == ("log", 2e-4, 0.5, 0.0, 7.0)
    assert plan.settings.env.sensors.gap_noise_m == 2e-4
    assert plan.env_kwargs["config"]["env"]["reward"]["comfort_form"] == "log"  # meta.json's
    f = tmp_path / "two.yml"
    f.write_text(f"{ENV_ID}: {{n_envs: 1}}\n{V0}: {{n_envs: 1}}\n")
    with pytest.raises(ConfigError, match="needs one top-level key"):
        load_hyperparams("td3", f)


def test_the_reward_knees_former_name_reads_as_its_new_one(tmp_path) -> None:
    """``env.reward.acc_scale_m_s2`` (the knee's name before ``comfort_knee_m_s2``) in a
    user's YAML config gives the rewards of the new name, step for step, and not those of
    the default knee (so it is not ignored); given to v0, it replaces v0's knee too."""
    old = tmp_path / "old.yaml"
    old.write_text("env:\n  reward:\n    acc_scale_m_s2: 1.0e-3\n")
    got = [r for r, _ in _rollout(_make(ENV_ID, config=str(old)))]
    new = [r for r, _ in _rollout(_make(ENV_ID, config={
        "env": {"reward": {"comfort_knee_m_s2": 1e-3}}}))]
    default = [r for r, _ in _rollout(_make(ENV_ID))]
    assert got == new
    assert all(abs(a - b) > 1e-6 for a, b in zip(got, default, strict=True))
    rew = _make(V0, config=str(old)).unwrapped.settings.env.reward
    assert (rew.comfort_form, rew.comfort_knee_m_s2, rew.force_weight) == ("log", 1e-3, 0.5)


@pytest.mark.parametrize("env_id", [ENV_ID, V0])
def test_both_names_of_the_knee_must_agree(env_id: str) -> None:
    """Both names with different values: one line naming both; with one value: accepted."""
    both = {"acc_scale_m_s2": 1e-3, "comfort_knee_m_s2": 2e-3}
    with pytest.raises(ConfigError, match="env.reward.acc_scale_m_s2: 0.001.*"
                       "env.reward.comfort_knee_m_s2, which is 0.002") as exc:
        _make(env_id, config={"env": {"reward": both}})
    assert "\n" not in str(exc.value)
    same = {"acc_scale_m_s2": 1e-3, "comfort_knee_m_s2": 1e-3}
    rew = _make(env_id, config={"env": {"reward": same}}).unwrapped.settings.env.reward
    assert rew.comfort_knee_m_s2 == 1e-3
