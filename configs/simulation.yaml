# Numerical and modelling switches of the physics core (not physical constants).
force_law: force            # "force": F = -k(z_abs) z_abs with coil-passing ripple force (default: the physics); "deviation": the paper's spring on the deviation from balance, gravity implicit
coil_ripple: true           # Eqs. 18 and 33 oscillating stiffness, sin(2 pi x / tau_l)
points_per_ripple_period: 16  # RK4 steps per ripple period tau_l / v (Eq. 3): 0.07 ms for A at 900 km/h
max_step_s: 0.001           # RK4 step cap with ripple off: the fastest body mode is below 10 Hz (see `capsule-gym modes`)
output_hz: 100.0            # sample rate of recorded histories (and the environment's default control rate)
profile_dx_m: 0.1           # irregularity sampling step; cubic Hermite in between (shortest FRA wavelength 1.524 m -> 15 points per wavelength)
irregularity_fade_in_m: 50.0  # raised-cosine fade-in of every run's guideway from the rear magnet's start: the capsule starts at rest at equilibrium and runs onto the irregularity instead of being dropped onto it
speed_kmh_max: 1000.0       # upper end of the fits' validity: the capsule system targets 1000 km/h (Introduction); beyond, the exp(-d/v) fits extrapolate
