# The paper's published numbers that the model is checked against (not model inputs).
fit_speed_kmh: 500.0          # Eqs. 19, 20, 34, 35 and Table 3 are at 500 km/h
traveling_body_mass_kg: 1350  # Section 3: frame 450 kg + two 450 kg magnets
guidance_offset_m: 0.02       # Table 3 guidance force is at 0.02 m lateral offset
table2_levitation_force_kN:   # Table 2: levitation force at y = 0, 500 km/h
  A: {"-0.03": 8.5539, "-0.04": 11.0692, "-0.05": 13.2920}
  B: {"-0.03": 10.5392, "-0.04": 13.5549, "-0.05": 16.2613}
  C: {"-0.03": 10.7192, "-0.04": 13.7655, "-0.05": 16.5397}
table3_kN:                    # Table 3: at the balance height (A -0.05 m, B/C -0.04 m)
  A: {levitation_mean: 13.2920, levitation_ripple: 0.7106, guidance_mean: 3.6324, guidance_ripple: 0.8271}
  B: {levitation_mean: 13.5549, levitation_ripple: 0.6150, guidance_mean: 2.7399, guidance_ripple: 0.0827}
  C: {levitation_mean: 13.7655, levitation_ripple: 0.4010, guidance_mean: 2.1630, guidance_ripple: 0.2331}
eq3_ripple_period_ms_at_500kmh: {A: 1.944, B: 2.916, C: 3.888}   # Eq. (3) text
table4_levitation_stiffness:  # Table 4, Eq. (6): k_zz = a_z exp(-b_z / v), a_z as printed (N/m), v in m/s
  A: {a_z: 264400, b_z: 14.22}
  B: {a_z: 366600, b_z: 8.99}
  C: {a_z: 367100, b_z: 6.66}
