"""Speed on one thread and on all threads (issue 13). Measures; asserts nothing.

Reports, as JSON (printed, and written to ``benchmarks/results.json`` unless ``--no-write``):

* ``core``: substeps per second of :func:`capsule_gym.physics.core.advance` and simulated
  vehicle-seconds per wall second, at N = 1, 16, 64 and 256 vehicles (design A, 600 km/h,
  the ``paper`` guideway, one per vehicle), with the coil ripple off, on and averaged
  (``ripple_integration: smooth``, the default) and on and resolved;
* ``vector_env``: control steps per second of the native vector env at the same N and
  ripple settings (100 Hz control, random active actions);
* ``machine_ceiling``: what all threads give against one on three reference kernels with
  fixed work per thread: vectorised multiply-adds, eight scalar multiply-add chains and a
  dependent chain of sin calls: the ceiling this machine puts on any parallel speed-up of
  floating-point code (on a VM whose vCPUs are one core's hyperthreads, or share a power
  budget, the throughput kernels gain little from a second thread);
* ``cli_wall_s``: wall time of ``capsule-gym reproduce`` and of the default
  ``capsule-gym benchmark`` (subprocesses, warm numba cache);

each on one thread (``CAPSULE_GYM_THREADS=1``) and on all threads, with the machine's core
count and load average. A rate is the median of ``--repeats`` timings; one-thread and
all-thread timings alternate within the run, so each ratio compares numbers taken side by
side (ratios of medians of that one run).

Usage: python benchmarks/bench_speed.py [--quick] [--repeats K] [--no-write] [--no-cli]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numba
import numpy as np
from _common import paper_slots
from numba import njit, prange

import capsule_gym  # noqa: F401  (registers the env ids)
from capsule_gym import ENV_ID
from capsule_gym.io import write_atomic
from capsule_gym.physics import pool
from capsule_gym.physics.fleet import Fleet, VehicleSlot

# the reference kernels below use numba's own pool; its workqueue layer sleeps between
# launches, where GNU OpenMP's would spin on and slow the measurements that follow
vars(numba.config)["THREADING_LAYER"] = "workqueue"
NS_ = (1, 16, 64, 256)
#: ripple settings: name -> (coil_ripple, ripple_integration)
MODES: dict[str, tuple[bool, str]] = {"off": (False, "smooth"), "smooth": (True, "smooth"),
                                      "resolved": (True, "resolved")}
DESIGN, SPEED = "A", 600.0
INTERVAL = 0.01


def _slots(n: int, mode: str, duration: float) -> list[VehicleSlot]:
    ripple, integ = MODES[mode]
    return paper_slots(n, duration, design=DESIGN, speed_kmh=SPEED, interval_s=INTERVAL,
                       coil_ripple=ripple, ripple_integration=integ)


def _alternate(fn_for: Callable[[], Callable[[], float]], repeats: int,
               all_threads: int) -> dict[str, float]:
    """Median rate on one thread and on all threads, timings alternating."""
    one: list[float] = []
    many: list[float] = []
    for _ in range(repeats):
        for k, out in ((1, one), (all_threads, many)):
            pool.set_threads(k)
            out.append(fn_for()())
    pool.set_threads(all_threads)
    m1, mk = statistics.median(one), statistics.median(many)
    return {"one_thread": m1, "all_threads": mk, "ratio": mk / m1}


def core_rates(n: int, mode: str, repeats: int, all_threads: int, quick: bool
               ) -> dict[str, Any]:
    nsub = _slots(1, mode, 1.0)[0].plan.substeps
    # about 0.7 s of one-thread work per timing (~1.4e6 substeps/s per thread): a thread
    # held up by the host for a few ms weighs less than in the 0.2 s timings used before
    nout = max(2, round((2e5 if quick else 1e6) / (n * nsub)))
    slots = _slots(n, mode, nout * INTERVAL + 1.0)
    fleet = Fleet.from_slots(slots)
    fleet.run(1, record=False)  # compile / load the cache

    def make() -> Callable[[], float]:
        for i, slot in enumerate(slots):
            fleet.load_slot(i, slot)  # back to rest at t = 0, outside the timing

        def timed() -> float:
            t0 = time.perf_counter()
            fleet.run(nout, record=False)
            return n * nout * nsub / (time.perf_counter() - t0)
        return timed

    sub = _alternate(make, repeats, all_threads)
    sim = {k: (v * INTERVAL / nsub if k != "ratio" else v) for k, v in sub.items()}
    return {"num_vehicles": n, "ripple": mode, "substeps_per_interval": nsub,
            "substeps_per_s": sub, "vehicle_sim_s_per_s": sim}


def env_rates(n: int, mode: str, repeats: int, all_threads: int, quick: bool
              ) -> dict[str, Any]:
    ripple, integ = MODES[mode]
    nsub = _slots(1, mode, 1.0)[0].plan.substeps
    steps = max(5, int((3e4 if quick else 1e5) / (n * nsub)))
    duration = (steps * (2 * repeats + 1) + 5) * INTERVAL  # no episode ends in the timings
    venv = gym.make_vec(ENV_ID, num_envs=n, coil_ripple=ripple, duration_s=duration,
                        speed_kmh=SPEED, config={"simulation": {"ripple_integration": integ}})
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.2, 0.2, size=(steps, n, 6)).astype(np.float32)
    venv.step(acts[0])

    def make() -> Callable[[], float]:
        def timed() -> float:
            t0 = time.perf_counter()
            for a in acts:
                venv.step(a)
            return steps * n / (time.perf_counter() - t0)
        return timed

    out = _alternate(make, repeats, all_threads)
    venv.close()
    return {"num_envs": n, "ripple": mode, "substeps_per_interval": nsub,
            "control_steps_per_s": out}


@njit(parallel=True, fastmath=True, cache=True)
def _fma_kernel(x: np.ndarray, reps: int) -> None:  # pragma: no cover - compiled
    # vectorised multiply-adds on rows that stay in L1: bound by the FP units' throughput
    for c in prange(x.shape[0]):
        a = x[c]
        for _ in range(reps):
            for i in range(a.shape[0]):
                a[i] = a[i] * 0.999999 + 1e-7


@njit(parallel=True, cache=True)
def _scalar_fp_kernel(x: np.ndarray, reps: int) -> None:  # pragma: no cover - compiled
    # eight independent scalar multiply-add chains per row: scalar FP throughput, the
    # kind of arithmetic the RK4 right-hand side does
    for c in prange(x.shape[0]):
        a0, a1, a2, a3, a4, a5, a6, a7 = 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7
        for _ in range(reps):
            a0 = a0 * 0.9999999 + 1e-9
            a1 = a1 * 0.9999999 + 1e-9
            a2 = a2 * 0.9999999 + 1e-9
            a3 = a3 * 0.9999999 + 1e-9
            a4 = a4 * 0.9999999 + 1e-9
            a5 = a5 * 0.9999999 + 1e-9
            a6 = a6 * 0.9999999 + 1e-9
            a7 = a7 * 0.9999999 + 1e-9
        x[c, 0] = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7


@njit(parallel=True, cache=True)
def _latency_kernel(x: np.ndarray, reps: int) -> None:  # pragma: no cover - compiled
    # one dependent chain of sin calls per row: bound by latency, not by the FP units
    for c in prange(x.shape[0]):
        acc = 0.0
        for r in range(reps):
            acc += math.sin(r * 1e-3 + acc * 1e-9 + c)
        x[c, 0] = acc


def machine_ceiling(repeats: int, all_threads: int, quick: bool) -> dict[str, Any]:
    """What this machine's threads give on three reference kernels of fixed work per
    thread: vectorised multiply-adds (the vector units' throughput), eight independent
    scalar multiply-add chains (scalar FP throughput, like the RK4 right-hand side) and a
    dependent chain of sin calls (latency). On vCPUs that are one physical core's
    hyperthreads (or share a power budget) the throughput kernels gain little or nothing
    from a second thread, the latency kernel nearly 2x."""
    out: dict[str, Any] = {}
    x = np.ones((all_threads, 512))
    for name, kern, reps in (("vector_fp", _fma_kernel, 200_000 if quick else 1_000_000),
                             ("scalar_fp", _scalar_fp_kernel,
                              10_000_000 if quick else 50_000_000),
                             ("latency", _latency_kernel, 2_000_000 if quick else 10_000_000)):
        kern(x[:1], 10)  # compile / load the cache

        def make(kern: Any = kern, reps: int = reps) -> Callable[[], float]:
            def timed() -> float:
                k = pool.threads()
                numba.set_num_threads(k)  # the kernels run in numba's pool, not core's
                t0 = time.perf_counter()
                kern(x[:k], reps)  # one row per thread: work grows with the threads
                return k * reps / (time.perf_counter() - t0)
            return timed
        out[name] = _alternate(make, repeats, all_threads)
    return out


def cli_wall(args: list[str], threads: int, repeats: int) -> float | str:
    """Median wall time (s) of ``capsule-gym <args>``, or its error's last line."""
    exe = Path(sys.executable).with_name("capsule-gym")
    walls = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            env = {**os.environ, pool.THREADS_ENV: str(threads)}
            t0 = time.perf_counter()
            res = subprocess.run([str(exe), *args, "--out", d], env=env, text=True,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            if res.returncode != 0:
                return f"failed: {res.stderr.strip().splitlines()[-1]}"
            walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def markdown(out: dict[str, Any]) -> str:
    """The speed table of one run (README "Speed"): rates and ratios from ``out``."""
    m = out["machine"]
    lines = [f"{m['cores']} cores, {m['threads_all']} threads, load average at start "
             f"{m['load_average_1_5_15_at_start'][0]:.2f}; medians of {out['settings']['repeats']}"
             " repeats, one-thread and all-thread timings alternating in one run.", "",
             "| N | ripple | core substeps/s, 1 thread | all threads | speed-up | "
             "vector env control steps/s, 1 thread | all threads | speed-up | "
             "cost vs ripple off (env, 1 thread) |",
             "|---|---|---|---|---|---|---|---|---|"]
    env = {(r["num_envs"], r["ripple"]): r["control_steps_per_s"] for r in out["vector_env"]}
    for r in out["core"]:
        c, e = r["substeps_per_s"], env[(r["num_vehicles"], r["ripple"])]
        lines.append(f"| {r['num_vehicles']} | {r['ripple']} | {c['one_thread']:.3g} | "
                     f"{c['all_threads']:.3g} | {c['ratio']:.2f}x | {e['one_thread']:.3g} | "
                     f"{e['all_threads']:.3g} | {e['ratio']:.2f}x | "
                     f"{env[(r['num_vehicles'], 'off')]['one_thread'] / e['one_thread']:.2f}x |")
    ceil = out.get("machine_ceiling", {})
    if ceil:
        lines.append("\nThe machine's own ceiling (reference kernels, all threads against one, "
                     "fixed work per thread): vectorised multiply-adds "
                     f"{ceil['vector_fp']['ratio']:.2f}x, eight scalar multiply-add chains "
                     f"{ceil['scalar_fp']['ratio']:.2f}x, a dependent chain of sin calls "
                     f"{ceil['latency']['ratio']:.2f}x.")
    for name, w in out.get("cli_wall_s", {}).items():
        one, many = (f"{x:.1f} s" if isinstance(x, float) else x
                     for x in (w["one_thread"], w["all_threads"]))
        lines.append(f"\n`capsule-gym {name}`: {one} on one thread, {many} on all "
                     f"(median of {w['repeats']}).")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter timings")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--no-cli", action="store_true", help="skip reproduce / benchmark")
    ap.add_argument("--markdown", action="store_true", help="also print the speed table")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error(f"--repeats: must be at least 1, got {args.repeats}")
    all_threads = pool.threads()
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    out: dict[str, Any] = {
        "machine": {"cores": os.cpu_count(), "threads_all": all_threads,
                    "python": platform.python_version(),
                    "threads": "the calling thread and core's helper threads",
                    "load_average_1_5_15_at_start": [round(x, 2) for x in load0]},
        "settings": {"design": DESIGN, "speed_kmh": SPEED, "control_hz": 1 / INTERVAL,
                     "repeats": args.repeats, "statistic": "median; ratio = all / one"},
        "core": [core_rates(n, m, args.repeats, all_threads, args.quick)
                 for m in MODES for n in NS_],
    }
    out["machine_ceiling"] = machine_ceiling(args.repeats, all_threads, args.quick)
    out["machine"]["ceiling_threading_layer"] = numba.threading_layer()
    out["vector_env"] = [env_rates(n, m, args.repeats, all_threads, args.quick)
                         for m in MODES for n in NS_]
    if not args.no_cli:
        out["cli_wall_s"] = {}
        for name, cmd, rep in (("reproduce", ["reproduce"], 1 if args.quick else 3),
                               ("benchmark", ["benchmark"], 1)):  # benchmark: minutes
            walls = {"one_thread": cli_wall(cmd, 1, rep),
                     "all_threads": cli_wall(cmd, all_threads, rep)}
            out["cli_wall_s"][name] = {**walls, "repeats": rep}
        for v in out["cli_wall_s"].values():
            if isinstance(v["one_thread"], float) and isinstance(v["all_threads"], float):
                v["speedup"] = v["one_thread"] / v["all_threads"]
    out["machine"]["load_average_1_5_15_at_end"] = [round(x, 2) for x in os.getloadavg()]
    out["wall_s"] = time.perf_counter() - t0
    text = json.dumps(out, indent=2)
    print(text)
    if not args.no_write:
        write_atomic(Path(__file__).with_name("results.json"), text + "\n")
    if args.markdown:
        print(markdown(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
