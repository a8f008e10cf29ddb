# Reward presets: fields that replace configs/env.yaml's reward section, e.g.
# gym.make("CapsuleEDS-v0", config={"env": {"reward": reward_preset("ranking")}}). docs/reward.md.
ranking:                       # ranks controllers like the benchmark's RMS (docs/reward.md, docs/experiments.md 2026-12-17)
  comfort_form: mean_square    # linear in the interval's mean square below the knee: an episode's sum ranks like its mean square
  acc_scale_m_s2: 5.0e-3       # the knee: 5 mm/s^2, above passive's paper RMS (3-3.5) and the controllers' rough RMS (2-4); 2 and below mis-rank rough
  force_weight: 0.0            # the benchmark does not score force: 0.5 (and 0.005) outweigh the comfort differences below the LQR's level
  stroke_weight: 20.0          # a stroke at its limit costs 20, as in env.yaml
  stroke_free_fraction: 0.5    # strokes below half their limit cost nothing (passive reaches 0.49 on rough): only comfort ranks controllers that stay clear of the limits
