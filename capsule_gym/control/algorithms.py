"""The training algorithms' names: the Stable-Baselines3 ones (:data:`ALGOS`) and the
adaptive LQGs' recipes (:data:`RECIPES`).

The SB3 algorithms' classes are :func:`capsule_gym.control.sb3_export.algo_class`'s; their
hyperparameters ``configs/agents/<algo>.yml``. The recipes are
:mod:`capsule_gym.control.adaptive_training`'s, their settings ``configs/agents/<recipe>.yml``
too. This module imports nothing, so that the command line can offer the names without
loading the controllers.
"""

from __future__ import annotations

#: the SB3 algorithms ``capsule-gym train`` and ``hpo`` accept
ALGOS: tuple[str, ...] = ("sac", "ppo", "td3")
#: the adaptive LQGs' training recipes (identifier fit, DAgger round, selection on the
#: validation draws): ``capsule-gym train`` accepts them, ``hpo`` does not (no reward to
#: search on)
RECIPES: tuple[str, ...] = ("adaptive_lqg", "adaptive_preview_lqg")
#: what ``capsule-gym train --algo`` accepts
TRAINABLE: tuple[str, ...] = ALGOS + RECIPES
