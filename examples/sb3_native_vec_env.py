"""Train SAC on the native batched vector env with Stable-Baselines3, then evaluate it.

``make_sb3_vec_env`` gives SB3 a ``VecEnv`` over the batched physics core (one compiled call
per step for all sub-environments), so no ``SubprocVecEnv`` is needed. The evaluation uses
SB3's own ``evaluate_policy`` on held-out seeds. Needs the ``train`` extra.

    python examples/sb3_native_vec_env.py                     # 20k steps, a few minutes
    python examples/sb3_native_vec_env.py --timesteps 2000 --duration-s 2   # a quick look
"""

from __future__ import annotations

import argparse

import torch
from stable_baselines3 import SAC
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from capsule_gym.envs.sb3 import make_sb3_vec_env


def main(argv: list[str] | None = None) -> float:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--timesteps", type=int, default=20_000)
    ap.add_argument("--num-envs", type=int, default=8)
    ap.add_argument("--duration-s", type=float, default=30.0, help="episode length in s")
    ap.add_argument("--design", default="A")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)  # a small MLP: one thread is fastest

    env_kwargs = {"design": args.design, "speed_kmh": [300.0, 900.0],  # a speed per episode
                  "duration_s": args.duration_s}
    venv = VecNormalize(make_sb3_vec_env(num_envs=args.num_envs, **env_kwargs),
                        norm_reward=False)
    venv.seed(0)
    model = SAC("MlpPolicy", venv, gamma=0.8, learning_starts=min(1000, args.timesteps // 2),
                batch_size=256, policy_kwargs={"net_arch": [64, 64]}, seed=0, device="cpu")
    model.learn(args.timesteps)

    # evaluation: held-out seeds, the training statistics frozen, the raw reward
    eval_env = VecNormalize(VecMonitor(make_sb3_vec_env(num_envs=2,
                                                        **{**env_kwargs, "speed_kmh": 600.0})),
                            training=False, norm_reward=False)
    eval_env.obs_rms = venv.obs_rms
    eval_env.seed(900_000)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=2, deterministic=True)
    print(f"SAC after {args.timesteps:,} steps: episode reward {mean:.1f} +- {std:.1f}")
    return float(mean)


if __name__ == "__main__":
    main()
