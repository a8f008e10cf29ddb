"""Vehicle variation: the ways a real vehicle differs from the nominal model.

A controller is designed on the nominal model (Table 10 and ``configs/``) and must run on
vehicles that differ from it: payload, secondary suspension per bogie, the EDS primary
damping (which the paper does not give), actuator bandwidth and delay, sensor noise and
bias. A :class:`VariationSpec` states the range of each; the env draws one
:class:`VehicleDraw` per episode from its ``np_random`` (after the guideway, so a seed's
guideway is the same with or without variation) and reports it in ``info["variation"]``.
The controllers are never told the draw.

Named specs (presets) are in ``configs/variation.yaml``, each range with its source or
reasoning; ``none`` (``{}``) is the nominal vehicle. A spec maps parameter names
(:data:`PARAMETERS`) to a range ``[lo, hi]`` (drawn uniformly) or one number (fixed, drawn
from nothing). Relative parameters are fractions of the nominal value (``payload: [0, 0.3]``:
the carbody mass and its inertias 0-30 % above Table 10's); absolute ones are in the unit
their name ends with. Per-bogie parameters are drawn for the front and the rear bogie
independently; bias parameters once per sensor channel.

:func:`apply_to_model` gives the :class:`~capsule_gym.physics.params.ModelConfig` of a drawn
vehicle, so that ``linearize(apply_to_model(cfg, draw), speed_kmh)`` is its linear model; the
actuator and sensor values stay in the draw (they are not in the model config).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import ConfigError, config_dir, load_yaml, number_problem, seed_role, show
from ..physics.layout import ACTUATOR_NAMES, NPOS
from ..physics.params import ModelConfig, VehicleParams
from .params import SensorParams, load_env_params

#: sensor channels, in the ``sensors`` observation's order: the accelerometers (at the
#: actuator points), the vertical (both sides) and lateral magnet gaps, the secondary
#: strokes (:mod:`.sensors` publishes the same fields; a test checks the counts)
N_ACCELEROMETERS = len(ACTUATOR_NAMES)
N_GAPS = 2 * NPOS + NPOS
N_STROKES = len(ACTUATOR_NAMES)


@dataclass(frozen=True)
class Parameter:
    """One varied parameter: ``kind`` ``relative`` (fraction of nominal) or ``absolute``
    (SI, the unit of its name); ``bounds`` the physically allowed [lo, hi] of a range;
    ``per``: ``vehicle``, ``bogie`` (front and rear drawn apart) or ``channel`` (every
    sensor channel drawn apart)."""

    kind: str
    bounds: tuple[float, float]
    per: str
    about: str
    #: the :class:`VehicleDraw` fields it sets (the draw's SI names; a relative parameter
    #: scales them by 1 + value, an absolute one replaces them)
    fields: tuple[str, ...] = ()


def _secondary(axis: str, what: str) -> tuple[str, Parameter]:
    """A per-bogie relative parameter of the secondary suspension (k_sv, k_sl, c_sv, c_sl)."""
    name = f"secondary_{axis}_{what}"
    stiffness = what == "stiffness"
    unit, symbol = ("N_m", "k") if stiffness else ("N_s_m", "c")
    return name, Parameter("relative", (-0.9 if stiffness else -1.0, 2.0), "bogie",
                           f"{name.replace('_', ' ')} {symbol}_s{axis[0]}",
                           (f"{name}_{unit}",))


def _sensor(sensor: str, unit: str, unit_text: str, bias_bound: float, about: str,
            also: str = "") -> list[tuple[str, Parameter]]:
    """A sensor's relative noise and absolute per-channel bias parameters."""
    return [(f"{sensor}_noise", Parameter(
                "relative", (-1.0, 100.0), "vehicle",
                f"{about} noise 1-sigma (env.sensors){also}", (f"{sensor}_noise_{unit}",))),
            (f"{sensor}_bias_{unit}", Parameter(
                "absolute", (-bias_bound, bias_bound), "channel",
                f"{about} bias per channel ({unit_text})", (f"{sensor}_bias_{unit}",)))]


#: the varied parameters, in their draw order (a spec's draw consumes the generator in
#: this order, only for the ranged ones). One naming rule: a relative parameter is named as
#: the :class:`VehicleDraw` field it scales less the field's unit (a fraction has none:
#: ``secondary_vertical_stiffness`` scales ``secondary_vertical_stiffness_N_m``), an
#: absolute one as the field it sets; the payload (the carbody mass and its inertias) and
#: the primary damping (the model's damping ratios) name what they vary
PARAMETERS: dict[str, Parameter] = {
    "payload": Parameter(
        "relative", (-0.5, 1.0), "vehicle", "carbody mass and its roll, pitch and yaw inertias",
        ("carbody_mass_kg", "carbody_roll_inertia_kg_m2", "carbody_pitch_inertia_kg_m2",
         "carbody_yaw_inertia_kg_m2")),
    **dict(_secondary(axis, what) for what in ("stiffness", "damping")
           for axis in ("vertical", "lateral")),
    **{f"primary_damping_{axis}": Parameter(
        "relative", (-1.0, 10.0), "vehicle",
        f"EDS primary (magnetic) {axis} damping ratio", (f"primary_damping_ratio_{axis}",))
       for axis in ("vertical", "lateral")},
    "actuator_bandwidth_hz": Parameter(
        "absolute", (0.1, 1000.0), "vehicle", "actuator first-order lag bandwidth (Hz)",
        ("actuator_bandwidth_hz",)),
    "actuator_delay_s": Parameter(
        "absolute", (0.0, 1.0), "vehicle",
        "pure actuator / computation delay (s), at most one control interval",
        ("actuator_delay_s",)),
    **dict(_sensor("accelerometer", "m_s2", "m/s^2", 1.0, "accelerometer")
           + _sensor("gap", "m", "m", 0.01, "magnet gap sensor", ", also the preview")
           + _sensor("stroke", "m", "m", 0.01, "secondary stroke sensor")),
}
_CHANNELS = {"accelerometer_bias_m_s2": N_ACCELEROMETERS, "gap_bias_m": N_GAPS,
             "stroke_bias_m": N_STROKES}
#: the model parameters (in the model config, varied at :meth:`VariationSpec.corners`)
MODEL_PARAMETERS: tuple[str, ...] = (
    "payload", "secondary_vertical_stiffness", "secondary_lateral_stiffness",
    "secondary_vertical_damping", "secondary_lateral_damping", "primary_damping_vertical",
    "primary_damping_lateral")

Pair = tuple[float, float]


@dataclass(frozen=True)
class VehicleDraw:
    """One vehicle's values, in SI units (per-bogie pairs: front, rear).

    :meth:`nominal` is the model's vehicle; :meth:`VariationSpec.draw` draws one.
    ``as_dict()`` is what ``info["variation"]`` reports.
    """

    carbody_mass_kg: float
    carbody_roll_inertia_kg_m2: float
    carbody_pitch_inertia_kg_m2: float
    carbody_yaw_inertia_kg_m2: float
    secondary_vertical_stiffness_N_m: Pair
    secondary_lateral_stiffness_N_m: Pair
    secondary_vertical_damping_N_s_m: Pair
    secondary_lateral_damping_N_s_m: Pair
    primary_damping_ratio_vertical: float
    primary_damping_ratio_lateral: float
    actuator_bandwidth_hz: float
    actuator_delay_s: float
    accelerometer_noise_m_s2: float
    accelerometer_bias_m_s2: tuple[float, ...]
    gap_noise_m: float
    gap_bias_m: tuple[float, ...]
    stroke_noise_m: float
    stroke_bias_m: tuple[float, ...]

    @property
    def actuator_tau_s(self) -> float:
        """First-order lag time constant 1 / (2 pi f) (s); 0 for an ideal actuator (f = 0)."""
        f = self.actuator_bandwidth_hz
        return 0.0 if f == 0 else 1.0 / (2.0 * math.pi * f)

    @classmethod
    def nominal(cls, cfg: ModelConfig, *, actuator_bandwidth_hz: float | None = None,
                accelerometer_noise_m_s2: float | None = None, gap_noise_m: float | None = None,
                stroke_noise_m: float | None = None) -> VehicleDraw:
        """The nominal vehicle of ``cfg``: its masses and suspension, no delay, no bias.

        The actuator bandwidth and sensor noise not given are ``configs/env.yaml``'s, validated
        (``actuator.bandwidth_hz``, ``sensors``); an env's own, with its ``config``
        overrides, is :attr:`EnvSettings.nominal_vehicle
        <capsule_gym.envs.settings.EnvSettings.nominal_vehicle>`.
        """
        given = {"actuator_bandwidth_hz": actuator_bandwidth_hz,
                 "accelerometer_noise_m_s2": accelerometer_noise_m_s2,
                 "gap_noise_m": gap_noise_m, "stroke_noise_m": stroke_noise_m}
        if None in given.values():  # configs/env.yaml's, validated
            env = load_env_params()
            default = {"actuator_bandwidth_hz": env.actuator.bandwidth_hz,
                       **{k: getattr(env.sensors, k) for k in given if k in _NOISE_FIELDS}}
            given = {k: default[k] if x is None else x for k, x in given.items()}
        v = cfg.vehicle
        values: dict[str, Any] = {k: getattr(v, k) for k in MODEL_FIELDS}
        for k, f, r in zip(SECONDARY_FIELDS, v.secondary_scale_front, v.secondary_scale_rear,
                           strict=True):  # Table 10's value times each bogie's factor
            values[k] = (getattr(v, k) * f, getattr(v, k) * r)
        values.update({k: float(x) for k, x in given.items()},  # type: ignore[arg-type]
                      actuator_delay_s=0.0)
        values.update({k: (0.0,) * n for k, n in _CHANNELS.items()})  # no bias
        return cls(**values)

    def as_dict(self) -> dict[str, Any]:
        """The draw as a JSON-able mapping (floats and tuples of floats), what
        ``info["variation"]`` reports."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


_VEHICLE_FIELDS = tuple(f.name for f in dataclasses.fields(VehicleParams))
#: the draw's per-bogie (front, rear) secondary fields, named as the vehicle model's
#: (:class:`~capsule_gym.physics.params.VehicleParams`: Table 10's one value), in its
#: order, which ``secondary_scale_front`` / ``_rear`` follow (k_sv, k_sl, c_sv, c_sl)
SECONDARY_FIELDS: tuple[str, ...] = tuple(
    k for k in _VEHICLE_FIELDS
    if any(f.name == k and f.type == "Pair" for f in dataclasses.fields(VehicleDraw)))
#: the draw's other fields of the vehicle model, named as its (carbody mass and inertias,
#: primary damping ratios): :func:`apply_to_model` puts them in, :meth:`VehicleDraw.nominal`
#: takes them out
MODEL_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(VehicleDraw)
    if f.name in _VEHICLE_FIELDS and f.name not in SECONDARY_FIELDS)
#: the draw's sensor noise fields, named as ``env.sensors``' (:class:`~.params.SensorParams`)
_NOISE_FIELDS = tuple(f.name for f in dataclasses.fields(SensorParams))

#: the draw as numbers (the ``privileged`` observation's ``variation`` field): each
#: :class:`VehicleDraw` field and its length, in the draw's order (pairs: front, rear;
#: biases: one per sensor channel, in the ``sensors`` observation's order)
DRAW_LAYOUT: tuple[tuple[str, int], ...] = tuple(
    (f.name, 2 if f.type == "Pair" else _CHANNELS.get(f.name, 1))
    for f in dataclasses.fields(VehicleDraw))


def _nominal_of(cfg_or_draw: ModelConfig | VehicleDraw | None) -> VehicleDraw:
    if isinstance(cfg_or_draw, VehicleDraw):
        return cfg_or_draw
    if cfg_or_draw is None:  # the shipped vehicle: configs/vehicle.yaml, every design's
        from ..physics.params import load_model_config

        cfg_or_draw = load_model_config("A")
    return VehicleDraw.nominal(cfg_or_draw)


def _range(value: object, key: str, par: Parameter) -> tuple[float, float]:
    lo_b, hi_b = par.bounds
    allowed = (f"allowed: a number or a range [lo, hi] with {lo_b:g} <= lo <= hi <= {hi_b:g}"
               f" ({par.kind}{', a fraction of nominal' if par.kind == 'relative' else ''})")
    items = list(value) if isinstance(value, list | tuple) and len(value) == 2 else [value]
    for item in items:  # a number check first: an int beyond the float range has no float
        why = number_problem(item)
        if why is not None and why.startswith("expected"):
            raise ConfigError(f"{key}: got {show(value)}; {allowed}")
        if why is not None and why.startswith("must"):
            raise ConfigError(f"{key}: {show(value)} is not finite; {allowed}")
        if why is not None:
            raise ConfigError(f"{key}: {why}; {allowed}")
    lo, hi = float(items[0]), float(items[-1])  # type: ignore[arg-type]
    if lo > hi:
        raise ConfigError(f"{key}: lo > hi in {show(value)}; {allowed}")
    if lo < lo_b or hi > hi_b:
        raise ConfigError(f"{key}: {show(value)} outside the physical bounds; {allowed}")
    return lo, hi


@dataclass(frozen=True)
class VariationSpec:
    """A validated variation: parameter name -> (lo, hi), in :data:`PARAMETERS` order.

    Build it with :func:`resolve_variation` (a preset name, a mapping or ``None``).
    """

    ranges: tuple[tuple[str, float, float], ...] = ()
    name: str = ""

    @property
    def is_nominal(self) -> bool:
        """True for the nominal vehicle (no parameter varied: ``none``)."""
        return not self.ranges

    def get(self, key: str) -> tuple[float, float] | None:
        """The (lo, hi) of parameter ``key``, or None if it is not varied."""
        for k, lo, hi in self.ranges:
            if k == key:
                return lo, hi
        return None

    def as_dict(self) -> dict[str, list[float]]:
        """The spec as a mapping that :func:`resolve_variation` accepts (JSON-able)."""
        return {k: [lo, hi] for k, lo, hi in self.ranges}

    def draw(self, rng: np.random.Generator, nominal: ModelConfig | VehicleDraw | None = None
             ) -> VehicleDraw:
        """One vehicle drawn from ``rng``: each ranged parameter uniformly in [lo, hi] (in
        :data:`PARAMETERS` order; per bogie front then rear; per channel in observation
        order); fixed ones take their value and draw nothing. ``nominal``: the nominal
        vehicle (a model config: :meth:`VehicleDraw.nominal` with ``configs/env.yaml``'s
        actuator and sensors; None: the shipped vehicle, the same for every design)."""
        values: dict[str, np.ndarray] = {}
        for key, lo, hi in self.ranges:
            par = PARAMETERS[key]
            size = 2 if par.per == "bogie" else _CHANNELS.get(key, 1)
            values[key] = (rng.uniform(lo, hi, size) if hi > lo else np.full(size, lo))
        return _vehicle(_nominal_of(nominal), values)

    def corners(self, nominal: ModelConfig | VehicleDraw | None = None) -> list[VehicleDraw]:
        """The extremes of the ranged model parameters (:data:`MODEL_PARAMETERS`): every
        combination of their lo / hi, 2^k vehicles for k ranged ones (per-bogie parameters
        at the same extreme on both bogies), the actuator and sensors nominal. For the
        closed-loop stability checks of linear designs (``linearize(apply_to_model(cfg,
        corner), speed_kmh)``). ``nominal`` as in :meth:`draw` (None: the shipped vehicle,
        which every design shares)."""
        base = _nominal_of(nominal)
        ranged = [(k, lo, hi) for k, lo, hi in self.ranges
                  if k in MODEL_PARAMETERS and hi > lo]
        fixed = {k: np.full(2 if PARAMETERS[k].per == "bogie" else 1, lo)
                 for k, lo, hi in self.ranges if k in MODEL_PARAMETERS and hi == lo}
        out = []
        for pick in itertools.product(*[(lo, hi) for _, lo, hi in ranged]):
            values = dict(fixed)
            for (k, _, _), x in zip(ranged, pick, strict=True):
                values[k] = np.full(2 if PARAMETERS[k].per == "bogie" else 1, x)
            out.append(_vehicle(base, values, model_only=True))
        return out


def _vehicle(nom: VehicleDraw, values: Mapping[str, np.ndarray], model_only: bool = False
             ) -> VehicleDraw:
    """``nom`` with the drawn ``values`` (relative: fractions; absolute: SI) applied to the
    fields each parameter names (:attr:`Parameter.fields`); ``model_only``: only the model
    parameters (:data:`MODEL_PARAMETERS`), the actuator and sensors stay nominal."""
    out = {f.name: getattr(nom, f.name) for f in dataclasses.fields(nom)}
    for key, drawn in values.items():
        par = PARAMETERS[key]
        if model_only and key not in MODEL_PARAMETERS:
            continue
        for name in par.fields:
            x = out[name]
            if par.per == "channel":  # one value per sensor channel
                out[name] = tuple(float(b) for b in np.broadcast_to(drawn, (len(x),)))
            elif par.kind == "absolute":
                out[name] = float(drawn[0])
            elif isinstance(x, tuple):  # per bogie: front, rear
                out[name] = (x[0] * (1.0 + float(drawn[0])), x[1] * (1.0 + float(drawn[1])))
            else:
                out[name] = x * (1.0 + float(drawn[0]))
    return VehicleDraw(**out)


def apply_to_model(cfg: ModelConfig, draw: VehicleDraw) -> ModelConfig:
    """The model config of the drawn vehicle: ``cfg`` with the draw's carbody mass and
    inertias, per-bogie secondary (as ``secondary_scale_front`` / ``_rear`` on Table 10's
    values) and primary damping ratios. The actuator and sensor values are not in it."""
    v = cfg.vehicle

    def scale(i: int) -> tuple[float, float, float, float]:
        return tuple(getattr(draw, k)[i] / getattr(v, k)  # type: ignore[return-value]
                     if getattr(v, k) != 0 else 1.0 for k in SECONDARY_FIELDS)

    veh = dataclasses.replace(v, **{k: getattr(draw, k) for k in MODEL_FIELDS},
                              secondary_scale_front=scale(0), secondary_scale_rear=scale(1))
    return dataclasses.replace(cfg, vehicle=veh)


def variation_presets() -> dict[str, Any]:
    """The named specs of ``configs/variation.yaml`` (section ``presets``)."""
    data = load_yaml(config_dir() / "variation.yaml")
    presets = data.get("presets") if isinstance(data, Mapping) else None
    if not isinstance(presets, Mapping):
        raise ConfigError("variation.yaml: section presets: expected a mapping of name -> spec")
    return dict(presets)


#: the names :func:`variation_seeds` takes: (role, entry) of ``configs/seeds.yaml``
#: (``robust_benchmark``: the name of the validation draws before issue 30, when the
#: ``robust`` scenario ran on them; kept so that the dated commands of docs/experiments.md
#: still run)
VARIATION_SEED_SETS: dict[str, tuple[str, str]] = {
    "tuning": ("tune", "vehicles"), "validation": ("validate", "vehicles"),
    "robust_benchmark": ("validate", "vehicles")}


def variation_seeds(name: str) -> list[int]:
    """The vehicle-draw seeds of a non-test role (``configs/seeds.yaml``): ``tuning`` (for
    robust gain tuning, role ``tune``) or ``validation`` (every study's held-out draws, role
    ``validate``). The sealed test draws are the benchmark's alone
    (:func:`capsule_gym.studies.benchmark_spec.sealed_seeds`)."""
    if name not in VARIATION_SEED_SETS:
        raise ConfigError(f"seeds: {name!r} is not known; allowed values: "
                          + ", ".join(VARIATION_SEED_SETS))
    return seed_role(*VARIATION_SEED_SETS[name])


def resolve_variation(value: str | Mapping[str, Any] | VariationSpec | None,
                      where: str = "variation") -> VariationSpec:
    """A variation setting as a validated :class:`VariationSpec`.

    ``value``: a preset name of ``configs/variation.yaml``, a spec mapping (parameter ->
    number or [lo, hi]), a spec, or ``None`` (the nominal vehicle, as ``"none"``). Unknown
    names, parameters and bad ranges raise a one-line :class:`ConfigError` naming
    ``where``'s key and the allowed values.
    """
    if isinstance(value, VariationSpec):
        return value
    name = ""
    if value is None:
        value = "none"
    if isinstance(value, str):
        presets = variation_presets()
        if value not in presets:
            raise ConfigError(f"{where}: {value!r} is not a variation preset; allowed values: "
                              + ", ".join(presets) + ", or a spec mapping")
        name, value = value, presets[value] or {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a preset name ("
                          + ", ".join(variation_presets()) + ") or a mapping of parameter -> "
                          f"range; got {type(value).__name__}")
    unknown = sorted(str(k) for k in value if k not in PARAMETERS)
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown parameter; allowed: "
                          + ", ".join(PARAMETERS))
    ranges = tuple((k, *_range(value[k], f"{where}.{k}", par))
                   for k, par in PARAMETERS.items() if k in value)
    return VariationSpec(ranges, name)
