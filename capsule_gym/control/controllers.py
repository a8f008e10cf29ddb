"""Classical ride-comfort controllers with one interface: observations in, actions out.

Each works on the single env (``obs`` of shape (d,)) and the vector env ((n, d)):

* :class:`PassiveController`: no force (the paper's baseline).
* :class:`SkyhookController`: F = -c_sky * absolute carbody velocity at each actuator point
  (Karnopp's skyhook, as applied by Li and Goodall). In ``"full"`` mode the velocity is
  read from the state, in ``"sensors"`` mode it is estimated: by default
  (``velocity_estimate="complementary"``) a complementary filter of the integrated
  accelerometers (high frequencies) and the rate of the carbody's height above the guideway
  from the gap and stroke sensors (low frequencies), crossing over at ``highpass_hz``, so
  that a constant accelerometer bias leaves no steady velocity error
  (:func:`complementary_velocity_filter`); ``"leaky"``: the leaky integral of the
  accelerometers (a first-order high-pass at ``highpass_hz``, through which a bias b leaves
  a steady error b / (2 pi f_hp)).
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
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
from scipy.linalg import expm, solve_discrete_are
from scipy.signal import cont2discrete, tf2ss

from ..config import (
    ConfigError,
    check_nonnegative,
    check_positive,
    check_range,
    config_dir,
    from_dict,
    load_yaml,
)
from ..envs.decoder import ObservationDecoder
from ..envs.observation import has_preview, preview_offsets_m
from ..envs.settings import EnvSettings, force_limits_N
from ..physics import core
from ..physics.linear import linearize, stroke_matrix
from ..physics.model import param_row
from .estimation import LQGWeights, delay_line, sense_matrices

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
        self.n_act = 0 if settings is not None and settings.control == "passive" else 6

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        return None

    def act(self, obs: np.ndarray) -> np.ndarray:
        o, single = _batched(obs)
        a = np.zeros((o.shape[0], self.n_act), dtype=np.float32)
        return a[0] if single else a


#: how the skyhook estimates the absolute velocity from the ``sensors`` observation
VELOCITY_ESTIMATES: tuple[str, ...] = ("leaky", "complementary")
#: orders of the complementary filter (:func:`complementary_velocity_filter`)
COMPLEMENTARY_ORDERS: tuple[int, ...] = (2, 3)


def _is_order(order: Any) -> bool:
    """Whether ``order`` is one of :data:`COMPLEMENTARY_ORDERS` as an integer (not a
    bool, not a float such as 3.0)."""
    return (isinstance(order, numbers.Integral) and not isinstance(order, bool)
            and int(order) in COMPLEMENTARY_ORDERS)


#: observations that carry the full state (skyhook reads the velocities from it)
FULL_STATE_OBSERVATIONS: tuple[str, ...] = ("full", "full_preview")


@dataclass(frozen=True)
class SkyhookGains:
    """Skyhook gains of one design (``configs/controllers.yaml``).

    ``highpass_hz``: the crossover of the velocity estimate in ``sensors`` mode (Hz): the
    complementary filter's corner, or the leaky integrator's. ``velocity_estimate`` and
    ``complementary_order``: the estimator (module docstring,
    :func:`complementary_velocity_filter`).
    """

    c_vertical_N_s_m: float
    c_lateral_N_s_m: float
    highpass_hz: float = 0.1
    cancel_passive: bool = False
    #: share of the passive dampers' force that ``cancel_passive`` cancels, vertical and
    #: lateral (1: all of it; 0: the relative damper stays, as without ``cancel_passive``)
    cancel_vertical: float = 1.0
    cancel_lateral: float = 1.0
    velocity_estimate: Literal["leaky", "complementary"] = "complementary"
    complementary_order: int = 3
    #: RMS (vertical, lateral) the tuning measured at these gains, for the record
    tuned_rms_mm_s2: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        check_nonnegative(self, "c_vertical_N_s_m", "c_lateral_N_s_m")
        check_positive(self, "highpass_hz")
        check_range(self, "cancel_vertical", 0.0, 1.0)
        check_range(self, "cancel_lateral", 0.0, 1.0)
        if self.velocity_estimate not in VELOCITY_ESTIMATES:
            raise ConfigError(f"velocity_estimate: {self.velocity_estimate!r} is not allowed; "
                              "allowed values: " + ", ".join(map(repr, VELOCITY_ESTIMATES)))
        if not _is_order(self.complementary_order):
            raise ConfigError(f"complementary_order: {self.complementary_order!r} is not "
                              "allowed; allowed values: "
                              + ", ".join(map(str, COMPLEMENTARY_ORDERS)))


def complementary_velocity_filter(corner_hz: float, order: int
                                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Continuous state space (A, B, C, D) of the complementary velocity estimate of one
    channel: inputs (a, h), a the measured absolute acceleration (m/s^2), h the height of
    the point above the guideway (m); output the velocity estimate (m/s),

        v = H(s) a / s + (1 - H(s)) s h,   1 - H(s) = (w^n + n w^(n-1) s) / (s + w)^n,

    w = 2 pi ``corner_hz``, n = ``order`` (2 or 3). The two branches sum to one (a signal
    both sensors read exactly passes unchanged: Higgins, "A comparison of complementary and
    Kalman filtering", IEEE Trans. Aerospace and Electronic Systems 11, 1975). H has a
    double zero at s = 0, so a constant accelerometer bias b leaves no steady error (its
    response is b t e^(-w t) for n = 2, b (t + w t^2) e^(-w t) for n = 3); a constant
    gap or stroke offset neither (the low branch differentiates h). n = 2:
    H = s^2 / (s + w)^2, whose low branch passes the gap and stroke noise at high
    frequency with gain 2 w; n = 3: H = s^2 (s + 3 w) / (s + w)^3, the third-order
    complementary filter of baro-inertial altimeters (Widnall and Sinha, "Optimizing the
    gains of the baro-inertial vertical channel", J. Guidance and Control 3, 1980), whose
    low branch rolls off as 3 w^2 / s.

    Parameters
    ----------
    corner_hz : float
        The crossover frequency f of the two branches (Hz), w = 2 pi f.
    order : int
        The filter's order n, one of :data:`COMPLEMENTARY_ORDERS`.

    Returns
    -------
    a, b, c, d : ndarray
        The continuous state space, ``a`` (n, n), ``b`` (n, 2) for the inputs (a, h),
        ``c`` (1, n), ``d`` (1, 2).

    Raises
    ------
    ConfigError
        If ``order`` is not allowed.
    """
    if not _is_order(order):
        raise ConfigError(f"order: {order!r} is not allowed; allowed values: "
                          + ", ".join(map(str, COMPLEMENTARY_ORDERS)))
    w = 2.0 * math.pi * corner_hz
    den = np.poly(np.full(order, -w))  # (s + w)^n, highest power first
    low = np.zeros(order + 1)
    low[-1], low[-2] = w ** order, order * w ** (order - 1)  # w^n + n w^(n-1) s
    high = den - low  # s^2 (...): H's numerator
    num_a = np.concatenate([[0.0], high[:-1]])  # H / s
    num_h = np.concatenate([low[1:], [0.0]])  # (1 - H) s
    nums = np.vstack([num_a, num_h])
    if not nums[:, 0].any():
        nums = nums[:, 1:]  # both strictly proper: no leading zeros for tf2ss
    # one input to two outputs (tf2ss), transposed: the two-input, one-output filter
    a, b, c, d = tf2ss(nums, den)
    return a.T, c.T, b.T, d.T


class SkyhookController:
    """Skyhook damping at the actuator points (see module docstring).

    By default (``cancel_passive`` False) the actuator adds the skyhook force beside the
    passive secondary damper, F = -c_sky * v_abs. With ``cancel_passive`` it also supplies
    (a share ``cancel_vertical`` / ``cancel_lateral`` of) the passive damper's force with
    opposite sign, F = c_sec * stroke rate - c_sky * v_abs, so that the carbody sees the
    skyhook damper instead of the relative damper (the classical full-active skyhook);
    the passive damper otherwise keeps transmitting the bogies' motion to the carbody.
    The tuning chooses between the two (``tools/regenerate/tune_classical.py``).

    On the ``full`` and ``full_preview`` observations the law reads the velocities from
    the state; on the sensors observations it estimates them (``velocity_estimate``).

    The complementary estimate's height above the guideway at each actuator point is the
    weighted least-squares fit of the 15 positions to the gaps and strokes
    (:func:`~capsule_gym.control.estimation.sense_matrices`, weights the nominal sensor
    noise), read at the carbody's actuator points: the stroke plus the bogie's height above
    the guideway under its magnets. Its filter starts at its steady state for the first
    observation of an episode (the vehicle at rest before it), so a bias present from the
    start causes no transient either.
    """

    name = "skyhook"

    def __init__(self, settings: EnvSettings, gains: SkyhookGains) -> None:
        self.g = ObservationDecoder(settings)
        self.gains = gains
        self.c = np.array([gains.c_vertical_N_s_m] * 4 + [gains.c_lateral_N_s_m] * 2)
        veh = settings.model.vehicle
        # passive damper at each actuator point: half of c_sv per side, c_sl per bogie
        self.c_sec = np.array([0.5 * veh.secondary_vertical_damping_N_s_m] * 4
                              + [veh.secondary_lateral_damping_N_s_m] * 2)
        if not gains.cancel_passive:
            self.c_sec = np.zeros(6)
        elif gains.cancel_vertical != 1.0 or gains.cancel_lateral != 1.0:
            self.c_sec = self.c_sec * np.array([gains.cancel_vertical] * 4
                                               + [gains.cancel_lateral] * 2)
        self.v: np.ndarray | None = None
        self.stroke_prev: np.ndarray | None = None
        # leaky integrator v' = a - w_hp v, discretised exactly at the control step
        self.decay = math.exp(-2 * math.pi * gains.highpass_hz * self.g.dt)
        op = settings.env.observation
        self.stroke_scale = op.stroke_scale_m
        # "full" and "full_preview" carry the state: the law reads its velocities
        self.full_state = self.g.obs_mode in FULL_STATE_OBSERVATIONS
        self.complementary = (not self.full_state
                              and gains.velocity_estimate == "complementary")
        if self.complementary:
            a, b, c, d = complementary_velocity_filter(gains.highpass_hz,
                                                       gains.complementary_order)
            ad, bd, cd, dd, _ = cont2discrete((a, b, c, d), self.g.dt, method="zoh")
            self.f_a, self.f_b = np.asarray(ad), np.asarray(bd)
            self.f_c, self.f_d = np.asarray(cd)[0], np.asarray(dd)[0]
            # steady state x = (I - Ad)^-1 Bd u of a constant input u
            self.f_ss = np.linalg.solve(np.eye(ad.shape[0]) - self.f_a, self.f_b)
            self.height, self.height_index, self.height_scale = _height_above_guideway(
                settings)

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        """Start new episodes: the velocity estimates and filter states of all ``n``
        vehicles, or only of those where ``mask`` (bool, (n,)) is set.

        Parameters
        ----------
        n : int
            Number of vehicles of the batch.
        mask : ndarray of bool, optional
            The vehicles whose episode starts; None: all of them (and a new batch size).
        """
        if self.v is None or mask is None or self.v.shape[0] != n:
            self.v = np.zeros((n, 6))
            self.stroke_prev = None
            self.x: np.ndarray | None = None
        else:
            self.v[mask] = 0.0
            if self.stroke_prev is not None:
                self.stroke_prev[mask] = np.nan
            if self.x is not None:
                self.x[mask] = np.nan

    def _complementary(self, o: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """Velocity estimates (n, 6) of one step (:func:`complementary_velocity_filter`)."""
        h = (o[:, self.height_index] * self.height_scale) @ self.height.T
        u = np.stack([acc, h], axis=-1)  # (n, 6, 2)
        start = u @ self.f_ss.T  # steady state of each channel under this input
        if self.x is None or self.x.shape[0] != o.shape[0]:
            self.x = start
        x = np.where(np.isnan(self.x), start, self.x)
        # the measurement is held over the interval it ends: the state at its end
        self.x = x @ self.f_a.T + u @ self.f_b.T
        return self.x @ self.f_c + u @ self.f_d

    def act(self, obs: np.ndarray) -> np.ndarray:
        o, single = _batched(obs)
        if self.full_state:
            x = self.g.state(o)
            v = self.g.point_velocity(x)
            rel = self.g.stroke_rate(x)
        else:
            if self.v is None or self.v.shape[0] != o.shape[0]:
                self.reset(o.shape[0])
            assert self.v is not None
            acc = o[:, self.g.fields["accelerometer"]] * self.g.acc_scale  # at actuator points
            if self.complementary:
                self.v = self._complementary(o, acc)
            else:
                self.v = self.decay * self.v + acc * self.g.dt
            v = self.v
            stroke = o[:, self.g.fields["stroke"]] * self.stroke_scale
            if self.stroke_prev is None:
                self.stroke_prev = stroke.copy()
            prev = np.where(np.isnan(self.stroke_prev), stroke, self.stroke_prev)
            rel = (stroke - prev) / self.g.dt
            self.stroke_prev = stroke.copy()
        f = self.c_sec * rel - self.c * v
        a = np.clip(f / self.g.force_max, -1.0, 1.0).astype(np.float32)
        return a[0] if single else a


def _height_above_guideway(settings: EnvSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, index, scale): the heights (m, 6) of the carbody's actuator points above the
    guideway under the magnets, M @ (obs[index] * scale), from the 24 gaps and 6 strokes:
    the weighted least-squares positions q = (Cq' W Cq)^-1 Cq' W y (Cq the core's sensor
    kinematics, W the inverse nominal noise variances) at the carbody's actuator points
    (the accelerometers' points)."""
    cq, _ = sense_matrices(settings.model, settings.speed_kmh[0])
    sen, op = settings.env.sensors, settings.env.observation
    dec = ObservationDecoder(settings)
    st = dec.fields
    fields = (("gap_vertical", sen.gap_noise_m, op.gap_scale_m),
              ("gap_lateral", sen.gap_noise_m, op.gap_scale_m),
              ("stroke", sen.stroke_noise_m, op.stroke_scale_m))
    index = np.concatenate([np.arange(st[f].start, st[f].stop) for f, _, _ in fields])
    scale = np.concatenate([np.full(st[f].stop - st[f].start, sc) for f, _, sc in fields])
    # noise-free sensors: equal weights (1 mm as a nominal 1-sigma)
    sigma = np.concatenate([np.full(st[f].stop - st[f].start, sg if sg > 0 else 1e-3)
                            for f, sg, _ in fields])
    if cq.shape[0] != index.size:
        raise ConfigError("observation: the sensors field sizes do not match the core's "
                          "sensor kinematics")
    cw = cq / sigma[:, None]
    q_fit = np.linalg.pinv(cw) / sigma[None, :]  # (15, 30): q from y
    carbody = dec.stroke_carbody  # carbody point positions S_c q
    return carbody @ q_fit, index, scale


@dataclass(frozen=True)
class LQRWeights:
    """LQR cost weights of one design (``configs/controllers.yaml``)."""

    force_weight: float       # on (F / F_max)^2, relative to the env's reward weights
    stroke_weight: float      # on (stroke / limit)^2
    speeds_kmh: tuple[float, ...] = (300.0, 450.0, 600.0, 750.0, 900.0)
    tuned_rms_mm_s2: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        check_positive(self, "force_weight")
        check_nonnegative(self, "stroke_weight")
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
    w_rows = []
    for x, y, z in pts:
        w_rows.append(np.sqrt(rew.vertical_weight) * np.array([1, 0, y, -x, 0]))
        w_rows.append(np.sqrt(rew.lateral_weight) * np.array([0, 1, -z, 0, x]))
    w = np.array(w_rows) / math.sqrt(len(pts)) / LQR_ACC_REF_M_S2
    c_mat, d_mat = w @ acc_x, w @ acc_u
    # strokes from the core's kinematics, normalised as in the reward's stroke penalty
    strokes = stroke_matrix(param_row(cfg, speed_kmh, coil_ripple=False))
    norm = np.array([1.0 / (lim.stroke_vertical_m * 2.0)] * 4
                    + [1.0 / (lim.stroke_lateral_m * math.sqrt(2.0))] * 2)
    s_mat = np.hstack([strokes * norm[:, None], np.zeros((6, core.NQ))])
    s_mat *= math.sqrt(0.5 * weights.stroke_weight)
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
    term N = C' D enters the Riccati equation) and the strokes s = S x.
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
        if settings.observation != "full":
            raise ConfigError("controller lqr: needs observation='full' (the full state)")
        self.g = ObservationDecoder(settings)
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
        if not (settings.observation.startswith("full") and has_preview(settings.observation)):
            raise ConfigError("controller preview_lqr: needs observation='full_preview' (the "
                              "full state and the guideway preview)")
        self.g = ObservationDecoder(settings)
        lo, hi = settings.speed_kmh
        self.speeds = np.array(sorted({min(max(v, lo), hi) for v in weights.speeds_kmh}
                                      | {lo, hi}))
        self.designs = [preview_lqr_gain(settings, float(v), weights) for v in self.speeds]
        self.preview_x = preview_offsets_m(settings.model.vehicle)
        self.gap_scale = settings.env.observation.gap_scale_m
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
