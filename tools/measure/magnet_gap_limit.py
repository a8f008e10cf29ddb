"""Can the secondary actuators keep a varied vehicle's magnet gaps within their limit?

``python tools/measure/magnet_gap_limit.py [--designs A,B,C] [--seeds validation]
[--gains 0,1e3,3e3,1e4,-1e3,-3e3,-1e4] [--out results/robustness/magnet_gap_limit.json]``

On the `robust` scenario's `rough` part (``german-low``, 600 km/h, variation `realistic`) the
passive vehicle ends some draws on a vertical magnet gap (the draws with the weakest EDS
damping). This runs those draws with the six actuators driven by a bogie damper on the gap
sensors, ``F = c d/dt(mean gap of the actuator's bogie side)``, clipped at the actuator
limit, for gains ``c`` (N s/m) of both signs (the sign that damps is not assumed): if the
step at which the gap limit is crossed hardly moves with ``c``, the crossing is the
guideway's short waves passing under a magnet that the bogie cannot follow, and no
secondary controller with these actuators can prevent it. Prints, per draw and gain, the
step at which the episode ended (or "ran"), and writes them as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from capsule_gym.control.evaluate import run_episodes
from capsule_gym.envs.params import force_limits_N
from capsule_gym.envs.sensors import observation_structure
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.variation import variation_seeds
from capsule_gym.io import write_atomic
from capsule_gym.studies.benchmark_spec import SCENARIOS


def bogie_side_gaps(gap_z: np.ndarray, gap_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mean gaps under each actuator, in the actuators' order.

    Parameters
    ----------
    gap_z : ndarray, shape (n, 16)
        Vertical gaps (m) as :func:`capsule_gym.physics.core.sense` orders them: index
        ``8 side + 4 bogie + magnet`` (side 0 left, bogie 0 front).
    gap_y : ndarray, shape (n, 8)
        Lateral gaps (m), index ``4 bogie + magnet``.

    Returns
    -------
    vertical : ndarray, shape (n, 4)
        The mean of the four magnets on each bogie side: front left, front right, rear
        left, rear right (the vertical actuators' order).
    lateral : ndarray, shape (n, 2)
        The mean lateral gap of each bogie: front, rear.
    """
    n = gap_z.shape[0]
    # (n, side, bogie, magnet) -> (n, bogie, side): FL, FR, RL, RR
    vertical = gap_z.reshape(n, 2, 2, 4).mean(axis=3).transpose(0, 2, 1).reshape(n, 4)
    return vertical, gap_y.reshape(n, 2, 4).mean(axis=2)


def bogie_damper(gain: float, settings: Any) -> Any:
    """The act function of the gap-rate damper (sensors observation)."""
    fields = observation_structure("sensors")
    gap_scale = settings.sensors.gap_scale
    force_max = force_limits_N(settings.env)
    dt = 1.0 / settings.control_hz
    prev: dict[str, np.ndarray] = {}

    def act(obs: np.ndarray) -> np.ndarray:
        gz, gy = bogie_side_gaps(obs[:, fields["gap_vertical"]] * gap_scale,
                                 obs[:, fields["gap_lateral"]] * gap_scale)
        x = np.concatenate([gz, gy], axis=1)
        rate = (x - prev.get("x", x)) / dt
        prev["x"] = x
        return np.clip(gain * rate / force_max, -1.0, 1.0).astype(np.float32)

    return act


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--seeds", default="validation",
                    help="a vehicle-draw seed set of configs/seeds.yaml (validation, tuning)")
    ap.add_argument("--gains", default="0,1e3,3e3,1e4,-1e3,-3e3,-1e4")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    gains = [float(g) for g in args.gains.split(",")]
    seeds = variation_seeds(args.seeds)
    rows: list[dict[str, Any]] = []
    for design in args.designs.split(","):
        kw = {"design": design, "speed_kmh": 600.0, "variation": "realistic",
              "irregularity": SCENARIOS["rough"].irregularity}
        passive = run_episodes(lambda o: np.zeros((o.shape[0], 0), np.float32), seeds,
                               {**kw, "control": "passive"})
        ended = [m.seed for m in passive if m.terminated]
        print(f"design {design}: passive ends {len(ended)} of {len(seeds)} draws: "
              + ", ".join(f"{m.seed} at step {m.steps} ({m.termination_reason})"
                          for m in passive if m.terminated), flush=True)
        if not ended:
            continue
        skw = {**kw, "observation": "sensors"}
        settings = make_settings(**{**skw, "variation": "none"})
        for gain in gains:
            ms = run_episodes(bogie_damper(gain, settings), ended, skw)
            cells = [f"{m.steps}" if m.terminated else "ran" for m in ms]
            print(f"  c = {gain:+.0e} N s/m: " + ", ".join(
                f"{s}: {c}" for s, c in zip(ended, cells, strict=True)), flush=True)
            rows += [{"design": design, "gain_N_s_m": gain, **m.as_dict()} for m in ms]
        rows += [{"design": design, "gain_N_s_m": None, "passive": True, **m.as_dict()}
                 for m in passive if m.terminated]
    if args.out:
        write_atomic(Path(args.out), json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
