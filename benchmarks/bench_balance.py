"""Load balance of the core's threads on a busy machine (issue 13). Measures; asserts nothing.

:func:`capsule_gym.physics.core.advance` hands the vehicles of a batch to its threads one at
a time from a shared counter. This script compares that with a static split (each of two
Python threads steps a fixed contiguous half, as numba's prange would schedule a loop over
the vehicles), both against one thread, on a quiet machine and with a background process
that keeps one core busy part of the time (``--duty``: busy 20 ms out of every
20 ms / duty, as a neighbour on a shared or virtual machine would). Both run the same
compiled per-vehicle loop (``core._advance_claimed``, which releases the GIL), so they
differ only in who steps which vehicle.

Prints one JSON object: per condition, the median wall time of each variant over
``--repeats`` timings taken in turn (one thread, counter, static split), and the ratios
one-thread time / variant time. Design A, 600 km/h, ``paper``, ripple averaged (the default),
N = 256, about 0.7 s of one-thread work per timing.

Usage: python benchmarks/bench_balance.py [--repeats 7] [--duty 0.5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np
from _common import paper_slots

from capsule_gym.physics import core, pool
from capsule_gym.physics.fleet import Fleet

N, DESIGN, SPEED, INTERVAL = 256, "A", 600.0, 0.01

# the background load: busy for ON s, then idle, in a loop, until killed
_BUSY = """
import sys, time
on, off = float(sys.argv[1]), float(sys.argv[2])
while True:
    t = time.perf_counter()
    while time.perf_counter() - t < on:
        pass
    time.sleep(off)
"""


def _static_split(args: tuple[Any, ...]) -> None:
    """Thread c steps vehicles [c n / 2, (c + 1) n / 2), whatever the other one does: two
    Python threads in the same compiled, GIL-free loop as the core's own threads."""
    def half(lo: int, hi: int) -> None:
        core._advance_claimed(np.zeros(1, np.int64),
                              *(x[lo:hi] if isinstance(x, np.ndarray) else x for x in args))

    ts = [threading.Thread(target=half, args=(c * N // 2, (c + 1) * N // 2)) for c in (0, 1)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()


def _fleet() -> tuple[Fleet, list[Any], int]:
    kw = {"design": DESIGN, "speed_kmh": SPEED, "interval_s": INTERVAL}
    nsub = paper_slots(1, 1.0, **kw)[0].plan.substeps
    nout = max(2, round(1e6 / (N * nsub)))
    slots = paper_slots(N, nout * INTERVAL + 1.0, **kw)
    return Fleet.from_slots(slots), slots, nout


def _timings(repeats: int) -> dict[str, float]:
    fleet, slots, nout = _fleet()
    rec_s, rec_a = np.zeros((N, 0, core.NS)), np.zeros((N, 0, core.NQ))

    def args() -> tuple[Any, ...]:
        for i, slot in enumerate(slots):
            fleet.load_slot(i, slot)  # back to rest, outside the timing
        return (fleet.states, fleet.times, fleet.params, fleet.prof, fleet.u, fleet.dt,
                fleet.nsub, fleet.averaged, nout, rec_s, rec_a, fleet.msq, fleet.exc,
                fleet.status)

    def one() -> None:
        pool.set_threads(1)
        core.advance(*a)

    def counter() -> None:
        pool.set_threads(2)
        core.advance(*a)

    def static() -> None:
        _static_split(a)

    runs: dict[str, list[float]] = {"one_thread": [], "counter": [], "static_split": []}
    a = args()
    static()  # compile / load the caches outside the timings
    counter()
    for _ in range(repeats):
        for name, fn in (("one_thread", one), ("counter", counter), ("static_split", static)):
            a = args()
            t0 = time.perf_counter()
            fn()
            runs[name].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in runs.items()}
    return {"median_s": med, "ratio_counter": med["one_thread"] / med["counter"],
            "ratio_static_split": med["one_thread"] / med["static_split"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--duty", type=float, default=0.5,
                    help="share of the time the background process is busy, in (0, 1)")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error(f"--repeats: must be at least 1, got {args.repeats}")
    if not 0.0 < args.duty < 1.0:
        ap.error(f"--duty: must be in (0, 1), got {args.duty}")
    if pool.max_threads() < 2:
        ap.error("needs NUMBA_NUM_THREADS >= 2")
    on = 0.02
    load = [round(x, 2) for x in os.getloadavg()]
    out: dict[str, Any] = {"machine": {"cores": os.cpu_count(),
                                       "load_average_1_5_15_at_start": load},
                           "settings": {"num_vehicles": N, "design": DESIGN,
                                        "speed_kmh": SPEED, "ripple": "smooth",
                                        "repeats": args.repeats,
                                        "busy_on_s": on, "busy_duty": args.duty}}
    out["quiet"] = _timings(args.repeats)
    busy = subprocess.Popen([sys.executable, "-c", _BUSY, str(on), str(on / args.duty - on)])
    try:
        out["one_core_busy"] = _timings(args.repeats)
    finally:
        busy.kill()
        busy.wait()
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
