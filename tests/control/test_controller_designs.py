"""Every classical controller of the registry can be designed for every cell the benchmark
runs (design, guideway, speed): a Riccati solve that fails on one cell is a benchmark that
cannot start (design B's preview Kalman filter on ``german-low`` once did)."""

from __future__ import annotations

import numpy as np
import pytest

from capsule_gym.control.factory import controller_with_env
from capsule_gym.control.registry import CONTROLLERS
from capsule_gym.envs.sensors import observation_size, observation_structure
from capsule_gym.studies.benchmark_spec import SCENARIOS

#: the privileged ones (known_lqg, known_preview_lqg) design on each vehicle as it comes:
#: on the nominal vehicle lqg's and preview_lqg's designs (tests/control/test_known_lqg.py)
CLASSICAL = [c.name for c in CONTROLLERS if not c.learned and not c.privileged]
CELLS = [(s.irregularity, v) for s in SCENARIOS.values()
         for v in (s.speeds_kmh or (300.0, 600.0, 900.0))]


@pytest.mark.parametrize("design", ["A", "B", "C"])
@pytest.mark.parametrize(("irregularity", "speed_kmh"), CELLS)
def test_every_classical_controller_designs(design: str, irregularity: str,
                                            speed_kmh: float) -> None:
    for name in CLASSICAL:
        ctl, kw = controller_with_env(name, {"design": design, "irregularity": irregularity,
                                             "speed_kmh": speed_kmh, "duration_s": 1.0}, ".")
        ctl.reset(1)
        mode = kw.get("observation", "full")
        obs = np.zeros((1, observation_size(mode)))
        obs[:, observation_structure(mode)["speed"]] = speed_kmh / 1000.0  # speed_scale_kmh
        assert np.all(np.isfinite(ctl.act(obs))), (name, design, irregularity, speed_kmh)
