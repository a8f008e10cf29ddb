"""Verify ``ripple_integration: smooth`` against the fully resolved RK4 (issue 13).

For every paper run (designs A, B, C at 300, 600 and 900 km/h, 30 s, seed 0, the ``paper``
irregularity preset) both integrators run through
:func:`capsule_gym.studies.simulate.simulate_many` with a ``config`` override:

* RMS and peak (max |x|) of the four bogie displacements and the two carbody
  accelerations of the standard 100 Hz record: the largest relative difference over the
  channels (criterion 0.5 %);
* the bogies' ripple acceleration amplitude (criterion 2 %): a lock-in at the known ripple
  frequency v / tau_l (Eq. 3) of the front and rear bogie vertical accelerations on a
  1 kHz record, A = |2 / N sum_n a(t_n) exp(-i w t_n)|. The ripple is phase-locked to the
  track, so over 30 s the lock-in's bandwidth is 1/30 Hz; the slow motion's share at that
  frequency is removed by subtracting the phasor of a ripple-off run on the same guideway
  (``bg`` in the JSON: the background the subtraction removes). At 1 kHz the ripple aliases
  (926 Hz to 74 Hz), which a lock-in at the true frequency does not mind: it only needs
  w * 1 ms away from multiples of pi;
* the carbody ripple's own mean square, |A_c|^2 / 2, relative to the carbody's mean square:
  the smooth integrator leaves it out of the reward's ``msq`` products;
* the rest tests: the capsule on a flat guideway for 10 s (design A, 600 km/h), ripple off
  (the suite's test: it must stay at rest) and ripple on with both integrators.

Prints a Markdown table and, with ``--json``, the numbers as JSON. Measures; asserts nothing
(tests/physics/test_ripple_integrator.py checks a subset).

Usage: python tools/check/verify_ripple_integrator.py [--json] [--duration S]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np

from capsule_gym.physics import core, layout, pool
from capsule_gym.physics.params import KMH, load_model_config
from capsule_gym.studies.simulate import RunSpec, SimResult, simulate_many

DESIGNS = ("A", "B", "C")
SPEEDS = (300.0, 600.0, 900.0)
DISP = ("bogie_front_vertical_mm", "bogie_front_lateral_mm", "bogie_rear_vertical_mm",
        "bogie_rear_lateral_mm")
ACC = ("carbody_vertical_acc_mm_s2", "carbody_lateral_acc_mm_s2")
TOL_SUMMARY = 5e-3
TOL_RIPPLE = 2e-2
LOCKIN_HZ = 1000.0


def spec(design: str, speed: float, duration: float, mode: str | None, output_hz: float
         = 100.0, irregularity: str = "paper") -> RunSpec:
    """A run with ``ripple_integration = mode`` (None: the ripple off)."""
    sim: dict[str, Any] = {"output_hz": output_hz}
    if mode is not None:
        sim["ripple_integration"] = mode
    return RunSpec(design=design, speed_kmh=speed, duration_s=duration, seed=0,
                   irregularity=irregularity, config={"simulation": sim},
                   coil_ripple=mode is not None)


def ripple_omega(design: str, speed: float) -> float:
    """Ripple angular frequency 2 pi v / tau_l (Eq. 3)."""
    return 2.0 * math.pi * speed * KMH / load_model_config(design).design.pole_pitch_m


def lockin(x: np.ndarray, t: np.ndarray, w: float) -> complex:
    """Complex amplitude of the component exp(i w t) of the samples ``x`` at ``t``."""
    return complex(2.0 * np.mean(x * np.exp(-1j * w * t)))


def rel(a: float, b: float) -> float:
    return abs(a / b - 1.0)


def compare_summary(res: SimResult, smo: SimResult) -> dict[str, float]:
    """Largest relative difference of RMS and peak over the displacement and the
    acceleration channels."""
    out = {}
    for group, keys in (("disp", DISP), ("acc", ACC)):
        for stat in ("rms", "peak"):
            out[f"{stat}_{group}"] = max(rel(smo.summary[stat][k], res.summary[stat][k])
                                         for k in keys)
    return out


def ripple_amplitudes(design: str, speed: float, res: SimResult, smo: SimResult,
                      off: SimResult) -> dict[str, float]:
    """Bogie ripple acceleration amplitudes (m/s^2) of both integrators and their
    relative difference; the carbody ripple's mean square share."""
    w = ripple_omega(design, speed)
    out: dict[str, float] = {"ripple_hz": w / (2.0 * math.pi)}
    err = 0.0
    for name, dof in (("front", core.ZF), ("rear", layout.ZR)):
        z_off = lockin(off.acc[:, dof], off.t, w)
        a_res = abs(lockin(res.acc[:, dof], res.t, w) - z_off)
        a_smo = abs(lockin(smo.acc[:, dof], smo.t, w) - z_off)
        out[f"amp_{name}_resolved"] = a_res
        out[f"amp_{name}_smooth"] = a_smo
        out[f"bg_{name}"] = abs(z_off)
        err = max(err, rel(a_smo, a_res))
    out["amp_rel_err"] = err
    zc = lockin(res.acc[:, core.ZC], res.t, w) - lockin(off.acc[:, core.ZC], off.t, w)
    out["carbody_ripple_ms_share"] = 0.5 * abs(zc) ** 2 / float(np.mean(res.acc[:, core.ZC]
                                                                          ** 2))
    return out


def rest_tests(duration: float = 10.0) -> dict[str, float]:
    """max |q| (m) of the bogie and carbody DOF on a flat guideway, design A, 600 km/h."""
    runs = [spec("A", 600.0, duration, None, irregularity="none"),
            spec("A", 600.0, duration, "resolved", irregularity="none"),
            spec("A", 600.0, duration, "smooth", irregularity="none")]
    off, res, smo = simulate_many(runs)
    return {"ripple_off_max_q_m": float(np.abs(off.q).max()),
            "ripple_off_max_acc_m_s2": float(np.abs(off.acc).max()),
            "resolved_max_q_m": float(np.abs(res.q).max()),
            "smooth_max_q_m": float(np.abs(smo.q).max()),
            "resolved_max_carbody_q_m": float(np.abs(res.q[:, [core.ZC, core.YC]]).max()),
            "smooth_max_carbody_q_m": float(np.abs(smo.q[:, [core.ZC, core.YC]]).max())}


def verify(duration: float = 30.0, designs: tuple[str, ...] = DESIGNS,
           speeds: tuple[float, ...] = SPEEDS) -> list[dict[str, Any]]:
    """One row per (design, speed): summary and ripple comparisons, wall times."""
    rows = []
    for d in designs:
        cases = [(d, v) for v in speeds]
        t0 = time.perf_counter()
        res100 = simulate_many([spec(d, v, duration, "resolved") for _, v in cases])
        t_res = time.perf_counter() - t0
        t0 = time.perf_counter()
        smo100 = simulate_many([spec(d, v, duration, "smooth") for _, v in cases])
        t_smo = time.perf_counter() - t0
        fast = simulate_many([spec(d, v, duration, m, LOCKIN_HZ) for _, v in cases
                              for m in ("resolved", "smooth", None)])
        for k, (_, v) in enumerate(cases):
            row: dict[str, Any] = {"design": d, "speed_kmh": v,
                                   "substeps_resolved": res100[k].summary["substeps"],
                                   "substeps_smooth": smo100[k].summary["substeps"]}
            row.update(compare_summary(res100[k], smo100[k]))
            row.update(ripple_amplitudes(d, v, *fast[3 * k: 3 * k + 3]))
            row["wall_s_resolved_batch"] = t_res
            row["wall_s_smooth_batch"] = t_smo
            row["pass"] = bool(max(row["rms_disp"], row["peak_disp"], row["rms_acc"],
                                   row["peak_acc"]) <= TOL_SUMMARY
                               and row["amp_rel_err"] <= TOL_RIPPLE)
            rows.append(row)
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    head = ("| run | ripple Hz | substeps res / smooth | RMS disp | peak disp | RMS acc | "
            "peak acc | front bogie ripple amp res / smooth (m/s^2) | amp err (front, rear) | "
            "carbody ripple ms share | pass |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(
            f"| {r['design']} {r['speed_kmh']:.0f} | {r['ripple_hz']:.0f} | "
            f"{r['substeps_resolved']} / {r['substeps_smooth']} | {100 * r['rms_disp']:.1e} % | "
            f"{100 * r['peak_disp']:.1e} % | {100 * r['rms_acc']:.1e} % | "
            f"{100 * r['peak_acc']:.1e} % | {r['amp_front_resolved']:.4g} / "
            f"{r['amp_front_smooth']:.4g} | {100 * r['amp_rel_err']:.1e} % | "
            f"{r['carbody_ripple_ms_share']:.1e} | {'yes' if r['pass'] else 'NO'} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="also print the numbers as JSON")
    ap.add_argument("--duration", type=float, default=30.0, help="run length (s), default 30")
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = verify(args.duration)
    rest = rest_tests()
    print(table(rows))
    print()
    print("rest (flat guideway, A 600 km/h, 10 s): " + ", ".join(
        f"{k} {v:.3g}" for k, v in rest.items()))
    print(f"all pass: {all(r['pass'] for r in rows)}; wall {time.perf_counter() - t0:.0f} s; "
          f"threads {pool.threads()}")
    if args.json:
        print(json.dumps({"runs": rows, "rest": rest}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
