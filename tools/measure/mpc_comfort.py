"""The MPC rows' ride comfort beside their LQGs on the same seeds, and whether the
constraints prevent the episodes that end on ``rough``.

``python tools/measure/mpc_comfort.py [--out results/mpc/comfort.json] [--duration-s 30]
[--rows mpc,...] [--sets robust_rough,...] [--mpc horizon_steps=100,control_moves=10]``

Design A at 600 km/h, 30 s episodes, the eight sensor rows (lqg, robust_lqg, mpc,
robust_mpc and their preview versions) on four sets of the validation role:

* ``paper`` and ``rough``: the nominal vehicle on the benchmark's nominal seeds
  900000-900002 (:data:`~capsule_gym.studies.benchmark_spec.HELD_OUT_SEED0` on);
* ``robust_paper`` and ``robust_rough``: the ``realistic`` vehicle draws 910000-910002 (the
  first three of ``configs/variation.yaml``'s ``robust_benchmark`` seeds), the vehicles on
  which the LQGs' ``rough`` episodes end.

Written per row and set: each episode's RMS (vertical, lateral, mm/s^2), peak force (kN),
stroke use and how it ended, and for the MPC rows OSQP's outcome counts, with the MPC
settings (``configs/mpc.yaml``) they ran with. A cell already in ``--out`` (of the same
settings and duration) is kept: an interrupted run resumes; the file is rewritten after
each cell. ``--mpc`` replaces settings of ``configs/mpc.yaml`` for this run (write it to
its own ``--out``).

"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS",
           "CAPSULE_GYM_THREADS"):
    os.environ.setdefault(_v, "1")

from capsule_gym.config import from_dict  # noqa: E402
from capsule_gym.control.evaluate import run_episodes  # noqa: E402
from capsule_gym.control.factory import controller_with_env  # noqa: E402
from capsule_gym.control.mpc import MPCController, MPCSettings, load_mpc_settings  # noqa: E402
from capsule_gym.envs.variation import variation_seeds  # noqa: E402
from capsule_gym.io import write_json  # noqa: E402
from capsule_gym.studies.benchmark_spec import HELD_OUT_SEED0  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ROWS = ("lqg", "mpc", "robust_lqg", "robust_mpc", "preview_lqg", "preview_mpc",
        "robust_preview_lqg", "robust_preview_mpc")
N_SEEDS = 3


def sets() -> dict[str, tuple[str, str, list[int]]]:
    """Set -> (guideway preset, variation preset, seeds)."""
    nominal = [HELD_OUT_SEED0 + k for k in range(N_SEEDS)]
    draws = variation_seeds("robust_benchmark")[:N_SEEDS]
    return {"paper": ("paper", "none", nominal), "rough": ("german-low", "none", nominal),
            "robust_paper": ("paper", "realistic", draws),
            "robust_rough": ("german-low", "realistic", draws)}


def run_cell(name: str, irregularity: str, variation: str, seeds: list[int],
             duration_s: float, mpc: MPCSettings) -> dict[str, Any]:
    kw0 = {"design": "A", "speed_kmh": 600.0, "irregularity": irregularity,
           "variation": variation, "duration_s": duration_s}
    ctl, kw = controller_with_env(name, kw0, ROOT / "policies")
    if isinstance(ctl, MPCController):
        ctl.mpc = mpc  # its QPs are built at their first use, with these settings
    t0 = time.process_time()
    ms = run_episodes(ctl.act, seeds, kw, reset=ctl.reset)
    out: dict[str, Any] = {"cpu_s": time.process_time() - t0, "episodes": [
        {"seed": m.seed, "rms_vertical_mm_s2": 1e3 * m.rms_acc_vertical,
         "rms_lateral_mm_s2": 1e3 * m.rms_acc_lateral, "peak_force_kN": m.peak_force_kN,
         "stroke_use": m.stroke_use, "steps": m.steps,
         "terminated": m.termination_reason if m.terminated else ""} for m in ms]}
    counts = getattr(ctl, "status_counts", None)
    if counts is not None:
        out["osqp_outcomes"] = dict(counts)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "results" / "mpc" / "comfort.json"))
    ap.add_argument("--duration-s", type=float, default=30.0)
    ap.add_argument("--rows", default=",".join(ROWS))
    ap.add_argument("--sets", default=",".join(sets()))
    ap.add_argument("--mpc", default="", help="KEY=VALUE,...: MPC settings replaced")
    args = ap.parse_args(argv)
    base = load_mpc_settings()
    over = {}
    for item in filter(None, args.mpc.split(",")):
        key, _, value = item.partition("=")
        over[key] = float(value) if "." in value or "e" in value else int(value)
    mpc = from_dict(MPCSettings, {**base.__dict__, **over}, "mpc")
    out = Path(args.out)
    doc: dict[str, Any] = json.loads(out.read_text()) if out.is_file() else {}
    if doc.get("duration_s", args.duration_s) != args.duration_s:
        doc = {}
    settings = mpc.__dict__
    if doc.get("mpc_settings", settings) != settings:
        doc = {}  # cells of other MPC settings: measure again
    doc.update(command="python tools/measure/mpc_comfort.py", design="A", speed_kmh=600.0,
               duration_s=args.duration_s, mpc_settings=settings,
               sets={k: {"irregularity": g, "variation": v, "seeds": s}
                     for k, (g, v, s) in sets().items()})
    cells = doc.setdefault("cells", {})
    for set_name, (irr, var, seeds) in sets().items():
        if set_name not in args.sets.split(","):
            continue
        for name in args.rows.split(","):
            key = f"{set_name}/{name}"
            if key in cells:
                continue
            cells[key] = run_cell(name, irr, var, seeds, args.duration_s, mpc)
            eps = cells[key]["episodes"]
            print(f"{key:32s} " + "  ".join(
                f"{e['rms_vertical_mm_s2']:6.2f}/{e['rms_lateral_mm_s2']:5.2f}"
                + (f" [{e['terminated']} @{e['steps']}]" if e["terminated"] else "")
                for e in eps) + f"  ({cells[key]['cpu_s']:.0f} s)", flush=True)
            write_json(out, doc)
    write_json(out, doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
