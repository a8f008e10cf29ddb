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
import math
import multiprocessing
import signal
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from scipy import stats

from ..config import ConfigError
from ..control.controllers import Controller
from ..control.evaluate import EpisodeMetrics, run_episodes
from ..control.factory import controller_with_env
from ..control.policy import (
    PolicyController,
    is_sb3_zip,
    policy_env_kwargs,
    read_meta,
    shipped_policy_dir,
)
from ..control.registry import CONTROLLERS as REGISTRY
from ..control.registry import NAMES, controller_spec
from ..envs.settings import env_default, make_settings
from ..envs.variation import variation_seeds
from ..io import save_figure, write_atomic
from ..physics import core
from ..physics.params import check_design

HELD_OUT_SEED0 = 900_000
#: the controllers compared (:data:`capsule_gym.control.registry.CONTROLLERS`)
CONTROLLERS: tuple[str, ...] = NAMES
#: what ``run_benchmark`` runs by default; the sensor-based LQG and the robust rows run on
#: request (``controllers=CONTROLLERS`` or the CLI's ``--controllers``)
DEFAULT_CONTROLLERS: tuple[str, ...] = ("passive", "skyhook", "lqr", "preview_lqr", "policy",
                                        "policy_preview")
#: controllers that read the simulator's full state, which no vehicle has: "oracle" rows
#: (a learned one reads what it was trained on: the shipped policies, ``full`` /
#: ``full_preview``, policies/*/meta.json)
ORACLE: frozenset[str] = frozenset(
    c.name for c in REGISTRY if c.control != "passive"
    and (c.observation is None or c.observation.startswith("full")))


def controller_label(name: str) -> str:
    """The controller's name in the benchmark's tables and plots, `` (oracle)`` appended
    when it reads the full state (:data:`ORACLE`)."""
    return f"{name} (oracle)" if name in ORACLE else name
#: below this many control steps of all cells together (one step advances a cell's whole
#: batch), the default ``jobs`` runs the cells in this process: a spawned worker's start-up
#: (Python, numpy, numba's cache) costs more than it saves (measured: docs/experiments.md,
#: "core threads and the benchmark's processes")
PROCESS_MIN_STEPS = 50_000


@dataclass(frozen=True)
class Scenario:
    """A benchmark scenario: guideway preset and the speeds it runs at."""

    name: str
    irregularity: str
    speeds_kmh: tuple[float, ...] | None  # None: the benchmark's ``speeds``
    about: str
    variation: str = "none"  # the vehicle variation preset (configs/variation.yaml)
    seeds: str | None = None  # its ``seeds`` section; None: the held-out benchmark seeds
    parts: tuple[str, ...] = ()  # a group of scenarios (:data:`SCENARIO_PARTS`), run as them


#: ``rough``: German low interference over its full band, the roughest standard spectrum a
#: passive capsule survives (German high interference and FRA 4 / 5 end passive runs: the
#: magnet gaps pass their limit), where the skyhook's and the LQR's forces pass the
#: actuators' limit (measured: docs/experiments.md, "the rough benchmark scenario").
SCENARIOS: dict[str, Scenario] = {
    "paper": Scenario("paper", "paper", None, "the guideway calibrated to the paper"),
    "rough": Scenario("rough", "german-low", (600.0,),
                      "German high-speed spectrum, low interference, full band 1.5-305 m"),
    "robust": Scenario("robust", "paper", (600.0,), "held-out realistic vehicle draws on "
                       "`paper` and `rough`", "realistic", "robust_benchmark",
                       ("robust_paper", "robust_rough")),
}
#: the parts of a scenario group (``robust``): each a guideway with the group's vehicles
SCENARIO_PARTS: dict[str, Scenario] = {
    "robust_paper": Scenario("robust_paper", "paper", (600.0,), "held-out realistic "
                             "vehicle draws, the paper's guideway", "realistic",
                             "robust_benchmark"),
    "robust_rough": Scenario("robust_rough", "german-low", (600.0,), "held-out realistic "
                             "vehicle draws, German low interference", "realistic",
                             "robust_benchmark"),
}
#: the scenarios of a default run (``robust`` is opt-in)
DEFAULT_SCENARIOS: tuple[str, ...] = ("paper", "rough")


def scenario(name: str) -> Scenario:
    """The scenario (or scenario part) ``name``."""
    return SCENARIOS[name] if name in SCENARIOS else SCENARIO_PARTS[name]
METRICS: tuple[str, ...] = (
    "rms_acc_vertical", "rms_acc_lateral", "iso_acc_vertical", "iso_acc_lateral",
    "sperling_vertical", "sperling_lateral", "peak_force_kN", "stroke_use",
)
#: CSV column (unit in the name) and the factor from the metric's SI value, per metric
CSV_UNITS: dict[str, tuple[str, float]] = {
    "rms_acc_vertical": ("rms_vertical_mm_s2", 1e3),
    "rms_acc_lateral": ("rms_lateral_mm_s2", 1e3),
    "iso_acc_vertical": ("iso_wk_vertical_mm_s2", 1e3),
    "iso_acc_lateral": ("iso_wd_lateral_mm_s2", 1e3),
    "sperling_vertical": ("sperling_wz_vertical", 1.0),
    "sperling_lateral": ("sperling_wz_lateral", 1.0),
    "peak_force_kN": ("peak_force_kN", 1.0),
    "stroke_use": ("stroke_use_of_limit", 1.0),
}
CSV_COLUMNS: tuple[str, ...] = ("scenario", "controller", "design", "speed_kmh", "seed",
                                *(CSV_UNITS[m][0] for m in METRICS), "terminated",
                                "termination_reason", "episode_reward", "steps")


@dataclass(frozen=True)
class Row:
    controller: str
    design: str
    speed_kmh: float
    m: EpisodeMetrics
    scenario: str = "paper"

    def as_csv(self) -> dict[str, Any]:
        d = self.m.as_dict()
        return {"scenario": self.scenario, "controller": self.controller,
                "design": self.design, "speed_kmh": self.speed_kmh, "seed": d["seed"],
                **{CSV_UNITS[k][0]: d[k] * CSV_UNITS[k][1] for k in METRICS},
                **{k: d[k] for k in ("terminated", "termination_reason", "episode_reward",
                                     "steps")}}


def policy_for_design(path: str | Path, design: str) -> Path | None:
    """The policy of ``design`` in ``path``: ``path`` itself if it is one policy (a folder
    with ``meta.json``, or an SB3 ``.zip``) trained for ``design``; ``path/<design>`` if
    ``path`` holds one folder per design (the shipped ``policies/`` layout); else None."""
    p = Path(path)
    if (p / "meta.json").is_file() or is_sb3_zip(p):
        return p if read_meta(p).get("design") == design else None
    return p / design if (p / design / "meta.json").is_file() else None


def _controller(name: str, design: str, env_kwargs: dict[str, Any], policy_dir: Path,
                allow_pickle: bool = False, policy_path: Path | None = None
                ) -> tuple[Controller, dict[str, Any]]:
    """The controller ``name`` for ``design`` and the env arguments it runs with;
    ``policy_path``: a policy of the user's (``--policy NAME=PATH``), run as ``name``.

    ``allow_pickle`` lets a policy folder holding only SB3 pickles load (runs their code:
    trusted folders only, see :data:`capsule_gym.control.policy.PICKLE_WARNING`)."""
    if policy_path is not None:
        kw = policy_env_kwargs(policy_path, **env_kwargs)
        return PolicyController(policy_path, make_settings(**kw), allow_pickle=allow_pickle), kw
    return controller_with_env(name, {**env_kwargs, "design": design}, policy_dir,
                               allow_pickle)


def run_benchmark(out: str | Path, designs: Sequence[str] = ("A", "B", "C"),
                  speeds: Sequence[float] = (300.0, 600.0, 900.0), n_seeds: int = 5,
                  controllers: Sequence[str] = DEFAULT_CONTROLLERS,
                  duration_s: float | None = None,
                  coil_ripple: bool = True, policy_dir: str | Path | None = None,
                  progress: Callable[[str], None] | None = None,
                  allow_pickle: bool = False,
                  scenarios: Sequence[str] = DEFAULT_SCENARIOS,
                  jobs: int | None = 1,
                  policies: Mapping[str, str | Path] | None = None,
                  config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Run the benchmark and write its files; returns paths and the summary tables.

    ``speeds`` are the `paper` scenario's (a scenario with its own speeds keeps them).
    Policies load from the safe format (``policy.json`` + ``policy.safetensors``);
    ``allow_pickle`` also accepts SB3 ``model.zip`` / ``vecnormalize.pkl`` folders, whose
    loading runs the code they carry (trusted folders only).

    ``duration_s`` defaults to the env's episode length (``configs/env.yaml``).

    ``config``: overrides of the shipped configs for every cell (the env's ``config``).
    ``policies``: further rows, name -> a policy (a folder or an SB3 ``.zip``: it runs on the
    cells of its own design) or a folder of ``<design>/`` policies (:func:`policy_for_design`).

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
    for c in controllers:
        if c not in CONTROLLERS:
            raise ConfigError(f"controllers: {c!r} is not known; allowed values: "
                              + ", ".join(CONTROLLERS))
    if n_seeds < 2:
        raise ConfigError(f"seeds: need at least 2 held-out seeds for a confidence interval, "
                          f"got {n_seeds}")
    pdir = Path(policy_dir) if policy_dir else shipped_policy_dir()
    custom = _custom_policies(policies or {}, designs)
    seeds = [HELD_OUT_SEED0 + k for k in range(n_seeds)]
    scenarios = [p for sc in scenarios for p in (SCENARIOS[sc].parts or (sc,))]
    keys = [(sc, c, d, float(v)) for sc in scenarios
            for v in (scenario(sc).speeds_kmh or speeds) for d in designs
            for c in (*controllers, *custom) if c not in custom or d in custom[c]]

    def env_kwargs(sc: str, d: str, v: float) -> dict[str, Any]:
        return {"design": d, "speed_kmh": v, "duration_s": duration_s,
                "coil_ripple": coil_ripple, "irregularity": scenario(sc).irregularity,
                "variation": scenario(sc).variation,
                **({} if config is None else {"config": dict(config)})}

    def seeds_of(sc: str) -> list[int]:
        name = scenario(sc).seeds
        return variation_seeds(name) if name else seeds

    # every controller (each policy folder: present, safe format, matching settings) loads
    # before any episode runs
    for sc, c, d, v in dict.fromkeys((keys[0][0], c, d, keys[0][3]) for _, c, d, _ in keys):
        _controller(c, d, env_kwargs(sc, d, v), pdir, allow_pickle, custom.get(c, {}).get(d))
    cells = [_Cell(c, d, env_kwargs(sc, d, v), pdir, allow_pickle, seeds_of(sc),
                   f"{sc} {c} {d} {v:g} km/h", custom.get(c, {}).get(d))
             for sc, c, d, v in keys]
    if jobs is None:
        steps = len(cells) * duration_s * float(env_default("control_hz"))
        jobs = core.threads() if steps >= PROCESS_MIN_STEPS else 1
    t0 = time.perf_counter()
    processes = min(jobs, len(cells))
    timed = _run_cells(cells, processes, _progress(len(cells)))
    wall = time.perf_counter() - t0
    results = [ms for ms, _ in timed]
    cell_s = {k: sec for k, (_, sec) in zip(keys, timed, strict=True)}
    rows = [Row(c, d, v, m, sc) for (sc, c, d, v), ms in zip(keys, results, strict=True)
            for m in ms]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, out / "benchmark.csv")
    tables = {sc: summarize([r for r in rows if r.scenario == sc]) for sc in scenarios}
    md = report(tables, rows, seeds, duration_s, coil_ripple, wall, processes)
    write_atomic(out / "benchmark.md", md)
    summary = summary_json(tables, seeds, duration_s, coil_ripple, wall, processes)
    summary["cell_wall_s"] = [{"scenario": sc, "controller": c, "design": d, "speed_kmh": v,
                               "wall_s": round(sec, 3)} for (sc, c, d, v), sec in cell_s.items()]
    write_atomic(out / "benchmark.json", json.dumps(summary, indent=1) + "\n")
    figs: dict[str, Path] = {}
    for sc in scenarios:
        if scenario(sc).seeds:  # vehicle draws: the robust summary's plot
            figs.update(plot_robust(robust_summary([r for r in rows if r.scenario == sc]),
                                    out, designs, [*controllers, *custom], sc))
            continue
        figs.update(plot(tables[sc], out, designs, scenario(sc).speeds_kmh or speeds,
                         [*controllers, *custom], suffix=f"_{sc}", title=sc))
    if progress:
        learned = sum(sec for (_, c, _, _), sec in cell_s.items()
                      if c in custom or controller_spec(c).learned)
        progress(f"benchmark: cell wall times, summed over the processes: "
                 f"{sum(cell_s.values()) - learned:.0f} s classical (passive included), "
                 f"{learned:.0f} s learned policies")
        progress(f"benchmark: {len(rows)} episodes in {wall:.0f} s "
                 f"({processes} process{'es' if processes > 1 else ''}); wrote {out}")
    return {"csv": out / "benchmark.csv", "md": out / "benchmark.md",
            "json": out / "benchmark.json", "figures": figs,
            "tables": tables, "table": tables[scenarios[0]], "wall_s": wall,
            "targets": targets(tables) + robust_targets(rows)}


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


def _custom_policies(policies: Mapping[str, str | Path], designs: Sequence[str]
                     ) -> dict[str, dict[str, Path]]:
    """name -> design -> policy path of the user's policies, checked up front."""
    out: dict[str, dict[str, Path]] = {}
    for name, path in policies.items():
        if not name.isidentifier() or name in CONTROLLERS:
            raise ConfigError(f"policy: {name!r} cannot name a policy row; allowed: a new "
                              "identifier (not " + ", ".join(CONTROLLERS) + ")")
        if not Path(path).exists():
            raise ConfigError(f"policy: {name}={path}: no such file or folder")
        found = {d: p for d in designs if (p := policy_for_design(path, d)) is not None}
        if not found:
            raise ConfigError(f"policy: {name}={path} holds no policy for the designs run ("
                              + ", ".join(designs) + "); allowed: a policy folder with "
                              "meta.json, an SB3 .zip, or a folder of <design>/ policies")
        out[name] = found
    return out


def _run_cell(cell: _Cell) -> tuple[list[EpisodeMetrics], float]:
    """The cell's episodes and its wall time in s (building the controller included)."""
    t0 = time.perf_counter()
    ctl, kw = _controller(cell.controller, cell.design, cell.env_kwargs, cell.policy_dir,
                          cell.allow_pickle, cell.policy_path)
    ms = run_episodes(ctl.act, cell.seeds, kw, reset=ctl.reset)
    return ms, time.perf_counter() - t0


#: environment variables that size the thread pools of the numerical libraries a worker
#: loads (OpenMP for torch's intra-op pool, MKL / OpenBLAS for numpy's BLAS); set in each
#: spawned worker before it imports them, so that ``jobs`` workers never start more threads
#: than the cores they share
_POOL_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def worker_threads(jobs: int, cores: int | None = None) -> int:
    """Threads each of ``jobs`` processes running side by side may use on ``cores`` cores
    (default: the core's thread count, :func:`capsule_gym.physics.core.threads`):
    ``cores // jobs``, at least 1."""
    return max(1, (core.threads() if cores is None else cores) // max(1, jobs))


def _init_worker(n_threads: int) -> None:
    """Initializer of a spawned benchmark worker: its share of the cores for the core's
    threads, torch's intra-op pool and BLAS (a worker steps small batches and runs a small
    MLP, where extra threads only contend with the other workers)."""
    import os

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    for var in _POOL_VARS:
        os.environ[var] = str(n_threads)
    core.set_threads(min(n_threads, core.max_threads()))
    if "torch" in sys.modules:  # pragma: no cover - spawned workers import it later
        sys.modules["torch"].set_num_threads(n_threads)


def _run_cells(cells: Sequence[_Cell], jobs: int, bar: Callable[[str], None]
               ) -> list[tuple[list[EpisodeMetrics], float]]:
    """Each cell's episodes and wall time, in the order of ``cells``, over ``jobs``
    processes.

    Workers are spawned, not forked: a fork would copy torch's and BLAS's threads in an
    unknown state. The results come back in order whatever finishes first.
    """
    def collect(results: Iterable[tuple[list[EpisodeMetrics], float]]
                ) -> list[tuple[list[EpisodeMetrics], float]]:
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
    ctx = multiprocessing.get_context("spawn")
    # the workers start ignoring SIGINT (inherited through spawn, before their first
    # import), so that Ctrl-C in a terminal, sent to the whole group, is the parent's alone
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        pool = ctx.Pool(jobs, initializer=_init_worker, initargs=(worker_threads(jobs),))
    finally:
        signal.signal(signal.SIGINT, old)
    try:
        out = collect(pool.imap(_run_cell, cells))  # in order, whatever finishes first
    except BaseException:  # Ctrl-C or a failed cell: stop the workers now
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


def ci95(values: Sequence[float]) -> tuple[float, float]:
    """Mean and half-width of the 95 % Student-t confidence interval."""
    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return float(x.mean()), math.nan
    half = stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean()), float(half)


def summarize(rows: Sequence[Row]) -> dict[tuple[str, str, float], dict[str, Any]]:
    """(controller, design, speed) -> {metric: (mean, ci), n, terminated}."""
    groups: dict[tuple[str, str, float], list[EpisodeMetrics]] = {}
    for r in rows:
        groups.setdefault((r.controller, r.design, r.speed_kmh), []).append(r.m)
    out: dict[tuple[str, str, float], dict[str, Any]] = {}
    for key, ms in groups.items():
        entry: dict[str, Any] = {"n": len(ms), "terminated": sum(m.terminated for m in ms)}
        for k in METRICS:
            entry[k] = ci95([getattr(m, k) for m in ms])
        out[key] = entry
    return out


def _fmt(mc: tuple[float, float], scale: float = 1.0, digits: int = 3) -> str:
    m, c = mc
    return f"{m * scale:.{digits}f} ± {c * scale:.{digits}f}"


def reduction(table: dict[tuple[str, str, float], dict[str, Any]], c: str, d: str, v: float,
              metric: str) -> float:
    """Relative reduction of ``metric`` against passive (0.6 = 60 % lower)."""
    base = table[("passive", d, v)][metric][0]
    return 1.0 - table[(c, d, v)][metric][0] / base


Table = dict[tuple[str, str, float], dict[str, Any]]


def _rms(table: Table, c: str, d: str, v: float, ax: str) -> float:
    return float(table[(c, d, v)][f"rms_acc_{ax}"][0])


def targets(tables: Mapping[str, Table]) -> list[tuple[str, bool, str]]:
    """The issue's targets, computed from the benchmark tables (name, met, numbers).

    * `paper`: the shipped policy beats skyhook in every cell, vertical and lateral RMS;
    * `paper`, 600 km/h: the policy is within 1.25x of the LQR's RMS, both axes, per design;
    * `paper`, 600 km/h: a learned policy with preview beats the LQR without preview;
    * `rough`: the learned policy beats the LQR (whose linear law does not know the limits).

    A target whose controllers were not run is left out.
    """
    out: list[tuple[str, bool, str]] = []
    paper = tables.get("paper", {})
    cells = sorted({(k[1], k[2]) for k in paper if k[0] == "policy"})

    def pair(table: Table, a: str, b: str, d: str, v: float, factor: float = 1.0
             ) -> tuple[bool, str]:
        pv, pl = _rms(table, a, d, v, "vertical"), _rms(table, a, d, v, "lateral")
        qv, ql = _rms(table, b, d, v, "vertical"), _rms(table, b, d, v, "lateral")
        ok = pv < factor * qv and pl < factor * ql
        return ok, (f"vertical {pv * 1e3:.3f} vs {qv * 1e3:.3f}, lateral {pl * 1e3:.3f} vs "
                    f"{ql * 1e3:.3f} mm/s^2 (ratio {pv / qv:.2f} / {pl / ql:.2f})")

    for d, v in cells:
        if ("skyhook", d, v) in paper:
            ok, txt = pair(paper, "policy", "skyhook", d, v)
            out.append((f"paper {d} {v:g} km/h: policy beats skyhook (vertical and lateral)",
                        ok, txt))
    for d, v in cells:
        if v == 600.0 and ("lqr", d, v) in paper:
            ok, txt = pair(paper, "policy", "lqr", d, v, 1.25)
            out.append((f"paper {d} 600 km/h: policy within 1.25x of the LQR (vertical and "
                        "lateral)", ok, txt))
    for d in sorted({k[1] for k in paper if k[0] == "policy_preview" and k[2] == 600.0}):
        if ("lqr", d, 600.0) in paper:
            ok, txt = pair(paper, "policy_preview", "lqr", d, 600.0)
            out.append((f"paper {d} 600 km/h: learned policy with preview beats the LQR "
                        "without preview", ok, txt))
    rough = tables.get("rough", {})
    for d, v in sorted({(k[1], k[2]) for k in rough if k[0] == "policy"}):
        if ("lqr", d, v) in rough:
            ok, txt = pair(rough, "policy", "lqr", d, v)
            out.append((f"rough {d} {v:g} km/h: policy beats the LQR (vertical and lateral)",
                        ok, txt))
    return out


def _table_lines(table: Table) -> list[str]:
    lines = [
        "| controller | design | km/h | RMS vert | RMS lat | ISO vert | ISO lat | Wz vert | "
        "Wz lat | peak force kN | stroke use | RMS change vs passive (vert / lat) | "
        "terminated |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (c, d, v), e in sorted(table.items(), key=lambda kv: (kv[0][1], kv[0][2],
                                                               CONTROLLERS.index(kv[0][0])
                                                               if kv[0][0] in CONTROLLERS
                                                               else 9)):
        red = ""
        if ("passive", d, v) in table and c != "passive":
            red = (f"{-100 * reduction(table, c, d, v, 'rms_acc_vertical'):+.0f} % / "
                   f"{-100 * reduction(table, c, d, v, 'rms_acc_lateral'):+.0f} %")
        lines.append(
            f"| {controller_label(c)} | {d} | {v:g} | {_fmt(e['rms_acc_vertical'], 1e3)} | "
            f"{_fmt(e['rms_acc_lateral'], 1e3)} | {_fmt(e['iso_acc_vertical'], 1e3)} | "
            f"{_fmt(e['iso_acc_lateral'], 1e3)} | {_fmt(e['sperling_vertical'], 1, 2)} | "
            f"{_fmt(e['sperling_lateral'], 1, 2)} | {_fmt(e['peak_force_kN'], 1, 3)} | "
            f"{_fmt(e['stroke_use'], 1, 3)} | {red} | {e['terminated']}/{e['n']} |")
    return lines


def report(tables: Mapping[str, Table] | Table, rows: Sequence[Row], seeds: Sequence[int],
           duration_s: float, coil_ripple: bool, wall: float, processes: int = 1) -> str:
    """The benchmark's markdown: one table per scenario (``tables``: scenario -> table, or
    one table, taken as `paper`'s), then the targets."""
    if tables and isinstance(next(iter(tables)), tuple):
        tables = {"paper": cast(Table, tables)}
    by_scenario = cast(Mapping[str, Table], tables)
    lines = [
        "# capsule-gym benchmark: passive against active secondary suspension", "",
        f"- held-out irregularity seeds: {list(seeds)} (vehicle-draw scenarios: their own, "
        f"below), {duration_s:g} s episodes, coil "
        f"ripple {'on' if coil_ripple else 'off'}, control at "
        f"{env_default('control_hz'):g} Hz",
        "- values: mean ± 95 % confidence half-width (Student t over seeds); accelerations "
        "at the carbody centre in mm/s^2; ISO = ISO 2631-1 Wk (vertical) / Wd (lateral) "
        "weighted RMS; Wz = Sperling ride index; stroke use = max |stroke| / limit; "
        "RMS change vs passive: negative = lower than passive (-90 % = a tenth of it)",
        "- observations: " + ", ".join(f"{c.name} `{c.observation}`" for c in REGISTRY
                                       if c.observation is not None)
        + " (`sensors`: what a vehicle measures), policies as trained (see "
        "policies/<design>/meta.json and policies/<design>_preview/meta.json)",
        "- robust_*: weights tuned against vehicle variation (configs/controllers.yaml)",
        "- (oracle): the controller reads the simulator's full state, which no vehicle has",
        f"- {len(rows)} episodes in {wall:.0f} s wall time, in {processes} "
        f"process{'es' if processes > 1 else ''}",
    ]
    for sc, table in by_scenario.items():
        scen = scenario(sc)
        lines += ["", f"## Scenario `{sc}`: {scen.about} (preset `{scen.irregularity}`)", ""]
        if scen.seeds:  # vehicle draws: mean and worst draw, episodes ended
            lines += _robust_lines(robust_summary([r for r in rows if r.scenario == sc]),
                                   scen)
            lines += ["", f"Figure: [RMS, mean and worst draw](benchmark_{sc}.png)"]
            continue
        lines += _table_lines(table)
        lines += ["", f"Figures: [RMS](benchmark_rms_{sc}.png), "
                  f"[ISO weighted](benchmark_iso_{sc}.png)"]
    tg = targets(by_scenario) + robust_targets(rows)
    if tg:
        lines += ["", "## Targets (computed from the tables above)", "",
                  "| target | met | measured |", "|---|---|---|"]
        lines += [f"| {name} | {'yes' if ok else 'no'} | {val} |" for name, ok, val in tg]
        lines += ["", f"{sum(ok for _, ok, _ in tg)} of {len(tg)} targets met."]
    lines.append("")
    return "\n".join(lines)


def summary_json(tables: Mapping[str, Table], seeds: Sequence[int], duration_s: float,
                 coil_ripple: bool, wall: float, processes: int) -> dict[str, Any]:
    """The benchmark's tables and targets as JSON-ready numbers (``benchmark.json``,
    ``capsule-gym benchmark --json``): per scenario one entry per controller, design and
    speed with ``n``, ``terminated``, each metric's ``mean`` and ``ci95`` half-width in the
    CSV's units (:data:`CSV_UNITS`), and ``rms_change_vs_passive`` (vertical, lateral:
    relative, negative = lower than passive)."""
    out: dict[str, Any] = {"seeds": list(seeds), "duration_s": duration_s,
                           "coil_ripple": coil_ripple, "wall_s": round(wall, 3),
                           "processes": processes, "scenarios": {}}
    for sc, table in tables.items():
        entries = []
        for (c, d, v), e in table.items():
            entry: dict[str, Any] = {"controller": c, "design": d, "speed_kmh": v,
                                     "n": e["n"], "terminated": e["terminated"]}
            for k in METRICS:
                col, scale = CSV_UNITS[k]
                m, ci = e[k]
                entry[col] = {"mean": m * scale, "ci95": None if math.isnan(ci) else ci * scale}
            if ("passive", d, v) in table and c != "passive":
                entry["rms_change_vs_passive"] = {
                    ax: -reduction(table, c, d, v, f"rms_acc_{ax}")
                    for ax in ("vertical", "lateral")}
            entries.append(entry)
        out["scenarios"][sc] = entries
    out["targets"] = [{"target": n, "met": ok, "measured": t} for n, ok, t in targets(tables)]
    return out


def plot(table: dict[tuple[str, str, float], dict[str, Any]], out: Path,
         designs: Sequence[str], speeds: Sequence[float], controllers: Sequence[str],
         suffix: str = "", title: str = "") -> dict[str, Path]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figs = {}
    for name, prefix, label in ((f"benchmark_rms{suffix}.png", "rms_acc", "RMS"),
                                (f"benchmark_iso{suffix}.png", "iso_acc",
                                 "ISO 2631 weighted RMS")):
        fig = Figure(figsize=(4 * len(speeds), 6), dpi=100)
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, len(speeds), squeeze=False)
        width = 0.8 / max(1, len(controllers))
        for row, ax_name in enumerate(("vertical", "lateral")):
            for col, v in enumerate(speeds):
                ax = axes[row][col]
                for k, c in enumerate(controllers):
                    xs, ms, cs = [], [], []
                    for i, d in enumerate(designs):
                        e = table.get((c, d, float(v)))
                        if e is None:
                            continue
                        m, ci = e[f"{prefix}_{ax_name}"]
                        xs.append(i + (k - (len(controllers) - 1) / 2) * width)
                        ms.append(m * 1e3)
                        cs.append(0.0 if math.isnan(ci) else ci * 1e3)
                    ax.bar(xs, ms, width, yerr=cs, capsize=2, label=controller_label(c))
                ax.set_xticks(range(len(designs)), [f"design {d}" for d in designs])
                ax.set_title(f"{ax_name}, {v:g} km/h", fontsize=10)
                ax.set_ylabel(f"{label} (mm/s²)")
                ax.grid(axis="y", alpha=0.3)
        axes[0][0].legend(fontsize=8)
        fig.suptitle(f"{title + ': ' if title else ''}carbody acceleration, {label}: mean "
                     "and 95 % CI over held-out seeds")
        fig.tight_layout()
        path = out / name
        save_figure(fig, path)
        figs[name] = path
    return figs


def robust_summary(rows: Sequence[Row]) -> dict[tuple[str, str, float], dict[str, Any]]:
    """Per (controller, design, speed) over the vehicle draws: ``n``, ``ended`` (episodes
    terminated), the mean over the draws that ran to the end and the worst (largest) draw
    of the RMS accelerations (``rms_*_mean``, ``rms_*_worst``; None if every one ended),
    and the peak stroke use and force over all draws (ended ones included)."""
    groups: dict[tuple[str, str, float], list[EpisodeMetrics]] = {}
    for r in rows:
        groups.setdefault((r.controller, r.design, r.speed_kmh), []).append(r.m)
    out: dict[tuple[str, str, float], dict[str, Any]] = {}
    for key, ms in groups.items():
        ran = [m for m in ms if not m.terminated]
        e: dict[str, Any] = {"n": len(ms), "ended": len(ms) - len(ran),
                             "seeds_ended": [m.seed for m in ms if m.terminated],
                             "stroke_use_max": max(m.stroke_use for m in ms),
                             "peak_force_kN_max": max(m.peak_force_kN for m in ms)}
        for ax in ("vertical", "lateral"):
            vals = [getattr(m, f"rms_acc_{ax}") for m in ran]
            e[f"rms_{ax}_mean"] = float(np.mean(vals)) if vals else None
            e[f"rms_{ax}_worst"] = float(np.max(vals)) if vals else None
        out[key] = e
    return out


def _robust_lines(summary: Mapping[tuple[str, str, float], Mapping[str, Any]],
                  scen: Scenario) -> list[str]:
    seeds = variation_seeds(scen.seeds) if scen.seeds else []
    lines = [f"Vehicles: variation `{scen.variation}`, one draw per seed "
             f"{seeds[0]}-{seeds[-1]} (configs/variation.yaml); the controllers are "
             "designed on the nominal vehicle and never told the draw. Mean and worst "
             "draw over the episodes that ran to the end; the ended ones are counted, not "
             "averaged in.", "",
             "| controller | design | km/h | RMS vert mean | RMS vert worst | RMS lat mean | "
             "RMS lat worst | ended | peak stroke use | peak force kN |",
             "|---|---|---|---|---|---|---|---|---|---|"]

    def mm(x: float | None) -> str:
        return "-" if x is None else f"{x * 1e3:.3f}"

    order = {c: i for i, c in enumerate(CONTROLLERS)}
    for (c, d, v), e in sorted(summary.items(),
                               key=lambda kv: (kv[0][1], kv[0][2], order.get(kv[0][0], 99))):
        lines.append(
            f"| {controller_label(c)} | {d} | {v:g} | {mm(e['rms_vertical_mean'])} | "
            f"{mm(e['rms_vertical_worst'])} | {mm(e['rms_lateral_mean'])} | "
            f"{mm(e['rms_lateral_worst'])} | {e['ended']}/{e['n']} | "
            f"{e['stroke_use_max']:.3f} | {e['peak_force_kN_max']:.3f} |")
    return lines


def plot_robust(summary: Mapping[tuple[str, str, float], Mapping[str, Any]], out: Path,
                designs: Sequence[str], controllers: Sequence[str], name: str
                ) -> dict[str, Path]:
    """Bars of the mean RMS over the vehicle draws, a marker at the worst draw, and the
    number of episodes ended written at the foot of the bar (vertical and lateral, per
    design)."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    fig = Figure(figsize=(4 + 2 * len(designs), 6), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, squeeze=False)
    width = 0.8 / max(1, len(controllers))
    tab20 = matplotlib.colormaps["tab20"]
    colors = [f"C{k}" if len(controllers) <= 10 else tab20(k % 20)
              for k in range(len(controllers))]
    for row, ax_name in enumerate(("vertical", "lateral")):
        ax = axes[row][0]
        for k, c in enumerate(controllers):
            for i, d in enumerate(designs):
                e = next((e for (cc, dd, _), e in summary.items() if cc == c and dd == d),
                         None)
                if e is None:
                    continue
                x = i + (k - (len(controllers) - 1) / 2) * width
                mean, worst = e[f"rms_{ax_name}_mean"], e[f"rms_{ax_name}_worst"]
                if mean is not None:
                    ax.bar(x, mean * 1e3, width, color=colors[k])
                    ax.plot(x, worst * 1e3, "v", color="black", ms=4)
                if e["ended"]:  # at the foot of the bar, whatever its height
                    ax.text(x, 0.02, f"{e['ended']}/{e['n']} ended", rotation=90, fontsize=7,
                            ha="center", va="bottom", color="black",
                            bbox={"facecolor": "white", "alpha": 0.7, "lw": 0, "pad": 1},
                            transform=ax.get_xaxis_transform())
        ax.set_xticks(range(len(designs)), [f"design {d}" for d in designs])
        ax.set_ylabel(f"RMS {ax_name} (mm/s²)")
        ax.grid(axis="y", alpha=0.3)
    # every controller in the legend, also one whose episodes all ended (no bar)
    axes[0][0].legend(handles=[Patch(color=colors[k], label=controller_label(c))
                               for k, c in enumerate(controllers)],
                      fontsize=7, ncol=3, loc="upper right")
    fig.suptitle(f"{name}: carbody RMS over vehicle draws: mean (bar), worst draw (▼), "
                 "episodes ended (n/N ended)", fontsize=10)
    fig.tight_layout()
    path = out / f"benchmark_{name}.png"
    save_figure(fig, path)
    return {path.name: path}


#: the robust targets' rivals of each learned controller (issue 22, item 4), where run
ROBUST_RIVALS: dict[str, tuple[str, ...]] = {
    "policy": ("skyhook", "robust_lqg"), "policy_preview": ("robust_preview_lqg",)}


def robust_targets(rows: Sequence[Row]) -> list[tuple[str, bool, str]]:
    """The issue's targets on the vehicle-draw scenarios, from the episodes: per part and
    design, the learned controller ends no episode on any draw, and beats each rival that
    was run on the mean and on the worst draw, vertical and lateral (a rival's ended
    episodes count against it: its worst draw is then an ended one)."""
    out: list[tuple[str, bool, str]] = []
    for sc in dict.fromkeys(r.scenario for r in rows):
        if sc not in SCENARIO_PARTS:
            continue
        summ = robust_summary([r for r in rows if r.scenario == sc])
        for (c, d, v), e in sorted(summ.items()):
            if c not in ROBUST_RIVALS:
                continue
            out.append((f"{sc} {d} {v:g} km/h: {c} ends no episode", e["ended"] == 0,
                        f"{e['ended']} of {e['n']} ended"))
            for rival in ROBUST_RIVALS[c]:
                r_e = summ.get((rival, d, v))
                if r_e is None:
                    continue
                ok, parts = e["ended"] == 0, []
                for stat in ("mean", "worst"):
                    for ax in ("vertical", "lateral"):
                        a, b = e[f"rms_{ax}_{stat}"], r_e[f"rms_{ax}_{stat}"]
                        rival_ended = stat == "worst" and r_e["ended"] > 0
                        if a is None:
                            ok = False
                        elif b is not None and not rival_ended:
                            ok = ok and a < b
                        parts.append(f"{stat} {ax} " + ("ended" if a is None else
                                                        f"{a * 1e3:.3f}") + " vs " +
                                     ("ended" if b is None or rival_ended else
                                      f"{b * 1e3:.3f}"))
                out.append((f"{sc} {d} {v:g} km/h: {c} beats {rival} (mean and worst draw, "
                            "vertical and lateral)", ok,
                            "; ".join(parts) + f" mm/s^2; ended {e['ended']} vs "
                            f"{r_e['ended']}"))
    return out
