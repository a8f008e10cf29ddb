"""Which varied vehicles end on the `rough` guideway, per sensor controller and the
known-vehicle reference: is an ending the identification's or the design family's?

``python tools/measure/rough_endings.py [--seeds tuning,validation] [--designs A,B,C]
[--controllers passive,skyhook,robust_lqg,known_lqg,adaptive_lqg,adaptive_preview_lqg]
[--out results/adaptive/rough_endings.json]``

Each controller (a registry entry; learned ones from ``policies/``) drives the draws of
``--seeds`` (``configs/seeds.yaml``: the ``tuning`` and ``validation`` vehicle draws, never
the sealed test ones) of the ``realistic`` variation at 600 km/h on ``german-low`` (the
benchmark's `rough` guideway), 30 s, coil ripple on, as the benchmark's ``robust_rough``
runs them. Written per design and controller: the draws ended (seed, reason, step), the
draws ended that the passive vehicle survives, and the mean RMS (vertical, lateral, mm/s^2)
of those that ran to the end; a table is printed. ``known_lqg`` is told each draw's model
parameters (privileged): a draw it ends too is not lost for want of identifying the
vehicle.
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

from capsule_gym.control.evaluate import run_episodes  # noqa: E402
from capsule_gym.control.factory import controller_with_env  # noqa: E402
from capsule_gym.control.policy_format import shipped_policy_dir  # noqa: E402
from capsule_gym.control.privileged import context_channel  # noqa: E402
from capsule_gym.envs.variation import variation_seeds  # noqa: E402
from capsule_gym.io import write_atomic  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CONTROLLERS = ("passive", "skyhook", "robust_lqg", "known_lqg", "adaptive_lqg",
               "adaptive_preview_lqg")


def run(design: str, controller: str, seeds: list[int]) -> dict[str, Any]:
    """One controller on the draws (module docstring)."""
    kw = {"design": design, "speed_kmh": 600.0, "irregularity": "german-low",
          "variation": "realistic", "coil_ripple": True}
    ctl, ckw = controller_with_env(controller, kw, shipped_policy_dir())
    ms = run_episodes(ctl.act, seeds, ckw, reset=ctl.reset, context=context_channel(ctl))
    ran = [m for m in ms if not m.terminated]
    return {"ended": [[m.seed, m.termination_reason, m.steps] for m in ms if m.terminated],
            "mean_vertical_mm_s2": float(np.mean([m.rms_acc_vertical for m in ran]) * 1e3)
            if ran else None,
            "mean_lateral_mm_s2": float(np.mean([m.rms_acc_lateral for m in ran]) * 1e3)
            if ran else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="tuning,validation",
                    help="vehicle-draw sets, comma-separated: tuning, validation")
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--out", default=str(ROOT / "results" / "adaptive" / "rough_endings.json"))
    args = ap.parse_args(argv)
    seeds = [s for name in args.seeds.split(",") for s in variation_seeds(name)]
    names = args.controllers.split(",")
    out: dict[str, Any] = {"command": "python tools/measure/rough_endings.py "
                           + " ".join(argv if argv is not None else sys.argv[1:]),
                           "seeds": seeds, "designs": {}}
    lines = ["| design | controller | ended | ended, passive survives | mean RMS v / l |",
             "|---|---|---|---|---|"]
    for d in args.designs.split(","):
        rows = {c: run(d, c, seeds) for c in names}
        passive = {e[0] for e in rows["passive"]["ended"]} if "passive" in rows else set()
        for c, r in rows.items():
            r["ended_passive_survives"] = sorted(e[0] for e in r["ended"]
                                                 if e[0] not in passive)
            v, lat = r["mean_vertical_mm_s2"], r["mean_lateral_mm_s2"]
            lines.append(f"| {d} | {c} | {len(r['ended'])} of {len(seeds)} | "
                         f"{', '.join(map(str, r['ended_passive_survives'])) or '-'} | "
                         + ("-" if v is None else f"{v:.2f} / {lat:.2f}") + " |")
            print(lines[-1], flush=True)
        out["designs"][d] = rows
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(out, indent=1) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
