"""Speed of the physics core (issue: physics core, item 9). Measures; asserts nothing.

Prints one JSON object:

* ``substeps_per_s``: RK4 substeps per second with coil ripple on and resolved (all 16
  magnets), for one vehicle and for a batch of 256, on ``threads`` threads (a batch is
  spread over them; CAPSULE_GYM_THREADS=1 for one core); median of repeats.
  bench_speed.py gives one-thread and all-thread rates side by side.
* ``speedup_vs_solve_ivp``: wall time of scipy ``solve_ivp`` (RK45, same right-hand side)
  over the core's, on a 30 s passive run, with the accuracy of both against a DOP853
  reference at rtol 1e-11 (relative error of the RMS bogie displacement and carbody
  acceleration) so that "equal accuracy" can be read off.
* ``reproduce_wall_s``: wall time of ``capsule-gym reproduce`` (in-process, warm cache).

Usage: python benchmarks/bench_core.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from capsule_gym.physics import core, pool
from capsule_gym.physics.fleet import Fleet, draw_episode
from capsule_gym.physics.guideway import resolve_irregularity
from capsule_gym.physics.model import param_row, step_plan
from capsule_gym.physics.params import load_model_config


def fleet_for(n: int, design: str, speed: float, duration: float) -> Fleet:
    # the ripple resolved point by point: the RK4 of the full right-hand side
    cfg = load_model_config(design, {"simulation": {"ripple_integration": "resolved"}})
    spec = resolve_irregularity("paper")
    eps = [draw_episode(cfg, speed, duration, spec, np.random.default_rng(i)) for i in range(n)]
    row = param_row(cfg, speed, coil_ripple=True)
    plan = step_plan(cfg, speed, 0.01, True)
    return Fleet(np.tile(row, (n, 1)), [e.profile for e in eps], [plan] * n)


def substep_rate(n: int, sim_s: float, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        fleet = fleet_for(n, "A", 600.0, sim_s + 1.0)
        nout = round(sim_s / 0.01)
        t0 = time.perf_counter()
        fleet.run(nout, record=False)
        el = time.perf_counter() - t0
        rates.append(n * nout * int(fleet.nsub[0]) / el)
    return statistics.median(rates)


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


def metrics(states: np.ndarray, acc: np.ndarray) -> np.ndarray:
    return np.array([rms(states[:, core.ZF]), rms(states[:, core.YF]),
                     rms(acc[:, core.ZC]), rms(acc[:, core.YC])])


def vs_solve_ivp(duration: float) -> dict[str, float]:
    design, speed = "A", 300.0
    fleet = fleet_for(1, design, speed, duration + 1.0)
    nout = round(duration / 0.01)
    p, prof = fleet.params[0].copy(), fleet.prof[0].copy()
    t0 = time.perf_counter()
    rec_s, rec_a = fleet.run(nout)
    t_rk4 = time.perf_counter() - t0
    t_eval = 0.01 * np.arange(1, nout + 1)
    u = np.zeros(core.NU)

    def f(t: float, s: np.ndarray) -> np.ndarray:
        return core.rhs_at(t, s, p, prof, u)

    def ivp(method: str, rtol: float) -> tuple[np.ndarray, float]:
        t0 = time.perf_counter()
        sol = solve_ivp(f, (0.0, t_eval[-1]), np.zeros(core.NS), method=method, rtol=rtol,
                        atol=1e-12, t_eval=t_eval)
        el = time.perf_counter() - t0
        acc = np.array([f(t, s)[core.NQ:2 * core.NQ] for t, s in zip(t_eval, sol.y.T,
                                                                    strict=True)])
        return metrics(sol.y.T, acc), el

    ref, _ = ivp("DOP853", 1e-11)
    m_rk4 = metrics(rec_s[0], rec_a[0])
    err_rk4 = float(np.max(np.abs(m_rk4 / ref - 1)))
    # equal accuracy: tighten RK45 until its error is no larger than RK4's
    for rtol in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        m_rk45, t_rk45 = ivp("RK45", rtol)
        err_rk45 = float(np.max(np.abs(m_rk45 / ref - 1)))
        if err_rk45 <= err_rk4:
            break
    return {"speedup": t_rk45 / t_rk4, "rk4_wall_s": t_rk4, "rk45_wall_s": t_rk45,
            "rk4_rel_error": err_rk4, "rk45_rtol": rtol, "rk45_rel_error": err_rk45,
            "duration_s": duration, "design": design, "speed_kmh": speed}


def reproduce_wall() -> float:
    from capsule_gym.studies.reproduce import run_reproduction

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run_reproduction(Path(d), progress=lambda *a, **k: None)
        return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    args = ap.parse_args()
    substep_rate(1, 0.05, 1)  # compile / load the cache outside the timings
    rep = 3 if args.quick else 5
    out = {
        "threads": pool.threads(),
        "substeps_per_s": {
            "n1": substep_rate(1, 2.0 if args.quick else 10.0, rep),
            "n256": substep_rate(256, 0.1 if args.quick else 0.5, rep),
        },
        "speedup_vs_solve_ivp": vs_solve_ivp(5.0 if args.quick else 30.0),
        "reproduce_wall_s": reproduce_wall(),
        "notes": "ripple on and resolved, design A, 600 km/h for the substep rate; "
                 "threads: pool.threads() (CAPSULE_GYM_THREADS=1 for one)",
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
