"""Training-time reward shaping toward what the benchmark measures: the RMS acceleration.

A term for CapsuleEDS-v0's reward. CapsuleEDS-v1's default reward (``comfort_form:
mean_square``, ``docs/reward.md``) is linear in the interval's mean square below its knee
and ranks controllers like the RMS itself, which makes this term unnecessary on v1; it keeps
working for the v0-era files (``configs/agents/td3_residual.yml``, keyed ``CapsuleEDS-v0``).

CapsuleEDS-v0's comfort cost is logarithmic per control interval (``comfort_form: log``), so that
its gradient stays informative from passive down to the LQR's level. Summed over an
episode, a per-interval logarithm measures the geometric mean of the interval mean squares,
not their mean: it pays for making the quiet intervals quieter and charges little for a
few loud ones. The benchmark's metric (RMS, ISO 2631) is the mean. Where a few intervals
dominate the mean square (``tools/measure/diagnose_saturation.py``: on ``rough``, design C, 8 % of
the intervals, those in which the LQR's lateral actuator is at its limit, carry 87 % of its
lateral mean square), the two disagree, and a policy can win the reward and lose the RMS.

:class:`RMSShaping` adds a term linear in the interval's mean square, capped at a knee, to
the reward seen in training::

    r_train = (r + w (1 - (q_v + q_l) / 2)) / (1 + w),   q = min(ms / a_knee^2, 1)

with ``ms`` the interval's mean square carbody acceleration at the centre (vertical,
lateral), ``w`` the ``weight``. ``r_train`` stays in [0, 1] like the env's ``offset``
reward, so ending early still never pays (the env docstring's proof holds for any per-step
reward >= 0). It is a training hyperparameter, like ``action_l2`` (``rms_shaping`` in a file
of ``configs/agents/``): the agent learns from it and ``EvalCallback`` ranks checkpoints by
it, while :func:`~capsule_gym.control.selection.select_best`, the benchmark and the policy
itself use the env's own reward and metrics. The shipped residual policies on ``full`` are
trained with it (``configs/agents/td3_residual.yml``, which lists the runs and why).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import check_range, optional_from_dict


@dataclass(frozen=True)
class RMSShaping:
    """Weight and knee of the training reward's mean-square term.

    Attributes
    ----------
    weight : float
        ``w`` in (0, 100]: the term's share against the env's reward.
    knee_m_s2 : float
        ``a_knee`` in (0, 1] m/s^2: intervals whose RMS acceleration reaches it cost the
        term's maximum.
    """

    weight: float = 1.0
    knee_m_s2: float = 0.01

    def __post_init__(self) -> None:
        check_range(self, "weight", 0.0, 100.0, lo_open=True)
        check_range(self, "knee_m_s2", 0.0, 1.0, lo_open=True)

    def reward(self, reward: np.ndarray, ms_vertical: np.ndarray,
               ms_lateral: np.ndarray) -> np.ndarray:
        """The training reward for env rewards in [0, 1] and interval mean squares (m^2/s^4)."""
        k2 = self.knee_m_s2 ** 2
        q = 0.5 * (np.minimum(np.maximum(ms_vertical, 0.0) / k2, 1.0)
                   + np.minimum(np.maximum(ms_lateral, 0.0) / k2, 1.0))
        return (np.asarray(reward, np.float64) + self.weight * (1.0 - q)) / (1.0 + self.weight)


def parse_shaping(value: Any, where: str = "rms_shaping") -> RMSShaping | None:
    """``None`` or a mapping to a validated :class:`RMSShaping`."""
    return optional_from_dict(RMSShaping, value, where, "dict(weight=10.0, knee_m_s2=0.01)")


def interval_mean_square(rms: np.ndarray, time_s: np.ndarray, prev_sum: np.ndarray,
                         prev_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mean square over the last interval from the episode's running RMS.

    Returns the interval mean square and the new running sum (``rms^2 t``); ``prev_sum``,
    ``prev_t`` the sum and time at the interval's start (0 at an episode's start).
    """
    total = np.square(rms) * time_s
    dt = np.maximum(time_s - prev_t, 1e-12)
    return (total - prev_sum) / dt, total
