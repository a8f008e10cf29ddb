"""Can the MPC keep real time? Its time per control step on one core against the 10 ms
control interval.

``taskset -c 0 python tools/measure/mpc_timing.py [--out results/mpc/timing.json]
[--duration-s 30]``

Each MPC row (and its LQG, for scale) drives one vehicle of design A at 600 km/h on
``rough`` (German low interference, where the forces reach the 0.3 kN limit) and on
``paper``, the first of the benchmark's nominal seeds, for ``--duration-s``. The time of
every ``act()`` (the filter update, the QP and the prediction) is taken with
``time.perf_counter`` (wall: what a vehicle's loop would see, here with the other
processes of the machine preempting it) and ``time.thread_time`` (the CPU the step used:
what a dedicated core would need); the design and the QP's setup (built at the first step
of a speed) are done before the episode. Written: median, 99th percentile and maximum per row and
guideway, the share of steps over the 10 ms interval, OSQP's iterations (median, max) and
the outcome counts (solved; capped at ``max_iter``, acting on the last iterate), the CPU
affinity the run had and the thread settings. One core: run it under ``taskset -c 0``
(the affinity is recorded), with the numerical libraries on one thread (set here).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

for _v in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS",
           "CAPSULE_GYM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from capsule_gym.control.factory import controller_with_env  # noqa: E402
from capsule_gym.control.mpc import MPCController, load_mpc_settings  # noqa: E402
from capsule_gym.envs.env import CapsuleEDSEnv  # noqa: E402
from capsule_gym.io import write_json  # noqa: E402
from capsule_gym.studies.benchmark_spec import HELD_OUT_SEED0  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ROWS = ("lqg", "mpc", "robust_mpc", "preview_lqg", "preview_mpc", "robust_preview_mpc")
GUIDEWAYS = {"rough": "german-low", "paper": "paper"}
INTERVAL_MS = 10.0


def time_row(name: str, irregularity: str, duration_s: float) -> dict[str, Any]:
    """One episode of ``name``: its step times (ms) and OSQP's record."""
    kw0 = {"design": "A", "speed_kmh": 600.0, "irregularity": irregularity,
           "duration_s": duration_s}
    ctl, kw = controller_with_env(name, kw0, ROOT / "policies")
    iters: list[int] = []
    if isinstance(ctl, MPCController):
        prob = ctl.problem(0)  # the QP's setup, before the clock runs
        solve = prob.solver.solve

        def counted(**a: Any) -> Any:
            r = solve(**a)
            iters.append(int(r.info.iter))
            return r
        prob.solver.solve = counted  # type: ignore[method-assign]
    env = CapsuleEDSEnv(**kw)
    obs, _ = env.reset(seed=HELD_OUT_SEED0)
    ctl.reset(1)
    ms: list[float] = []
    cpu: list[float] = []
    ended = ""
    for _ in range(int(round(duration_s * env.unwrapped.settings.control_hz))):
        t0, c0 = time.perf_counter(), time.thread_time()
        a = ctl.act(obs)
        cpu.append((time.thread_time() - c0) * 1e3)
        ms.append((time.perf_counter() - t0) * 1e3)
        obs, _, te, tr, info = env.step(a)
        if te or tr:
            ended = str(info.get("termination_reason", "")) if te else ""
            break
    t, c = np.asarray(ms), np.asarray(cpu)
    out: dict[str, Any] = {
        "steps": int(t.size), "terminated": ended,
        "median_ms": float(np.median(t)), "p99_ms": float(np.percentile(t, 99)),
        "max_ms": float(t.max()), "share_over_interval": float(np.mean(t > INTERVAL_MS)),
        "p99_over_interval": float(np.percentile(t, 99) / INTERVAL_MS),
        "cpu_median_ms": float(np.median(c)), "cpu_p99_ms": float(np.percentile(c, 99)),
        "cpu_max_ms": float(c.max()), "cpu_share_over_interval": float(np.mean(c > INTERVAL_MS))}
    if isinstance(ctl, MPCController):
        it = np.asarray(iters)
        out.update(osqp_iterations_median=float(np.median(it)),
                   osqp_iterations_max=int(it.max()), outcomes=dict(ctl.status_counts))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "results" / "mpc" / "timing.json"))
    ap.add_argument("--duration-s", type=float, default=30.0)
    args = ap.parse_args(argv)
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cores) != 1:
        print(f"note: {len(cores)} cores allowed; run under `taskset -c 0` for one core",
              file=sys.stderr)
    rows: dict[str, dict[str, Any]] = {}
    for gw, irr in GUIDEWAYS.items():
        for name in ROWS:
            r = time_row(name, irr, args.duration_s)
            rows[f"{gw}/{name}"] = r
            extra = (f"  iters med {r['osqp_iterations_median']:.0f} max "
                     f"{r['osqp_iterations_max']}  {r['outcomes']}" if "outcomes" in r else "")
            print(f"{gw:6s} {name:19s} wall median {r['median_ms']:6.2f} p99 {r['p99_ms']:6.2f} "
                  f"max {r['max_ms']:6.2f} ms, over 10 ms {100 * r['share_over_interval']:5.1f} "
                  f"%; cpu median {r['cpu_median_ms']:6.2f} p99 {r['cpu_p99_ms']:6.2f} ms"
                  + extra, flush=True)
    write_json(Path(args.out), {
        "what": "time per control step (act: filter, QP, prediction) on one core, design A, "
                f"600 km/h, seed {HELD_OUT_SEED0}, {args.duration_s:.0f} s per episode",
        "command": "taskset -c 0 python tools/measure/mpc_timing.py",
        "interval_ms": INTERVAL_MS, "cpu_affinity": cores, "machine": platform.machine(),
        "python": platform.python_version(),
        "mpc_settings": load_mpc_settings().__dict__, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
