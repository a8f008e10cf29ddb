"""core.advance over several threads: bit-identical to one thread and to single vehicles.

The calling thread and core's helper threads take the vehicles from a shared counter. Each
vehicle is stepped by the same compiled code on whichever thread takes it, so any
thread count, any batch and any place in a batch must give the very same bits. The batch
mixes designs, speeds, the ripple resolved / averaged / off, actuator commands and a
vehicle that fails, so that every branch of the loop runs on both sides.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import numba
import numpy as np
import pytest

from capsule_gym.physics import core, pool
from capsule_gym.physics.fleet import Fleet, make_slot
from capsule_gym.physics.guideway import resolve_irregularity
from capsule_gym.physics.params import load_model_config

CASES = [("A", 900.0, "resolved"), ("B", 300.0, "smooth"), ("C", 600.0, None),
         ("A", 450.0, "smooth"), ("C", 900.0, "resolved"), ("B", 700.0, None),
         ("A", 300.0, "smooth")]
NOUT = 6


def _fleet() -> Fleet:
    spec = resolve_irregularity("fra6")
    slots = []
    for k, (design, speed, mode) in enumerate(CASES):
        over = {"simulation": {"ripple_integration": mode or "resolved"}}
        cfg = load_model_config(design, over)
        slots.append(make_slot(cfg, speed, 0.01, 0.2, spec, np.random.default_rng(k),
                               coil_ripple=mode is not None, actuator_tau_s=0.01 * (k % 2)))
    f = Fleet.from_slots(slots)
    f.u[:] = np.random.default_rng(9).uniform(-2e3, 2e3, size=f.u.shape)
    return f


def _run(f: Fleet, rows: slice | None = None) -> list[np.ndarray]:
    """Advance (a slice of) the fleet NOUT intervals; every output array, as copies."""
    sel = rows or slice(None)
    n = f.states[sel].shape[0]
    states, times, msq = f.states[sel].copy(), f.times[sel].copy(), f.msq[sel].copy()
    exc, status = f.exc[sel].copy(), f.status[sel].copy()
    rec_s = np.zeros((n, NOUT, core.NS))
    rec_a = np.zeros((n, NOUT, core.NQ))
    core.advance(states, times, f.params[sel], f.prof[sel], f.u[sel], f.dt[sel], f.nsub[sel],
                 f.averaged[sel], NOUT, rec_s, rec_a, msq, exc, status)
    return [states, times, msq, exc, status, rec_s, rec_a]


def _same(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    for x, y in zip(a, b, strict=True):
        assert x.shape == y.shape
        assert x.tobytes() == y.tobytes()  # bit for bit, NaN-safe


@pytest.fixture(scope="module")
def fleet() -> Fleet:
    f = _fleet()
    f.states[4, core.ZF] = np.inf  # one vehicle fails: rolled back and frozen on any thread
    return f


@pytest.fixture
def two_threads(monkeypatch: pytest.MonkeyPatch):
    if pool.max_threads() < 2:
        pytest.skip("needs NUMBA_NUM_THREADS >= 2 (test_thread_count_from_the_environment "
                    "covers more threads in a subprocess)")
    # these batches are small: make sure they do take the parallel path
    monkeypatch.setattr(core, "PARALLEL_MIN_SUBSTEPS", 0)
    before = pool.threads()
    yield
    pool.set_threads(before)


def test_small_calls_stay_on_the_calling_thread(fleet: Fleet, two_threads,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """Below PARALLEL_MIN_SUBSTEPS substeps a call is never handed to the helpers; at or
    above it is; the bits are the same either way."""
    launches = []
    real = core._HELPERS.run

    def counting(k: int, args: tuple[object, ...]) -> None:
        launches.append(k)
        real(k, args)

    monkeypatch.setattr(core._HELPERS, "run", counting)
    pool.set_threads(2)
    work = int(fleet.nsub.sum()) * NOUT
    monkeypatch.setattr(core, "PARALLEL_MIN_SUBSTEPS", work + 1)
    serial = _run(fleet)
    assert launches == []
    monkeypatch.setattr(core, "PARALLEL_MIN_SUBSTEPS", work)
    parallel = _run(fleet)
    assert launches == [2]
    _same(serial, parallel)


def test_one_thread_and_two_threads_give_the_same_bits(fleet: Fleet, two_threads) -> None:
    pool.set_threads(1)
    one = _run(fleet)
    pool.set_threads(2)
    two = _run(fleet)
    _same(one, two)
    assert one[4][4] != 0 and np.count_nonzero(one[4]) == 1  # only the broken one failed
    assert np.abs(one[5]).max() > 0  # something moved


def test_a_vehicle_alone_equals_the_vehicle_in_a_batch(fleet: Fleet, two_threads) -> None:
    pool.set_threads(2)
    batch = _run(fleet)
    for i in range(len(CASES)):
        alone = _run(fleet, slice(i, i + 1))  # n = 1: the one-thread path
        _same(alone, [x[i:i + 1] for x in batch])


def test_concurrent_python_threads_agree(fleet: Fleet, two_threads) -> None:
    """Python threads stepping batches at the same time, each handing its call to the
    helpers (which serve the latest; every caller completes its own), give the serial
    bits, many times over."""
    pool.set_threads(1)
    ref = _run(fleet)
    pool.set_threads(2)
    out: list[list[list[np.ndarray]]] = [[], [], [], []]

    def work(k: int) -> None:
        out[k] = [_run(fleet) for _ in range(25)]

    ts = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    for runs in out:
        assert len(runs) == 25
        for r in runs:
            _same(ref, r)


def test_a_forked_child_steps_with_its_own_helpers(fleet: Fleet, two_threads) -> None:
    """After the helpers have run, a forked child (multiprocessing's default on Linux),
    which inherits no thread, starts its own and gets the same bits."""
    if not hasattr(os, "fork"):
        pytest.skip("no fork on this platform")
    pool.set_threads(2)
    ref = _run(fleet)  # the parent's helpers are up
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - child
        try:
            data = b"".join(x.tobytes() for x in _run(fleet))
            helpers = [t for t in threading.enumerate() if t.name.startswith("capsule-gym-core")]
            os.write(w, data if len(helpers) == 1 else b"helpers: %d" % len(helpers))
        finally:
            os._exit(0)
    os.close(w)
    chunks = []
    while True:
        b = os.read(r, 1 << 20)
        if not b:
            break
        chunks.append(b)
    os.close(r)
    _, code = os.waitpid(pid, 0)
    assert code == 0
    assert b"".join(chunks) == b"".join(x.tobytes() for x in ref)


_CHILD = """
import hashlib, sys
sys.path.insert(0, {tests!r})
from test_parallel import _fleet, _run
from capsule_gym.physics import core, pool
core.PARALLEL_MIN_SUBSTEPS = 0  # this small batch must take the parallel path
f = _fleet()
print(pool.threads(), hashlib.sha256(b"".join(x.tobytes() for x in _run(f))).hexdigest())
"""


def test_thread_count_from_the_environment() -> None:
    """CAPSULE_GYM_THREADS sets the count (up to NUMBA_NUM_THREADS); 1, 2 and 3 threads
    give one digest; a bad value is a one-line error naming the variable."""
    code = _CHILD.format(tests=os.path.dirname(__file__))
    outs = []
    for n in (1, 2, 3):
        env = {**os.environ, "NUMBA_NUM_THREADS": "3", pool.THREADS_ENV: str(n)}
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, check=True)
        outs.append(res.stdout.split())
    assert [o[0] for o in outs] == ["1", "2", "3"]
    assert len({o[1] for o in outs}) == 1
    env = {**os.environ, "NUMBA_NUM_THREADS": "2", pool.THREADS_ENV: "9"}
    res = subprocess.run([sys.executable, "-c", "import capsule_gym.physics.core"],
                         capture_output=True, text=True, env=env)
    assert res.returncode != 0
    assert f"{pool.THREADS_ENV}='9': must be an integer from 1 to 2" in res.stderr


@numba.njit(nogil=True)
def _claim_all(counter: np.ndarray, owner: np.ndarray, mark: int) -> None:
    # claim indices until none is left and mark each one got (the GIL released)
    while True:
        i = core._claim(counter)
        if i >= owner.shape[0]:
            break
        owner[i] += mark


def test_the_shared_counter_hands_out_each_vehicle_once() -> None:
    """core._claim is the atomic fetch-add the threads take vehicles with: under contention
    (two threads claiming 4M indices as fast as they can), each index goes to exactly one
    thread once; a plain load and store would hand some out twice and the sums would
    show it. Both threads must get work, or the test did not contend."""
    n = 4_000_000
    owner = np.zeros(n, np.int64)
    counter = np.zeros(1, np.int64)
    _claim_all(np.zeros(1, np.int64), np.zeros(1, np.int64), 1)  # compile first
    start = threading.Barrier(2)  # both threads start together, or they need not contend

    def claim(mark: int) -> None:
        start.wait()
        _claim_all(counter, owner, mark)

    ts = [threading.Thread(target=claim, args=(m,)) for m in (1, 2)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert set(np.unique(owner)) <= {1, 2}  # the mark of the thread that claimed it
    assert np.count_nonzero(owner == 1) > 0 and np.count_nonzero(owner == 2) > 0
    assert counter[0] == n + 2  # n claims, plus one past the end per thread


def test_an_error_reaches_the_caller_and_the_helpers_stay(fleet: Fleet, two_threads) -> None:
    """Arguments numba refuses raise in the caller (the helper's same error is not lost in
    its thread, and does not kill it); the next call still uses the helper and gives the
    serial bits."""
    pool.set_threads(1)
    ref = _run(fleet)
    pool.set_threads(2)
    _run(fleet)  # the helper is up
    helpers = [t for t in threading.enumerate() if t.name.startswith("capsule-gym-core")]
    assert helpers
    with pytest.raises(numba.core.errors.TypingError):  # no status array: cannot compile
        core.advance(fleet.states.copy(), fleet.times.copy(), fleet.params, fleet.prof,
                     fleet.u, fleet.dt, fleet.nsub, fleet.averaged, NOUT,
                     np.zeros((len(CASES), NOUT, core.NS)),
                     np.zeros((len(CASES), NOUT, core.NQ)), fleet.msq.copy(),
                     fleet.exc.copy(), None)  # type: ignore[arg-type]
    assert all(t.is_alive() for t in helpers)
    _same(ref, _run(fleet))
