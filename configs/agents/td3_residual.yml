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
# rms_shaping (capsule-gym's key too; capsule_gym.control.shaping): training adds to the
# env's reward a term linear in each interval's mean square carbody acceleration, the
# quantity whose mean the benchmark's RMS is the root of; the env's per-interval logarithm
# alone pays for quiet intervals and misses the loud ones where the actuators saturate
# ("Why rms_shaping" below). The policy runs on, and is selected and judged by, the env's
# own reward and metrics. With rl_zoo3, delete this line too.
#
# scale 0.3: the actor commands at most 0.3 of the actuator range around the LQR, so that
# exploration stays near it. Runs (python agents/train_policies.py --designs D --algos
# td3_residual --preview-algo '' [--override KEY=VALUE] --out DIR --results DIR; runs are
# deterministic), each selected policy at 600 km/h on the learning-curve seeds 70000-70001,
# RMS vertical / lateral in mm/s^2, on `paper` and on `rough` (german-low); the LQR on the
# same episodes: A paper 0.60 / 0.28, rough 3.89 / 1.24; C paper 0.86 / 0.16, rough
# 5.04 / 1.43:
# - this file: A paper 0.305 / 0.154, rough 3.39 / 1.05; B 0.436 / 0.124, rough 3.88 /
#   0.97; C 0.481 / 0.099, rough 3.92 / 1.36;
# - without rms_shaping (--override rms_shaping=null; the policies shipped before it,
#   policies/<design> at commit e159188): A paper 0.185 / 0.069, rough 3.47 / 0.88; B
#   0.207 / 0.052, rough 3.74 / 0.95 (LQR 4.89 / 1.06); C 0.301 / 0.075, rough 4.01 / 1.44;
# - design C without rms_shaping, other settings, none better than 0.96 of the LQR's
#   lateral RMS on rough:
#   --seed 1: paper 0.260 / 0.054, rough 3.97 / 1.37; trained on irregularity [paper,
#   german-low] (--override 'env_kwargs={speed_kmh: [300.0, 900.0], irregularity: [paper,
#   german-low]}'): 0.802 / 0.101, rough 4.46 / 1.37 (300k steps: 4.45-4.52 / 1.38-1.43 at
#   70-130k); on german-low alone: rough 4.44-4.50 / 1.43-1.48 at 60-130k; gamma 0.95:
#   0.346 / 0.143, rough 3.84 / 1.52; scale 0.5 (--override "residual=dict(controller='lqr',
#   scale=0.5)"): 0.249 / 0.081, rough 3.68 / 1.51;
# - design A, early diagnostic runs (a separate script, 25k-step chunks): scale 1.0, with
#   the actor's output layer initialised to 0 or not: episodes end on `paper` (the actor
#   learns to cancel the LQR and float, as plain TD3 does) and rough stays at the LQR's
#   level (3.0-4.4 / 1.2-1.7 at 150k on the benchmark's seeds).
# Why rms_shaping: C's lateral RMS on rough stayed at the LQR's without it (python
# agents/diagnose_saturation.py --policy <the policy without rms_shaping>: design C,
# 600 km/h, german-low, seeds 80000-80009, used by no training, selection or benchmark;
# every ratio below is on these seeds). The LQR's lateral actuators are at the 0.3 kN limit
# in 8 % of the control intervals, and these carry 87 % of its lateral mean square. The
# policy without the shaping lowers the mean square of the other intervals by 38 % and
# raises that of the saturated ones by 12 %: 1.03x the LQR's lateral RMS, with a higher
# reward per step (0.814 against 0.791). The reward sums one logarithm per interval, a
# geometric mean over time, which pays for the quiet intervals; RMS is the arithmetic mean,
# which the loud ones set. Not a trade between the axes: with its LQR's lateral channels
# that policy keeps its vertical RMS (0.82x) and has the LQR's lateral RMS (1.001x). 100x
# the LQR's stroke weight (--lqr-weights 0.001:10) gives 0.92x its lateral RMS, at 2.8x its
# vertical. Runs with --override "rms_shaping=dict(weight=W, knee_m_s2=0.01)", each
# selected policy by diagnose_saturation.py --policy RUN/<D>_td3_residual_full/best
# [--irregularity paper], ratio to the LQR's RMS vertical / lateral on rough, then on
# paper; without the shaping: C 0.82 / 1.03, 0.35 / 0.47; A 0.83 / 0.74, 0.31 / 0.26; B
# 0.78 / 0.88, 0.25 / 0.26:
# - W 10 (this file): C seeds 0 and 1: 0.78 / 0.95, 0.56 / 0.59 and 0.80 / 0.96,
#   0.55 / 0.56; A: 0.84 / 0.85, 0.50 / 0.55; B: 0.80 / 0.91, 0.52 / 0.62;
# - trained on [paper, german-low] (--override 'env_kwargs={speed_kmh: [300.0, 900.0],
#   irregularity: [paper, german-low]}'), C: W 1: 0.79 / 0.98, 0.43 / 0.77; W 4: 0.76 /
#   0.95, 0.52 / 0.94; W 10 seeds 0, 1, 2: 0.78 / 0.96, 0.75 / 1.00, 0.75 / 0.98, paper
#   0.62 / 0.88, 0.48 / 1.05, 0.66 / 1.03; W 10, 400k steps: 0.76 / 0.97, 0.57 / 0.91;
#   W 10, net_arch [256, 256] (13 min): 0.76 / 0.94, 0.56 / 0.87; W 30: 0.75 / 0.98,
#   0.60 / 1.00; W 4, gamma 0.9: 0.80 / 0.99, 1.42 / 1.26; A, W 10: 0.79 / 0.90,
#   0.47 / 0.87; B, W 10: 0.75 / 0.93, 0.52 / 0.96; [paper, paper, paper, german-low],
#   W 10: C 0.81 / 0.96, 0.61 / 0.97, A 0.80 / 0.88, 0.50 / 0.80; german-low alone, W 10:
#   C 0.73 / 0.96, 0.73 / 1.11.
# On paper alone the shaping is not small: with W 10 the env's reward enters with weight
# 1/11, and from passive to the LQR (design A, agents/measure_rewards.py: 3.44 / 2.72
# against 0.60 / 0.28 mm/s^2, reward 0.752 against 0.933) the shaping term gains
# 10/11 x ((3.44^2 + 2.72^2) - (0.60^2 + 0.28^2)) / 2 / 10^2 = 0.085 per step, the env's
# reward (0.933 - 0.752) / 11 = 0.016. The policy gives up some of paper
# (0.56 of the LQR's RMS instead of 0.35 on C) and keeps rough's loud intervals down: on
# C their lateral mean square is 0.96x the LQR's (1.12x without the shaping), the quiet
# ones' 0.59x (0.62x). Rule set after the first
# two paper-and-rough W 10 seeds, before the rest: ship a setting only if two seeds of
# design C both reach below 0.97 of the LQR's lateral RMS on rough with paper's targets
# met; W 10 on paper alone is the one that passed. The LQR with a 3 kN limit reaches 0.56 mm/s^2
# laterally, against 1.51 with 0.3 kN (benchmark seeds), measured with:
#   python -c "
#   from capsule_gym.control.controllers import make_controller
#   from capsule_gym.control.evaluate import run_episodes
#   from capsule_gym.envs.settings import make_settings
#   for kn in (0.3, 3.0):
#       kw = dict(design='C', irregularity='german-low', speed_kmh=600.0, config={'env':
#                 {'actuator': {'vertical_force_max_kN': kn, 'lateral_force_max_kN': kn}}})
#       lqr = make_controller('lqr', make_settings(**kw))
#       ms = run_episodes(lqr.act, [900000 + k for k in range(5)], kw, reset=lqr.reset)
#       print(kn, sum(m.rms_acc_lateral for m in ms) / len(ms))"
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
  rms_shaping: "dict(weight=10.0, knee_m_s2=0.01)"
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    speed_kmh: [300.0, 900.0]
