"""The vehicle batch the compiled core steps: slots of parameters, guideway and step.

A *slot* is one vehicle ready to run: its parameter row (:func:`~.model.param_row`), the
guideway it meets (:func:`draw_episode`) and its RK4 step (:func:`~.model.step_plan`).
:func:`make_slot` is the only place that assembles one, for the environment engine and for
passive runs alike, so a seed gives the same trajectory wherever it is used. :class:`Fleet`
owns the arrays of a batch of slots and calls :func:`~.core.advance`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..config import ConfigError
from . import core
from .guideway import (
    MIN_RECORD_WAVELENGTHS,
    IrregularitySpec,
    Profile,
    synthesize,
)
from .layout import state_name
from .model import StepPlan, magnet_track_offsets, param_row, step_plan, track_extent
from .params import ModelConfig


class IntegrationError(RuntimeError):
    """The state stopped being finite during integration."""


def check_work(cfg: ModelConfig, speed_kmh_max: float, interval_s: float, duration_s: float,
               spec: IrregularitySpec | None = None, *, coil_ripple: bool | None = None,
               interval_name: str = "simulation.output_hz", duration_name: str = "duration_s",
               record: bool = False) -> StepPlan:
    """Refuse, before any allocation, a run that asks for more work than the bounds of
    ``configs/simulation.yaml`` allow (one-line :class:`~capsule_gym.config.ConfigError`
    naming the field and the limit); return the RK4 plan of the fastest speed.

    ``interval_s`` is the output / control interval (named ``interval_name`` in errors),
    ``duration_s`` the run length; ``record`` adds the bound on recorded samples.
    """
    sim = cfg.simulation
    plan = step_plan(cfg, speed_kmh_max, interval_s, coil_ripple)
    if plan.substeps > sim.max_substeps_per_interval:
        ripple = sim.coil_ripple if coil_ripple is None else coil_ripple
        why = (f"simulation.max_step_s={sim.max_step_s:g}, points_per_ripple_period="
               f"{sim.points_per_ripple_period}" if ripple else
               f"simulation.max_step_s={sim.max_step_s:g}")
        raise ConfigError(
            f"{interval_name}: an interval of {interval_s:g} s needs {plan.substeps:.3g} RK4 "
            f"substeps at {speed_kmh_max:g} km/h ({why}); the limit is "
            f"simulation.max_substeps_per_interval={sim.max_substeps_per_interval}")
    steps = max(1, round(duration_s / interval_s))
    if steps * plan.substeps > sim.max_substeps_per_run:
        raise ConfigError(
            f"{duration_name}: {duration_s:g} s needs {steps * plan.substeps:.3g} RK4 substeps "
            f"per vehicle; the limit is simulation.max_substeps_per_run="
            f"{sim.max_substeps_per_run}")
    if record and steps > sim.max_record_samples:
        raise ConfigError(
            f"{duration_name}: {duration_s:g} s records {steps:.3g} samples; the limit is "
            f"simulation.max_record_samples={sim.max_record_samples}")
    _, length = track_extent(cfg, speed_kmh_max, duration_s)
    dx = sim.profile_dx_m
    samples = length / dx
    if spec is not None and not (spec.is_zero("vertical") and spec.is_zero("lateral")):
        if dx > spec.wavelength_min_m / 2.0:
            raise ConfigError(
                f"simulation.profile_dx_m: {dx:g} m does not resolve the irregularity's "
                f"shortest wavelength; must be <= irregularity wavelength_min_m / 2 = "
                f"{spec.wavelength_min_m / 2.0:g} m")
        longest = max(spec.longest_wavelength_m(d) for d in ("vertical", "lateral"))
        samples = max(samples, MIN_RECORD_WAVELENGTHS * longest / dx)
    if samples > sim.max_track_samples:
        raise ConfigError(
            f"{duration_name}: the guideway of {duration_s:g} s at {speed_kmh_max:g} km/h "
            f"needs {samples:.3g} samples (simulation.profile_dx_m={dx:g}, irregularity "
            f"wavelengths included); the limit is simulation.max_track_samples="
            f"{sim.max_track_samples}")
    return plan


def taper(profile: Profile, x_start_m: float, length_m: float) -> Profile:
    """Raised-cosine fade-in of the profile over ``length_m`` from ``x_start_m``.

    The vehicle starts at rest at equilibrium; the fade-in lets it run onto the irregular
    guideway instead of being released onto a step. Value and slope stay consistent
    (product rule), so the core's Hermite interpolation remains C1.
    """
    if length_m <= 0:
        return profile
    x = profile.x0_m + np.arange(profile.z.size) * profile.dx_m
    r = np.clip((x - x_start_m) / length_m, 0.0, 1.0)
    w = 0.5 - 0.5 * np.cos(np.pi * r)
    dw = np.where((r > 0) & (r < 1), 0.5 * np.pi / length_m * np.sin(np.pi * r), 0.0)
    return Profile(
        x0_m=profile.x0_m, dx_m=profile.dx_m,
        z=w * profile.z, dz=w * profile.dz + dw * profile.z,
        y=w * profile.y, dy=w * profile.dy + dw * profile.y,
    )


@dataclass(frozen=True)
class Episode:
    """Everything random about one run: the guideway seen by one vehicle."""

    profile: Profile
    spec: IrregularitySpec


def draw_episode(cfg: ModelConfig, speed_kmh: float, duration_s: float,
                 spec: IrregularitySpec, rng: np.random.Generator) -> Episode:
    """Synthesise the irregularity a vehicle meets over ``duration_s`` at ``speed_kmh``.

    The draws from ``rng`` are the same whoever calls this (simulate or the env), so a seed
    gives one trajectory everywhere.
    """
    x0, length = track_extent(cfg, speed_kmh, duration_s)
    prof = synthesize(spec, x0, length, cfg.simulation.profile_dx_m, rng)
    off_min = float(magnet_track_offsets(cfg).min())  # rear-most magnet at t = 0
    return Episode(taper(prof, off_min, cfg.simulation.irregularity_fade_in_m), spec)


@dataclass
class Fleet:
    """A batch of vehicles stepped together by the compiled core.

    Parameters
    ----------
    params : (n, NP) array
        Parameter rows (:func:`capsule_gym.physics.model.param_row`).
    profiles : sequence of Profile
        One guideway per vehicle (padded to a common length).
    plans : sequence of StepPlan
        RK4 step and steps per output interval per vehicle.
    capacity : int, optional
        Guideway samples per vehicle to allocate (at least the longest profile), so that
        later slots with longer profiles fit.
    """

    params: np.ndarray
    profiles: Sequence[Profile]
    plans: Sequence[StepPlan]
    capacity: int = 0
    states: np.ndarray = field(init=False)
    times: np.ndarray = field(init=False)
    prof: np.ndarray = field(init=False)
    status: np.ndarray = field(init=False)
    msq: np.ndarray = field(init=False)
    exc: np.ndarray = field(init=False)
    u: np.ndarray = field(init=False)
    dt: np.ndarray = field(init=False)
    nsub: np.ndarray = field(init=False)
    averaged: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = self.params.shape[0]
        g = max(self.capacity, *(p.z.size for p in self.profiles))
        rows = np.ascontiguousarray(self.params, dtype=np.float64)
        self.params = np.zeros((n, core.NP))
        self.prof = np.zeros((n, 4, g))
        self.dt = np.zeros(n)
        self.nsub = np.zeros(n, dtype=np.int64)
        self.averaged = np.zeros(n, dtype=np.int64)
        self.states = np.zeros((n, core.NS))
        self.times = np.zeros(n)
        self.status = np.zeros(n, dtype=np.int64)
        self.msq = np.zeros((n, core.NMSQ))
        self.exc = np.zeros((n, core.NPOS, 5))
        self.u = np.zeros((n, core.NU))
        for i in range(n):
            self.load(i, rows[i], self.profiles[i], self.plans[i])

    def load(self, i: int, row: np.ndarray, profile: Profile, plan: StepPlan) -> None:
        """Put a new vehicle (parameters, guideway, step) in slot ``i``, at rest at t = 0."""
        g = self.prof.shape[2]
        if profile.z.size > g:
            raise ValueError(f"profile of {profile.z.size} samples exceeds capacity {g}")
        self.params[i] = row
        self.prof[i, :, : profile.z.size] = profile.as_array()
        # hold the last sample beyond the profile's own end (never reached in range)
        self.prof[i, :, profile.z.size:] = self.prof[i, :, profile.z.size - 1: profile.z.size]
        self.params[i, core.P_X0] = profile.x0_m
        self.params[i, core.P_DX] = profile.dx_m
        self.dt[i] = plan.dt_s
        self.nsub[i] = plan.substeps
        self.averaged[i] = 1 if plan.ripple_averaged else 0
        self.states[i] = 0.0
        self.times[i] = 0.0
        self.status[i] = 0
        self.msq[i] = 0.0
        self.u[i] = 0.0
        if plan.ripple_averaged and row[core.P_RIP] != 0.0:
            # the full state starts at rest, as in a resolved run (core.ripple_onset)
            core.ripple_onset(0.0, self.states[i], self.params[i], self.prof[i], self.u[i])

    @property
    def n(self) -> int:
        return int(self.params.shape[0])

    def run(self, nout: int, record: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``nout`` output intervals; returns recorded states and accelerations."""
        m = nout if record else 0
        rec_s = np.zeros((self.n, m, core.NS))
        rec_a = np.zeros((self.n, m, core.NQ))
        core.advance(self.states, self.times, self.params, self.prof, self.u, self.dt,
                     self.nsub, self.averaged, nout, rec_s, rec_a, self.msq, self.exc,
                     self.status)
        return rec_s, rec_a

    def raise_if_failed(self) -> None:
        """Raise :class:`IntegrationError` naming time and DOF of the first failure."""
        bad = np.nonzero(self.status)[0]
        if bad.size:
            i = int(bad[0])
            idx = int(self.status[i]) - 1
            name = state_name(idx)
            raise IntegrationError(
                f"state became non-finite at t = {self.times[i]:.6f} s in {name} "
                f"(vehicle {i}); reduce the step or the excitation"
            )

    @classmethod
    def from_slots(cls, slots: Sequence[VehicleSlot], capacity: int = 0) -> Fleet:
        """A batch holding ``slots`` (see :func:`make_slot`)."""
        return cls(np.array([s.row for s in slots]), [s.profile for s in slots],
                   [s.plan for s in slots], capacity)

    def load_slot(self, i: int, slot: VehicleSlot) -> None:
        """Put ``slot`` in place ``i``, at rest at t = 0."""
        self.load(i, slot.row, slot.profile, slot.plan)


@dataclass(frozen=True)
class VehicleSlot:
    """One vehicle ready for a :class:`Fleet`: parameter row, guideway and RK4 step."""

    row: np.ndarray
    profile: Profile
    plan: StepPlan


#: a drawn vehicle: its model config, actuator lag time constant (s) and pure delay (s)
VehicleVariant = tuple[ModelConfig, float, float]


def make_slot(cfg: ModelConfig, speed_kmh: float, interval_s: float, duration_s: float,
              spec: IrregularitySpec, rng: np.random.Generator, *,
              coil_ripple: bool | None = None, actuator_tau_s: float = 0.0,
              vehicle: Callable[[np.random.Generator], VehicleVariant] | None = None
              ) -> VehicleSlot:
    """The vehicle of ``cfg`` at ``speed_kmh`` over a new guideway drawn from ``rng``.

    ``interval_s`` is the output (or control) interval the RK4 step divides, ``duration_s``
    the length of the run the guideway must cover. The work bounds are checked first
    (:func:`check_work`). ``vehicle``, if given, draws the vehicle from ``rng`` after the
    guideway (so a seed's guideway does not depend on it): the model config that replaces
    ``cfg`` in the parameter row (same design and numerics), and the actuator lag and
    delay (:func:`~.model.param_row`); ``actuator_tau_s`` is then ignored.
    """
    check_work(cfg, speed_kmh, interval_s, duration_s, spec, coil_ripple=coil_ripple,
               interval_name="interval_s")
    ep = draw_episode(cfg, speed_kmh, duration_s, spec, rng)
    if vehicle is None:
        row = param_row(cfg, speed_kmh, coil_ripple=coil_ripple, actuator_tau_s=actuator_tau_s)
    else:
        vcfg, tau, delay = vehicle(rng)
        row = param_row(vcfg, speed_kmh, coil_ripple=coil_ripple, actuator_tau_s=tau,
                        actuator_delay_s=delay)
    return VehicleSlot(row, ep.profile, step_plan(cfg, speed_kmh, interval_s, coil_ripple))


def placeholder_slot(cfg: ModelConfig, speed_range_kmh: tuple[float, float], interval_s: float,
                     duration_s: float, *, coil_ripple: bool | None = None,
                     actuator_tau_s: float = 0.0) -> tuple[VehicleSlot, int]:
    """A vehicle on a flat guideway that fills a slot until its first episode, and the
    guideway capacity (samples) that the longest episode of the speed range needs."""
    lo, hi = speed_range_kmh
    check_work(cfg, hi, interval_s, duration_s, coil_ripple=coil_ripple,
               interval_name="interval_s")
    x0, length = track_extent(cfg, hi, duration_s)
    g = math.ceil(length / cfg.simulation.profile_dx_m) + 16
    flat = Profile(x0_m=x0, dx_m=cfg.simulation.profile_dx_m, z=np.zeros(g), dz=np.zeros(g),
                   y=np.zeros(g), dy=np.zeros(g))
    row = param_row(cfg, lo, coil_ripple=coil_ripple, actuator_tau_s=actuator_tau_s)
    return VehicleSlot(row, flat, step_plan(cfg, lo, interval_s, coil_ripple)), g
