"""The SB3 side of the training reward's shaping (:mod:`capsule_gym.control.shaping`).

Wrapped under ``VecNormalize`` (whose reward normalisation, if any, then sees the shaped
reward)::

    VecNormalize(RMSShapingVecEnv(ResidualVecEnv(VecMonitor(CapsuleSB3VecEnv), base)))

``VecMonitor`` sits below, so the logged episode returns stay the env's own reward.
Requires the ``train`` extra (``pip install -e ".[train]"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from .shaping import RMSShaping, interval_mean_square


class RMSShapingVecEnv(VecEnvWrapper):
    """Replaces each reward with :meth:`RMSShaping.reward` of it, the interval mean squares
    read from the infos' running RMS (``rms_acc_vertical``, ``rms_acc_lateral``,
    ``time_s``)."""

    def __init__(self, venv: Any, shaping: RMSShaping) -> None:
        super().__init__(venv)
        self.shaping = shaping
        n = self.num_envs
        self._sum = np.zeros((n, 2))
        self._t = np.zeros(n)

    def reset(self) -> Any:
        self._sum[:] = 0.0
        self._t[:] = 0.0
        return self.venv.reset()

    def step_wait(self) -> Any:
        obs, rew, dones, infos = self.venv.step_wait()
        rms = np.array([[i["rms_acc_vertical"], i["rms_acc_lateral"]] for i in infos],
                       dtype=np.float64)
        t = np.array([i["time_s"] for i in infos], dtype=np.float64)
        ms, total = interval_mean_square(rms, t[:, None], self._sum, self._t[:, None])
        shaped = self.shaping.reward(np.asarray(rew, np.float64), ms[:, 0], ms[:, 1])
        done = np.asarray(dones, dtype=bool)
        # an ended episode's infos are its last; the next step starts a new one at t = 0
        self._sum = np.where(done[:, None], 0.0, total)
        self._t = np.where(done, 0.0, t)
        return obs, shaped.astype(np.float32), dones, infos
