"""The controller registry (capsule_gym.control.registry): one entry makes a controller
available to make_controller, the benchmark and residual policies, with its observation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control import registry
from capsule_gym.control.controllers import DesignGains, LQRWeights, load_gains
from capsule_gym.control.factory import controller_with_env, make_controller
from capsule_gym.control.privileged import tell_vehicles, vehicle_draws
from capsule_gym.control.residual import ResidualBase, ResidualSpec
from capsule_gym.control.skyhook import SkyhookGains
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv
from capsule_gym.studies import benchmark_spec as benchmark

SHORT = {"design": "B", "duration_s": 1.0, "coil_ripple": False}
CLASSICAL = [c for c in registry.CONTROLLERS if not c.learned]


@pytest.mark.parametrize("spec", CLASSICAL, ids=lambda c: c.name)
def test_each_classical_entry_runs_on_the_env_it_names(spec: registry.ControllerSpec) -> None:
    """The entry's env arguments give an env whose observations its controller reads: the
    controller (whose class names itself) acts on a batch, within the action bounds."""
    kw = spec.env_kwargs(SHORT)
    ctl = make_controller(spec.name, make_settings(**kw))
    assert ctl.name == spec.name
    venv = CapsuleEDSVectorEnv(num_envs=2, **kw)
    obs, info = venv.reset(seed=3)
    ctl.reset(2)
    if spec.privileged:  # told the vehicles (capsule_gym.control.privileged)
        tell_vehicles(ctl, vehicle_draws(info["variation"]))
    act = ctl.act(obs)
    assert act.shape == (2, venv.single_action_space.shape[0])
    assert np.all(np.abs(act) <= 1.0)
    venv.step(act)


@pytest.mark.parametrize("name", sorted(registry.RESIDUAL_BASES))
def test_residual_bases_refuse_another_observation(name: str) -> None:
    """A residual's base runs on its own observation only: on another one, a one-line error
    (an LQR on what a vehicle measures, an LQG or skyhook on the full state)."""
    other = "sensors" if registry.RESIDUAL_BASES[name].startswith("full") else "full"
    with pytest.raises(ConfigError, match=f"residual: a residual on the {name} needs "
                                          "observation="):
        ResidualBase(ResidualSpec(controller=name),
                     make_settings(**{**SHORT, "observation": other}))
    if name in ("lqr", "preview_lqr"):  # the LQRs refuse the sensors themselves too
        with pytest.raises(ConfigError, match=f"controller {name}: needs observation="):
            make_controller(name, make_settings(**{**SHORT, "observation": "sensors"}))


def test_residual_bases_are_the_entries_that_say_so() -> None:
    assert registry.RESIDUAL_BASES == {
        "lqr": "full", "preview_lqr": "full_preview", "skyhook": "sensors",
        "robust_lqg": "sensors", "robust_preview_lqg": "sensors_preview"}
    ResidualSpec(controller="robust_preview_lqg")
    with pytest.raises(ConfigError, match="controller: 'lqg' is not allowed"):
        ResidualSpec(controller="lqg")


def test_gains_come_from_the_first_field_that_is_set() -> None:
    sky = SkyhookGains(1000.0, 500.0)
    lqr, preview = LQRWeights(1.0, 2.0), LQRWeights(3.0, 4.0)
    entry = registry.controller_spec("preview_lqr")
    assert entry.gains_of(DesignGains(sky, lqr)) is lqr  # no preview weights: the LQR's
    assert entry.gains_of(DesignGains(sky, lqr, preview)) is preview
    assert registry.controller_spec("skyhook").gains_of(load_gains("A")) == load_gains(
        "A").skyhook


def test_learned_entries_need_a_policy_folder_and_unknown_names_fail() -> None:
    settings = make_settings(**SHORT)
    with pytest.raises(ConfigError, match="controller policy: needs the policy folder"):
        make_controller("policy", settings)
    with pytest.raises(ConfigError, match="controller: 'pid' is not known; allowed values: "
                       + ", ".join(registry.NAMES)):
        make_controller("pid", settings)
    assert benchmark.CONTROLLERS == registry.NAMES


def test_one_entry_is_enough(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A new controller (here a skyhook under another name) needs its entry and nothing else:
    the factory builds it with the entry's observation and gains field."""
    entry = registry.ControllerSpec("skyhook_copy", registry.SkyhookController, "sensors",
                                    gains=("skyhook",))
    monkeypatch.setitem(registry.BY_NAME, entry.name, entry)
    ctl, kw = controller_with_env(entry.name, SHORT, tmp_path)
    assert kw["observation"] == "sensors" and kw["design"] == "B"
    assert ctl.gains == load_gains("B").skyhook  # type: ignore[attr-defined]
