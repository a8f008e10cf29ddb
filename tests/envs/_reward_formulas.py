"""The reward's formulas written out from docs/env.md and docs/reward.md, independently of
``capsule_gym.envs.settings``, for the tests of this folder to compare the env against."""

from __future__ import annotations

import math


def mean_square_cost(ms: float, a_ref: float, a_max: float) -> float:
    """CapsuleEDS-v1's ``mean_square`` comfort cost of one axis: with
    ``x = min(ms, a_max^2) / a_ref^2`` (ms in m^2/s^4, a_ref the knee and a_max the cap in
    m/s^2), ``x`` up to the knee (x <= 1) and ``1 + ln x`` above it."""
    x = min(ms, a_max ** 2) / a_ref ** 2
    return x if x <= 1.0 else 1.0 + math.log(x)
