"""Classical ride-comfort controllers with one interface: observations in, actions out.

Each works on the single env (``obs`` of shape (d,)) and the vector env ((n, d)):

* :class:`PassiveController`: no force (the paper's baseline).
* ``skyhook``: :class:`~.skyhook.SkyhookController` (its own module).
* :class:`LQRController`: u = -K x, K from the physics core's linearisation (A, B) and a
  quadratic version of the environment's cost (floor-point accelerations, force and stroke
  penalties) by scipy's discrete Riccati solver; saturated by the env's [-1, 1] action
  bounds.
* :class:`PreviewLQRController`: H2 / LQ preview control (the standard in railway active
  suspension): the LQR's plant augmented with a delay line of the guideway input between
  the rearmost and the leading magnet, which the front bogie's gap sensors measure (the
  ``*_preview`` observations); the rear bogie meets that input one bogie spacing later.
  u = -K_x x - K_w w, both from one discrete Riccati equation.

Gains are not picked by hand: ``tools/regenerate/tune_classical.py`` tunes them on tuning seeds
(disjoint from the benchmark's held-out seeds) and writes ``configs/controllers.yaml``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from ..config import (
    ConfigError,
    check_nonnegative,
    check_positive,
    config_dir,
    from_dict,
    load_yaml,
)
from ..envs.params import ACTION_SIZE, force_limits_N
from ..envs.sensors import sense_matrices
from ..envs.settings import EnvSettings
from ..envs.task import LimitParams
from ..physics import core
from ..physics.linear import linearize, point_acc_rows, stroke_matrix
from ..physics.model import param_row
from ..physics.params import ModelConfig
from .estimation import LQGWeights, delay_line
from .skyhook import SkyhookGains

#: acceleration scale of the (L)QR cost: its ``force_weight`` and ``stroke_weight`` are
#: relative to (acceleration / 0.01 m/s^2)^2 (the LQR's cost is quadratic, the env's reward
#: has its own form, knee and caps: the weights are tuned, not copied from the reward)
LQR_ACC_REF_M_S2 = 0.01


class Controller(Protocol):
    """Observation (n, d) to action (n, 6) in [-1, 1]; ``reset`` at episode starts."""

    name: str

    def reset(self, n: int, mask: np.ndarray | None = None) -> None: ...

    def act(self, obs: np.ndarray) -> np.ndarray: ...


def _batched(obs: np.ndarray) -> tuple[np.ndarray, bool]:
    o = np.asarray(obs, dtype=np.float64)
    return (o[None, :], True) if o.ndim == 1 else (o, False)


class PassiveController:
    """No actuator force."""

    name = "passive"

    def __init__(self, settings: EnvSettings | None = None) -> None:
        self.n_act = ACTION_SIZE if settings is None else settings.action_size

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        return None

    def act(self, obs: np.ndarray) -> np.ndarray:
        o, single = _batched(obs)
        a = np.zeros((o.shape[0], self.n_act), dtype=np.float32)
        return a[0] if single else a


@dataclass(frozen=True)
class LQRWeights:
    """LQR cost weights of one design (``configs/controllers.yaml``)."""

    force_weight: float       # on (F / F_max)^2, relative to the env's reward weights
    stroke_weight: float      # on (stroke / limit)^2
    speeds_kmh: tuple[float, ...] = (300.0, 450.0, 600.0, 750.0, 900.0)
    tuned_rms_mm_s2: tuple[float, float] | None = None
    gap_vertical_weight: float = 0.0  # on the vertical magnet gaps' (gap / limit)^2
    gap_lateral_weight: float = 0.0   # on the lateral ones'

    def __post_init__(self) -> None:
        check_positive(self, "force_weight")
        check_nonnegative(self, "stroke_weight", "gap_vertical_weight", "gap_lateral_weight")
        if not self.speeds_kmh:
            raise ConfigError("speeds_kmh: needs at least one speed")


@dataclass(frozen=True)
class DesignGains:
    """The tuned classical controllers of one design."""

    skyhook: SkyhookGains
    lqr: LQRWeights
    #: weights of the preview LQR (``preview_lqr``); None: the LQR's
    preview_lqr: LQRWeights | None = None
    #: output feedback (:mod:`capsule_gym.control.lqg`): None: not tuned for this design
    lqg: LQGWeights | None = None
    preview_lqg: LQGWeights | None = None
    #: weights tuned against the vehicle variation (``tools/regenerate/tune_lqg.py``)
    robust_lqr: LQRWeights | None = None
    robust_lqg: LQGWeights | None = None
    robust_preview_lqg: LQGWeights | None = None


def _lqr_problem(settings: EnvSettings, speed_kmh: float, weights: LQRWeights
                 ) -> tuple[np.ndarray, ...]:
    """Discrete LQ problem of the LQR at ``speed_kmh``: (Ad, Bd, Qd, Rd, Nd, Ed) at the
    control rate, the state (x, applied forces f) when the actuator has a lag; ``Ed`` maps
    the guideway input (held over the step, columns of :attr:`LinearModel.E`) to it."""
    cfg = settings.model
    lin = linearize(cfg, speed_kmh)
    a_mat, b_mat = lin.A, lin.B
    rew = settings.env.reward
    lim = settings.env.limits
    pts = np.asarray(rew.floor_points_m, dtype=float)
    rows = [core.NQ + i for i in (core.ZC, core.YC, core.RC, core.PC, core.WC)]
    acc_x, acc_u = a_mat[rows], b_mat[rows]  # carbody accelerations (5) = acc_x x + acc_u u
    # floor-point accelerations, vertical and lateral of each point in turn
    w_vert, w_lat = point_acc_rows(pts)
    w_rows = np.empty((2 * len(pts), 5))
    w_rows[0::2] = np.sqrt(rew.vertical_weight) * w_vert
    w_rows[1::2] = np.sqrt(rew.lateral_weight) * w_lat
    w = w_rows / math.sqrt(len(pts)) / LQR_ACC_REF_M_S2
    c_mat, d_mat = w @ acc_x, w @ acc_u
    # strokes from the core's kinematics, normalised as in the reward's stroke penalty
    strokes = stroke_matrix(param_row(cfg, speed_kmh, coil_ripple=False))
    norm = np.array([1.0 / (lim.stroke_vertical_m * 2.0)] * 4
                    + [1.0 / (lim.stroke_lateral_m * math.sqrt(2.0))] * 2)
    s_mat = np.hstack([strokes * norm[:, None], np.zeros((6, core.NQ))])
    s_mat *= math.sqrt(0.5 * weights.stroke_weight)
    if weights.gap_vertical_weight > 0 or weights.gap_lateral_weight > 0:
        s_mat = np.vstack([s_mat, _gap_cost_rows(cfg, speed_kmh, lim, weights)])
    force_max = force_limits_N(settings.env)
    # augment with the actuator lag f' = (u - f) / tau: the accelerations depend on the
    # applied force f, the command u only reaches them through the lag
    tau = settings.env.actuator.tau_s
    nx, nu = a_mat.shape[0], b_mat.shape[1]
    e_mat = lin.E
    if tau > 0:
        a_aug = np.block([[a_mat, b_mat], [np.zeros((nu, nx)), -np.eye(nu) / tau]])
        b_aug = np.vstack([np.zeros((nx, nu)), np.eye(nu) / tau])
        e_aug = np.vstack([e_mat, np.zeros((nu, e_mat.shape[1]))])
        c_aug = np.hstack([c_mat, d_mat])
        s_aug = np.hstack([s_mat, np.zeros((s_mat.shape[0], nu))])
        q = c_aug.T @ c_aug + s_aug.T @ s_aug
        # the force penalty is on the applied force (as in the reward), plus a small one
        # on the command so that R is positive definite
        fpen = weights.force_weight / 6.0 * np.diag(1.0 / force_max ** 2)
        q[nx:, nx:] += fpen
        r_mat = 1e-3 * fpen
        n_mat = np.zeros((nx + nu, nu))
    else:
        a_aug, b_aug, e_aug = a_mat, b_mat, e_mat
        q = c_mat.T @ c_mat + s_mat.T @ s_mat
        r_mat = d_mat.T @ d_mat + weights.force_weight / 6.0 * np.diag(1.0 / force_max ** 2)
        n_mat = c_mat.T @ d_mat
    # discrete design at the control rate: the controller holds its command for one step
    dt = 1.0 / settings.control_hz
    ad, bde = _zoh(a_aug, np.hstack([b_aug, e_aug]), dt)
    bd, ed = bde[:, :nu], bde[:, nu:]
    return ad, bd, q * dt, r_mat * dt, n_mat * dt, ed


def _gap_cost_rows(cfg: ModelConfig, speed_kmh: float, lim: LimitParams,
                   weights: LQRWeights) -> np.ndarray:
    """Rows G (24, 30) of the LQR's magnet-gap cost |G x|^2: the 16 vertical and 8 lateral
    gaps off the positions (:func:`~capsule_gym.envs.sensors.sense_matrices`, the core's
    kinematics; the guideway's share is no state of the LQR's plant), each over its limit
    (``env.limits``): w_v mean_k (g_k / l_v)^2 / 2 + w_l mean_k (g_k / l_l)^2 / 2, the form
    of the stroke cost. Under ``guideway_relative`` the gain reads the positions relative
    to the guideway's mean under the magnets, so the cost is on the gaps' mean part."""
    cq, _ = sense_matrices(cfg, speed_kmh)
    nz, ny = 2 * core.NPOS, core.NPOS
    scale = np.array([math.sqrt(0.5 * weights.gap_vertical_weight / nz)
                      / lim.magnet_vertical_m] * nz
                     + [math.sqrt(0.5 * weights.gap_lateral_weight / ny)
                        / lim.magnet_lateral_m] * ny)
    return np.hstack([cq[:nz + ny] * scale[:, None], np.zeros((nz + ny, core.NQ))])


def _dare(ad: np.ndarray, bd: np.ndarray, q: np.ndarray, r_mat: np.ndarray,
          n_mat: np.ndarray) -> np.ndarray:
    """The stabilising solution of the discrete Riccati equation of the LQR problem.

    scipy's balancing can leave the QZ reordering too far from Schur form (a slow actuator
    lag, e.g. 4 Hz, beside the fast EDS modes); the unbalanced pencil solves the same
    equation. Neither succeeding is reported as a one-line :class:`ConfigError`.
    """
    try:
        return np.asarray(solve_discrete_are(ad, bd, q, r_mat, s=n_mat))
    except (ValueError, np.linalg.LinAlgError):
        pass
    try:
        return np.asarray(solve_discrete_are(ad, bd, q, r_mat, s=n_mat, balanced=False))
    except (ValueError, np.linalg.LinAlgError) as e:
        raise ConfigError(f"lqr: the Riccati equation of these settings has no solution "
                          f"scipy can find ({e}); allowed: settings whose linear model is "
                          "stabilisable, e.g. the actuator's bandwidth_hz of configs/env.yaml"
                          ) from None


def lqr_gain(settings: EnvSettings, speed_kmh: float, weights: LQRWeights) -> np.ndarray:
    """K (6 x 30, or 6 x 36 with the actuator lag) minimising a quadratic comfort cost plus
    ``weights`` at ``speed_kmh``.

    Cost: integral of sum_p (a_v,p^2 + a_l,p^2) / (P a_ref^2) + w_f |F / F_max|^2 / 6
    + w_s (|s_v / l_v|^2 / 4 + |s_l / l_l|^2 / 2) / 2, a_ref = ``LQR_ACC_REF_M_S2``, with
    the floor-point accelerations a = C x + D u read off the linearisation (so the cross
    term N = C' D enters the Riccati equation) and the strokes s = S x; with
    ``gap_vertical_weight`` or ``gap_lateral_weight`` the magnet gaps' term too
    (:func:`_gap_cost_rows`).
    """
    ad, bd, q, r_mat, n_mat, _ = _lqr_problem(settings, speed_kmh, weights)
    p = _dare(ad, bd, q, r_mat, n_mat)
    return np.linalg.solve(r_mat + bd.T @ p @ bd, bd.T @ p @ ad + n_mat.T)


def preview_line(settings: EnvSettings, speed_kmh: float) -> tuple[np.ndarray, np.ndarray]:
    """Delay line of the preview LQR at ``speed_kmh``: track offsets (m, from the vehicle
    centre) of its samples, one control step of travel apart, from the rearmost magnet to
    the leading one, and the matrix G (32 x 2L) giving the linear model's guideway input
    (z, dz/dt, y, dy/dt at the 8 magnet positions, :attr:`LinearModel.E`'s columns) from
    the line (L vertical samples, then L lateral ones) by linear interpolation."""
    # one line for the preview LQR and the Kalman filter's guideway model
    return delay_line(settings.model, speed_kmh, settings.control_hz)


def lqr_problem(settings: EnvSettings, speed_kmh: float, weights: LQRWeights
                ) -> tuple[np.ndarray, ...]:
    """The LQR's discrete LQ problem at ``speed_kmh``: (Ad, Bd, Qd, Rd, Nd, Ed), the cost
    per control step sum z' Qd z + u' Rd u + 2 z' Nd u (the cost of :func:`lqr_gain`) on
    z+ = Ad z + Bd u + Ed e (z: the 30 mechanical states and, with the actuator lag, the
    6 applied forces in N; e the guideway input held over the step). The MPC
    (:mod:`capsule_gym.control.mpc`) minimises the same cost."""
    return _lqr_problem(settings, speed_kmh, weights)


def preview_lqr_gain(settings: EnvSettings, speed_kmh: float, weights: LQRWeights
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Preview LQR at ``speed_kmh``: (K_x, K_w, line offsets) with u = -K_x z - K_w w.

    The LQR's discrete plant z+ = Ad z + Bd u + Ed G w is augmented with the delay line w
    of :func:`preview_line`: each step the vehicle travels one sample, so w+ = S w + e n,
    S the shift towards the rear and n the unknown input entering at the leading magnet
    (zero-mean, so it does not change the gain: certainty equivalence). The discrete
    Riccati equation of the augmented system (cost on z only) gives both gains, the
    standard LQ preview controller.
    """
    kx, kw, x, _, _ = preview_lqr_solution(settings, speed_kmh, weights)
    return kx, kw, x


def preview_lqr_solution(settings: EnvSettings, speed_kmh: float, weights: LQRWeights
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                    np.ndarray]:
    """:func:`preview_lqr_gain`'s (K_x, K_w, line offsets) and the Riccati solution's
    blocks (P_xx, P_xw): the cost to go of (z, w) is z' P_xx z + 2 z' P_xw w + w' P_ww w
    (the MPC's terminal cost, :mod:`capsule_gym.control.mpc`)."""
    ad, bd, q, r_mat, n_mat, ed = _lqr_problem(settings, speed_kmh, weights)
    x, g = preview_line(settings, speed_kmh)
    sw = line_shift(x.size)
    f = ed @ g
    # The augmented Riccati solution P = [[Pxx, Pxw], [Pwx, Pww]]: with no cost on w and w
    # not controllable, Pxx is the plain LQR's, and the xw block solves
    # Pxw = Ac' (Pxx F + Pxw S), Ac = Ad - Bd Kx; S is nilpotent (S^n = 0), so n sweeps of
    # this recursion from 0 give it exactly (QZ-based solvers fail on the singular S).
    n = x.size
    pxx = _dare(ad, bd, q, r_mat, n_mat)
    m = r_mat + bd.T @ pxx @ bd
    kx = np.linalg.solve(m, bd.T @ pxx @ ad + n_mat.T)
    ac_t = (ad - bd @ kx).T
    pxw = np.zeros((ad.shape[0], sw.shape[0]))
    for _ in range(n + 1):
        pxw = ac_t @ (pxx @ f + pxw @ sw)
    kw = np.linalg.solve(m, bd.T @ (pxx @ f + pxw @ sw))
    return kx, kw, x, pxx, pxw


def line_shift(n: int) -> np.ndarray:
    """S (2n x 2n): one step of travel of the guideway delay line (vertical samples, then
    lateral), each sample moved one place towards the rear, zero entering at the front."""
    shift = np.zeros((n, n))
    shift[np.arange(1, n), np.arange(n - 1)] = 1.0  # sample k moves to k + 1
    return np.kron(np.eye(2), shift)


def _zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation by the matrix exponential of [[A, B], [0, 0]]."""
    n, m = b.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n] = a * dt
    blk[:n, n:] = b * dt
    e = expm(blk)
    return e[:n, :n], e[:n, n:]


class LQRController:
    """Full-state LQR (needs ``observation="full"``); one gain per speed on a grid."""

    name = "lqr"

    def __init__(self, settings: EnvSettings, weights: LQRWeights) -> None:
        settings.sensors.require(f"controller {self.name}", full=True, preview=False)
        self.g = settings.sensors
        lo, hi = settings.speed_kmh
        grid = sorted({min(max(v, lo), hi) for v in weights.speeds_kmh} | {lo, hi})
        self.speeds = np.array(grid)
        self.gains = np.stack([lqr_gain(settings, v, weights) for v in grid])
        tau = settings.env.actuator.tau_s
        # per-step decay of the first-order actuator lag (exact for a held command)
        self.lag = math.exp(-self.g.dt / tau) if tau > 0 else 0.0
        self.f: np.ndarray | None = None

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        if self.f is None or mask is None or self.f.shape[0] != n:
            self.f = np.zeros((n, 6))
        else:
            self.f[mask] = 0.0

    def act(self, obs: np.ndarray) -> np.ndarray:
        o, single = _batched(obs)
        x = self.g.state(o)
        if self.f is None or self.f.shape[0] != o.shape[0]:
            self.reset(o.shape[0])
        assert self.f is not None
        k = np.abs(self.speeds[None, :] - self.g.speed_kmh(o)[:, None]).argmin(axis=1)
        gains = self.gains[k]
        if self.lag > 0:
            # applied forces: measured (the observation carries them) rather than modelled
            self.f = o[:, self.g.fields["actuator_force"]] * self.g.force_max
            z = np.concatenate([x, self.f], axis=1)
        else:
            z = x
        u = -np.einsum("nij,nj->ni", gains, z)
        a = np.clip(u / self.g.force_max, -1.0, 1.0)
        a32 = a.astype(np.float32)
        return a32[0] if single else a32


class PreviewLQRController:
    """LQ preview control (needs ``observation="full_preview"``): the LQR's state feedback
    plus feedforward of the guideway input ahead of the rear bogie and under the front one
    (:func:`preview_lqr_gain`), read from the preview the front bogie's gap sensors give.
    One gain per speed, designed for the speeds of ``settings`` (a range: a grid)."""

    name = "preview_lqr"

    def __init__(self, settings: EnvSettings, weights: LQRWeights) -> None:
        settings.sensors.require(f"controller {self.name}", full=True, preview=True)
        self.g = settings.sensors
        lo, hi = settings.speed_kmh
        self.speeds = np.array(sorted({min(max(v, lo), hi) for v in weights.speeds_kmh}
                                      | {lo, hi}))
        self.designs = [preview_lqr_gain(settings, float(v), weights) for v in self.speeds]
        self.preview_x = self.g.preview_x
        self.gap_scale = self.g.gap_scale
        self.lagged = settings.env.actuator.tau_s > 0

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        return None

    def act(self, obs: np.ndarray) -> np.ndarray:
        o, single = _batched(obs)
        x = self.g.state(o)
        if self.lagged:
            z = np.concatenate([x, o[:, self.g.fields["actuator_force"]] * self.g.force_max],
                               axis=1)
        else:
            z = x
        zp = o[:, self.g.fields["preview_vertical"]] * self.gap_scale
        yp = o[:, self.g.fields["preview_lateral"]] * self.gap_scale
        k = np.abs(self.speeds[None, :] - self.g.speed_kmh(o)[:, None]).argmin(axis=1)
        u = np.empty((o.shape[0], core.NU))
        for i in range(o.shape[0]):
            kx, kw, line_x = self.designs[k[i]]
            # the preview samples interpolated onto the delay line (np.interp wants
            # increasing abscissae: the line runs from the leading magnet backwards)
            w = np.concatenate([np.interp(line_x, self.preview_x, zp[i]),
                                np.interp(line_x, self.preview_x, yp[i])])
            u[i] = -kx @ z[i] - kw @ w
        a = np.clip(u / self.g.force_max, -1.0, 1.0).astype(np.float32)
        return a[0] if single else a


def load_gains(design: str, path: str | Path | None = None) -> DesignGains:
    """Tuned gains of ``design`` from ``configs/controllers.yaml``, validated."""
    data = load_yaml(path or config_dir() / "controllers.yaml")
    if design not in data:
        raise ConfigError(f"controllers.yaml: no gains for design {design!r}; run "
                          "tools/regenerate/tune_classical.py")
    return from_dict(DesignGains, data[design], f"controllers.{design}")
