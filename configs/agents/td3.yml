# rl_zoo3 format; see ppo.yml. Default env arguments apart from the speed range.
#
# TD3 does not learn this task yet. Its deterministic actor runs into the tanh bounds within
# the first 10-20k steps and stays there (saturated forces, 12-40 mm/s^2 RMS, episodes end on
# a stroke limit). Tried on design A, 40-60k steps each, none better than passive on both
# axes: gamma 0.95 / 0.8 / 0.5, 4 gradient steps per env step, learning rate 1e-3 / 1e-4 /
# 3e-5 / linear from 3e-4 with batch 512, action noise 0.1 / 0.3, target policy noise 0.05,
# policy delay 4, 10k random warm-up steps, 256x256 networks, a 256x256 critic with a 64x64
# actor (each one: python agents/train_policies.py --designs A --algos td3 --preview-algo ''
# --timesteps 40000 --override KEY=VALUE ... --out runs/td3 --results runs/td3). SAC, with
# the same critic and gamma 0.8 (sac.yml), learns: its entropy term keeps the actor off the
# bounds.
CapsuleEDS-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 3e-4
  buffer_size: 200000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 4000
  noise_type: 'normal'
  noise_std: 0.05
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    speed_kmh: [300.0, 900.0]
