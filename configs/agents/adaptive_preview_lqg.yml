# rl_zoo3 format (top-level key the env id), read by `capsule-gym train --algo adaptive_preview_lqg`
# (capsule_gym/control/adaptive_training.py; rl_zoo3 itself does not run this recipe: it is
# no SB3 algorithm). The adaptive preview LQG (docs/adaptive.md; the preview LQG of
# preview_lqg's weights, on the sensors with preview): an identifier fitted on the
# training draws' sensor windows, a DAgger round, selection on the validation draws. A key
# left out takes the value below; an unknown key, a wrong type or a value out of range is
# refused before any work. Runs and the reasons: docs/experiments.md, 2026-12-24, "the
# adaptive LQG: a learned identifier..." and "(later): the identifier reads the actuator's lag".
CapsuleEDS-v1:
  # training episodes of the identification phase's data (the train role's seeds); 2000 of
  # 6 s with the nominal identification phase rode best on the validation draws ("the recipe")
  episodes: 2000
  # episode length of that data, s: three 2 s windows per episode ("the recipe")
  phase_duration_s: 6.0
  # the identifier's window, control steps (2 s at 100 Hz), and so the first design's step:
  # with the DAgger round it rode better than 1 s or 3 s ("the recipe", window table)
  window_steps: 200
  # episodes of the DAgger round (Ross et al. 2011; 0: none): the adapted loop's windows
  # train the second identifier ("the recipe": the refined column)
  refine_episodes: 300
  # episode length of the DAgger round, s: 15 s gives seven windows after the first design
  duration_s: 15.0
  # the controller until the first design: nominal (the design family on the nominal
  # vehicle; it never ends a draw before 8.3 s at stroke weight 1) or robust (robust_lqg);
  # nominal rode better on the validation draws ("the recipe")
  identify: nominal
  # irregularity spectra of the data episodes, batch by batch in turn: the benchmark's
  # `paper` and `rough` ones, so that the identifier reads a vehicle on either (tools'
  # 2026-12-24 change; docs/experiments.md, "Why the adaptive rows end `rough` draws")
  guideways: [paper, german-low]
  # the design family's force weight (lqg's is 0.001, tuned for the nominal vehicle): on the
  # varied vehicles 0.03 clips less and rode better on the validation draws, at 1-3 % on the
  # nominal vehicle (docs/experiments.md, 2026-12-24, "the design family's force weight")
  force_weight: 0.03
  # the design family's stroke weight (lqg's is 0.1): with a vehicle identified to a few per
  # cent, 1.0 keeps most of the known vehicle's comfort and ends no draw ("What an identified
  # vehicle costs the LQG designed on it")
  stroke_weight: 1.0
  # speed of the first half of the data and of the validation, km/h: the benchmark's
  speed_kmh: 600.0
  # speed range of the second half of the data, km/h: the benchmark's speeds, so that the
  # identifier reads a vehicle at any of them (docs/adaptive.md)
  speed_range_kmh: [300.0, 900.0]
  # episodes run as one vector env: the batch the guideways alternate by
  batch_episodes: 50
  # the ELU network candidate's hidden widths ("the recipe": candidates ridge / (256, 256))
  mlp_hidden: [256, 256]
  # the network's training passes (AdamW, batches of 256; identifier.fit_identifier's default)
  epochs: 60
  # the refined controller designs again after this many windows, on the mean estimate
  # ("the recipe": designs after 1, 2, 4 and 8 windows)
  refined_windows: [1, 2, 4, 8]
  # validation draws used for the selection (validate.vehicles of configs/seeds.yaml, 20):
  # all of them; fewer only for quick tests
  validation_draws: 20
  # validation episode length, s: the benchmark's (configs/env.yaml duration_s)
  validation_duration_s: 30.0
  # guideway of the chosen one's second validation (`validation_rough` in meta.json: for
  # the record, it chooses nothing): the benchmark's `rough` scenario's
  rough_guideway: german-low
