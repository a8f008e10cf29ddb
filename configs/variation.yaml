# Vehicle variation (capsule_gym/envs/variation.py): how a vehicle differs from the nominal model.
# A spec maps a parameter to a range [lo, hi] (uniform per episode) or a number (fixed); relative
# parameters are fractions of the nominal value, absolute ones in the unit their name ends with.
presets:
  none: {}                                 # the nominal vehicle (Table 10 and configs/): the paper reproduction and the default env
  realistic:                               # the vehicles a controller must run on
    payload: [0.0, 0.30]                   # passengers and luggage on a small capsule, tare to full; inertias scale with it
    secondary_vertical_stiffness: [-0.25, 0.25]  # air-spring pressure, volume and temperature (Fu et al. 2020)
    secondary_lateral_stiffness: [-0.25, 0.25]   # air-spring lateral stiffness: same causes, same range
    secondary_vertical_damping: [-0.30, 0.30]    # damper (orifice) tolerance and temperature: +-20-30 %
    secondary_lateral_damping: [-0.30, 0.30]     # lateral dampers: same
    primary_damping_vertical: [-0.80, 1.00]      # EDS damping is weakly known (the paper gives none): ratio 0.01-0.10
    primary_damping_lateral: [-0.80, 1.00]       # same, lateral
    actuator_bandwidth_hz: [4.0, 20.0]     # secondary actuators: a few Hz to ~20 Hz (Bideleh et al. 2016)
    actuator_delay_s: [0.0, 0.010]         # computation and communication: up to one 100 Hz control interval
    accelerometer_noise: [-0.50, 1.00]     # 0.5-2x the nominal 1-sigma: sensor grade and mounting
    accelerometer_bias_m_s2: [-0.005, 0.005]     # +-0.5 mg per channel: a calibrated MEMS accelerometer's residual bias (bias stability 0.1-1 mg)
    gap_noise: [-0.50, 1.00]               # 0.5-2x the nominal gap sensor 1-sigma
    gap_bias_m: [-0.0005, 0.0005]          # +-0.5 mm per channel: calibration offset of an inductive / capacitive gap sensor
    stroke_noise: [-0.50, 1.00]            # 0.5-2x the nominal stroke (LVDT) 1-sigma
    stroke_bias_m: [-0.0005, 0.0005]       # +-0.5 mm per channel: LVDT zero offset after installation
  model:                                   # the model parameters of `realistic` only (no actuator or sensor variation)
    payload: [0.0, 0.30]                   # as realistic
    secondary_vertical_stiffness: [-0.25, 0.25]  # as realistic
    secondary_lateral_stiffness: [-0.25, 0.25]   # as realistic
    secondary_vertical_damping: [-0.30, 0.30]    # as realistic
    secondary_lateral_damping: [-0.30, 0.30]     # as realistic
    primary_damping_vertical: [-0.80, 1.00]      # as realistic
    primary_damping_lateral: [-0.80, 1.00]       # as realistic
# the seeds of the draws live in configs/seeds.yaml (roles tune, validate, test)
