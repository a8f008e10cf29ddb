# Seed roles (capsule_gym/config.py seed_role): which episode seeds each kind of work may read.
# An episode seed draws the guideway (and, under a vehicle variation, the vehicle). Each entry
# is [first, count]. `test` overlaps no other role and `validate` neither `tune` nor `train`
# (tests/repo/test_seed_roles.py checks it, and that no code but the benchmark names the test
# seeds); tune and train may share guideways (both fit, neither judges). Work reads its role:
#   tune: gain tuning; train: training and the evaluation during it; validate: policy
#   selection, every tools/ study, `evaluate`'s default, sweeps; test: `capsule-gym benchmark`.
roles:
  tune:
    calibration: [0, 5]                # the paper guideway's calibration and the reproduction (seed 0 ships)
    guideway: [1000, 3]                # tools/regenerate/tune_classical.py and tune_lqg.py: nominal-vehicle gain tuning
    vehicles: [810000, 20]             # realistic draws: robust gain tuning and the sensor policies' training runs
  train:
    episodes: [0, 1000]                # training envs: env k of run seed s resets with seed s + k (training.py)
    eval: [50000, 10000]               # the evaluation env during training (EVAL_SEED0)
  validate:
    select: [60000, 10000]             # checkpoint selection after training (VALID_SEED0, select_best): a validation use
    curves: [70000, 2]                 # learning curves and the sensor policies' nominal check (train_policies.py)
    diagnosis: [80000, 100]            # tools/measure/diagnose_saturation.py
    guideway: [900000, 20]             # the nominal benchmark's seeds before issue 30: now the studies' held-out guideways
    vehicles: [910000, 20]             # the robust draws before issue 30: read by studies and the base choice, so validation
  test:                                # sealed: read by `capsule-gym benchmark` only (a range no file named before)
    guideway: [4700000, 20]            # the nominal scenarios' guideways (`paper`, `rough`): the first --seeds of them (default 5)
    vehicles: [4710000, 30]            # the `robust` scenario's draws: 30 per design, a tail of 6 (worst 20 %)
