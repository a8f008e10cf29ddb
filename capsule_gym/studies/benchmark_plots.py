"""The benchmark's bar charts: a log scale (the good controllers ride at a tenth of passive
or less), colour by controller family, hatch by information class, the 95 % intervals as
error bars, the legend outside the axes; on vehicle draws also the tail (tied to its bar)
and the episodes ended (in a strip below the bars, never over them).

Drawn with matplotlib's object API on the Agg canvas (no pyplot, no global backend).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..envs.sensors import INFORMATION_CLASSES
from ..io import save_figure
from .benchmark_spec import is_learned, row_class

#: the families a row's colour comes from (its colormap), in the order they are tested
#: (:func:`family`)
FAMILIES: dict[str, str] = {"passive": "Greys", "skyhook": "YlOrBr", "mpc": "Purples",
                            "lqg": "Greens", "lqr": "Blues", "learned": "Reds",
                            "other": "copper"}
#: the hatch of each information class
HATCHES: dict[str, str] = {"sensors": "", "sensors_preview": "///", "privileged": "xxx"}


def family(name: str) -> str:
    """The family of the row ``name``: passive, skyhook, mpc, lqg or lqr (by name), learned
    (a trained policy), else other."""
    for f in ("passive", "skyhook", "mpc", "lqg", "lqr"):
        if f in name:
            return f
    return "learned" if is_learned(name) else "other"


def colours(controllers: Sequence[str]) -> dict[str, Any]:
    """One colour per row: shades of its family's colormap, evenly from light to dark
    over the family's rows in ``controllers`` (distinct within and across families)."""
    import matplotlib

    out: dict[str, Any] = {}
    members: dict[str, list[str]] = {}
    for c in controllers:
        members.setdefault(family(c), []).append(c)
    for fam, names in members.items():
        cmap = matplotlib.colormaps[FAMILIES[fam]]
        n = len(names)
        for k, c in enumerate(names):
            out[c] = cmap(0.55 if n == 1 else 0.4 + 0.5 * k / (n - 1))
    return out


def _legend(fig: Any, controllers: Sequence[str], col: Mapping[str, Any],
            classes: Mapping[str, str]) -> None:
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=col[c], edgecolor="black", lw=0.5,
                     hatch=HATCHES[classes[c]], label=c) for c in controllers]
    handles += [Patch(facecolor="white", edgecolor="black", lw=0.5, hatch=HATCHES[k],
                      label=f"class: {k}") for k in INFORMATION_CLASSES]
    fig.legend(handles=handles, loc="center left", bbox_to_anchor=(fig.legend_x, 0.5),
               fontsize=7, frameon=False)


def _new(width: float, height: float, rows: int, cols: int) -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    right = 1 - 2.3 / width  # room for the legend, outside the axes
    fig.subplots_adjust(left=0.95 / width, right=right, top=1 - 0.8 / height,
                        bottom=0.6 / height, hspace=0.45, wspace=0.3)
    fig.legend_x = right + 0.1 / width  # type: ignore[attr-defined]
    return fig, axes


def _log_axis(ax: Any) -> None:
    """A log y axis labelled in plain numbers (0.2, 1, 5), not powers of ten."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda y, _: ""))


def _errbar(mean: float, ci: tuple[float, float] | None) -> list[list[float]]:
    if ci is None or not all(math.isfinite(c) for c in ci):
        return [[0.0], [0.0]]
    return [[max(0.0, mean - ci[0])], [max(0.0, ci[1] - mean)]]


def plot(table: Mapping[tuple[str, str, float], Mapping[str, Any]], out: Path,
         designs: Sequence[str], speeds: Sequence[float], controllers: Sequence[str],
         suffix: str = "", title: str = "",
         verdicts: Mapping[tuple[str, str, float], Mapping[str, Any]] | None = None,
         classes: Mapping[str, str] | None = None) -> dict[str, Path]:
    """Bar charts of the RMS and the ISO-weighted RMS carbody acceleration per speed and
    design, vertical and lateral, on a log scale.

    The RMS bars are the verdict statistics' means (``verdicts``: the episodes run to the
    end, with their bootstrap intervals) when given, else ``table``'s (mean, Student-t
    half-width); the ISO bars are ``table``'s. ``classes``: row -> information class
    (default :func:`~.benchmark_spec.row_class`). Returns file name -> path
    (``benchmark_rms<suffix>.png``, ``benchmark_iso<suffix>.png``).
    """
    cls = {c: (classes or {}).get(c) or row_class(c) for c in controllers}
    col = colours(controllers)
    figs = {}
    for name, prefix, label in ((f"benchmark_rms{suffix}.png", "rms_acc", "RMS"),
                                (f"benchmark_iso{suffix}.png", "iso_acc",
                                 "ISO 2631 weighted RMS")):
        width = max(7.5, 3.2 * len(speeds) + 2.6)
        fig, axes = _new(width, 6.4, 2, len(speeds))
        bw = 0.8 / max(1, len(controllers))
        for row, ax_name in enumerate(("vertical", "lateral")):
            for j, v in enumerate(speeds):
                ax = axes[row][j]
                for k, c in enumerate(controllers):
                    for i, d in enumerate(designs):
                        key = (c, d, float(v))
                        x = i + (k - (len(controllers) - 1) / 2) * bw
                        if prefix == "rms_acc" and verdicts is not None and key in verdicts:
                            s = verdicts[key][ax_name]
                            if s["mean"] is None:
                                continue
                            m, err = s["mean"] * 1e3, _errbar(s["mean"], s["mean_ci"])
                        elif key in table:
                            mean, half = table[key][f"{prefix}_{ax_name}"]
                            half = 0.0 if math.isnan(half) else min(half, 0.999 * mean)
                            m, err = mean * 1e3, [[half], [half]]
                        else:
                            continue
                        ax.bar(x, m, bw, color=col[c], hatch=HATCHES[cls[c]],
                               edgecolor="black", lw=0.3,
                               yerr=[[e * 1e3 for e in err[0]], [e * 1e3 for e in err[1]]],
                               error_kw={"elinewidth": 0.7, "capsize": 1.5})
                _log_axis(ax)
                ax.set_xticks(range(len(designs)), [f"design {d}" for d in designs])
                ax.set_title(f"{ax_name}, {v:g} km/h", fontsize=10)
                ax.set_ylabel(f"{label} (mm/s²)")
                ax.grid(axis="y", which="both", alpha=0.3)
        _legend(fig, controllers, col, cls)
        what = ("mean over the episodes run to the end, 95 % bootstrap interval"
                if prefix == "rms_acc" and verdicts is not None else "mean, 95 % CI")
        fig.suptitle(f"{title + ': ' if title else ''}carbody {label}, log scale\n({what})",
                     fontsize=10)
        path = out / name
        save_figure(fig, path)
        figs[name] = path
    return figs


def plot_robust(verdicts: Mapping[tuple[str, str, float], Mapping[str, Any]], out: Path,
                designs: Sequence[str], controllers: Sequence[str], name: str,
                classes: Mapping[str, str] | None = None) -> dict[str, Path]:
    """The vehicle-draw scenario's chart: per design the mean RMS over the draws run to
    the end (bar, log scale) with its bootstrap interval (error bar), the tail (the mean of
    the worst 20 % of draws: a black-edged diamond on the bar's own centre line, joined to
    the bar's top) and the episodes ended (``n/N``, in a strip below the bars), vertical
    and lateral (``verdicts``: :func:`.benchmark_verdicts.verdict_stats`)."""
    cls = {c: (classes or {}).get(c) or row_class(c) for c in controllers}
    col = colours(controllers)
    width = 2.2 + 4.0 * len(designs)
    fig, axes = _new(width, 7.6, 2, 1)
    fig.subplots_adjust(hspace=0.55, bottom=0.12, top=1 - 0.85 / 7.6)
    bw = 0.8 / max(1, len(controllers))
    for row, ax_name in enumerate(("vertical", "lateral")):
        ax = axes[row][0]
        from matplotlib.transforms import blended_transform_factory

        strip = blended_transform_factory(ax.transData, ax.transAxes)
        for k, c in enumerate(controllers):
            for i, d in enumerate(designs):
                e = next((e for (cc, dd, _), e in verdicts.items() if cc == c and dd == d),
                         None)
                if e is None:
                    continue
                x = i + (k - (len(controllers) - 1) / 2) * bw
                s = e[ax_name]
                if s["mean"] is not None:
                    m = s["mean"] * 1e3
                    err = _errbar(s["mean"], s["mean_ci"])
                    ax.bar(x, m, bw, color=col[c], hatch=HATCHES[cls[c]], edgecolor="black",
                           lw=0.3, yerr=[[err[0][0] * 1e3], [err[1][0] * 1e3]],
                           error_kw={"elinewidth": 0.7, "capsize": 1.5})
                    t = s["tail"] * 1e3
                    ax.plot([x, x], [m, t], color="black", lw=0.5, ls=":")
                    ax.plot(x, t, "D", ms=3.2, mfc=col[c], mec="black", mew=0.6)
                ended = f"{e['ended']}/{e['n']}" if e["ended"] else ""
                ax.text(x, -0.04, ended, rotation=90, fontsize=6, ha="center", va="top",
                        transform=strip, color="firebrick")
        _log_axis(ax)
        ax.set_xticks(range(len(designs)), [f"design {d}" for d in designs])
        ax.tick_params(axis="x", pad=30)
        ax.set_title(ax_name, fontsize=10)
        ax.set_ylabel(f"RMS {ax_name} (mm/s²)")
        ax.grid(axis="y", which="both", alpha=0.3)
    _legend(fig, controllers, col, cls)
    fig.suptitle(f"{name}: carbody RMS over the vehicle draws: mean of the draws run to the "
                 "end (bar, 95 % bootstrap interval),\ntail = mean of the worst 20 % (◆), "
                 "episodes ended n/N in red below the bars; log scale", fontsize=9)
    path = out / f"benchmark_{name}.png"
    save_figure(fig, path)
    return {path.name: path}
