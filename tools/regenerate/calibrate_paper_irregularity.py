"""Calibrate the ``paper`` irregularity preset on the paper's words only.

The paper shows its guideway irregularity only as a picture (Fig. 16) and states two
envelopes of the passive response, both UPPER bounds (Section 6):

* C2: bogie vertical displacement within +-10 mm at 300 km/h, every design;
* C6: carbody vertical and lateral acceleration within +-20 mm/s^2 at 300, 600 and
  900 km/h, every design.

Candidates are standard spectra over their standard wavelength band, with no ad hoc cut:
the US FRA classes 1-6 over 1.524-304.8 m, and the German high-speed spectra (low and
high interference) over their usual 0.5-80 m band and over the FRA band. Each keeps its
published vertical-to-lateral ratio (A_v / A_a): one amplitude factor scales both
directions, so the FRA classes differ only in that ratio and the overall level is fitted.

For each candidate the amplitude is as large as the bounds allow: peaks scale linearly
with it (the magnets are close to linear at these amplitudes), so one run at unit scale
gives the factor that puts the binding envelope (the largest peak / bound over C2 and
C6) at TARGET of its bound; one re-fit absorbs the small nonlinearity. Then every
candidate is judged by the claim checks it passes (capsule_gym.studies.claims), averaged
over seeds 0-4 so that the choice is not one seed's luck; the amplitude is fitted on
seed 0, the seed the reproduction ships. The winner (most checks passed on average; ties
to more predictions) is written as the last entry of configs/irregularity.yaml, with the
numbers in its ``source``.

Usage: python tools/regenerate/calibrate_paper_irregularity.py [--seeds 0 1 2 3 4] [--dry-run]
       [--config '{"simulation": {"roll_gravity": true}}']
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path
from typing import Any

import yaml

from capsule_gym.config import config_dir
from capsule_gym.io import write_atomic
from capsule_gym.physics.guideway import band_variance, resolve_irregularity
from capsule_gym.studies.readings import (
    BOGIE_VERTICAL_BOUND_MM,
    CARBODY_ACC_BOUND_MM_S2,
    DESIGNS,
    SPEEDS_KMH,
)
from capsule_gym.studies.reproduce import judge
from capsule_gym.studies.simulate import RunSpec, simulate_many
from capsule_gym.studies.verdicts import tally

#: Fraction of its bound the binding envelope is fitted to on seed 0 (0.9-1.0 asked: as
#: large as the bounds allow, with a little room for the fit's coupling).
TARGET = 0.95
DURATION_S = 30.0
START_RMS_M = 1e-3
CANDIDATES: list[dict[str, Any]] = [
    {"spectrum": "fra", "fra_class": c, "wavelength_min_m": 1.524, "wavelength_max_m": 304.8}
    for c in range(1, 7)
] + [
    {"spectrum": "german", "german_level": lvl, "wavelength_min_m": lo, "wavelength_max_m": hi}
    for lo, hi in ((0.5, 80.0), (1.524, 304.8)) for lvl in ("low", "high")
]


def label(shape: dict[str, Any]) -> str:
    name = (f"FRA {shape['fra_class']}" if shape["spectrum"] == "fra"
            else f"German {shape['german_level']}")
    return f"{name} {shape['wavelength_min_m']:g}-{shape['wavelength_max_m']:g} m"


def envelope_peaks(spec: dict[str, Any], seed: int, config: dict[str, Any] | None
                   ) -> dict[str, Any]:
    """Largest passive peaks over designs: bogie vertical at 300 km/h (mm) and carbody
    acceleration per speed (mm/s^2)."""
    runs = [RunSpec(d, v, DURATION_S, seed, spec, config) for d in DESIGNS for v in SPEEDS_KMH]
    peaks: dict[str, Any] = {"bogie_vertical_300": 0.0, "acc_vertical": {}, "acc_lateral": {}}
    for r, out in zip(runs, simulate_many(runs), strict=True):
        pk = out.summary["peak"]
        v = int(r.speed_kmh)
        if v == SPEEDS_KMH[0]:
            peaks["bogie_vertical_300"] = max(peaks["bogie_vertical_300"],
                                              pk["bogie_front_vertical_mm"],
                                              pk["bogie_rear_vertical_mm"])
        for key, ch in (("acc_vertical", "carbody_vertical_acc_mm_s2"),
                        ("acc_lateral", "carbody_lateral_acc_mm_s2")):
            peaks[key][v] = max(peaks[key].get(v, 0.0), pk[ch])
    return peaks


def usage(pk: dict[str, Any]) -> tuple[float, float]:
    """Largest peak / bound, vertical (C2 and C6 vertical) and lateral (C6 lateral)."""
    vert = max([pk["bogie_vertical_300"] / BOGIE_VERTICAL_BOUND_MM]
               + [pk["acc_vertical"][v] / CARBODY_ACC_BOUND_MM_S2 for v in SPEEDS_KMH])
    lat = max(pk["acc_lateral"][v] / CARBODY_ACC_BOUND_MM_S2 for v in SPEEDS_KMH)
    return vert, lat


def binding(pk: dict[str, Any]) -> str:
    items = {"C2 bogie z 300": pk["bogie_vertical_300"] / BOGIE_VERTICAL_BOUND_MM}
    for v in SPEEDS_KMH:
        items[f"C6 acc z {v}"] = pk["acc_vertical"][v] / CARBODY_ACC_BOUND_MM_S2
        items[f"C6 acc y {v}"] = pk["acc_lateral"][v] / CARBODY_ACC_BOUND_MM_S2
    return max(items, key=lambda k: items[k])


def fit(shape: dict[str, Any], seed: int, config: dict[str, Any] | None
        ) -> tuple[dict[str, Any], dict[str, Any]]:
    # start at a profile RMS of START_RMS_M in the rougher direction: the rough FRA classes
    # at unit scale would lift the magnets past their force maximum
    unit = resolve_irregularity({**shape, "vertical_scale": 1.0, "lateral_scale": 1.0})
    rms = math.sqrt(max(band_variance(unit, "vertical"), band_variance(unit, "lateral")))
    s0 = START_RMS_M / rms
    spec = {**shape, "vertical_scale": s0, "lateral_scale": s0}
    for _ in range(2):  # run at the start scale, then one re-fit
        pk = envelope_peaks(spec, seed, config)
        k = TARGET / max(usage(pk))
        spec["vertical_scale"] = spec["lateral_scale"] = round(spec["vertical_scale"] * k, 6)
    return spec, envelope_peaks(spec, seed, config)


def score(spec: dict[str, Any], seeds: list[int], config: dict[str, Any] | None
          ) -> dict[str, Any]:
    per_seed = []
    for seed in seeds:
        counts = tally(judge(DURATION_S, seed, spec, config))
        per_seed.append({"seed": seed, **{k: list(v) for k, v in counts.items()}})
    mean = {k: statistics.fmean(r[k][0] for r in per_seed)
            for k in ("all", "unique", "prediction", "claims")}
    return {"per_seed": per_seed, "mean": mean}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4],
                    help="guideway seeds the claim checks are averaged over; the first "
                         "one fits the amplitude")
    ap.add_argument("--config", type=json.loads, default=None,
                    help="model config overrides as JSON (e.g. roll gravity on)")
    ap.add_argument("--dry-run", action="store_true", help="do not rewrite the YAML")
    args = ap.parse_args(argv)
    seed0 = args.seeds[0]

    rows = []
    for shape in CANDIDATES:
        spec, pk = fit(shape, seed0, args.config)
        uv, ul = usage(pk)
        sc = score(spec, args.seeds, args.config)
        rows.append({"label": label(shape), "spec": spec, "peaks": pk, "usage": (uv, ul),
                     "binding": binding(pk), **sc})
        s0 = sc["per_seed"][0]
        print(f"{label(shape):28} s_v {spec['vertical_scale']:.4f} s_l "
              f"{spec['lateral_scale']:.4f}  seed-{seed0} peaks/bound v {uv:.2f} "
              f"({binding(pk)}) l {ul:.2f}  seed {seed0}: checks {s0['all'][0]}/"
              f"{s0['all'][1]}, predictions {s0['prediction'][0]}/{s0['prediction'][1]}, "
              f"claims {s0['claims'][0]}  mean over seeds {args.seeds}: checks "
              f"{sc['mean']['all']:.1f}, predictions {sc['mean']['prediction']:.1f}, "
              f"claims {sc['mean']['claims']:.1f}", file=sys.stderr, flush=True)

    print("\n| candidate | scale | | seed-0 peak/bound vert (binding) | lat | "
          + " | ".join(f"checks seed {s}" for s in args.seeds)
          + " | mean checks | mean predictions | mean claims |")
    print("|---" * (8 + len(args.seeds)) + "|")
    for r in rows:
        print(f"| {r['label']} | {r['spec']['vertical_scale']:.4f} | "
              f"{r['spec']['lateral_scale']:.4f} | {r['usage'][0]:.3f} ({r['binding']}) | "
              f"{r['usage'][1]:.3f} | "
              + " | ".join(f"{p['all'][0]}/{p['all'][1]}" for p in r["per_seed"])
              + f" | {r['mean']['all']:.1f} | {r['mean']['prediction']:.1f} | "
              f"{r['mean']['claims']:.1f} |")

    best = max(rows, key=lambda r: (r["mean"]["all"], r["mean"]["prediction"]))
    pk, s0 = best["peaks"], best["per_seed"][0]
    spec = dict(best["spec"])
    spec["source"] = (
        f"{best['label']} (standard band, published A_v / A_a), calibrated by "
        "tools/regenerate/calibrate_paper_irregularity.py: amplitude as large as the paper's upper "
        f"bounds allow (binding envelope {binding(pk)} at {TARGET:g} of its bound, seed {seed0}, "
        f"{DURATION_S:g} s); passive peaks bogie vertical 300 km/h "
        f"{pk['bogie_vertical_300']:.2f} mm (C2 <= 10), carbody acc "
        + ", ".join(f"{v}: {pk['acc_vertical'][v]:.1f}/{pk['acc_lateral'][v]:.1f}"
                    for v in SPEEDS_KMH)
        + " mm/s^2 vert/lat (C6 <= 20); chosen over "
        + ", ".join(r["label"] for r in rows if r is not best)
        + f" by claim checks passed, mean over seeds {args.seeds}: "
        f"{best['mean']['all']:.1f} (seed {seed0}: {s0['all'][0]}/{s0['all'][1]}, "
        f"{s0['claims'][0]} claims hold)"
    )
    print(json.dumps({"chosen": spec, "candidates": rows}, indent=2, default=str))
    if args.config:
        print("config overrides given: not writing the preset", file=sys.stderr)
    elif not args.dry_run:
        path = config_dir() / "irregularity.yaml"
        text = path.read_text()
        head = text[: text.index("\npaper:")]
        entry = yaml.safe_dump({"paper": spec}, sort_keys=False, width=1000)
        write_atomic(Path(path), head + "\n" + entry)
        print(f"wrote paper preset to {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
