"""The Stable-Baselines3 algorithms a learned controller is trained with: :data:`ALGOS`.

Their classes are :func:`capsule_gym.control.sb3_export.algo_class`'s; their hyperparameters
``configs/agents/<algo>.yml``. This module imports nothing, so that the command line can
offer the names without loading the controllers.
"""

from __future__ import annotations

#: the algorithms ``capsule-gym train`` and ``hpo`` accept
ALGOS: tuple[str, ...] = ("sac", "ppo", "td3")
