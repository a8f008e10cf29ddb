# The 15-DOF capsule (carbody + front and rear bogie). Values marked "Table 10" are the
# paper's; every other value is a modelling choice the paper does not publish
# (the paper leaves them open), with its reasoning on the same line.
carbody_mass_kg: 17060.0              # Table 10 m_c
bogie_mass_kg: 4759.0                 # Table 10 m_b
carbody_roll_inertia_kg_m2: 17100.0   # Table 10 I_theta_c (theta = roll: state order of Eq. 37)
carbody_pitch_inertia_kg_m2: 1090000.0  # Table 10 I_O_c
carbody_yaw_inertia_kg_m2: 1070000.0  # Table 10 I_phi_c
bogie_roll_inertia_kg_m2: 2495.0      # Table 10 I_theta_b
bogie_pitch_inertia_kg_m2: 283300.0   # Table 10 I_O_b
bogie_yaw_inertia_kg_m2: 283300.0     # Table 10 I_phi_b
secondary_vertical_stiffness_N_m: 18630.0   # Table 10 k_sv, per bogie, split over a left and a right unit (Sec. 6.1)
secondary_lateral_stiffness_N_m: 16670.0    # Table 10 k_sl, per bogie
secondary_vertical_damping_N_s_m: 1863.0    # Table 10 c_sv, per bogie (split like k_sv)
secondary_lateral_damping_N_s_m: 833.5      # Table 10 c_sl, per bogie
gravity_m_s2: 9.81                    # standard gravity; the paper's 9.8 is used only for the traveling-body weight (Section 3)
force_factor_per_side: 4.6            # Section 6.1: capsule force = 4.6 x traveling-body force, per bogie side (docs/parameters.md)
magnets_per_side: 4                   # Section 6.1 / Fig. 15: 8 magnets per bogie, 4 per side
bogie_spacing_m: 16.7                 # not given: the paper's ~0.2 s front/rear delay at 300 km/h (Section 6.2) x 83.3 m/s
magnet_x_m: [-2.025, -0.675, 0.675, 2.025]  # not given: a 1.35 m pitch (the SCMaglev MLX01 magnet-pole pitch), centred on the bogie
magnet_half_track_m: 1.4              # not given: the sidewall half-spacing of a ~2.8 m guideway
magnet_height_m: 0.0                  # not given: magnets at the bogie's CoM height, so guidance does not roll it
secondary_half_track_m: 1.0           # not given: lateral distance of the secondary units from the centreline
secondary_height_carbody_m: -1.0      # not given: secondary attachment 1.0 m below the carbody centre of mass
secondary_height_bogie_m: 0.3         # not given: secondary attachment 0.3 m above the bogie centre of mass
primary_damping_ratio_vertical: 0.05  # not given: weak EDS magnetic damping (paper ref. 20) of the bogie's bounce
primary_damping_ratio_lateral: 0.05   # not given: same reasoning, for the bogie's uncoupled lateral mode
anti_roll_stiffness_N_m_rad: 83680.0  # not given: half the carbody's overturning stiffness; with roll_gravity only (docs/parameters.md)
secondary_scale_front: [1.0, 1.0, 1.0, 1.0]  # front bogie's factors on k_sv, k_sl, c_sv, c_sl: Table 10 gives one value for both
secondary_scale_rear: [1.0, 1.0, 1.0, 1.0]   # rear bogie's factors, the same
