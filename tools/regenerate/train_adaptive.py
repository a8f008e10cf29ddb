"""Train the shipped adaptive LQGs (:mod:`capsule_gym.control.adaptive`): per design and
kind, the identifiers from the training draws, one policy folder per training seed.

``python tools/regenerate/train_adaptive.py [--designs A,B,C] [--kinds sensors,preview]
[--seeds 0,1,2] [--episodes 4000] [--phase-duration-s 6] [--refine-episodes 600]
[--duration-s 15] [--window-steps 200] [--identify nominal|robust]
[--guideways paper,german-low] [--force-weight 0.03] [--out policies] [--cache runs/adaptive]
[--resume]``

The thin driver over designs, kinds and seeds that ships into ``policies/``: the procedure
is the package's, :func:`capsule_gym.control.adaptive_training.train_adaptive` (what
``capsule-gym train --algo adaptive_lqg`` runs for one seed); the defaults of the options
are ``configs/agents/adaptive_lqg.yml``'s and ``adaptive_preview_lqg.yml``'s. Unlike
``capsule-gym train`` it trains again (its code may have changed since the last shipping)
except the identification phase's windows, cached per design and kind in ``--cache`` and
shared by the seeds; each seed's stages go to ``<cache>/stages/<folder>``, from which
``--resume`` continues an interrupted shipping (and skips the folders it finished).

Kinds: ``sensors`` (``adaptive_lqg``: the LQG of ``lqg``'s weights) and ``preview``
(``adaptive_preview_lqg``: the preview LQG of ``preview_lqg``'s weights), both with the
stroke weight ``DESIGN_STROKE_WEIGHT`` and the force weight ``DESIGN_FORCE_WEIGHT``,
designed on the identified vehicle. Until the first
design (the identification phase) the same family runs on the nominal vehicle
(``--identify nominal``, the default) or the robust LQG (``robust``). Procedure
(reproducible; each folder's ``meta.json`` records its command, data and validation):

* **data** (once per design and kind, cached in ``--cache``): the identification-phase
  controller drives ``--episodes`` episodes of the training role (``configs/seeds.yaml``
  ``train``: its ``episodes``, then its ``eval`` seeds) of the ``realistic`` variation,
  ``--phase-duration-s`` long, in batches of 50 on the ``--guideways`` in turn (the
  benchmark's `paper` and `rough`, so that the identifier reads a vehicle on either): the
  first half at 600 km/h, the rest at 300-900 km/h; every window of ``--window-steps``
  control steps gives one feature vector (:class:`~capsule_gym.control.adaptive.
  FeatureMap`, as the controller computes it) and its label, the episode's drawn vehicle
  (privileged, training only);
* **fit** (per training seed k): the windows of a random two-thirds of the episodes
  (``numpy`` generator seeded by k), two candidates: ridge regression and an ELU network
  (256, 256; torch seeded by k); each validated with one design, after the first window;
* **DAgger round** (``--refine-episodes`` > 0; Ross et al. 2011): the better candidate
  drives that many of the seed's episodes, ``--duration-s`` long, designing once; the
  windows after its design (the adapted loop's, which the first identifier never saw),
  labelled with the vehicle, train a second identifier (ridge); the refined controller
  designs again after two, four and eight windows on the mean estimate, the first window
  read by the first identifier and the later ones by the second;
* **selection** on the validation draws (``validate.vehicles``, 910000-910019, 600 km/h,
  `paper`, 30 s, coil ripple, as the benchmark's `robust` scenario runs them): the candidate
  that ends no draw with the lower vertical + lateral mean RMS. Never the sealed test draws:
  ``capsule-gym benchmark`` judges;
* the chosen one goes to ``<out>/<design>_adaptive[_preview]/`` (seed 0) or
  ``..._seed<k>/``, with ``meta.json`` (env, command, the controller's weights and design
  steps, every candidate's validation results, and the chosen one's on the same draws on
  `rough`, ``validation_rough``, for the record: it chooses nothing).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]


def _threads() -> None:
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


#: --option -> the recipe's key (and how to read it); None: the recipe file's value
_OPTIONS: dict[str, tuple[str, Any]] = {
    "identify": ("identify", str), "phase_duration_s": ("phase_duration_s", float),
    "window_steps": ("window_steps", int), "refine_episodes": ("refine_episodes", int),
    "guideways": ("guideways", lambda t: t.split(",")),
    "force_weight": ("force_weight", float), "episodes": ("episodes", int),
    "duration_s": ("duration_s", float),
}


def recipe_for(algo: str, args: argparse.Namespace) -> Any:
    """The recipe of ``algo``: its shipped file's settings with the options given."""
    from capsule_gym.config import ConfigError
    from capsule_gym.control.adaptive_training import load_recipe, make_recipe

    base = load_recipe(algo).record()
    given = {key: read(args.__dict__[opt]) for opt, (key, read) in _OPTIONS.items()
             if args.__dict__[opt] is not None}
    try:
        return make_recipe(algo, {**base, **given}, "train_adaptive.py")
    except ConfigError as exc:
        sys.exit(str(exc))


def main(argv: list[str] | None = None) -> int:
    _threads()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--kinds", default="sensors,preview")
    ap.add_argument("--identify", choices=("nominal", "robust"), default=None,
                    help="the controller until the first design: the design family on the "
                         "nominal vehicle, or the robust LQG (default: the recipe file's, "
                         "nominal)")
    ap.add_argument("--phase-duration-s", type=float, default=None,
                    help="episode length of the identification phase's data (default: the "
                         "recipe file's, 6)")
    ap.add_argument("--window-steps", type=int, default=None,
                    help="the identifier's window, control steps (the first design's step; "
                         "default: the recipe file's, 200)")
    ap.add_argument("--refine-episodes", type=int, default=None,
                    help="training episodes of the DAgger round (0: none; default: the "
                         "recipe file's, 600)")
    ap.add_argument("--guideways", default=None,
                    help="irregularity spectra of the training episodes, in turn per batch "
                         "(default: the recipe file's, paper,german-low)")
    ap.add_argument("--force-weight", type=float, default=None,
                    help="the design family's force weight (default: the recipe file's, 0.03)")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--episodes", type=int, default=None,
                    help="training episodes of the data (default: the recipe file's, 4000)")
    ap.add_argument("--duration-s", type=float, default=None,
                    help="episode length of the DAgger round (default: the recipe file's, 15)")
    ap.add_argument("--out", default=str(ROOT / "policies"))
    ap.add_argument("--cache", default=str(ROOT / "runs" / "adaptive"))
    ap.add_argument("--resume", action="store_true",
                    help="resume each seed from its completed stages in <cache>/stages and "
                         "skip the folders already trained with these settings (as "
                         "capsule-gym train does; only while the code is unchanged since)")
    args = ap.parse_args(argv)
    from capsule_gym.control.adaptive_training import (
        RECIPE_OF_KIND,
        shipped_folder,
        train_adaptive,
        windows_cache_name,
    )
    from capsule_gym.control.policy_env import read_meta

    for kind in args.kinds.split(","):
        if kind not in RECIPE_OF_KIND:
            sys.exit(f"--kinds: {kind!r} is not known; allowed: " + ", ".join(RECIPE_OF_KIND))
    command = "python tools/regenerate/train_adaptive.py " + " ".join(
        sys.argv[1:] if argv is None else argv)
    cache = Path(args.cache)
    for design in args.designs.split(","):
        for kind in args.kinds.split(","):
            algo = RECIPE_OF_KIND[kind]
            recipe = recipe_for(algo, args)
            windows = cache / windows_cache_name(design, algo, recipe)
            for seed in (int(s) for s in args.seeds.split(",")):
                name = shipped_folder(algo, design, seed)
                folder = Path(args.out) / name
                train_adaptive(algo, design, folder, seed=seed, recipe=recipe,
                               command=command, windows_path=windows,
                               stages_dir=cache / "stages" / name, resume=args.resume)
                meta = read_meta(folder)
                best = meta["identifier"]
                print({"folder": str(folder), "chosen": best, **meta["validation"][best]},
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
