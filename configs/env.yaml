# CapsuleEDS-v1: default arguments, actuators, reward, limits, observation scaling and sensor noise.
# Physics parameters are in designs.yaml, vehicle.yaml and simulation.yaml.
arguments:                     # the defaults of gym.make("CapsuleEDS-v1"), kept equal to the env's signature by a test
  design: A                    # levitation-coil design of Table 1
  speed_kmh: 600.0             # the middle of the paper's 300-900 km/h; [lo, hi] draws per episode
  control: active              # six secondary actuators; passive = the paper's baseline
  irregularity: paper          # the preset calibrated to the paper's envelopes (irregularity.yaml)
  duration_s: 30.0             # episode length: > 4 periods of the slowest mode, 0.14 Hz (docs/env.md)
  control_hz: 100.0            # 10x the actuator bandwidth, 13x the highest vehicle mode (docs/env.md)
  coil_ripple: true            # the coil-passing ripple of Eqs. 18 and 33
  observation: full            # full, sensors, full_preview, sensors_preview or privileged (README)
  variation: none              # the nominal vehicle; a preset of variation.yaml draws one per episode
actuator:
  vertical_force_max_kN: 0.3   # per vertical actuator: ~2x skyhook's and the LQR's need (docs/env.md)
  lateral_force_max_kN: 0.3    # per bogie lateral actuator: as the vertical ones (docs/env.md)
  bandwidth_hz: 10.0           # first-order lag, tau = 1 / (2 pi f): electro-hydraulic actuators; 0 = ideal
reward:                        # per-step cost in [0, C_max], reward 1 - cost / C_max: formula and proof in docs/env.md
  comfort_form: mean_square    # linear in the mean square below the knee: sums rank like the RMS (docs/reward.md)
  comfort_knee_m_s2: 5.0e-3    # the reward's knee (formerly acc_scale_m_s2), above passive's paper RMS (docs/reward.md)
  acc_max_m_s2: 0.1            # a_max: caps the mean square, bounding c at 1 + ln(20^2) = 6.99 (docs/env.md)
  vertical_weight: 1.0
  lateral_weight: 1.0
  iso_weighting: false         # true: ISO 2631-1 Wk (vertical) / Wd (lateral) weighted floor accelerations
  floor_points_m: [[0.0, 0.0, 0.0], [8.35, 0.0, 0.0], [-8.35, 0.0, 0.0]]  # (x, y, z) from the carbody CoM: centre, above each bogie
  force_weight: 0.0            # w_f: the benchmark scores no force (docs/reward.md)
  stroke_weight: 20.0          # w_s: a stroke at its limit costs what floating gains (docs/env.md)
  stroke_free_fraction: 0.5    # strokes below half their limit are free: comfort ranks safe controllers (docs/reward.md)
  gap_weight: 0.0              # w_g: the stroke cost's form on the magnet gaps; 0 = off (docs/reward.md)
limits:
  magnet_vertical_m: 0.03      # below the force fold above ~300 km/h: Tables 6 and 9's stable branch
  magnet_lateral_m: 0.04       # twice the 0.02 m of Table 3's guidance fits
  stroke_vertical_m: 0.05      # secondary vertical stroke limit (air-spring travel)
  stroke_lateral_m: 0.05       # secondary lateral stroke limit (bump stops)
observation:
  clip: 10.0                   # scaled observations are clipped to +-clip (bounded Box)
  displacement_scale_m: 0.005
  rotation_scale_rad: 0.001
  velocity_scale_m_s: 0.05
  rotation_rate_scale_rad_s: 0.01
  acc_scale_m_s2: 0.02         # accelerations (accelerometer, carbody_acc); not the reward knee, comfort_knee_m_s2
  rotation_acc_scale_rad_s2: 0.005
  speed_scale_kmh: 1000.0
  gap_scale_m: 0.005           # sensors mode: magnet gap deviations
  stroke_scale_m: 0.005        # sensors mode: secondary strokes
sensors:
  accelerometer_noise_m_s2: 0.0005   # 1-sigma white noise per sample (typical MEMS/piezo accelerometer at 100 Hz)
  gap_noise_m: 0.0001                # 1-sigma, magnet gap sensors
  stroke_noise_m: 0.0001             # 1-sigma, secondary stroke (LVDT) sensors
