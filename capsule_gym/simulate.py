"""Passive (or open-loop) runs of the capsule on the batched core, and their summary.

:class:`Fleet` owns the arrays of a batch of vehicles and calls :func:`core.advance`;
:func:`simulate` is the one-vehicle case used by ``capsule-gym simulate``, ``reproduce``
and, through the same :func:`draw_episode`, the Gymnasium environment.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import core
from .config import ConfigError
from .guideway import IrregularitySpec, Profile, resolve_irregularity, synthesize
from .model import StepPlan, magnet_track_offsets, param_row, step_plan, track_extent
from .params import ModelConfig, load_model_config


class IntegrationError(RuntimeError):
    """The state stopped being finite during integration."""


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
        Parameter rows (:func:`capsule_gym.model.param_row`).
    profiles : sequence of Profile
        One guideway per vehicle (padded to a common length).
    plans : sequence of StepPlan
        RK4 step and steps per output interval per vehicle.
    """

    params: np.ndarray
    profiles: Sequence[Profile]
    plans: Sequence[StepPlan]
    states: np.ndarray = field(init=False)
    times: np.ndarray = field(init=False)
    prof: np.ndarray = field(init=False)
    status: np.ndarray = field(init=False)
    msq: np.ndarray = field(init=False)
    exc: np.ndarray = field(init=False)
    u: np.ndarray = field(init=False)
    dt: np.ndarray = field(init=False)
    nsub: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = self.params.shape[0]
        g = max(p.z.size for p in self.profiles)
        rows = np.ascontiguousarray(self.params, dtype=np.float64)
        self.params = np.zeros((n, core.NP))
        self.prof = np.zeros((n, 4, g))
        self.dt = np.zeros(n)
        self.nsub = np.zeros(n, dtype=np.int64)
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
        self.states[i] = 0.0
        self.times[i] = 0.0
        self.status[i] = 0
        self.msq[i] = 0.0
        self.u[i] = 0.0

    @property
    def n(self) -> int:
        return int(self.params.shape[0])

    def run(self, nout: int, record: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``nout`` output intervals; returns recorded states and accelerations."""
        m = nout if record else 0
        rec_s = np.zeros((self.n, m, core.NS))
        rec_a = np.zeros((self.n, m, core.NQ))
        core.advance(self.states, self.times, self.params, self.prof, self.u, self.dt,
                     self.nsub, nout, rec_s, rec_a, self.msq, self.exc, self.status)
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


def state_name(idx: int) -> str:
    """Name of state component ``idx`` (a DOF, its rate, or an actuator force)."""
    if idx < core.NQ:
        return core.DOF_NAMES[idx]
    if idx < 2 * core.NQ:
        return "d/dt " + core.DOF_NAMES[idx - core.NQ]
    return f"actuator force {idx - 2 * core.NQ}"


SUMMARY_KEYS: tuple[str, ...] = (
    "bogie_front_vertical_mm", "bogie_front_lateral_mm", "bogie_rear_vertical_mm",
    "bogie_rear_lateral_mm", "carbody_vertical_acc_mm_s2", "carbody_lateral_acc_mm_s2",
)


@dataclass
class SimResult:
    """Time histories of one run (SI units) and its summary."""

    t: np.ndarray        # (m,) s
    q: np.ndarray        # (m, 15) displacements
    dq: np.ndarray       # (m, 15) rates
    acc: np.ndarray      # (m, 15) accelerations
    summary: dict[str, Any]

    def channels(self) -> dict[str, np.ndarray]:
        """The summary channels in their reported units (mm and mm/s^2)."""
        return channels(self.q, self.acc)


def channels(q: np.ndarray, acc: np.ndarray) -> dict[str, np.ndarray]:
    """Bogie displacements (mm) and carbody accelerations at the centre (mm/s^2)."""
    return {
        "bogie_front_vertical_mm": 1e3 * q[:, core.ZF],
        "bogie_front_lateral_mm": 1e3 * q[:, core.YF],
        "bogie_rear_vertical_mm": 1e3 * q[:, core.ZR],
        "bogie_rear_lateral_mm": 1e3 * q[:, core.YR],
        "carbody_vertical_acc_mm_s2": 1e3 * acc[:, core.ZC],
        "carbody_lateral_acc_mm_s2": 1e3 * acc[:, core.YC],
    }


def summarize(q: np.ndarray, acc: np.ndarray) -> dict[str, dict[str, float]]:
    """RMS and peak (max |x|) of each summary channel."""
    ch = channels(q, acc)
    return {
        "rms": {k: float(np.sqrt(np.mean(v * v))) for k, v in ch.items()},
        "peak": {k: float(np.max(np.abs(v))) for k, v in ch.items()},
    }


@dataclass(frozen=True)
class RunSpec:
    """One passive run: design, speed, duration, seed and guideway."""

    design: str = "A"
    speed_kmh: float = 600.0
    duration_s: float = 30.0
    seed: int = 0
    irregularity: str | Mapping[str, Any] = "paper"
    config: Mapping[str, Any] | None = None
    coil_ripple: bool | None = None


def _check_duration(duration_s: object) -> float:
    if isinstance(duration_s, bool) or not isinstance(duration_s, int | float) or not (
        0 < float(duration_s) < math.inf
    ):
        raise ConfigError(f"duration_s: must be a positive finite number of seconds, "
                          f"got {duration_s!r}")
    return float(duration_s)


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or int(seed) < 0:
        raise ConfigError(f"seed: must be a non-negative integer, got {seed!r}")
    return int(seed)


def simulate_many(runs: Sequence[RunSpec]) -> list[SimResult]:
    """Run several passive simulations in one batched core call."""
    rows, profiles, plans, meta = [], [], [], []
    for r in runs:
        cfg = load_model_config(r.design, r.config)
        duration = _check_duration(r.duration_s)
        seed = _check_seed(r.seed)
        spec = resolve_irregularity(r.irregularity)
        row = param_row(cfg, r.speed_kmh, coil_ripple=r.coil_ripple)
        interval = 1.0 / cfg.simulation.output_hz
        nout = max(1, round(duration / interval))
        plan = step_plan(cfg, r.speed_kmh, interval, r.coil_ripple)
        ep = draw_episode(cfg, r.speed_kmh, nout * interval, spec, np.random.default_rng(seed))
        rows.append(row)
        profiles.append(ep.profile)
        plans.append(plan)
        meta.append((r, cfg, plan, nout, spec))
    nouts = {m[3] for m in meta}
    results: dict[int, SimResult] = {}
    # vehicles with equal record length share one core call
    for nout in sorted(nouts):
        idx = [i for i, m in enumerate(meta) if m[3] == nout]
        fleet = Fleet(np.array([rows[i] for i in idx]), [profiles[i] for i in idx],
                      [plans[i] for i in idx])
        rec_s, rec_a = fleet.run(nout)
        fleet.raise_if_failed()
        for k, i in enumerate(idx):
            r, cfg, plan, _, spec = meta[i]
            q = rec_s[k, :, : core.NQ]
            dq = rec_s[k, :, core.NQ: 2 * core.NQ]
            acc = rec_a[k]
            t = plan.interval_s * np.arange(1, nout + 1)
            summary: dict[str, Any] = {
                "design": r.design, "speed_kmh": float(r.speed_kmh),
                "duration_s": float(nout * plan.interval_s), "seed": int(r.seed),
                "irregularity": r.irregularity if isinstance(r.irregularity, str)
                else dict(r.irregularity),
                "force_law": cfg.simulation.force_law,
                "coil_ripple": bool(fleet.params[k, core.P_RIP]),
                "dt_s": plan.interval_s, "substeps": plan.substeps,
                "integrator_dt_s": plan.dt_s,
                "running_height_mm": 1e3 * fleet.params[k, core.P_ZEQ],
            }
            summary.update(summarize(q, acc))
            results[i] = SimResult(t, q, dq, acc, summary)
    return [results[i] for i in range(len(meta))]


def simulate(design: str = "A", speed_kmh: float = 600.0, duration_s: float = 30.0,
             seed: int = 0, irregularity: str | Mapping[str, Any] = "paper",
             config: Mapping[str, Any] | None = None,
             coil_ripple: bool | None = None) -> SimResult:
    """One passive run of the capsule (the paper's baseline).

    Parameters
    ----------
    design : {"A", "B", "C"}
    speed_kmh : float
        Constant running speed; must exceed the lift-off speed.
    duration_s : float
    seed : int
        Seed of the guideway irregularity realisation.
    irregularity : str or mapping
        Preset name (``capsule_gym.guideway``) or spec dict.
    config : mapping, optional
        Overrides of the model configs (``{"vehicle": {...}, "simulation": {...}}``).
    coil_ripple : bool, optional
        Override ``simulation.coil_ripple``.
    """
    return simulate_many([RunSpec(design, speed_kmh, duration_s, seed, irregularity, config,
                                  coil_ripple)])[0]


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_result(res: SimResult, out: Path) -> None:
    """``summary.json`` and ``timeseries.csv`` (t in s, channels in mm and mm/s^2)."""
    ch = res.channels()
    header = "t_s," + ",".join(ch)
    data = np.column_stack([res.t] + list(ch.values()))
    lines = [header] + [",".join(f"{x:.9g}" for x in row) for row in data]
    write_atomic(out / "timeseries.csv", "\n".join(lines) + "\n")
    write_atomic(out / "summary.json", json.dumps(res.summary, indent=2) + "\n")
