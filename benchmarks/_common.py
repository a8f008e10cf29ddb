"""What the benchmark scripts share: the vehicles they time and forcing the core's threads.

The scripts run as ``python benchmarks/<name>.py``, which puts this folder on ``sys.path``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from capsule_gym.physics import core, pool
from capsule_gym.physics.fleet import VehicleSlot, make_slot
from capsule_gym.physics.guideway import resolve_irregularity
from capsule_gym.physics.params import load_model_config


def paper_slots(n: int, duration_s: float, *, design: str = "A", speed_kmh: float = 600.0,
                interval_s: float = 0.01, coil_ripple: bool | None = None,
                ripple_integration: str | None = None) -> list[VehicleSlot]:
    """``n`` vehicles of ``design`` at ``speed_kmh`` on the ``paper`` guideway, vehicle ``i``
    on the guideway of seed ``i``; the shipped configs unless ``ripple_integration`` (and
    the env-style ``coil_ripple`` switch) say otherwise."""
    over = {"simulation": {"ripple_integration": ripple_integration}} if ripple_integration \
        else None
    cfg = load_model_config(design, over)
    spec = resolve_irregularity("paper")
    return [make_slot(cfg, speed_kmh, interval_s, duration_s, spec, np.random.default_rng(i),
                      coil_ripple=coil_ripple) for i in range(n)]


@contextmanager
def threads_forced(k: int) -> Iterator[None]:
    """Run the block on ``k`` core threads with every call handed to the helpers
    (``PARALLEL_MIN_SUBSTEPS`` 0), then restore the threshold and the thread count."""
    threshold, before = core.PARALLEL_MIN_SUBSTEPS, pool.threads()
    core.PARALLEL_MIN_SUBSTEPS = 0
    pool.set_threads(k)
    try:
        yield
    finally:
        core.PARALLEL_MIN_SUBSTEPS = threshold
        pool.set_threads(before)
