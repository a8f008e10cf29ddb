# Numerical and modelling switches of the physics core (not physical constants).
force_law: force            # "force": F = -k(z_abs) z_abs with coil-passing ripple force (default: the physics); "deviation": the paper's spring on the deviation from balance, gravity implicit
coil_ripple: true           # Eqs. 18 and 33 oscillating stiffness, sin(2 pi x / tau_l)
roll_gravity: false         # gravity's overturning (pendulum) moment in roll for the carbody and both bogies (model.pendulum_stiffness), with vehicle.anti_roll_stiffness_N_m_rad; false = the paper's linear model (Eq. 37), which has neither
points_per_ripple_period: 16  # RK4 steps per ripple period tau_l / v (Eq. 3): 0.07 ms for A at 900 km/h
ripple_integration: smooth  # coil ripple on: "smooth" = RK4 at max_step_s advances the ripple-averaged motion and the outputs add the ripple's mass-dominated particular solution (ripple 150-930 Hz at 300-900 km/h, far above every mode <= 7.5 Hz; core.advance), 10-15x cheaper; "resolved" = RK4 resolves the ripple period with points_per_ripple_period steps. on all nine paper runs smooth matches resolved within 1e-5 (RMS, peak) and 2e-4 (bogie ripple amplitude), tools/check/verify_ripple_integrator.py
max_step_s: 0.001           # RK4 step cap with ripple off: the fastest body mode is below 10 Hz (see `capsule-gym modes`)
output_hz: 100.0            # sample rate of recorded histories (and the environment's default control rate)
profile_dx_m: 0.1           # irregularity sampling step; cubic Hermite in between (shortest FRA wavelength 1.524 m -> 15 points per wavelength)
irregularity_fade_in_m: 50.0  # raised-cosine fade-in of every run's guideway from the rear magnet's start: the capsule starts at rest at equilibrium and runs onto the irregularity instead of being dropped onto it
speed_kmh_max: 1000.0       # upper end of the fits' validity: the capsule system targets 1000 km/h (Introduction); beyond, the exp(-d/v) fits extrapolate
# Work bounds: each run or episode states its cost before any allocation; beyond these a one-line error names the field (raise them here for a bigger machine)
max_substeps_per_interval: 100000  # RK4 substeps per control/output interval: ~600x the default's worst case (design A at 1000 km/h, 16 points per ripple period, 10 ms: 165); catches control_hz 0.01, max_step_s 1e-9, points_per_ripple_period 1e9
max_substeps_per_run: 200000000    # RK4 substeps per vehicle and episode/run: ~400x a default 30 s episode (~5e5), a few minutes of one core at ~1e6 substeps/s
max_track_samples: 5000000         # guideway samples per vehicle (4 float64 arrays, 160 MB): 30 min at 1000 km/h with profile_dx_m 0.1; catches duration_s 1e9 (terabytes)
max_record_samples: 1000000        # recorded output samples per passive run (state + accelerations, 51 float64 each: ~400 MB): ~2.8 h at 100 Hz
