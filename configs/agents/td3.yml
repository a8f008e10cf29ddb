# rl_zoo3 format; see ppo.yml. Default env arguments apart from the speed range.
#
# action_l2 is capsule-gym's: the training code's TD3 (capsule_gym.control.td3.RegularisedTD3)
# is SB3's TD3 plus action_l2 x the mean square pre-tanh output of the actor in the actor's
# loss (Andrychowicz et al., Hindsight Experience Replay, 2017, appendix A). rl_zoo3 does not
# know the key: to run this file with rl_zoo3, delete that line, which gives SB3's TD3, and
# that does not learn this task (below).
#
# Why the penalty. SB3's TD3 as it is runs its deterministic actor into the tanh bounds
# within 10-20k steps and stays there (saturated forces, 12-40 mm/s^2 RMS, episodes end on
# a stroke limit): an action's effect on the reward is small against the critic's error,
# Adam follows that error at full step size to a bound, and at the bound the tanh passes no
# gradient back. The penalty's gradient grows with the pre-activation, so a saturated actor
# is pulled back. Measured on design A (deterministic policy, 600 km/h, seeds 70000-70001,
# RMS vertical / lateral in mm/s^2; passive 3.54 / 2.79, LQR 0.60 / 0.28), 40k steps with
# this file's other settings (reproduce one with: python agents/train_policies.py --designs A
# --algos td3 --preview-algo '' --timesteps 40000 --override action_l2=0.1 --out runs/td3
# --results runs/td3): action_l2 0 (SB3's TD3) 21.2 / 12.3 from 10k on, saturated; 0.01
# 6.8 / 12.6 and 0.1 7.6 / 6.7, both ending episodes; 1.0 1.45 / 1.28; 5.0 2.25 / 1.85. Over
# 150k steps (--timesteps 150000), 1.0 reached 0.35 / 0.43 at 70k and 0.20 / 0.13 at 150k;
# 0.3 was at 3.6 / 5.7 at 70k.
#
# On the `rough` benchmark guideway the LQR runs into the 0.3 kN limit; no policy trained so
# far learned to use that much force, whether trained on rough or not. Design A, the
# benchmark's held-out seeds at 600 km/h (rough: passive 19.4 / 10.0, LQR 3.67 / 1.22):
# - trained on `paper`, this file: 10.9 / 5.4 on rough, peak force 0.22 kN (150k steps:
#   12.1 / 5.1, peak 0.16 kN);
# - 150k steps on irregularity [paper, german-low]: 16.0 / 6.5 on rough, 1.05 / 0.48 on
#   paper; on german-low alone: 16.5 / 6.6, peak 0.12 kN; with action_l2 0.3 11.8 / 3.9,
#   peak 0.20 kN; with gamma 0.95 17.3 / 7.3, peak 0.10 kN; with action_l2 0.1 it ended the
#   learning-curve episodes from 10k steps on (each: --timesteps 150000 --override
#   'env_kwargs={speed_kmh: [300.0, 900.0], irregularity: german-low}', then capsule-gym
#   benchmark --designs A --speeds 600 --scenarios rough --policy-dir DIR, with the run's
#   best/ copied to DIR/A);
# - sac.yml on german-low alone: 11.0 / 3.3, peak 0.23 kN; ppo.yml: 17.2 / 7.0 (--algos sac
#   or ppo with the same --override, each file's own schedule).
# What beats the LQR on rough is this file's TD3 as a residual on the LQR, trained on `paper`
# alone: td3_residual.yml.
#
# Without the penalty, none of these variants learned (design A, 40-60k steps each, none
# better than passive on both axes): gamma 0.95 / 0.8 / 0.5, 4 gradient steps per env step,
# learning rate 1e-3 / 1e-4 / 3e-5 / linear from 3e-4 with batch 512, action noise 0.1 /
# 0.3, target policy noise 0.05, policy delay 4, 10k random warm-up steps, 256x256 networks,
# a 256x256 critic with a 64x64 actor, and this file's settings with action_l2 0. gamma 0.8
# with the linear learning rate and batch 512 are sac.yml's (short horizon, see there).
CapsuleEDS-v0:
  # 300k: the preview runs need them. Design C, full_preview: 0.23 / 0.17 after a 150k
  # schedule; on this one 0.10 / 0.13 at 200k and 0.07 / 0.06 at 290k (the preview LQR's
  # level: it is 0.08 / 0.02)
  n_timesteps: !!float 3e5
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
  policy_kwargs: "dict(net_arch=[64, 64])"
  env_kwargs:
    speed_kmh: [300.0, 900.0]
