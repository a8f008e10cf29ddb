# The MPC rows (mpc, robust_mpc, preview_mpc, robust_preview_mpc; capsule_gym/control/mpc.py, docs/mpc.md).
# Their weights are the LQG's (controllers.yaml); these are the horizon, constraints and solver.
horizon_steps: 15             # 0.15 s at 100 Hz: past the actuator lag (16 ms) and a period of the EDS modes (docs/mpc.md)
control_moves: 15             # free moves (the rest follow the LQR's gain); fewer took more OSQP iterations (docs/mpc.md)
constraint_stride: 5          # strokes and gaps checked at steps 5, 10, 15: a third of the rows (docs/mpc.md)
stroke_margin: 0.1            # constrain strokes at 90 % of the limit: room for the linear model's error (docs/mpc.md)
gap_margin: 0.1               # magnet gaps at 90 % of their limit, for the same reason
slack_linear_weight: 1.0      # exact-penalty weight per unit slack, in LQR cost units (docs/mpc.md)
slack_quadratic_weight: 10.0  # the slack's Hessian; 100x larger left rough steps unsolved (docs/mpc.md)
hessian_floor: 0.01           # eigenvalue floor of the QP's Hessian, share of its largest (docs/mpc.md)
max_iter: 200                 # OSQP's iteration cap: a bounded step time (results/mpc/timing.json)
eps_abs: 1.0e-3               # OSQP tolerances on the whitened QP; 1e-4 doubled the iterations (docs/mpc.md)
eps_rel: 1.0e-3
rho: 1.0                      # OSQP's ADMM step, fixed: no refactorising; 0.1 took 2x the iterations (docs/mpc.md)
check_termination: 5          # convergence checked every 5 iterations (OSQP's default 25 overruns the easy steps)
