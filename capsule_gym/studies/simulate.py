"""Passive runs of the capsule on the batched core, and their summary.

:func:`simulate` is the one-vehicle case used by ``capsule-gym simulate`` and
``reproduce``; :func:`simulate_many` batches runs into one core call. Vehicles are built by
:func:`capsule_gym.physics.fleet.make_slot`, as in the Gymnasium environment, so a seed
gives one trajectory everywhere.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..envs.settings import env_default, episode_steps
from ..io import write_atomic
from ..physics import core, layout
from ..physics.fleet import Fleet, check_work, make_slot
from ..physics.guideway import resolve_irregularity
from ..physics.model import check_speed
from ..physics.params import load_model_config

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
        "bogie_rear_vertical_mm": 1e3 * q[:, layout.ZR],
        "bogie_rear_lateral_mm": 1e3 * q[:, layout.YR],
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

    design: str = field(default_factory=lambda: str(env_default("design")))
    speed_kmh: float = field(default_factory=lambda: float(env_default("speed_kmh")))
    duration_s: float = field(default_factory=lambda: float(env_default("duration_s")))
    seed: int = 0
    irregularity: str | Mapping[str, Any] = field(
        default_factory=lambda: env_default("irregularity"))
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
    slots, meta = [], []
    for r in runs:
        cfg = load_model_config(r.design, r.config)
        duration = _check_duration(r.duration_s)
        seed = _check_seed(r.seed)
        spec = resolve_irregularity(r.irregularity)
        interval = 1.0 / cfg.simulation.output_hz
        nout = episode_steps(duration, cfg.simulation.output_hz, "simulation.output_hz")
        check_work(cfg, check_speed(cfg, r.speed_kmh), interval, nout * interval, spec,
                   coil_ripple=r.coil_ripple, record=True)
        slot = make_slot(cfg, r.speed_kmh, interval, nout * interval, spec,
                         np.random.default_rng(seed), coil_ripple=r.coil_ripple)
        slots.append(slot)
        meta.append((r, cfg, slot.plan, nout, spec))
    nouts = {m[3] for m in meta}
    results: dict[int, SimResult] = {}
    # vehicles with equal record length share one core call
    for nout in sorted(nouts):
        idx = [i for i, m in enumerate(meta) if m[3] == nout]
        fleet = Fleet.from_slots([slots[i] for i in idx])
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


def simulate(design: str | None = None, speed_kmh: float | None = None,
             duration_s: float | None = None, seed: int = 0,
             irregularity: str | Mapping[str, Any] | None = None,
             config: Mapping[str, Any] | None = None,
             coil_ripple: bool | None = None) -> SimResult:
    """One passive run of the capsule (the paper's baseline).

    Arguments left at None take the env's defaults (``configs/env.yaml``, ``arguments``).

    Parameters
    ----------
    design : {"A", "B", "C"}
    speed_kmh : float
        Constant running speed; must exceed the lift-off speed.
    duration_s : float
    seed : int
        Seed of the guideway irregularity realisation.
    irregularity : str or mapping
        Preset name (``capsule_gym.physics.guideway``) or spec dict.
    config : mapping, optional
        Overrides of the model configs (``{"vehicle": {...}, "simulation": {...}}``).
    coil_ripple : bool, optional
        Override ``simulation.coil_ripple``.
    """
    given: dict[str, Any] = {"design": design, "speed_kmh": speed_kmh,
                             "duration_s": duration_s, "irregularity": irregularity}
    spec = RunSpec(**{k: v for k, v in given.items() if v is not None}, seed=seed,
                   config=config, coil_ripple=coil_ripple)
    return simulate_many([spec])[0]


def write_result(res: SimResult, out: Path) -> None:
    """``summary.json`` and ``timeseries.csv`` (t in s, channels in mm and mm/s^2)."""
    ch = res.channels()
    header = "t_s," + ",".join(ch)
    data = np.column_stack([res.t] + list(ch.values()))
    lines = [header] + [",".join(f"{x:.9g}" for x in row) for row in data]
    write_atomic(out / "timeseries.csv", "\n".join(lines) + "\n")
    write_atomic(out / "summary.json", json.dumps(res.summary, indent=2) + "\n")
