"""Settings of the CapsuleEDS environment: actuators, reward, limits, observations, sensors.

Loaded from ``configs/env.yaml`` and overridden by the ``env`` section of the ``config``
argument, validated like the physics configs (:mod:`capsule_gym.config`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .config import (
    ConfigError,
    check_nonnegative,
    check_positive,
    config_dir,
    from_dict,
    load_yaml,
    merge,
)


@dataclass(frozen=True)
class ActuatorParams:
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
class RewardParams:
    acc_scale_m_s2: float
    vertical_weight: float
    lateral_weight: float
    iso_weighting: bool
    floor_points_m: tuple[tuple[float, float, float], ...]
    force_weight: float
    stroke_weight: float
    termination_penalty_per_step: float

    def __post_init__(self) -> None:
        check_positive(self, "acc_scale_m_s2")
        check_nonnegative(self, "vertical_weight", "lateral_weight", "force_weight",
                          "stroke_weight", "termination_penalty_per_step")
        if not self.floor_points_m:
            raise ConfigError("floor_points_m: needs at least one (x, y, z) point")


@dataclass(frozen=True)
class LimitParams:
    magnet_vertical_m: float
    magnet_lateral_m: float
    stroke_vertical_m: float
    stroke_lateral_m: float

    def __post_init__(self) -> None:
        check_positive(self, "magnet_vertical_m", "magnet_lateral_m", "stroke_vertical_m",
                       "stroke_lateral_m")


@dataclass(frozen=True)
class ObservationParams:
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
        check_positive(self, *[f for f in self.__dataclass_fields__])


@dataclass(frozen=True)
class SensorParams:
    accelerometer_noise_m_s2: float
    gap_noise_m: float
    stroke_noise_m: float

    def __post_init__(self) -> None:
        check_nonnegative(self, "accelerometer_noise_m_s2", "gap_noise_m", "stroke_noise_m")


@dataclass(frozen=True)
class EnvParams:
    """Everything about the environment that is not the capsule's physics."""

    actuator: ActuatorParams
    reward: RewardParams
    limits: LimitParams
    observation: ObservationParams
    sensors: SensorParams


def load_env_params(overrides: Mapping[str, Any] | None = None) -> EnvParams:
    """``configs/env.yaml`` with ``overrides`` (a nested mapping) merged in."""
    data = merge(load_yaml(config_dir() / "env.yaml"), overrides)
    return from_dict(EnvParams, data, "env")
