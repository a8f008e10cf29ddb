"""Karnopp's skyhook on the observation a vehicle has: :class:`SkyhookController`.

F = -c_sky * absolute carbody velocity at each actuator point
(Karnopp's skyhook, as applied by Li and Goodall). In ``"full"`` mode the velocity is
read from the state, in ``"sensors"`` mode it is estimated: by default
(``velocity_estimate="complementary"``) a complementary filter of the integrated
accelerometers (high frequencies) and the rate of the carbody's height above the guideway
from the gap and stroke sensors (low frequencies), crossing over at ``highpass_hz``, so
that a constant accelerometer bias leaves no steady velocity error
(:func:`complementary_velocity_filter`); ``"leaky"``: the leaky integral of the
accelerometers (a first-order high-pass at ``highpass_hz``, through which a bias b leaves
a steady error b / (2 pi f_hp)).

Its gains (:class:`SkyhookGains`) are tuned by ``tools/regenerate/tune_classical.py`` and
live in ``configs/controllers.yaml`` (:class:`~.controllers.DesignGains`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.signal import cont2discrete, tf2ss

from ..config import ConfigError, check_nonnegative, check_positive, check_range
from ..envs.settings import EnvSettings

#: how the skyhook estimates the absolute velocity from the ``sensors`` observation
VELOCITY_ESTIMATES: tuple[str, ...] = ("leaky", "complementary")
#: orders of the complementary filter (:func:`complementary_velocity_filter`)
COMPLEMENTARY_ORDERS: tuple[int, ...] = (2, 3)


def _is_order(order: Any) -> bool:
    """Whether ``order`` is one of :data:`COMPLEMENTARY_ORDERS` as an integer (not a
    bool, not a float such as 3.0)."""
    return (isinstance(order, numbers.Integral) and not isinstance(order, bool)
            and int(order) in COMPLEMENTARY_ORDERS)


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
    (:func:`~capsule_gym.envs.sensors.sense_matrices`, weights the nominal sensor
    noise), read at the carbody's actuator points: the stroke plus the bogie's height above
    the guideway under its magnets. Its filter starts at its steady state for the first
    observation of an episode (the vehicle at rest before it), so a bias present from the
    start causes no transient either.
    """

    name = "skyhook"

    def __init__(self, settings: EnvSettings, gains: SkyhookGains) -> None:
        self.g = settings.sensors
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
        self.stroke_scale = self.g.stroke_scale
        # "full" and "full_preview" carry the state: the law reads its velocities
        self.full_state = self.g.is_full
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
        o = np.asarray(obs, dtype=np.float64)
        single = o.ndim == 1
        o = o[None, :] if single else o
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
    sen = settings.sensors
    cq, _ = sen.sense_matrices()
    chans = [sen.channel(f) for f in ("gap_vertical", "gap_lateral", "stroke")]
    index = np.concatenate([ix for ix, _, _ in chans])
    scale = np.concatenate([np.full(ix.size, sc) for ix, sc, _ in chans])
    # noise-free sensors: equal weights (1 mm as a nominal 1-sigma)
    sigma = np.concatenate([np.full(ix.size, sg if sg > 0 else 1e-3) for ix, _, sg in chans])
    if cq.shape[0] != index.size:
        raise ConfigError("observation: the sensors field sizes do not match the core's "
                          "sensor kinematics")
    cw = cq / sigma[:, None]
    q_fit = np.linalg.pinv(cw) / sigma[None, :]  # (15, 30): q from y
    carbody = sen.stroke_carbody  # carbody point positions S_c q
    return carbody @ q_fit, index, scale
