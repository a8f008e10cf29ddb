"""Model predictive control under the limits: ``mpc``, ``robust_mpc``, ``preview_mpc`` and
``robust_preview_mpc`` (docs/mpc.md).

Each is the LQG of :mod:`capsule_gym.control.lqg` (the same Kalman filter on the same
observation, the same weights of ``configs/controllers.yaml``) whose command is not
u = -K s_hat but the first move of a constrained linear-quadratic problem over a horizon of
N control steps (receding horizon; Rawlings, Mayne and Diehl, *Model Predictive Control:
Theory, Computation, and Design*, 2nd ed., 2017, ch. 1-2; Borrelli, Bemporad and Morari,
*Predictive Control for Linear and Hybrid Systems*, 2017, ch. 12-13):

    minimise  sum_{k<N} z_k' Q z_k + u_k' R u_k + 2 z_k' N u_k
              + z_N' P_xx z_N + 2 z_N' P_xw w_N + rho_1 sum e + rho_2 / 2 sum e^2
    subject to z_{k+1} = Ad z_k + Bd u_k (+ Ed G w_k with preview), w_{k+1} = S w_k,
              |u_k| <= F_max                                   (hard: the actuators),
              |stroke_k| <= (1 - margin) limit (1 + e_j),  |gap_k| likewise  (soft),
              e >= 0,

* (Ad, Bd, Q, R, N): the LQR's discrete problem (:func:`~capsule_gym.control.controllers.
  lqr_problem`), the LQG's own design model and cost; P_xx, P_xw: the (preview) LQR's
  Riccati solution, the exact cost to go of the unconstrained problem (P_xw = 0 without
  the guideway term). So where no constraint is active the first move is the LQG's
  u = -K s_hat whatever N (checked by tests/control/test_mpc.py against the Riccati gain).
* z_0, w_0: the filter's estimate of the plant and of the guideway delay line (the
  guideway-relative map of the LQG applied first when its weights ask for it); the line is
  the known disturbance over the horizon (``preview_mpc``: the preview LQG's model, the
  line shifting back one sample per step with nothing known entering at the front). The
  plain ``mpc`` (whose LQG ignores the guideway) predicts the vehicle without guideway
  input, as its LQR does, but reads its magnet gaps against the guideway under the
  magnets that the filter has estimated, shifted along the horizon in the same way.
* the strokes and gaps of :func:`~capsule_gym.envs.sensors.sense_matrices` (the
  env's own kinematics), each normalised by its limit less the margin, at every
  ``constraint_stride``-th step and the last (step 0 is the estimate: no move changes
  it); one slack e_j >= 0 per sensor channel over
  the horizon (fraction of the limit), so the problem is always feasible (an exact penalty:
  a large enough rho_1 keeps a feasible problem's solution the hard one's; Kerrigan and
  Maciejowski, "Soft constraints and exact penalty functions in model predictive control",
  UKACC Control 2000).

Condensed form (inputs and slacks are the only variables): the states are eliminated with
the prediction matrices, the inputs written as perturbations of the LQR's own command along
the predicted closed loop (:class:`MPCProblem`), so a problem of 6 M + 30 variables (M the
free moves; 6 more slacks when M < N) is solved with OSQP (Stellato,
Banjac, Goulart, Bemporad and Boyd, "OSQP: an operator splitting solver for quadratic
programs", Math. Prog. Comp. 12, 2020), its matrices fixed per design speed (factorised
once), only the linear cost and the bounds changing each step, warm-started from the
vehicle's previous solution (one QP per vehicle per step), with a fixed rho (no
refactorisation within a step) and a fixed iteration cap (a bounded time per step).
Settings: ``configs/mpc.yaml`` (:class:`MPCSettings`). A solve that does not report
``solved`` still acts on its last iterate (clipped to the force limits); a non-finite one
falls back to the LQG's command; :attr:`MPCController.status_counts` counts both.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from ..config import ConfigError, check_positive, check_range, config_dir, from_dict, load_yaml
from ..envs.sensors import sense_matrices
from ..envs.settings import EnvSettings
from ..physics import core
from .controllers import line_shift, lqr_problem, preview_lqr_solution
from .estimation import LQGWeights, delay_line
from .lqg import LQGController, guideway_relative_map, lqr_weights


@dataclass(frozen=True)
class MPCSettings:
    """The MPC's horizon, constraint margins, slack penalty and solver settings
    (``configs/mpc.yaml``, each with its reason there).

    Attributes
    ----------
    horizon_steps : int
        N, the prediction horizon in control steps (>= 1).
    control_moves : int
        M, the free moves (>= 1; at most N are used): the commands after them follow the
        LQR's gain, their force limit a soft constraint.
    constraint_stride : int
        The strokes and gaps are constrained at every ``constraint_stride``-th step of
        the horizon and at its last (>= 1).
    stroke_margin, gap_margin : float
        Share of the stroke (magnet gap) limit kept free: the soft constraint is at
        (1 - margin) limit, in [0, 1).
    slack_linear_weight, slack_quadratic_weight : float
        rho_1 and rho_2 of the slack penalty (per unit of slack, a fraction of the limit),
        in the LQR's cost units (:func:`~capsule_gym.control.controllers.lqr_problem`); > 0.
    hessian_floor : float
        Floor of the QP Hessian's eigenvalues, a share of its largest, in (0, 1].
    max_iter : int
        OSQP's iteration cap per step (>= 1): bounds a step's time.
    eps_abs, eps_rel : float
        OSQP's absolute and relative tolerances (> 0).
    rho : float
        OSQP's fixed ADMM step (> 0; ``adaptive_rho`` off).
    check_termination : int
        Iterations between OSQP's convergence checks (>= 1).
    """

    horizon_steps: int = 15
    control_moves: int = 15
    constraint_stride: int = 5
    stroke_margin: float = 0.1
    gap_margin: float = 0.1
    slack_linear_weight: float = 1.0
    slack_quadratic_weight: float = 10.0
    hessian_floor: float = 0.01
    max_iter: int = 200
    eps_abs: float = 1.0e-3
    eps_rel: float = 1.0e-3
    rho: float = 1.0
    check_termination: int = 5

    def __post_init__(self) -> None:
        for name, lo in (("horizon_steps", 1), ("max_iter", 1), ("check_termination", 1),
                         ("constraint_stride", 1), ("control_moves", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
                raise ConfigError(f"{name}: must be an integer >= {lo}, got {v!r}")
        check_range(self, "stroke_margin", 0.0, 1.0, hi_open=True)
        check_range(self, "gap_margin", 0.0, 1.0, hi_open=True)
        check_range(self, "hessian_floor", 0.0, 1.0, lo_open=True)
        check_positive(self, "slack_linear_weight", "slack_quadratic_weight", "eps_abs",
                       "eps_rel", "rho")


def load_mpc_settings(path: str | Path | None = None) -> MPCSettings:
    """The MPC settings of ``configs/mpc.yaml`` (or ``path``), validated."""
    data = load_yaml(path or config_dir() / "mpc.yaml")
    return from_dict(MPCSettings, data, "mpc")


#: OSQP's status values taken as solved (its own constant for "solved")
_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)


class MPCProblem:
    """The condensed QP of one design speed (module docstring) and its OSQP solver.

    The predictions are the closed loop of the (preview) LQR's gain plus a perturbation c_k
    of each of the first ``control_moves`` commands, u_k = -K zeta_k + c_k (c_k = 0 after
    them: the "closed-loop paradigm" of dual-mode MPC, Rossiter, *Model-Based Predictive
    Control: A Practical Approach*, 2003, ch. 8-9), a change of variables that leaves the
    cost the same; the QP's Hessian in c is assembled from the stacked cost and whitened by
    its Cholesky factor (c = T xi). Variables x = (xi, e): xi (6 M), e the slacks (30 for
    the strokes and gaps, 6 for the commands after the free moves).

    Parameters
    ----------
    settings : EnvSettings
        The nominal settings the LQG is designed on.
    speed_kmh : float
        The design speed (km/h).
    weights : LQGWeights
        The LQG's weights (their LQR part is the cost).
    feedforward : bool
        Whether the model carries the guideway (preview, or the LQG's guideway
        feedforward): the delay line drives the predicted vehicle and enters the cost.
    mpc : MPCSettings
        Horizon, margins, slack weights and the solver's settings.
    """

    def __init__(self, settings: EnvSettings, speed_kmh: float, weights: LQGWeights,
                 feedforward: bool, mpc: MPCSettings) -> None:
        self.mpc = mpc
        nh = mpc.horizon_steps
        nm = min(mpc.control_moves, nh)
        lw = lqr_weights(weights)
        ad, bd, q, r_mat, n_mat, ed = lqr_problem(settings, speed_kmh, lw)
        nz, nu = bd.shape
        line_x, g = delay_line(settings.model, speed_kmh, settings.control_hz)
        nw = 2 * line_x.size
        # the terminal cost: the (preview) LQR's Riccati solution (P_xx the plain LQR's)
        kx, kw, _, pxx, pxw = preview_lqr_solution(settings, speed_kmh, lw)
        f = ed @ g
        if not feedforward:  # the LQR's model: no guideway input, no cost or gain on it
            f, pxw, kw = np.zeros_like(f), np.zeros_like(pxw), np.zeros_like(kw)
        ns = nz + nw
        # augmented state zeta = (z, w): z+ = Ad z + F w + Bd u, w+ = S w
        a_aug = np.zeros((ns, ns))
        a_aug[:nz, :nz], a_aug[:nz, nz:] = ad, f
        a_aug[nz:, nz:] = line_shift(line_x.size)
        b_aug = np.vstack([bd, np.zeros((nw, nu))])
        k_aug = np.hstack([kx, kw])
        a_cl = a_aug - b_aug @ k_aug
        nc = nm * nu
        # zeta_k = Phi_k zeta0 + Gam_k c (closed loop), u_k = -K zeta_k + c_k
        phi = np.zeros(((nh + 1) * ns, ns))
        gam = np.zeros(((nh + 1) * ns, nc))
        phi[:ns] = np.eye(ns)
        for k in range(1, nh + 1):
            rows, prev = slice(k * ns, (k + 1) * ns), slice((k - 1) * ns, k * ns)
            phi[rows] = a_cl @ phi[prev]
            gam[rows] = a_cl @ gam[prev]
            if k <= nm:
                gam[rows, (k - 1) * nu:k * nu] = b_aug
        fu = np.zeros((nh * nu, ns))  # U = Fu zeta0 + Gu c
        gu = np.zeros((nh * nu, nc))
        gu[:nc] = np.eye(nc)
        for k in range(nh):
            fu[k * nu:(k + 1) * nu] = -k_aug @ phi[k * ns:(k + 1) * ns]
            gu[k * nu:(k + 1) * nu] -= k_aug @ gam[k * ns:(k + 1) * ns]
        # J = sum_k<N l(z_k, u_k) + zeta_N' P zeta_N, l the LQR's stage cost on z and u,
        # P the Riccati cost to go (P_ww left out: no move changes it); with
        # zeta_k = a_k + Gam_k c, u_k = b_k + Gu_k c (a = Phi zeta0, b = Fu zeta0):
        # J = c' H c + 2 c' (lin zeta0) + const
        term = np.zeros((ns, ns))
        term[:nz, :nz], term[:nz, nz:], term[nz:, :nz] = pxx, pxw, pxw.T
        gn, pn = gam[nh * ns:], phi[nh * ns:]
        hess = gn.T @ term @ gn
        lin = gn.T @ term @ pn
        for k in range(nh):
            gz, pz = gam[k * ns:k * ns + nz], phi[k * ns:k * ns + nz]
            gk, fk = gu[k * nu:(k + 1) * nu], fu[k * nu:(k + 1) * nu]
            qg, ng = q @ gz + n_mat @ gk, r_mat @ gk + n_mat.T @ gz
            hess += gz.T @ qg + gk.T @ ng
            lin += qg.T @ pz + ng.T @ fk
        hess = 0.5 * (hess + hess.T)
        # floor the Hessian's eigenvalues at hessian_floor of the largest: a penalty on
        # leaving the LQR's command along directions the cost barely sees (the warp of the
        # four vertical actuators moves no carbody DOF); the unconstrained minimiser c = 0
        # stays (lin is 0 there), the condition number is bounded for OSQP
        evals, evecs = np.linalg.eigh(hess)
        hess = (evecs * np.maximum(evals, mpc.hessian_floor * float(evals.max()))) @ evecs.T
        # whitening c = T xi, T = L^-T (hess = L L'): the QP's Hessian in xi is 2 I
        chol = np.linalg.cholesky(0.5 * (hess + hess.T))
        self.T = np.linalg.solve(chol.T, np.eye(nc))
        #: linear cost in xi per unit of zeta0: 2 T' lin (0 where the LQR is optimal)
        self.q_zeta = 2.0 * self.T.T @ lin
        self.force_max = settings.sensors.force_max
        #: commands (N) over the horizon: U = Uz zeta0 + Ux xi
        self.uz, self.ux = fu, gu @ self.T
        # soft constraints: strokes and gaps, normalised by their limits less the margins
        cq, ce = sense_matrices(settings.model, speed_kmh)
        lim = settings.env.limits
        self.limit_m = np.concatenate([
            np.full(2 * core.NPOS, lim.magnet_vertical_m * (1.0 - mpc.gap_margin)),
            np.full(core.NPOS, lim.magnet_lateral_m * (1.0 - mpc.gap_margin)),
            np.full(4, lim.stroke_vertical_m * (1.0 - mpc.stroke_margin)),
            np.full(2, lim.stroke_lateral_m * (1.0 - mpc.stroke_margin))])
        ny = self.limit_m.size
        c_out = np.zeros((ny, ns))
        c_out[:, :core.NQ] = cq
        c_out[:, nz:] = ce @ g
        c_out /= self.limit_m[:, None]
        # outputs at the constrained steps (every stride-th, and N), normalised (1 at the
        # soft limit): Y = Yz zeta0 + Yx xi; the commands after the free moves (soft, one
        # slack per actuator), normalised by the force limits
        self.steps = sorted(set(range(mpc.constraint_stride, nh + 1, mpc.constraint_stride))
                            | {nh})
        yz = [c_out @ phi[k * ns:(k + 1) * ns] for k in self.steps]
        yx = [c_out @ gam[k * ns:(k + 1) * ns] for k in self.steps]
        fmax = np.tile(self.force_max, nh)
        tail = slice(nc, nh * nu)
        yz.append(fu[tail] / fmax[tail, None])
        yx.append(gu[tail] / fmax[tail, None])
        self.yz, self.yx = np.vstack(yz), np.vstack(yx) @ self.T
        n_soft = ny + nu  # slacks: 30 outputs, 6 actuators
        pick = [np.arange(ny)] * len(self.steps) + [np.arange(ny, ny + nu)] * (nh - nm)
        which = np.concatenate(pick) if pick else np.zeros(0, dtype=int)
        m = which.size
        sel = sp.csc_matrix((np.ones(m), (np.arange(m), which)), shape=(m, n_soft))
        self.n_out, self.nh, self.nm, self.n_u, self.n_zeta = ny, nh, nm, nc, ns
        self.nz, self.nw = nz, nw
        yx_s = sp.csc_matrix(self.yx)
        a_mat = sp.vstack([
            sp.hstack([yx_s, -sel]),  # Y - e <= 1
            sp.hstack([yx_s, sel]),  # Y + e >= -1
            sp.hstack([sp.csc_matrix(self.ux[:nc] / fmax[:nc, None]),
                       sp.csc_matrix((nc, n_soft))]),  # |u| <= F_max on the free moves
            sp.hstack([sp.csc_matrix((n_soft, nc)), sp.eye(n_soft)]),  # e >= 0
        ], format="csc")
        p_mat = sp.block_diag([2.0 * sp.eye(nc), mpc.slack_quadratic_weight * sp.eye(n_soft)],
                              format="csc")
        self.q_slack = np.full(n_soft, mpc.slack_linear_weight)
        self.lower = np.concatenate([np.full(m, -np.inf), np.full(m, -1.0),
                                     np.full(nc, -1.0), np.zeros(n_soft)])
        self.upper = np.concatenate([np.full(m, 1.0), np.full(m, np.inf),
                                     np.full(nc, 1.0), np.full(n_soft, np.inf)])
        self.m_soft, self.fmax = m, fmax
        #: the duals of that optimum (OSQP's P x + q + A' y = 0): -rho_1 on e >= 0
        self.cold_y = np.zeros(a_mat.shape[0])
        self.cold_y[-n_soft:] = -mpc.slack_linear_weight
        self.n_var = nc + n_soft
        self.n_con = a_mat.shape[0]
        self.solver = osqp.OSQP()
        self.solver.setup(p_mat, np.zeros(self.n_var), a_mat, self.lower, self.upper,
                          verbose=False, warm_starting=True, polishing=False,
                          adaptive_rho=False, rho=mpc.rho, max_iter=mpc.max_iter,
                          eps_abs=mpc.eps_abs, eps_rel=mpc.eps_rel,
                          check_termination=mpc.check_termination)

    def zeta(self, z0: np.ndarray, w0: np.ndarray) -> np.ndarray:
        """The QP's initial state (plant estimate ``z0``, delay line ``w0``)."""
        return np.concatenate([z0, w0])

    def commands(self, zeta0: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The commands (N, 6) in N over the horizon of the solution ``x``."""
        return (self.uz @ zeta0 + self.ux @ x[:self.n_u]).reshape(self.nh, -1)

    def predicted_outputs(self, zeta0: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The gaps and strokes (K, 30) predicted at the constrained steps (:attr:`steps`)
        under the solution ``x``, each divided by its limit less the margin (1: the soft
        limit): the 16 vertical and 8 lateral gaps, the 4 vertical and 2 lateral
        strokes."""
        y = self.yz[:len(self.steps) * self.n_out] @ zeta0 \
            + self.yx[:len(self.steps) * self.n_out] @ x[:self.n_u]
        return y.reshape(len(self.steps), self.n_out)

    def slacks(self, x: np.ndarray) -> np.ndarray:
        """The slacks of the solution ``x``: 30 for the gaps and strokes (fractions of
        each limit less its margin), then 6 for the commands after the free moves."""
        return x[self.n_u:]

    def solve(self, zeta0: np.ndarray, warm: tuple[np.ndarray, np.ndarray] | None
              ) -> tuple[np.ndarray, Any]:
        """The QP at the estimate ``zeta0``, warm-started from ``warm`` (x, y) or cold;
        returns (x, OSQP's result)."""
        off = self.yz @ zeta0
        m, nc = self.m_soft, self.n_u
        lo, hi = self.lower.copy(), self.upper.copy()
        hi[:m] = 1.0 - off
        lo[m:2 * m] = -1.0 - off
        u_off = (self.uz[:nc] @ zeta0) / self.fmax[:nc]
        lo[2 * m:2 * m + nc] = -1.0 - u_off
        hi[2 * m:2 * m + nc] = 1.0 - u_off
        self.solver.update(q=np.concatenate([self.q_zeta @ zeta0, self.q_slack]), l=lo, u=hi)
        if warm is None:  # the optimum where nothing is active: x = 0, e >= 0 at rho_1
            self.solver.warm_start(x=np.zeros(self.n_var), y=self.cold_y)
        else:
            self.solver.warm_start(x=warm[0], y=warm[1])
        res = self.solver.solve(raise_error=False)
        return np.asarray(res.x), res


class MPCController(LQGController):
    """MPC on the LQG's Kalman estimate (needs ``observation="sensors"``; module
    docstring). ``mpc``: the settings (default ``configs/mpc.yaml``)."""

    name = "mpc"

    def __init__(self, settings: EnvSettings, weights: LQGWeights,
                 mpc: MPCSettings | None = None) -> None:
        self.mpc = load_mpc_settings() if mpc is None else mpc
        if not isinstance(self.mpc, MPCSettings):
            raise ConfigError(f"mpc: expected MPCSettings, got {type(mpc).__name__}")
        super().__init__(settings, weights)
        self.feedforward = self.preview or weights.guideway_feedforward
        self.problems: dict[int, MPCProblem] = {}
        self.relative = [guideway_relative_map(d.model, settings.model, float(v),
                                               settings.control_hz)
                         if weights.guideway_relative else None
                         for d, v in zip(self.designs, self.speeds, strict=True)]
        self.warm: list[tuple[np.ndarray, np.ndarray] | None] = []
        #: OSQP outcomes since construction: "solved", "not_solved" (inaccurate or at
        #: max_iter: acted on its last iterate), "fallback" (non-finite: the LQG's command)
        self.status_counts = {"solved": 0, "not_solved": 0, "fallback": 0}
        #: the last solve of each vehicle: (zeta0, x), for checks of its prediction
        self.last: list[tuple[np.ndarray, np.ndarray] | None] = []

    def problem(self, k: int) -> MPCProblem:
        """The QP of design speed ``k`` (built on first use)."""
        if k not in self.problems:
            self.problems[k] = MPCProblem(self.settings, float(self.speeds[k]), self.weights,
                                          self.feedforward, self.mpc)
        return self.problems[k]

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        """Forget the estimates and the warm starts (all, or the vehicles in ``mask``)."""
        super().reset(n, mask)
        if mask is None or len(self.warm) != n:
            self.warm = [None] * n
            self.last = [None] * n
        else:
            for i in np.nonzero(mask)[0]:
                self.warm[int(i)] = None

    def _command(self, i: int, post: np.ndarray) -> np.ndarray:
        k = int(self.which[i])  # the design speed: its QP and its guideway-relative map
        d = self.design_of(i)
        t = self.relative[k]
        s = post if t is None else t @ post
        m = d.model
        prob = self.problem(k)
        zeta0 = prob.zeta(s[:m.n_plant], s[m.line])
        x, res = prob.solve(zeta0, self.warm[i])
        if not np.all(np.isfinite(x)):
            self.status_counts["fallback"] += 1
            self.warm[i] = None
            return -d.K @ post
        key = "solved" if int(res.info.status_val) == _SOLVED else "not_solved"
        self.status_counts[key] += 1
        self.warm[i] = (x.copy(), np.asarray(res.y).copy())
        self.last[i] = (zeta0, x.copy())
        return np.clip(prob.commands(zeta0, x)[0], -prob.force_max, prob.force_max)


class PreviewMPCController(MPCController):
    """MPC with the guideway preview (needs ``observation="sensors_preview"``): the preview
    LQG's filter and model, the delay line a known disturbance over the horizon."""

    name = "preview_mpc"
    preview = True
