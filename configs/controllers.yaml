# Written by tools/regenerate/tune_classical.py (the procedure: its docstring)
# skyhook: realistic tuning draws, paper and german-low, 600 km/h, 30 s
# tuned_rms_mm_s2: [vertical, lateral] RMS at the tuning (docstring)
# preview_lqr: the preview LQR's weights (absent: the LQR's)
# lqg: lqr's weights; filter noise by nominal comfort; bias states if better (tune_lqg.py)
# preview_lqg: preview_lqr's weights; filter noise as lqg's (tune_lqg.py)
# robust_lqr: best worst tuning vehicle, stable at every corner (tune_lqg.py)
# robust_lqg: bias states, guideway-relative gain, realistic draws (tune_lqg.py --only bias)
# robust_preview_lqg: the robust search's weights, no bias states, with preview (tune_lqg.py)
# *_bias: realistic's sensor-bias ranges (variation.yaml) as 1-sigma, (hi - lo) / sqrt 12
A:
  skyhook:
    c_vertical_N_s_m: 64000.0
    c_lateral_N_s_m: 256000.0
    highpass_hz: 0.1
    cancel_passive: false
    velocity_estimate: complementary
    complementary_order: 3
    tuned_rms_mm_s2:
    - 3.1572
    - 1.0587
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
  lqg:
    force_weight: 0.001
    stroke_weight: 0.1
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 0.0
    guideway_relative: true
    accelerometer_bias_m_s2: 0.002886751345948129
    gap_bias_m: 0.0002886751345948129
    stroke_bias_m: 0.0002886751345948129
    tuned_rms_mm_s2:
    - 0.2314
    - 0.1346
  preview_lqg:
    force_weight: 0.001
    stroke_weight: 0.1
    model_acc_noise_m_s2: 0.001
    disturbance_force_N: 0.0
    tuned_rms_mm_s2:
    - 0.2053
    - 0.13
  robust_lqr:
    force_weight: 0.1
    stroke_weight: 30.0
    tuned_rms_mm_s2:
    - 0.9851
    - 0.6933
  robust_lqg:
    force_weight: 0.003
    stroke_weight: 30.0
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 1.0
    guideway_relative: true
    accelerometer_bias_m_s2: 0.002886751345948129
    gap_bias_m: 0.0002886751345948129
    stroke_bias_m: 0.0002886751345948129
    tuned_rms_mm_s2:
    - 3.9653
    - 1.867
  robust_preview_lqg:
    force_weight: 0.01
    stroke_weight: 30.0
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 1.0
B:
  skyhook:
    c_vertical_N_s_m: 128000.0
    c_lateral_N_s_m: 256000.0
    highpass_hz: 0.1
    cancel_passive: false
    velocity_estimate: complementary
    complementary_order: 3
    tuned_rms_mm_s2:
    - 2.3132
    - 1.3072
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
  lqg:
    force_weight: 0.001
    stroke_weight: 0.1
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 0.0
    guideway_relative: true
    accelerometer_bias_m_s2: 0.002886751345948129
    gap_bias_m: 0.0002886751345948129
    stroke_bias_m: 0.0002886751345948129
    tuned_rms_mm_s2:
    - 0.2233
    - 0.1422
  preview_lqg:
    force_weight: 0.001
    stroke_weight: 0.1
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 0.0
    tuned_rms_mm_s2:
    - 0.1943
    - 0.1495
  robust_lqr:
    force_weight: 0.01
    stroke_weight: 30.0
    tuned_rms_mm_s2:
    - 1.1807
    - 0.6551
  robust_lqg:
    force_weight: 0.003
    stroke_weight: 30.0
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 1.0
    guideway_relative: true
    accelerometer_bias_m_s2: 0.002886751345948129
    gap_bias_m: 0.0002886751345948129
    stroke_bias_m: 0.0002886751345948129
    tuned_rms_mm_s2:
    - 3.5634
    - 2.1026
  robust_preview_lqg:
    force_weight: 0.01
    stroke_weight: 30.0
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 1.0
C:
  skyhook:
    c_vertical_N_s_m: 256000.0
    c_lateral_N_s_m: 32000.0
    highpass_hz: 0.1
    cancel_passive: false
    velocity_estimate: complementary
    complementary_order: 3
    tuned_rms_mm_s2:
    - 1.5864
    - 2.848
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
  lqg:
    force_weight: 0.001
    stroke_weight: 0.1
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 0.0
    guideway_relative: true
    accelerometer_bias_m_s2: 0.002886751345948129
    gap_bias_m: 0.0002886751345948129
    stroke_bias_m: 0.0002886751345948129
    tuned_rms_mm_s2:
    - 0.2288
    - 0.1476
  preview_lqg:
    force_weight: 0.001
    stroke_weight: 0.1
    model_acc_noise_m_s2: 0.001
    disturbance_force_N: 0.0
    tuned_rms_mm_s2:
    - 0.2079
    - 0.1623
  robust_lqr:
    force_weight: 0.01
    stroke_weight: 30.0
    tuned_rms_mm_s2:
    - 1.2058
    - 0.653
  robust_lqg:
    force_weight: 0.03
    stroke_weight: 30.0
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 1.0
    guideway_relative: true
    accelerometer_bias_m_s2: 0.002886751345948129
    gap_bias_m: 0.0002886751345948129
    stroke_bias_m: 0.0002886751345948129
    tuned_rms_mm_s2:
    - 2.4734
    - 2.1888
  robust_preview_lqg:
    force_weight: 0.01
    stroke_weight: 30.0
    model_acc_noise_m_s2: 1.0e-05
    disturbance_force_N: 1.0
