"""Train the shipped sensor-based policies: TD3 residuals on the vehicle's sensors, trained
on varied vehicles (domain randomisation), per design, with and without the guideway preview.

``python tools/regenerate/train_sensor_policies.py [--designs A,B,C]
[--kinds sensors,sensors_preview] [--jobs 2] [--out runs/sensor_policies]
[--results results/sensor_policies] [--ship] [--timesteps N]``

Procedure (reproducible; ``results/sensor_policies/summary.md`` is what the docs quote):

* every run is :func:`capsule_gym.control.training.train` with
  ``configs/agents/td3_residual_<kind>.yml``: TD3 as a residual on a robust classical
  controller that runs on the same sensors (``residual`` in the file), on the env with
  ``variation: realistic`` (a new vehicle per episode, ``configs/variation.yaml``), the
  speed drawn from 300-900 km/h and the guideway from the file's list; the training seed is
  ``--seed``. The policy is chosen by ``select_best`` (validation seeds, used nowhere else);
* the selected policy and its base controller then drive the *tuning* draws of the
  variation (``configs/seeds.yaml`` role ``tune``; neither the validation
  nor the sealed test draws) at 600 km/h on `paper` and on the `rough` benchmark guideway:
  episodes ended, mean and worst-draw RMS, written with the training wall time per run to
  ``results/sensor_policies/summary.json`` and ``summary.md``;
* ``--ship`` copies each selected policy (safe format) into
  ``policies/<design>_<kind>/`` (``--seed`` 0) or ``policies/<design>_<kind>_seed<k>/``,
  which the registry's ``sensor_policy`` and ``sensor_policy_preview`` rows load (the
  benchmark reports a row over its folder and the ``_seed<k>`` ones); a seed's results go
  to ``--results`` (seed 0) or its ``seed<k>/`` subfolder.

Runs go ``--jobs`` at a time (one torch and one core thread each).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
#: kind of policy -> (hyperparameter file, shipped folder suffix)
KINDS: dict[str, tuple[str, str]] = {
    "sensors": ("td3_residual_sensors", "_sensors"),
    "sensors_preview": ("td3_residual_sensors_preview", "_sensors_preview"),
}
SPEED_KMH = 600.0
#: the guideways the selected policies are evaluated on (benchmark scenario names)
SCENARIOS = ("paper", "rough")


def _threads() -> None:
    for var in ("CAPSULE_GYM_THREADS", "NUMBA_NUM_THREADS", "OMP_NUM_THREADS",
                "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def _stats(ms: list[Any]) -> dict[str, Any]:
    """Episodes ended, and the mean and worst RMS (mm/s^2) over those that ran to the end."""
    ran = [m for m in ms if not m.terminated]
    out: dict[str, Any] = {"n": len(ms), "ended": len(ms) - len(ran),
                           "reasons": sorted({m.termination_reason for m in ms
                                              if m.terminated})}
    for ax in ("vertical", "lateral"):
        vals = [1e3 * getattr(m, f"rms_acc_{ax}") for m in ran]
        out[f"{ax}_mean"] = sum(vals) / len(vals) if vals else None
        out[f"{ax}_worst"] = max(vals) if vals else None
    return out


def evaluate(best: Path, design: str) -> dict[str, Any]:
    """The selected policy and its base (the controller and gains its ``meta.json``
    records, not the current ``configs/controllers.yaml``'s) on the tuning draws and the
    nominal vehicle."""
    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.control.policy import PolicyController
    from capsule_gym.control.policy_env import policy_env_kwargs
    from capsule_gym.control.registry import controller_spec
    from capsule_gym.control.residual import base_from_meta
    from capsule_gym.envs.settings import make_settings
    from capsule_gym.envs.variation import variation_seeds
    from capsule_gym.studies.benchmark_spec import SCENARIOS as BENCH

    meta = json.loads((best / "meta.json").read_text())
    base = meta["residual"]["controller"]
    tuning = variation_seeds("tuning")
    nominal = [70_000, 70_001]  # the learning-curve seeds of train_policies.py
    out: dict[str, Any] = {"base": base}
    for sc in SCENARIOS:
        scen = {"design": design, "speed_kmh": SPEED_KMH,
                "irregularity": BENCH[sc].irregularity}
        pkw = policy_env_kwargs(best, **scen)
        pol = PolicyController(best, make_settings(**{**pkw, "variation": "none"}))
        bkw = controller_spec(base).env_kwargs(scen)
        recorded = base_from_meta(meta, make_settings(**bkw))
        assert recorded is not None
        ctl = recorded.controller
        for who, act, kw, reset in (("policy", pol.act, pkw, pol.reset),
                                    ("base", ctl.act, bkw, ctl.reset)):
            for vehicles, seeds, var in (("varied", tuning, "realistic"),
                                         ("nominal", nominal, "none")):
                ms = run_episodes(act, seeds, {**kw, "variation": var}, reset=reset)
                out[f"{who}_{sc}_{vehicles}"] = _stats(ms)
    return out


def _job(kind: str, design: str, out: str, seed: int, timesteps: int | None) -> dict[str, Any]:
    """One training run and its evaluation (in a worker process)."""
    _threads()
    import torch

    from capsule_gym.control.training import train

    torch.set_num_threads(1)
    algo_file = KINDS[kind][0]
    run = Path(out)
    t0 = time.perf_counter()
    train("td3", design, run, seed=seed, progress_bar=False, timesteps=timesteps,
          conf_file=ROOT / "configs" / "agents" / f"{algo_file}.yml", resume=True,
          eval_freq=20_000, checkpoint_freq=20_000, n_eval_episodes=4,
          command=["python", "tools/regenerate/train_sensor_policies.py", "--designs", design,
                   "--kinds", kind, *(["--seed", str(seed)] if seed else [])])
    wall = time.perf_counter() - t0
    shown = run.relative_to(ROOT) if run.is_relative_to(ROOT) else run
    result = {"kind": kind, "design": design, "run": str(shown), "wall_s": wall,
              "evaluation": evaluate(run / "best", design)}
    (run / "result.json").write_text(json.dumps(result, indent=1))
    return result


def _cell(s: dict[str, Any]) -> str:
    if s["vertical_mean"] is None:
        return f"all {s['n']} ended"
    txt = (f"{s['vertical_mean']:.2f} / {s['lateral_mean']:.2f} (worst "
           f"{s['vertical_worst']:.2f} / {s['lateral_worst']:.2f})")
    return txt + (f", {s['ended']} of {s['n']} ended" if s["ended"] else "")


def summarise(results: list[dict[str, Any]], res_dir: Path) -> str:
    """Write the runs' results to ``res_dir``: ``summary.json`` and the table
    ``summary.md``.

    Parameters
    ----------
    results : list of dict
        One per run, as :func:`_job` returns them (kind, design, wall time, evaluation).
    res_dir : Path
        The results folder (created if missing).

    Returns
    -------
    str
        The text of ``summary.md``.
    """
    from capsule_gym.envs.variation import variation_seeds

    n_tuning = len(variation_seeds("tuning"))
    lines = ["# Sensor-based policies: training and tuning-draw evaluation", "",
             "Written by `python tools/regenerate/train_sensor_policies.py`. Each policy is a "
             "TD3 residual on its base controller (same sensors), trained with "
             "`variation: realistic`. RMS carbody acceleration vertical / lateral in mm/s^2 "
             f"at {SPEED_KMH:g} km/h: mean (worst) over the {n_tuning} tuning draws of `realistic` "
             "(not the validation or test draws) that ran to the end, ended episodes "
             "counted; nominal: the nominal vehicle, seeds 70000-70001. Wall time: the "
             "training run on one core, with the choice of the policy (`select_best`).", "",
             "| design | policy | base | training wall (min) | guideway | policy, varied | "
             "base, varied | policy, nominal | base, nominal |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(results, key=lambda r: (r["design"], r["kind"])):
        ev = r["evaluation"]
        for sc in SCENARIOS:
            lines.append(
                f"| {r['design']} | {r['kind']} | {ev['base']} | {r['wall_s'] / 60:.1f} | {sc} "
                f"| {_cell(ev[f'policy_{sc}_varied'])} | {_cell(ev[f'base_{sc}_varied'])} | "
                f"{_cell(ev[f'policy_{sc}_nominal'])} | {_cell(ev[f'base_{sc}_nominal'])} |")
    res_dir.mkdir(parents=True, exist_ok=True)
    from capsule_gym.io import write_atomic

    write_atomic(res_dir / "summary.json", json.dumps(results, indent=1) + "\n")
    text = "\n".join(lines) + "\n"
    write_atomic(res_dir / "summary.md", text)
    return text


def ship(run: Path, dst: Path) -> None:
    """Copy the selected policy (safe format only) into ``dst``, replacing what was there."""
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for f in ("policy.json", "policy.safetensors", "meta.json", "config.yml"):
        shutil.copy2(run / "best" / f, tmp / f)
    shutil.rmtree(dst, ignore_errors=True)
    tmp.rename(dst)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "runs" / "sensor_policies"))
    ap.add_argument("--results", default=str(ROOT / "results" / "sensor_policies"),
                    help="results folder of seed 0; a further seed k writes to its seed<k>/")
    ap.add_argument("--timesteps", type=int, default=None, help="override n_timesteps (smoke)")
    ap.add_argument("--ship", action="store_true")
    ap.add_argument("--summarise-only", action="store_true",
                    help="only summarise (and ship) the runs' result.json files in --out")
    args = ap.parse_args(argv)
    designs = [d for d in args.designs.split(",") if d]
    kinds = [k for k in args.kinds.split(",") if k]
    for k in kinds:
        if k not in KINDS:
            ap.error(f"--kinds: {k!r} is not known; allowed: " + ", ".join(KINDS))
    for d in designs:
        if d not in ("A", "B", "C"):
            ap.error(f"--designs: {d!r} is not known; allowed: A, B, C")
    if args.ship and args.timesteps is not None:
        ap.error("--ship: the shipped policies are trained for the files' n_timesteps; "
                 "drop --timesteps")
    _threads()
    out = Path(args.out)
    jobs = [(k, d) for k in kinds for d in designs]
    tag = f"_seed{args.seed}" if args.seed else ""  # a seed's runs, results and folders
    if args.summarise_only:
        results = [json.loads((out / f"{d}_{k}{tag}" / "result.json").read_text())
                   for k, d in jobs]
    else:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futs = [pool.submit(_job, k, d, str(out / f"{d}_{k}{tag}"), args.seed,
                                args.timesteps) for k, d in jobs]
            results = [f.result() for f in futs]
    res_dir = Path(args.results) / (f"seed{args.seed}" if args.seed else "")
    print(summarise(results, res_dir))
    if args.ship:
        for r in results:
            ship(out / f"{r['design']}_{r['kind']}{tag}",
                 ROOT / "policies" / f"{r['design']}{KINDS[r['kind']][1]}{tag}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
