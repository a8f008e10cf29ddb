"""The known-vehicle reference (issue 30, item 6): ``known_lqg`` (the LQG designed on each
vehicle draw's own model parameters and actuator bandwidth, told them through the
privileged channel) against ``robust_lqg`` and ``lqg`` (both designed on the nominal
vehicle, never told it), per draw, on validation draws only.

``python tools/measure/known_vehicle.py [--designs A,C] [--speed 600] [--irregularity paper]
[--draws robust_benchmark,tuning] [--controllers lqg,robust_lqg,known_lqg]
[--out results/robustness/known_vehicle.json]``

The draws are ``configs/variation.yaml``'s ``seeds`` sections named by ``--draws`` (the
`robust` scenario's 910000-910019 and the tuning draws 810000-810019: validation draws,
never the sealed test draws), of the ``realistic`` variation; the env's default episode (30
s, coil ripple on), as the benchmark's `robust` scenario runs it. Writes every episode's
metrics and, per design, draw set and controller: the mean and range over the draws that
ran to the end, the draws ended, the means on the draws that every controller ran to the
end (paired), and the known-vehicle designs' cost (Riccati pairs made, s per episode, in
this process). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from capsule_gym.control.evaluate import EpisodeMetrics, run_episodes
from capsule_gym.control.factory import controller_with_env
from capsule_gym.control.policy_format import shipped_policy_dir
from capsule_gym.control.privileged import context_channel
from capsule_gym.envs.variation import variation_seeds
from capsule_gym.io import write_atomic

#: the sealed test draws are the benchmark's alone: only validation sections are allowed
ALLOWED_DRAWS: tuple[str, ...] = ("robust_benchmark", "tuning")


def _timed_designs(ctl: Any) -> dict[str, float]:
    """Wrap a known-vehicle controller's ``design_of`` to time the designs it makes."""
    cost = {"s": 0.0}
    inner = ctl.design_of

    def design_of(i: int) -> Any:
        made = ctl.designs_made
        t0 = time.perf_counter()
        out = inner(i)
        if ctl.designs_made > made:
            cost["s"] += time.perf_counter() - t0
        return out

    ctl.design_of = design_of
    return cost


def _stats(ms: list[EpisodeMetrics]) -> dict[str, Any]:
    ran = [m for m in ms if not m.terminated]
    out: dict[str, Any] = {"draws": len(ms), "ended": len(ms) - len(ran),
                           "ended_seeds": [m.seed for m in ms if m.terminated]}
    for ax in ("vertical", "lateral"):
        x = 1e3 * np.array([getattr(m, f"rms_acc_{ax}") for m in ran])
        out[f"mean_{ax}_mm_s2"] = float(x.mean()) if x.size else None
        out[f"range_{ax}_mm_s2"] = [float(x.min()), float(x.max())] if x.size else None
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", default="A,C")
    ap.add_argument("--speed", type=float, default=600.0)
    ap.add_argument("--irregularity", default="paper")
    ap.add_argument("--draws", default="robust_benchmark,tuning",
                    help="seeds sections of configs/variation.yaml: "
                         + ", ".join(ALLOWED_DRAWS))
    ap.add_argument("--controllers", default="lqg,robust_lqg,known_lqg")
    ap.add_argument("--out", default="results/robustness/known_vehicle.json")
    args = ap.parse_args(argv)
    sections = args.draws.split(",")
    for s in sections:
        if s not in ALLOWED_DRAWS:
            ap.error(f"--draws: {s!r} is not allowed; allowed values: "
                     + ", ".join(ALLOWED_DRAWS))
    names = args.controllers.split(",")
    episodes: list[dict[str, Any]] = []
    summary: dict[str, Any] = {}
    t_start = time.perf_counter()
    for design in args.designs.split(","):
        for section in sections:
            seeds = variation_seeds(section)
            cell: dict[str, Any] = {}
            per: dict[str, list[EpisodeMetrics]] = {}
            for c in names:
                base = {"design": design, "speed_kmh": args.speed,
                        "irregularity": args.irregularity}
                ctl: Any
                ctl, kw = controller_with_env(c, base, shipped_policy_dir())
                cost = _timed_designs(ctl) if getattr(ctl, "privileged", False) else None
                t0 = time.perf_counter()
                ms = run_episodes(ctl.act, seeds, {**kw, "variation": "realistic"},
                                  reset=ctl.reset, context=context_channel(ctl))
                wall = time.perf_counter() - t0
                per[c] = ms
                cell[c] = {**_stats(ms), "wall_s": wall}
                if cost is not None:
                    cell[c]["designs_made"] = int(ctl.designs_made)
                    cell[c]["design_s"] = cost["s"]
                    cell[c]["design_s_per_episode"] = cost["s"] / len(ms)
                    cell[c]["design_s_per_design"] = cost["s"] / max(1, ctl.designs_made)
                episodes += [{"design": design, "draws": section, "controller": c,
                              **m.as_dict()} for m in ms]
                s = cell[c]
                print(f"{design} {section:16s} {c:12s} "
                      f"{s['mean_vertical_mm_s2']} / {s['mean_lateral_mm_s2']}, "
                      f"ended {s['ended']}", file=sys.stderr, flush=True)
            # paired: the draws every controller ran to the end
            ok = [k for k in range(len(seeds))
                  if not any(per[c][k].terminated for c in names)]
            cell["paired"] = {"draws": [seeds[k] for k in ok], **{
                c: {f"mean_{ax}_mm_s2": float(1e3 * np.mean(
                    [getattr(per[c][k], f"rms_acc_{ax}") for k in ok])) if ok else None
                    for ax in ("vertical", "lateral")} for c in names}}
            # the earlier measurement: the first 10 draws, each controller's own
            cell["first_10"] = {c: _stats(per[c][:10]) for c in names}
            summary[f"{design}/{section}"] = cell
    print("| design | draws | " + " | ".join(names) + " |")
    print("|---|---|" + "---|" * len(names))
    for key, cell in summary.items():
        cols = []
        for c in names:
            s = cell[c]
            if s["mean_vertical_mm_s2"] is None:
                cols.append(f"all {s['draws']} ended")
                continue
            rv, rl = s["range_vertical_mm_s2"], s["range_lateral_mm_s2"]
            cols.append(f"{s['mean_vertical_mm_s2']:.2f} / {s['mean_lateral_mm_s2']:.2f} "
                        f"({rv[0]:.2f}-{rv[1]:.2f} / {rl[0]:.2f}-{rl[1]:.2f}), "
                        f"{s['ended']} ended")
        print(f"| {key.replace('/', ' | ')} | " + " | ".join(cols) + " |")
    out = {"command": "python tools/measure/known_vehicle.py " + " ".join(
               argv if argv is not None else sys.argv[1:]),
           "speed_kmh": args.speed, "irregularity": args.irregularity,
           "variation": "realistic", "controllers": names,
           "known": "model parameters (payload, secondary stiffness and damping per bogie, "
                    "EDS primary damping) and actuator bandwidth; not the actuator delay, "
                    "sensor noise levels or sensor biases",
           "rms": "carbody RMS acceleration, mm/s^2, over the draws that ran to the end",
           "wall_s": time.perf_counter() - t_start,
           "summary": summary, "episodes": episodes}
    write_atomic(Path(args.out), json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
