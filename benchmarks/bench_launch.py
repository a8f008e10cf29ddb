"""What handing a call to the core's helper threads costs, and the core call inside a
vector-env step (issue 13). Measures; asserts nothing.

Prints one JSON object:

* ``handout_us``: percentiles (min, 10, 50, 90 %) of the wall time of ``core.advance`` on
  a batch of one vehicle per thread with no interval to step (nothing but the call and
  the hand-out), on one thread and on all with ``PARALLEL_MIN_SUBSTEPS`` set to 0: the
  price of waking the helpers and passing the GIL;
* ``env_core_call_us``: percentiles of the wall time of ``core.advance`` as the vector env
  calls it (one control interval, N = ``--num-envs``, default env arguments), on one thread
  and on all with ``PARALLEL_MIN_SUBSTEPS`` set to 0 so that the call does go parallel,
  with the substeps per call: what a second thread gives a one-interval step.

Usage: python benchmarks/bench_launch.py [--num-envs N] [--steps K]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np

import capsule_gym  # noqa: F401  (registers CapsuleEDS-v0)
from capsule_gym.physics import core
from capsule_gym.physics.fleet import Fleet, make_slot
from capsule_gym.physics.guideway import resolve_irregularity
from capsule_gym.physics.params import load_model_config

PCTS = (0, 10, 50, 90)


def _pcts(ts: list[float]) -> dict[str, float]:
    q = np.percentile(np.array(ts) * 1e6, PCTS)
    return {f"p{p}": round(float(v), 1) for p, v in zip(PCTS, q, strict=True)}


def handout(all_threads: int, reps: int) -> dict[str, Any]:
    cfg = load_model_config("A")
    spec = resolve_irregularity("paper")
    fleet = Fleet.from_slots([make_slot(cfg, 600.0, 0.01, 1.0, spec, np.random.default_rng(i))
                              for i in range(all_threads)])
    threshold = core.PARALLEL_MIN_SUBSTEPS
    core.PARALLEL_MIN_SUBSTEPS = 0
    out = {}
    try:
        for k in (1, all_threads):
            core.set_threads(k)
            fleet.run(0, record=False)  # compile / load the cache, start the helpers
            ts = []
            for _ in range(reps):
                t0 = time.perf_counter()
                fleet.run(0, record=False)
                ts.append(time.perf_counter() - t0)
            out[f"threads_{k}"] = _pcts(ts)
    finally:
        core.PARALLEL_MIN_SUBSTEPS = threshold
        core.set_threads(all_threads)
    return out


def env_core_call(n: int, steps: int, all_threads: int) -> dict[str, Any]:
    venv = gym.make_vec("CapsuleEDS-v0", num_envs=n, duration_s=(2 * steps + 10) / 100.0)
    venv.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-0.2, 0.2, (steps, n, 6)).astype(np.float32)
    venv.step(acts[0])
    real = core.advance
    ts: list[float] = []

    def timed(*args: Any) -> None:
        t0 = time.perf_counter()
        real(*args)
        ts.append(time.perf_counter() - t0)

    nsub = int(venv.unwrapped.batch.fleet.nsub.sum())  # type: ignore[attr-defined]
    threshold = core.PARALLEL_MIN_SUBSTEPS
    out: dict[str, Any] = {"num_envs": n, "substeps_per_call": nsub}
    core.advance = timed  # type: ignore[assignment]
    core.PARALLEL_MIN_SUBSTEPS = 0
    try:
        for k in (1, all_threads):
            core.set_threads(k)
            ts.clear()
            for a in acts[: steps // 2] if k == 1 else acts[steps // 2:]:
                venv.step(a)
            out[f"threads_{k}"] = _pcts(ts)
    finally:
        core.advance = real  # type: ignore[assignment]
        core.PARALLEL_MIN_SUBSTEPS = threshold
        core.set_threads(all_threads)
    venv.close()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=400, help="env steps (half per thread count)")
    args = ap.parse_args()
    if args.num_envs < 1:
        ap.error(f"--num-envs: must be at least 1, got {args.num_envs}")
    if args.steps < 4:
        ap.error(f"--steps: must be at least 4, got {args.steps}")
    all_threads = core.threads()
    out = {"threads_all": all_threads,
           "handout_us": handout(all_threads, 2000),
           "env_core_call_us": env_core_call(args.num_envs, args.steps, all_threads)}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
