"""Frames of the capsule for the Gymnasium ``render()``: side view, front view, strip chart.

:class:`CapsuleRenderer` draws, with matplotlib's object API on an Agg canvas (no pyplot,
no global backend switch), one RGB frame per call of :meth:`CapsuleRenderer.frame`:

* a side view (x-z) of the carbody and both bogies, displaced and pitched, with the magnets,
  the secondary suspension and the guideway's vertical irregularity under the magnets;
* a front view (y-z, looking forward, so the vehicle's left is on the left) of the carbody
  and both bogies, displaced laterally and rolled, between the guideway sidewalls;
* a strip chart of the carbody vertical and lateral acceleration (mm/s^2) over the last
  ``history_s`` seconds;
* a status line with the time, the speed and the magnification.

Displacements and rotations are drawn ``magnify`` times their size (they are millimetres
and milliradians on a 24 m vehicle); the body outlines themselves are to scale. The
outlines are schematic: the paper publishes no carbody or bogie dimensions, so they are
sized from the suspension geometry of :class:`~capsule_gym.physics.params.VehicleParams`.

The figure and its artists are built once; a frame only updates artist data and redraws
the moving artists over a cached background (blitting), so it costs a few milliseconds.

For ``render_mode="human"``, :func:`show_frame` (or :meth:`CapsuleRenderer.show`) puts a
frame into a pyplot window when a display is available, and otherwise warns once and does
nothing.

Above ~500 lines as one idea, the frame: the three views share one figure, its cached
background and the vehicle's geometry.
"""

from __future__ import annotations

import math
import os
import sys
import time
import warnings
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon

from ..physics.layout import NPOS, NQ, PC, PF, RC, RF, WC, YC, YF, ZC, ZF
from ..physics.params import VehicleParams

__all__ = ["CapsuleRenderer", "FrameWindow", "close_window", "display_available", "show_frame"]


#: figure width in inches; the dpi follows the pixel width, so the layout is the same at
#: any resolution
_FIG_W_IN = 6.4
_NON_INTERACTIVE = frozenset({"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"})

_C_CARBODY = "#9db9d9"
_C_FRONT = "#e07b39"
_C_REAR = "#3c9a5f"
_C_GUIDEWAY = "#555555"
_C_VERT = "#1f5fbf"
_C_LAT = "#d0402b"


def _rot(pts: np.ndarray, angle: float) -> np.ndarray:
    """``pts`` (n, 2) rotated counter-clockwise by ``angle`` (rad)."""
    c = math.cos(angle)
    s = math.sin(angle)
    out = np.empty_like(pts)
    out[:, 0] = c * pts[:, 0] - s * pts[:, 1]
    out[:, 1] = s * pts[:, 0] + c * pts[:, 1]
    return out


def _box(x0: float, x1: float, z0: float, z1: float, chamfer: float = 0.0) -> np.ndarray:
    """Corners (n, 2) of a rectangle, its upper corners cut by ``chamfer``."""
    if chamfer <= 0.0:
        return np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])
    return np.array([[x0, z0], [x1, z0], [x1, z1 - chamfer], [x1 - chamfer, z1],
                     [x0 + chamfer, z1], [x0, z1 - chamfer]])


def _equal_limits(ax: Axes, x0: float, x1: float, z0: float, z1: float, fig_w: float,
                  fig_h: float, invert_x: bool = False) -> None:
    """Limits of ``ax`` that contain [x0, x1] x [z0, z1] at one metre per metre on screen.

    Computed from the axes' pixel size, so no aspect adjustment happens at draw time.
    """
    pos = ax.get_position()
    w_px = pos.width * fig_w
    h_px = pos.height * fig_h
    scale = max((x1 - x0) / w_px, (z1 - z0) / h_px)  # m per pixel
    xc = 0.5 * (x0 + x1)
    zc = 0.5 * (z0 + z1)
    hx = 0.5 * scale * w_px
    hz = 0.5 * scale * h_px
    ax.set_xlim((xc + hx, xc - hx) if invert_x else (xc - hx, xc + hx))
    ax.set_ylim(zc - hz, zc + hz)


def _nice_ceil(x: float) -> float:
    """Smallest of 1, 2, 2.5, 5 times a power of ten that is >= ``x`` (> 0)."""
    e = 10.0 ** math.floor(math.log10(x))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * e >= x * (1.0 - 1e-12):
            return m * e
    return 10.0 * e  # pragma: no cover - the loop always returns


class CapsuleRenderer:
    """RGB frames of the 15-DOF capsule state and its recent carbody accelerations.

    Parameters
    ----------
    vehicle
        Geometry source: bogie spacing, magnet positions, half tracks and secondary heights.
    width, height
        Frame size in pixels.
    magnify
        Scale factor of the drawn displacements and rotations (the outlines are to scale).
    history_s
        Time span of the acceleration strip chart (s).
    fps
        Frame rate :meth:`show` paces a window to (wall clock); :meth:`frame` ignores it.
    max_samples
        Capacity of the acceleration history ring buffer. Pushes faster than
        ``max_samples / history_s`` per second shorten the charted span (the oldest samples
        are dropped first); the memory stays bounded either way.

    Notes
    -----
    Call :meth:`push` once per environment step and :meth:`frame` when a picture is needed.
    A :meth:`push` with a time earlier than the previous one starts a new history (a new
    episode), as does :meth:`reset`.
    """

    def __init__(
        self,
        vehicle: VehicleParams,
        width: int = 640,
        height: int = 400,
        magnify: float = 100.0,
        history_s: float = 5.0,
        fps: float = 30.0,
        *,
        max_samples: int = 2048,
    ) -> None:
        if int(width) < 64 or int(height) < 64:
            raise ValueError(f"width, height: must be at least 64 pixels, got {width}x{height}")
        if not (math.isfinite(magnify) and magnify > 0):
            raise ValueError(f"magnify: must be a positive number, got {magnify!r}")
        if not (math.isfinite(history_s) and history_s > 0):
            raise ValueError(f"history_s: must be a positive number, got {history_s!r}")
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps: must be a positive number, got {fps!r}")
        if int(max_samples) < 2:
            raise ValueError(f"max_samples: must be at least 2, got {max_samples!r}")
        self.vehicle = vehicle
        self.width = int(width)
        self.height = int(height)
        self.magnify = float(magnify)
        self.history_s = float(history_s)
        self.fps = float(fps)
        self._cap = int(max_samples)
        self._hist = np.zeros((self._cap, 3))  # t, vertical, lateral (mm/s^2)
        self._head = 0  # next slot to write
        self._count = 0
        self._t = 0.0
        self._speed_kmh: float | None = None
        self._q = np.zeros(NQ)
        self._guide = np.zeros((NPOS, 2))
        self._ylim = 0.0
        self._background: Any = None
        self._closed = False
        self._window: FrameWindow | None = None
        self._last_show = -math.inf
        self._geometry()
        self._build()

    # ---- geometry --------------------------------------------------------------------------

    def _geometry(self) -> None:
        """Schematic body outlines (body coordinates about each CoM) from the vehicle data."""
        v = self.vehicle
        self._lh = 0.5 * v.bogie_spacing_m
        self._xm = np.asarray(v.magnet_x_m, dtype=float)
        self._bm = v.magnet_half_track_m
        self._bs = v.secondary_half_track_m
        self._hc = v.secondary_height_carbody_m
        self._hb = v.secondary_height_bogie_m
        self._hm = v.magnet_height_m
        # bogie CoM below the carbody CoM so the secondary attachments meet at equilibrium
        self._zb0 = self._hc - self._hb
        # bogie: spans its magnets, from below its magnets to 0.15 m below its secondary
        # attachment (the carbody ends 0.15 m above it: the gap shows the suspension)
        half_len_b = float(np.max(np.abs(self._xm))) + 0.5
        self._b_bot = min(self._hm, 0.0) - 0.3
        self._b_top = max(self._hb - 0.15, self._hm + 0.15, self._b_bot + 0.3)
        self._bogie_side = _box(-half_len_b, half_len_b, self._b_bot, self._b_top)
        half_w_b = max(self._bm - 0.15, 0.3)
        self._bogie_front = _box(-half_w_b, half_w_b, self._b_bot, self._b_top)
        # carbody: 3 m beyond each bogie's end, tapered ends, 2.8 m tall
        half_len_c = self._lh + half_len_b + 3.0
        self._c_bot = min(self._hc + 0.15, -0.3)
        self._c_top = self._c_bot + 2.8
        nose = 3.0
        self._carbody_side = np.array([
            [-half_len_c + 0.5, self._c_bot], [half_len_c - 0.5, self._c_bot],
            [half_len_c, self._c_bot + 0.6], [half_len_c - nose, self._c_top],
            [-half_len_c + nose, self._c_top], [-half_len_c, self._c_bot + 0.6],
        ])
        half_w_c = max(self._bs + 0.35, 0.5)
        self._carbody_front = _box(-half_w_c, half_w_c, self._c_bot, self._c_top, chamfer=0.6)
        # magnets (front view: left and right blocks; side view: centre-line markers)
        self._mag_front = np.array([[self._bm, self._hm], [-self._bm, self._hm]])
        # guideway line in the side view and sidewalls in the front view
        self._gw_z0 = self._zb0 + self._b_bot - 0.3
        self._half_len_c = half_len_c
        self._half_len_b = half_len_b
        wall_in = self._bm + 0.2
        self._walls = (
            _box(wall_in, wall_in + 0.3, self._hm - 0.7, self._hm + 0.7),
            _box(-wall_in - 0.3, -wall_in, self._hm - 0.7, self._hm + 0.7),
        )
        self._wall_in = wall_in

    # ---- figure ----------------------------------------------------------------------------

    def _build(self) -> None:
        """Create the figure, its axes, the static decoration and the moving artists once."""
        dpi = self.width / _FIG_W_IN
        # +0.25 px: the canvas truncates width * dpi to int
        fig = Figure(figsize=((self.width + 0.25) / dpi, (self.height + 0.25) / dpi), dpi=dpi,
                     facecolor="white")
        self._canvas = FigureCanvasAgg(fig)
        self._fig = fig
        mag = f"x{self.magnify:g}"
        fs = 7.0
        top = 1.0 - 28.0 / self.height  # status line height ~28 px at the reference size
        ax_s = fig.add_axes((0.05, 0.53, 0.93, top - 0.53 - 0.04))
        ax_f = fig.add_axes((0.05, 0.08, 0.30, 0.36))
        ax_a = fig.add_axes((0.45, 0.08, 0.53, 0.36))
        self._ax_side, self._ax_front, self._ax_acc = ax_s, ax_f, ax_a
        for ax in (ax_s, ax_f, ax_a):
            ax.tick_params(labelsize=fs - 1, length=2, pad=1.5)

        # side view
        xs = self._half_len_c + 0.8
        _equal_limits(ax_s, -xs, xs, self._gw_z0 - 0.9, self._c_top + 0.8, self.width,
                      self.height)
        ax_s.set_title(f"side view (x-z), displacements and pitch {mag}", fontsize=fs, pad=2)
        ax_s.set_xlabel("x (m, travel ->)", fontsize=fs, labelpad=1)
        ax_s.set_ylabel("z (m)", fontsize=fs, labelpad=1)
        ax_s.axhline(self._gw_z0, color=_C_GUIDEWAY, lw=0.6, ls=":", zorder=1)
        ax_s.text(0.005, 0.03, f"guideway vertical irregularity {mag}", transform=ax_s.transAxes,
                  fontsize=fs - 1, color=_C_GUIDEWAY, va="bottom")

        # front view (looking forward: +y, the vehicle's left, on the left)
        yf = self._wall_in + 0.7
        _equal_limits(ax_f, -yf, yf, self._zb0 + self._hm - 1.6, self._c_top + 0.5, self.width,
                      self.height, invert_x=True)
        ax_f.set_title(f"front view (y-z), lateral and roll {mag}", fontsize=fs, pad=2)
        ax_f.set_xlabel("y (m, + left)", fontsize=fs, labelpad=1)
        ax_f.set_ylabel("z (m)", fontsize=fs, labelpad=1)

        # acceleration strip chart, time relative to the latest sample
        ax_a.set_xlim(-self.history_s, 0.0)
        ax_a.set_title("carbody acceleration", fontsize=fs, pad=2)
        ax_a.set_xlabel("time relative to now (s)", fontsize=fs, labelpad=1)
        ax_a.set_ylabel("mm/s$^2$", fontsize=fs, labelpad=1)
        ax_a.grid(alpha=0.3, lw=0.5)
        ax_a.axhline(0.0, color="k", lw=0.5, zorder=1)

        anim: list[Artist] = []

        def poly(ax: Axes, pts: np.ndarray, **kw: Any) -> Polygon:
            p = Polygon(pts, closed=True, animated=True, **kw)
            ax.add_patch(p)
            anim.append(p)
            return p

        def line(ax: Axes, **kw: Any) -> Line2D:
            (ln,) = ax.plot([], [], animated=True, **kw)
            anim.append(ln)
            return ln

        edge = {"ec": "k", "lw": 0.7}
        self._gw_line = line(ax_s, color=_C_GUIDEWAY, lw=1.6, solid_capstyle="butt")
        # bogies over the carbody: at x100 they may overlap it, and they move most
        self._p_side_car = poly(ax_s, self._carbody_side, fc=_C_CARBODY, **edge)
        self._p_side_bogie = [poly(ax_s, self._bogie_side, fc=c, alpha=0.9, **edge)
                              for c in (_C_FRONT, _C_REAR)]
        self._l_side_sec = line(ax_s, color="k", lw=1.2)
        self._l_side_mag = line(ax_s, ls="none", marker="s", ms=3.0, mfc="k", mec="k")

        self._p_walls = [
            [poly(ax_f, w, fc=_C_GUIDEWAY, alpha=0.55, ec="none") for w in self._walls],
            [poly(ax_f, w, fill=False, ec=_C_GUIDEWAY, lw=0.8, ls="--") for w in self._walls],
        ]
        self._p_front_car = poly(ax_f, self._carbody_front, fc=_C_CARBODY, alpha=0.8, **edge)
        self._p_front_bogie = [
            poly(ax_f, self._bogie_front, fc=_C_FRONT, alpha=0.85, **edge),
            poly(ax_f, self._bogie_front, fill=False, ec=_C_REAR, lw=1.2, ls="--"),
        ]
        self._l_front_sec = line(ax_f, color="k", lw=1.0)
        self._l_front_mag = [
            line(ax_f, ls="none", marker="s", ms=3.5, mfc="k", mec="k"),
            line(ax_f, ls="none", marker="s", ms=3.5, mfc="none", mec=_C_REAR),
        ]

        self._l_acc = (line(ax_a, color=_C_VERT, lw=0.9, label="vertical"),
                       line(ax_a, color=_C_LAT, lw=0.9, label="lateral"))
        ax_a.legend(loc="upper left", fontsize=fs - 1, ncol=2, frameon=True, framealpha=0.8,
                    borderpad=0.3, handlelength=1.5, columnspacing=1.0)
        # bogie key in the front view
        ax_f.legend(handles=[Polygon(np.zeros((3, 2)), fc=_C_FRONT, ec="k", lw=0.7),
                             Polygon(np.zeros((3, 2)), fill=False, ec=_C_REAR, ls="--")],
                    labels=["front bogie", "rear bogie"], loc="lower center", fontsize=fs - 2,
                    ncol=2, frameon=False, handlelength=1.2, columnspacing=0.8,
                    borderaxespad=0.1)

        # status line: static labels in the background, only the numbers are redrawn
        # (glyph rendering is the most expensive part of a frame)
        zt = 1.0 - 8.0 / self.height
        txt: dict[str, Any] = {"fontsize": fs + 1, "va": "top", "family": "monospace"}
        fig.text(0.010, zt, "t =", ha="left", **txt)
        fig.text(0.120, zt, "s", ha="left", **txt)
        self._t_text = fig.text(0.115, zt, "", ha="right", animated=True, **txt)
        self._v_labels = (fig.text(0.165, zt, "v =", ha="left", visible=False, **txt),
                          fig.text(0.255, zt, "km/h", ha="left", visible=False, **txt))
        self._v_text = fig.text(0.250, zt, "", ha="right", animated=True, **txt)
        fig.text(0.99, zt, f"displacements and rotations drawn {mag}", ha="right",
                 color="#444444", **{**txt, "fontsize": fs})
        anim += [self._t_text, self._v_text]
        self._anim = anim
        self._set_ylim(10.0)

    def _set_ylim(self, lim: float) -> None:
        self._ylim = lim
        self._ax_acc.set_ylim(-lim, lim)
        self._background = None  # the static part changed: redraw it

    # ---- data ------------------------------------------------------------------------------

    def reset(self) -> None:
        """Clear the acceleration history (the drawn state stays until the next push)."""
        self._head = 0
        self._count = 0

    def push(
        self,
        t_s: float,
        q: np.ndarray,
        carbody_acc: tuple[float, float],
        guideway: np.ndarray | None = None,
        *,
        speed_kmh: float | None = None,
    ) -> None:
        """Record the current state.

        Parameters
        ----------
        t_s
            Simulation time (s). A time earlier than the last push starts a new history.
        q
            The 15 displacements in the core's order (m and rad); a longer state vector
            (displacements first, as ``core``'s 36-element state) is accepted.
        carbody_acc
            Carbody (vertical, lateral) acceleration (m/s^2), charted in mm/s^2.
        guideway
            Optional (8, 2) guideway (vertical, lateral) offsets (m) at the 8 magnet
            positions (front bogie magnets 0-3, rear 4-7, in ``magnet_x_m`` order); ``None``
            draws a straight guideway.
        speed_kmh
            Optional vehicle speed for the status line; ``None`` keeps the last one given.
        """
        qa = np.asarray(q, dtype=float).reshape(-1)
        if qa.size < NQ:
            raise ValueError(f"q: need the {NQ} displacements, got {qa.size} values")
        acc = np.asarray(carbody_acc, dtype=float).reshape(-1)
        if acc.size != 2:
            raise ValueError(f"carbody_acc: need (vertical, lateral), got {acc.size} values")
        if guideway is None:
            self._guide[:] = 0.0
        else:
            g = np.asarray(guideway, dtype=float)
            if g.shape != (NPOS, 2):
                raise ValueError(f"guideway: need shape ({NPOS}, 2), got {g.shape}")
            self._guide[:] = g
        t = float(t_s)
        if self._count and t < self._t:
            self.reset()
        self._t = t
        self._q[:] = qa[:NQ]
        if speed_kmh is not None:
            self._speed_kmh = float(speed_kmh)
        self._hist[self._head] = (t, 1e3 * acc[0], 1e3 * acc[1])
        self._head = (self._head + 1) % self._cap
        self._count = min(self._count + 1, self._cap)

    def history(self) -> np.ndarray:
        """The stored samples in time order: (n, 3) time (s), vertical, lateral (mm/s^2)."""
        idx = (self._head - self._count + np.arange(self._count)) % self._cap
        return self._hist[idx]

    # ---- drawing ---------------------------------------------------------------------------

    def _update_artists(self) -> None:
        m = self.magnify
        q = self._q
        g = self._guide
        lh, xm, zb0 = self._lh, self._xm, self._zb0
        xb = (lh, -lh)
        # side view: carbody about its CoM (0, 0); positive pitch lowers the nose
        car = _rot(self._carbody_side, -m * q[PC])
        car[:, 1] += m * q[ZC]
        self._p_side_car.set_xy(car)
        sec_x: list[float] = []
        sec_z: list[float] = []
        mag = np.empty((2, 4, 2))
        gw_x: list[float] = []
        gw_z: list[float] = []
        for b in range(2):
            ang = -m * q[PF + b]
            bog = _rot(self._bogie_side, ang)
            bog[:, 0] += xb[b]
            bog[:, 1] += zb0 + m * q[ZF + b]
            self._p_side_bogie[b].set_xy(bog)
            mpts = _rot(np.column_stack([xm, np.full(4, self._hm)]), ang)
            mag[b, :, 0] = mpts[:, 0] + xb[b]
            mag[b, :, 1] = mpts[:, 1] + zb0 + m * q[ZF + b]
            # secondary unit: from the carbody underside above the bogie centre to the
            # bogie top (drawn 0.3 m long at equilibrium; its length change is the
            # magnified suspension deflection)
            cp = _rot(np.array([[xb[b], self._c_bot]]), -m * q[PC])[0]
            bp = _rot(np.array([[0.0, self._b_top]]), ang)[0]
            sec_x += [cp[0], bp[0] + xb[b], math.nan]
            sec_z += [cp[1] + m * q[ZC], bp[1] + zb0 + m * q[ZF + b], math.nan]
            ez = self._gw_z0 + m * g[4 * b:4 * b + 4, 0]
            x0 = xb[b] + xm
            gw_x += [x0[0] - 0.6, *x0, x0[-1] + 0.6, math.nan]
            gw_z += [ez[0], *ez, ez[-1], math.nan]
        self._l_side_sec.set_data(sec_x, sec_z)
        self._l_side_mag.set_data(mag[:, :, 0].ravel(), mag[:, :, 1].ravel())
        self._gw_line.set_data(gw_x, gw_z)

        # front view: (y, z); positive roll lifts the left (+y) side
        car = _rot(self._carbody_front, m * q[RC])
        car[:, 0] += m * q[YC]
        car[:, 1] += m * q[ZC]
        self._p_front_car.set_xy(car)
        fsec_y: list[float] = []
        fsec_z: list[float] = []
        for b in range(2):
            ang = m * q[RF + b]
            dy = m * q[YF + b]
            dz = zb0 + m * q[ZF + b]
            bog = _rot(self._bogie_front, ang)
            bog[:, 0] += dy
            bog[:, 1] += dz
            self._p_front_bogie[b].set_xy(bog)
            mp = _rot(self._mag_front, ang)
            self._l_front_mag[b].set_data(mp[:, 0] + dy, mp[:, 1] + dz)
            wy = m * float(np.mean(g[4 * b:4 * b + 4, 1]))
            wz = zb0 + m * float(np.mean(g[4 * b:4 * b + 4, 0]))
            for wall, pts in zip(self._p_walls[b], self._walls, strict=True):
                wall.set_xy(pts + (wy, wz))
            # secondary units left and right: carbody point at x = xb (pitch and yaw of
            # the carbody move it too) to the bogie point
            cy = m * (q[YC] + xb[b] * q[WC])
            cz = m * (q[ZC] - xb[b] * q[PC])
            cp = _rot(np.array([[self._bs, self._c_bot], [-self._bs, self._c_bot]]), m * q[RC])
            bp = _rot(np.array([[self._bs, self._b_top], [-self._bs, self._b_top]]), ang)
            for k in range(2):
                fsec_y += [cp[k, 0] + cy, bp[k, 0] + dy, math.nan]
                fsec_z += [cp[k, 1] + cz, bp[k, 1] + dz, math.nan]
        self._l_front_sec.set_data(fsec_y, fsec_z)

        # strip chart
        h = self.history()
        keep = h[:, 0] >= self._t - self.history_s
        h = h[keep]
        tr = h[:, 0] - self._t
        self._l_acc[0].set_data(tr, h[:, 1])
        self._l_acc[1].set_data(tr, h[:, 2])
        peak = float(np.max(np.abs(h[:, 1:]))) if h.size else 0.0
        if not math.isfinite(peak):
            peak = 0.0
        want = _nice_ceil(max(peak * 1.1, 10.0))
        # grow at once, shrink only when the data fit well inside a smaller range
        if want > self._ylim or want < 0.4 * self._ylim:
            self._set_ylim(want)

        self._t_text.set_text(f"{self._t:.2f}")
        if self._speed_kmh is not None:
            if not self._v_labels[0].get_visible():
                for a in self._v_labels:
                    a.set_visible(True)
                self._background = None
            self._v_text.set_text(f"{self._speed_kmh:.0f}")

    def frame(self) -> np.ndarray:
        """The current picture.

        Returns
        -------
        numpy.ndarray
            uint8 array of shape (height, width, 3), RGB.
        """
        if self._closed:
            raise RuntimeError("CapsuleRenderer: frame() after close()")
        self._update_artists()
        canvas = self._canvas
        if self._background is None:
            canvas.draw()  # animated artists are left out: this is the static background
            self._background = canvas.copy_from_bbox(self._fig.bbox)
        else:
            canvas.restore_region(self._background)
        for a in self._anim:
            self._fig.draw_artist(a)
        buf: np.ndarray = np.asarray(canvas.buffer_rgba())
        out: np.ndarray = np.empty(buf.shape[:2] + (3,), dtype=np.uint8)
        for c in range(3):  # channel by channel: cheaper than one strided copy
            out[:, :, c] = buf[:, :, c]
        if out.shape[:2] != (self.height, self.width):  # pragma: no cover - size rounding
            fixed = np.full((self.height, self.width, 3), 255, dtype=np.uint8)
            h = min(self.height, out.shape[0])
            w = min(self.width, out.shape[1])
            fixed[:h, :w] = out[:h, :w]
            out = fixed
        return out

    def show(self) -> np.ndarray:
        """Draw a frame and show it in this renderer's window, paced to ``fps``.

        Without a display this warns once and only returns the frame.

        Returns
        -------
        numpy.ndarray
            The frame, as :meth:`frame` returns it.
        """
        img = self.frame()
        if self._window is None:
            self._window = FrameWindow(title="capsule-gym")
        wait = self._last_show + 1.0 / self.fps - time.perf_counter()
        self._window.show(img, pause_s=max(wait, 1e-3))
        self._last_show = time.perf_counter()
        return img

    def close(self) -> None:
        """Release the figure and close this renderer's window; safe to call repeatedly."""
        if self._closed:
            return
        self._closed = True
        if self._window is not None:
            self._window.close()
            self._window = None
        self._background = None
        self._anim = []
        self._fig.clear()


# ---- human mode -----------------------------------------------------------------------------

_warned_headless = False


def _warn_headless(reason: str) -> None:
    global _warned_headless
    if not _warned_headless:
        _warned_headless = True
        warnings.warn(f"capsule-gym render_mode='human': {reason}; frames are not shown "
                      "(use render_mode='rgb_array')", RuntimeWarning, stacklevel=3)


def display_available() -> bool:
    """Whether a window can plausibly be opened: on Linux and other X/Wayland systems a
    ``DISPLAY`` or ``WAYLAND_DISPLAY`` must be set; macOS and Windows always have one."""
    if sys.platform in ("darwin", "win32", "cygwin"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class FrameWindow:
    """A pyplot window that shows RGB frames; without a display it warns once and does nothing.

    Parameters
    ----------
    title
        Window title.
    """

    def __init__(self, title: str = "capsule-gym") -> None:
        self.title = title
        self._fig: Any = None
        self._img: Any = None
        self._disabled = False

    def show(self, frame: np.ndarray, pause_s: float = 1e-3) -> bool:
        """Show ``frame`` (H x W x 3 uint8) and run the GUI event loop for ``pause_s``.

        Returns
        -------
        bool
            True if the frame went to a window, False when no display is available.
        """
        if self._disabled:
            return False
        if not display_available():
            self._disabled = True
            _warn_headless("no display (DISPLAY / WAYLAND_DISPLAY unset)")
            return False
        import matplotlib.pyplot as plt  # lazily: rgb_array never touches pyplot

        if str(plt.get_backend()).lower() in _NON_INTERACTIVE:
            self._disabled = True
            _warn_headless(f"matplotlib backend {plt.get_backend()!r} is not interactive")
            return False
        if self._fig is None or not plt.fignum_exists(self._fig.number):
            h, w = frame.shape[:2]
            dpi = 100.0
            self._fig = plt.figure(self.title, figsize=(w / dpi, h / dpi), dpi=dpi)
            ax = self._fig.add_axes((0.0, 0.0, 1.0, 1.0))
            ax.set_axis_off()
            self._img = ax.imshow(frame, interpolation="nearest")
            plt.show(block=False)
        else:
            self._img.set_data(frame)
        self._fig.canvas.draw_idle()
        plt.pause(max(pause_s, 1e-4))
        return True

    def close(self) -> None:
        """Close the window if it is open; safe to call repeatedly."""
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
            self._img = None


_default_window: FrameWindow | None = None


def show_frame(frame: np.ndarray) -> bool:
    """Show ``frame`` in the module's shared window (``render_mode="human"``).

    Without a display, or with a non-interactive matplotlib backend, it warns once
    (``RuntimeWarning``) and does nothing.

    Returns
    -------
    bool
        True if the frame was shown.
    """
    global _default_window
    if _default_window is None:
        _default_window = FrameWindow()
    return _default_window.show(frame)


def close_window() -> None:
    """Close the shared window of :func:`show_frame`, if open."""
    global _default_window
    if _default_window is not None:
        _default_window.close()
        _default_window = None
