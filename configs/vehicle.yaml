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
secondary_vertical_stiffness_N_m: 18630.0   # Table 10 k_sv, per bogie: "two secondary suspensions ... between the vehicle body and the bogie" (Sec. 6.1); split equally over a left and a right unit. Carbody bounce 0.23 Hz
secondary_lateral_stiffness_N_m: 16670.0    # Table 10 k_sl, per bogie
secondary_vertical_damping_N_s_m: 1863.0    # Table 10 c_sv, per bogie (split like k_sv)
secondary_lateral_damping_N_s_m: 833.5      # Table 10 c_sl, per bogie
gravity_m_s2: 9.81                    # standard gravity; the paper's 9.8 is used only for the traveling-body weight (Section 3)
force_factor_per_side: 4.6            # Section 6.1: capsule force = 4.6 x traveling-body force, read per bogie side (a side then carries 65.2 kN, 4.6 x 13.3 kN = 61 kN at the fit point; per bogie it could not levitate)
magnets_per_side: 4                   # Section 6.1 / Fig. 15: 8 magnets per bogie, 4 per side
bogie_spacing_m: 16.7                 # not given: the paper's ~0.2 s front/rear delay at 300 km/h (Section 6.2) implies 83.3 m/s x 0.2 s
magnet_x_m: [-2.025, -0.675, 0.675, 2.025]  # not given: 4 magnets at a 1.35 m pitch (the SCMaglev MLX01 magnet-pole pitch), centred on the bogie
magnet_half_track_m: 1.4              # not given: lateral distance of each magnet row from the centreline (sidewall half-spacing of a ~2.8 m guideway)
magnet_height_m: 0.0                  # not given: magnets at bogie centre-of-mass height (they are most of the bogie's mass), so guidance does not roll the bogie
secondary_half_track_m: 1.0           # not given: lateral distance of the secondary units from the centreline
secondary_height_carbody_m: -1.0      # not given: secondary attachment 1.0 m below the carbody centre of mass
secondary_height_bogie_m: 0.3         # not given: secondary attachment 0.3 m above the bogie centre of mass
primary_damping_ratio_vertical: 0.05  # not given by the paper: weak EDS magnetic damping (paper ref. 20); damping ratio of the bogie's uncoupled bounce on the magnets at the running height
primary_damping_ratio_lateral: 0.05   # not given: same reasoning, for the bogie's uncoupled lateral mode
anti_roll_stiffness_N_m_rad: 83680.0  # not given (Table 10 has no anti-roll bar); acts only with simulation.roll_gravity: true. Per bogie, between carbody and bogie roll: half the carbody's overturning stiffness m_c g h = 17060 x 9.81 x 1.0 = 167.4 kN m/rad, so with gravity on the carbody keeps the secondary's own roll stiffness (the paper's reading). Stability needs >= 67.4 kN m/rad (linearised, all designs, 300-900 km/h)
secondary_scale_front: [1.0, 1.0, 1.0, 1.0]  # front bogie's factors on k_sv, k_sl, c_sv, c_sl: Table 10 gives one value for both bogies (vehicle variation draws them apart)
secondary_scale_rear: [1.0, 1.0, 1.0, 1.0]   # rear bogie's factors, the same
