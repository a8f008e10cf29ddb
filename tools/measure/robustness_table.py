"""Issue 22's robustness table: controllers designed on the nominal vehicle, run on vehicles
that differ from it by one fixed amount each (the env's ``variation`` with fixed values).

``python tools/measure/robustness_table.py [--design A] [--speed 600] [--seeds 3]
[--controllers passive,skyhook,lqr,policy] [--out results/robustness_A.json]``

``--ablation``: instead, the `realistic` variation's parts one at a time on the validation
draws (``configs/seeds.yaml`` role ``validate``; the ``robust`` benchmark's draws until
issue 30): which part of the variation ends which controller's episodes.

Every controller is made from the nominal settings (:func:`capsule_gym.studies.benchmark`'s
controller factory) and never told the vehicle; the first validation guideway seeds,
`paper` guideway, 30 s, coil ripple on. Prints a markdown table of the mean RMS carbody
acceleration (vertical / lateral, mm/s^2) over the episodes that ran to the end, and the
episodes ended (counted apart, as in the benchmark's `robust` scenario), and writes
every episode's metrics as JSON to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from capsule_gym.control.evaluate import run_episodes
from capsule_gym.control.factory import controller_with_env
from capsule_gym.control.policy_format import shipped_policy_dir
from capsule_gym.envs.variation import variation_presets, variation_seeds
from capsule_gym.io import write_atomic
from capsule_gym.studies.benchmark_spec import HELD_OUT_SEED0

#: (label, variation spec): one parameter off its nominal value per row
VEHICLES: tuple[tuple[str, dict[str, Any] | str], ...] = (
    ("nominal", "none"),
    ("secondary stiffness -10 %", {"secondary_vertical_stiffness": -0.10,
                                   "secondary_lateral_stiffness": -0.10}),
    ("secondary stiffness -20 %", {"secondary_vertical_stiffness": -0.20,
                                   "secondary_lateral_stiffness": -0.20}),
    ("secondary damping -30 %", {"secondary_vertical_damping": -0.30,
                                 "secondary_lateral_damping": -0.30}),
    ("actuator bandwidth 4 Hz (10 Hz nominal)", {"actuator_bandwidth_hz": 4.0}),
    ("actuator delay 10 ms", {"actuator_delay_s": 0.010}),
    ("carbody mass +30 %", {"payload": 0.30}),
)


def ablation_vehicles() -> tuple[tuple[str, dict[str, Any] | str], ...]:
    """`realistic` whole, without its sensor biases, and in parts."""
    real = dict(variation_presets()["realistic"])

    def only(*keys: str) -> dict[str, Any]:
        return {k: real[k] for k in keys}

    biases = ("accelerometer_bias_m_s2", "gap_bias_m", "stroke_bias_m")
    return (
        ("realistic", real),
        ("realistic without sensor biases", {k: v for k, v in real.items() if k not in biases}),
        ("model parameters only (`model`)", "model"),
        ("secondary stiffness only", only("secondary_vertical_stiffness",
                                          "secondary_lateral_stiffness")),
        ("payload only", only("payload")),
        ("actuator bandwidth only", only("actuator_bandwidth_hz")),
        ("actuator delay only", only("actuator_delay_s")),
        ("accelerometer bias only", only("accelerometer_bias_m_s2")),
        ("sensor noise only", only("accelerometer_noise", "gap_noise", "stroke_noise")),
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default="A")
    ap.add_argument("--speed", type=float, default=600.0)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--irregularity", default="paper")
    ap.add_argument("--controllers", default="passive,skyhook,lqr,policy")
    ap.add_argument("--out", default=None, help="JSON of every episode's metrics")
    ap.add_argument("--ablation", action="store_true",
                    help="the parts of `realistic` on the robust benchmark's draws")
    args = ap.parse_args(argv)
    seeds = [HELD_OUT_SEED0 + k for k in range(args.seeds)]
    vehicles = VEHICLES
    if args.ablation:
        seeds, vehicles = variation_seeds("validation"), ablation_vehicles()
    names = args.controllers.split(",")
    rows: list[dict[str, Any]] = []
    cells: dict[tuple[str, str], str] = {}
    for label, variation in vehicles:
        for c in names:
            base = {"design": args.design, "speed_kmh": args.speed,
                    "irregularity": args.irregularity}
            # the controller is made on the nominal settings, the env varies the vehicle
            ctl, kw = controller_with_env(c, base, shipped_policy_dir())
            ms = run_episodes(ctl.act, seeds, {**kw, "variation": variation}, reset=ctl.reset)
            ended = sum(m.terminated for m in ms)
            ran = [m for m in ms if not m.terminated]
            if ran:  # the mean over the episodes that ran to the end (as the benchmark's)
                v = 1e3 * np.mean([m.rms_acc_vertical for m in ran])
                lat = 1e3 * np.mean([m.rms_acc_lateral for m in ran])
                cell = f"{v:.2f} / {lat:.2f}"
                if ended:
                    cell += f", {ended} of {len(ms)} episodes ended"
            else:
                cell = f"all {len(ms)} episodes ended"
            cells[(label, c)] = cell
            rows += [{"vehicle": label, "variation": variation, "controller": c,
                      **m.as_dict()} for m in ms]
            print(f"{label:42s} {c:12s} {cell}", file=sys.stderr, flush=True)
    print(f"| vehicle | {' | '.join(names)} |")
    print("|---|" + "---|" * len(names))
    for label, _ in vehicles:
        print(f"| {label} | " + " | ".join(cells[(label, c)] for c in names) + " |")
    if args.out:
        write_atomic(Path(args.out), json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
