"""The capsule model: from a :class:`~capsule_gym.physics.params.ModelConfig` and a speed to the
compiled core's parameter row, the static equilibrium and the lift-off speed."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..config import ConfigError
from . import core
from .eds import TravelingBody, design_coefficients
from .params import KMH, ModelConfig


class SpeedError(ConfigError):
    """A speed outside the range where the model has a levitated equilibrium."""


def _peak_lift_law(cfg: ModelConfig) -> tuple[float, float, float]:
    """The speed law of the most one side's magnets lift: the fitted force F(z) = k(z)|z|
    peaks at the fold height |z| = sqrt(p0 / (3|p2|)), and that peak grows with the speed
    as F_max(v) = F_max(v_fit) exp(d/v_fit - d/v) (Table 6 speed factor). Returns
    F_max(v_fit) of one traveling body (N), d (m/s) and v_fit (m/s)."""
    d = cfg.design
    return TravelingBody(d).max_lift(d.fit_speed_kmh), d.d_lev, d.fit_speed_kmh * KMH


def liftoff_speed_kmh(cfg: ModelConfig) -> float:
    """Lowest speed at which the ripple-averaged magnets can carry the bogie load.

    Below the speed where the peak force (:func:`_peak_lift_law`) equals the load there is
    no levitated equilibrium (Section 4.1: the vehicle then runs on wheels); solved in
    closed form from that law.
    """
    fmax_fit, d_lev, v_fit = _peak_lift_law(cfg)
    if not fmax_fit > 0:  # a fit whose peak force underflows (lev_p0 ~ 1e-277) lifts nothing
        return math.inf
    need = cfg.vehicle.bogie_load_N / (2 * cfg.vehicle.force_factor_per_side)
    denom = d_lev / v_fit - math.log(need / fmax_fit)
    if denom <= 0:
        return math.inf
    return d_lev / denom / KMH


def max_bogie_lift_N(cfg: ModelConfig) -> float:
    """The most the magnets of one bogie can lift at any speed (N): the peak force's law
    (:func:`_peak_lift_law`) in its limit v -> infinity, on both sides
    (``2 force_factor_per_side``). A bogie load at or above it never lifts off
    (:func:`liftoff_speed_kmh` is infinite)."""
    fmax_fit, d_lev, v_fit = _peak_lift_law(cfg)
    return 2 * cfg.vehicle.force_factor_per_side * fmax_fit * math.exp(d_lev / v_fit)


def _cannot_lift_off(cfg: ModelConfig) -> str:
    """The one line for a vehicle too heavy to lift off: its masses, the load and the most
    the magnets lift, and the largest carbody mass that would."""
    veh = cfg.vehicle
    lift = max_bogie_lift_N(cfg)
    if not lift > 0:
        d = cfg.design
        return (f"design: {d.name}'s levitation fit lifts nothing (lev_p0 {d.lev_p0:g}, "
                f"lev_p2 {d.lev_p2:g}: its peak force is 0 N); allowed: lev_p0 of Table 6's "
                "order (5-7), lev_p2 < 0")
    carbody_max = 2 * (lift / veh.gravity_m_s2 - veh.bogie_mass_kg)
    fits = (f"carbody_mass_kg < {carbody_max:.0f} with this bogie_mass_kg" if carbody_max > 0
            else f"bogie_mass_kg < {lift / veh.gravity_m_s2:.0f}")
    return (f"vehicle: design {cfg.design.name} cannot lift off at any speed: the bogie load "
            f"{veh.bogie_load_N / 1e3:.1f} kN (carbody_mass_kg {veh.carbody_mass_kg:g}, "
            f"bogie_mass_kg {veh.bogie_mass_kg:g}) is at or above the most its magnets lift, "
            f"{lift / 1e3:.1f} kN per bogie (the limit as the speed grows); allowed: {fits}")


def check_speed(cfg: ModelConfig, speed_kmh: object) -> float:
    """Return ``speed_kmh`` as float if the model is valid there, else a one-line error
    (a vehicle too heavy to lift off at any speed says so, with its masses and the most
    the magnets lift)."""
    if isinstance(speed_kmh, bool) or not isinstance(speed_kmh, int | float):
        raise SpeedError(f"speed_kmh: expected a number in km/h, got {speed_kmh!r}")
    v = float(speed_kmh)
    vmax = cfg.simulation.speed_kmh_max
    vlo = liftoff_speed_kmh(cfg)
    if math.isinf(vlo):
        raise SpeedError(_cannot_lift_off(cfg))
    allowed = f"allowed: {vlo:.1f} < speed_kmh <= {vmax:.0f} km/h for design {cfg.design.name}"
    if not math.isfinite(v) or v <= 0:
        raise SpeedError(f"speed_kmh: {speed_kmh!r} is not a positive finite speed; {allowed}")
    if v <= vlo:
        raise SpeedError(
            f"speed_kmh: {v:g} km/h is below the lift-off speed {vlo:.1f} km/h "
            f"(no levitated equilibrium); {allowed}"
        )
    if v > vmax:
        raise SpeedError(
            f"speed_kmh: {v:g} km/h is above the fits' valid range {vmax:.0f} km/h; {allowed}"
        )
    return v


@dataclass(frozen=True)
class Equilibrium:
    """Static, ripple-averaged running point of the capsule at one speed.

    Attributes
    ----------
    speed_kmh : float
    z_abs_m : float
        Magnet height below the coil null-flux centre (negative), both bogies alike.
    magnet_force_N : float
        Levitation force of one magnet at that height.
    k_lev_tangent_N_m, k_lev_secant_N_m : float
        dF_z/dz and F_z/|z| of one magnet (they differ for a nonlinear force law).
    k_guid_N_m : float
        Lateral tangent stiffness of one magnet at y = 0.
    liftoff_speed_kmh : float
    balance_residual : float
        |sum of magnet forces - bogie load| / load.
    """

    speed_kmh: float
    z_abs_m: float
    magnet_force_N: float
    k_lev_tangent_N_m: float
    k_lev_secant_N_m: float
    k_guid_N_m: float
    liftoff_speed_kmh: float
    balance_residual: float


def equilibrium(cfg: ModelConfig, speed_kmh: float) -> Equilibrium:
    """Running height where the 8 magnets of a bogie carry (m_b + m_c/2) g, ripple averaged.

    For the deviation law the running height is the paper's balance height -l_v (gravity
    is implicit there) and the stiffness is the spring rate k_l(-l_v).
    """
    v_kmh = check_speed(cfg, speed_kmh)
    tb = TravelingBody(cfg.design)
    scale = cfg.vehicle.force_scale_per_magnet
    load = cfg.vehicle.bogie_load_N
    n_mag = 2 * cfg.vehicle.magnets_per_side
    if cfg.simulation.force_law == "deviation":
        z = -cfg.design.l_v_m
    else:
        zf = cfg.design.fold_height_m

        def residual(zabs: float) -> float:
            return n_mag * scale * tb.forces(v_kmh, zabs, 0.0)[0] - load

        # stable branch: between the coil centre and the fold (force rises with depth)
        z = brentq(residual, -zf, 0.0, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200)
    f_mag = scale * tb.forces(v_kmh, z, 0.0)[0]
    sfl, sfg = tb.factors(v_kmh)
    secant = f_mag / abs(z)
    tangent = scale * tb.lift_tangent(v_kmh, z)
    if cfg.simulation.force_law == "deviation":
        tangent = secant  # the spring rate on the deviation is k_l itself
        resid = 0.0
    else:
        resid = abs(n_mag * f_mag - load) / load
    kg = scale * sfg * 1e3 * (cfg.design.guid_p0 + cfg.design.guid_p2 * z * z) * cfg.design.guid_q0
    return Equilibrium(v_kmh, z, f_mag, tangent, secant, kg, liftoff_speed_kmh(cfg), resid)


@dataclass(frozen=True)
class StepPlan:
    """How one output interval is integrated: ``substeps`` RK4 steps of ``dt_s``;
    ``ripple_averaged``: the coil ripple is averaged at the smooth step, its particular
    solution added to the outputs (:func:`capsule_gym.physics.core.advance`)."""

    interval_s: float
    substeps: int
    dt_s: float
    ripple_averaged: bool = False


def step_plan(cfg: ModelConfig, speed_kmh: float, interval_s: float,
              coil_ripple: bool | None = None) -> StepPlan:
    """RK4 step for one output/control interval.

    Without ripple ``max_step_s`` rules. With it, ``ripple_integration: resolved`` resolves
    the ripple period tau_l / v (Eq. 3) by ``points_per_ripple_period`` steps;
    ``smooth`` steps at ``max_step_s`` with the ripple averaged (the ripple-off step),
    unless the resolved step is ``max_step_s`` anyway (a slow ripple, resolved for free).
    """
    sim = cfg.simulation
    ripple = sim.coil_ripple if coil_ripple is None else coil_ripple
    target = sim.max_step_s
    averaged = False
    if ripple:
        period = cfg.design.pole_pitch_m / (speed_kmh * KMH)  # Eq. (3)
        resolved = period / sim.points_per_ripple_period
        averaged = sim.ripple_integration == "smooth" and resolved < target
        if not averaged:
            target = min(target, resolved)
    n = max(1, math.ceil(interval_s / target - 1e-9))
    return StepPlan(interval_s, n, interval_s / n, averaged)


def magnet_track_offsets(cfg: ModelConfig) -> np.ndarray:
    """Track offsets (m) of the 8 magnet positions from the carbody centre: front bogie
    magnets 0-3, rear bogie 4-7."""
    lh = 0.5 * cfg.vehicle.bogie_spacing_m
    xm = np.asarray(cfg.vehicle.magnet_x_m)
    return np.concatenate([lh + xm, -lh + xm])


def track_extent(cfg: ModelConfig, speed_kmh: float, duration_s: float,
                 margin_m: float = 5.0) -> tuple[float, float]:
    """Track interval (start, length) in m that the magnets cover over ``duration_s``."""
    off = magnet_track_offsets(cfg)
    start = float(off.min()) - margin_m
    end = float(off.max()) + speed_kmh * KMH * duration_s + margin_m
    return start, end - start


def param_row(cfg: ModelConfig, speed_kmh: float, *, coil_ripple: bool | None = None,
              actuator_tau_s: float = 0.0, profile_x0_m: float = 0.0,
              ripple_phase_m: float = 0.0, actuator_delay_s: float = 0.0) -> np.ndarray:
    """The compiled core's parameter row for one vehicle (layout in :mod:`.core`).

    ``ripple_phase_m`` shifts the coil positions along the track (a new coil phase);
    ``actuator_delay_s`` is the pure delay of the commands (:func:`.core.advance`).
    """
    eq = equilibrium(cfg, speed_kmh)
    veh, des, sim = cfg.vehicle, cfg.design, cfg.simulation
    ripple = sim.coil_ripple if coil_ripple is None else coil_ripple
    v = eq.speed_kmh * KMH
    tb = TravelingBody(des)
    sfl, sfg = tb.factors(eq.speed_kmh)
    n_mag = 2 * veh.magnets_per_side
    p = np.zeros(core.NP)
    p[core.P_V] = v
    p[core.P_SFL] = sfl
    p[core.P_SFG] = sfg
    p[core.P_SCALE] = veh.force_scale_per_magnet
    p[core.P_ZEQ] = eq.z_abs_m
    p[core.P_LAW] = 1.0 if sim.force_law == "deviation" else 0.0
    p[core.P_RIP] = 1.0 if ripple else 0.0
    p[core.P_WRIP] = 2.0 * math.pi * v / des.pole_pitch_m  # Eq. (18): sin(2 pi x / tau_l)
    p[core.P_LOAD] = 0.0 if sim.force_law == "deviation" else veh.bogie_load_N
    # primary damping: ratio zeta of the bogie's uncoupled bounce / lateral mode on its
    # 8 magnets, c_total = 2 zeta sqrt(K m_b), shared equally (configs/vehicle.yaml)
    p[core.P_CZ] = 2 * veh.primary_damping_ratio_vertical * math.sqrt(
        n_mag * eq.k_lev_tangent_N_m * veh.bogie_mass_kg) / n_mag
    p[core.P_CY] = 2 * veh.primary_damping_ratio_lateral * math.sqrt(
        n_mag * eq.k_guid_N_m * veh.bogie_mass_kg) / n_mag
    # Table 10's secondary values are per bogie ("two secondary suspensions", Sec. 6.1);
    # the vertical one is split over a left and a right unit so that it resists roll
    p[core.P_KSV] = 0.5 * veh.secondary_vertical_stiffness_N_m
    p[core.P_KSL] = veh.secondary_lateral_stiffness_N_m
    p[core.P_CSV] = 0.5 * veh.secondary_vertical_damping_N_s_m
    p[core.P_CSL] = veh.secondary_lateral_damping_N_s_m
    sec = [core.P_KSV, core.P_KSL, core.P_CSV, core.P_CSL]
    p[[core.P_KSV_R, core.P_KSL_R, core.P_CSV_R, core.P_CSL_R]] = (
        p[sec] * np.asarray(veh.secondary_scale_rear))
    p[sec] *= np.asarray(veh.secondary_scale_front)  # each bogie its own secondary
    p[core.P_LH] = 0.5 * veh.bogie_spacing_m
    p[core.P_BS] = veh.secondary_half_track_m
    p[core.P_HC] = veh.secondary_height_carbody_m
    p[core.P_HB] = veh.secondary_height_bogie_m
    p[core.P_BM] = veh.magnet_half_track_m
    p[core.P_HM] = veh.magnet_height_m
    p[core.P_TAU] = actuator_tau_s
    p[core.P_DELAY] = actuator_delay_s
    p[core.P_X0] = profile_x0_m
    p[core.P_DX] = sim.profile_dx_m
    p[core.P_MINV:core.P_MINV + 15] = 1.0 / mass_vector(cfg)
    p[core.P_XM:core.P_XM + 4] = veh.magnet_x_m
    p[core.P_COEF:core.P_COEF + 12] = design_coefficients(des)
    off = magnet_track_offsets(cfg)
    phase = 2.0 * math.pi * (off + ripple_phase_m) / des.pole_pitch_m
    p[core.P_CPH:core.P_CPH + core.NPOS] = np.cos(phase)
    p[core.P_SPH:core.P_SPH + core.NPOS] = np.sin(phase)
    p[core.P_XPOS:core.P_XPOS + core.NPOS] = off
    if sim.roll_gravity:
        k_c, k_b = pendulum_stiffness(cfg)
        p[core.P_GRAV] = 1.0
        p[core.P_KGC] = k_c
        p[core.P_KGB] = k_b
        p[core.P_KAR] = veh.anti_roll_stiffness_N_m_rad
    return p


def pendulum_stiffness(cfg: ModelConfig) -> tuple[float, float]:
    """Gravity's overturning roll stiffness (N m/rad) of the carbody and of one bogie.

    A vertical preload F acting on a body at height z above its centre of mass moves
    sideways by -roll * z when the body rolls, a moment -z F roll (positive: it tips the
    body further). Carbody: its weight m_c g on the secondary at z = h_c (below, h_c < 0),
    K_c = -h_c m_c g. Bogie: the magnets lift (m_b + m_c/2) g at z = h_m, the secondary
    presses m_c g / 2 down at z = h_b, K_b = g (h_b m_c / 2 - h_m (m_b + m_c / 2)).
    Weight itself acts at the centre of mass and has no moment. The paper's linear model
    (Eq. 37) has neither term.
    """
    veh = cfg.vehicle
    g, mc, mb = veh.gravity_m_s2, veh.carbody_mass_kg, veh.bogie_mass_kg
    k_c = -veh.secondary_height_carbody_m * mc * g
    k_b = g * (veh.secondary_height_bogie_m * 0.5 * mc
               - veh.magnet_height_m * (mb + 0.5 * mc))
    return k_c, k_b


def mass_vector(cfg: ModelConfig) -> np.ndarray:
    """Generalised masses of the 15 DOF in state order (kg and kg m^2), Table 10."""
    veh = cfg.vehicle
    mc, mb = veh.carbody_mass_kg, veh.bogie_mass_kg
    ir, ip, iy = (veh.bogie_roll_inertia_kg_m2, veh.bogie_pitch_inertia_kg_m2,
                  veh.bogie_yaw_inertia_kg_m2)
    return np.array([
        mb, mb, mc, mb, mb, mc, ir, ir, veh.carbody_roll_inertia_kg_m2,
        ip, ip, veh.carbody_pitch_inertia_kg_m2, iy, iy, veh.carbody_yaw_inertia_kg_m2,
    ])
