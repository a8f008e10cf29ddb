"""TD3 with a penalty on the actor's pre-activations, which keeps it off the tanh bounds.

SB3's TD3 as it is does not learn this task: within 10-20k steps its deterministic actor
runs into the tanh bounds and stays there (``configs/agents/td3.yml`` lists the variants
tried). An action's effect on the reward is small against the critic's error, so the
actor's gradient dQ/da is mostly the critic's error, and Adam, which normalises the step
size, can follow it at full speed to a bound; there the tanh has no gradient and the actor
cannot come back. SAC does not have the problem because its entropy term carries the tanh
Jacobian, which grows without limit at the bounds.

The fix is the one of Andrychowicz et al., "Hindsight Experience Replay" (NeurIPS 2017,
appendix A): add the mean square of the actor's pre-activations u (a = tanh(u)) to its
loss, ``actor_loss = -Q1(s, tanh(u)) + action_l2 * mean(u**2)``. Its gradient grows with u,
so a saturated actor is pulled back. It is also a prior towards small forces, the
direction of the reward's force term; where the task needs the full force it may hold the
actor back (``configs/agents/td3.yml``, the `rough` guideway). ``action_l2 = 0`` is SB3's
TD3 exactly. The critic's update is SB3's, unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import TD3
from stable_baselines3.common.utils import polyak_update
from torch.nn import functional as F

from ..config import ConfigError


class RegularisedTD3(TD3):
    """SB3 :class:`~stable_baselines3.TD3` plus ``action_l2`` times the mean square
    pre-activation of the actor in the actor's loss (see the module docstring).

    Parameters
    ----------
    *args, **kwargs
        Those of SB3's TD3.
    action_l2 : float
        Weight of the pre-activation penalty, >= 0; 0 gives SB3's TD3.
    """

    def __init__(self, *args: Any, action_l2: float = 0.0, **kwargs: Any) -> None:
        if isinstance(action_l2, bool) or not (isinstance(action_l2, (int, float))
                                                and np.isfinite(action_l2) and action_l2 >= 0):
            raise ConfigError(f"action_l2: must be a finite number >= 0, got {action_l2!r}")
        self.action_l2 = float(action_l2)
        super().__init__(*args, **kwargs)

    def _actor_loss(self, obs: th.Tensor) -> th.Tensor:
        actor = self.actor
        # SB3 builds mu as an MLP whose last module is the tanh (squash_output=True)
        pre = actor.mu[:-1](actor.extract_features(obs, actor.features_extractor))
        loss = -self.critic.q1_forward(obs, th.tanh(pre)).mean()
        if self.action_l2 > 0:
            loss = loss + self.action_l2 * pre.pow(2).mean()
        return loss

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        # SB3 2.9's TD3.train with the actor's loss of _actor_loss, the rest unchanged;
        # tests/control/test_td3.py checks it against SB3's own, bit for bit, at action_l2 = 0
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_losses, critic_losses = [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(  # type: ignore[union-attr]
                batch_size, env=self._vec_normalize_env)
            # n-step replay buffers store their own discounts; older SB3 replay data has none
            discounts = getattr(data, "discounts", None)
            discounts = self.gamma if discounts is None else discounts
            with th.no_grad():
                noise = data.actions.clone().data.normal_(0, self.target_policy_noise)
                noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                next_actions = (self.actor_target(data.next_observations) + noise).clamp(-1, 1)
                next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q, _ = th.min(next_q, dim=1, keepdim=True)
                target_q = data.rewards + (1 - data.dones) * discounts * next_q
            current_q = self.critic(data.observations, data.actions)
            critic_loss = sum(F.mse_loss(q, target_q) for q in current_q)
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            if self._n_updates % self.policy_delay == 0:
                actor_loss = self._actor_loss(data.observations)
                actor_losses.append(actor_loss.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(),
                              self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(),
                              self.tau)
                polyak_update(self.critic_batch_norm_stats,
                              self.critic_batch_norm_stats_target, 1.0)
                polyak_update(self.actor_batch_norm_stats,
                              self.actor_batch_norm_stats_target, 1.0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
