"""Parameter sets of the physics: coil design, vehicle, numerics.

Each is a frozen dataclass validated on construction; :func:`load_model_config` reads the
shipped YAML in ``configs/`` and applies a nested dict of overrides, the way highway-env's
``config=`` does::

    cfg = load_model_config("A", {"vehicle": {"bogie_spacing_m": 18.0}})
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from ..config import (
    ConfigError,
    check_finite,
    check_nonnegative,
    check_positive,
    check_sections,
    config_dir,
    from_dict,
    load_yaml,
    merge,
)

DESIGNS: tuple[str, ...] = ("A", "B", "C")
#: bound on |each stiffness-fit coefficient| of a design: the paper's Tables 6 and 9 are all
#: below 300 in magnitude, so 1e6 leaves 3 orders of headroom for studies while keeping the
#: running height (load / stiffness) a representable, non-zero number
DESIGN_COEFFICIENT_MAX = 1e6
#: bound on the speed constants d of exp(-d/v) (Tables 6, 9: 12-15 m/s): 1000 m/s keeps the
#: speed factor above exp(-12) at the lowest speeds, away from underflow
DESIGN_SPEED_CONSTANT_MAX_M_S = 1000.0
KMH = 1.0 / 3.6  # m/s per km/h: km/h exists only at the interface


@dataclass(frozen=True)
class DesignParams:
    """One levitation-coil design's equivalent stiffness model (Tables 1, 5, 6, 9).

    Stiffness (N/m) = 1e3 * (p0 + p2 z_abs^2) * (q0 + 1e4 y^2) * speed factor, for the mean
    (``lev_*``, ``guid_*``) and the coil-passing ripple amplitude (``*_osc_*``).
    """

    pole_pitch_m: float
    coil_turns: int
    fit_speed_kmh: float
    l_v_m: float
    d_lev: float
    d_guid: float
    lev_p0: float
    lev_p2: float
    lev_q0: float
    lev_osc_p0: float
    lev_osc_p2: float
    lev_osc_q0: float
    guid_p0: float
    guid_p2: float
    guid_q0: float
    guid_osc_p0: float
    guid_osc_p2: float
    guid_osc_q0: float
    name: str = ""

    def __post_init__(self) -> None:
        check_finite(self, *[f for f, t in self.__annotations__.items() if t == "float"])
        for f in ("d_lev", "d_guid"):  # Table 6 / 9 speed constants: 12-15 m/s in the paper
            if getattr(self, f) > DESIGN_SPEED_CONSTANT_MAX_M_S:
                raise ConfigError(f"{f}: must be in (0, {DESIGN_SPEED_CONSTANT_MAX_M_S:g}] m/s "
                                  f"(the exp(-d/v) speed factor), got {getattr(self, f)!r}")
        for f in [f for f in self.__annotations__ if f[:4] in ("lev_", "guid")]:
            if abs(getattr(self, f)) > DESIGN_COEFFICIENT_MAX:
                raise ConfigError(f"{f}: |{getattr(self, f)!r}| exceeds "
                                  f"{DESIGN_COEFFICIENT_MAX:g}; allowed: a stiffness-fit "
                                  "coefficient within +-1e6 (Tables 6 and 9)")
        check_positive(self, "pole_pitch_m", "fit_speed_kmh", "l_v_m", "d_lev", "d_guid",
                       "lev_p0", "lev_q0", "guid_q0", "coil_turns")
        if self.lev_p2 >= 0:
            raise ConfigError("lev_p2: must be negative (the levitation stiffness falls with |z|)")

    @property
    def fold_height_m(self) -> float:
        """|z_abs| of the levitation-force maximum: d/dz (k z) = 0 -> sqrt(p0 / (3 |p2|))."""
        return math.sqrt(self.lev_p0 / (3.0 * -self.lev_p2))


@dataclass(frozen=True)
class VehicleParams:
    """Capsule masses, inertias, secondary suspension (Table 10) and the unpublished geometry."""

    carbody_mass_kg: float
    bogie_mass_kg: float
    carbody_roll_inertia_kg_m2: float
    carbody_pitch_inertia_kg_m2: float
    carbody_yaw_inertia_kg_m2: float
    bogie_roll_inertia_kg_m2: float
    bogie_pitch_inertia_kg_m2: float
    bogie_yaw_inertia_kg_m2: float
    secondary_vertical_stiffness_N_m: float
    secondary_lateral_stiffness_N_m: float
    secondary_vertical_damping_N_s_m: float
    secondary_lateral_damping_N_s_m: float
    gravity_m_s2: float
    force_factor_per_side: float
    magnets_per_side: int
    bogie_spacing_m: float
    magnet_x_m: tuple[float, ...]
    magnet_half_track_m: float
    magnet_height_m: float
    secondary_half_track_m: float
    secondary_height_carbody_m: float
    secondary_height_bogie_m: float
    primary_damping_ratio_vertical: float
    primary_damping_ratio_lateral: float
    anti_roll_stiffness_N_m_rad: float
    #: per-bogie factors on the secondary's (k_sv, k_sl, c_sv, c_sl) above, front and rear
    #: bogie (Table 10 gives one value for both: 1); the vehicle variation draws them apart
    secondary_scale_front: tuple[float, float, float, float]
    secondary_scale_rear: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        check_positive(
            self, "carbody_mass_kg", "bogie_mass_kg", "carbody_roll_inertia_kg_m2",
            "carbody_pitch_inertia_kg_m2", "carbody_yaw_inertia_kg_m2",
            "bogie_roll_inertia_kg_m2", "bogie_pitch_inertia_kg_m2", "bogie_yaw_inertia_kg_m2",
            "secondary_vertical_stiffness_N_m", "secondary_lateral_stiffness_N_m",
            "gravity_m_s2", "force_factor_per_side", "bogie_spacing_m", "magnet_half_track_m",
            "secondary_half_track_m",
        )
        check_nonnegative(
            self, "secondary_vertical_damping_N_s_m", "secondary_lateral_damping_N_s_m",
            "primary_damping_ratio_vertical", "primary_damping_ratio_lateral",
            "anti_roll_stiffness_N_m_rad",
        )
        if self.magnets_per_side != 4 or len(self.magnet_x_m) != 4:
            raise ConfigError(
                "magnet_x_m: the core models 4 magnets per bogie side (Fig. 15); "
                f"got magnets_per_side={self.magnets_per_side}, {len(self.magnet_x_m)} positions"
            )
        check_finite(self, "magnet_x_m", "magnet_height_m", "secondary_height_carbody_m",
                     "secondary_height_bogie_m")
        for f in ("secondary_scale_front", "secondary_scale_rear"):
            sc = getattr(self, f)
            if len(sc) != 4 or not all(math.isfinite(x) for x in sc) or min(sc[:2]) <= 0 \
                    or min(sc[2:]) < 0:
                raise ConfigError(f"{f}: expected 4 factors on k_sv, k_sl (> 0) and c_sv, "
                                  f"c_sl (>= 0), got {sc!r}")
        half = 0.5 * self.bogie_spacing_m
        if max(abs(x) for x in self.magnet_x_m) >= half:
            raise ConfigError(f"magnet_x_m: each |x| must be < bogie_spacing_m / 2 = {half:g} m "
                              f"(magnets stay on their own bogie), got {self.magnet_x_m!r}")

    @property
    def bogie_load_N(self) -> float:
        """Weight a bogie's magnets carry: its own plus half the carbody, (m_b + m_c/2) g."""
        return (self.bogie_mass_kg + 0.5 * self.carbody_mass_kg) * self.gravity_m_s2

    @property
    def force_scale_per_magnet(self) -> float:
        """Traveling-body forces per magnet: 4.6 per side shared by the side's 4 magnets."""
        return self.force_factor_per_side / self.magnets_per_side


@dataclass(frozen=True)
class SimulationParams:
    """Numerical settings and model switches of the physics core."""

    force_law: Literal["force", "deviation"]
    coil_ripple: bool
    points_per_ripple_period: int
    max_step_s: float
    output_hz: float
    profile_dx_m: float
    speed_kmh_max: float
    irregularity_fade_in_m: float
    max_substeps_per_interval: int
    max_substeps_per_run: int
    max_track_samples: int
    max_record_samples: int
    roll_gravity: bool
    ripple_integration: Literal["resolved", "smooth"]

    def __post_init__(self) -> None:
        check_positive(self, "max_step_s", "output_hz", "profile_dx_m", "speed_kmh_max",
                       "max_substeps_per_interval", "max_substeps_per_run",
                       "max_track_samples", "max_record_samples")
        check_nonnegative(self, "irregularity_fade_in_m")
        if self.points_per_ripple_period < 4:
            raise ConfigError("points_per_ripple_period: must be an integer >= 4")


@dataclass(frozen=True)
class ModelConfig:
    """Everything that defines one capsule model: design, vehicle and numerics."""

    design: DesignParams
    vehicle: VehicleParams
    simulation: SimulationParams


#: sections of a model ``config`` override (the env adds its own ``env`` section)
MODEL_SECTIONS: tuple[str, ...] = ("design", "vehicle", "simulation")


def load_design(design: str, path: Path | None = None) -> DesignParams:
    """The coil design ``design`` ("A", "B" or "C") from ``configs/designs.yaml``."""
    check_design(design)
    table = load_yaml(path or config_dir() / "designs.yaml")
    if design not in table:
        raise ConfigError(f"design: {design!r} missing from designs.yaml")
    return from_dict(DesignParams, {**table[design], "name": design}, f"design {design}")


def check_design(design: object) -> str:
    """Return ``design`` if it is a known design name, else raise a one-line error."""
    if design not in DESIGNS:
        raise ConfigError(f"design: {design!r} is not a design; allowed values: A, B, C")
    return str(design)


def load_model_config(design: str = "A", overrides: Mapping[str, Any] | None = None
                      ) -> ModelConfig:
    """Shipped configs for ``design`` with ``overrides`` merged in.

    ``overrides`` is a nested mapping with optional keys ``design``, ``vehicle`` and
    ``simulation`` (or a path to a YAML file of that shape). Unknown keys, wrong types and
    out-of-range values raise :class:`~capsule_gym.config.ConfigError`.
    """
    check_design(design)
    if isinstance(overrides, str | Path):
        overrides = load_yaml(overrides)
    overrides = check_sections(overrides or {}, tuple(MODEL_SECTIONS))
    unknown = sorted(set(overrides) - set(MODEL_SECTIONS))
    if unknown:
        raise ConfigError(
            f"config.{unknown[0]}: unknown key; allowed keys: " + ", ".join(MODEL_SECTIONS))
    root = config_dir()
    designs = load_yaml(root / "designs.yaml")
    d = merge({**designs[design], "name": design}, overrides.get("design"))
    v = merge(load_yaml(root / "vehicle.yaml"), overrides.get("vehicle"))
    s = merge(load_yaml(root / "simulation.yaml"), overrides.get("simulation"))
    return ModelConfig(
        design=from_dict(DesignParams, d, "design"),
        vehicle=from_dict(VehicleParams, v, "vehicle"),
        simulation=from_dict(SimulationParams, s, "simulation"),
    )
