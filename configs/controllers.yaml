# Written by tools/regenerate/tune_classical.py (procedure in its docstring): tuning seeds [1000, 1001, 1002], 600 km/h, 30 s, irregularity 'paper'.
# tuned_rms_mm_s2: [vertical, lateral] mean RMS carbody acceleration at the chosen gains.
# preview_lqr: the preview LQR's weights (optional; absent = the LQR's).
A:
  skyhook:
    c_vertical_N_s_m: 256000.0
    c_lateral_N_s_m: 512000.0
    highpass_hz: 0.2
    cancel_passive: true
    tuned_rms_mm_s2:
    - 0.7833
    - 0.667
  lqr:
    force_weight: 0.001
    stroke_weight: 0.1
    tuned_rms_mm_s2:
    - 0.5889
    - 0.2773
  preview_lqr:
    force_weight: 0.001
    stroke_weight: 0.1
    tuned_rms_mm_s2:
    - 0.0593
    - 0.0276
B:
  skyhook:
    c_vertical_N_s_m: 256000.0
    c_lateral_N_s_m: 512000.0
    highpass_hz: 0.2
    cancel_passive: true
    tuned_rms_mm_s2:
    - 0.8359
    - 0.6935
  lqr:
    force_weight: 0.001
    stroke_weight: 0.1
    tuned_rms_mm_s2:
    - 0.8277
    - 0.2028
  preview_lqr:
    force_weight: 0.001
    stroke_weight: 0.1
    tuned_rms_mm_s2:
    - 0.0769
    - 0.0213
C:
  skyhook:
    c_vertical_N_s_m: 256000.0
    c_lateral_N_s_m: 512000.0
    highpass_hz: 0.2
    cancel_passive: true
    tuned_rms_mm_s2:
    - 0.8408
    - 0.7126
  lqr:
    force_weight: 0.001
    stroke_weight: 0.1
    tuned_rms_mm_s2:
    - 0.8488
    - 0.1611
  preview_lqr:
    force_weight: 0.001
    stroke_weight: 0.1
    tuned_rms_mm_s2:
    - 0.0792
    - 0.0182
