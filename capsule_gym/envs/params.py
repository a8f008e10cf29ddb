"""The environment's parameters that are not the capsule's physics: ``configs/env.yaml``
(less its ``arguments``) validated, with the ``env`` section of the ``config`` argument
merged in (:func:`load_env_params`): the actuators, the reward and limits
(:mod:`.task`), the observation scales and sensor noise (:mod:`.sensors`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import check_nonnegative, check_positive, config_dir, from_dict, load_yaml, merge
from .task import LimitParams, RewardParams, renamed_fields


@dataclass(frozen=True)
class ObservationParams:
    """The observation scales of ``configs/env.yaml`` (section ``observation``):
    observation = value / scale, clipped to +-``clip``."""

    clip: float
    displacement_scale_m: float
    rotation_scale_rad: float
    velocity_scale_m_s: float
    rotation_rate_scale_rad_s: float
    acc_scale_m_s2: float
    rotation_acc_scale_rad_s2: float
    speed_scale_kmh: float
    gap_scale_m: float
    stroke_scale_m: float

    def __post_init__(self) -> None:
        check_positive(self, *self.__dataclass_fields__)


@dataclass(frozen=True)
class SensorParams:
    """The nominal sensors' 1-sigma white noise per sample (``env.sensors``)."""

    accelerometer_noise_m_s2: float
    gap_noise_m: float
    stroke_noise_m: float

    def __post_init__(self) -> None:
        check_nonnegative(self, *self.__dataclass_fields__)

#: the actuator lag's RK4 step must stay below this many time constants (RK4 is stable on
#: a first-order lag up to dt / tau = 2.79; at 1 its step response is accurate to ~1 %)
ACTUATOR_LAG_MAX_STEP = 1.0


@dataclass(frozen=True)
class ActuatorParams:
    """The secondary actuators of ``configs/env.yaml`` (section ``actuator``): the force
    limit of the 4 vertical and the 2 lateral ones (kN), and their first-order lag's
    bandwidth (Hz; 0: an ideal actuator)."""

    vertical_force_max_kN: float
    lateral_force_max_kN: float
    bandwidth_hz: float

    def __post_init__(self) -> None:
        check_positive(self, "vertical_force_max_kN", "lateral_force_max_kN")
        check_nonnegative(self, "bandwidth_hz")

    @property
    def tau_s(self) -> float:
        """First-order lag time constant 1 / (2 pi f); 0 for an ideal actuator."""
        return 0.0 if self.bandwidth_hz == 0 else 1.0 / (2.0 * math.pi * self.bandwidth_hz)


@dataclass(frozen=True)
class EnvParams:
    """Everything about the environment that is not the capsule's physics."""

    actuator: ActuatorParams
    reward: RewardParams
    limits: LimitParams
    observation: ObservationParams
    sensors: SensorParams


def with_current_names(env: Mapping[str, Any] | None) -> Mapping[str, Any] | None:
    """An ``env`` section (``configs/env.yaml``'s form) with the reward's former field names
    replaced by the current ones (:func:`~.task.renamed_fields`); anything else as is."""
    if not isinstance(env, Mapping) or not isinstance(env.get("reward"), Mapping):
        return env
    return {**env, "reward": renamed_fields(env["reward"], "env.reward")}


def load_env_params(overrides: Mapping[str, Any] | None = None) -> EnvParams:
    """``configs/env.yaml`` (less its ``arguments``) with ``overrides`` merged in; in both,
    a reward field's former name (``acc_scale_m_s2``) reads as its current one
    (``comfort_knee_m_s2``), and giving both with different values is a one-line error."""
    data = dict(with_current_names(load_yaml(config_dir() / "env.yaml")) or {})
    data.pop("arguments", None)
    return from_dict(EnvParams, merge(data, with_current_names(overrides)), "env")


#: the actuator channels (and the six secondary strokes) by axis: 4 vertical (front bogie
#: left/right, rear bogie left/right), then 2 lateral (front, rear)
VERTICAL_CHANNELS = slice(0, 4)
LATERAL_CHANNELS = slice(4, 6)
#: the action's length under active control: one command per actuator
ACTION_SIZE = LATERAL_CHANNELS.stop


def _by_axis(vertical: float, lateral: float) -> np.ndarray:
    out = np.empty(LATERAL_CHANNELS.stop)
    out[VERTICAL_CHANNELS] = vertical
    out[LATERAL_CHANNELS] = lateral
    return out


def force_limits_N(env: EnvParams) -> np.ndarray:
    """Maximum force of the 6 actuators (N): 4 vertical, then 2 lateral."""
    act = env.actuator
    return _by_axis(act.vertical_force_max_kN, act.lateral_force_max_kN) * 1e3


def stroke_limits_m(env: EnvParams) -> np.ndarray:
    """Limit of the 6 secondary strokes (m), in the actuators' order."""
    return _by_axis(env.limits.stroke_vertical_m, env.limits.stroke_lateral_m)
