# CapsuleEDS-v0: default arguments, actuators, reward, limits, observation scaling and sensor noise.
# Physics parameters are in designs.yaml, vehicle.yaml and simulation.yaml.
arguments:                     # the defaults of gym.make("CapsuleEDS-v0", ...): stated here only, read by the env, the vector env, passive runs, the benchmark and the CLI
  design: A                    # levitation-coil design of Table 1
  speed_kmh: 600.0             # the middle of the paper's 300-900 km/h; [lo, hi] draws per episode
  control: active              # six secondary actuators; passive = the paper's baseline
  irregularity: paper          # the preset calibrated to the paper's envelopes (irregularity.yaml)
  duration_s: 30.0             # episode / run length: the record length of the paper's Figs. 18-25 is not given; 30 s holds > 4 periods of the slowest mode (0.14 Hz)
  control_hz: 100.0            # control rate: 10x the actuator bandwidth and 13x the highest vehicle mode (7.5 Hz)
  coil_ripple: true            # the coil-passing ripple of Eqs. 18 and 33
  observation: full            # full state, or sensors
  variation: none              # the nominal vehicle; a preset of variation.yaml (realistic) or a spec draws one per episode
actuator:
  vertical_force_max_kN: 0.3   # per vertical secondary actuator. Sized to the task (measured, design A-C, 300-900 km/h, `paper` guideway): skyhook and the LQR peak at 0.07-0.17 kN (benchmark, held-out seeds), so 0.3 kN is >= 1.8x their need; uniform random actions then cost ~12-13x passive in mean square acceleration (~1.5x in the reward's cost; ~80x at the former 2 kN) and run 30 s episodes to the end. Below the 10-20 kN the literature quotes for full-size vehicles: the `rough` benchmark scenario is where this limit binds
  lateral_force_max_kN: 0.3    # per bogie lateral actuator; same reasoning (skyhook and LQR peak at 0.07-0.17 kN on `paper`)
  bandwidth_hz: 10.0           # first-order actuator lag, tau = 1 / (2 pi f); typical of electro-hydraulic / electromagnetic secondary actuators; 0 = ideal
reward:                        # per step: cost = w_v c(ms_v) + w_l c(ms_l) + w_f mean(min((F/F_max)^2, 1)) + w_s min(max((stroke/limit)^2), 1), 0 <= cost <= C_max; reward = 1 - cost / C_max (offset) or -cost / C_max (penalty). Env docstring: formula, proof that ending early never pays, measured per-step rewards
  comfort_form: log            # log: c = log(1 + min(ms, a_max^2) / a_ref^2): halving the RMS acceleration gains ~1.39 per axis at every level from passive (~5-6) down to the LQR (~1-2); rms: sqrt of the same ratio; quadratic: the ratio itself (the former form, flat below ~20 % of passive); mean_square: the ratio up to 1, 1 + ln(ratio) above (ranks like the RMS: docs/reward.md)
  acc_scale_m_s2: 2.0e-4       # a_ref: below it the comfort cost turns quadratic (flat): 0.2 mm/s^2 is about the best classical controller's RMS (LQR 0.2-0.9 mm/s^2 under `paper`), so a policy gains nothing by trading strokes for accelerations far below it
  acc_max_m_s2: 0.1            # a_max: the interval's mean square acceleration is capped at a_max^2 (7x uniform random actions' RMS, 3x `rough` passive), which bounds the per-step cost: c <= log(1 + 500^2) = 12.43
  vertical_weight: 1.0
  lateral_weight: 1.0
  iso_weighting: false         # true: ISO 2631-1 Wk (vertical) and Wd (lateral) weighting of the floor accelerations sampled at the control rate
  floor_points_m: [[0.0, 0.0, 0.0], [8.35, 0.0, 0.0], [-8.35, 0.0, 0.0]]  # (x, y, z) from the carbody centre of mass: the centre and above each bogie
  force_weight: 0.5            # w_f on the mean of min((applied force / max force)^2, 1) over the 6 actuators: small against the comfort terms (the LQR's forces cost ~0.02)
  stroke_weight: 20.0          # w_s on min(max over the six strokes of (stroke / limit)^2, 1): ~0.4 for passive (largest stroke ~0.14 of the limit), 20 at a limit. Cancelling the secondary stiffness (the carbody "floating") removes most of the acceleration, up to ~11 per step, until a stroke reaches its limit: this term makes the strokes pay for it as they grow, before the episode ends
  stroke_free_fraction: 0.0    # strokes up to this fraction of their limit cost nothing (0: the stroke term from zero; docs/reward.md)
  # measured reward per step (agents/measure_rewards.py: 600 km/h, `paper`, seeds 0-1, 30 s, design A / B / C): passive and zero action 0.752 / 0.746 / 0.748, uniform random 0.639 / 0.638 / 0.638, skyhook 0.886 / 0.878 / 0.877, LQR 0.933 / 0.927 / 0.930, preview LQR 0.995 / 0.993 / 0.993
  formulation: offset          # offset: reward = 1 - cost / C_max in [0, 1] (C_max = 2 x 12.43 + 0.5 + 20 = 45.36 by default), nothing on termination; penalty: reward = -cost / C_max, and -(steps left) on termination. Both: ending early never pays (the env docstring proves it)
limits:
  magnet_vertical_m: 0.03      # |magnet gap deviation| that ends an episode: below the force maximum (fold) for every design above ~300 km/h, so the magnets stay on the stable branch of Tables 6/9
  magnet_lateral_m: 0.04       # lateral: twice the 0.02 m at which Table 3 and the guidance fits were made
  stroke_vertical_m: 0.05      # secondary vertical stroke limit (air-spring travel)
  stroke_lateral_m: 0.05       # secondary lateral stroke limit (bump stops)
observation:
  clip: 10.0                   # scaled observations are clipped to +-clip (bounded Box)
  displacement_scale_m: 0.005
  rotation_scale_rad: 0.001
  velocity_scale_m_s: 0.05
  rotation_rate_scale_rad_s: 0.01
  acc_scale_m_s2: 0.02
  rotation_acc_scale_rad_s2: 0.005
  speed_scale_kmh: 1000.0
  gap_scale_m: 0.005           # sensors mode: magnet gap deviations
  stroke_scale_m: 0.005        # sensors mode: secondary strokes
sensors:
  accelerometer_noise_m_s2: 0.0005   # 1-sigma white noise per sample (typical MEMS/piezo accelerometer at 100 Hz)
  gap_noise_m: 0.0001                # 1-sigma, magnet gap sensors
  stroke_noise_m: 0.0001             # 1-sigma, secondary stroke (LVDT) sensors
