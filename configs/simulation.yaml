# Numerical and modelling switches of the physics core (not physical constants).
force_law: force            # F = -k(z_abs) z_abs with the ripple; "deviation": the paper's spring (docs/parameters.md)
coil_ripple: true           # Eqs. 18 and 33 oscillating stiffness, sin(2 pi x / tau_l)
roll_gravity: false         # gravity's roll moments (model.pendulum_stiffness); false = the paper's Eq. 37 (docs/parameters.md)
points_per_ripple_period: 16  # RK4 steps per ripple period tau_l / v (Eq. 3): 0.07 ms for A at 900 km/h
ripple_integration: smooth  # "smooth": ripple-averaged RK4 plus its particular solution; "resolved" (docs/parameters.md)
max_step_s: 0.001           # RK4 step cap with ripple off: the fastest body mode is below 10 Hz (see `capsule-gym modes`)
output_hz: 100.0            # sample rate of recorded histories (and the environment's default control rate)
profile_dx_m: 0.1           # irregularity sampling step: 15 points per shortest FRA wavelength (docs/parameters.md)
irregularity_fade_in_m: 50.0  # raised-cosine fade-in: the capsule runs onto the irregularity from rest (docs/parameters.md)
speed_kmh_max: 1000.0       # the fits' validity: the system targets 1000 km/h (Introduction)
# Work bounds, checked before any allocation (docs/parameters.md):
max_substeps_per_interval: 100000  # ~600x the default's worst case (165); catches absurd rates and steps (docs/parameters.md)
max_substeps_per_run: 200000000    # ~400x a default 30 s episode (~5e5 substeps)
max_track_samples: 5000000         # 160 MB per vehicle: 30 min at 1000 km/h; catches duration_s 1e9
max_record_samples: 1000000        # ~400 MB per passive run: ~2.8 h at 100 Hz
