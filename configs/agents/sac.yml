# rl_zoo3 format; see ppo.yml. Default env arguments apart from the speed range.
#
# gamma 0.8 (a horizon of ~5 control steps, 50 ms) is what makes SAC learn this task. The
# comfort cost of a step answers the force of that step and the next few (the actuator lag
# is 16 ms), and the stroke penalty grows with the stroke step by step, so a short horizon
# sees what matters; a long one adds a value level of ~0.75 / (1 - gamma) per step that
# buries the actions' effect in the critic's error. Measured on design A (deterministic
# policy, 600 km/h, seeds 70000-70001, RMS vertical / lateral in mm/s^2, passive 3.54 /
# 2.79), first with the former file's other settings (constant learning rate 3e-4, batch
# 256; reproduce one with: python agents/train_policies.py --designs A --algos sac
# --preview-algo '' --timesteps 40000 --override gamma=0.5 --override learning_rate=3e-4
# --override batch_size=256 --out runs/gamma --results runs/gamma):
# gamma 0.99 (the former file) 21.7 / 11.7 after 100k steps, worse than passive;
# gamma 0.95 13.3 / 8.2 at 60k; gamma 0.8 1.98 / 1.59 at 40k; gamma 0.5 2.22 / 1.71;
# gamma 0 2.79 / 2.13. At a constant learning rate the lateral channels later diverged
# (17.8 mm/s^2 at 140k): the linear decay and the larger batch keep the runs stable. With
# this file's other settings (--override gamma=0.9 alone), gamma 0.9 reached 1.68 / 1.29 at 50k and fell back to
# 3.83 / 2.96 at 130k; gamma 0.95 reached 3.11 / 1.96 at 50k and ended an episode from 100k
# (8.69 / 4.07 at 130k); gamma 0.8 stays at 1.5-2.7 / 0.9-1.5 from 50k to 150k.
CapsuleEDS-v0:
  n_timesteps: !!float 1.5e5
  policy: 'MlpPolicy'
  n_envs: 4
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: lin_3e-4
  buffer_size: 200000
  batch_size: 512
  gamma: 0.8
  tau: 0.005
  ent_coef: 'auto'
  target_entropy: -12.0  # 2 nats per actuator below SB3's default -6: small forces are the useful ones
  train_freq: 1
  gradient_steps: 1
  learning_starts: 4000
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    speed_kmh: [300.0, 900.0]
