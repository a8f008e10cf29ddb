"""Wall-time measurements moved out of the test suite (shared CPUs make timing assertions
flaky; the suite asserts behaviour only). Measures; asserts nothing.

Prints one JSON object:

* ``synthesize_10km_s``: median wall time of one 10 km ``fra6`` guideway synthesis at
  0.1 m (was ``tests/physics/test_guideway.py::test_synthesis_is_fast``, bound 0.2 s; ~15 ms on
  the dev box);
* ``render_200_frames_s``: wall time of 200 pushed-and-drawn renderer frames at
  640 x 400 (was ``tests/envs/test_render.py::test_200_frames_fast``, bound 5 s).

Usage: python benchmarks/bench_timing.py
"""

from __future__ import annotations

import json
import statistics
import time

import numpy as np

from capsule_gym.envs.render import CapsuleRenderer
from capsule_gym.physics.guideway import resolve_irregularity, synthesize
from capsule_gym.physics.params import load_model_config


def synthesis_s(repeats: int = 5) -> float:
    spec = resolve_irregularity("fra6")
    rng = np.random.default_rng(0)
    synthesize(spec, 0.0, 10_000.0, 0.1, rng)  # warm up (FFT plans, imports)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        synthesize(spec, 0.0, 10_000.0, 0.1, rng)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def render_s(frames: int = 200) -> float:
    rend = CapsuleRenderer(load_model_config("A").vehicle, width=640, height=400)
    rng = np.random.default_rng(0)
    rend.frame()  # the first frame also draws the static background
    t0 = time.perf_counter()
    for k in range(frames):
        rend.push(0.01 * k, 1e-3 * rng.standard_normal(15), tuple(rng.standard_normal(2) * 0.02),
                  1e-3 * rng.standard_normal((8, 2)), speed_kmh=600.0)
        rend.frame()
    dt = time.perf_counter() - t0
    rend.close()
    return dt


def main() -> None:
    print(json.dumps({"synthesize_10km_s": round(synthesis_s(), 4),
                      "render_200_frames_s": round(render_s(), 3)}))


if __name__ == "__main__":
    main()
