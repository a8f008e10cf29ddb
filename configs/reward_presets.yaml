# Reward presets: fields that replace configs/env.yaml's reward section, e.g.
# gym.make("CapsuleEDS-v1", config={"env": {"reward": reward_preset("v0")}}). docs/reward.md.
v0:                            # CapsuleEDS-v0's reward (the default until CapsuleEDS-v1): docs/reward.md
  comfort_form: log            # log(1 + ms / a_ref^2): equal gain per halving of the mean square
  comfort_knee_m_s2: 2.0e-4    # a_ref: about the LQR's RMS under `paper`; the cost is flat below (docs/reward.md)
  force_weight: 0.5            # w_f: small against the comfort terms (docs/reward.md)
  stroke_free_fraction: 0.0    # the stroke cost from zero stroke
