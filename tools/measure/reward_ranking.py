"""Does the env's reward rank controllers as the benchmark's RMS does?

``python tools/measure/reward_ranking.py [--designs A] [--scenarios paper,rough] [--seeds 2]
[--out results/reward_ranking.json]``

Runs passive, skyhook, LQR, preview LQR and the shipped policies (``policies/``, each on its
recorded settings, as the benchmark runs them) on the first validation guideway seeds
(configs/seeds.yaml) at 600 km/h, 30 s, and records per control interval the floor-averaged
mean square carbody acceleration (vertical, lateral) and the force, stroke and magnet-gap
terms (before their weights, as ``capsule_gym.envs.engine`` computes them). From these it
computes the mean reward per step under each reward variant (``VARIANTS``: CapsuleEDS-v0's
log reward, preset ``v0``, and the default since CapsuleEDS-v1, preset ``ranking``;
``--config`` on top), beside the episode RMS at the carbody centre (the benchmark's metric),
and the Kendall tau between each form's ranking and the RMS ranking (on the sum of the
vertical and lateral mean squares), and the pairs in which a controller lower on both axes
gets the lower reward. Writes the JSON file ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("CAPSULE_GYM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.stats import kendalltau  # noqa: E402

from capsule_gym.control.factory import controller_with_env  # noqa: E402
from capsule_gym.envs.params import load_env_params  # noqa: E402
from capsule_gym.envs.task import reward_preset  # noqa: E402
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv  # noqa: E402
from capsule_gym.io import write_atomic  # noqa: E402
from capsule_gym.studies.benchmark_spec import HELD_OUT_SEED0, SCENARIOS  # noqa: E402

CONTROLLERS = ("passive", "skyhook", "lqr", "preview_lqr", "policy", "policy_preview")
ROOT = Path(__file__).resolve().parents[2]
#: reward variants compared (fields replaced in configs/env.yaml's reward)
VARIANTS: dict[str, dict[str, Any]] = {"v0": reward_preset("v0"),
                                       "ranking": {}}  # the default reward (configs/env.yaml)


def record(name: str, design: str, irregularity: str, seeds: list[int],
           duration_s: float = 30.0, config: dict[str, Any] | None = None) -> dict[str, Any]:
    """Per-interval mean squares and penalty terms of controller ``name``'s episodes.

    Parameters
    ----------
    name : str
        ``passive`` or a controller of :data:`CONTROLLERS`.
    design, irregularity : str
        The env's design and guideway preset.
    seeds : list of int
        One episode per seed, at 600 km/h.
    duration_s : float, optional
        Episode length (s).
    config : dict, optional
        The env's ``config`` (its reward gives the recorded ``reward`` row only).

    Returns
    -------
    dict
        ``rec``: per interval and episode (NaN after its end) ``ms_v`` and ``ms_l``
        (m^2/s^4), ``force``, ``stroke`` and ``gap`` (the terms before their weights) and
        ``reward`` (the env's own); ``ended``, ``rms_mm_s2`` and ``reward_params``.
    """
    base = {"design": design, "speed_kmh": 600.0, "irregularity": irregularity,
            "duration_s": duration_s, **({"config": config} if config is not None else {})}
    if name == "passive":
        ctl, kw = None, {**base, "control": "passive"}
    else:
        ctl, kw = controller_with_env(name, base, ROOT / "policies")
    n = len(seeds)
    venv = CapsuleEDSVectorEnv(num_envs=n, **kw)
    eng = venv.batch
    obs, _ = venv.reset(seed=seeds)
    if ctl is not None:
        ctl.reset(n)
    alive = np.ones(n, dtype=bool)
    rows: dict[str, list[np.ndarray]] = {"ms_v": [], "ms_l": [], "force": [], "stroke": [],
                                         "gap": [], "reward": []}
    lim = eng.settings.env.limits
    info: dict[str, Any] = {}
    ended = np.zeros(n, dtype=bool)
    rms = np.zeros((n, 2))
    for _ in range(eng.steps_per_episode):
        act = np.zeros((n, 0 if ctl is None else 6)) if ctl is None else ctl.act(obs)
        before = eng.fleet.msq.copy()
        obs, reward, te, tr, info = venv.step(np.asarray(act, dtype=np.float32))
        d = eng.fleet.msq - before
        nan = np.full(n, np.nan)
        rows["ms_v"].append(np.where(alive, (d * eng.task.msq_to_vert).sum(1) / eng.interval, nan))
        rows["ms_l"].append(np.where(alive, (d * eng.task.msq_to_lat).sum(1) / eng.interval, nan))
        # the terms before their weights (the engine's evaluate()): the mean over the
        # actuators of min((F / F_max)^2, 1), the largest (stroke / limit)^2 and the
        # largest (magnet gap / limit)^2 (the engine's gaps of the state just evaluated)
        f = np.minimum(np.square(np.asarray(info["actuator_force_N"]) / eng.force_max),
                       1.0).mean(axis=1)
        rows["force"].append(np.where(alive, f, nan))
        s = np.asarray(info["secondary_stroke_m"])
        ratio_sq = np.maximum(np.square(s[:, :4] / lim.stroke_vertical_m).max(1),
                              np.square(s[:, 4:] / lim.stroke_lateral_m).max(1))
        rows["stroke"].append(np.where(alive, ratio_sq, nan))
        gap_sq = np.maximum(np.square(eng.gap_z / lim.magnet_vertical_m).max(1),
                            np.square(eng.gap_y / lim.magnet_lateral_m).max(1))
        rows["gap"].append(np.where(alive, gap_sq, nan))
        rows["reward"].append(np.where(alive, reward, nan))
        done = alive & (te | tr)
        rms[done] = np.stack([info["rms_acc_vertical"], info["rms_acc_lateral"]], 1)[done]
        ended |= done & te
        alive &= ~(te | tr)
        if not alive.any():
            break
    venv.close()
    return {"rec": {k: np.array(v) for k, v in rows.items()}, "ended": ended.tolist(),
            "rms_mm_s2": (1e3 * rms).tolist(), "reward_params": kw.get("config")}


def reward_per_step(rec: dict[str, np.ndarray], override: dict[str, Any]) -> float:
    """Mean offset reward per step of the recorded intervals under configs/env.yaml's
    reward with the fields of ``override`` replaced."""
    from dataclasses import replace

    rp = replace(load_env_params().reward, **override)
    cost = (rp.vertical_weight * rp.comfort_of(np.nan_to_num(rec["ms_v"]))
            + rp.lateral_weight * rp.comfort_of(np.nan_to_num(rec["ms_l"]))
            + rp.force_weight * rec["force"]
            + rp.stroke_weight * rp.stroke_cost(np.nan_to_num(rec["stroke"]))
            + rp.gap_weight * rp.stroke_cost(np.nan_to_num(rec["gap"])))
    r = 1.0 - cost / rp.cost_bound
    return float(np.nanmean(np.where(np.isnan(rec["ms_v"]), np.nan, r)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A")
    ap.add_argument("--scenarios", default="paper,rough")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--variants", default=json.dumps(VARIANTS),
                    help="JSON: name -> reward fields to replace in configs/env.yaml's")
    ap.add_argument("--records", default=None, help="also save the raw records (npz)")
    ap.add_argument("--out", default="results/reward_ranking.json")
    args = ap.parse_args(argv)
    seeds = [HELD_OUT_SEED0 + k for k in range(args.seeds)]
    forms = json.loads(args.variants)
    raw: dict[str, np.ndarray] = {}
    out: dict[str, Any] = {"command": " ".join(["python", *sys.argv]), "seeds": seeds,
                           "cases": []}
    for sc in args.scenarios.split(","):
        for d in args.designs.split(","):
            rows = []
            for name in CONTROLLERS:
                r = record(name, d, SCENARIOS[sc].irregularity, seeds)
                rms = np.array(r["rms_mm_s2"])
                row = {"controller": name, "ended": r["ended"],
                       "rms_vertical_mm_s2": round(float(rms[:, 0].mean()), 3),
                       "rms_lateral_mm_s2": round(float(rms[:, 1].mean()), 3),
                       "ms_sum": float(np.square(rms).sum(1).mean()),
                       "reward_per_step": {f: round(reward_per_step(r["rec"], o), 8)
                                           for f, o in forms.items()}}
                raw.update({f"{sc}/{d}/{name}/{k}": v for k, v in r["rec"].items()})
                rows.append(row)
                print(sc, d, json.dumps(row), flush=True)
            bad = {f: [f"{a['controller']} < {b['controller']}" for a in rows for b in rows
                       if a["rms_vertical_mm_s2"] < b["rms_vertical_mm_s2"]
                       and a["rms_lateral_mm_s2"] < b["rms_lateral_mm_s2"]
                       and not a["reward_per_step"][f] > b["reward_per_step"][f]]
                   for f in forms}
            tau = {f: float(kendalltau([-x["ms_sum"] for x in rows],
                                       [x["reward_per_step"][f] for x in rows]).statistic)
                   for f in forms}
            out["cases"].append({"scenario": sc, "design": d, "rows": rows,
                                 "kendall_tau_reward_vs_rms": tau,
                                 "dominated_pairs_misranked": bad})
            print(sc, d, "kendall tau", tau, "misranked", bad, flush=True)
    if args.records:
        np.savez_compressed(args.records, **raw)
    write_atomic(ROOT / args.out, json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
