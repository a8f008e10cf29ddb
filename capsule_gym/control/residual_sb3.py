"""The SB3 side of a residual policy: a ``VecEnv`` whose actions are the agent's share.

Wrapped under ``VecNormalize``, so it sees the raw observations the base controller reads::

    VecNormalize(ResidualVecEnv(VecMonitor(CapsuleSB3VecEnv), base))

Requires the ``train`` extra (``pip install -e ".[train]"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from ..config import ConfigError
from .residual import ResidualBase


class ResidualVecEnv(VecEnvWrapper):
    """Sends ``clip(base(obs) + scale * action, -1, 1)`` for the agent's ``action``
    (:func:`capsule_gym.control.residual.compose`), ``obs`` the latest observation."""

    def __init__(self, venv: Any, base: ResidualBase) -> None:
        super().__init__(venv)
        self.base = base
        self._obs: np.ndarray | None = None

    def reset(self) -> Any:
        obs = self.venv.reset()
        self.base.reset(self.num_envs)
        self._obs = np.asarray(obs)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        assert self._obs is not None, "reset first"
        self.venv.step_async(self.base.act(self._obs, actions))

    def step_wait(self) -> Any:
        obs, rew, dones, infos = self.venv.step_wait()
        if np.any(dones):  # SB3 resets finished sub-envs on the step that ends them
            self.base.reset(self.num_envs, np.asarray(dones, dtype=bool))
        self._obs = np.asarray(obs)
        return obs, rew, dones, infos


def find_base(venv: Any) -> ResidualBase | None:
    """The residual base of a wrapped SB3 ``VecEnv`` (None if it has none)."""
    while venv is not None:
        if isinstance(venv, ResidualVecEnv):
            return venv.base
        venv = getattr(venv, "venv", None)
    return None


def zero_output_layer(model: Any) -> None:
    """Zero the weights and bias of the layer that outputs the actor's action mean (and of
    its target copy, TD3): the residual of a fresh model is then 0 on every observation
    (Silver et al. 2018 start residual policies the same way)."""
    import torch
    import torch.nn as nn

    pol = model.policy
    nets = [getattr(pol, n) for n in ("actor", "actor_target") if hasattr(pol, n)]
    if hasattr(pol, "action_net"):  # PPO / A2C
        nets = [pol.action_net]
    for net in nets:
        mod = net.mu if hasattr(net, "mu") else net
        layers = [m for m in (mod.modules() if isinstance(mod, nn.Module) else [])
                  if isinstance(m, nn.Linear)]
        if not layers:
            raise ConfigError(f"residual: no output layer found in {type(net).__name__}")
        with torch.no_grad():
            layers[-1].weight.zero_()
            layers[-1].bias.zero_()
