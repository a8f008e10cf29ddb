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
  with the substeps per call: what a second thread gives a one-interval step;
* ``forced_env_steps``: the vector env's control steps/s (default env arguments) at each N
  of ``--forced-ns``, on one thread and on all with ``PARALLEL_MIN_SUBSTEPS`` set to 0
  (median of ``--repeats`` timings of 100 steps, alternating): where a whole step, with its
  serial work, first gains from the helpers (the README's case for the threshold).

Usage: python benchmarks/bench_launch.py [--num-envs N] [--steps K] [--forced-ns 16,32,48,128]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
from _common import paper_slots, threads_forced

import capsule_gym  # noqa: F401  (registers the env ids)
from capsule_gym import ENV_ID
from capsule_gym.physics import core, pool
from capsule_gym.physics.fleet import Fleet

PCTS = (0, 10, 50, 90)


def _pcts(ts: list[float]) -> dict[str, float]:
    q = np.percentile(np.array(ts) * 1e6, PCTS)
    return {f"p{p}": round(float(v), 1) for p, v in zip(PCTS, q, strict=True)}


def handout(all_threads: int, reps: int) -> dict[str, Any]:
    fleet = Fleet.from_slots(paper_slots(all_threads, 1.0))
    out = {}
    for k in (1, all_threads):
        with threads_forced(k):
            fleet.run(0, record=False)  # compile / load the cache, start the helpers
            ts = []
            for _ in range(reps):
                t0 = time.perf_counter()
                fleet.run(0, record=False)
                ts.append(time.perf_counter() - t0)
        out[f"threads_{k}"] = _pcts(ts)
    return out


def env_core_call(n: int, steps: int, all_threads: int) -> dict[str, Any]:
    venv = gym.make_vec(ENV_ID, num_envs=n, duration_s=(2 * steps + 10) / 100.0)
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
    out: dict[str, Any] = {"num_envs": n, "substeps_per_call": nsub}
    core.advance = timed  # type: ignore[assignment]
    try:
        for k in (1, all_threads):
            ts.clear()
            with threads_forced(k):
                for a in acts[: steps // 2] if k == 1 else acts[steps // 2:]:
                    venv.step(a)
            out[f"threads_{k}"] = _pcts(ts)
    finally:
        core.advance = real  # type: ignore[assignment]
    venv.close()
    return out


def forced_env_steps(ns: list[int], repeats: int, all_threads: int) -> list[dict[str, Any]]:
    steps = 100
    out = []
    for n in ns:
        venv = gym.make_vec(ENV_ID, num_envs=n,
                            duration_s=(2 * repeats * steps + 10) / 100.0)
        venv.reset(seed=0)
        act = np.zeros((n, 6), np.float32)
        venv.step(act)  # compile / load the cache
        rates: dict[int, list[float]] = {1: [], all_threads: []}
        for _ in range(repeats):
            for k in rates:
                with threads_forced(k):
                    t0 = time.perf_counter()
                    for _ in range(steps):
                        venv.step(act)
                    rates[k].append(n * steps / (time.perf_counter() - t0))
        venv.close()
        one, many = statistics.median(rates[1]), statistics.median(rates[all_threads])
        out.append({"num_envs": n, "control_steps_per_s": {
            "one_thread": round(one), "all_threads": round(many),
            "ratio": round(many / one, 3)}})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=400, help="env steps (half per thread count)")
    ap.add_argument("--forced-ns", default="16,32,48,128",
                    help="batch sizes of forced_env_steps, comma-separated")
    ap.add_argument("--repeats", type=int, default=5, help="timings per N of forced_env_steps")
    args = ap.parse_args()
    try:
        forced_ns = [int(x) for x in args.forced_ns.split(",")]
    except ValueError:
        ap.error(f"--forced-ns: expected integers separated by commas, got {args.forced_ns!r}")
    if min(forced_ns) < 1:
        ap.error(f"--forced-ns: each N must be at least 1, got {args.forced_ns!r}")
    if args.repeats < 1:
        ap.error(f"--repeats: must be at least 1, got {args.repeats}")
    if args.num_envs < 1:
        ap.error(f"--num-envs: must be at least 1, got {args.num_envs}")
    if args.steps < 4:
        ap.error(f"--steps: must be at least 4, got {args.steps}")
    all_threads = pool.threads()
    out = {"threads_all": all_threads,
           "handout_us": handout(all_threads, 2000),
           "env_core_call_us": env_core_call(args.num_envs, args.steps, all_threads),
           "forced_env_steps": forced_env_steps(forced_ns, args.repeats, all_threads)}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
