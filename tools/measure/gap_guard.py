"""Does a magnet-gap damper on top of a sensor controller end fewer varied-vehicle episodes?

``python tools/measure/gap_guard.py [--controller skyhook] [--seeds tuning]
[--designs A,B,C] [--out results/robustness/gap_guard_skyhook_tuning.json]``

The controller (a registry entry that reads ``sensors``) plus, on every actuator, the damper
of :mod:`magnet_gap_limit` (``F = c d/dt`` of the mean gap of the actuator's bogie side, on
the gap sensors), weighted by ``w = clip((r - t) / (1 - t), 0, 1)``, ``r`` the largest gap
over its limit (``env.limits.magnet_*_m``), for a threshold ``t`` > 0: it acts only as a gap
nears its limit, so that it costs no comfort elsewhere (``t = 0``: ``w = 1``, always on).
For each gain ``c`` (N s/m) and threshold of :data:`GUARDS`, it runs the draws ``--seeds``
(``configs/seeds.yaml``; ``tuning`` by default, or ``validation``) at
600 km/h with variation ``realistic`` on ``german-low`` and ``paper``, and writes per design
and guideway the episodes ended (and which draws), the mean and the worst-draw RMS of those
that ran to the end, vertical and lateral (mm/s^2), as JSON, and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("CAPSULE_GYM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from magnet_gap_limit import bogie_side_gaps  # noqa: E402

from capsule_gym.control.evaluate import run_episodes  # noqa: E402
from capsule_gym.control.factory import controller_with_env  # noqa: E402
from capsule_gym.control.policy_format import shipped_policy_dir  # noqa: E402
from capsule_gym.envs.settings import EnvSettings, make_settings  # noqa: E402
from capsule_gym.envs.variation import variation_seeds  # noqa: E402
from capsule_gym.io import write_atomic  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
#: (gain N s/m, threshold): none; always on; from 30 % and 50 % of the gap limit
GUARDS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (3e3, 0.0), (1e4, 0.3), (1e4, 0.5), (3e4, 0.5))
GUIDEWAYS = ("german-low", "paper")


def gap_guard(gain: float, threshold: float, settings: EnvSettings) -> Any:
    """The guard's normalised actions from a ``sensors`` observation batch (module docstring);
    it keeps the last gaps to difference them (one instance per episode batch)."""
    sensors = settings.sensors
    f = sensors.fields
    scale = sensors.gap_scale
    lim = settings.env.limits
    force_max = sensors.force_max
    dt = sensors.dt
    prev: dict[str, np.ndarray] = {}

    def act(obs: np.ndarray) -> np.ndarray:
        gz = obs[:, f["gap_vertical"]] * scale
        gy = obs[:, f["gap_lateral"]] * scale
        x = np.concatenate(bogie_side_gaps(gz, gy), axis=1)
        rate = (x - prev.get("x", x)) / dt
        prev["x"] = x
        r = np.maximum(np.abs(gz).max(1) / lim.magnet_vertical_m,
                       np.abs(gy).max(1) / lim.magnet_lateral_m)
        w = (np.ones_like(r) if threshold <= 0 else
             np.clip((r - threshold) / (1.0 - threshold), 0.0, 1.0))[:, None]
        return np.asarray(gain * w * rate / force_max)

    return act


def run(controller: str, design: str, irregularity: str, gain: float, threshold: float,
        seeds: list[int]) -> dict[str, Any]:
    """One controller with one guard on the draws: ended, mean and worst RMS (mm/s^2)."""
    kw0 = {"design": design, "speed_kmh": 600.0, "irregularity": irregularity,
           "variation": "realistic"}
    ctl, kw = controller_with_env(controller, kw0, shipped_policy_dir())
    settings = make_settings(**kw)
    if not settings.sensors.measures or settings.sensors.is_full:
        raise SystemExit(f"--controller: {controller} reads {kw.get('observation')!r}; "
                         "allowed: a controller on the sensors")
    guard = gap_guard(gain, threshold, settings) if gain else None

    def act(obs: np.ndarray) -> np.ndarray:
        a = np.asarray(ctl.act(obs), dtype=np.float64)
        if guard is not None:
            a = a + guard(obs)
        return np.clip(a, -1.0, 1.0).astype(np.float32)

    ms = run_episodes(act, seeds, kw, reset=ctl.reset)
    ran = [m for m in ms if not m.terminated]
    out: dict[str, Any] = {"design": design, "irregularity": irregularity, "gain_N_s_m": gain,
                           "threshold": threshold,
                           "ended": [m.seed for m in ms if m.terminated]}
    for ax in ("vertical", "lateral"):
        vals = [1e3 * getattr(m, f"rms_acc_{ax}") for m in ran]
        out[f"{ax}_mean_mm_s2"] = float(np.mean(vals)) if vals else None
        out[f"{ax}_worst_mm_s2"] = float(max(vals)) if vals else None
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--controller", default="skyhook")
    ap.add_argument("--seeds", default="tuning",
                    help="a vehicle-draw seed set of configs/seeds.yaml (tuning, validation)")
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    seeds = variation_seeds(args.seeds)
    rows = [run(args.controller, d, irr, g, t, seeds) for irr in GUIDEWAYS
            for d in args.designs.split(",") for g, t in GUARDS]
    out = Path(args.out or ROOT / "results" / "robustness"
               / f"gap_guard_{args.controller}_{args.seeds}.json")
    write_atomic(out, json.dumps({
        "command": " ".join(["python", "tools/measure/gap_guard.py", *(argv or sys.argv[1:])]),
        "controller": args.controller, "seeds": args.seeds, "speed_kmh": 600.0,
        "variation": "realistic", "rows": rows}, indent=1) + "\n")
    print("| guideway | design | gain N s/m | threshold | ended | mean vert / lat | worst |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        cell = ("all ended" if r["vertical_mean_mm_s2"] is None else
                f"{r['vertical_mean_mm_s2']:.2f} / {r['lateral_mean_mm_s2']:.2f} | "
                f"{r['vertical_worst_mm_s2']:.2f} / {r['lateral_worst_mm_s2']:.2f}")
        print(f"| {r['irregularity']} | {r['design']} | {r['gain_N_s_m']:g} | "
              f"{r['threshold']:g} | {len(r['ended'])} | {cell} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
