"""Controllers designed on the nominal vehicle: closed-loop stability on vehicles that differ.

The eigenvalues of the linear closed loops (discrete, at the control rate) of the
nominal-designed LQR-family controllers (:func:`capsule_gym.control.lqg.closed_loop_lqr`,
:func:`~capsule_gym.control.lqg.closed_loop_lqg`) on the linear model of each vehicle of
:data:`VEHICLES` (the issue-22 cases) and, with ``--variation``, of each corner of a variation
preset (:mod:`capsule_gym.envs.variation`, its model parameters' extremes); per vehicle the
largest |eigenvalue| and its growth rate ln|lambda| * f_control (1/s: > 0 is a mode that
grows, a drift to a stroke limit). The nonlinear counterpart, issue 22's robustness table,
is ``tools/measure/robustness_table.py``.

``python -m capsule_gym.studies.robustness stability [--variation model]
[--out results/robustness]`` writes ``stability.md`` and ``stability.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..control.controllers import DesignGains, load_gains
from ..control.lqg import LQGDesign, closed_loop_lqg, closed_loop_lqr, lqg_design
from ..envs.settings import EnvSettings, make_settings
from ..envs.variation import apply_to_model, resolve_variation
from ..io import write_atomic
from .benchmark_spec import controller_label

#: the vehicle parameters a "stiffness", "damping" or "mass" case scales together
STIFFNESS = ("secondary_vertical_stiffness_N_m", "secondary_lateral_stiffness_N_m")
DAMPING = ("secondary_vertical_damping_N_s_m", "secondary_lateral_damping_N_s_m")
MASS = ("carbody_mass_kg", "carbody_roll_inertia_kg_m2", "carbody_pitch_inertia_kg_m2",
        "carbody_yaw_inertia_kg_m2")


@dataclass(frozen=True)
class Vehicle:
    """A vehicle that differs from the model: relative changes of the secondary stiffness,
    damping and carbody mass (with its inertias), and the actuator bandwidth (Hz, None:
    nominal)."""

    name: str
    stiffness: float = 0.0
    damping: float = 0.0
    mass: float = 0.0
    bandwidth_hz: float | None = None

    def config(self, design: str) -> dict[str, Any]:
        """The env ``config`` override of this vehicle for ``design``."""
        veh = make_settings(design=design).model.vehicle
        over: dict[str, float] = {}
        for names, rel in ((STIFFNESS, self.stiffness), (DAMPING, self.damping),
                           (MASS, self.mass)):
            if rel:
                over.update({n: float(getattr(veh, n)) * (1.0 + rel) for n in names})
        out: dict[str, Any] = {"vehicle": over} if over else {}
        if self.bandwidth_hz is not None:
            out["env"] = {"actuator": {"bandwidth_hz": self.bandwidth_hz}}
        return out


#: the cases of issue 22's robustness table, and the stability check's -5 %
VEHICLES: tuple[Vehicle, ...] = (
    Vehicle("nominal"),
    Vehicle("secondary stiffness -5 %", stiffness=-0.05),
    Vehicle("secondary stiffness -10 %", stiffness=-0.10),
    Vehicle("secondary stiffness -20 %", stiffness=-0.20),
    Vehicle("secondary damping -30 %", damping=-0.30),
    Vehicle("actuator bandwidth 4 Hz", bandwidth_hz=4.0),
    Vehicle("carbody mass +30 %", mass=0.30),
)
#: the output-feedback controllers (:mod:`capsule_gym.control.lqg`)
LQG_CONTROLLERS = ("lqg", "preview_lqg", "robust_lqg", "robust_preview_lqg")
#: controllers with a linear design whose closed loop the stability report computes
LINEAR = ("lqr", "robust_lqr", "lqg", "robust_lqg", "preview_lqg", "robust_preview_lqg")
def variation_corners(preset: str, design: str, speed_kmh: float = 600.0
                      ) -> list[tuple[str, EnvSettings]]:
    """(label, settings) of each corner of the variation ``preset``
    (:meth:`capsule_gym.envs.variation.VariationSpec.corners`: the extremes of its model
    parameters, the actuator nominal), its model by :func:`~capsule_gym.envs.variation.
    apply_to_model`."""
    nominal = make_settings(design=design, speed_kmh=speed_kmh)
    spec = resolve_variation(preset)
    return [(f"{preset} corner {k}",
             dataclasses.replace(nominal, model=apply_to_model(nominal.model, draw)))
            for k, draw in enumerate(spec.corners(nominal.model))]


def spectral_growth(a_cl: np.ndarray, control_hz: float) -> tuple[float, float, float]:
    """(max |eigenvalue|, its growth rate ln|lambda| f_control (1/s), its frequency (Hz))."""
    lam = np.linalg.eigvals(a_cl)
    i = int(np.argmax(np.abs(lam)))
    r = float(abs(lam[i]))
    return r, math.log(r) * control_hz, abs(float(np.angle(lam[i]))) * control_hz / (2 * math.pi)


def closed_loop(controller: str, nominal: EnvSettings, gains: DesignGains, plant: EnvSettings,
                speed_kmh: float, design: LQGDesign | None = None) -> np.ndarray:
    """Closed-loop matrix of ``controller`` (one of :data:`LINEAR`) designed on
    ``nominal`` and run on ``plant`` (``design``: the LQG's nominal design, if made)."""
    w = getattr(gains, controller)
    if w is None:
        raise ConfigError(f"controller {controller}: no weights in controllers.yaml")
    if controller in LQG_CONTROLLERS:
        return closed_loop_lqg(nominal, w, plant, speed_kmh, preview="preview" in controller,
                               design=design)
    return closed_loop_lqr(nominal, w, plant, speed_kmh)


def nominal_design(controller: str, nominal: EnvSettings, gains: DesignGains,
                   speed_kmh: float) -> LQGDesign | None:
    """The LQG's nominal design (None for a full-state LQR), made once per controller."""
    if controller not in LQG_CONTROLLERS:
        return None
    return lqg_design(nominal, getattr(gains, controller), speed_kmh, "preview" in controller)


def stability(design: str = "A", speed_kmh: float = 600.0,
              controllers: Sequence[str] = LINEAR, preset: str | None = None,
              progress: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
    """One row per (vehicle, controller): max |eigenvalue|, growth rate (1/s), frequency."""
    nominal = make_settings(design=design, speed_kmh=speed_kmh)
    gains = load_gains(design)
    vehicles = [(v.name, make_settings(design=design, speed_kmh=speed_kmh,
                                       config=v.config(design))) for v in VEHICLES]
    if preset is not None:
        vehicles += variation_corners(preset, design, speed_kmh)
    rows = []
    for c in controllers:
        if getattr(gains, c) is None:
            continue
        made = nominal_design(c, nominal, gains, speed_kmh)
        for name, plant in vehicles:
            r, g, f = spectral_growth(closed_loop(c, nominal, gains, plant, speed_kmh, made),
                                      nominal.control_hz)
            rows.append({"controller": c, "vehicle": name, "max_abs_eig": r,
                         "growth_1_s": g, "frequency_hz": f, "stable": r < 1.0})
            if progress:
                progress(f"{c} on {name}: |eig| {r:.6f}, growth {g:+.3f} 1/s")
    return rows


def stability_markdown(rows: Sequence[Mapping[str, Any]], design: str, speed_kmh: float,
                       preset: str | None = None) -> str:
    """The stability report (markdown) of :func:`stability`'s rows."""
    ctls = list(dict.fromkeys(r["controller"] for r in rows))
    vehicles = list(dict.fromkeys(r["vehicle"] for r in rows))
    by = {(r["controller"], r["vehicle"]): r for r in rows}
    out = ["# Closed-loop stability of the nominal-designed linear controllers\n",
           "Written by `python -m capsule_gym.studies.robustness stability"
           + (f" --variation {preset}" if preset else "") + f"` (design "
           f"{design}, {speed_kmh:g} km/h). Each controller is designed on the nominal "
           "vehicle; its discrete closed loop (control rate, actuator lag, no saturation) "
           "is formed with the linear model of each vehicle. Cell: growth rate "
           "ln|lambda_max| * f_control in 1/s of the least stable mode (> 0: unstable, "
           "a drift to a stroke limit), and max |lambda|.\n",
           "| vehicle | " + " | ".join(controller_label(c) for c in ctls) + " |",
           "|---|" + "---|" * len(ctls)]
    corners = [v for v in vehicles if " corner " in v]
    for v in vehicles:
        if v in corners:
            continue
        cells = []
        for c in ctls:
            r = by.get((c, v))
            cells.append("" if r is None else
                         f"{r['growth_1_s']:+.3f} ({r['max_abs_eig']:.5f})"
                         + ("" if r["stable"] else " **unstable**"))
        out.append(f"| {v} | " + " | ".join(cells) + " |")
    for preset in dict.fromkeys(v.split(" corner ")[0] for v in corners):
        mine = [v for v in corners if v.startswith(preset + " corner ")]
        cells = []
        for c in ctls:
            rs = [by[(c, v)] for v in mine if (c, v) in by]
            worst = max(rs, key=lambda r: r["growth_1_s"])
            bad = sum(not r["stable"] for r in rs)
            cells.append(f"{bad} of {len(rs)} unstable; worst {worst['growth_1_s']:+.3f} "
                         f"({worst['vehicle'].split(' corner ')[1]})")
        out.append(f"| `{preset}` corners (worst: corner number) | " + " | ".join(cells)
                   + " |")
    if corners:
        out.append("\nCorners: every lo/hi combination of the preset's model parameters "
                   "(`VariationSpec.corners`, actuator nominal); each corner's row is in "
                   "`stability.json`.")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m capsule_gym.studies.robustness",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("report", choices=("stability",))
    ap.add_argument("--design", default="A")
    ap.add_argument("--speed-kmh", type=float, default=600.0)
    ap.add_argument("--out", default="results/robustness")
    ap.add_argument("--variation", default=None,
                    help="also the corners of this variation preset")
    ap.add_argument("--controllers", default=None, help="comma-separated subset")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def say(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    ctls = args.controllers.split(",") if args.controllers else LINEAR
    rows = stability(args.design, args.speed_kmh, ctls, args.variation, say)
    write_atomic(out / "stability.json", json.dumps(rows, indent=1) + "\n")
    write_atomic(out / "stability.md", stability_markdown(rows, args.design, args.speed_kmh,
                                                          args.variation))
    say(f"wrote {out / 'stability.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
