"""How well the shipped adaptive LQG reads the nominal vehicle, and what that costs it
against `lqg`, per speed: the diagnosis behind issue 31's target 5 (nominal `paper`
within 2x of `lqg`).

``python tools/measure/nominal_identification.py [--designs A,B,C] [--kind sensors|preview]
[--training-seeds 0,1,2] [--folders RUN,...] [--stroke-weight W]
[--out results/adaptive/nominal_identification.json]``

Per shipped folder (``--folders``: these adaptive LQG policy folders instead, e.g. runs of
``capsule-gym train --algo adaptive_lqg`` with another recipe file) and speed (300, 600,
900 km/h), on the nominal vehicle (no variation) and the first five validation guideways
(``validate.guideway`` of ``configs/seeds.yaml``, 900000-900004; never the sealed test
seeds), `paper`, 30 s:

* **identified**: each shipped folder's adaptive LQG (``policies/<design>_adaptive`` or
  ``_adaptive_preview``, ``_seed<k>`` for training seed k > 0), its estimate after 16 s
  (8 windows, the last design step) as the relative error against the nominal
  parameters, per parameter (mean over the guideways);
* **RMS**: its mean vertical and lateral RMS, `lqg`'s (``preview_lqg``'s) and the design
  family's designed on the true nominal vehicle (the folder's ``design_weights`` with the
  nominal model: what a perfect identification would give), with the ratios to `lqg`;
* ``--stroke-weight``: the family (both rows) with that stroke weight, the identifiers the
  folder's: what a design that uses more (or less) stroke costs on the same estimate;
* **validation**: the folder's own ``meta.json`` validation at 600 km/h (the recipe's,
  `paper` and `rough` on the validation draws), copied for the record.

Writes the JSON (atomically) and prints a markdown table.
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
from capsule_gym.control.adaptive import AdaptiveLQGController, load_adaptive  # noqa: E402
from capsule_gym.control.adaptive_training import RECIPE_OF_KIND, shipped_folder  # noqa: E402
from capsule_gym.control.controllers import load_gains  # noqa: E402
from capsule_gym.control.estimation import LQGWeights  # noqa: E402
from capsule_gym.control.evaluate import run_episodes  # noqa: E402
from capsule_gym.control.identifier import draw_vector, parameter_names  # noqa: E402
from capsule_gym.control.lqg import LQGController, PreviewLQGController  # noqa: E402
from capsule_gym.control.policy_env import read_meta  # noqa: E402
from capsule_gym.control.policy_format import shipped_policy_dir  # noqa: E402
from capsule_gym.envs.settings import make_settings  # noqa: E402
from capsule_gym.io import write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SPEEDS_KMH = (300.0, 600.0, 900.0)
#: the control step after which the estimate is read: the last design step (8 windows)
READ_STEP = 1600


def _mean_rms(ms: list[Any]) -> tuple[float, float]:
    return (float(np.mean([m.rms_acc_vertical for m in ms]) * 1e3),
            float(np.mean([m.rms_acc_lateral for m in ms]) * 1e3))


def _validation(result: dict[str, Any]) -> list[Any]:
    """[vertical, lateral] mean RMS (mm/s^2) and the draws ended of a ``meta.json``
    validation result (the recipe's, on the validation draws at 600 km/h)."""
    return [result["mean_vertical_mm_s2"], result["mean_lateral_mm_s2"], result["ended"]]


def measure(folder: Path, seeds: list[int], stroke_weight: float | None = None
            ) -> dict[str, Any]:
    """The rows of one adaptive LQG's policy folder (module docstring); ``stroke_weight``:
    its design family's instead of the folder's (the identifiers stay the folder's)."""
    meta = read_meta(folder)
    design, training_seed = str(meta["design"]), int(meta["seed"])
    preview = bool(meta["adaptive"]["preview"])
    family = PreviewLQGController if preview else LQGController
    gains = load_gains(design)
    reference = gains.preview_lqg if preview else gains.lqg
    if reference is None:
        raise SystemExit(f"design {design}: configs/controllers.yaml has no "
                         f"{'preview_lqg' if preview else 'lqg'} weights")
    out: dict[str, Any] = {"folder": folder.name, "design": design,
                           "training_seed": training_seed, "stroke_weight":
                           stroke_weight if stroke_weight is not None else
                           meta["adaptive"]["design_weights"]["stroke_weight"],
                           "validation_paper_mm_s2": _validation(meta["validation"]
                                                                 [meta["identifier"]]),
                           "validation_rough_mm_s2": _validation(meta["validation_rough"])}
    for speed in SPEEDS_KMH:
        kw: dict[str, Any] = {"design": design, "speed_kmh": speed, "irregularity": "paper",
                              "observation": "sensors_preview" if preview else "sensors"}
        settings = make_settings(**kw)
        ctl = load_adaptive(folder, settings)
        if stroke_weight is not None:
            rec = meta["adaptive"]
            ident = (None if rec["identify_weights"] is None else
                     from_dict(LQGWeights, rec["identify_weights"], "identify_weights"))
            ctl = AdaptiveLQGController(
                settings, ctl.identifiers, ident,
                dataclasses.replace(ctl.design_weights, stroke_weight=stroke_weight),
                sorted(ctl.design_steps), preview)
        seen: dict[str, np.ndarray] = {}

        def act(obs: np.ndarray, ctl: Any = ctl, seen: dict[str, np.ndarray] = seen
                ) -> np.ndarray:
            a = ctl.act(obs)
            if int(ctl.step[0]) == READ_STEP:
                seen["theta"] = np.array([ctl.estimate(i) for i in range(len(obs))])
            return a

        adaptive = run_episodes(act, seeds, kw, reset=ctl.reset)
        nominal = draw_vector(settings.nominal_vehicle)
        err = (seen["theta"].mean(axis=0) - nominal) / np.abs(nominal)
        lqg = family(settings, reference)
        known = family(settings, ctl.design_weights)
        ref = _mean_rms(run_episodes(lqg.act, seeds, kw, reset=lqg.reset))
        fam = _mean_rms(run_episodes(known.act, seeds, kw, reset=known.reset))
        ada = _mean_rms(adaptive)
        out[f"{speed:g}"] = {
            "estimate_error": dict(zip(parameter_names(), map(float, err), strict=True)),
            "ended": sum(m.terminated for m in adaptive),
            "adaptive_mm_s2": ada, "reference_mm_s2": ref, "family_true_nominal_mm_s2": fam,
            "adaptive_over_reference": [ada[0] / ref[0], ada[1] / ref[1]],
            "family_over_reference": [fam[0] / ref[0], fam[1] / ref[1]]}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--kind", choices=("sensors", "preview"), default="sensors")
    ap.add_argument("--training-seeds", default="0,1,2",
                    help="the shipped folders' training seeds, comma-separated")
    ap.add_argument("--folders", default=None,
                    help="adaptive LQG policy folders to measure instead of the shipped ones "
                         "(e.g. runs of capsule-gym train), comma-separated")
    ap.add_argument("--stroke-weight", type=float, default=None,
                    help="the design family's stroke weight instead of each folder's (the "
                         "folders' identifiers, designed with it)")
    ap.add_argument("--out", default=str(ROOT / "results" / "adaptive"
                                         / "nominal_identification.json"))
    args = ap.parse_args(argv)
    seeds = seed_role("validate", "guideway")[:5]
    out: dict[str, Any] = {"command": "python tools/measure/nominal_identification.py "
                           + " ".join(argv if argv is not None else sys.argv[1:]),
                           "guideway_seeds": seeds, "read_step": READ_STEP, "folders": {}}
    lines = ["| folder | km/h | adaptive / lqg, v / l | family on the true nominal / lqg "
             "| largest estimate errors |", "|---|---|---|---|---|"]
    folders = ([Path(f) for f in args.folders.split(",")] if args.folders else
               [shipped_policy_dir() / shipped_folder(RECIPE_OF_KIND[args.kind], d, int(k))
                for d in args.designs.split(",") for k in args.training_seeds.split(",")])
    for folder in folders:
        rows = measure(folder, seeds, args.stroke_weight)
        out["folders"][rows["folder"]] = rows
        for speed in SPEEDS_KMH:
            r = rows[f"{speed:g}"]
            worst = sorted(r["estimate_error"].items(), key=lambda kv: -abs(kv[1]))[:3]
            lines.append(f"| {rows['folder']} | {speed:g} | "
                         f"{r['adaptive_over_reference'][0]:.2f} / "
                         f"{r['adaptive_over_reference'][1]:.2f} | "
                         f"{r['family_over_reference'][0]:.2f} / "
                         f"{r['family_over_reference'][1]:.2f} | "
                         + ", ".join(f"{n} {v:+.1%}" for n, v in worst) + " |")
            print(lines[-1], flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_json(Path(args.out), out)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
