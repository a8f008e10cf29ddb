"""What an identified, rather than known, vehicle costs the LQG designed on it, per stroke
weight: the study behind the adaptive LQG's design family (issue 31; docs/adaptive.md).

``python tools/measure/identified_vehicle.py [--design A] [--stroke-weights 0.1,1,3,10]
[--out results/adaptive/identified_vehicle.json]``

On the validation draws (``validate.vehicles``, `paper`, 600 km/h, 30 s, ``realistic``):

* **identified**: the robust LQG drives each draw for ``ID_WINDOWS`` windows of
  ``WINDOW_STEPS`` steps; a ridge identifier (``tools/regenerate/train_adaptive.py``'s
  data and fit, the robust loop's windows of the 1000 training episodes, W = 300) reads
  them, and the estimate is their mean (its error per parameter is reported);
* the known-vehicle LQG (:class:`~capsule_gym.control.lqg.KnownLQGController`) with
  ``lqg``'s weights and each stroke weight then drives the draw from its start, told the
  true draw, the draw with the identified parameters, or the nominal vehicle: ended (and
  the earliest step an episode ends at), mean vertical and lateral RMS. The identification
  here is offline (the design knows the estimate from the first step), so the rows bound
  what an identifier of that accuracy allows; the nominal rows say how long the design
  family on the nominal vehicle may run before it must be designed again.

Writes the JSON (atomically) and prints a markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools" / "regenerate"))
WINDOW_STEPS = 300
ID_WINDOWS = 3


def main(argv: list[str] | None = None) -> int:
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--design", default="A")
    ap.add_argument("--stroke-weights", default="0.1,1,3,10")
    ap.add_argument("--out", default=str(ROOT / "results" / "adaptive" /
                                          "identified_vehicle.json"))
    args = ap.parse_args(argv)

    from capsule_gym.control import adaptive_training as at  # the recipe's data and fit
    from capsule_gym.control.controllers import load_gains
    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.control.identifier import draw_vector, fit_identifier, with_parameters
    from capsule_gym.control.lqg import KnownLQGController
    from capsule_gym.control.privileged import vehicle_draws
    from capsule_gym.envs.settings import make_settings
    from capsule_gym.envs.variation import variation_seeds
    from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv
    from capsule_gym.io import write_atomic

    recipe = at.AdaptiveRecipe(window_steps=WINDOW_STEPS, identify="robust", episodes=1000,
                               phase_duration_s=15.0)
    d = args.design
    cache = ROOT / "runs" / "adaptive" / at.windows_cache_name(d, "adaptive_lqg", recipe)
    data = at.load_windows(cache)
    if data is None:
        data = at.collect(d, "adaptive_lqg", recipe, at.train_role()[:recipe.episodes],
                          recipe.phase_duration_s)
        at.save_windows(cache, data)
    kw = at.env_kwargs(d, "adaptive_lqg", recipe.speed_kmh)
    settings = make_settings(**kw)
    ident = fit_identifier(data["features"], data["theta"],
                           draw_vector(settings.nominal_vehicle), WINDOW_STEPS)
    seeds = variation_seeds("validation")
    # the robust loop on the validation draws: the identifier's windows
    ctl = at.controller(d, "adaptive_lqg", recipe, settings, ident, [10 ** 9 * WINDOW_STEPS])
    venv = CapsuleEDSVectorEnv(num_envs=len(seeds), **kw)
    obs, info = venv.reset(seed=seeds)
    true = vehicle_draws(info["variation"])
    ctl.reset(len(seeds))
    for _ in range(ID_WINDOWS * WINDOW_STEPS):
        obs, *_ = venv.step(ctl.act(obs))
    est = np.array([ctl.estimate(i) for i in range(len(seeds))])
    theta = np.array([draw_vector(t) for t in true])
    err = np.abs(est / theta - 1.0).mean(axis=0)
    hat = [with_parameters(t, e) for t, e in zip(true, est, strict=True)]
    rows: list[dict[str, Any]] = []
    lqg = load_gains(d).lqg
    for sw in (float(x) for x in args.stroke_weights.split(",")):
        w = dataclasses.replace(lqg, stroke_weight=sw)
        nominal = [settings.nominal_vehicle] * len(seeds)
        for told, draws in (("true", true), ("identified", hat), ("nominal", nominal)):
            known = KnownLQGController(settings, w)

            def context(_: Any, mask: Any, known: Any = known, draws: Any = draws) -> None:
                known.set_context(draws, mask)

            ms = run_episodes(known.act, seeds, kw, reset=known.reset, context=context)
            ran = [m for m in ms if not m.terminated]
            ends = [m.steps for m in ms if m.terminated]
            rows.append({"stroke_weight": sw, "told": told, "ended": len(ms) - len(ran),
                         "first_end_step": min(ends) if ends else None,
                         "mean_vertical_mm_s2": float(np.mean([m.rms_acc_vertical
                                                               for m in ran]) * 1e3),
                         "mean_lateral_mm_s2": float(np.mean([m.rms_acc_lateral
                                                              for m in ran]) * 1e3)})
            print(rows[-1], flush=True)
    from capsule_gym.control.identifier import parameter_names
    out = {"command": "python tools/measure/identified_vehicle.py " + " ".join(argv or
                                                                               sys.argv[1:]),
           "design": d, "seeds": seeds, "window_steps": WINDOW_STEPS,
           "id_windows": ID_WINDOWS,
           "identification_error_mean_abs": dict(zip(parameter_names(),
                                                     map(float, err), strict=True)),
           "rows": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_atomic(Path(args.out), json.dumps(out, indent=1) + "\n")
    print("| stroke weight | told | ended (first at step) | mean vertical / lateral (mm/s^2) |")
    print("|---|---|---|---|")
    for r in rows:
        first = "" if r["first_end_step"] is None else f" (first at {r['first_end_step']})"
        print(f"| {r['stroke_weight']:g} | {r['told']} | {r['ended']} of {len(seeds)}{first} | "
              f"{r['mean_vertical_mm_s2']:.3f} / {r['mean_lateral_mm_s2']:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
