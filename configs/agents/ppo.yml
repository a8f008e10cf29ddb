# rl_zoo3 format; see sac.yml.
CapsuleEDS-v0:
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_envs: 16
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.95
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
  env_kwargs:
    design: "A"
    speed_kmh: [300.0, 900.0]
    duration_s: 30.0    # as long as the benchmark's episodes: 10 s ones let the strokes drift unseen
    coil_ripple: false  # the ripple (0.3-0.9 kHz) does not reach the carbody; 10x cheaper
    # the LQR peaks at ~0.2 kN on the `paper` guideway: a 0.5 / 0.25 kN range lets
    # exploration stay near useful forces (random 2 kN forces swamp the comfort signal)
    config: {env: {actuator: {vertical_force_max_kN: 0.5, lateral_force_max_kN: 0.25}}}
