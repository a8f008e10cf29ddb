"""Per-step reward of the reference controllers and of standard exploration on the default
env: the numbers the env docstring and ``configs/env.yaml`` quote.

``python tools/measure/measure_rewards.py [--designs A,B,C] [--speed 600] [--irregularity paper]``

For each design: passive, zero action, uniform random actions, PPO's initial Gaussian
(std 1, clipped to the bounds), SAC's initial tanh-Gaussian (std 1), skyhook, LQR and the
preview LQR; seeds 0 and 1, 30 s, coil ripple on. Prints the mean reward per step, the RMS
carbody acceleration (vertical, lateral), the episode lengths and the peak applied force
against the limit (vertical, lateral).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

import numpy as np

from capsule_gym.control.factory import make_controller
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

NAMES = ("passive", "zero", "uniform", "ppo_initial", "sac_initial", "skyhook", "lqr",
         "preview_lqr")
OBS = {"skyhook": "sensors", "preview_lqr": "full_preview"}
#: standard exploration at the start of training, actions in [-1, 1] of a shape drawn from a
#: generator: uniform, PPO's initial Gaussian (std 1, clipped to the bounds) and SAC's
#: initial tanh-Gaussian (std 1); tests/envs/test_task.py runs the same
EXPLORATION: dict[str, Callable[[np.random.Generator, tuple[int, ...]], np.ndarray]] = {
    "uniform": lambda rng, shape: rng.uniform(-1.0, 1.0, shape),
    "ppo_initial": lambda rng, shape: np.clip(rng.normal(0.0, 1.0, shape), -1.0, 1.0),
    "sac_initial": lambda rng, shape: np.tanh(rng.normal(0.0, 1.0, shape)),
}


def measure(design: str, name: str, speed: float, irregularity: str,
            seeds: tuple[int, ...] = (0, 1)) -> dict[str, object]:
    kw = {"design": design, "speed_kmh": speed, "irregularity": irregularity,
          "observation": OBS.get(name, "full"),
          "control": "passive" if name == "passive" else "active"}
    n = len(seeds)
    venv = CapsuleEDSVectorEnv(num_envs=n, **kw)
    obs, _ = venv.reset(seed=list(seeds))
    ctl = None
    if name in ("skyhook", "lqr", "preview_lqr"):
        ctl = make_controller(name, make_settings(**kw))
        ctl.reset(n)
    rng = np.random.default_rng(7)
    alive = np.ones(n, dtype=bool)
    total = np.zeros(n)
    steps = np.zeros(n, dtype=int)
    peak = np.zeros(2)
    acc = []
    for _ in range(venv.batch.steps_per_episode):
        if name == "passive":
            a = np.zeros((n, 0))
        elif name == "zero":
            a = np.zeros((n, 6))
        elif name in EXPLORATION:
            a = EXPLORATION[name](rng, (n, 6))
        else:
            assert ctl is not None
            a = ctl.act(obs)
        obs, r, te, tr, info = venv.step(a.astype(np.float32))
        total += np.where(alive, r, 0.0)
        steps += alive
        f = np.abs(info["actuator_force_N"])[alive]
        if f.size:
            peak = np.maximum(peak, [f[:, :4].max(), f[:, 4:].max()])
        acc.append(np.where(alive[:, None], info["carbody_acc_m_s2"], np.nan))
        alive &= ~(te | tr)
        if not alive.any():
            break
    venv.close()
    a_arr = np.array(acc)
    limit = venv.batch.force_max[[0, 4]]
    return {"reward_per_step": float((total / steps).mean()),
            "rms_mm_s2": (1e3 * np.sqrt(np.nanmean(a_arr ** 2, axis=(0, 1)))).round(3).tolist(),
            "steps": steps.tolist(), "peak_over_limit": (peak / limit).round(2).tolist()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--speed", type=float, default=600.0)
    ap.add_argument("--irregularity", default="paper")
    args = ap.parse_args(argv)
    for d in args.designs.split(","):
        for name in NAMES:
            print(d, name, measure(d, name, args.speed, args.irregularity), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
