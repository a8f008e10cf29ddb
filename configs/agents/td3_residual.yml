# rl_zoo3 format; see ppo.yml and td3.yml (whose settings these are). Default env arguments
# apart from the speed range.
#
# TD3 as a residual on the LQR: the env gets clip(a_LQR + scale x a_TD3, -1, 1), a_LQR the
# design's tuned full-state LQR (configs/controllers.yaml; the policy records its weights),
# a_TD3 the actor's action (capsule_gym.control.residual; Silver et al., Residual Policy
# Learning, 2018; Johannink et al., Residual Reinforcement Learning for Robot Control, ICRA
# 2019). `residual` is capsule-gym's key, like action_l2: rl_zoo3 does not know it (with
# rl_zoo3, delete both lines; that trains td3.yml's plain TD3 minus the penalty).
#
# Why. The discount that makes the comfort task learnable (gamma 0.8, ~5 control steps,
# td3.yml) sees the acceleration of the next steps, not a secondary stroke drifting over a
# guideway wavelength of seconds. On `paper` the strokes stay small, and plain TD3 lets the
# carbody "float" and beats the LQR 3x; on the benchmark's `rough` guideway (German low
# interference, wavelengths to 305 m, ~0.5 Hz at 600 km/h) the carbody must follow the long
# waves, and no plain policy came within 3x of the LQR (td3.yml lists them). The residual
# keeps the LQR's infinite horizon for the long waves and learns what its linear law does
# not know (the 0.3 kN limit, which the LQR meets on rough).
#
# scale 0.3: the actor commands at most 0.3 of the actuator range around the LQR, so that
# exploration stays near it. Diagnostic runs, design A, trained on `paper` (this file, seeds
# as in train_policies), evaluated at 600 km/h with the deterministic policy, RMS vertical /
# lateral in mm/s^2; rough: benchmark held-out seeds 900000-900002 (LQR 3.56 / 1.29),
# paper: seeds 70000-70001 (LQR 0.60 / 0.28):
# - scale 0.3: at 75k steps rough 2.78 / 1.06, paper 0.44 / 0.16;
# - scale 0.3, trained on irregularity [paper, german-low]: at 225k rough 2.91 / 1.03,
#   paper 0.30 / 0.10 (training on rough is not needed);
# - scale 1.0, the actor's output layer initialised to 0 or not: episodes end on `paper`
#   (the actor learns to cancel the LQR and float, as plain TD3 does) and rough stays at
#   the LQR's level (3.0-4.4 / 1.2-1.7 at 150k).
CapsuleEDS-v0:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: lin_3e-4
  buffer_size: 200000
  batch_size: 512
  gamma: 0.8
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 4000
  noise_type: 'normal'
  noise_std: 0.1
  action_l2: 1.0
  residual: "dict(controller='lqr', scale=0.3)"
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    speed_kmh: [300.0, 900.0]
