"""Output-feedback controllers a vehicle could run: LQG and preview LQG.

* :class:`LQGController` (``lqg``): the steady-state Kalman filter of
  :mod:`capsule_gym.control.estimation` on the ``sensors`` observation (accelerometers,
  magnet gaps, strokes, load cells), and the LQR gain (:func:`~capsule_gym.control.
  controllers.lqr_gain`, the same cost as ``lqr``) on its estimate: u = -K z_hat
  (certainty equivalence, the separation principle).
* ``preview_lqg``: the same filter with the guideway preview (``sensors_preview``) as
  further measurements of its guideway delay line, and the preview LQR's two gains
  (:func:`~capsule_gym.control.controllers.preview_lqr_gain`) on the estimate:
  u = -K_x z_hat - K_w w_hat.

Both are designed on the nominal model of their ``settings`` and read nothing but the
observation: the vehicle they run on may differ (the benchmark's variation), they are not
told how. The privileged references ``known_lqg`` and ``known_preview_lqg``
(:class:`KnownLQGController`) are the same controllers designed on each vehicle draw's own
model parameters and actuator bandwidth (:func:`vehicle_settings`), which they are told at
each episode start (:mod:`capsule_gym.control.privileged`): what not knowing the vehicle
costs. One design per speed on the weights' grid (as the LQR), chosen per vehicle from
the observed speed. Each step: the filter's update with the new measurement, the command,
then the prediction under the command the env will apply (clipped to the force limits).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ..config import ConfigError
from ..envs.settings import EnvSettings
from ..envs.variation import VehicleDraw, apply_to_model
from ..physics import core, layout
from ..physics.params import ModelConfig
from .controllers import LQRController, LQRWeights, lqr_gain, preview_lqr_gain
from .estimation import (
    KalmanModel,
    LQGWeights,
    SteadyStateKalman,
    delay_line,
    discrete_plant,
    kalman_model,
)


def lqr_weights(w: LQGWeights) -> LQRWeights:
    """The LQR part of an LQG design."""
    return LQRWeights(force_weight=w.force_weight, stroke_weight=w.stroke_weight,
                      speeds_kmh=w.speeds_kmh, gap_vertical_weight=w.gap_vertical_weight,
                      gap_lateral_weight=w.gap_lateral_weight)


class LQGDesign:
    """The filter (``model``, ``kf``) and the gain ``K`` on its whole state at one speed."""

    def __init__(self, settings: EnvSettings, speed_kmh: float, weights: LQGWeights,
                 preview: bool) -> None:
        self.model: KalmanModel = kalman_model(settings, speed_kmh, weights)
        m = self.model
        self.kf = SteadyStateKalman.design(m.A, m.B, m.C, m.Q, m.R, m.state_scale)
        ns, nz = m.A.shape[0], m.n_plant
        # u = -K s over the whole filter state
        self.K = np.zeros((m.B.shape[1], ns))
        if preview or weights.guideway_feedforward:
            # the preview LQR's delay line is the filter's (both from estimation.delay_line)
            kx, kw, _ = preview_lqr_gain(settings, speed_kmh, lqr_weights(weights))
            self.K[:, :nz] = kx
            self.K[:, m.line] = kw
        else:
            self.K[:, :nz] = lqr_gain(settings, speed_kmh, lqr_weights(weights))
        if weights.guideway_relative:
            self.K = self.K @ guideway_relative_map(m, settings.model, speed_kmh,
                                                    settings.control_hz)

    def update(self, prior: np.ndarray | None, obs: np.ndarray) -> np.ndarray:
        """The filter's posterior state from its ``prior`` (None: the equilibrium, an
        episode's first step) and one sensors observation ``obs`` (d,) of the env."""
        m = self.model
        p = np.zeros(m.A.shape[0]) if prior is None else prior
        return self.kf.update(p[None, :], (obs[m.obs_index] * m.obs_scale)[None, :])[0]

    def predict(self, post: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The filter's prior state for the next step from its posterior ``post`` and the
        command ``u`` (N, 6) applied."""
        return self.kf.predict(post[None, :], u[None, :])[0]


def guideway_relative_map(model: KalmanModel, cfg: ModelConfig, speed_kmh: float,
                          control_hz: float) -> np.ndarray:
    """T (ns x ns): the filter state with its positions made relative to the guideway's mean
    under the magnets, T s = s - g_z(s) e_z - g_y(s) e_y. g_z, g_y: the mean vertical and
    lateral guideway offset at the 8 magnet positions read off the delay line
    (:func:`~capsule_gym.control.estimation.delay_line`'s G); e_z, e_y: a common vertical
    (lateral) shift of the bogies, the carbody and the delay line, which leaves every gap
    and stroke, and so every force, unchanged.

    Parameters
    ----------
    model : KalmanModel
        The filter's model (its state size and where its delay line sits).
    cfg : ModelConfig
        The vehicle model (the magnet positions).
    speed_kmh : float
        The design speed (km/h): the delay line's spacing.
    control_hz : float
        The control rate (Hz).

    Returns
    -------
    ndarray, shape (ns, ns)
        T, applied to the filter state before the gain.
    """
    ns = model.A.shape[0]
    _, g = delay_line(cfg, speed_kmh, control_hz)
    t = np.eye(ns)
    line = model.line
    nl = model.line_x.size
    for col, dofs, block in ((0, (core.ZF, layout.ZR, core.ZC), slice(0, nl)),
                             (2, (core.YF, layout.YR, core.YC), slice(nl, 2 * nl))):
        mean_row = np.zeros(ns)
        mean_row[line] = g[col::4].mean(axis=0)  # mean over the magnets of z (or y)
        shift = np.zeros(ns)
        shift[list(dofs)] = 1.0
        shift[line.start + block.start:line.start + block.stop] = 1.0
        t -= np.outer(shift, mean_row)
    return t


class LQGController:
    """LQG (needs ``observation="sensors"``): the Kalman filter and the LQR on its estimate
    (module docstring); :class:`PreviewLQGController` adds the preview."""

    name = "lqg"
    preview = False

    def __init__(self, settings: EnvSettings, weights: LQGWeights) -> None:
        settings.sensors.require(f"controller {self.name}", full=False, measures=True,
                                 preview=self.preview)
        lo, hi = settings.speed_kmh
        self.speeds = np.array(sorted({min(max(v, lo), hi) for v in weights.speeds_kmh}
                                      | {lo, hi}))
        self.settings, self.weights = settings, weights
        self.designs = self._design_grid()
        sensors = settings.sensors
        self.speed_index = sensors.fields["speed"].start
        self.speed_scale = sensors.speed_scale
        self.force_max = sensors.force_max
        self.prior: list[np.ndarray | None] = []
        self.which: np.ndarray = np.zeros(0, dtype=np.int64)

    def _design_grid(self) -> list[LQGDesign]:
        """The designs on the nominal model, one per speed of :attr:`speeds`."""
        return [LQGDesign(self.settings, float(v), self.weights, self.preview)
                for v in self.speeds]

    def design_of(self, i: int) -> LQGDesign:
        """The design vehicle ``i`` runs with in its episode (the one of the speed grid
        nearest its speed, chosen at its episode's first observation)."""
        return self.designs[int(self.which[i])]

    @classmethod
    def robust(cls, settings: EnvSettings, weights: LQGWeights) -> LQGController:
        """The same controller with the weights tuned against the variation, named
        ``robust_<name>`` (its benchmark row)."""
        ctl = cls(settings, weights)
        ctl.name = f"robust_{cls.name}"
        return ctl

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        """Forget the estimates (all, or the vehicles in ``mask``): the next observation
        starts a new episode, from the equilibrium."""
        if mask is None or len(self.prior) != n:
            self.prior = [None] * n
            self.which = np.zeros(n, dtype=np.int64)
        else:
            for i in np.nonzero(mask)[0]:
                self.prior[int(i)] = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions (n, 6) in [-1, 1] (or (6,)) from the sensors observations (n, d) (or
        (d,)): filter update, command, prediction under the clipped command."""
        o = np.asarray(obs, dtype=np.float64)
        single = o.ndim == 1
        if single:
            o = o[None, :]
        n = o.shape[0]
        if len(self.prior) != n:
            self.reset(n)
        u = np.empty((n, self.force_max.size))
        speed = o[:, self.speed_index] * self.speed_scale
        for i in range(n):
            if self.prior[i] is None:
                self.which[i] = int(np.abs(self.speeds - speed[i]).argmin())
            d = self.design_of(i)
            post = d.update(self.prior[i], o[i])
            ui = np.clip(self._command(i, post), -self.force_max, self.force_max)
            self.prior[i] = d.predict(post, ui)
            u[i] = ui
        a = (u / self.force_max).astype(np.float32)
        return a[0] if single else a

    def _command(self, i: int, post: np.ndarray) -> np.ndarray:
        """The command (N, 6) of vehicle ``i`` from its filter's posterior ``post``:
        u = -K s_post (:class:`~capsule_gym.control.mpc.MPCController` solves its QP
        instead)."""
        return -self.design_of(i).K @ post


class PreviewLQGController(LQGController):
    """Preview LQG (needs ``observation="sensors_preview"``): the filter with the preview
    samples as measurements, u = -K_x z_hat - K_w w_hat (module docstring)."""

    name = "preview_lqg"
    preview = True


#: how many known-vehicle designs (one per vehicle and grid speed) a controller keeps: the
#: benchmark's 20 draws per cell fit; a longer run designs the oldest vehicles again
KNOWN_DESIGN_CACHE = 64


def vehicle_settings(settings: EnvSettings, draw: VehicleDraw) -> EnvSettings:
    """``settings`` with the model parameters and the actuator bandwidth of the vehicle
    ``draw``: what the known-vehicle LQG is designed on.

    Known (through :func:`~capsule_gym.envs.variation.apply_to_model`, the function the env
    builds the drawn vehicle's model with): the carbody mass and inertias (payload), the
    secondary vertical and lateral stiffness and damping of each bogie, the EDS primary
    damping ratios; and the actuator bandwidth (its first-order lag). Not known, left
    nominal: the actuator delay, the sensor noise levels (the filter's ``R``) and the sensor
    biases (the filter estimates them as :class:`LQGWeights` says, as ``lqg`` does).

    Parameters
    ----------
    settings : EnvSettings
        The nominal settings (the env's, the controller's observation).
    draw : VehicleDraw
        The vehicle (``info["variation"]``, :func:`~capsule_gym.control.privileged.
        vehicle_draws`).

    Returns
    -------
    EnvSettings
        The same settings on the drawn vehicle's model and actuator bandwidth.
    """
    envp = settings.env
    actuator = dataclasses.replace(envp.actuator, bandwidth_hz=float(draw.actuator_bandwidth_hz))
    return dataclasses.replace(settings, model=apply_to_model(settings.model, draw),
                               env=dataclasses.replace(envp, actuator=actuator))


class KnownLQGController(LQGController):
    """The known-vehicle LQG (``known_lqg``), a privileged reference: the LQG of ``lqg``
    (its weights) designed, per episode, on the drawn vehicle's own model parameters and
    actuator bandwidth (:func:`vehicle_settings` says which it knows; the delay, sensor noise
    and sensor biases it does not). No vehicle measures those parameters: it is told them
    through the privileged channel (:mod:`capsule_gym.control.privileged`):
    :meth:`set_context` with each vehicle's draw at its episode start, after :meth:`reset`.
    On the nominal vehicle it is ``lqg``. :class:`KnownPreviewLQGController` adds the
    preview.

    Designs are made when a vehicle's first observation picks its grid speed, one Riccati
    pair (filter and gain) per vehicle and speed, and kept (:data:`KNOWN_DESIGN_CACHE`,
    keyed by the known parameters: two draws that differ only in what it does not know
    share one); :attr:`designs_made` counts them.
    """

    name = "known_lqg"
    preview = False
    #: reads what no vehicle measures (the registry's ``privileged``)
    privileged = True

    def __init__(self, settings: EnvSettings, weights: LQGWeights) -> None:
        super().__init__(settings, weights)
        #: per vehicle: its known parameters (the cache key) and its design settings
        self.vehicles: list[tuple[tuple[ModelConfig, float], EnvSettings] | None] = []
        self._cache: dict[tuple[tuple[ModelConfig, float], int], LQGDesign] = {}
        #: per vehicle: (grid speed index, design) of its episode, once looked up
        self._current: list[tuple[int, LQGDesign] | None] = []
        #: known-vehicle designs made so far (one per new vehicle and grid speed)
        self.designs_made = 0

    def _design_grid(self) -> list[LQGDesign]:
        return []  # every design is a vehicle's (design_of)

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        """As :meth:`LQGController.reset`; the vehicles of the new episodes are unknown
        until :meth:`set_context` tells them."""
        full = mask is None or len(self.prior) != n
        super().reset(n, mask)
        if mask is None or full:
            self.vehicles = [None] * n
            self._current = [None] * n
        else:
            for i in np.nonzero(mask)[0]:
                self.vehicles[int(i)] = None
                self._current[int(i)] = None

    def set_context(self, draws: Sequence[VehicleDraw], mask: np.ndarray | None = None
                    ) -> None:
        """The privileged channel: the draw of each of the ``n = len(draws)`` vehicles (the
        env's ``info["variation"]``, :func:`~capsule_gym.control.privileged.vehicle_draws`),
        for those in ``mask`` (None: all), whose episode starts: their filters restart
        from the equilibrium, on the design of their vehicle."""
        if isinstance(draws, VehicleDraw) or not isinstance(draws, Sequence) \
                or not draws or not all(isinstance(d, VehicleDraw) for d in draws):
            raise ConfigError(f"draws: controller {self.name} takes a non-empty sequence of "
                              "VehicleDraw, one per vehicle (vehicle_draws(info['variation'])"
                              f"), got {type(draws).__name__}")
        n = len(draws)
        rows = np.ones(n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if rows.shape != (n,):
            raise ConfigError(f"mask: expected {n} booleans (one per draw), got shape "
                              f"{rows.shape}")
        if len(self.prior) != n:
            self.reset(n)
        for i in map(int, np.nonzero(rows)[0]):
            plant = vehicle_settings(self.settings, draws[i])
            self.vehicles[i] = ((plant.model, plant.env.actuator.bandwidth_hz), plant)
            self._current[i] = None
            self.prior[i] = None

    def design_of(self, i: int) -> LQGDesign:
        """The design on vehicle ``i``'s own parameters at its grid speed (made on first
        use, then kept)."""
        vehicle = self.vehicles[i] if i < len(self.vehicles) else None
        if vehicle is None:
            raise ConfigError(f"controller {self.name}: vehicle {i} was not told its draw "
                              "for this episode; a privileged controller needs "
                              "tell_vehicles(controller, vehicle_draws(info['variation']), "
                              "mask) after each reset (capsule_gym.control.privileged)")
        which = int(self.which[i])
        current = self._current[i]
        if current is not None and current[0] == which:
            return current[1]
        known, plant = vehicle
        key = (known, which)
        design = self._cache.get(key)
        if design is None:
            design = LQGDesign(plant, float(self.speeds[key[1]]), self.weights, self.preview)
            if len(self._cache) >= KNOWN_DESIGN_CACHE:
                del self._cache[next(iter(self._cache))]  # the oldest
            self._cache[key] = design
            self.designs_made += 1
        self._current[i] = (which, design)
        return design


class KnownPreviewLQGController(KnownLQGController):
    """The known-vehicle preview LQG (``known_preview_lqg``): ``preview_lqg`` designed on
    each drawn vehicle (:class:`KnownLQGController`), privileged."""

    name = "known_preview_lqg"
    preview = True


class RobustLQRController(LQRController):
    """The full-state LQR with the weights tuned against the vehicle variation (privileged:
    it reads the full state)."""

    name = "robust_lqr"


def closed_loop_lqr(settings: EnvSettings, weights: LQRWeights, plant: EnvSettings,
                    speed_kmh: float) -> np.ndarray:
    """Discrete closed-loop matrix (per control step) of the full-state LQR designed on
    ``settings`` (the nominal vehicle) and run on the linear model of ``plant`` (a vehicle
    that differs: its model config and actuator bandwidth), without saturation:
    z+ = (Ad_p - Bd_p K) z. A shape mismatch (an ideal actuator on one side only) raises."""
    k = lqr_gain(settings, speed_kmh, weights)
    ad, bd, *_ = discrete_plant(plant.model, speed_kmh, plant.control_hz,
                                     plant.env.actuator.tau_s)
    if ad.shape[0] != k.shape[1]:
        raise ConfigError("plant: the design and the plant differ in actuator lag states")
    return ad - bd @ k


def closed_loop_lqg(settings: EnvSettings, weights: LQGWeights, plant: EnvSettings,
                    speed_kmh: float, preview: bool = False,
                    design: LQGDesign | None = None) -> np.ndarray:
    """Discrete closed-loop matrix of the LQG (``preview``: preview LQG) designed on
    ``settings`` and run on the linear model of ``plant``: state (z, s_hat), z the plant's,
    s_hat the filter's prior, the guideway (an exogenous input) left out:
    u = -K (I - L C) s_hat - K L C_p z,
    s_hat+ = (A - B K)(I - L C) s_hat + (A - B K) L C_p z,
    z+ = Ad_p z + Bd_p u, with C_p the plant's own sensor matrix. ``design``: the nominal
    design (:func:`lqg_design` of the same arguments), if already made."""
    d = design or lqg_design(settings, weights, speed_kmh, preview)
    m = d.model
    mode = "sensors_preview" if preview else "sensors"
    pm = kalman_model(_with_observation(plant, mode), speed_kmh, weights)
    ad, bd, *_ = discrete_plant(plant.model, speed_kmh, plant.control_hz,
                                     plant.env.actuator.tau_s)
    nz = m.n_plant
    if ad.shape[0] != nz:
        raise ConfigError("plant: the design and the plant differ in actuator lag states")
    cp = pm.C[:, :nz]
    ilc = np.eye(m.A.shape[0]) - d.kf.L @ m.C
    abk = m.A - m.B @ d.K
    top = np.hstack([ad - bd @ d.K @ d.kf.L @ cp, -bd @ d.K @ ilc])
    bottom = np.hstack([abk @ d.kf.L @ cp, abk @ ilc])
    return np.vstack([top, bottom])


def lqg_design(settings: EnvSettings, weights: LQGWeights, speed_kmh: float,
               preview: bool = False) -> LQGDesign:
    """The (preview) LQG's filter and gain at ``speed_kmh``, designed on ``settings``."""
    mode = "sensors_preview" if preview else "sensors"
    nominal = settings if settings.observation == mode else _with_observation(settings, mode)
    return LQGDesign(nominal, speed_kmh, weights, preview)


def _with_observation(settings: EnvSettings, mode: str) -> EnvSettings:
    return dataclasses.replace(settings, observation=mode)  # type: ignore[arg-type]
