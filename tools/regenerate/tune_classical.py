"""Tune the classical controllers' gains and write ``configs/controllers.yaml``.

Procedure (reproducible, no hand-picked constants):

* tuning runs: 600 km/h, 30 s, irregularity ``paper``, coil ripple off, seeds 1000-1002
  (disjoint from training seeds, the training evaluation seeds 50000+ and the
  benchmark's held-out seeds 900000+);
* skyhook (``sensors`` observations, the passive damper cancelled): a log grid of skyhook
  coefficients; the vertical coefficient minimises the mean vertical RMS carbody
  acceleration and the lateral one the lateral RMS (the two directions barely couple),
  among gains whose episodes all run to the end;
* LQR (``full`` observations): quadratic Riccati weights (force 0.01, stroke 0.1, relative
  to (acceleration / 0.01 m/s^2)^2); a sweep of the force weight x0.1, x1, x10 keeps the
  one with the lowest comfort cost (mean of vertical^2 + lateral^2 RMS);
* preview LQR (``full_preview`` observations): the same sweep for its own weights.

Usage: python tools/regenerate/tune_classical.py [--designs A,B,C] [--dry-run]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from capsule_gym.config import config_dir, load_yaml
from capsule_gym.control.controllers import (
    LQRController,
    LQRWeights,
    PreviewLQRController,
    SkyhookController,
    SkyhookGains,
)
from capsule_gym.control.evaluate import run_episodes
from capsule_gym.envs.settings import env_default, make_settings
from capsule_gym.io import write_atomic

SEEDS = (1000, 1001, 1002)
SPEED = 600.0
SKY_GRID = (1e3, 4e3, 1.6e4, 6.4e4, 1.28e5, 2.56e5, 5.12e5, 1.024e6, 2.048e6)
LQR_FORCE = (0.001, 0.01, 0.1)


def _kw(design: str, observation: str) -> dict:
    return {"design": design, "speed_kmh": SPEED, "duration_s": env_default("duration_s"),
            "coil_ripple": False,
            "observation": observation, "irregularity": "paper"}


def tune(design: str) -> dict:
    kw = _kw(design, "sensors")
    st = make_settings(**kw)
    rows = []
    for c in SKY_GRID:
        ctl = SkyhookController(st, SkyhookGains(c, c))
        ms = run_episodes(ctl.act, SEEDS, kw, reset=ctl.reset)
        rows.append((c, np.mean([m.rms_acc_vertical for m in ms]),
                     np.mean([m.rms_acc_lateral for m in ms]), any(m.terminated for m in ms)))
        print(f"{design} skyhook c={c:g}: vertical {rows[-1][1] * 1e3:.3f} mm/s^2, "
              f"lateral {rows[-1][2] * 1e3:.3f}", file=sys.stderr)
    ok = [r for r in rows if not r[3]]
    cv = min(ok, key=lambda r: r[1])
    cl = min(ok, key=lambda r: r[2])
    best = _sweep(design, "full", LQRController)
    best_p = _sweep(design, "full_preview", PreviewLQRController)
    sky = SkyhookGains(float(cv[0]), float(cl[0]))  # the fixed settings at their defaults
    return {
        "skyhook": {"c_vertical_N_s_m": sky.c_vertical_N_s_m,
                    "c_lateral_N_s_m": sky.c_lateral_N_s_m,
                    "highpass_hz": sky.highpass_hz, "cancel_passive": sky.cancel_passive,
                    "tuned_rms_mm_s2": [round(float(cv[1]) * 1e3, 4),
                                        round(float(cl[2]) * 1e3, 4)]},
        "lqr": _weights(best),
        "preview_lqr": _weights(best_p),
    }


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
    ap.add_argument("--dry-run", action="store_true")
    args = ap.parse_args(argv)
    path = Path(config_dir()) / "controllers.yaml"
    # the entries other scripts tune (tools/regenerate/tune_lqg.py) and their header lines
    # are kept
    old = path.read_text() if path.is_file() else ""
    kept = load_yaml(path) if old else {}
    out = {d: {**kept.get(d, {}), **tune(d)} for d in args.designs.split(",")}
    out = {**kept, **out}
    ours = ("# Written by tools/regenerate/tune_classical.py", "# tuned_rms_mm_s2:",
            "# preview_lqr:")
    others = "".join(ln + "\n" for ln in old.splitlines()
                     if ln.startswith("#") and not ln.startswith(ours))
    header = (f"# Written by tools/regenerate/tune_classical.py (seeds {SEEDS[0]}-{SEEDS[-1]}, "
              f"{SPEED:g} km/h, 30 s, paper)\n"
              "# tuned_rms_mm_s2: mean RMS [vertical, lateral] at the chosen gains\n"
              "# preview_lqr: the preview LQR's weights (absent: the LQR's)\n")
    text = header + others + yaml.safe_dump(out, sort_keys=False)
    print(text)
    if not args.dry_run:
        write_atomic(path, text)
        print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
