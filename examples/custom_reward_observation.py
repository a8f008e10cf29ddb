"""A custom reward and observation through the env's ``config``, no code of the env changed.

The env's parameters live in ``configs/env.yaml``; ``config={"env": {...}}`` (a mapping, or
a YAML file of the same shape) overrides any of them for one env. Here: the reward weighs
lateral comfort twice, ISO 2631-1 weighted and at the floor points, with a dearer stroke; the
observation is what a vehicle's sensors give (``observation="sensors"``) with quieter
accelerometers. Observations are read by name, never by index.

    python examples/custom_reward_observation.py
    python examples/custom_reward_observation.py --duration-s 1
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import capsule_gym  # registers capsule_gym.ENV_ID, CapsuleEDS-v1
from capsule_gym.envs.sensors import observation_structure

CONFIG = {"env": {
    "reward": {"lateral_weight": 2.0, "iso_weighting": True, "stroke_weight": 40.0},
    "sensors": {"accelerometer_noise_m_s2": 0.0002},
}}


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration-s", type=float, default=5.0)
    args = ap.parse_args(argv)

    rewards = {}
    for name, config in (("default", None), ("custom", CONFIG)):
        env = gym.make(capsule_gym.ENV_ID, observation="sensors", duration_s=args.duration_s,
                       config=config)
        fields = observation_structure("sensors")
        obs, _ = env.reset(seed=1)
        total, done = 0.0, False
        while not done:  # the passive-equivalent action (zero force) under both rewards
            obs, r, term, trunc, info = env.step(np.zeros(env.action_space.shape,
                                                          dtype=np.float32))
            total += float(r)
            done = term or trunc
        acc = obs[fields["accelerometer"]]  # the six accelerometers, scaled
        print(f"{name:8} episode reward {total:9.3f}; last accelerometer readings "
              + " ".join(f"{a:+.3f}" for a in acc))
        rewards[name] = total
        rewards[f"{name}_lateral_weight"] = env.unwrapped.settings.env.reward.lateral_weight
        env.close()
    return rewards


if __name__ == "__main__":
    main()
