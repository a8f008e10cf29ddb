"""``capsule-gym benchmark``: passive against active suspension, per scenario, design and
speed.

Two scenarios (:data:`SCENARIOS`): ``paper``, the guideway calibrated to the paper's
envelopes, at 300/600/900 km/h; ``rough``, a standard spectrum over its full band (German
high-speed, low interference, 1.5-305 m) at 600 km/h, where the passive carbody RMS is
several times `paper`'s and the actuator force limit binds. Every controller runs on the same
held-out irregularity seeds (never used for training, training evaluation or gain tuning),
with the coil ripple on, for the full episode. The benchmark writes into ``--out``:

* ``benchmark.csv``: one row per scenario, controller, design, speed and seed, units in the
  column names (:data:`CSV_UNITS`: accelerations in mm/s^2);
* ``benchmark.md``: per scenario, mean and 95 % confidence interval (Student t over seeds)
  of each metric and the change against passive (negative: lower than passive); then the
  issue's targets, computed from the data (met or missed, with the numbers);
* ``benchmark.json``: the same tables and targets as numbers (:func:`summary_json`), and
  each cell's wall time (``cell_wall_s``, in its process);
* ``benchmark_rms_<scenario>.png``, ``benchmark_iso_<scenario>.png``: bar charts.

``robust`` (opt-in: ``--scenarios robust``): the controllers, designed on the nominal
vehicle, run on held-out vehicle draws of the ``realistic`` variation
(``configs/variation.yaml``: its ``robust_benchmark`` seeds, which no tuning uses) on the
`paper` and the `rough` guideway at 600 km/h (as ``robust_paper`` and ``robust_rough``).
Its tables give per controller the mean and the worst draw's RMS, the episodes ended
(counted apart, never averaged in), the peak stroke use and force;
``benchmark_robust_<guideway>.png`` plots them.

The benchmark measures physical quantities (RMS, ISO 2631, Sperling), not the reward.
"""

from __future__ import annotations

import csv
import io
import json
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import ConfigError
from ..control.evaluate import EpisodeMetrics, run_episodes
from ..control.factory import controller_with_env
from ..control.policy_env import read_meta
from ..control.policy_format import resolve_policy, shipped_policy_dir
from ..control.privileged import context_channel
from ..control.registry import controller_spec
from ..control.sb3_zip import is_sb3_zip
from ..envs.sensors import INFORMATION_CLASSES
from ..envs.settings import env_default
from ..io import jsonable, write_atomic
from ..physics import pool
from ..physics.params import check_design
from .benchmark_plots import plot, plot_robust
from .benchmark_report import (
    report,
    scenario_targets,
    summarize,
    summary_json,
)
from .benchmark_spec import (
    CONTROLLERS,
    CSV_COLUMNS,
    DEFAULT_SCENARIOS,
    SCENARIOS,
    Row,
    cell_env_kwargs,
    default_controllers,
    row_class,
    scenario,
    sealed_seeds,
)
from .benchmark_verdicts import verdict_stats

#: below this many control steps of all cells together (one step advances a cell's whole
#: batch), the default ``jobs`` runs the cells in this process: a spawned worker's start-up
#: (Python, numpy, numba's cache) costs more than it saves (measured: docs/experiments.md,
#: "core threads and the benchmark's processes")
PROCESS_MIN_STEPS = 50_000


def policy_for_design(path: str | Path, design: str) -> Path | None:
    """The policy of ``design`` in ``path``: ``path`` itself if it is one policy (a folder
    with ``meta.json``, or an SB3 ``.zip``) trained for ``design``; ``path/<design>`` if
    ``path`` holds one folder per design (the shipped ``policies/`` layout); else None."""
    p = Path(path)
    if (p / "meta.json").is_file() or is_sb3_zip(p):
        return p if read_meta(p).get("design") == design else None
    return p / design if (p / design / "meta.json").is_file() else None


def run_benchmark(out: str | Path, designs: Sequence[str] = ("A", "B", "C"),
                  speeds: Sequence[float] = (300.0, 600.0, 900.0), n_seeds: int = 5,
                  controllers: Sequence[str] | None = None,
                  duration_s: float | None = None,
                  coil_ripple: bool = True, policy_dir: str | Path | None = None,
                  progress: Callable[[str], None] | None = None,
                  allow_pickle: bool = False,
                  scenarios: Sequence[str] = DEFAULT_SCENARIOS,
                  jobs: int | None = 1,
                  policies: Mapping[str, str | Path | Sequence[str | Path]] | None = None,
                  config: Mapping[str, Any] | None = None,
                  seeds_role: str = "test") -> dict[str, Any]:
    """Run the benchmark and write its files; returns paths and the summary tables.

    ``seeds_role``: ``test`` (the default), the sealed test seeds of ``configs/seeds.yaml``
    (the first ``n_seeds`` guideways; the ``robust`` scenario's vehicle draws), which only
    ``capsule-gym benchmark`` may read; ``validate``: the validation seeds, for every other
    caller (a tool, a study, a check).

    ``speeds`` are the `paper` scenario's (a scenario with its own speeds keeps them).
    ``controllers`` defaults to :func:`~.benchmark_spec.default_controllers` of
    ``scenarios``: every controller but the variation-tuned ones, unless a scenario varies
    the vehicle.
    Policies load from the safe format (``policy.json`` + ``policy.safetensors``);
    ``allow_pickle`` also accepts SB3 ``model.zip`` / ``vecnormalize.pkl`` folders, whose
    loading runs the code they carry (trusted folders only).

    ``duration_s`` defaults to the env's episode length (``configs/env.yaml``).

    ``config``: overrides of the shipped configs for every cell (the env's ``config``).
    ``policies``: further rows, name -> a policy (a folder or an SB3 ``.zip``: it runs on the
    cells of its own design) or a folder of ``<design>/`` policies (:func:`policy_for_design`);
    several (a sequence, or a comma-separated string): the row's training runs, the first
    the row itself, the others reported as its further runs (mean and spread over the
    runs). A shipped learned row's further runs: :func:`shipped_runs`.

    ``jobs``: processes the cells (scenario, controller, design, speed) are spread over;
    1 (the default) runs them in this process. A cell is a batch of a few vehicles stepped
    one control interval at a time, too little work per call for threads to pay
    (:data:`capsule_gym.physics.core.PARALLEL_MIN_SUBSTEPS`), so the cells run side by
    side instead, each on one thread. ``None`` (the CLI's default) takes the core's thread
    count (``CAPSULE_GYM_THREADS``, else all cores) when the cells hold at least
    :data:`PROCESS_MIN_STEPS` control steps in all, else 1. Every cell builds its
    controller and env from its own arguments, so the rows do not depend on ``jobs``.
    The workers are spawned, so they import the calling script's main module: a script
    that asks for more than one process needs the usual ``if __name__ == "__main__":``
    guard of multiprocessing code (the ``capsule-gym`` command has it).

    A cell that fails (its controller or its episodes raise) does not lose the others: the
    files are written with every cell that finished, the failed ones are listed in
    ``benchmark.md`` and as ``failed_cells`` in ``benchmark.json``, and the returned
    ``"failed"`` holds one line per failed cell (the command exits non-zero); if every cell
    fails, :class:`BenchmarkFailed` is raised and nothing is written.
    """
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ConfigError(f"jobs: must be a positive integer, got {jobs!r}")
    if duration_s is None:
        duration_s = float(env_default("duration_s"))
    for d in designs:
        check_design(d)
    for sc in scenarios:
        if sc not in SCENARIOS:
            raise ConfigError(f"scenarios: {sc!r} is not known; allowed values: "
                              + ", ".join(SCENARIOS))
    if controllers is None:
        controllers = default_controllers(list(scenarios))
    for c in controllers:
        if c not in CONTROLLERS:
            raise ConfigError(f"controllers: {c!r} is not known; allowed values: "
                              + ", ".join(CONTROLLERS))
    test_guideways = sealed_seeds("guideway", seeds_role)
    if not 2 <= n_seeds <= len(test_guideways):
        raise ConfigError(f"seeds: need 2 to {len(test_guideways)} sealed test seeds (a "
                          f"confidence interval needs 2; configs/seeds.yaml holds "
                          f"{len(test_guideways)}), got {n_seeds}")
    pdir = Path(policy_dir) if policy_dir else shipped_policy_dir()
    custom = _custom_policies(policies or {}, designs)
    seeds = test_guideways[:n_seeds]
    scenarios = [p for sc in scenarios for p in (SCENARIOS[sc].parts or (sc,))]
    keys = [(sc, c, d, float(v)) for sc in scenarios
            for v in (scenario(sc).speeds_kmh or speeds) for d in designs
            for c in (*controllers, *custom) if c not in custom or d in custom[c]]
    # each learned row's training runs: its first (the row itself, run "") and any further
    runs: dict[tuple[str, str], list[tuple[str, Path | None]]] = {}
    for c, d in dict.fromkeys((c, d) for _, c, d, _ in keys):
        if c in custom:
            paths = custom[c][d]
            runs[(c, d)] = [("", paths[0]), *((str(p), p) for p in paths[1:])]
        else:
            runs[(c, d)] = [("", None), *((p.name, p) for p in shipped_runs(c, d, pdir))]
    cell_keys = [(sc, c, d, v, run, path) for sc, c, d, v in keys
                 for run, path in runs[(c, d)]]

    def env_kwargs(sc: str, d: str, v: float) -> dict[str, Any]:
        return cell_env_kwargs(d, v, scenario(sc).irregularity, scenario(sc).variation,
                               duration_s, coil_ripple, config)

    def seeds_of(sc: str) -> list[int]:
        kind = scenario(sc).seeds
        return sealed_seeds(kind, seeds_role) if kind else seeds

    # every controller (each policy folder: present, safe format, matching settings) loads
    # before any episode runs
    # each row's information class: from what it runs on (a policy's meta.json for a
    # learned row), unless the registry flags it privileged; every controller (each policy
    # folder: present, safe format, matching settings) loads before any episode runs
    observed: dict[str, set[str]] = {}
    for c, d, path in dict.fromkeys((c, d, path) for _, c, d, _, _, path in cell_keys):
        sc, v = keys[0][0], keys[0][3]
        _, kw = controller_with_env(c, env_kwargs(sc, d, v), pdir, allow_pickle, path)
        observed.setdefault(c, set()).add(str(kw.get("observation") or ""))
    classes = {c: max((row_class(c, o or None) for o in obs), key=INFORMATION_CLASSES.index)
               for c, obs in observed.items()}
    learned = {c: c in custom or controller_spec(c).learned for c in observed}
    cells = [_Cell(c, d, env_kwargs(sc, d, v), pdir, allow_pickle, seeds_of(sc),
                   f"{sc} {c}{' ' + run if run else ''} {d} {v:g} km/h", path)
             for sc, c, d, v, run, path in cell_keys]
    if jobs is None:
        steps = len(cells) * duration_s * float(env_default("control_hz"))
        jobs = pool.threads() if steps >= PROCESS_MIN_STEPS else 1
    t0 = time.perf_counter()
    processes = min(jobs, len(cells))
    timed = _run_cells(cells, processes, _progress(len(cells)))
    wall = time.perf_counter() - t0
    failed = [f"{cell.label}: {err}" for cell, (_, _, err) in zip(cells, timed, strict=True)
              if err is not None]
    if len(failed) == len(cells):
        raise BenchmarkFailed(f"every cell failed, nothing written; the first: {failed[0]}",
                              failed)
    cell_s = {k[:5]: sec for k, (_, sec, err) in zip(cell_keys, timed, strict=True)
              if err is None}
    rows = [Row(c, d, v, m, sc, classes[c], learned[c], run)
            for (sc, c, d, v, run, _), (ms, _, _) in zip(cell_keys, timed, strict=True)
            for m in ms]
    first = [r for r in rows if not r.policy_run]  # the rows' verdicts: each row's first run
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "benchmark.csv")
    tables = {sc: summarize([r for r in first if r.scenario == sc]) for sc in scenarios}
    verdicts = {sc: verdict_stats([r for r in first if r.scenario == sc]) for sc in scenarios}
    tg = scenario_targets(verdicts)  # once: the markdown and the JSON state the same targets
    md = report(tables, rows, seeds, duration_s, coil_ripple, wall, processes, failed,
                seeds_role=seeds_role, verdicts=verdicts, computed_targets=tg)
    write_atomic(out / "benchmark.md", md)
    summary = summary_json(tables, seeds, duration_s, coil_ripple, wall, processes, verdicts,
                           tg)
    summary["cell_wall_s"] = [{"scenario": sc, "controller": c, "design": d, "speed_kmh": v,
                               **({"policy_run": run} if run else {}),
                               "wall_s": round(sec, 3)}
                              for (sc, c, d, v, run), sec in cell_s.items()]
    summary["failed_cells"] = failed
    # a metric not computed (NaN) as null: benchmark.json stays strict JSON
    write_atomic(out / "benchmark.json", json.dumps(jsonable(summary), indent=1) + "\n")
    figs: dict[str, Path] = {}
    for sc in scenarios:
        if scenario(sc).seeds:  # vehicle draws: the robust summary's plot
            figs.update(plot_robust(verdicts[sc], out, designs, [*controllers, *custom], sc,
                                    classes))
            continue
        figs.update(plot(tables[sc], out, designs, scenario(sc).speeds_kmh or speeds,
                         [*controllers, *custom], suffix=f"_{sc}", title=sc,
                         verdicts=verdicts[sc], classes=classes))
    if progress:
        learned_s = sum(sec for (_, c, _, _, _), sec in cell_s.items()
                      if c in custom or controller_spec(c).learned)
        progress(f"benchmark: cell wall times, summed over the processes: "
                 f"{sum(cell_s.values()) - learned_s:.0f} s classical (passive included), "
                 f"{learned_s:.0f} s learned policies")
        progress(f"benchmark: {len(rows)} episodes in {wall:.0f} s "
                 f"({processes} process{'es' if processes > 1 else ''}); wrote {out}")
    return {"csv": out / "benchmark.csv", "md": out / "benchmark.md",
            "json": out / "benchmark.json", "figures": figs, "failed": failed,
            "tables": tables, "table": tables[scenarios[0]], "wall_s": wall,
            "verdicts": verdicts,
            "targets": [(t["target"], t["met"], t["measured"]) for t in summary["targets"]]}


@dataclass(frozen=True)
class _Cell:
    """One benchmark cell: a controller on a design at one speed, over all seeds."""

    controller: str
    design: str
    env_kwargs: dict[str, Any]
    policy_dir: Path
    allow_pickle: bool
    seeds: list[int]
    label: str
    policy_path: Path | None = None


def _custom_policies(policies: Mapping[str, str | Path | Sequence[str | Path]],
                     designs: Sequence[str]) -> dict[str, dict[str, list[Path]]]:
    """name -> design -> policy paths of the user's policies (the row's first training run,
    then its further runs), checked up front. A value is a path, a comma-separated string
    of paths, or a sequence of paths."""
    out: dict[str, dict[str, list[Path]]] = {}
    for name, value in policies.items():
        if not name.isidentifier() or name in CONTROLLERS:
            raise ConfigError(f"policy: {name!r} cannot name a policy row; allowed: a new "
                              "identifier (not " + ", ".join(CONTROLLERS) + ")")
        paths = ([p.strip() for p in value.split(",") if p.strip()] if isinstance(value, str)
                 else [value] if isinstance(value, Path) else list(value))
        found: dict[str, list[Path]] = {}
        for path in paths:
            path = resolve_policy(path, f"policy {name}")  # a path, or a shipped name
            hits = {d: p for d in designs if (p := policy_for_design(path, d)) is not None}
            if not hits:
                raise ConfigError(f"policy: {name}={path} holds no policy for the designs "
                                  "run (" + ", ".join(designs) + "); allowed: a policy folder "
                                  "with meta.json, an SB3 .zip, or a folder of <design>/ "
                                  "policies")
            for d, p in hits.items():
                found.setdefault(d, []).append(p)
        out[name] = found
    return out


def shipped_runs(name: str, design: str, policy_dir: Path) -> list[Path]:
    """The further training runs of a shipped learned row: the folders
    ``<its folder>_seed<k>/`` (each a policy with ``meta.json``) beside its policy folder,
    in name order; none for a classical row. Issue 31 ships them; a row without them is
    one training run."""
    spec = controller_spec(name)
    if not spec.learned or spec.policy_folder is None:
        return []
    base = spec.policy_folder.format(design=design)
    return sorted(p for p in policy_dir.glob(f"{base}_seed*") if (p / "meta.json").is_file())


class BenchmarkFailed(ConfigError):
    """Every cell of the benchmark failed (``failed``: one line per cell); nothing written."""

    def __init__(self, message: str, failed: Sequence[str]) -> None:
        super().__init__(message)
        self.failed = list(failed)


#: a cell's episodes, its wall time in s, and why it failed (None: it did not)
CellResult = tuple[list[EpisodeMetrics], float, str | None]


def _run_cell(cell: _Cell) -> CellResult:
    """The cell's episodes and its wall time in s (building the controller included).

    A cell that raises does not stop the others: it comes back with no episodes and the
    error's first line (the benchmark writes what finished and names it)."""
    t0 = time.perf_counter()
    try:
        ctl, kw = controller_with_env(cell.controller, cell.env_kwargs, cell.policy_dir,
                                      cell.allow_pickle, cell.policy_path)
        # a privileged row (known_lqg) is told each episode's vehicle draws
        ms = run_episodes(ctl.act, cell.seeds, kw, reset=ctl.reset,
                          context=context_channel(ctl))
    except Exception as exc:  # noqa: BLE001 - reported per cell, the others kept
        first = (str(exc).strip().splitlines() or [""])[0]
        return [], time.perf_counter() - t0, f"{type(exc).__name__}: {first}"
    return ms, time.perf_counter() - t0, None


#: environment variables that size the thread pools of the numerical libraries a worker
#: loads (OpenMP for torch's intra-op pool, MKL / OpenBLAS for numpy's BLAS); set in each
#: spawned worker before it imports them, so that ``jobs`` workers never start more threads
#: than the cores they share
_POOL_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def worker_threads(jobs: int, cores: int | None = None) -> int:
    """Threads each of ``jobs`` processes running side by side may use on ``cores`` cores
    (default: the core's thread count, :func:`capsule_gym.physics.core.threads`):
    ``cores // jobs``, at least 1."""
    return max(1, (pool.threads() if cores is None else cores) // max(1, jobs))


def _init_worker(n_threads: int) -> None:
    """Initializer of a spawned benchmark worker: its share of the cores for the core's
    threads, torch's intra-op pool and BLAS (a worker steps small batches and runs a small
    MLP, where extra threads only contend with the other workers)."""
    import os

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    for var in _POOL_VARS:
        os.environ[var] = str(n_threads)
    pool.set_threads(min(n_threads, pool.max_threads()))
    if "torch" in sys.modules:  # pragma: no cover - spawned workers import it later
        sys.modules["torch"].set_num_threads(n_threads)


def _spawn_pool(jobs: int) -> Any:
    """``jobs`` spawned worker processes, each started with its share of the cores
    (:func:`worker_threads`) for BLAS, OpenMP and torch, and ignoring SIGINT."""
    ctx = multiprocessing.get_context("spawn")
    # the workers start ignoring SIGINT (inherited through spawn, before their first
    # import), so that Ctrl-C in a terminal, sent to the whole group, is the parent's alone
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    n_threads = worker_threads(jobs)
    # BLAS reads its thread count when numpy is first imported, which a spawned worker does
    # before its initializer runs: the workers inherit the variables from this environment
    saved = {var: os.environ.get(var) for var in _POOL_VARS}
    os.environ.update({var: str(n_threads) for var in _POOL_VARS})
    try:
        return ctx.Pool(jobs, initializer=_init_worker, initargs=(n_threads,))
    finally:
        signal.signal(signal.SIGINT, old)
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


def _run_cells(cells: Sequence[_Cell], jobs: int, bar: Callable[[str], None]
               ) -> list[CellResult]:
    """Each cell's episodes, wall time and error (:data:`CellResult`), in the order of
    ``cells``, over ``jobs`` processes.

    Workers are spawned, not forked: a fork would copy torch's and BLAS's threads in an
    unknown state. The results come back in order whatever finishes first.
    """
    def collect(results: Iterable[CellResult]) -> list[CellResult]:
        out = []
        for cell, res in zip(cells, results, strict=True):
            out.append(res)
            bar(cell.label)
        return out

    if jobs == 1:
        torch = sys.modules.get("torch")  # loaded by the policies' check, if any ran
        saved = torch.get_num_threads() if torch is not None else None
        try:
            if torch is not None:  # a small MLP on a few vehicles: one thread is fastest,
                torch.set_num_threads(1)  # and an idle pool would contend with the core's
            return collect(map(_run_cell, cells))
        finally:
            if torch is not None and saved is not None:
                torch.set_num_threads(saved)
    pool = _spawn_pool(jobs)
    try:
        out = collect(pool.imap(_run_cell, cells))  # in order, whatever finishes first
    except BaseException:  # Ctrl-C or a worker that died: stop the workers now
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()
    return out


def write_csv(rows: Sequence[Row], path: Path) -> None:
    """One line per episode, columns :data:`CSV_COLUMNS`, written atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(CSV_COLUMNS))
    w.writeheader()
    for r in rows:
        w.writerow(r.as_csv())
    write_atomic(path, buf.getvalue())


def _progress(total: int) -> Callable[[str], None]:
    try:
        from tqdm import tqdm
    except ImportError:  # the core install has no tqdm
        count = [0]

        def plain(msg: str) -> None:
            count[0] += 1
            print(f"[{count[0]}/{total}] {msg}", file=sys.stderr, flush=True)

        return plain
    bar = tqdm(total=total, desc="benchmark", unit="run")

    def step(msg: str) -> None:
        bar.set_postfix_str(msg)
        bar.update(1)
        if bar.n >= total:
            bar.close()

    return step
