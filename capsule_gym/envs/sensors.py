"""What the vehicle measures, in one place: the observation of CapsuleEDS-v1.

* **The fields** of each observation mode, published by name (:func:`observation_structure`,
  as MuJoCo's v5 environments publish theirs), their units and scales
  (:class:`~.params.ObservationParams`, ``env.observation`` of ``configs/env.yaml``).
* **The sensors**: their noise (:class:`~.params.SensorParams`, ``env.sensors``); biases come with
  the vehicle draw (:mod:`capsule_gym.envs.variation`).
* **The kinematics** of a carbody point's acceleration
  (:func:`~capsule_gym.physics.linear.point_acc_rows`: the accelerometers and the reward's
  floor points), of the magnet gaps and strokes
  (:func:`sense_matrices`, the core's own) and the preview's track points
  (:func:`preview_offsets_m`).
* :class:`Sensors`: all of it for one env, as an object controllers and estimators design
  against (the way safe-control-gym's envs publish their symbolic model and ``obs_eqn``):
  the mode's attributes (:attr:`Sensors.is_full`, :attr:`Sensors.has_preview`), the
  decoder (observations back to SI), the linear measurement map, and the forming of an
  observation from the signals the engine hands it (:meth:`Sensors.observe`).

``"full"``: the state relative to equilibrium, carbody accelerations, actuator forces, speed
(privileged: no vehicle measures its own state).
``"sensors"``: what a vehicle can measure: accelerometers at the 6 actuator points
(4 vertical, 2 lateral), the 16 vertical and 8 lateral magnet gap deviations, the 6
secondary strokes (4 vertical, 2 lateral), the 6 actuator load cells and the speed.
``"full_preview"`` / ``"sensors_preview"``: the same, plus the guideway preview:
the vertical profile and lateral alignment at ``PREVIEW_POINTS`` evenly spaced track points
from the rearmost rear-bogie magnet to the leading front-bogie magnet (with the gap
sensors' noise). Every magnet sees the same guideway at its own track position, so the
front bogie's gap sensors (gap = bogie magnet position - guideway, the bogie position from
its accelerometers) have measured these points during the last
(bogie spacing + magnet span) / v seconds, and the rear bogie meets them next: a real
vehicle's sensors give this, nothing is read from the future.

Above ~500 lines on purpose: it is the one home of what the vehicle measures (fields,
scales, noise, kinematics, decoder, measurement map, forming), which controllers,
estimators and the engine each used to restate; split, they would have to meet again.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..config import ConfigError
from ..physics import core
from ..physics.layout import ACTUATOR_NAMES, CARBODY, DOF_NAMES, NPOS, NQ
from ..physics.linear import point_acc_rows, stroke_matrix
from ..physics.model import param_row
from ..physics.params import ModelConfig, VehicleParams
from .params import ObservationParams, SensorParams
from .variation import DRAW_LAYOUT

#: the 5 carbody accelerations (bounce, lateral, roll, pitch, yaw) in the core's state
CARBODY_IDX = np.array(CARBODY)

#: samples of the guideway preview per direction (0.65 m apart for the default vehicle:
#: below half the shortest standard wavelength, 1.524 m)
PREVIEW_POINTS = 32
_PREVIEW = (
    ("preview_vertical", tuple(f"preview z {k}" for k in range(PREVIEW_POINTS))),
    ("preview_lateral", tuple(f"preview y {k}" for k in range(PREVIEW_POINTS))),
)

#: (field, element names) in order, per observation mode
_FIELDS: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    "full": (
        ("q", DOF_NAMES),
        ("dq", tuple(f"d/dt {n}" for n in DOF_NAMES)),
        ("carbody_acc", tuple(f"d2/dt2 {DOF_NAMES[i]}" for i in CARBODY)),
        ("actuator_force", ACTUATOR_NAMES),
        ("speed", ("speed",)),
    ),
    "sensors": (
        ("accelerometer", tuple(f"acc {n}" for n in ACTUATOR_NAMES)),
        ("gap_vertical", tuple(f"gap z {side} {b} {k}" for side in ("left", "right")
                               for b in ("front", "rear") for k in range(NPOS // 2))),
        ("gap_lateral", tuple(f"gap y {b} {k}" for b in ("front", "rear")
                              for k in range(NPOS // 2))),
        ("stroke", tuple(f"stroke {n}" for n in ACTUATOR_NAMES)),
        ("actuator_force", ACTUATOR_NAMES),
        ("speed", ("speed",)),
    ),
}
_FIELDS["full_preview"] = _FIELDS["full"] + _PREVIEW
_FIELDS["sensors_preview"] = _FIELDS["sensors"] + _PREVIEW
#: what a teacher, a critic or a contextual policy may read and no vehicle measures: the
#: full state, the guideway under every magnet (input and rate, position-major as the
#: core's excitation) and at the preview's points (exact), and the vehicle's draw
#: as numbers (``info["variation"]``, :data:`~.variation.DRAW_LAYOUT`)
_FIELDS["privileged"] = _FIELDS["full"] + (
    ("guideway", tuple(f"guideway {c} {j}" for j in range(NPOS)
                       for c in ("z", "dz/dt", "y", "dy/dt"))),
) + (
    ("guideway_vertical", tuple(f"guideway z {k}" for k in range(PREVIEW_POINTS))),
    ("guideway_lateral", tuple(f"guideway y {k}" for k in range(PREVIEW_POINTS))),
    ("variation", tuple(name if size == 1 else f"{name} {k}"
                        for name, size in DRAW_LAYOUT for k in range(size))),
)
OBSERVATION_MODES: tuple[str, ...] = tuple(_FIELDS)
#: the modes that carry the mechanical state (privileged: no vehicle measures it)
_FULL_STATE_MODES: tuple[str, ...] = ("full", "full_preview", "privileged")

#: unit and scale (the ``env.observation`` key dividing the value) of each field
FIELD_UNITS: dict[str, str] = {
    "q": "m or rad / displacement_scale_m, rotation_scale_rad",
    "dq": "m/s or rad/s / velocity_scale_m_s, rotation_rate_scale_rad_s",
    "carbody_acc": "m/s^2 or rad/s^2 / acc_scale_m_s2, rotation_acc_scale_rad_s2",
    "actuator_force": "applied force / its maximum",
    "speed": "km/h / speed_scale_kmh",
    "accelerometer": "m/s^2 / acc_scale_m_s2 (with noise)",
    "gap_vertical": "m / gap_scale_m (with noise)",
    "gap_lateral": "m / gap_scale_m (with noise)",
    "stroke": "m / stroke_scale_m (with noise)",
    "preview_vertical": "m / gap_scale_m (with noise), rearmost to leading magnet",
    "preview_lateral": "m / gap_scale_m (with noise), rearmost to leading magnet",
    "guideway": "m, m/s / gap_scale_m, velocity_scale_m_s: z, dz/dt, y, dy/dt",
    "guideway_vertical": "m / gap_scale_m (exact), rearmost to leading magnet",
    "guideway_lateral": "m / gap_scale_m (exact), rearmost to leading magnet",
    "variation": "(draw - nominal) / nominal (Sensors.variation_vector)",
}


def has_preview(mode: str) -> bool:
    """Whether observation ``mode`` carries the guideway preview."""
    _check_mode(mode)
    return "preview_vertical" in dict(_FIELDS[mode])


#: what a controller reads, by class: ``sensors`` (what a vehicle measures),
#: ``sensors_preview`` (the same and the guideway its front gap sensors measured ahead) and
#: ``privileged`` (the simulator's state, which no vehicle has); a controller is compared
#: with the rivals of its own class (:func:`information_class`)
INFORMATION_CLASSES: tuple[str, ...] = ("sensors", "sensors_preview", "privileged")


def information_class(observation: str) -> str:
    """The information class (:data:`INFORMATION_CLASSES`) of observation mode
    ``observation``: ``sensors`` and ``sensors_preview`` are their own class; ``full``,
    ``full_preview``, ``privileged`` and any mode reading the simulator's state are
    ``privileged``. A one-line error names ``observation`` and the modes for anything else."""
    _check_mode(observation)
    return observation if observation in ("sensors", "sensors_preview") else "privileged"


def has_variation(mode: str) -> bool:
    """Whether observation ``mode`` carries the vehicle's draw (the privileged context)."""
    _check_mode(mode)
    return "variation" in dict(_FIELDS[mode])


def is_full(mode: str) -> bool:
    """Whether observation ``mode`` carries the full mechanical state (privileged)."""
    _check_mode(mode)
    return mode in _FULL_STATE_MODES


def preview_offsets_m(vehicle: Any) -> np.ndarray:
    """Track offsets (m, from the vehicle centre, positive ahead) of the preview samples:
    ``PREVIEW_POINTS`` evenly spaced from the rearmost rear-bogie magnet to the leading
    front-bogie magnet (``vehicle``: :class:`~capsule_gym.physics.params.VehicleParams`)."""
    half = 0.5 * vehicle.bogie_spacing_m + max(abs(x) for x in vehicle.magnet_x_m)
    return np.linspace(-half, half, PREVIEW_POINTS)


def _check_mode(mode: str) -> None:
    if mode not in _FIELDS:
        raise ValueError(f"observation: {mode!r} is not allowed; allowed values: "
                         + ", ".join(OBSERVATION_MODES))


def observation_structure(mode: str) -> dict[str, slice]:
    """Slice of each named field in the observation vector of ``mode``."""
    _check_mode(mode)
    out: dict[str, slice] = {}
    i = 0
    for name, elems in _FIELDS[mode]:
        out[name] = slice(i, i + len(elems))
        i += len(elems)
    return out


def observation_size(mode: str) -> int:
    """Length of the observation vector of ``mode``."""
    _check_mode(mode)
    return sum(len(e) for _, e in _FIELDS[mode])


def observation_names(mode: str) -> list[str]:
    """Name of every element of the observation vector of ``mode``, in order."""
    _check_mode(mode)
    return [n for _, elems in _FIELDS[mode] for n in elems]


def observation_table(mode: str) -> str:
    """Markdown index table of ``mode`` (the env docstring carries it; a test checks)."""
    rows = ["    | index | field | size | unit |", "    |---|---|---|---|"]
    for name, sl in observation_structure(mode).items():
        idx = f"{sl.start}" if sl.stop - sl.start == 1 else f"{sl.start}-{sl.stop - 1}"
        rows.append(f"    | {idx} | ``{name}`` | {sl.stop - sl.start} | {FIELD_UNITS[name]} |")
    return "\n".join(rows)




def full_obs_scale(op: ObservationParams) -> np.ndarray:
    """Scales of the first 35 "full" observations: 15 displacements, 15 rates, 5 carbody
    accelerations (observation = value / scale)."""
    return np.array(
        [op.displacement_scale_m] * 6 + [op.rotation_scale_rad] * 9
        + [op.velocity_scale_m_s] * 6 + [op.rotation_rate_scale_rad_s] * 9
        + [op.acc_scale_m_s2] * 2 + [op.rotation_acc_scale_rad_s2] * 3)


# ---------------------------------------------------------------------- kinematics
def accelerometer_matrix(vehicle: VehicleParams) -> np.ndarray:
    """M (6 x 5): the 6 accelerometers (at the actuator points: 4 vertical, front left,
    front right, rear left, rear right; 2 lateral, front, rear, at the secondary's height)
    = M a, a the 5 carbody accelerations (:func:`point_acc_rows`)."""
    xb = (0.5 * vehicle.bogie_spacing_m, -0.5 * vehicle.bogie_spacing_m)
    bs, hc = vehicle.secondary_half_track_m, vehicle.secondary_height_carbody_m
    vert, _ = point_acc_rows(np.array([(x, sg * bs, 0.0) for x in xb for sg in (1.0, -1.0)]))
    _, lat = point_acc_rows(np.array([(x, 0.0, hc) for x in xb]))
    return np.vstack([vert, lat])


def sense_matrices(cfg: ModelConfig, speed_kmh: float) -> tuple[np.ndarray, np.ndarray]:
    """(Cq, Ce): gaps (16 vertical, 8 lateral) and strokes (4, 2) = Cq q + Ce e, e the 32
    guideway inputs (position-major z, dz/dt, y, dy/dt), from :func:`core.sense`.

    Parameters
    ----------
    cfg : ModelConfig
        The vehicle model.
    speed_kmh : float
        The speed (km/h) of the parameter row (coil ripple off).

    Returns
    -------
    cq : ndarray, shape (30, 15)
        The sensors' (m) dependence on the 15 positions q (m, rad), rows in
        :func:`core.sense`'s order: vertical gaps, lateral gaps, vertical and lateral strokes.
    ce : ndarray, shape (30, 32)
        Their dependence on the guideway inputs e.
    """
    p = param_row(cfg, speed_kmh, coil_ripple=False)[None, :]
    gz, gy = np.zeros((1, 2 * core.NPOS)), np.zeros((1, core.NPOS))
    sv, sl = np.zeros((1, 4)), np.zeros((1, 2))
    ny = gz.shape[1] + gy.shape[1] + 6

    def out(states: np.ndarray, exc: np.ndarray) -> np.ndarray:
        core.sense(states, p, exc, gz, gy, sv, sl)
        return np.concatenate([gz[0], gy[0], sv[0], sl[0]])

    exc0 = np.zeros((1, core.NPOS, 5))
    cq = np.zeros((ny, core.NQ))
    for k in range(core.NQ):
        s = np.zeros((1, core.NS))
        s[0, k] = 1.0
        cq[:, k] = out(s, exc0)
    ce = np.zeros((ny, 4 * core.NPOS))
    s0 = np.zeros((1, core.NS))
    for j in range(core.NPOS):
        for c in range(4):
            e = exc0.copy()
            e[0, j, c] = 1.0
            ce[:, 4 * j + c] = out(s0, e)
    return cq, ce


# ---------------------------------------------------------------------- the object
class Sensors:
    """What one env's vehicle measures: its observation mode as an object.

    Controllers and estimators design against it (never against the settings' strings):
    the fields and their scales, the noise levels, the decoder (observations back to SI),
    the measurement kinematics. :attr:`EnvSettings.sensors
    <capsule_gym.envs.settings.EnvSettings.sensors>` gives an env's.

    Parameters
    ----------
    mode : str
        The observation mode (:data:`OBSERVATION_MODES`).
    model : ModelConfig
        The nominal vehicle model.
    scales : ObservationParams
        The observation scales.
    noise : SensorParams
        The nominal sensors' noise.
    force_max_N : ndarray
        Force limit of each actuator (N, 6): the load cells' scale, an action of 1.
    control_hz : float
        The sample (control) rate (Hz).
    speed_kmh : float
        The speed (km/h) of the kinematics (the parameter row; only the levitation's
        operating point depends on it).

    Attributes
    ----------
    mode : str
    fields : dict
        Field name -> slice of the observation vector (:func:`observation_structure`).
    size : int
        Length of the observation vector.
    is_full : bool
        The observation carries the full mechanical state (``q``, ``dq``, ``carbody_acc``):
        privileged, no vehicle measures it.
    measures : bool
        The observation carries the vehicle's sensors (accelerometers, gaps, strokes).
    has_preview : bool
        The observation carries the guideway preview.
    has_variation : bool
        The observation carries the vehicle's draw and the exact guideway
        (``privileged``: for teachers, critics and contextual policies).
    acc_scale, speed_scale, gap_scale, stroke_scale : float
        Observation scales of accelerations (m/s^2), speed (km/h), gaps and strokes (m).
    force_max : ndarray
        Force limit of each actuator (N, 6).
    dt : float
        Sample interval (s).
    preview_x : ndarray
        Track offsets (m, from the vehicle centre, positive ahead) of the preview samples.
    acc_matrix : ndarray
        Accelerometers = ``acc_matrix`` @ carbody accelerations (:func:`accelerometer_matrix`).
    stroke : ndarray
        Stroke matrix S (6 x 15): strokes = S q (carbody point minus bogie point).
    """

    def __init__(self, mode: str, model: ModelConfig, scales: ObservationParams,
                 noise: SensorParams, force_max_N: np.ndarray, control_hz: float,
                 speed_kmh: float) -> None:
        self.mode = mode
        self.fields = observation_structure(mode)
        self.size = observation_size(mode)
        self.is_full = is_full(mode)
        self.measures = "accelerometer" in self.fields
        self.has_preview = has_preview(mode)
        self.has_variation = has_variation(mode)
        #: the information class (:func:`information_class`)
        self.information_class = information_class(mode)
        self.model = model
        self.scales = scales
        self.noise = noise
        self.clip = scales.clip
        self.acc_scale = scales.acc_scale_m_s2
        self.speed_scale = scales.speed_scale_kmh
        self.gap_scale = scales.gap_scale_m
        self.stroke_scale = scales.stroke_scale_m
        self.force_max = np.asarray(force_max_N, dtype=float)
        self.dt = 1.0 / control_hz
        self.speed_kmh_design = speed_kmh
        self.obs_inv_scale = 1.0 / full_obs_scale(scales)
        self.inv_scale = self.obs_inv_scale[: 2 * NQ]
        self.preview_x = preview_offsets_m(model.vehicle)
        self.acc_matrix = accelerometer_matrix(model.vehicle)
        row = param_row(model, speed_kmh, coil_ripple=False)
        self.stroke = stroke_matrix(row)  # stroke = S q: carbody point minus bogie point
        carbody = list(CARBODY)
        self.stroke_carbody = np.zeros_like(self.stroke)
        self.stroke_carbody[:, carbody] = self.stroke[:, carbody]

    def require(self, who: str, *, full: bool | None = None, measures: bool | None = None,
                preview: bool | None = None) -> None:
        """Refuse (one-line ConfigError naming ``who`` and the modes that fit) unless the
        mode has the asked-for attributes."""
        want = [m for m in OBSERVATION_MODES
                if (full is None or is_full(m) == full)
                and (measures is None or ("accelerometer" in dict(_FIELDS[m])) == measures)
                and (preview is None or has_preview(m) == preview)]
        if self.mode not in want:
            raise ConfigError(f"{who}: needs observation=" + " or ".join(repr(m) for m in want)
                              + f", got {self.mode!r}")

    # ------------------------------------------------------------------ decoder
    def state(self, obs: np.ndarray) -> np.ndarray:
        """The 30 mechanical states (SI) from "full" observations, (n, 30)."""
        x = np.concatenate([obs[:, self.fields["q"]], obs[:, self.fields["dq"]]], axis=1)
        return x / self.inv_scale

    def speed_kmh(self, obs: np.ndarray) -> np.ndarray:
        """Speed of each vehicle (km/h), (n,)."""
        return obs[:, self.fields["speed"]][:, 0] * self.speed_scale

    def point_velocity(self, x: np.ndarray) -> np.ndarray:
        """Absolute carbody velocity at the 6 actuator points (m/s), (n, 6)."""
        return x[:, NQ:] @ self.stroke_carbody.T

    def stroke_rate(self, x: np.ndarray) -> np.ndarray:
        """Rate of the 6 secondary strokes, carbody point minus bogie point (m/s), (n, 6)."""
        return x[:, NQ:] @ self.stroke.T

    # ------------------------------------------------------------------ measurement map
    def sense_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(Cq, Ce) of the gaps and strokes at the design speed (:func:`sense_matrices`)."""
        return sense_matrices(self.model, self.speed_kmh_design)

    def channel(self, field: str) -> tuple[np.ndarray, float, float]:
        """(index, scale, sigma) of a measured ``field``: its elements in the observation
        vector, the scale that turns them into SI (value = obs[index] * scale) and the
        nominal 1-sigma noise (SI; the load cells and speed: 0)."""
        sl = self.fields[field]
        n = self.noise
        scale, sigma = {
            "accelerometer": (self.acc_scale, n.accelerometer_noise_m_s2),
            "gap_vertical": (self.gap_scale, n.gap_noise_m),
            "gap_lateral": (self.gap_scale, n.gap_noise_m),
            "stroke": (self.stroke_scale, n.stroke_noise_m),
            "preview_vertical": (self.gap_scale, n.gap_noise_m),
            "preview_lateral": (self.gap_scale, n.gap_noise_m),
            "speed": (self.speed_scale, 0.0),
        }.get(field, (1.0, 0.0))
        return np.arange(sl.start, sl.stop), float(scale), float(sigma)

    # ------------------------------------------------------------------ forming
    def noise_layout(self, varied: bool) -> list[tuple[str, int]]:
        """The noisy sensor groups and their widths, in the order each vehicle draws them
        per step: accelerometers, gaps, strokes (when a noise level or the variation is on),
        then the preview's vertical and lateral points (when the gap noise or the variation
        is on). ``varied``: the vehicle variation is on (its draws carry noise and bias)."""
        sen = self.noise
        st = self.fields

        def size(*keys: str) -> int:
            return sum(st[k].stop - st[k].start for k in keys)

        groups: list[tuple[str, int]] = []
        if self.measures and (varied or sen.accelerometer_noise_m_s2
                              or sen.gap_noise_m or sen.stroke_noise_m):
            groups += [("accelerometer", size("accelerometer")),
                       ("gaps", size("gap_vertical", "gap_lateral")),
                       ("strokes", size("stroke"))]
        if self.has_preview and (varied or sen.gap_noise_m):
            groups += [("preview_vertical", size("preview_vertical")),
                       ("preview_lateral", size("preview_lateral"))]
        return groups

    def variation_vector(self, draws: dict[str, np.ndarray], nominal: dict[str, np.ndarray]
                         ) -> np.ndarray:
        """The draws as numbers (n, len(``variation``)), in :data:`~.variation.DRAW_LAYOUT`
        order: (draw - nominal) / unit, the unit the nominal value's magnitude (0: the
        nominal vehicle), or where the nominal is 0 the control interval (the delay) or the
        sensor's observation scale (its biases, and a noise level of 0)."""
        fallback = {"accelerometer": self.acc_scale, "gap": self.gap_scale,
                    "stroke": self.stroke_scale, "actuator_delay": self.dt}
        cols = []
        for name, size in DRAW_LAYOUT:
            d = np.asarray(draws[name], dtype=float).reshape(-1, size)
            nom = np.broadcast_to(np.asarray(nominal[name], dtype=float), (size,))
            unit = np.abs(nom).astype(float)
            alt = next((v for k, v in fallback.items() if name.startswith(k)), 1.0)
            unit[unit == 0.0] = alt
            cols.append((d - nom) / unit)
        return np.concatenate(cols, axis=1)

    @staticmethod
    def draw_noise(rngs: list[np.random.Generator], groups: list[tuple[str, int]]
                   ) -> dict[str, np.ndarray]:
        """One step's standard normal draws of every noisy group (:meth:`noise_layout`),
        (n, k) each: each vehicle draws from its own stream, once per step. One call per
        vehicle gives the numbers one call per group gives (a Generator fills an array from
        its stream in order)."""
        if not groups:
            return {}
        z = np.stack([r.standard_normal(sum(k for _, k in groups)) for r in rngs])
        out, at = {}, 0
        for name, k in groups:
            out[name] = z[:, at:at + k]
            at += k
        return out

    def observe(self, *, states: np.ndarray, acc: np.ndarray, force: np.ndarray,
                speed_kmh: np.ndarray,
                gaps_strokes: Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray]],
                guideway: Callable[[], tuple[np.ndarray, np.ndarray]],
                noise: dict[str, np.ndarray], draws: dict[str, np.ndarray],
                exc: np.ndarray | None = None,
                variation: np.ndarray | None = None) -> np.ndarray:
        """Scaled, clipped float32 observations (n, size) from the engine's signals.

        Parameters
        ----------
        states : ndarray, (n, 36)
            The core's states.
        acc : ndarray, (n, 15)
            The generalised accelerations of the interval's end.
        force : ndarray, (n, 6)
            The applied forces over their maxima.
        speed_kmh : ndarray, (n,)
        gaps_strokes : callable
            () -> (vertical gaps (n, 16), lateral gaps (n, 8), vertical strokes (n, 4),
            lateral strokes (n, 2)), m, noise-free.
        guideway : callable
            () -> (vertical, lateral) guideway (m) at :attr:`preview_x`, (n, PREVIEW_POINTS).
        noise : dict
            This step's standard normal draws (:meth:`draw_noise`).
        draws : dict
            Each vehicle's draw (:meth:`~.variation.VehicleDraw.as_dict`, batched: (n,) or
            (n, k) arrays): its noise levels and biases.
        exc : ndarray, (n, NPOS, 5), optional
            The core's guideway input under the magnets (``privileged`` only).
        variation : ndarray, (n, len(``variation``)), optional
            The draws as numbers (:meth:`variation_vector`, ``privileged`` only): they change
            at a reset only, so the engine builds them then.
        """
        op = self.scales
        st = self.fields
        n = states.shape[0]
        obs = np.empty((n, self.size))
        obs[:, st["speed"]] = (speed_kmh / op.speed_scale_kmh)[:, None]
        obs[:, st["actuator_force"]] = force
        a5 = acc[:, CARBODY_IDX]
        if self.is_full:
            obs[:, st["q"]] = states[:, : core.NQ]
            obs[:, st["dq"]] = states[:, core.NQ: 2 * core.NQ]
            obs[:, st["carbody_acc"]] = a5
            scaled = slice(st["q"].start, st["carbody_acc"].stop)
            obs[:, scaled] *= self.obs_inv_scale
        if self.measures:
            # row-wise sums, not BLAS: a vehicle's observation must not depend on the batch
            accel = (a5[:, None, :] * self.acc_matrix[None]).sum(axis=2)
            z_gap, y_gap, sv, sl = gaps_strokes()
            gaps = np.concatenate([z_gap, y_gap], axis=1)
            strokes = np.concatenate([sv, sl], axis=1)
            # each vehicle's noise level and bias: its draw, or the nominal sensors (no bias)
            dv = draws
            if "accelerometer" in noise:
                accel += (dv["accelerometer_noise_m_s2"][:, None] * noise["accelerometer"]
                          + dv["accelerometer_bias_m_s2"])
                gaps += dv["gap_noise_m"][:, None] * noise["gaps"] + dv["gap_bias_m"]
                strokes += (dv["stroke_noise_m"][:, None] * noise["strokes"]
                            + dv["stroke_bias_m"])
            obs[:, st["accelerometer"]] = accel / op.acc_scale_m_s2
            nz = z_gap.shape[1]
            obs[:, st["gap_vertical"]] = gaps[:, :nz] / op.gap_scale_m
            obs[:, st["gap_lateral"]] = gaps[:, nz:] / op.gap_scale_m
            obs[:, st["stroke"]] = strokes / op.stroke_scale_m
        if self.has_preview:
            zp, yp = guideway()
            if "preview_vertical" in noise:  # each vehicle's gap-sensor noise level
                gn = draws["gap_noise_m"][:, None]
                zp += gn * noise["preview_vertical"]
                yp += gn * noise["preview_lateral"]
            obs[:, st["preview_vertical"]] = zp / op.gap_scale_m
            obs[:, st["preview_lateral"]] = yp / op.gap_scale_m
        if self.has_variation:
            assert exc is not None and variation is not None
            g_scale = np.array([op.gap_scale_m, op.velocity_scale_m_s] * 2)
            obs[:, st["guideway"]] = (exc[:, :, :4] / g_scale).reshape(n, -1)
            zg, yg = guideway()  # the preview's points, exact
            obs[:, st["guideway_vertical"]] = zg / op.gap_scale_m
            obs[:, st["guideway_lateral"]] = yg / op.gap_scale_m
            obs[:, st["variation"]] = variation
        if not np.isfinite(obs).all():
            obs = np.nan_to_num(obs, nan=0.0, posinf=op.clip, neginf=-op.clip)
        return np.clip(obs, -op.clip, op.clip).astype(np.float32)
