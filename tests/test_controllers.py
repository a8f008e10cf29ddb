"""Classical controllers: one interface on single and vector envs, and they work."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control.evaluate import run_episodes
from capsule_gym.control.factory import make_controller
from capsule_gym.envs.settings import make_settings

SHORT = {"design": "B", "speed_kmh": 600.0, "duration_s": 5.0, "coil_ripple": False}


def _mean_rms(ms) -> tuple[float, float]:
    return (float(np.mean([m.rms_acc_vertical for m in ms])),
            float(np.mean([m.rms_acc_lateral for m in ms])))


@pytest.fixture(scope="module")
def passive_rms() -> tuple[float, float]:
    kw = {**SHORT, "control": "passive"}
    ctl = make_controller("passive", make_settings(**kw))
    return _mean_rms(run_episodes(ctl.act, [7, 8], kw))


@pytest.mark.parametrize("name,observation", [("skyhook", "sensors"), ("skyhook", "full"),
                                              ("lqr", "full")])
def test_controller_lowers_rms_against_passive(passive_rms, name: str, observation: str
                                               ) -> None:
    kw = {**SHORT, "observation": observation}
    ctl = make_controller(name, make_settings(**kw))
    v, lat = _mean_rms(run_episodes(ctl.act, [7, 8], kw, reset=ctl.reset))
    assert v < 0.8 * passive_rms[0]
    assert lat < 0.8 * passive_rms[1]


@pytest.mark.parametrize("name", ["passive", "skyhook", "lqr"])
def test_same_interface_single_and_vector(name: str) -> None:
    kw = {**SHORT, "duration_s": 0.2}
    st = make_settings(**kw)
    ctl = make_controller(name, st)
    env = gym.make("CapsuleEDS-v0", **kw)
    obs, _ = env.reset(seed=0)
    ctl.reset(1)
    a = ctl.act(obs)
    assert a.shape == (6,) and a.dtype == np.float32
    env.step(a)
    venv = gym.make_vec("CapsuleEDS-v0", num_envs=3, **kw)
    obs, _ = venv.reset(seed=0)
    ctl.reset(3)
    acts = ctl.act(obs)
    assert acts.shape == (3, 6)
    venv.step(acts)
    assert np.all(np.abs(acts) <= 1.0)


def test_lqr_needs_full_state() -> None:
    with pytest.raises(ConfigError, match="lqr: needs observation='full'"):
        make_controller("lqr", make_settings(**{**SHORT, "observation": "sensors"}))


def test_unknown_controller() -> None:
    with pytest.raises(ConfigError, match="controller: 'pid' is not known; allowed values"):
        make_controller("pid", make_settings(**SHORT))


def test_gains_come_from_the_tuning_file() -> None:
    from capsule_gym.control.controllers import load_gains

    g = load_gains("A")
    assert g.skyhook.c_vertical_N_s_m > 0
    assert g.lqr.tuned_rms_mm_s2 is not None


def test_gains_file_is_validated(tmp_path: Path) -> None:
    """A gains file goes through the validated loader: unknown keys and bad values are
    one-line errors naming the field."""
    from capsule_gym.config import ConfigError
    from capsule_gym.control.controllers import load_gains

    bad = tmp_path / "controllers.yaml"
    bad.write_text("A:\n  skyhook: {c_vertical_N_s_m: 1.0, c_lateral_N_s_m: 1.0, gain: 2}\n"
                   "  lqr: {force_weight: 0.01, stroke_weight: 0.1}\n")
    with pytest.raises(ConfigError, match=r"controllers\.A\.skyhook\.gain: unknown key"):
        load_gains("A", bad)
    bad.write_text("A:\n  skyhook: {c_vertical_N_s_m: -1.0, c_lateral_N_s_m: 1.0}\n"
                   "  lqr: {force_weight: 0.01, stroke_weight: 0.1}\n")
    with pytest.raises(ConfigError, match="c_vertical_N_s_m"):
        load_gains("A", bad)


POLICIES = Path(__file__).resolve().parent.parent / "policies"


@pytest.mark.parametrize("design", sorted(p.name for p in POLICIES.iterdir() if p.is_dir())
                         if POLICIES.is_dir() else [])
def test_shipped_policy_lowers_rms_against_passive(design: str) -> None:
    """Each shipped policy folder (``<design>`` and ``<design>_preview``) runs in the env it
    was trained for and lowers the RMS against passive."""
    pytest.importorskip("stable_baselines3")
    import json

    from capsule_gym.control.policy import PolicyController, policy_env_kwargs

    meta = json.loads((POLICIES / design / "meta.json").read_text())
    assert design.split("_")[0] == meta["design"] and "train" in meta["command"]
    base = {"design": meta["design"], "speed_kmh": 600.0, "duration_s": 5.0,
            "coil_ripple": False}
    kw_p = {**base, "control": "passive"}
    passive = _mean_rms(run_episodes(make_controller("passive", make_settings(**kw_p)).act,
                                     [7, 8], kw_p))
    kw = policy_env_kwargs(POLICIES / design, **base)
    pol = PolicyController(POLICIES / design, make_settings(**kw))
    v, lat = _mean_rms(run_episodes(pol.act, [7, 8], kw))
    assert v < 0.8 * passive[0] and lat < 0.8 * passive[1]
