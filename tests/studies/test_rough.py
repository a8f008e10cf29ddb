"""The `rough` benchmark scenario, and the actuator authority of the classical controllers
on both scenarios."""

from __future__ import annotations

import numpy as np
import pytest

from capsule_gym.config import config_dir, load_yaml
from capsule_gym.control.evaluate import run_episodes
from capsule_gym.control.factory import make_controller
from capsule_gym.control.registry import BY_NAME
from capsule_gym.envs.settings import make_settings
from capsule_gym.studies.benchmark_spec import HELD_OUT_SEED0, SCENARIOS

ACT = load_yaml(config_dir() / "env.yaml")["actuator"]
LIMIT_KN = {"vertical": ACT["vertical_force_max_kN"], "lateral": ACT["lateral_force_max_kN"]}
SEEDS = [HELD_OUT_SEED0, HELD_OUT_SEED0 + 1]


def _run(name: str, design: str, speed: float, irregularity: str, duration: float = 10.0
         ) -> list:
    kw = {"design": design, "speed_kmh": speed, "duration_s": duration,
          "coil_ripple": False, "irregularity": irregularity,
          "observation": BY_NAME[name].observation, "control": "passive" if name == "passive"
          else "active"}
    ctl = make_controller(name, make_settings(**kw))
    return run_episodes(ctl.act, SEEDS, kw, reset=ctl.reset)


def test_rough_is_a_standard_spectrum_over_its_full_band() -> None:
    """`rough` is a named standard preset (German high-speed spectrum) over 1.524-304.8 m."""
    sc = SCENARIOS["rough"]
    preset = load_yaml(config_dir() / "irregularity.yaml")[sc.irregularity]
    assert preset["spectrum"] == "german"
    assert preset["wavelength_min_m"] == pytest.approx(1.524)
    assert preset["wavelength_max_m"] == pytest.approx(304.8)
    assert preset["vertical_scale"] == 1.0 and preset["lateral_scale"] == 1.0


def test_rough_passive_runs_through_at_several_times_paper_rms() -> None:
    """Passive on `rough` (design A, its 600 km/h) runs to the end, with a carbody RMS
    acceleration several times `paper`'s, both axes."""
    speed = SCENARIOS["rough"].speeds_kmh[0]
    rough = _run("passive", "A", speed, SCENARIOS["rough"].irregularity)
    paper = _run("passive", "A", speed, "paper")
    assert not any(m.terminated for m in rough)
    for ax in ("vertical", "lateral"):
        r = np.mean([getattr(m, f"rms_acc_{ax}") for m in rough])
        p = np.mean([getattr(m, f"rms_acc_{ax}") for m in paper])
        assert r > 3 * p, (ax, r, p)
        assert 5e-3 < r < 0.3


@pytest.mark.parametrize("name", ["skyhook", "lqr"])
def test_actuator_limit_binds_on_rough(name: str) -> None:
    """On `rough` the classical controllers ask for more than the actuators give: their
    applied force reaches the limit (the reason the benchmark has this scenario)."""
    ms = _run(name, "A", SCENARIOS["rough"].speeds_kmh[0], SCENARIOS["rough"].irregularity)
    peak = max(m.peak_force_kN for m in ms)
    assert peak > 0.95 * min(LIMIT_KN.values())


@pytest.mark.parametrize("design", ["A", "B", "C"])
@pytest.mark.parametrize("speed", [300.0, 900.0])
@pytest.mark.parametrize("name", ["skyhook", "lqr"])
def test_classical_controllers_do_not_saturate_on_paper(name: str, design: str,
                                                        speed: float) -> None:
    """On `paper` skyhook and the LQR keep the authority they need: their peak applied
    force stays below 0.8 of the actuator limit (the slowest and the fastest speed)."""
    ms = _run(name, design, speed, "paper")
    assert not any(m.terminated for m in ms)
    peak = max(m.peak_force_kN for m in ms)
    assert peak < 0.8 * min(LIMIT_KN.values()), peak
