CapsuleEDS-v1:
  n_timesteps: 200000.0
  policy: MlpPolicy
  n_envs: 4
  normalize: '{''norm_obs'': True, ''norm_reward'': False}'
  learning_rate: lin_3e-4
  buffer_size: 200000
  batch_size: 512
  gamma: 0.8
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  learning_starts: 4000
  noise_type: normal
  noise_std: 0.1
  action_l2: 1.0
  residual: dict(controller='lqr', scale=0.3)
  policy_kwargs: dict(net_arch=[64, 64])
  env_kwargs:
    speed_kmh:
    - 300.0
    - 900.0
    config:
      env:
        reward:
          comfort_knee_m_s2: 0.001
