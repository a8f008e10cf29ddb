"""State estimation from the sensors a vehicle has: a steady-state Kalman filter.

The filter's model is the physics core's linearisation (:func:`capsule_gym.physics.linear.
linearize`) with the first-order actuator lag, discretised at the control rate by a
zero-order hold (the controller holds its command for one step), augmented with a model of
the guideway input:

* a **delay line** of the guideway's vertical profile and lateral alignment, one control
  step of travel apart, from the leading magnet backwards past the rearmost one
  (:func:`capsule_gym.control.controllers.preview_line`): every magnet meets the same
  guideway, the rear ones later, so each step the line shifts by one sample and the
  linear model's guideway input (offset and rate at the 8 magnets) is ``G w``;
* a **shaping filter** for the sample entering at the leading magnet, fitted to the
  guideway spectrum: the FRA spectrum S = k A Oc^2 / (O^2 (O^2 + Oc^2)) and the German
  S = A Oc^2 / ((O^2 + Or^2)(O^2 + Oc^2)) (O the spatial angular frequency) are both a
  first-order Gauss-Markov process r (corner Or: the German one's, or the band's longest
  wavelength for the FRA one, whose 1/O^2 part the band limits there) passed through a
  first-order low-pass of corner Oc; in travel steps of d metres, r+ = phi r + n with
  phi = exp(-Or d), var r = pi C / (2 Or) (C = S O^2 in the 1/O^2 range, so that the
  one-sided PSDs agree there), and the leading sample w0+ = a w0 + (1 - a) r,
  a = exp(-Oc d).

Measurements (the ``sensors`` observation, as the env's
:class:`~capsule_gym.envs.sensors.Sensors` publishes them): the 6 accelerometers at the
actuator points (:attr:`~capsule_gym.envs.sensors.Sensors.acc_matrix`, linear in the state
and the applied forces), the 24 magnet gap deviations (bogie magnet minus guideway) and the
6 secondary strokes (:func:`~capsule_gym.envs.sensors.sense_matrices`, the core's own
kinematics), the 6 load cells (the applied forces), and with ``sensors_preview`` the 64
guideway preview samples (linear interpolation of the delay line). Their noise is the env's
``sensors`` noise.

The steady-state gain comes from scipy's discrete algebraic Riccati solver
(:func:`scipy.linalg.solve_discrete_are` on the dual problem).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import cont2discrete

from ..config import ConfigError, check_nonnegative, check_positive
from ..envs.sensors import sense_matrices
from ..envs.settings import EnvSettings
from ..physics import core
from ..physics.guideway import (
    FRA_OMEGA_C,
    GERMAN_OMEGA_C,
    GERMAN_OMEGA_R,
    Direction,
    IrregularitySpec,
    psd,
)
from ..physics.linear import linearize
from ..physics.model import magnet_track_offsets
from ..physics.params import ModelConfig

#: 1-sigma noise (N) given to the load cells in the filter: the env's load cells are
#: noise-free, a small positive value keeps the innovation covariance well conditioned
LOAD_CELL_NOISE_N = 0.1
DIRECTIONS: tuple[Direction, Direction] = ("vertical", "lateral")


@dataclass(frozen=True)
class LQGWeights:
    """LQG design of one design (``configs/controllers.yaml``): the LQR's cost weights
    (as :class:`~capsule_gym.control.controllers.LQRWeights`) and the filter's process noise
    beyond the guideway.

    ``model_acc_noise_m_s2``: 1-sigma white acceleration (m/s^2, rad/s^2 on rotations) on
    every velocity state, per control step: what the linear model leaves out (the coil
    ripple, nonlinearity, a vehicle that differs from the model). ``guideway_scale``:
    factor on the guideway shaping filter's noise (1: the spectrum's own).
    ``disturbance_force_N``: 1-sigma per-step increment of a random-walk force at each of the
    6 actuator points that the filter estimates (0: none). A vehicle whose secondary spring
    or damper differs from the model feels exactly such a force (the error's share of the
    suspension force, acting where the actuators act); the filter then explains it instead
    of misreading it as motion. The controller does not act on it (the LQR's own gain).
    ``guideway_feedforward``: the plain LQG also acts on its estimate of the guideway delay
    line (the preview LQR's second gain on the line the front bogie's gap sensors have
    measured), the certainty-equivalent control of the plant with its guideway model;
    False: the LQR's gain on the vehicle's states only.
    ``guideway_relative``: the gain acts on the vehicle's positions relative to the
    guideway's mean height and alignment under the magnets (the filter's estimate, from its
    delay line) instead of absolute ones: a common shift of the vehicle and the guideway,
    which no sensor sees (gaps and strokes are differences) and the filter's estimate
    drifts along, is an equilibrium of the vehicle and moves no command.
    ``gap_vertical_weight``, ``gap_lateral_weight``: the LQR's magnet-gap cost (as
    :class:`~capsule_gym.control.controllers.LQRWeights`; 0: none).
    ``accelerometer_bias_m_s2``, ``gap_bias_m``, ``stroke_bias_m``: stationary 1-sigma of
    a bias state per accelerometer (6), gap sensor (24) and stroke sensor (6) channel that
    the filter estimates (0: none, the default): each a first-order Gauss-Markov process
    b+ = phi b + n, phi = exp(-dt / ``bias_time_s``), var n = sigma^2 (1 - phi^2), a random
    constant over an episode that the steady-state filter can still learn (a pure constant,
    var n = 0, would give it a zero gain). The controller does not act on them: the
    measurement minus its estimated bias is what the plant's states explain.
    """

    force_weight: float
    stroke_weight: float
    model_acc_noise_m_s2: float = 1e-4
    guideway_scale: float = 1.0
    disturbance_force_N: float = 0.0
    guideway_feedforward: bool = False
    guideway_relative: bool = False
    accelerometer_bias_m_s2: float = 0.0
    gap_bias_m: float = 0.0
    stroke_bias_m: float = 0.0
    bias_time_s: float = 300.0
    speeds_kmh: tuple[float, ...] = (300.0, 450.0, 600.0, 750.0, 900.0)
    tuned_rms_mm_s2: tuple[float, float] | None = None
    gap_vertical_weight: float = 0.0
    gap_lateral_weight: float = 0.0

    def __post_init__(self) -> None:
        check_positive(self, "force_weight", "guideway_scale", "bias_time_s")
        check_nonnegative(self, "stroke_weight", "gap_vertical_weight", "gap_lateral_weight",
                          "model_acc_noise_m_s2", "disturbance_force_N",
                          "accelerometer_bias_m_s2", "gap_bias_m", "stroke_bias_m")
        if not self.speeds_kmh:
            raise ConfigError("speeds_kmh: needs at least one speed")


def discrete_plant(cfg: ModelConfig, speed_kmh: float, control_hz: float, tau_s: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                              np.ndarray]:
    """(Ad, Bd, Ed, Ac, Bc, Fd): the linear model of ``cfg`` with the actuator lag ``tau_s``.

    State z = (x, f), x the 30 mechanical states, f the 6 applied forces (N) with
    f' = (u - f) / tau (no f when ``tau_s`` is 0), discretised by a zero-order hold at
    ``control_hz``; ``Ed`` maps the guideway input (the 32 columns of
    :attr:`~capsule_gym.physics.linear.LinearModel.E`, held over the step) to z+. ``Ac``
    and ``Bc`` are the continuous (A, B) of z (the accelerometers read ``Ac z``); ``Fd``
    maps forces at the 6 actuator points that bypass the lag (held over the step) to z+.
    """
    lin = linearize(cfg, speed_kmh)
    a_mat, b_mat, e_mat = lin.A, lin.B, lin.E
    nx, nu = b_mat.shape
    if tau_s > 0:
        ac = np.block([[a_mat, b_mat], [np.zeros((nu, nx)), -np.eye(nu) / tau_s]])
        bc = np.vstack([np.zeros((nx, nu)), np.eye(nu) / tau_s])
        ec = np.vstack([e_mat, np.zeros((nu, e_mat.shape[1]))])
        fc = np.vstack([b_mat, np.zeros((nu, nu))])
    else:
        ac, bc, ec, fc = a_mat, b_mat, e_mat, b_mat
    inputs = np.hstack([bc, ec, fc])
    sysd = cont2discrete((ac, inputs, np.eye(ac.shape[0]), np.zeros((ac.shape[0],
                                                                     inputs.shape[1]))),
                         1.0 / control_hz, method="zoh")
    ad, bde = np.asarray(sysd[0]), np.asarray(sysd[1])
    ne = ec.shape[1]
    return ad, bde[:, :nu], bde[:, nu:nu + ne], ac, bc, bde[:, nu + ne:]


def guideway_shaping(spec: IrregularitySpec, direction: Direction, step_m: float
                     ) -> tuple[float, float, float]:
    """(phi, a, q): the shaping filter of the guideway input in steps of ``step_m`` metres.

    r+ = phi r + n, var n = q; the leading delay-line sample w0+ = a w0 + (1 - a) r (module
    docstring). A zero spectrum gives q = 0.
    """
    if spec.is_zero(direction):
        return 1.0, 1.0, 0.0
    if spec.spectrum == "german":
        oc, orr = GERMAN_OMEGA_C, GERMAN_OMEGA_R
    else:
        oc, orr = FRA_OMEGA_C, 0.0
    # the spectrum's corner at the band's longest wavelength when it has none of its own
    o_r = max(orr, 2.0 * math.pi / spec.longest_wavelength_m(direction))
    om = math.sqrt(o_r * oc)
    s = float(psd(spec, np.array([om]), direction)[0])
    coef = s * (om ** 2 + orr ** 2) * (om ** 2 + oc ** 2) / oc ** 2  # C = S O^2 mid-band
    var_r = math.pi * coef / (2.0 * o_r)
    phi = math.exp(-o_r * step_m)
    return phi, math.exp(-oc * step_m), var_r * (1.0 - phi ** 2)


def delay_line(cfg: ModelConfig, speed_kmh: float, control_hz: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """Track offsets x (m, leading magnet first, one step of travel apart) of the guideway
    delay line and G (32 x 2L): the linear model's guideway input from the line (L vertical
    samples, then L lateral), by linear interpolation (as the preview LQR's)."""
    v = speed_kmh / 3.6
    d = v / control_hz
    offs = magnet_track_offsets(cfg)
    lo, hi = float(offs.min()), float(offs.max())
    n = int(math.ceil((hi - lo) / d)) + 1
    x = hi - d * np.arange(n)
    g = np.zeros((4 * core.NPOS, 2 * n))
    for j, o in enumerate(offs):
        k = min(int((hi - o) // d), n - 2)
        r = (x[k] - o) / d
        for c, base in ((0, 0), (2, n)):
            g[4 * j + c, base + k] += 1.0 - r
            g[4 * j + c, base + k + 1] += r
            g[4 * j + c + 1, base + k] += v / d
            g[4 * j + c + 1, base + k + 1] -= v / d
    return x, g


def _interp_matrix(line_x: np.ndarray, points: np.ndarray) -> np.ndarray:
    """H (P x L): values at ``points`` by linear interpolation of samples at ``line_x``
    (decreasing), the ends held."""
    h = np.zeros((points.size, line_x.size))
    eye = np.eye(line_x.size)
    for i in range(line_x.size):
        h[:, i] = np.interp(points, line_x[::-1], eye[i][::-1])
    return h


@dataclass(frozen=True)
class KalmanModel:
    """The filter's linear model s+ = A s + B u + w, y = C s + v (cov Q, R), all SI.

    State s = (z, w, r, d, b): z the plant's (mechanical states and, with a lag, applied
    forces), w the guideway delay line (``line_x``, vertical then lateral), r the two
    shaping states, d the disturbance forces (when ``disturbance_force_N`` > 0), b the
    sensor biases (:class:`LQGWeights`' bias priors, when > 0).
    ``n_plant`` = len(z); ``obs_index`` / ``obs_scale``: y = obs[obs_index] * obs_scale.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    n_plant: int
    line_x: np.ndarray
    obs_index: np.ndarray
    obs_scale: np.ndarray
    #: typical magnitude of each state (m, rad, m/s, rad/s, N), for the Riccati solver
    state_scale: np.ndarray
    #: number of sensor-bias states, the last of the state (accelerometers, vertical and
    #: lateral gaps, strokes: those of the fields with a bias prior, in this order)
    n_bias: int = 0

    @property
    def line(self) -> slice:
        """Slice of the delay line in the state."""
        return slice(self.n_plant, self.n_plant + 2 * self.line_x.size)

    @property
    def bias(self) -> slice:
        """Slice of the sensor-bias states in the state (empty without them)."""
        n = self.A.shape[0]
        return slice(n - self.n_bias, n)


def kalman_model(settings: EnvSettings, speed_kmh: float, weights: LQGWeights
                 ) -> KalmanModel:
    """The filter model of ``settings`` (nominal vehicle) at ``speed_kmh`` (module
    docstring); its measurements are the ``sensors`` (``sensors_preview``) observation."""
    sensors = settings.sensors
    if not sensors.measures or sensors.is_full:
        raise ConfigError(f"observation: the Kalman filter reads 'sensors' or "
                          f"'sensors_preview', got {sensors.mode!r}")
    preview = sensors.has_preview
    cfg, envp = settings.model, settings.env
    tau = envp.actuator.tau_s
    dt = 1.0 / settings.control_hz
    ad, bd, ed, ac, bc, fd = discrete_plant(cfg, speed_kmh, settings.control_hz, tau)
    nz, nu = bd.shape
    line_x, g = delay_line(cfg, speed_kmh, settings.control_hz)
    nl = line_x.size
    nd = nu if weights.disturbance_force_N > 0 else 0
    # sensor-bias states (channels, stationary 1-sigma) per biased sensor field
    n_gz = 2 * core.NPOS
    biases = [(f, n, sg) for f, n, sg in (
        ("accelerometer", 6, weights.accelerometer_bias_m_s2),
        ("gap_vertical", n_gz, weights.gap_bias_m),
        ("gap_lateral", core.NPOS, weights.gap_bias_m),
        ("stroke", 6, weights.stroke_bias_m)) if sg > 0]
    nb = sum(n for _, n, _ in biases)
    ns = nz + 2 * nl + 2 + nd + nb
    dist = slice(nz + 2 * nl + 2, nz + 2 * nl + 2 + nd)
    bias_at: dict[str, slice] = {}
    k0 = dist.stop
    for f, n, _ in biases:
        bias_at[f] = slice(k0, k0 + n)
        k0 += n
    step_m = speed_kmh / 3.6 * dt
    spec = max(settings.irregularity,
               key=lambda s: sum(float(psd(s, np.array([0.1]), d)[0])
                                 for d in DIRECTIONS))
    # transition
    a_mat = np.zeros((ns, ns))
    a_mat[:nz, :nz] = ad
    a_mat[:nz, nz:nz + 2 * nl] = ed @ g
    q = np.zeros((ns, ns))
    for k, direction in enumerate(DIRECTIONS):
        phi, a, qn = guideway_shaping(spec, direction, step_m)
        base = nz + k * nl
        a_mat[base + np.arange(1, nl), base + np.arange(nl - 1)] = 1.0  # shift backwards
        a_mat[base, base] = a
        ir = nz + 2 * nl + k
        a_mat[base, ir] = 1.0 - a
        a_mat[ir, ir] = phi
        q[ir, ir] = weights.guideway_scale ** 2 * qn
    vel = np.arange(core.NQ, 2 * core.NQ)
    q[vel, vel] = (weights.model_acc_noise_m_s2 * dt) ** 2
    if nd:
        a_mat[:nz, dist] = fd
        a_mat[dist, dist] = np.eye(nd)
        q[dist, dist] = weights.disturbance_force_N ** 2 * np.eye(nd)
    if nb:
        phi_b = math.exp(-dt / weights.bias_time_s)
        for f, _, sg in biases:
            sl = bias_at[f]
            a_mat[sl, sl] = phi_b * np.eye(sl.stop - sl.start)
            q[sl, sl] = sg ** 2 * (1.0 - phi_b ** 2) * np.eye(sl.stop - sl.start)
    b_mat = np.zeros((ns, nu))
    b_mat[:nz] = bd
    # measurements
    st = sensors.fields
    force_max = sensors.force_max
    rows: list[np.ndarray] = []
    sig: list[np.ndarray] = []
    index: list[np.ndarray] = []
    scale: list[np.ndarray] = []

    def add(c: np.ndarray, field: str, sigma: float | None = None,
            sc: float | np.ndarray | None = None) -> None:
        # the sensors' own scale and nominal noise unless given (the load cells)
        _, f_scale, f_sigma = sensors.channel(field)
        sigma = f_sigma if sigma is None else sigma
        sc = f_scale if sc is None else sc
        sl = st[field]
        if field in bias_at:  # the channel reads its own bias on top
            c = c.copy()
            c[:, bias_at[field]] += np.eye(c.shape[0])
        rows.append(c)
        sig.append(np.broadcast_to(np.asarray(sigma, dtype=float), (c.shape[0],)))
        index.append(np.arange(sl.start, sl.stop))
        scale.append(np.broadcast_to(np.asarray(sc, dtype=float), (c.shape[0],)))

    # accelerometers: carbody point accelerations (the sensors' own kinematics)
    m5 = sensors.acc_matrix
    acc_rows = [core.NQ + i for i in (core.ZC, core.YC, core.RC, core.PC, core.WC)]
    c_acc = np.zeros((6, ns))
    c_acc[:, :nz] = m5 @ ac[acc_rows]
    if nd:
        # the disturbance force acts on the carbody directly (as an applied force would)
        c_acc[:, dist] = m5 @ (bc[acc_rows] if nz == 2 * core.NQ
                                           else ac[acc_rows][:, 2 * core.NQ:])
    add(c_acc, "accelerometer")
    cq, ce = sense_matrices(cfg, speed_kmh)
    c_sense = np.zeros((cq.shape[0], ns))
    c_sense[:, :core.NQ] = cq
    c_sense[:, nz:nz + 2 * nl] = ce @ g
    add(c_sense[:n_gz], "gap_vertical")
    add(c_sense[n_gz:n_gz + core.NPOS], "gap_lateral")
    add(c_sense[n_gz + core.NPOS:], "stroke")
    if nz > 2 * core.NQ:
        c_f = np.zeros((nu, ns))
        c_f[:, 2 * core.NQ:nz] = np.eye(nu)
        add(c_f, "actuator_force", LOAD_CELL_NOISE_N, force_max)
    if preview:
        h = _interp_matrix(line_x, sensors.preview_x)
        for k, field in enumerate(("preview_vertical", "preview_lateral")):
            c_p = np.zeros((h.shape[0], ns))
            c_p[:, nz + k * nl:nz + (k + 1) * nl] = h
            add(c_p, field)
    c_mat = np.vstack(rows)
    r_mat = np.diag(np.concatenate(sig) ** 2)
    typical = np.full(ns, 1e-3)  # positions and the guideway: mm
    typical[core.NQ:2 * core.NQ] = 1e-2  # velocities: 10 mm/s
    typical[2 * core.NQ:nz] = 100.0  # applied forces
    typical[dist] = 10.0
    for f, _, sg in biases:
        typical[bias_at[f]] = sg
    return KalmanModel(a_mat, b_mat, c_mat, q, r_mat, nz, line_x,
                       np.concatenate(index), np.concatenate(scale), typical, nb)


@dataclass(frozen=True)
class SteadyStateKalman:
    """Steady-state Kalman filter of (A, C, Q, R): the prior covariance ``P`` (the discrete
    Riccati equation's solution), the gain ``L`` = P C' (C P C' + R)^-1 and the posterior
    covariance ``P_post`` = (I - L C) P. Update: s_post = s_prior + L (y - C s_prior);
    predict: s_prior+ = A s_post + B u."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    P: np.ndarray
    L: np.ndarray
    P_post: np.ndarray

    @classmethod
    def design(cls, a_mat: np.ndarray, b_mat: np.ndarray, c_mat: np.ndarray, q: np.ndarray,
               r_mat: np.ndarray, scale: np.ndarray | None = None) -> SteadyStateKalman:
        """Solve the filter's Riccati equation (the LQR's dual) with scipy.

        ``scale``: typical magnitude of each state; the equation is solved for the state
        divided by it and the measurements divided by their noise (a similarity transform,
        the same filter), which keeps scipy's QZ step well conditioned when the states mix
        metres and newtons.
        """
        t = np.ones(a_mat.shape[0]) if scale is None else np.asarray(scale, dtype=float)
        rs = np.sqrt(np.diag(r_mat))
        a_s = a_mat * t[None, :] / t[:, None]
        c_s = c_mat * t[None, :] / rs[:, None]
        q_s = q / np.outer(t, t)
        r_s = r_mat / np.outer(rs, rs)
        try:
            p_s = solve_discrete_are(a_s.T, c_s.T, q_s, r_s)
        except (ValueError, np.linalg.LinAlgError):
            # scipy's balancing can leave the QZ reordering too far from Schur form (design B's
            # preview filter on german-low); the unbalanced pencil solves the same equation
            p_s = solve_discrete_are(a_s.T, c_s.T, q_s, r_s, balanced=False)
        p = p_s * np.outer(t, t)
        p = 0.5 * (p + p.T)
        s = c_mat @ p @ c_mat.T + r_mat
        gain = np.linalg.solve(s, c_mat @ p).T
        p_post = p - gain @ c_mat @ p
        return cls(a_mat, b_mat, c_mat, p, gain, 0.5 * (p_post + p_post.T))

    def update(self, s_prior: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Posterior estimates (n, ns) from priors (n, ns) and measurements (n, ny)."""
        return s_prior + (y - s_prior @ self.C.T) @ self.L.T

    def predict(self, s_post: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Next priors (n, ns) under the held commands ``u`` (n, nu)."""
        return s_post @ self.A.T + u @ self.B.T
