"""SB3 with its library defaults on the default task, as a new user would run it.

``python tools/measure/library_defaults.py --algo sac [--steps 50000] [--env '{"design": "A"}']
[--config '{"env": {...}}'] [--env-id CapsuleEDS-v1] [--slew-kN-s R]
[--out results/library_defaults/NAME.json]``

Trains ``ALGO("MlpPolicy", gym.make(env_id, **env))`` with every hyperparameter at SB3's
default (no tuned file, seed 0), on one env, for ``--steps`` steps, then runs the deterministic
policy and passive on the first two validation guideway seeds (configs/seeds.yaml) (30 s episodes)
and writes the RMS carbody acceleration (vertical, lateral), the episodes ended and their
reason, the mean reward per step and the wall time to the JSON file ``--out``. Single-threaded
(torch and the core) so that it can share the machine.

``--slew-kN-s R`` tries a rate-limited action meaning (:class:`SlewLimit`, in training and in
the policy's evaluation): the action is a force target that the command follows at at most
``R`` kN/s per actuator, so that a full-scale switch takes 0.6 kN / R.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("CAPSULE_GYM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import capsule_gym  # noqa: E402,F401  (registers the env ids)
from capsule_gym import ENV_ID  # noqa: E402
from capsule_gym.studies.benchmark_spec import HELD_OUT_SEED0  # noqa: E402

ALGOS = ("sac", "td3", "ppo", "a2c", "ddpg")


def slew_step(rate_kN_s: float, settings: Any) -> np.ndarray:
    """The largest change per control interval of each actuator's normalised command at
    ``rate_kN_s`` (kN/s): ``rate * dt / F_max``, F_max of
    :func:`~capsule_gym.envs.settings.force_limits_N`."""
    from capsule_gym.envs.params import force_limits_N

    return np.asarray(rate_kN_s * 1e3 / settings.control_hz / force_limits_N(settings.env))


class SlewLimit(gym.Wrapper):  # type: ignore[type-arg]
    """The action as a force target, followed at a limited rate: each step the normalised
    command moves toward the action by at most ``rate_kN_s * dt / F_max`` (each actuator's
    F_max, :func:`~capsule_gym.envs.settings.force_limits_N`); it starts at 0 on reset."""

    def __init__(self, env: gym.Env, rate_kN_s: float) -> None:  # type: ignore[type-arg]
        super().__init__(env)
        self.step_max = slew_step(rate_kN_s, env.unwrapped.settings)  # type: ignore[attr-defined]
        self.cmd = np.zeros_like(self.step_max)

    def reset(self, **kw: Any) -> Any:
        self.cmd = np.zeros_like(self.step_max)
        return self.env.reset(**kw)

    def step(self, action: Any) -> Any:
        target = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.cmd = self.cmd + np.clip(target - self.cmd, -self.step_max, self.step_max)
        return self.env.step(self.cmd.astype(np.float32))


def _make(env_id: str, kw: dict[str, Any], slew: float | None) -> gym.Env:  # type: ignore[type-arg]
    env = gym.make(env_id, **kw)
    return env if slew is None or kw.get("control") == "passive" else SlewLimit(env, slew)


def _episode(env_id: str, kw: dict[str, Any], seed: int, model: Any | None,
             slew: float | None = None) -> dict[str, Any]:
    """One held-out episode: ``model`` (deterministic) or passive (``model`` None)."""
    kw = dict(kw)
    if model is None:
        kw["control"] = "passive"
    env = _make(env_id, kw, slew)
    obs, _ = env.reset(seed=seed)
    total, steps, info, term = 0.0, 0, {}, False
    while True:
        if model is None:
            act = np.zeros(env.action_space.shape, dtype=np.float32)
        else:
            act, _ = model.predict(obs, deterministic=True)
        obs, r, term, trunc, info = env.step(act)
        total += float(r)
        steps += 1
        if term or trunc:
            break
    env.close()
    return {"seed": seed, "ended": bool(term), "reason": str(info.get("termination_reason", "")),
            "steps": steps, "reward_per_step": total / steps,
            "rms_vertical_mm_s2": 1e3 * float(info["rms_acc_vertical"]),
            "rms_lateral_mm_s2": 1e3 * float(info["rms_acc_lateral"])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--algo", choices=ALGOS, required=True)
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--env-id", default=ENV_ID)
    ap.add_argument("--env", default='{"design": "A"}', help="gym.make keywords (JSON)")
    ap.add_argument("--config", default=None, help="the env's config override (JSON)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-seeds", type=int, default=2)
    ap.add_argument("--slew-kN-s", dest="slew", type=float, default=None,
                    help="rate-limited actions: the command's slew limit per actuator (kN/s)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if args.slew is not None and not args.slew > 0:
        ap.error("--slew-kN-s: must be a positive rate in kN/s")
    if args.steps < 1 or args.eval_seeds < 1:
        ap.error("--steps and --eval-seeds: must be >= 1")

    import stable_baselines3 as sb3
    import torch

    torch.set_num_threads(1)
    kw: dict[str, Any] = json.loads(args.env)
    if args.config:
        kw["config"] = json.loads(args.config)
    cls = getattr(sb3, args.algo.upper())
    env = _make(args.env_id, kw, args.slew)
    t0 = time.time()
    model = cls("MlpPolicy", env, seed=args.seed, verbose=0, device="cpu")
    model.learn(total_timesteps=args.steps)
    train_s = time.time() - t0
    # kept before the evaluation, so that a failure there does not lose the training
    out_path = Path(args.out)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    model.save(out_path.with_suffix(".sb3.zip"))
    seeds = [HELD_OUT_SEED0 + k for k in range(args.eval_seeds)]
    out = {"command": " ".join(["python", *sys.argv]), "algo": args.algo, "steps": args.steps,
           "env_id": args.env_id, "env": kw, "slew_kN_s": args.slew, "sb3": sb3.__version__,
           "train_wall_s": round(train_s, 1),
           "policy": [_episode(args.env_id, kw, s, model, args.slew) for s in seeds],
           "passive": [_episode(args.env_id, kw, s, None) for s in seeds]}
    for ax in ("vertical", "lateral"):
        p = np.mean([e[f"rms_{ax}_mm_s2"] for e in out["passive"]])
        q = np.mean([e[f"rms_{ax}_mm_s2"] for e in out["policy"]])
        out[f"rms_{ax}_over_passive"] = round(float(q / p), 3)
    out["episodes_ended"] = sum(e["ended"] for e in out["policy"])
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(path)
    print(json.dumps({k: out[k] for k in ("algo", "env", "train_wall_s", "episodes_ended",
                                          "rms_vertical_over_passive",
                                          "rms_lateral_over_passive")}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
