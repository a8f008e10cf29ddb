"""Where a policy's lateral RMS comes from when the actuators saturate (the `rough` guideway).

``python tools/measure/diagnose_saturation.py [--design C] [--policy policies/C]
[--irregularity german-low] [--speed 600] [--episodes 10] [--lqr-weights 0.001:10,...]``

Runs the LQR, the residual policy, and the policy with either axis's channels taken from its
LQR (vertical 0-3 or lateral 4-5), on the same episodes (seeds 80000 + k: used by no
training, selection or benchmark). Prints for each the RMS carbody acceleration at the
centre, the mean reward per step and the largest stroke against its limit. Then, for the
LQR and the policy: the share of control intervals in which the LQR's lateral command is at
its limit, the share of the lateral mean square those intervals carry, and the mean square
on and off them (the same intervals in both runs: each seed's guideway passes at the same
times). ``--lqr-weights FORCE:STROKE,...`` adds the LQR with other weights
(:class:`~capsule_gym.control.controllers.LQRWeights`) to the table.

What it showed on the v0-era policies (trained with and without the since-retired
``rms_shaping``): docs/experiments.md, where the command is quoted.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from capsule_gym.config import ConfigError
from capsule_gym.control.controllers import LQRController, LQRWeights
from capsule_gym.control.factory import make_controller
from capsule_gym.control.policy import PolicyController
from capsule_gym.control.policy_env import policy_env_kwargs, settings_of
from capsule_gym.envs.params import LATERAL_CHANNELS, VERTICAL_CHANNELS, stroke_limits_m
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

SEED0 = 80_000


def run(act: Callable[[np.ndarray], np.ndarray], reset: Callable[[int], None],
        seeds: list[int], kw: dict[str, Any]) -> dict[str, np.ndarray]:
    """One episode per seed; per step: centre accelerations (vertical, lateral), actions,
    rewards and the largest stroke against its limit."""
    venv = CapsuleEDSVectorEnv(num_envs=len(seeds), **kw)
    obs, _ = venv.reset(seed=seeds)
    reset(len(seeds))
    limits = stroke_limits_m(venv.settings.env)
    acc, act_log, rew, stroke = [], [], [], []
    for _ in range(venv.batch.steps_per_episode):
        a = act(obs)
        obs, r, term, trunc, info = venv.step(a)
        if np.any(term):
            raise SystemExit("diagnose_saturation: an episode ended early; the shares below "
                             "assume full episodes")
        acc.append(info["carbody_acc_m_s2"])
        act_log.append(a)
        rew.append(r)
        stroke.append((np.abs(info["secondary_stroke_m"]) / limits).max(1))
    venv.close()
    return {"acc": np.array(acc), "action": np.array(act_log), "reward": np.array(rew),
            "stroke": np.array(stroke)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default="C", choices=["A", "B", "C"],
                    help="the shipped policy policies/<design> (without --policy)")
    ap.add_argument("--policy", help="a residual policy folder (default: policies/<design>)")
    ap.add_argument("--irregularity", default="german-low")
    ap.add_argument("--speed", type=float, default=600.0)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--lqr-weights", default="",
                    help="LQRs with other weights to add, FORCE:STROKE,... (e.g. 0.001:10)")
    args = ap.parse_args()
    if args.episodes < 1:
        ap.error(f"--episodes: must be a positive integer, got {args.episodes}")
    variants: list[tuple[float, float]] = []
    for item in filter(None, args.lqr_weights.split(",")):
        try:
            fw, sw = (float(x) for x in item.split(":"))
        except ValueError:
            ap.error(f"--lqr-weights: expected FORCE:STROKE pairs such as 0.001:10, got {item!r}")
        if not (fw > 0 and sw >= 0):
            ap.error("--lqr-weights: the force weight must be > 0 and the stroke weight >= 0, "
                     f"got {item!r}")
        variants.append((fw, sw))
    folder = Path(args.policy or Path(__file__).resolve().parents[2] / "policies" / args.design)
    scenario = {"irregularity": args.irregularity, "speed_kmh": args.speed}
    try:  # a missing policy, a bad guideway or speed: one line, before any episode
        kw = policy_env_kwargs(folder, **scenario)
        settings = settings_of(folder, **scenario)
        pol = PolicyController(folder, settings)
    except ConfigError as exc:
        ap.error(str(exc))
    if pol.base is None:
        ap.error(f"--policy: {folder} is not a residual policy (meta.json has no residual)")
    lqr = make_controller("lqr", settings)
    base = pol.base.controller

    def with_lqr(channels: slice) -> Callable[[np.ndarray], np.ndarray]:
        def act(obs: np.ndarray) -> np.ndarray:
            out = pol.act(obs).copy()
            out[:, channels] = base.act(obs)[:, channels]
            return out
        return act

    seeds = [SEED0 + k for k in range(args.episodes)]
    runs = {
        "lqr": run(lqr.act, lqr.reset, seeds, kw),
        "policy": run(pol.act, pol.reset, seeds, kw),
        "policy, LQR's lateral": run(with_lqr(LATERAL_CHANNELS), pol.reset, seeds, kw),
        "policy, LQR's vertical": run(with_lqr(VERTICAL_CHANNELS), pol.reset, seeds, kw),
    }
    for fw, sw in variants:
        other = LQRController(settings, LQRWeights(force_weight=fw, stroke_weight=sw))
        runs[f"lqr, force {fw:g}, stroke {sw:g}"] = run(other.act, other.reset, seeds, kw)
    print(f"design {settings.design}, {args.speed:g} km/h, {args.irregularity}, seeds "
          f"{seeds[0]}-{seeds[-1]}, policy {folder}")
    rms = {k: np.sqrt((r["acc"] ** 2).mean(axis=0)).mean(axis=0) for k, r in runs.items()}
    print("| controller | RMS vert / lat (mm/s^2) | ratio to the LQR | reward / step | "
          "largest stroke / limit |")
    print("|---|---|---|---|---|")
    for k, r in runs.items():
        v, lat = rms[k]
        print(f"| {k} | {1e3 * v:.3f} / {1e3 * lat:.3f} | {v / rms['lqr'][0]:.3f} / "
              f"{lat / rms['lqr'][1]:.3f} | {r['reward'].mean():.4f} | "
              f"{r['stroke'].max(axis=0).mean():.3f} |")
    sat = (np.abs(runs["lqr"]["action"][..., LATERAL_CHANNELS]) >= 0.999).any(axis=-1)
    print(f"\nthe LQR's lateral command at its limit in {sat.mean():.1%} of the intervals")
    if not sat.any():
        return
    for k in ("lqr", "policy"):
        ms = runs[k]["acc"][..., 1] ** 2
        print(f"{k}: lateral mean square {ms.mean():.3e} m^2/s^4, {ms[sat].sum() / ms.sum():.1%} "
              f"of it in those intervals; {ms[sat].mean():.3e} in them, "
              f"{ms[~sat].mean():.3e} in the others")


if __name__ == "__main__":
    main()
