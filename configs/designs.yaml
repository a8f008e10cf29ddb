# Equivalent EDS model of the traveling body, per levitation-coil design.
# All numbers are the paper's ("Capsule Vehicle Dynamics Based on Levitation Coil Design...").
# Readings (docs/model.md):
#  - v in every exp(-d/v) is in m/s; the polynomials were fitted at v_fit = 500 km/h, so the
#    speed factor is exp(-d/v) / exp(-d/v_fit)  (Eqs. 8 vs Table 5: 327.1e3 exp(-14.22/138.9) = 295.3e3)
#  - polynomials are in the absolute vertical position z_abs from the coil null-flux centre
#  - force = stiffness * absolute offset: F_z = -k_l * z_abs, F_y = -k_g * y  (Eqs. 4, 5)
#  - design A's levitation ripple factor "2255" is a slipped decimal: 22.55 (matches Table 3)
# Stiffness polynomial form (N/m), Tables 6 and 9:
#   k = 1e3 * (p0 + p2 * z_abs^2) * (q0 + 1e4 * y^2) * speed_factor
# lev_*   : Table 6 k_l,yz (mean) ; lev_osc_*   : Table 6 k_l,yz,osc (ripple amplitude)
# guid_*  : Table 9 k_g,yz (mean) ; guid_osc_*  : Table 9 k_g,yz,osc (ripple amplitude)
A:
  pole_pitch_m: 0.270        # Table 1 / Table 5 tau_l
  coil_turns: 12             # Table 1
  fit_speed_kmh: 500.0       # Eqs. 19, 20, 34, 35: the z/y polynomials were fitted at 500 km/h
  l_v_m: 0.05                # Table 6 l_v (balance height below the coil centre)
  d_lev: 14.22               # Table 6 d (m/s)
  d_guid: 12.09              # Table 9 d (m/s)
  lev_p0: 5.40
  lev_p2: -195.4
  lev_q0: 54.42
  lev_osc_p0: 0.629
  lev_osc_p2: -7.696
  lev_osc_q0: 22.55          # printed "2255": slipped decimal point (Table 3 only fits 22.55)
  guid_p0: 0.279
  guid_p2: 191.9
  guid_q0: 230.8
  guid_osc_p0: 0.24
  guid_osc_p2: 53.64
  guid_osc_q0: 107.2
B:
  pole_pitch_m: 0.405
  coil_turns: 18
  fit_speed_kmh: 500.0       # Eqs. 19, 20, 34, 35: the z/y polynomials were fitted at 500 km/h
  l_v_m: 0.04
  d_lev: 8.99
  d_guid: 7.48
  lev_p0: 6.5
  lev_p2: -244.7
  lev_q0: 55.71
  lev_osc_p0: 1.01
  lev_osc_p2: -62.01
  lev_osc_q0: 16.63
  guid_p0: 0.201
  guid_p2: 217.9
  guid_q0: 239.2
  guid_osc_p0: 0.084
  guid_osc_p2: 73.44
  guid_osc_q0: 54.06         # Table 9; gives 0.23 kN ripple where Table 3 says 0.083 kN (source inconsistency)
C:
  pole_pitch_m: 0.540
  coil_turns: 24
  fit_speed_kmh: 500.0       # Eqs. 19, 20, 34, 35: the z/y polynomials were fitted at 500 km/h
  l_v_m: 0.04
  d_lev: 6.66
  d_guid: 5.60
  lev_p0: 6.1
  lev_p2: -223.3
  lev_q0: 60.21
  lev_osc_p0: 0.098
  lev_osc_p2: -3.336
  lev_osc_q0: 107.7
  guid_p0: 0.115
  guid_p2: 196.0
  guid_q0: 247.3
  guid_osc_p0: 0.02
  guid_osc_p2: 1.84
  guid_osc_q0: 510.26
