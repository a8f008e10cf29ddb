"""Train the shipped adaptive LQGs (:mod:`capsule_gym.control.adaptive`): per design and
kind, the identifiers from the training draws, one policy folder per training seed.

``python tools/regenerate/train_adaptive.py [--designs A,B,C] [--kinds sensors,preview]
[--seeds 0,1,2] [--episodes 2000] [--phase-duration-s 6] [--refine-episodes 300]
[--duration-s 15] [--window-steps 200] [--identify nominal|robust]
[--guideways paper,german-low] [--force-weight 0.03] [--out policies] [--cache runs/adaptive]``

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
import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
#: the identifier's window (control steps) and so the first design's step: 2 s at 100 Hz
#: (with the DAgger round it rode better on the validation draws than 1 s or 3 s:
#: docs/experiments.md, 2026-12-24)
DEFAULT_WINDOW_STEPS = 200
WINDOW_STEPS = DEFAULT_WINDOW_STEPS  # --window-steps
SPEED_KMH = 600.0
#: per kind: the observation, the robust LQG (``--identify robust``), the design family,
#: the shipped folder
KINDS: dict[str, dict[str, Any]] = {
    "sensors": {"observation": "sensors", "identify": "robust_lqg", "design": "lqg",
                "preview": False, "folder": "{design}_adaptive"},
    "preview": {"observation": "sensors_preview", "identify": "robust_preview_lqg",
                "design": "preview_lqg", "preview": True, "folder": "{design}_adaptive_preview"},
}
#: the design family's stroke weight (``lqg``'s is 0.1: with a vehicle identified to a few
#: per cent rather than known, 1.0 rode best on the validation draws: docs/experiments.md)
DESIGN_STROKE_WEIGHT = 1.0
#: the design family's force weight (``lqg``'s is 0.001, tuned for the nominal vehicle's
#: comfort): on the varied vehicles 0.03 clips less and rode better on the validation draws,
#: laterally on `paper` and on both axes on `rough`, at 1-3 % on the nominal vehicle
#: (docs/experiments.md, 2026-12-24 (evening)); --force-weight
DESIGN_FORCE_WEIGHT = 0.03
#: the design steps of a refined controller, in windows: the first window's estimate, then
#: the mean over two, four and eight windows
REFINED_WINDOWS = (1, 2, 4, 8)


def _threads() -> None:
    for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


#: the guideways of the training episodes, in turn batch by batch (--guideways): the
#: benchmark's `paper` and `rough` ones, so that the identifier has seen both
GUIDEWAYS: tuple[str, ...] = ("paper", "german-low")


def env_kwargs(design: str, kind: str, speed: Any = SPEED_KMH,
               duration_s: float | None = None, irregularity: str = "paper"
               ) -> dict[str, Any]:
    kw: dict[str, Any] = {"design": design, "speed_kmh": speed,
                          "observation": KINDS[kind]["observation"],
                          "irregularity": irregularity, "variation": "realistic"}
    if duration_s is not None:
        kw["duration_s"] = duration_s
    return kw


#: the identification phase: "nominal" (the design family on the nominal vehicle: on the
#: validation draws it rode better than the robust LQG, and of the 40 tuning and validation
#: draws the earliest it ends, run alone, is at 8 s, four windows after the first design;
#: docs/experiments.md, 2026-12-24) or "robust" (the robust LQG); set by --identify
IDENTIFY = "nominal"


def weights(design: str, kind: str) -> tuple[Any, Any]:
    """(identification weights or None, design weights) of ``design`` and ``kind``."""
    from capsule_gym.control.controllers import load_gains

    g = load_gains(design)
    k = KINDS[kind]
    ident = getattr(g, k["identify"]) if IDENTIFY == "robust" else None
    return ident, dataclasses.replace(getattr(g, k["design"]),
                                      stroke_weight=DESIGN_STROKE_WEIGHT,
                                      force_weight=DESIGN_FORCE_WEIGHT)


def zero_identifier(settings: Any) -> Any:
    """An identifier that always says "nominal" (the first data collection's: it is never
    used for a design)."""
    from capsule_gym.control.identifier import PARAMETERS, FeatureMap, Identifier, draw_vector

    f, p = FeatureMap.size, len(PARAMETERS)
    t = {"x_mean": np.zeros(f), "x_scale": np.ones(f), "y_mean": np.zeros(p),
         "y_scale": np.ones(p), "lo": np.zeros(p), "hi": np.zeros(p),
         "w0": np.zeros((p, f)), "b0": np.zeros(p)}
    return Identifier(t, ["linear"], draw_vector(settings.nominal_vehicle), WINDOW_STEPS)


def controller(design: str, kind: str, settings: Any, identifiers: Any, steps: Any) -> Any:
    from capsule_gym.control.adaptive import AdaptiveLQGController

    ident_w, design_w = weights(design, kind)
    return AdaptiveLQGController(settings, identifiers, ident_w, design_w, steps,
                                 KINDS[kind]["preview"])


def collect(design: str, kind: str, episodes: list[int], duration_s: float,
            identifiers: Any = None) -> dict[str, Any]:
    """Windows (features, labels, episode seed, step) of the training ``episodes``: the
    first half at 600 km/h, the rest at 300-900 km/h, in batches of 50 on the
    :data:`GUIDEWAYS` in turn. ``identifiers`` None: the identification phase's loop (no
    design is made; every window); else the adaptive LQG designed once, on the first
    window's estimate, and the windows after it (the adapted loop: DAgger's data). A
    vehicle's windows after its episode ended are not its episode's and are dropped."""
    from capsule_gym.control.identifier import draw_vector
    from capsule_gym.control.privileged import vehicle_draws
    from capsule_gym.envs.settings import make_settings
    from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

    X, Y, S = [], [], []
    half = len(episodes) // 2
    batches = [(episodes[i:min(i + 50, half)], SPEED_KMH) for i in range(0, half, 50)]
    batches += [(episodes[i:min(i + 50, len(episodes))], (300.0, 900.0))
                for i in range(half, len(episodes), 50)]
    t0 = time.perf_counter()
    for b, (seeds, speed) in enumerate(batches):
        kw = env_kwargs(design, kind, speed, duration_s, GUIDEWAYS[b % len(GUIDEWAYS)])
        settings = make_settings(**kw)
        if identifiers is None:
            ctl = controller(design, kind, settings, zero_identifier(settings),
                             [10 ** 9 * WINDOW_STEPS])
        else:
            ctl = controller(design, kind, settings, identifiers, [WINDOW_STEPS])
        ctl.record = True
        venv = CapsuleEDSVectorEnv(num_envs=len(seeds), **kw)
        obs, info = venv.reset(seed=list(seeds))
        ctl.reset(len(seeds))
        theta = np.array([draw_vector(d) for d in vehicle_draws(info["variation"])])
        steps = venv.batch.steps_per_episode
        last = np.full(len(seeds), steps)  # each vehicle's episode's last step
        for k in range(steps):
            obs, _, term, trunc, _ = venv.step(ctl.act(obs))
            last = np.where((term | trunc) & (last == steps), k + 1, last)
        for i, step, feat in ctl.samples:
            if step > last[i]:
                continue  # an ended vehicle's later windows are the next episode's
            if identifiers is None or step > WINDOW_STEPS:
                X.append(feat)
                Y.append(theta[i])
                S.append(seeds[i])
        print(f"  {design} {kind}: {len(seeds)} episodes from {seeds[0]} at {speed} km/h, "
              f"{kw['irregularity']}, "
              f"{'adapted' if identifiers else 'identification'} loop "
              f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return {"features": np.array(X), "theta": np.array(Y), "seed": np.array(S)}


def phase_windows(design: str, kind: str, episodes: int, duration_s: float, cache: Path
                   ) -> dict[str, Any]:
    """The identification phase's windows of the first ``episodes`` training episodes,
    cached."""
    from capsule_gym.config import seed_role
    from capsule_gym.control.identifier import FeatureMap
    from capsule_gym.io import write_bytes

    # a new feature map, guideway set or design family reads new windows
    tag = (f"_w{WINDOW_STEPS}_f{FeatureMap.size}_{'+'.join(GUIDEWAYS)}"
           f"_fw{DESIGN_FORCE_WEIGHT:g}")
    path = cache / f"{design}_{kind}_{IDENTIFY}_windows_{episodes}_{duration_s:g}s{tag}.npz"
    if path.is_file():
        d = np.load(path)
        return {k: d[k] for k in d.files}
    role = seed_role("train", "episodes") + seed_role("train", "eval")
    if not 0 < episodes <= len(role):
        sys.exit(f"--episodes: 1 to {len(role)} (the train role's seeds), got {episodes}")
    out = collect(design, kind, list(role[:episodes]), duration_s)
    cache.mkdir(parents=True, exist_ok=True)
    import io
    buf = io.BytesIO()
    np.savez(buf, **out)
    write_bytes(path, buf.getvalue())
    return out


def validate(design: str, kind: str, identifiers: Any, steps: Any,
             irregularity: str = "paper") -> dict[str, Any]:
    """The adaptive LQG on the validation draws (module docstring), on ``irregularity``."""
    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.envs.settings import make_settings
    from capsule_gym.envs.variation import variation_seeds

    kw = env_kwargs(design, kind, irregularity=irregularity)
    ctl = controller(design, kind, make_settings(**kw), identifiers, steps)
    seeds = variation_seeds("validation")
    ms = run_episodes(ctl.act, seeds, kw, reset=ctl.reset)
    ran = [m for m in ms if not m.terminated]
    return {"draws": len(ms), "ended": len(ms) - len(ran), "seeds": [int(s) for s in seeds],
            "design_steps": list(steps),
            "mean_vertical_mm_s2": float(np.mean([m.rms_acc_vertical for m in ran]) * 1e3)
            if ran else None,
            "mean_lateral_mm_s2": float(np.mean([m.rms_acc_lateral for m in ran]) * 1e3)
            if ran else None}


def _score(result: dict[str, Any]) -> float:
    """Vertical plus lateral mean RMS (mm/s^2) over the draws run to the end."""
    v, lat = result["mean_vertical_mm_s2"], result["mean_lateral_mm_s2"]
    return np.inf if v is None else float(v + lat)


def _best(cands: dict[str, Any]) -> str:
    """The candidate that ends no draw with the lowest vertical + lateral mean RMS (else
    the lowest of all)."""
    ok = {k: v for k, v in cands.items() if v["ended"] == 0}
    pool = ok or cands
    return min(pool, key=lambda k: _score(pool[k]))


def train_seed(design: str, kind: str, seed: int, data: dict[str, Any],
               args: argparse.Namespace) -> dict[str, Any]:
    from capsule_gym.control.adaptive import adaptive_record
    from capsule_gym.control.identifier import draw_vector, fit_identifier
    from capsule_gym.control.policy_env import policy_meta
    from capsule_gym.envs.settings import make_settings
    from capsule_gym.io import write_atomic

    kw = env_kwargs(design, kind)
    settings = make_settings(**kw)
    nominal = draw_vector(settings.nominal_vehicle)
    episodes = np.unique(data["seed"])
    rng = np.random.default_rng(seed)
    chosen = np.sort(rng.choice(episodes, size=2 * len(episodes) // 3, replace=False))
    rows = np.isin(data["seed"], chosen)
    x, y = data["features"][rows], data["theta"][rows]
    idents: dict[str, Any] = {}
    results: dict[str, Any] = {}
    for name, hidden in (("ridge", ()), ("mlp_256_256", (256, 256))):
        idents[name] = fit_identifier(x, y, nominal, WINDOW_STEPS, hidden=hidden, seed=seed)
        results[name] = validate(design, kind, idents[name], [WINDOW_STEPS])
        print(f"  {design} {kind} seed {seed} {name}: {results[name]}", flush=True)
    first = _best(results)
    stems = ["identifier"]
    ident_list = [idents[first]]
    steps: list[int] = [WINDOW_STEPS]
    if args.refine_episodes:
        # DAgger (Ross et al. 2011): the adapted loop's windows, labelled with the vehicle
        refine_eps = [int(e) for e in chosen[:args.refine_episodes]]
        dag = collect(design, kind, refine_eps, args.duration_s, idents[first])
        adapted = fit_identifier(dag["features"], dag["theta"], nominal, WINDOW_STEPS,
                                 seed=seed)
        name = f"{first}+adapted_ridge"
        refined = [k * WINDOW_STEPS for k in REFINED_WINDOWS]
        results[name] = validate(design, kind, [idents[first], adapted], refined)
        print(f"  {design} {kind} seed {seed} {name}: {results[name]}", flush=True)
        if _best({first: results[first], name: results[name]}) == name:
            stems, ident_list, steps = (["identifier", "identifier_adapted"],
                                        [idents[first], adapted], refined)
    best = first if len(stems) == 1 else f"{first}+adapted_ridge"
    ident_w, design_w = weights(design, kind)
    base = KINDS[kind]["folder"].format(design=design)
    folder = Path(args.out) / (base + (f"_seed{seed}" if seed else ""))
    folder.mkdir(parents=True, exist_ok=True)
    for stem, ident in zip(stems, ident_list, strict=True):
        ident.save(folder, {"kind": best, "seed": seed}, stem)
    for stale in ("identifier_adapted.json", "identifier_adapted.safetensors"):
        if stale not in {f"{s}.{e}" for s in stems for e in ("json", "safetensors")}:
            (folder / stale).unlink(missing_ok=True)
    meta = {**policy_meta(settings, kw),
            "controller": "adaptive_preview_lqg" if KINDS[kind]["preview"] else "adaptive_lqg",
            "design": design, "seed": seed,
            "adaptive": adaptive_record(ident_w, design_w, steps, KINDS[kind]["preview"],
                                        stems),
            "identifier": best,
            "training": {"episodes": [int(e) for e in chosen], "windows": int(rows.sum()),
                         "refine_episodes": args.refine_episodes,
                         "duration_s": args.duration_s,
                         "labels": "each episode's drawn vehicle (privileged, training only)"},
            "validation": results,
            "validation_rough": validate(design, kind, ident_list, steps, "german-low"),
            "command": "python tools/regenerate/train_adaptive.py " + " ".join(sys.argv[1:])}
    write_atomic(folder / "meta.json", json.dumps(meta, indent=1) + "\n")
    return {"folder": str(folder), "chosen": best, **results[best]}


def main(argv: list[str] | None = None) -> int:
    global WINDOW_STEPS, IDENTIFY, GUIDEWAYS, DESIGN_FORCE_WEIGHT
    _threads()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--kinds", default="sensors,preview")
    ap.add_argument("--identify", choices=("nominal", "robust"), default=IDENTIFY,
                    help="the controller until the first design: the design family on the "
                         "nominal vehicle, or the robust LQG")
    ap.add_argument("--phase-duration-s", type=float, default=6.0,
                    help="episode length of the identification phase's data")
    ap.add_argument("--window-steps", type=int, default=DEFAULT_WINDOW_STEPS,
                    help="the identifier's window, control steps (the first design's step)")
    ap.add_argument("--refine-episodes", type=int, default=300,
                    help="training episodes of the DAgger round (0: none)")
    ap.add_argument("--guideways", default=",".join(GUIDEWAYS),
                    help="irregularity spectra of the training episodes, in turn per batch")
    ap.add_argument("--force-weight", type=float, default=DESIGN_FORCE_WEIGHT,
                    help="the design family's force weight")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--duration-s", type=float, default=15.0)
    ap.add_argument("--out", default=str(ROOT / "policies"))
    ap.add_argument("--cache", default=str(ROOT / "runs" / "adaptive"))
    args = ap.parse_args(argv)
    WINDOW_STEPS, IDENTIFY = args.window_steps, args.identify
    GUIDEWAYS = tuple(args.guideways.split(","))
    DESIGN_FORCE_WEIGHT = args.force_weight
    import torch
    torch.set_num_threads(1)
    for design in args.designs.split(","):
        for kind in args.kinds.split(","):
            data = phase_windows(design, kind, args.episodes, args.phase_duration_s,
                                  Path(args.cache))
            for seed in (int(s) for s in args.seeds.split(",")):
                print(train_seed(design, kind, seed, data, args), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
