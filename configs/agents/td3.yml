# rl_zoo3 format; see sac.yml.
CapsuleEDS-v0:
  n_timesteps: !!float 6e4
  policy: 'MlpPolicy'
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 1e-3
  buffer_size: 200000
  batch_size: 256
  gamma: 0.9
  tau: 0.01
  train_freq: 1
  gradient_steps: 2
  learning_starts: 2000
  noise_type: 'normal'
  noise_std: 0.05
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    design: "A"
    speed_kmh: [300.0, 900.0]
    duration_s: 30.0
    coil_ripple: false  # the ripple (0.3-0.9 kHz) does not reach the carbody; 10x cheaper
    # the LQR peaks at ~0.2 kN on the `paper` guideway: a 0.5 / 0.25 kN range lets
    # exploration stay near useful forces (random 2 kN forces swamp the comfort signal)
    config: {env: {actuator: {vertical_force_max_kN: 0.5, lateral_force_max_kN: 0.25}}}
