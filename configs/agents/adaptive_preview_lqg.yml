# rl_zoo3 format (top-level key the env id), read by `capsule-gym train --algo adaptive_preview_lqg`
# (capsule_gym/control/adaptive_training.py; rl_zoo3 itself does not run this recipe: it is
# no SB3 algorithm). The adaptive preview LQG (docs/adaptive.md; the preview LQG of
# preview_lqg's weights, on the sensors with preview): an identifier fitted on the
# training draws' sensor windows, a DAgger round, selection on the validation draws. A key
# left out takes the value below; an unknown key, a wrong type or a value out of range is
# refused before any work. The runs behind each value: docs/experiments.md, 2026-12-24
# ("the recipe", "What an identified vehicle costs"), 2026-12-24 (evening) and (night).
CapsuleEDS-v1:
  episodes: 4000               # identification-phase data episodes (train role); fewer misread the vehicle at 300 km/h (night)
  phase_duration_s: 6.0        # three 2 s windows per data episode ("the recipe")
  window_steps: 200            # 2 s at 100 Hz, the first design's step: beat 1 s and 3 s ("the recipe")
  refine_episodes: 600         # DAgger round (Ross et al. 2011), second identifier; fewer misread 300 km/h (night)
  duration_s: 15.0             # DAgger episodes: seven windows after the first design
  identify: nominal            # the nominal family until the first design: rode better than robust
  guideways: [paper, german-low]  # both benchmark guideways in turn: it reads a vehicle on either (evening)
  force_weight: 0.03           # lqg's 0.001 clips on varied vehicles; 0.03 rode better (evening)
  stroke_weight: 1.0           # lqg's 0.1 ends draws on an identified vehicle ("What an identified ...")
  speed_kmh: 600.0             # first half of the data and the validation: the benchmark's speed
  speed_range_kmh: [300.0, 900.0]  # second half of the data: the benchmark's speed range
  batch_episodes: 50           # episodes per vector env: the batch the guideways alternate by
  mlp_hidden: [256, 256]       # the ELU network candidate's widths ("the recipe")
  epochs: 60                   # the network's AdamW passes (identifier.fit_identifier's default)
  refined_windows: [1, 2, 4, 8]  # design again after these windows, on the mean estimate
  validation_draws: 20         # validate.vehicles of configs/seeds.yaml: all 20; fewer only in tests
  validation_duration_s: 30.0  # the benchmark's episode length (configs/env.yaml duration_s)
  rough_guideway: german-low   # validation_rough in meta.json, for the record: the benchmark's `rough`
