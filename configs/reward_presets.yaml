# Reward presets: fields that replace configs/env.yaml's reward section, e.g.
# gym.make("CapsuleEDS-v0", config={"env": {"reward": reward_preset("ranking")}}). docs/reward.md.
ranking:                       # ranks controllers like the benchmark's RMS (docs/reward.md)
  comfort_form: mean_square    # linear in the mean square below the knee: sums rank like the RMS
  acc_scale_m_s2: 5.0e-3       # the knee, 5 mm/s^2: above passive's paper RMS; lower knees mis-rank rough
  force_weight: 0.0            # the benchmark scores no force; any weight outweighs small comfort gaps
  stroke_weight: 20.0          # a stroke at its limit costs 20, as in env.yaml
  stroke_free_fraction: 0.5    # strokes below half their limit are free: comfort alone ranks safe controllers
