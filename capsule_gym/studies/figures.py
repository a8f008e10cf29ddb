"""The model's versions of the paper's Figs. 18-25 (bogie displacement, carbody acceleration).

Drawn with matplotlib's object API on the Agg canvas (``Figure`` + ``FigureCanvasAgg``): no
pyplot, so no global backend switch, no display needed and no figure registry to leak.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..io import save_figure
from .readings import DESIGNS, SPEEDS_KMH
from .signals import bogie_rms_mm, carbody_acc_mm_s2
from .simulate import SimResult

#: File names of the model's versions of the paper's figures.
FIGURES: dict[str, str] = {
    "fig18": "fig18_bogie_300kmh.png",
    "fig19": "fig19_bogie_600kmh.png",
    "fig20": "fig20_bogie_900kmh.png",
    "fig21": "fig21_bogie_rms.png",
    "fig22": "fig22_carbody_300kmh.png",
    "fig23": "fig23_carbody_600kmh.png",
    "fig24": "fig24_carbody_900kmh.png",
    "fig25": "fig25_carbody_rms.png",
}
#: Figure numbers of the time-history figures per speed (bogie, carbody).
_TIME_FIGS: dict[int, tuple[str, str]] = {
    300: ("fig18", "fig22"), 600: ("fig19", "fig23"), 900: ("fig20", "fig24"),
}
#: Plotted points per line at most: a 30 s record at 100 Hz is 3000 samples, and more
#: points than pixels only slow the rasteriser.
MAX_POINTS = 3000
DPI = 100
_COLORS = {"A": "tab:blue", "B": "tab:orange", "C": "tab:green"}


def _new_figure(nrows: int, ncols: int, height: float) -> tuple[Any, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, height), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    # fixed margins (inches): constrained layout would double the rendering time
    fig.subplots_adjust(left=0.7 / 11, right=1 - 0.2 / 11, top=1 - 0.6 / height,
                        bottom=0.55 / height, hspace=0.55, wspace=0.18)
    return fig, axes


def _thin(t: np.ndarray, *ys: np.ndarray) -> tuple[np.ndarray, ...]:
    step = max(1, math.ceil(t.size / MAX_POINTS))
    return (t[::step],) + tuple(y[::step] for y in ys)


def _bogie_time_figure(cases: Mapping[tuple[str, int], SimResult], speed: int, num: int,
                       path: Path) -> None:
    fig, axes = _new_figure(len(DESIGNS), 2, 2.4 * len(DESIGNS) + 0.6)
    for i, d in enumerate(DESIGNS):
        res = cases[(d, speed)]
        ch = res.channels()
        for j, direction in enumerate(("vertical", "lateral")):
            ax = axes[i, j]
            t, f, r = _thin(res.t, ch[f"bogie_front_{direction}_mm"],
                            ch[f"bogie_rear_{direction}_mm"])
            ax.plot(t, f, lw=0.7, label="front bogie")
            ax.plot(t, r, lw=0.7, label="rear bogie", alpha=0.8)
            ax.set_title(f"Design {d}: {direction} displacement", fontsize=10)
            ax.set_ylabel("mm")
            ax.grid(alpha=0.3)
            if i == len(DESIGNS) - 1:
                ax.set_xlabel("time (s)")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"Fig. {num} (model): front and rear bogie displacement at {speed} km/h")
    save_figure(fig, path, dpi=DPI)


def _carbody_time_figure(cases: Mapping[tuple[str, int], SimResult], speed: int, num: int,
                         path: Path) -> None:
    fig, axes = _new_figure(len(DESIGNS), 2, 2.4 * len(DESIGNS) + 0.6)
    for i, d in enumerate(DESIGNS):
        res = cases[(d, speed)]
        for j, direction in enumerate(("vertical", "lateral")):
            ax = axes[i, j]
            t, a = _thin(res.t, carbody_acc_mm_s2(res, direction))
            ax.plot(t, a, lw=0.7, color=_COLORS[d])
            ax.set_title(f"Design {d}: carbody {direction} acceleration", fontsize=10)
            ax.set_ylabel("mm/s$^2$")
            ax.grid(alpha=0.3)
            if i == len(DESIGNS) - 1:
                ax.set_xlabel("time (s)")
    fig.suptitle(f"Fig. {num} (model): carbody acceleration at {speed} km/h")
    save_figure(fig, path, dpi=DPI)


def _rms_figure(table: Mapping[str, Mapping[str, Sequence[float]]], title: str, unit: str,
                path: Path) -> None:
    """``table[direction][design]`` = RMS at SPEEDS_KMH."""
    fig, axes = _new_figure(1, 2, 3.8)
    for j, direction in enumerate(("vertical", "lateral")):
        ax = axes[0, j]
        for d in DESIGNS:
            ax.plot(SPEEDS_KMH, table[direction][d], marker="o", color=_COLORS[d],
                    label=f"Design {d}")
        ax.set_title(f"RMS {direction}", fontsize=10)
        ax.set_xlabel("speed (km/h)")
        ax.set_ylabel(unit)
        ax.set_xticks(list(SPEEDS_KMH))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    save_figure(fig, path, dpi=DPI)


def rms_tables(cases: Mapping[tuple[str, int], SimResult]
                ) -> tuple[dict[str, dict[str, list[float]]], dict[str, dict[str, list[float]]]]:
    bogie = {dr: {d: [bogie_rms_mm(cases[(d, s)], dr) for s in SPEEDS_KMH] for d in DESIGNS}
             for dr in ("vertical", "lateral")}
    body = {dr: {d: [float(np.sqrt(np.mean(carbody_acc_mm_s2(cases[(d, s)], dr) ** 2)))
                     for s in SPEEDS_KMH] for d in DESIGNS}
            for dr in ("vertical", "lateral")}
    return bogie, body


def draw_figures(cases: Mapping[tuple[str, int], SimResult], out: Path) -> dict[str, Path]:
    paths = {k: out / v for k, v in FIGURES.items()}
    for speed, (fb, fc) in _TIME_FIGS.items():
        _bogie_time_figure(cases, speed, int(fb[3:]), paths[fb])
        _carbody_time_figure(cases, speed, int(fc[3:]), paths[fc])
    bogie, body = rms_tables(cases)
    _rms_figure(bogie, "Fig. 21 (model): RMS bogie displacement (front and rear) vs speed",
                "mm", paths["fig21"])
    _rms_figure(body, "Fig. 25 (model): RMS carbody acceleration vs speed", "mm/s$^2$",
                paths["fig25"])
    return paths
