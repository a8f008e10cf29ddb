# capsule-gym sweep: a grid of designs x training speeds x algorithms x seeds, each trial a
# training run (configs/agents/<algo>.yml with `overrides`) plus an evaluation on the
# benchmark's held-out seeds at `eval_speed_kmh`. A trial's cost: docs/training.md.
designs: [A, B, C]
speeds_kmh: [[300.0, 900.0]]   # training speed per trial: a number or a [lo, hi] range
algos: [ppo]
seeds: [0, 1]
timesteps: 200000
overrides: {}                  # hyperparameter overrides for every trial (rl_zoo3 keys)
eval_seeds: 5
eval_speed_kmh: 600.0
eval_duration_s: 30.0
cpus_per_trial: 1.0
