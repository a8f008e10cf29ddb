"""The adaptive LQG's design family under other LQ weights, designed on each vehicle's true
parameters: what its force weight does on varied vehicles, and what keeping the bogies off
their magnet-gap limits (a magnet-gap term in the LQ cost) costs in comfort.

``python tools/measure/family_weights.py [--designs A,B,C]
[--grid 0.001:0,0.01:0,0.03:0,0.1:0,0.03:300,0.03:1000,0.03:3000] [--lateral 0]
[--out results/adaptive/family_weights.json]``

Per design: the design family of the shipped ``policies/<design>_adaptive/`` (its
``meta.json`` ``adaptive.design_weights``) with, per ``--grid`` point ``fw:gw``, the force
weight fw and ``gap_vertical_weight`` gw (``gap_lateral_weight`` ``--lateral`` times it):
the LQ cost's gw mean_k (g_k / limit)^2 / 2 on the magnet gaps
(:func:`capsule_gym.control.controllers.lqr_gain`). Each is designed on the draw's own
parameters (``known_lqg``, privileged: no identification error) and run on the 20 tuning
and 20 validation draws of the ``realistic`` variation at 600 km/h, 30 s, coil ripple on,
on ``german-low`` (the benchmark's `rough`, as ``robust_rough`` runs it) and on `paper`
(the validation draws, as ``robust_paper``); the passive vehicle on the same `rough` draws
is the reference. And on the nominal vehicle (no variation: ``lqg``'s filter with the
family's gain) on the first five validation guideways (``validate.guideway``,
900000-900004), `paper`, at 300, 600 and 900 km/h: what the weights cost there. Written:
per grid point, the draws ended, those of them the passive vehicle survives, and the mean
RMS (vertical, lateral, mm/s^2) of the draws run to the end; never the sealed test draws.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("CAPSULE_GYM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from capsule_gym.config import from_dict, seed_role  # noqa: E402
from capsule_gym.control.controllers import PassiveController  # noqa: E402
from capsule_gym.control.estimation import LQGWeights  # noqa: E402
from capsule_gym.control.evaluate import EpisodeMetrics, run_episodes  # noqa: E402
from capsule_gym.control.lqg import KnownLQGController, LQGController  # noqa: E402
from capsule_gym.control.policy_env import read_meta  # noqa: E402
from capsule_gym.control.policy_format import shipped_policy_dir  # noqa: E402
from capsule_gym.control.privileged import context_channel  # noqa: E402
from capsule_gym.envs.settings import make_settings  # noqa: E402
from capsule_gym.envs.variation import variation_seeds  # noqa: E402
from capsule_gym.io import write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
#: the default grid, force_weight:gap_vertical_weight: the force weight at no gap term,
#: then the gap term at the shipped family's force weight
GRID = "0.001:0,0.01:0,0.03:0,0.1:0,0.03:300,0.03:1000,0.03:3000"
#: the nominal vehicle's speeds (the default benchmark's)
NOMINAL_SPEEDS_KMH = (300.0, 600.0, 900.0)


def env_kwargs(design: str, irregularity: str) -> dict[str, Any]:
    """The benchmark's `robust` scenario at 600 km/h on ``irregularity``."""
    return {"design": design, "speed_kmh": 600.0, "irregularity": irregularity,
            "variation": "realistic", "coil_ripple": True, "observation": "sensors"}


def summary(ms: list[EpisodeMetrics], passive_ended: set[int] | None) -> dict[str, Any]:
    """Draws ended (seed, reason, step), those the passive vehicle survives, mean RMS."""
    ran = [m for m in ms if not m.terminated]
    out: dict[str, Any] = {
        "ended": [[m.seed, m.termination_reason, m.steps] for m in ms if m.terminated],
        "mean_vertical_mm_s2": float(np.mean([m.rms_acc_vertical for m in ran]) * 1e3)
        if ran else None,
        "mean_lateral_mm_s2": float(np.mean([m.rms_acc_lateral for m in ran]) * 1e3)
        if ran else None}
    if passive_ended is not None:
        out["ended_passive_survives"] = sorted(m.seed for m in ms
                                               if m.terminated and m.seed not in passive_ended)
    return out


def family(design: str) -> LQGWeights:
    """The design family of the shipped ``<design>_adaptive`` folder."""
    meta = read_meta(shipped_policy_dir() / f"{design}_adaptive")
    return from_dict(LQGWeights, meta["adaptive"]["design_weights"], "design_weights")


def nominal(design: str, weights: LQGWeights, seeds: list[int]) -> dict[str, Any]:
    """The family with ``weights`` on the nominal vehicle (it is ``lqg``'s filter with the
    family's gain), `paper`, per speed of :data:`NOMINAL_SPEEDS_KMH`: mean RMS (mm/s^2)."""
    out = {}
    for speed in NOMINAL_SPEEDS_KMH:
        kw: dict[str, Any] = {"design": design, "speed_kmh": speed, "irregularity": "paper",
                              "observation": "sensors"}
        ctl = LQGController(make_settings(**kw), weights)
        ms = run_episodes(ctl.act, seeds, kw, reset=ctl.reset)
        out[f"{speed:g}"] = summary(ms, None)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--grid", default=GRID,
                    help="force_weight:gap_vertical_weight points, comma-separated")
    ap.add_argument("--lateral", type=float, default=0.0,
                    help="gap_lateral_weight as a multiple of gap_vertical_weight")
    ap.add_argument("--out", default=str(ROOT / "results" / "adaptive"
                                         / "family_weights.json"))
    args = ap.parse_args(argv)
    rough = [*variation_seeds("tuning"), *variation_seeds("validation")]
    paper = list(variation_seeds("validation"))
    guideways = seed_role("validate", "guideway")[:5]
    out: dict[str, Any] = {"command": "python tools/measure/family_weights.py "
                           + " ".join(argv if argv is not None else sys.argv[1:]),
                           "rough_seeds": rough, "paper_seeds": paper,
                           "nominal_guideway_seeds": guideways, "designs": {}}
    lines = ["| design | force weight | gap weight | rough: ended (passive survives) "
             "| rough RMS v / l | paper RMS v / l |", "|---|---|---|---|---|---|"]
    for d in args.designs.split(","):
        kw = env_kwargs(d, "german-low")
        passive = summary(run_episodes(PassiveController().act, rough, kw), None)
        ended = {e[0] for e in passive["ended"]}
        rows: dict[str, Any] = {"passive": passive}
        base = family(d)
        for point in args.grid.split(","):
            fw, w = (float(x) for x in point.split(":"))
            weights = dataclasses.replace(base, force_weight=fw, gap_vertical_weight=w,
                                          gap_lateral_weight=args.lateral * w)
            row: dict[str, Any] = {"force_weight": fw, "gap_vertical_weight": w,
                                   "gap_lateral_weight": args.lateral * w}
            for name, irr, seeds in (("rough", "german-low", rough), ("paper", "paper", paper)):
                kwi = env_kwargs(d, irr)
                ctl = KnownLQGController(make_settings(**kwi), weights)
                ms = run_episodes(ctl.act, seeds, kwi, reset=ctl.reset,
                                  context=context_channel(ctl))
                row[name] = summary(ms, ended if name == "rough" else None)
            row["nominal"] = nominal(d, weights, guideways)
            rows[f"{fw:g}:{w:g}"] = row
            r, p = row["rough"], row["paper"]
            rv = ("-" if r["mean_vertical_mm_s2"] is None
                  else f"{r['mean_vertical_mm_s2']:.2f} / {r['mean_lateral_mm_s2']:.2f}")
            lines.append(f"| {d} | {fw:g} | {w:g} | {len(r['ended'])} "
                         f"({', '.join(map(str, r['ended_passive_survives'])) or 'none'}) "
                         f"| {rv} | {p['mean_vertical_mm_s2']:.3f} / "
                         f"{p['mean_lateral_mm_s2']:.3f} |")
            print(lines[-1], flush=True)
        out["designs"][d] = rows
        lines.append(f"| {d} | passive | | {len(passive['ended'])} | "
                     f"{passive['mean_vertical_mm_s2']:.2f} / "
                     f"{passive['mean_lateral_mm_s2']:.2f} | |")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_json(Path(args.out), out)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
