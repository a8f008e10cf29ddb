"""The benchmark's report from its rows: tables (mean and 95 % confidence interval per
scenario, controller, design and speed), the targets computed from them, the Markdown and
JSON reports, the bar charts, and the ``robust`` scenario's summary, plot and targets."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from scipy import stats

from ..control.evaluate import EpisodeMetrics
from ..control.registry import CONTROLLERS as REGISTRY
from ..envs.settings import env_default
from ..envs.variation import variation_seeds
from ..io import save_figure
from .benchmark_spec import (
    CONTROLLERS,
    CSV_UNITS,
    METRICS,
    SCENARIO_PARTS,
    Row,
    Scenario,
    controller_label,
    scenario,
)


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
    * `rough`: the learned policy beats the LQR (whose linear law does not know the limits);
    * the sensor-based policy (``sensor_policy``) ends no episode and beats skyhook in every
      `paper` cell, and beats the LQG on `rough` (issue 22: it keeps the nominal targets on
      the sensors a vehicle has). A rival that ended an episode is beaten by a policy that
      ended none.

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

    def safe_pair(table: Table, a: str, b: str, d: str, v: float) -> tuple[bool, str]:
        ok, txt = pair(table, a, b, d, v)
        ea, eb = table[(a, d, v)]["terminated"], table[(b, d, v)]["terminated"]
        ok = ea == 0 and (ok or eb > 0)
        return ok, f"{txt}; ended {ea} vs {eb}"

    sp = "sensor_policy"
    for name, table, rival in (("paper", paper, "skyhook"), ("rough", rough, "lqg")):
        for d, v in sorted({(k[1], k[2]) for k in table if k[0] == sp}):
            if (rival, d, v) in table:
                ok, txt = safe_pair(table, sp, rival, d, v)
                out.append((f"{name} {d} {v:g} km/h: {sp} ends no episode and beats {rival} "
                            "(vertical and lateral)", ok, txt))
    return out


def _table_lines(table: Table, observations: Mapping[str, str] | None = None) -> list[str]:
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
            f"| {controller_label(c, (observations or {}).get(c))} | {d} | {v:g} | "
            f"{_fmt(e['rms_acc_vertical'], 1e3)} | "
            f"{_fmt(e['rms_acc_lateral'], 1e3)} | {_fmt(e['iso_acc_vertical'], 1e3)} | "
            f"{_fmt(e['iso_acc_lateral'], 1e3)} | {_fmt(e['sperling_vertical'], 1, 2)} | "
            f"{_fmt(e['sperling_lateral'], 1, 2)} | {_fmt(e['peak_force_kN'], 1, 3)} | "
            f"{_fmt(e['stroke_use'], 1, 3)} | {red} | {e['terminated']}/{e['n']} |")
    return lines


def report(tables: Mapping[str, Table] | Table, rows: Sequence[Row], seeds: Sequence[int],
           duration_s: float, coil_ripple: bool, wall: float, processes: int = 1,
           failed: Sequence[str] = (), observations: Mapping[str, str] | None = None
           ) -> str:
    """The benchmark's markdown: one table per scenario (``tables``: scenario -> table, or
    one table, taken as `paper`'s), then the targets. ``failed``: one line per cell that
    failed (listed at the top; its rows are missing). Metrics left NaN are named with the
    reason (:attr:`~capsule_gym.control.evaluate.EpisodeMetrics.not_computed`).
    ``observations``: what each row the registry does not know reads (a user's policy: its
    ``meta.json``'s observation), which classes and marks it as the registry's rows are
    (:func:`~.benchmark_spec.controller_label`)."""
    observations = dict(observations or {})
    if tables and isinstance(next(iter(tables)), tuple):
        tables = {"paper": cast(Table, tables)}
    by_scenario = cast(Mapping[str, Table], tables)
    ran = {r.controller for r in rows}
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
                                       if c.observation is not None and c.name in ran)
        + "".join(f", {c} `{o}`" for c, o in observations.items() if c in ran)
        + " (`sensors`: what a vehicle measures), policies as trained (see the meta.json "
        "of policies/<design>/, <design>_preview/, <design>_sensors/ and "
        "<design>_sensors_preview/)",
        *(["- robust_*: weights tuned against vehicle variation (configs/controllers.yaml)"]
          if any(c.startswith("robust_") for c in ran) else []),
        "- (oracle): the controller reads the simulator's full state, which no vehicle has",
        f"- {len(rows)} episodes in {wall:.0f} s wall time, in {processes} "
        f"process{'es' if processes > 1 else ''}",
    ]
    why = [r.m.not_computed for r in rows if r.m.not_computed]
    lines += [f"- not computed (nan) in {why.count(w)} of {len(rows)} episodes: {w}"
              for w in sorted(set(why))]
    lines += [f"- **failed cell** (no rows): {f}" for f in failed]
    for sc, table in by_scenario.items():
        scen = scenario(sc)
        lines += ["", f"## Scenario `{sc}`: {scen.about} (preset `{scen.irregularity}`)", ""]
        if scen.seeds:  # vehicle draws: mean and worst draw, episodes ended
            lines += _robust_lines(robust_summary([r for r in rows if r.scenario == sc]),
                                   scen, observations)
            lines += ["", f"Figure: [RMS, mean and worst draw](benchmark_{sc}.png)"]
            continue
        lines += _table_lines(table, observations)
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


def controller_colors(n: int) -> list[Any]:
    """One distinct colour per controller of a figure: matplotlib's ten-colour cycle
    (``C0``-``C9``) for up to ten, else the twenty of ``tab20`` (the cycle would repeat).

    Parameters
    ----------
    n : int
        Number of controllers.

    Returns
    -------
    list
        ``n`` matplotlib colours, in the controllers' order.
    """
    import matplotlib

    tab20 = matplotlib.colormaps["tab20"]
    return [f"C{k}" if n <= 10 else tab20(k % 20) for k in range(n)]


def plot(table: dict[tuple[str, str, float], dict[str, Any]], out: Path,
         designs: Sequence[str], speeds: Sequence[float], controllers: Sequence[str],
         suffix: str = "", title: str = "",
         observations: Mapping[str, str] | None = None) -> dict[str, Path]:
    """Bar charts of the RMS and ISO-weighted RMS carbody acceleration (mean and 95 % CI
    over the seeds), vertical and lateral, per speed and design.

    Parameters
    ----------
    table : dict
        (controller, design, speed) to its aggregated metrics (each a (mean, ci95) pair).
    out : Path
        The folder the figures are written to.
    designs, speeds, controllers : sequence
        What the figures show, in order (one colour per controller,
        :func:`controller_colors`).
    suffix : str, optional
        Appended to the file names (the scenario's, e.g. ``_rough``).
    title : str, optional
        Put before the figures' title.
    observations : mapping, optional
        What each row the registry does not know reads (its label's mark,
        :func:`~.benchmark_spec.controller_label`).

    Returns
    -------
    dict
        File name to the path written (``benchmark_rms<suffix>.png``,
        ``benchmark_iso<suffix>.png``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    colors = controller_colors(len(controllers))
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
                    ax.bar(xs, ms, width, yerr=cs, capsize=2, color=colors[k],
                           label=controller_label(c, (observations or {}).get(c)))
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
                  scen: Scenario, observations: Mapping[str, str] | None = None) -> list[str]:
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
            f"| {controller_label(c, (observations or {}).get(c))} | {d} | {v:g} | "
            f"{mm(e['rms_vertical_mean'])} | "
            f"{mm(e['rms_vertical_worst'])} | {mm(e['rms_lateral_mean'])} | "
            f"{mm(e['rms_lateral_worst'])} | {e['ended']}/{e['n']} | "
            f"{e['stroke_use_max']:.3f} | {e['peak_force_kN_max']:.3f} |")
    return lines


def plot_robust(summary: Mapping[tuple[str, str, float], Mapping[str, Any]], out: Path,
                designs: Sequence[str], controllers: Sequence[str], name: str,
                observations: Mapping[str, str] | None = None) -> dict[str, Path]:
    """Bars of the mean RMS over the vehicle draws, a marker at the worst draw, and the
    number of episodes ended written at the foot of the bar (vertical and lateral, per
    design); ``observations`` as :func:`plot`'s."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    fig = Figure(figsize=(4 + 2 * len(designs), 6), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, squeeze=False)
    width = 0.8 / max(1, len(controllers))
    colors = controller_colors(len(controllers))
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
    axes[0][0].legend(handles=[Patch(color=colors[k],
                                     label=controller_label(c, (observations or {}).get(c)))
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
    "sensor_policy": ("skyhook", "robust_lqg"),
    "sensor_policy_preview": ("robust_preview_lqg",)}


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
            passive = summ.get(("passive", d, v))
            out.append((f"{sc} {d} {v:g} km/h: {c} ends no episode", e["ended"] == 0,
                        f"{e['ended']} of {e['n']} ended" + (
                            "" if passive is None else
                            f" (passive: {passive['ended']} of {passive['n']})")))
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
