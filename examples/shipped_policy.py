"""Load a shipped policy and run it: in your own loop, with SB3's ``evaluate_policy``, and
how to fine-tune it.

A shipped policy (``policies/<design>/``) is a network in safetensors plus JSON, loaded
without unpickling anything. :class:`~capsule_gym.control.policy.PolicyController` runs it
with ``act(obs)`` or SB3's ``predict(obs, state, episode_start, deterministic)``;
``policy_env_kwargs`` gives the env arguments it was trained with (actuators, observation
scaling) on the scenario you choose. Fine-tuning is ``capsule-gym train`` started from its
weights::

    capsule-gym train --algo td3 --design A --conf-file policies/A/config.yml \\
        --init-policy policies/A --timesteps 20000 --out runs/finetune_A

(``main(finetune_steps=...)`` below runs the same through the Python API.)

    python examples/shipped_policy.py
    python examples/shipped_policy.py --duration-s 1 --finetune-steps 0
"""

from __future__ import annotations

import argparse
import tempfile

import gymnasium as gym
import numpy as np
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecMonitor

import capsule_gym  # registers capsule_gym.ENV_ID, CapsuleEDS-v1
from capsule_gym.control.policy import PolicyController
from capsule_gym.control.policy_env import policy_env_kwargs
from capsule_gym.control.policy_format import shipped_policy_dir
from capsule_gym.envs.sb3 import make_sb3_vec_env


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--design", default="A")
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--finetune-steps", type=int, default=0,
                    help="also fine-tune for this many steps (0: skip)")
    args = ap.parse_args(argv)

    run = shipped_policy_dir() / args.design
    kw = policy_env_kwargs(run, speed_kmh=600.0, duration_s=args.duration_s)
    policy = PolicyController(run)

    # 1. your own loop on a single env
    env = gym.make(capsule_gym.ENV_ID, **kw)
    obs, info = env.reset(seed=900_000)
    policy.reset(1)
    total, done = 0.0, False
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, r, term, trunc, info = env.step(action)
        total += float(r)
        done = term or trunc
    env.close()
    rms = 1e3 * np.array([info["rms_acc_vertical_m_s2"], info["rms_acc_lateral_m_s2"]])
    print(f"policy {run.name}: episode reward {total:.1f}, carbody RMS vertical / lateral "
          f"{rms[0]:.3f} / {rms[1]:.3f} mm/s^2")

    # 2. SB3's evaluate_policy on the native vector env (the policy has predict())
    venv = VecMonitor(make_sb3_vec_env(num_envs=2, **kw))  # episode stats for evaluate_policy
    venv.seed(900_000)
    mean, std = evaluate_policy(policy, venv, n_eval_episodes=2, deterministic=True)
    print(f"evaluate_policy: episode reward {mean:.1f} +- {std:.1f}")
    out = {"loop_reward": total, "evaluate_policy_reward": float(mean)}

    # 3. fine-tuning: a new run that starts from the shipped actor and statistics
    if args.finetune_steps > 0:
        from capsule_gym.control.training import train

        with tempfile.TemporaryDirectory() as tmp:
            tuned = train(str(meta_algo(run)), args.design, tmp,
                          conf_file=run / "config.yml", init_policy=run,
                          timesteps=args.finetune_steps, progress_bar=False, select=False,
                          eval_freq=10**9, checkpoint_freq=10**9)
            out["finetuned_reward"] = float(evaluate_policy(
                PolicyController(tuned), venv, n_eval_episodes=2)[0])
            print(f"after {args.finetune_steps:,} fine-tuning steps: "
                  f"{out['finetuned_reward']:.1f}")
    venv.close()
    return out


def meta_algo(run: object) -> str:
    from capsule_gym.control.policy_env import read_meta

    return str(read_meta(run)["algo"])  # type: ignore[arg-type]


if __name__ == "__main__":
    main()
