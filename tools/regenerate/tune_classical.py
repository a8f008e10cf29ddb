"""Tune the classical controllers' gains and write ``configs/controllers.yaml``.

Procedure (reproducible, no hand-picked constants):

* skyhook (``sensors`` observations, the complementary velocity estimate of order
  ``SKY_ORDER``), against the vehicle variation: the tuning draws of ``realistic``
  (``variation_seeds("tuning")``, role ``tune`` of configs/seeds.yaml) on
  ``paper`` and ``german-low``, 600 km/h, 30 s. A candidate may end no episode that the
  passive vehicle runs to the end (on ``german-low`` some draws end passive too: their magnet
  gaps pass the limit whatever the secondary does); its score is its worst draw's RMS in a
  direction over the passive vehicle's, the mean of the two guideways'. Vertical and
  lateral barely couple: each direction is tuned with the other passive (coefficient and
  cancellation 0), its coefficient on ``SKY_GRID`` per design, the filter corner
  (``SKY_CORNERS_HZ``) and the share of the passive damper cancelled (``SKY_CANCEL``) one
  for all designs (the lowest summed score); the chosen pair is then run together and must
  still end no episode the passive vehicle survives (else the next candidates);
* LQR (``full`` observations, nominal vehicle, seeds 1000-1002, ``paper``, coil ripple off):
  quadratic Riccati weights (force 0.01, stroke 0.1, relative to (acceleration /
  0.01 m/s^2)^2); a sweep of the force weight x0.1, x1, x10 keeps the one with the lowest
  comfort cost (mean of vertical^2 + lateral^2 RMS);
* preview LQR (``full_preview`` observations): the same sweep for its own weights.

Usage: python tools/regenerate/tune_classical.py [--designs A,B,C] [--only skyhook|lqr]
[--dry-run]
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

# tools/regenerate/tuning_draws.py: this script's folder is first on sys.path
from tuning_draws import Runs, draw_runs, draw_summary, extra_ended, worst_ratio

from capsule_gym.config import config_dir, load_yaml
from capsule_gym.control.controllers import LQRController, LQRWeights, PreviewLQRController
from capsule_gym.control.evaluate import EpisodeMetrics, run_episodes
from capsule_gym.control.skyhook import SkyhookController, SkyhookGains
from capsule_gym.envs.settings import env_default, make_settings
from capsule_gym.io import write_atomic

SEEDS = (1000, 1001, 1002)
SPEED = 600.0
LQR_FORCE = (0.001, 0.01, 0.1)
SKY_GUIDEWAYS = ("paper", "german-low")
SKY_VARIATION = "realistic"
SKY_GRID = (3.2e4, 6.4e4, 1.28e5, 2.56e5, 5.12e5)
SKY_CORNERS_HZ = (0.05, 0.1)
SKY_CANCEL = (0.0, 1.0)
SKY_ORDER = 3


def _kw(design: str, observation: str) -> dict:
    return {"design": design, "speed_kmh": SPEED, "duration_s": env_default("duration_s"),
            "coil_ripple": False,
            "observation": observation, "irregularity": "paper"}


def tune(design: str) -> dict:
    """The LQR and preview LQR entries of ``design``."""
    best = _sweep(design, "full", LQRController)
    best_p = _sweep(design, "full_preview", PreviewLQRController)
    return {"lqr": _weights(best), "preview_lqr": _weights(best_p)}


def _sky_runs(design: str, gains: SkyhookGains | None) -> Runs:
    """The tuning episodes of a skyhook (``None``: the passive vehicle) on each guideway."""
    return draw_runs(design, SKY_GUIDEWAYS, SKY_VARIATION, SPEED,
                     None if gains is None else (lambda st: SkyhookController(st, gains)))


def _sky_score(runs: Runs, ref: Runs, direction: str) -> float:
    """Worst draw's RMS over the passive vehicle's, the mean of the guideways'
    (:func:`tuning_draws.worst_ratio`); inf if an episode ended that the passive vehicle
    runs to the end."""
    if extra_ended(runs, ref):
        return float("inf")
    return worst_ratio(runs, ref, lambda m: getattr(m, f"rms_acc_{direction}"))


def _sky_gains(cv: float, cl: float, corner: float, cancel_v: float, cancel_l: float
               ) -> SkyhookGains:
    return SkyhookGains(cv, cl, highpass_hz=corner, cancel_passive=True,
                        cancel_vertical=cancel_v, cancel_lateral=cancel_l,
                        velocity_estimate="complementary", complementary_order=SKY_ORDER)


def tune_skyhook(designs: list[str]) -> dict[str, dict[str, Any]]:
    """The skyhook entries of ``designs`` (module docstring)."""
    ref = {d: _sky_runs(d, None) for d in designs}
    for d in designs:
        print(f"{d} passive: {draw_summary(ref[d])}", file=sys.stderr, flush=True)
    # score[(direction, corner, cancel)][design] = [(score, c), ...]
    score: dict[tuple[str, float, float], dict[str, list[tuple[float, float]]]] = {}
    for d, corner, cancel, c in itertools.product(designs, SKY_CORNERS_HZ, SKY_CANCEL,
                                                  SKY_GRID):
        for direction in ("vertical", "lateral"):
            g = (_sky_gains(c, 0.0, corner, cancel, 0.0) if direction == "vertical"
                 else _sky_gains(0.0, c, corner, 0.0, cancel))
            runs = _sky_runs(d, g)
            sc = _sky_score(runs, ref[d], direction)
            score.setdefault((direction, corner, cancel), {}).setdefault(d, []).append(
                (sc, c))
            print(f"{d} skyhook {direction} c={c:g} corner {corner:g} Hz cancel {cancel:g}: "
                  f"score {sc:.3f}; {draw_summary(runs)}", file=sys.stderr, flush=True)
    chosen: dict[str, Any] = {}
    for direction in ("vertical", "lateral"):
        def total(key: tuple[str, float, float], direction: str = direction) -> float:
            return sum(min(score[key][d])[0] for d in designs)
        keys = [k for k in score if k[0] == direction]
        chosen[direction] = min(keys, key=total)
    (_, corner_v, cancel_v), (_, corner_l, cancel_l) = chosen["vertical"], chosen["lateral"]
    # one corner for both directions: the vertical one's (it decides the endings) unless
    # the lateral choice's total is lower at the lateral corner for both
    corner = corner_v if corner_v == corner_l else min(
        (corner_v, corner_l), key=lambda f: sum(
            min(score[(dr, f, cc)][d])[0] for d in designs
            for dr, cc in (("vertical", cancel_v), ("lateral", cancel_l))))
    out: dict[str, dict[str, Any]] = {}
    for d in designs:
        cands_v = sorted(score[("vertical", corner, cancel_v)][d])[:3]
        cands_l = sorted(score[("lateral", corner, cancel_l)][d])[:3]
        pick = None
        for (_, cv), (_, cl) in itertools.product(cands_v, cands_l):
            g = _sky_gains(cv, cl, corner, cancel_v, cancel_l)
            runs = _sky_runs(d, g)
            ok = all(_sky_score(runs, ref[d], dr) < float("inf")
                     for dr in ("vertical", "lateral"))
            print(f"{d} skyhook together c = {cv:g} / {cl:g}: {'ok' if ok else 'ends'}; "
                  f"{draw_summary(runs)}", file=sys.stderr, flush=True)
            if ok:
                pick = (g, runs)
                break
        if pick is None:
            raise SystemExit(f"{d}: no skyhook candidate survives the tuning draws")
        g, runs = pick
        paper = [m for m in runs["paper"] if not m.terminated]
        cancel = g.cancel_vertical > 0 or g.cancel_lateral > 0

        def mean_mm(ax: str, paper: list[EpisodeMetrics] = paper) -> float:
            # the record: the mean over the paper draws that ran (NaN if none ran)
            vals = [getattr(m, f"rms_acc_{ax}") for m in paper]
            return round(float(np.mean(vals)) * 1e3, 4) if vals else float("nan")
        entry: dict[str, Any] = {
            "c_vertical_N_s_m": g.c_vertical_N_s_m, "c_lateral_N_s_m": g.c_lateral_N_s_m,
            "highpass_hz": g.highpass_hz, "cancel_passive": cancel}
        if cancel:
            entry.update(cancel_vertical=g.cancel_vertical, cancel_lateral=g.cancel_lateral)
        entry.update(velocity_estimate=g.velocity_estimate,
                     complementary_order=g.complementary_order,
                     tuned_rms_mm_s2=[mean_mm("vertical"), mean_mm("lateral")])
        out[d] = {"skyhook": entry}
    return out


def _sweep(design: str, observation: str, cls: type) -> tuple[float, float, float, float]:
    """Force-weight sweep of an (preview) LQR: (weight, vertical, lateral, comfort cost)."""
    kw = _kw(design, observation)
    st = make_settings(**kw)
    rows = []
    for fw in LQR_FORCE:
        ctl = cls(st, LQRWeights(fw, 0.1))
        ms = run_episodes(ctl.act, SEEDS, kw, reset=ctl.reset)
        v = np.mean([m.rms_acc_vertical for m in ms])
        lat = np.mean([m.rms_acc_lateral for m in ms])
        ok = not any(m.terminated for m in ms)
        rows.append((fw, v, lat, v * v + lat * lat if ok else np.inf))
        print(f"{design} {cls.name} force_weight={fw:g}: vertical {v * 1e3:.3f}, lateral "
              f"{lat * 1e3:.3f}", file=sys.stderr)
    return min(rows, key=lambda r: r[3])


def _weights(best: tuple[float, float, float, float]) -> dict:
    return {"force_weight": float(best[0]), "stroke_weight": 0.1,
            "tuned_rms_mm_s2": [round(float(best[1]) * 1e3, 4), round(float(best[2]) * 1e3, 4)]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--only", choices=("skyhook", "lqr"), default=None)
    ap.add_argument("--dry-run", action="store_true")
    args = ap.parse_args(argv)
    designs = args.designs.split(",")
    path = Path(config_dir()) / "controllers.yaml"
    # the entries other scripts tune (tools/regenerate/tune_lqg.py) and their header lines
    # are kept
    old = path.read_text() if path.is_file() else ""
    kept = load_yaml(path) if old else {}
    new: dict[str, dict[str, Any]] = {d: {} for d in designs}
    if args.only != "lqr":
        for d, entry in tune_skyhook(designs).items():
            new[d].update(entry)
    if args.only != "skyhook":
        for d in designs:
            new[d].update(tune(d))
    out = {d: {**kept.get(d, {}), **new[d]} for d in designs}
    # keep the design's key order: skyhook first
    out = {d: {k: out[d][k] for k in ("skyhook", "lqr", "preview_lqr") if k in out[d]}
           | {k: v for k, v in out[d].items() if k not in ("skyhook", "lqr", "preview_lqr")}
           for d in out}
    out = {**kept, **out}
    ours = ("# Written by tools/regenerate/tune_classical.py", "# tuned_rms_mm_s2:",
            "# preview_lqr:", "# skyhook:")
    others = "".join(ln + "\n" for ln in old.splitlines()
                     if ln.startswith("#") and not ln.startswith(ours))
    header = ("# Written by tools/regenerate/tune_classical.py (the procedure: its docstring)\n"
              "# skyhook: realistic tuning draws, paper and german-low, 600 km/h, 30 s\n"
              "# tuned_rms_mm_s2: [vertical, lateral] RMS at the tuning (docstring)\n"
              "# preview_lqr: the preview LQR's weights (absent: the LQR's)\n")
    text = header + others + yaml.safe_dump(out, sort_keys=False)
    print(text)
    if not args.dry_run:
        write_atomic(path, text)
        print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
