# The MPC rows (mpc, robust_mpc, preview_mpc, robust_preview_mpc; capsule_gym/control/mpc.py, docs/mpc.md).
# Their weights are the LQG's (controllers.yaml); these are the horizon, constraints and solver.
horizon_steps: 15             # 0.15 s at 100 Hz: past the actuator lag (16 ms) and a period of the EDS modes (docs/mpc.md)
control_moves: 15             # free moves (the rest follow the LQR's gain); fewer took more OSQP iterations (docs/mpc.md)
constraint_stride: 5          # strokes and gaps checked at steps 5, 10, 15: a third of the rows, p99 step time 16 -> 13 ms (docs/mpc.md)
stroke_margin: 0.1            # constrain strokes at 90 % of the limit: room for the linear model's error (docs/mpc.md)
gap_margin: 0.1               # magnet gaps at 90 % of their limit, for the same reason
slack_linear_weight: 1.0      # exact-penalty weight per unit slack (LQR cost units): 1 % over costs 1 s at 1 mm/s^2 (docs/mpc.md)
slack_quadratic_weight: 10.0  # the slack's Hessian for OSQP; 100x larger weights left 1/3 of the rough steps unsolved at max_iter
hessian_floor: 0.01           # eigenvalue floor of the QP's Hessian (share of its largest): bounds its condition, c = 0 still optimal
max_iter: 200                 # OSQP's iteration cap: a bounded step time, 6 ms of one core at most (results/mpc/timing.json)
eps_abs: 1.0e-3               # OSQP tolerances on the whitened problem (unit: the LQR cost's square root); 1e-4 doubled the iterations
eps_rel: 1.0e-3
rho: 1.0                      # OSQP's ADMM step, fixed (no refactorising in a step, a solve depends on its warm start only); 0.1 took 2x the iterations
check_termination: 5          # convergence checked every 5 iterations (OSQP's default 25 overruns the easy steps)
