"""The physics core's thread pool: helper threads and the thread count.

:func:`capsule_gym.physics.core.advance` spreads a batch of vehicles over :func:`threads`
threads: the calling thread and the helpers of :class:`Helpers`, which run the core's
compiled kernel (passed in; this module knows no physics). The threads take the vehicles
one at a time from a shared counter with the kernel's atomic fetch-add (``core._claim``: it
is compiled into the kernel, so it lives in the kernel's file, whose changes renew numba's
cache). The count is set by :func:`set_threads`, or at import from ``CAPSULE_GYM_THREADS``;
results do not depend on it.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

#: environment variable with the number of threads ``core.advance`` uses (1 for
#: reproducible timing); unset, ``NUMBA_NUM_THREADS`` (numba's count: all cores by default)
THREADS_ENV = "CAPSULE_GYM_THREADS"


def max_threads() -> int:
    """The largest thread count :func:`set_threads` accepts: ``NUMBA_NUM_THREADS`` (the
    environment variable, else the machine's cores), read by numba at import."""
    return int(vars(numba.config)["NUMBA_NUM_THREADS"])


_THREADS = [max_threads()]  # the count in effect, for every Python thread of the process


def threads() -> int:
    """Number of threads ``core.advance`` spreads a batch over (the calling thread and
    ``threads() - 1`` helpers)."""
    return _THREADS[0]


def set_threads(n: int | None = None) -> int:
    """Set the threads of ``core.advance``; ``None`` reads ``CAPSULE_GYM_THREADS`` (and does
    nothing if it is unset). Returns the count in effect. Results do not depend on it.

    The setting holds for the whole process (all Python threads).
    """
    if n is None:
        raw = os.environ.get(THREADS_ENV, "").strip()
        if not raw:
            return threads()
        try:
            n = int(raw)
        except ValueError:
            n = 0
        name = f"{THREADS_ENV}={raw!r}"
    else:
        name = f"threads={n!r}"
    top = max_threads()
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= top:
        raise ValueError(f"{name}: must be an integer from 1 to {top} (NUMBA_NUM_THREADS)")
    _THREADS[0] = n
    return threads()


class _Job:
    """One call shared out: its arguments, the vehicle counter, and how
    many helpers may still join (``seats``) and are stepping it (``active``)."""

    __slots__ = ("args", "claim", "seats", "active", "closed", "error")

    def __init__(self, args: tuple[Any, ...], seats: int) -> None:
        self.args = args
        self.claim = np.zeros(1, np.int64)
        self.seats = seats
        self.active = 0
        self.closed = False
        self.error: BaseException | None = None  # the first a helper raised


class Helpers:
    """Python threads that help the calling thread run ``kernel`` over a batch
    (:func:`capsule_gym.physics.core.advance`'s vehicles).

    ``kernel(counter, *args)`` is compiled code that releases the GIL and takes the batch's
    items one at a time from ``counter`` (``core._claim``) until none is left.

    The caller posts the call and steps vehicles itself at once; a helper that wakes joins
    and takes vehicles from the same counter (``core._claim``) in the compiled loop, which
    releases the GIL. One vehicle at a time, not a fixed share per thread, so the call does
    not wait for the slowest thread (benchmarks/bench_balance.py measures it), and the
    caller never waits for a helper to wake: if the helpers come late, it has stepped more
    vehicles (or all) itself, and it waits only for helpers still on a vehicle. numba's own
    thread pool (``parallel=True``), where the calling thread sits idle while the workers
    wake, was slower on the vector env's short steps (docs/experiments.md, "core threads").

    Several Python threads may call at once (each completes its own call; the helpers
    serve the latest); in a forked child the helpers are started afresh
    (:func:`os.register_at_fork`), so a fork copies no thread in an unknown state. An error
    in a helper (numba's dispatch refusing the arguments) is raised by the caller, and the
    helper stays up.
    """

    def __init__(self, kernel: Callable[..., None]) -> None:
        self._kernel = kernel
        self._reset()
        if hasattr(os, "register_at_fork"):
            os.register_at_fork(after_in_child=self._reset)

    def _reset(self) -> None:
        lock = threading.Lock()
        self._posted = threading.Condition(lock)  # a new job (or generation) is up
        self._finished = threading.Condition(lock)  # a helper left a job
        self._job: _Job | None = None
        self._gen = 0
        self._threads: list[threading.Thread] = []

    def run(self, k: int, args: tuple[Any, ...]) -> None:
        """Run ``kernel(counter, *args)`` on this thread and up to ``k - 1`` helpers."""
        job = _Job(args, k - 1)
        with self._posted:
            while len(self._threads) < k - 1:
                t = threading.Thread(target=self._serve, args=(self._gen,), daemon=True,
                                     name=f"capsule-gym-core-{len(self._threads) + 1}")
                t.start()
                self._threads.append(t)
            self._job = job
            self._gen += 1
            self._posted.notify_all()
        try:
            self._kernel(job.claim, *args)
        finally:
            with self._finished:
                job.closed = True  # no helper joins from now on
                while job.active:
                    self._finished.wait()
                if self._job is job:
                    self._job = None  # do not keep the batch's arrays alive
        if job.error is not None:
            raise job.error

    def _serve(self, seen: int) -> None:
        while True:
            with self._posted:
                while self._gen == seen:
                    self._posted.wait()
                seen = self._gen
                job = self._job
                if job is None or job.closed or job.seats == 0:
                    continue
                job.seats -= 1
                job.active += 1
            error = None
            try:
                self._kernel(job.claim, *job.args)
            except BaseException as exc:  # noqa: BLE001  (handed to the caller, who raises it)
                error = exc
            with self._finished:
                if error is not None and job.error is None:
                    job.error = error
                job.active -= 1
                self._finished.notify_all()


set_threads()
