# Written by agents/tune_classical.py (procedure in its docstring): tuning seeds [1000, 1001, 1002], 600 km/h, 30 s, irregularity 'paper'.
# tuned_rms_mm_s2: [vertical, lateral] mean RMS carbody acceleration at the chosen gains.
A:
  skyhook:
    c_vertical_N_s_m: 512000.0
    c_lateral_N_s_m: 512000.0
    highpass_hz: 0.2
    cancel_passive: true
    tuned_rms_mm_s2:
    - 0.9378
    - 0.7118
  lqr:
    force_weight: 0.01
    stroke_weight: 0.1
    tuned_rms_mm_s2:
    - 0.3074
    - 0.3442
B:
  skyhook:
    c_vertical_N_s_m: 512000.0
    c_lateral_N_s_m: 512000.0
    highpass_hz: 0.2
    cancel_passive: true
    tuned_rms_mm_s2:
    - 1.04
    - 0.7529
  lqr:
    force_weight: 0.001
    stroke_weight: 0.1
    tuned_rms_mm_s2:
    - 0.4239
    - 0.2517
C:
  skyhook:
    c_vertical_N_s_m: 512000.0
    c_lateral_N_s_m: 512000.0
    highpass_hz: 0.2
    cancel_passive: true
    tuned_rms_mm_s2:
    - 1.0494
    - 0.7878
  lqr:
    force_weight: 0.001
    stroke_weight: 0.1
    tuned_rms_mm_s2:
    - 0.4337
    - 0.2006
