"""The benchmark's report from its rows: tables (mean and 95 % confidence interval per
scenario, controller, design and speed), the targets computed from them, the Markdown and
JSON reports, the bar charts, and the ``robust`` scenario's summary, plot and targets."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, cast

import numpy as np
from scipy import stats

from ..control.evaluate import EpisodeMetrics
from ..control.registry import CONTROLLERS as REGISTRY
from ..envs.sensors import INFORMATION_CLASSES
from ..envs.settings import env_default
from .benchmark_spec import (
    CONTROLLERS,
    CSV_UNITS,
    METRICS,
    Row,
    controller_label,
    scenario,
)
from .benchmark_stats import N_RESAMPLES, TAIL_SHARE
from .benchmark_verdicts import (
    GAP_REFERENCE,
    GAP_START,
    VStats,
    verdict_lines,
    verdict_stats,
    verdicts_json,
)
from .benchmark_verdicts import targets as vtargets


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


def targets(rows: Sequence[Row]) -> list[tuple[str, bool, str]]:
    """The targets of every scenario the rows ran (:func:`.benchmark_verdicts.targets`):
    each learned row ends no episode and beats every rival of its information class or
    less, on the mean (and, on vehicle draws, the tail), by the intervals."""
    return scenario_targets(_by_scenario(rows))


def scenario_targets(verdicts: Mapping[str, VStats]) -> list[tuple[str, bool, str]]:
    """The targets of the scenarios' verdict statistics (a scenario of vehicle draws also
    judges the tail); their paired bootstraps are the report's costliest step, so the
    benchmark computes them once for its markdown and its JSON."""
    return vtargets(verdicts, {sc: bool(scenario(sc).seeds) for sc in verdicts})


def _by_scenario(rows: Sequence[Row]) -> dict[str, VStats]:
    """scenario -> its verdict statistics (:func:`.benchmark_verdicts.verdict_stats`)."""
    return {sc: verdict_stats([r for r in rows if r.scenario == sc])
            for sc in dict.fromkeys(r.scenario for r in rows)}


def _table_lines(table: Table, classes: Mapping[str, str] | None = None) -> list[str]:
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
            f"| {controller_label(c, (classes or {}).get(c))} | {d} | {v:g} | "
            f"{_fmt(e['rms_acc_vertical'], 1e3)} | "
            f"{_fmt(e['rms_acc_lateral'], 1e3)} | {_fmt(e['iso_acc_vertical'], 1e3)} | "
            f"{_fmt(e['iso_acc_lateral'], 1e3)} | {_fmt(e['sperling_vertical'], 1, 2)} | "
            f"{_fmt(e['sperling_lateral'], 1, 2)} | {_fmt(e['peak_force_kN'], 1, 3)} | "
            f"{_fmt(e['stroke_use'], 1, 3)} | {red} | {e['terminated']}/{e['n']} |")
    return lines


#: what the report says of the seed roles its rows ran on (``configs/seeds.yaml``)
SEED_NOTES: dict[str, str] = {
    "test": "the sealed test seeds (configs/seeds.yaml role `test`: no tuning, training, "
            "selection or study reads them)",
    "validate": "validation seeds (configs/seeds.yaml role `validate`)"}


def report(tables: Mapping[str, Table] | Table, rows: Sequence[Row], seeds: Sequence[int],
           duration_s: float, coil_ripple: bool, wall: float, processes: int = 1,
           failed: Sequence[str] = (), seeds_role: str = "test",
           verdicts: Mapping[str, VStats] | None = None,
           computed_targets: Sequence[tuple[str, bool, str]] | None = None) -> str:
    """The benchmark's markdown: per scenario the verdict table (classes, bootstrap
    intervals, paired ratios, tail, gap closed) and the table of every metric (``tables``:
    scenario -> table, or one table, taken as `paper`'s), then the targets.
    ``failed``: one line per cell that failed (listed at the top; its rows are missing).
    Metrics left NaN are named with the reason
    (:attr:`~capsule_gym.control.evaluate.EpisodeMetrics.not_computed`). ``seeds_role``:
    the role of ``seeds`` (:data:`SEED_NOTES`); ``verdicts``: the rows'
    :func:`.benchmark_verdicts.verdict_stats` per scenario, and ``computed_targets`` their
    :func:`scenario_targets`, if already computed."""
    if tables and isinstance(next(iter(tables)), tuple):
        tables = {"paper": cast(Table, tables)}
    by_scenario = cast(Mapping[str, Table], tables)
    vs_all = dict(verdicts) if verdicts is not None else _by_scenario(rows)
    ran = {r.controller for r in rows}
    classes = {c: e["class"] for v in vs_all.values() for (c, _, _), e in v.items()}
    lines = [
        "# capsule-gym benchmark: passive against active secondary suspension", "",
        f"- guideway seeds {list(seeds)}: {SEED_NOTES.get(seeds_role, seeds_role)}; "
        f"vehicle-draw scenarios: their own draws, below; {duration_s:g} s episodes, coil "
        f"ripple {'on' if coil_ripple else 'off'}, control at "
        f"{env_default('control_hz'):g} Hz",
        "- information classes: " + ", ".join(
            f"`{k}` ({', '.join(sorted(c for c, v in classes.items() if v == k)) or 'none'})"
            for k in INFORMATION_CLASSES)
        + ". `sensors`: what a vehicle measures; `sensors_preview`: and the guideway ahead; "
        "`privileged`: what no vehicle measures (the simulator's state, `full` / "
        "`full_preview`, which holds no guideway: not a superset of the sensors; or the "
        "vehicle draw's true model). Passive reads nothing (`sensors`, the least).",
        f"- verdict statistics: over the episodes run to the end, the mean with its 95 % "
        f"percentile bootstrap interval ({N_RESAMPLES} resamples, fixed seed), the tail "
        f"(mean of the worst {TAIL_SHARE:.0%} of seeds, at least one) and the worst seed; "
        "ratios are paired (the same seeds for both rows; ratio of means over paired "
        "resamples). An ended episode is counted, never averaged in; A beats B when A "
        "ended no episode B ran to the end and the upper bound of every ratio's interval "
        "(A over B) is below 1 (capsule_gym/studies/benchmark_stats.py)",
        "- metric tables: mean ± 95 % confidence half-width (Student t over seeds, ended "
        "episodes included); accelerations at the carbody centre in mm/s^2; ISO = ISO "
        "2631-1 Wk (vertical) / Wd (lateral) weighted RMS; Wz = Sperling ride index; "
        "stroke use = max |stroke| / limit; RMS change vs passive: negative = lower than "
        "passive (-90 % = a tenth of it)",
        "- observations: " + ", ".join(f"{c.name} `{c.observation}`" for c in REGISTRY
                                       if c.observation is not None and c.name in ran)
        + ", policies as trained (see the meta.json of policies/<design>/, "
        "<design>_preview/, <design>_sensors/ and <design>_sensors_preview/)",
        *(["- robust_*: weights tuned against vehicle variation (configs/controllers.yaml)"]
          if any(c.startswith("robust_") for c in ran) else []),
        f"- {len(rows)} episodes in {wall:.0f} s wall time, in {processes} "
        f"process{'es' if processes > 1 else ''}",
    ]
    why = [r.m.not_computed for r in rows if r.m.not_computed]
    lines += [f"- not computed (nan) in {why.count(w)} of {len(rows)} episodes: {w}"
              for w in sorted(set(why))]
    lines += [f"- **failed cell** (no rows): {f}" for f in failed]
    for sc in dict.fromkeys([*by_scenario, *vs_all]):
        scen = scenario(sc)
        vs = vs_all.get(sc, {})
        lines += ["", f"## Scenario `{sc}`: {scen.about} (preset `{scen.irregularity}`)", ""]
        if scen.seeds:
            seeds_v = sorted({r.m.seed for r in rows if r.scenario == sc})
            lines += [f"Vehicles: variation `{scen.variation}`, one draw per seed "
                      f"{seeds_v[0]}-{seeds_v[-1]} ({len(seeds_v)} draws, configs/seeds.yaml "
                      f"role `{seeds_role}`); the controllers are designed on the "
                      "nominal vehicle and never told the draw (a `privileged` row may be).", ""]
        lines += ["### Verdict statistics (RMS, mm/s^2)", ""]
        lines += verdict_lines(vs, tail=bool(scen.seeds))
        if any(c == GAP_REFERENCE for c, _, _ in vs):
            lines += ["", f"Gap closed: (mean of {GAP_START} - mean of the row) / (mean of "
                      f"{GAP_START} - mean of {GAP_REFERENCE}), over the draws all three ran "
                      f"to the end: 1 = as good as knowing the vehicle, 0 = no better than "
                      f"{GAP_START}."]
        lines += _runs_lines([r for r in rows if r.scenario == sc])
        lines += [""]
        if scen.seeds:
            # each row's first training run, as the verdicts (the other runs: _runs_lines)
            lines += _robust_lines(robust_summary([r for r in rows if r.scenario == sc
                                                   and not r.policy_run]))
            lines += ["", f"Figure: [RMS over the draws](benchmark_{sc}.png)"]
            continue
        if sc in by_scenario:
            lines += ["### Every metric", ""]
            lines += _table_lines(by_scenario[sc], classes)
        lines += ["", f"Figures: [RMS](benchmark_rms_{sc}.png), "
                  f"[ISO weighted](benchmark_iso_{sc}.png)"]
    tg = scenario_targets(vs_all) if computed_targets is None else list(computed_targets)
    if tg:
        lines += ["", "## Targets (computed from the verdict statistics above)", "",
                  "Each learned row, in each cell: it ends no episode, and it beats every "
                  "rival of its information class or less (every other row but passive whose "
                  "class holds no more information) on the mean RMS, and on vehicle draws "
                  "also the tail, vertical and lateral, by the rule above.", "",
                  "| target | met | measured |", "|---|---|---|"]
        lines += [f"| {name} | {'yes' if ok else 'no'} | {val} |" for name, ok, val in tg]
        lines += ["", f"{sum(ok for _, ok, _ in tg)} of {len(tg)} targets met."]
    lines.append("")
    return "\n".join(lines)


def _runs_lines(rows: Sequence[Row]) -> list[str]:
    """Learned rows over their training runs, where a row has more than one: per row and
    cell the mean RMS of each run and the mean and spread (standard deviation) over the
    runs."""
    runs: dict[tuple[str, str, float], dict[str, list[Row]]] = {}
    for r in rows:
        runs.setdefault((r.controller, r.design, r.speed_kmh), {}).setdefault(
            r.policy_run, []).append(r)
    multi = {k: v for k, v in runs.items() if len(v) > 1}
    if not multi:
        return []
    lines = ["", "Learned rows over their training runs (the row above is its first run): "
             "mean RMS over the completed episodes per run, then the mean and standard "
             "deviation over the runs (mm/s^2).", "",
             "| controller | design | km/h | runs | vert per run | vert over runs | "
             "lat per run | lat over runs |", "|---|---|---|---|---|---|---|---|"]
    for (c, d, v), by_run in sorted(multi.items()):
        cols = [c, d, f"{v:g}", ", ".join(k or "first" for k in by_run)]
        for ax in ("vertical", "lateral"):
            means = [float(np.mean([getattr(r.m, f"rms_acc_{ax}") for r in rs
                                    if not r.m.terminated] or [math.nan]))
                     for rs in by_run.values()]
            cols += [", ".join(f"{m * 1e3:.3f}" for m in means),
                     f"{np.nanmean(means) * 1e3:.3f} ± {np.nanstd(means, ddof=1) * 1e3:.3f}"]
        lines.append("| " + " | ".join(cols) + " |")
    return lines


def summary_json(tables: Mapping[str, Table], seeds: Sequence[int], duration_s: float,
                 coil_ripple: bool, wall: float, processes: int,
                 verdicts: Mapping[str, VStats] | None = None,
                 computed_targets: Sequence[tuple[str, bool, str]] | None = None
                 ) -> dict[str, Any]:
    """The benchmark's tables and targets as JSON-ready numbers (``benchmark.json``,
    ``capsule-gym benchmark --json``): per scenario one entry per controller, design and
    speed with ``n``, ``terminated``, each metric's ``mean`` and ``ci95`` half-width in the
    CSV's units (:data:`CSV_UNITS`), and ``rms_change_vs_passive`` (vertical, lateral:
    relative, negative = lower than passive); ``verdicts``: per scenario the verdict
    statistics (:func:`.benchmark_verdicts.verdicts_json`) and ``targets`` from them."""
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
    vs_all = dict(verdicts or {})
    out["verdicts"] = {sc: verdicts_json(vs) for sc, vs in vs_all.items()}
    tg = scenario_targets(vs_all) if computed_targets is None else computed_targets
    out["targets"] = [{"target": n, "met": ok, "measured": t} for n, ok, t in tg]
    return out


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


def _robust_lines(summary: Mapping[tuple[str, str, float], Mapping[str, Any]]
                  ) -> list[str]:
    """The vehicle-draw scenario's peak stroke use and force over all draws (ended ones
    included), per row."""
    lines = ["### Peak stroke use and force over the draws (ended draws included)", "",
             "| controller | design | km/h | ended | seeds ended | peak stroke use | "
             "peak force kN |", "|---|---|---|---|---|---|---|"]
    order = {c: i for i, c in enumerate(CONTROLLERS)}
    for (c, d, v), e in sorted(summary.items(),
                               key=lambda kv: (kv[0][1], kv[0][2], order.get(kv[0][0], 99))):
        ended = ", ".join(str(x) for x in e["seeds_ended"]) or "-"
        lines.append(f"| {c} | {d} | {v:g} | {e['ended']}/{e['n']} | {ended} | "
                     f"{e['stroke_use_max']:.3f} | {e['peak_force_kN_max']:.3f} |")
    return lines
