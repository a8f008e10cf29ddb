"""Tune the output-feedback (LQG) controllers and the robust LQR / LQG weights; write them
into ``configs/controllers.yaml`` (the other controllers' entries are kept).

A coarse, small search (2 cores shared; the numbers below are all of it):

* ``lqg`` / ``preview_lqg`` (nominal): the LQR's (preview LQR's) tuned weights, the filter's
  model noise on a log grid (``MODEL_NOISE``), no disturbance states; the lowest comfort
  cost (mean vertical^2 + lateral^2 RMS) on the nominal vehicle, no episode ended;
* ``robust_lqr`` / ``robust_lqg``: a grid of force and stroke weights (``ROBUST_FORCE`` x
  ``ROBUST_STROKE``; the LQG with disturbance-force states, ``ROBUST_DISTURBANCE``, and the
  nominal LQG's model noise). A candidate must first have a stable linear closed loop at
  every corner of the tuning box (``TUNING_BOX``: secondary stiffness and damping, carbody
  mass, actuator bandwidth); of those, the one with the lowest worst-vehicle comfort cost on
  ``TUNING_VEHICLES`` (nonlinear simulation), no episode ended, wins;
* ``robust_preview_lqg``: the weights this robust search chose for ``robust_lqg``, with the
  preview (its stability is in the stability report, ``python -m capsule_gym.studies.robustness
  stability``); the bias step below does not change it;
* bias (the last step of a full run; alone: ``--only bias``): ``robust_lqg`` with sensor-bias
  states (priors: the 1-sigma of the ``realistic`` variation's uniform bias ranges) and the
  guideway-relative gain, against the variation itself: a grid of force, stroke and
  disturbance-force weights (``BIAS_FORCE`` x ``BIAS_STROKE`` x ``BIAS_DISTURBANCE``), each
  stable at every corner of ``TUNING_BOX``, run on the ``realistic`` tuning draws
  (``variation_seeds("tuning")``, 30 s) on ``paper`` and ``german-low``; the fewest episodes
  ended that the passive vehicle runs to the end, then the lowest worst-draw comfort cost
  (vertical^2 + lateral^2) over the passive vehicle's, the mean of the two guideways', wins;
  ``lqg`` keeps its weights and takes the same bias states and guideway-relative gain if
  they score better on those draws than without (else it is written without them).

``--only nominal`` and ``--only robust`` rewrite ``lqg`` and ``robust_lqg`` without the bias
states: run ``--only bias`` after them. Each step reads the other controllers' gains from
``configs/controllers.yaml`` as the previous steps wrote them (with ``--dry-run``, as they
were).

Tuning runs: 600 km/h, ``paper``, coil ripple on, ``DURATION_S`` episodes, seeds ``SEEDS``
(role ``tune`` of configs/seeds.yaml, disjoint from every other role).

Usage: python tools/regenerate/tune_lqg.py [--designs A,B,C] [--only nominal|robust|bias]
[--dry-run]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

# tools/regenerate/tuning_draws.py: this script's folder is first on sys.path
from tuning_draws import Runs, draw_runs, draw_summary, extra_ended, worst_ratio

from capsule_gym.config import config_dir, from_dict, load_yaml
from capsule_gym.control.controllers import LQRWeights, load_gains
from capsule_gym.control.estimation import LQGWeights
from capsule_gym.control.evaluate import EpisodeMetrics, run_episodes
from capsule_gym.control.factory import make_controller
from capsule_gym.envs.settings import make_settings
from capsule_gym.io import write_atomic
from capsule_gym.studies.robustness import (
    Vehicle,
    closed_loop,
    nominal_design,
    spectral_growth,
)

SEEDS = (1000, 1001)
SPEED = 600.0
DURATION_S = 10.0
MODEL_NOISE = (1e-5, 1e-4, 1e-3)
ROBUST_FORCE = (0.001, 0.01, 0.1)
ROBUST_STROKE = (10.0, 30.0, 100.0, 300.0)
ROBUST_DISTURBANCE = 1.0
#: (lo, hi) of the tuning box: relative stiffness, damping, mass; bandwidth Hz
TUNING_BOX = {"stiffness": (-0.25, 0.25), "damping": (-0.30, 0.30), "mass": (0.0, 0.30),
              "bandwidth_hz": (4.0, 10.0)}
TUNING_VEHICLES = (
    Vehicle("tuning nominal"),
    Vehicle("tuning soft heavy", stiffness=-0.25, damping=-0.30, mass=0.30, bandwidth_hz=4.0),
    Vehicle("tuning stiff slow", stiffness=0.25, damping=-0.30, bandwidth_hz=4.0),
    Vehicle("tuning soft damped", stiffness=-0.25, damping=0.30, mass=0.30),
)
BIAS_FORCE = (0.001, 0.003, 0.01, 0.03, 0.1)
BIAS_STROKE = (30.0, 50.0, 100.0)
#: without disturbance states no weight of this grid was stable at every corner
#: (docs/experiments.md, 2026-12-18)
BIAS_DISTURBANCE = (1.0,)
BIAS_VARIATION = "realistic"
BIAS_GUIDEWAYS = ("paper", "german-low")
KEYS = ("lqg", "preview_lqg", "robust_lqr", "robust_lqg", "robust_preview_lqg")
HEADER = {
    "lqg": "# lqg: lqr's weights; filter noise by nominal comfort; bias states if better "
           "(tune_lqg.py)",
    "preview_lqg": "# preview_lqg: preview_lqr's weights; filter noise as lqg's (tune_lqg.py)",
    "robust_lqr": "# robust_lqr: best worst tuning vehicle, stable at every corner (tune_lqg.py)",
    "robust_lqg": "# robust_lqg: bias states, guideway-relative gain, realistic draws "
                  "(tune_lqg.py --only bias)",
    "robust_preview_lqg": "# robust_preview_lqg: the robust search's weights, no bias states, "
                          "with preview (tune_lqg.py)",
    # not a key: the origin of the *_bias_m(_s2) priors (bias_priors)
    "*_bias": "# *_bias: realistic's sensor-bias ranges (variation.yaml) as 1-sigma, "
              "(hi - lo) / sqrt 12",
}


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _kw(design: str, observation: str) -> dict[str, Any]:
    return {"design": design, "speed_kmh": SPEED, "duration_s": DURATION_S,
            "irregularity": "paper", "observation": observation}


def _score(name: str, design: str, obs: str, w: Any, vehicles: tuple[Vehicle, ...]
           ) -> tuple[float, float, float]:
    """(worst-vehicle comfort cost, its vertical and lateral RMS); inf if an episode ended."""
    kw = _kw(design, obs)
    ctl = make_controller(name, make_settings(**kw),
                          dataclasses.replace(load_gains(design), **{name: w}))
    worst = (-1.0, 0.0, 0.0)
    for v in vehicles:
        ms = run_episodes(ctl.act, SEEDS, {**kw, "config": v.config(design)}, reset=ctl.reset)
        if any(m.terminated for m in ms):
            return (float("inf"), float("nan"), float("nan"))
        vert = float(np.mean([m.rms_acc_vertical for m in ms]))
        lat = float(np.mean([m.rms_acc_lateral for m in ms]))
        if vert ** 2 + lat ** 2 > worst[0]:
            worst = (vert ** 2 + lat ** 2, vert, lat)
    return worst


def _entry(w: LQRWeights | LQGWeights, rms: tuple[float, float]) -> dict[str, Any]:
    d = {"force_weight": w.force_weight, "stroke_weight": w.stroke_weight}
    if isinstance(w, LQGWeights):
        d.update(model_acc_noise_m_s2=w.model_acc_noise_m_s2,
                 disturbance_force_N=w.disturbance_force_N)
    d["tuned_rms_mm_s2"] = [round(rms[0] * 1e3, 4), round(rms[1] * 1e3, 4)]
    return d


def tune_nominal(design: str) -> dict[str, Any]:
    """The ``lqg`` and ``preview_lqg`` entries of ``design`` (module docstring).

    Parameters
    ----------
    design : str
        The design (A, B, C); its ``lqr`` / ``preview_lqr`` weights are read from
        ``configs/controllers.yaml``.

    Returns
    -------
    dict
        Controller name to its ``configs/controllers.yaml`` entry.
    """
    g = load_gains(design)
    out: dict[str, Any] = {}
    for name, base, obs in (("lqg", g.lqr, "sensors"),
                            ("preview_lqg", g.preview_lqr or g.lqr, "sensors_preview")):
        best: tuple[tuple[float, float, float], LQGWeights] | None = None
        for mn in MODEL_NOISE:
            w = LQGWeights(base.force_weight, base.stroke_weight, model_acc_noise_m_s2=mn)
            s = _score(name, design, obs, w, (Vehicle("nominal"),))
            _say(f"{design} {name} model noise {mn:g}: {s[1] * 1e3:.3f} / {s[2] * 1e3:.3f}")
            if best is None or s[0] < best[0][0]:
                best = (s, w)
        assert best is not None
        out[name] = _entry(best[1], best[0][1:])
    return out


def _corners(design: str) -> list[Any]:
    out = []
    for st, dm, ms, bw in itertools.product(*TUNING_BOX.values()):
        v = Vehicle("corner", stiffness=st, damping=dm, mass=ms, bandwidth_hz=bw)
        out.append(make_settings(design=design, speed_kmh=SPEED, config=v.config(design)))
    return out


def _corner_growth(name: str, nominal: Any, g: Any, w: LQRWeights | LQGWeights,
                   corners: list[Any]) -> float:
    """The largest closed-loop growth rate (1/s) over the ``corners`` of ``name`` designed
    with the weights ``w`` on the ``nominal`` settings (negative: stable at every corner)."""
    gains = dataclasses.replace(g, **{name: w})
    made = nominal_design(name, nominal, gains, SPEED)
    return max(spectral_growth(closed_loop(name, nominal, gains, p, SPEED, made),
                               nominal.control_hz)[1] for p in corners)


def tune_robust(design: str, noise: float) -> dict[str, Any]:
    """The ``robust_lqr``, ``robust_lqg`` and ``robust_preview_lqg`` entries of ``design``
    (module docstring); a controller none of whose candidates is stable at every corner of
    ``TUNING_BOX`` is left out.

    Parameters
    ----------
    design : str
        The design (A, B, C).
    noise : float
        The filter's model noise (m/s^2), the nominal LQG's.

    Returns
    -------
    dict
        Controller name to its ``configs/controllers.yaml`` entry.
    """
    nominal = make_settings(design=design, speed_kmh=SPEED)
    corners = _corners(design)
    g = load_gains(design)
    out: dict[str, Any] = {}
    for name, obs in (("robust_lqr", "full"), ("robust_lqg", "sensors")):
        best: tuple[tuple[float, float, float], Any] | None = None
        for fw, sw in itertools.product(ROBUST_FORCE, ROBUST_STROKE):
            w: LQRWeights | LQGWeights
            if name == "robust_lqr":
                w = LQRWeights(fw, sw)
            else:
                w = LQGWeights(fw, sw, model_acc_noise_m_s2=noise,
                               disturbance_force_N=ROBUST_DISTURBANCE)
            growth = _corner_growth(name, nominal, g, w, corners)
            if growth >= 0:
                _say(f"{design} {name} force {fw:g} stroke {sw:g}: unstable at a corner "
                     f"(growth {growth:+.3f} 1/s)")
                continue
            s = _score(name, design, obs, w, TUNING_VEHICLES)
            _say(f"{design} {name} force {fw:g} stroke {sw:g}: worst tuning vehicle "
                 f"{s[1] * 1e3:.3f} / {s[2] * 1e3:.3f} (growth {growth:+.3f} 1/s)")
            if best is None or s[0] < best[0][0]:
                best = (s, w)
        if best is None:
            _say(f"{design} {name}: no candidate is stable at every corner")
            continue
        out[name] = _entry(best[1], best[0][1:])
    if "robust_lqg" in out:
        out["robust_preview_lqg"] = {k: v for k, v in out["robust_lqg"].items()
                                     if k != "tuned_rms_mm_s2"}
    return out


def bias_priors() -> dict[str, float]:
    """1-sigma of the ``realistic`` variation's uniform sensor-bias ranges, (hi - lo) / sqrt 12,
    as the filter's bias priors."""
    spec = load_yaml(Path(config_dir()) / "variation.yaml")["presets"][BIAS_VARIATION]
    out = {}
    for key, field in (("accelerometer_bias_m_s2", "accelerometer_bias_m_s2"),
                       ("gap_bias_m", "gap_bias_m"), ("stroke_bias_m", "stroke_bias_m")):
        lo, hi = spec[key]
        out[field] = float((hi - lo) / 12 ** 0.5)
    return out


def _draw_runs(design: str, name: str, w: LQGWeights | None) -> Runs:
    """The tuning draws' episodes of ``name`` with weights ``w`` (None: passive)."""
    if w is None:
        return draw_runs(design, BIAS_GUIDEWAYS, BIAS_VARIATION, SPEED, None)
    gains = dataclasses.replace(load_gains(design), **{name: w})
    return draw_runs(design, BIAS_GUIDEWAYS, BIAS_VARIATION, SPEED,
                     lambda st: make_controller(name, st, gains))


def _draw_score(runs: Runs, ref: Runs) -> tuple[int, float]:
    """(episodes ended that the passive vehicle runs to the end, the worst draw's comfort
    cost over the passive vehicle's, the mean of the guideways':
    :func:`tuning_draws.worst_ratio`)."""
    return extra_ended(runs, ref), worst_ratio(
        runs, ref, lambda m: m.rms_acc_vertical ** 2 + m.rms_acc_lateral ** 2)


def tune_bias(design: str, noise: float, lqg: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``robust_lqg`` entry with sensor-bias states, and the ``lqg`` entry with or
    without them (module docstring).

    Parameters
    ----------
    design, noise : str, float
        As in :func:`tune_robust`: the design (A, B, C), the filter's model noise (m/s^2).
    lqg : dict, optional
        The nominal LQG's entry as tuned (``configs/controllers.yaml``'s form); default:
        the file's.

    Returns
    -------
    dict
        Controller name to its entry (empty if no candidate is stable at every corner).
    """
    name = "robust_lqg"
    nominal = make_settings(design=design, speed_kmh=SPEED)
    corners = _corners(design)
    g = load_gains(design)
    ref = _draw_runs(design, name, None)
    _say(f"{design} passive: {draw_summary(ref)}")
    best: tuple[tuple[int, float], LQGWeights, dict[str, list[EpisodeMetrics]]] | None = None
    for fw, sw, dist in itertools.product(BIAS_FORCE, BIAS_STROKE, BIAS_DISTURBANCE):
        w = LQGWeights(fw, sw, model_acc_noise_m_s2=noise, disturbance_force_N=dist,
                       guideway_relative=True, **bias_priors())
        growth = _corner_growth(name, nominal, g, w, corners)
        if growth >= 0:
            _say(f"{design} {name} force {fw:g} stroke {sw:g} disturbance {dist:g}: unstable "
                 f"at a corner (growth {growth:+.3f} 1/s)")
            continue
        runs = _draw_runs(design, name, w)
        sc = _draw_score(runs, ref)
        _say(f"{design} {name} force {fw:g} stroke {sw:g} disturbance {dist:g}: {sc[0]} ended "
             f"beyond passive, score {sc[1]:.3f} (growth {growth:+.4f} 1/s); "
             f"{draw_summary(runs)}")
        if best is None or sc < best[0]:
            best = (sc, w, runs)
    if best is None:
        _say(f"{design} {name}: no candidate is stable at every corner")
        return {}
    _, w, runs = best
    paper = [m for m in runs["paper"] if not m.terminated]
    # the record: the worst paper draw that ran (NaN if none ran: none to record)
    d = _entry(w, (max((m.rms_acc_vertical for m in paper), default=float("nan")),
                   max((m.rms_acc_lateral for m in paper), default=float("nan"))))
    rms = d.pop("tuned_rms_mm_s2")
    d.update(guideway_relative=True, **bias_priors(), tuned_rms_mm_s2=rms)
    out: dict[str, Any] = {name: d}
    # the nominal LQG: its weights, with and without the bias states and relative gain
    if lqg is None and g.lqg is not None:
        lqg = load_yaml(Path(config_dir()) / "controllers.yaml")[design]["lqg"]
    if lqg is not None:
        off = {"guideway_relative": False, "accelerometer_bias_m_s2": 0.0, "gap_bias_m": 0.0,
               "stroke_bias_m": 0.0}
        plain = dataclasses.replace(from_dict(LQGWeights, lqg, f"controllers.{design}.lqg"),
                                    **off)
        with_bias = dataclasses.replace(plain, guideway_relative=True, **bias_priors())
        scores = {}
        for label, lw in (("without", plain), ("with", with_bias)):
            lruns = _draw_runs(design, "lqg", lw)
            scores[label] = _draw_score(lruns, ref)
            _say(f"{design} lqg {label} bias states and relative gain: {scores[label][0]} "
                 f"ended beyond passive, score {scores[label][1]:.3f}; "
                 f"{draw_summary(lruns)}")
        # the entry with the bias keys if they score better, else without them (a former
        # bias run's keys are dropped); its record: the nominal comfort, measured as
        # tune_nominal measures it
        biased = scores["with"] < scores["without"]
        entry = {k: v for k, v in lqg.items() if k not in off and k != "tuned_rms_mm_s2"}
        nom = _score("lqg", design, "sensors", with_bias if biased else plain,
                     (Vehicle("nominal"),))
        if biased:
            entry.update(guideway_relative=True, **bias_priors())
        entry["tuned_rms_mm_s2"] = [round(nom[1] * 1e3, 4), round(nom[2] * 1e3, 4)]
        out["lqg"] = entry
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--only", choices=("nominal", "robust", "bias"), default=None)
    ap.add_argument("--dry-run", action="store_true")
    args = ap.parse_args(argv)
    path = Path(config_dir()) / "controllers.yaml"
    text = path.read_text()
    data = load_yaml(path)
    # the steps of a full run, in order: the header's lines describe what all of them write
    steps = [args.only] if args.only else ["nominal", "robust", "bias"]
    for d in args.designs.split(","):
        for step in steps:
            noise = float(data[d].get("lqg", {}).get("model_acc_noise_m_s2", 1e-4))
            if step == "nominal":
                data[d].update(tune_nominal(d))
            elif step == "robust":
                data[d].update(tune_robust(d, noise))
            else:
                data[d].update(tune_bias(d, noise, data[d].get("lqg")))
            if not args.dry_run:
                _write(path, text, data)
    if args.only in ("nominal", "robust"):
        _say("lqg and robust_lqg were written without the bias states: run --only bias")
    print(yaml.safe_dump(data, sort_keys=False))
    return 0


def _write(path: Path, old_text: str, data: dict[str, Any]) -> None:
    """Rewrite the YAML keeping its header comments (one line per key of ours)."""
    header = [ln for ln in old_text.splitlines() if ln.startswith("#")
              and not any(ln.startswith(f"# {k}:") for k in HEADER)]
    header += list(HEADER.values())
    write_atomic(path, "\n".join(header) + "\n" + yaml.safe_dump(data, sort_keys=False))
    _say(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
