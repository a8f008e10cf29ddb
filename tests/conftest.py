"""Shared fixtures and suite policy.

* Configs are cheap to load; the compiled core is cached on disk.
* ``@pytest.mark.slow`` tests are excluded from the default run, as the marker's
  description in pyproject.toml says; ``-m slow`` (or any ``-m`` expression) selects them.
* ``@pytest.mark.long`` tests (minutes each, in the default run) are collected first under
  pytest-xdist (``-n 2``, the README's command): one worker starts on them at once while
  the other runs the rest, instead of one of them being left alone at the end.
* No silent skips in CI: with ``CI=true`` (GitHub Actions sets it) every skip, including a
  missing optional extra behind ``pytest.importorskip``, is reported as a failure, so a
  broken install cannot pass by running fewer tests. Locally a skip stays a skip.
"""

from __future__ import annotations

import os

# two pytest-xdist workers share the 2 cores: one BLAS thread each (set before numpy loads),
# else the LQG tests' Riccati solves oversubscribe the cores (measured 15x slower under load)
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from collections.abc import Callable, Generator  # noqa: E402
from typing import Any  # noqa: E402

import pytest  # noqa: E402

from capsule_gym.physics.params import ModelConfig, load_model_config  # noqa: E402


def in_ci() -> bool:
    """True when the environment variable CI is set to true / 1 / yes."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def require(module: str) -> Any:
    """``pytest.importorskip(module)`` locally; in CI a missing module fails the test."""
    if in_ci():
        try:
            return __import__(module)
        except ImportError as exc:
            pytest.fail(f"{module} is required in CI (CI=true) but cannot be imported: {exc}",
                        pytrace=False)
    return pytest.importorskip(module)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if hasattr(config, "workerinput"):  # a pytest-xdist worker: long first (stable sort);
        # a serial run keeps file order, so that -x (tools/check/mutation_check.py) stops early
        items.sort(key=lambda it: it.get_closest_marker("long") is None)
    if config.getoption("markexpr"):
        return  # an explicit -m decides
    slow = [it for it in items if it.get_closest_marker("slow") is not None]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [it for it in items if it.get_closest_marker("slow") is None]


def _fail_skip(report: pytest.CollectReport | pytest.TestReport) -> None:
    if report.skipped and in_ci() and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else report.longrepr
        report.outcome = "failed"
        report.longrepr = f"skipped in CI (CI=true), which counts as a failure: {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]
                              ) -> Generator[None, Any, None]:
    outcome = yield
    _fail_skip(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Generator[None, Any, None]:
    outcome = yield
    _fail_skip(outcome.get_result())


@pytest.fixture(scope="session", params=["A", "B", "C"])
def cfg_any(request: pytest.FixtureRequest) -> ModelConfig:
    return load_model_config(request.param)


@pytest.fixture(scope="session")
def cfg_a() -> ModelConfig:
    return load_model_config("A")


@pytest.fixture
def on_core_threads(monkeypatch: pytest.MonkeyPatch) -> Generator[Callable[[int], None], None,
                                                                   None]:
    """``on_core_threads(n)``: the core runs on ``n`` threads for the rest of the test, every
    call handed to its helper threads when ``n > 1`` (the threshold set to 0); skipped where
    fewer threads are allowed; the thread count restored afterwards."""
    from capsule_gym.physics import core, pool

    before = pool.threads()

    def use(threads: int) -> None:
        if threads > pool.max_threads():
            pytest.skip("needs NUMBA_NUM_THREADS >= 2")
        if threads > 1:
            monkeypatch.setattr(core, "PARALLEL_MIN_SUBSTEPS", 0)
        pool.set_threads(threads)

    yield use
    pool.set_threads(before)
