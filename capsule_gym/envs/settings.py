"""Settings of the CapsuleEDS environment: its validated arguments (:class:`EnvSettings`,
built by :func:`make_settings`) and its parameters (actuators, reward, limits, observation
scales, sensors: :class:`EnvParams`).

The parameters are loaded from ``configs/env.yaml`` and overridden by the ``env`` section of
the ``config`` argument, validated like the physics configs (:mod:`capsule_gym.config`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypedDict, cast

import numpy as np

if TYPE_CHECKING:
    from typing_extensions import Unpack

from ..config import (
    ConfigError,
    check_sections,
    config_dir,
    load_yaml,
    number_problem,
    show,
)
from ..physics.fleet import check_work
from ..physics.guideway import IrregularitySpec, resolve_irregularity
from ..physics.model import check_speed, step_plan
from ..physics.params import MODEL_SECTIONS, ModelConfig, check_design, load_model_config
from .params import (
    ACTION_SIZE,
    ACTUATOR_LAG_MAX_STEP,
    EnvParams,
    force_limits_N,
    load_env_params,
)
from .sensors import OBSERVATION_MODES, Sensors
from .variation import VariationSpec, VehicleDraw, apply_to_model, resolve_variation


class EnvKwargs(TypedDict, total=False):
    """The env's keyword arguments, their order and types: the one declaration of them
    (defaults: ``configs/env.yaml``, section ``arguments``; see :func:`env_defaults`)."""

    design: str
    speed_kmh: float | Sequence[float]
    control: str
    irregularity: str | Mapping[str, Any] | Sequence[str | Mapping[str, Any]] | None
    duration_s: float
    control_hz: float
    coil_ripple: bool
    observation: str
    variation: str | Mapping[str, Any] | VariationSpec | None
    config: str | Path | Mapping[str, Any] | None


#: the env's arguments, in the order of its signature (``render_mode`` aside): the one
#: declaration is :class:`EnvKwargs` (a test checks the signature against it)
ENV_ARGUMENTS: tuple[str, ...] = tuple(EnvKwargs.__annotations__)


def env_defaults() -> dict[str, Any]:
    """Default value of each env argument: ``configs/env.yaml``, section ``arguments``, the
    one place they are stated (``config`` defaults to no overrides)."""
    data = load_yaml(config_dir() / "env.yaml").get("arguments")
    if not isinstance(data, Mapping):
        raise ConfigError("env.yaml: section arguments: expected a mapping of the env's "
                          "default arguments")
    unknown = sorted(set(data) - set(ENV_ARGUMENTS))
    if unknown:
        raise ConfigError(f"env.arguments.{unknown[0]}: unknown key; allowed keys: "
                          + ", ".join(ENV_ARGUMENTS))
    return {"config": None, **data}


def env_default(name: str) -> Any:
    """Default of one env argument (see :func:`env_defaults`)."""
    return env_defaults()[name]


Control = Literal["passive", "active"]
ObservationMode = Literal["full", "sensors", "full_preview", "sensors_preview", "privileged"]
CONTROLS: tuple[str, ...] = ("passive", "active")
OBSERVATIONS: tuple[str, ...] = OBSERVATION_MODES


@dataclass(frozen=True)
class EnvSettings:
    """Validated constructor arguments of the environment (see the env docstring)."""

    design: str
    speed_kmh: tuple[float, float]
    control: Control
    #: the guideway spectra: one, or several of which each episode draws one (uniformly)
    irregularity: tuple[IrregularitySpec, ...]
    duration_s: float
    control_hz: float
    coil_ripple: bool
    observation: ObservationMode
    model: ModelConfig
    env: EnvParams
    #: the vehicle variation drawn per episode (``none``: the nominal vehicle)
    variation: VariationSpec = VariationSpec(name="none")

    @property
    def episode_steps(self) -> int:
        return max(1, round(self.duration_s * self.control_hz))

    @property
    def action_size(self) -> int:
        """The action's length: one command per actuator (:data:`~.params.ACTION_SIZE`)
        under active control, none under passive."""
        return ACTION_SIZE if self.control == "active" else 0

    @cached_property
    def nominal_vehicle(self) -> VehicleDraw:
        """The nominal vehicle of this env (:meth:`~.variation.VehicleDraw.nominal`): the
        validated model config with its actuator bandwidth and sensor noise, overrides
        included."""
        sen = self.env.sensors
        return VehicleDraw.nominal(
            self.model, actuator_bandwidth_hz=self.env.actuator.bandwidth_hz,
            accelerometer_noise_m_s2=sen.accelerometer_noise_m_s2, gap_noise_m=sen.gap_noise_m,
            stroke_noise_m=sen.stroke_noise_m)

    @cached_property
    def sensors(self) -> Sensors:
        """What this env's vehicle measures (:class:`~capsule_gym.envs.sensors.Sensors`):
        the observation mode as an object, on the nominal vehicle at the lowest speed."""
        return Sensors(self.observation, self.model, self.env.observation, self.env.sensors,
                       force_limits_N(self.env), self.control_hz, self.speed_kmh[0])


def _float(value: object) -> float:
    """A number as float; a float16/float32 as the decimal it prints as (np.float32(0.05)
    is 0.05, not 0.05000000074505806), so that its episode length stays exact."""
    if isinstance(value, np.floating) and value.dtype.itemsize < 8:
        return float(str(value))
    return float(value)  # type: ignore[arg-type]


def _number(name: str, value: object) -> float:
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    why = number_problem(value)
    if why is not None and "beyond" in why:
        raise ConfigError(f"{name}: {why}; allowed: a positive finite number")
    if why is not None and why.startswith("expected"):
        raise ConfigError(f"{name}: {why}")
    v = _float(value)
    if not math.isfinite(v) or v <= 0:
        raise ConfigError(f"{name}: must be a positive finite number, got {show(value)}")
    return v


def _speed(model: ModelConfig, name: str, value: object) -> float:
    """A speed (Python or numpy number) checked against the model's valid range."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    why = number_problem(value, "a number in km/h")
    if why is not None and not why.startswith("must"):  # NaN, inf: check_speed's message
        raise ConfigError(f"{name}: {why}")
    try:
        return check_speed(model, _float(value))
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(name + msg[len("speed_kmh"):] if msg.startswith("speed_kmh")
                          else msg) from None


def _irregularities(value: object) -> tuple[IrregularitySpec, ...]:
    """The ``irregularity`` argument as specs: one setting (a preset name, a spec mapping or
    None, see :func:`~capsule_gym.physics.guideway.resolve_irregularity`), or a non-empty list
    of settings, one of which each episode draws (uniformly; repeat one to weight it)."""
    if isinstance(value, list | tuple):
        if not value:
            raise ConfigError("irregularity: an empty list; allowed: a preset name, a spec "
                              "mapping, or a non-empty list of them (one drawn per episode)")
        return tuple(resolve_irregularity(item, f"irregularity[{i}]")
                     for i, item in enumerate(value))
    return (resolve_irregularity(value),)  # type: ignore[arg-type]


#: relative tolerance on duration_s x control_hz being a whole number of intervals
WHOLE_INTERVALS_RTOL = 1e-9


def episode_steps(duration_s: float, control_hz: float, rate_name: str = "control_hz") -> int:
    """Intervals in an episode or run: ``duration_s * control_hz``, which must be a whole
    number (to a relative ``WHOLE_INTERVALS_RTOL``), else a one-line error (``rate_name``
    names the rate in it)."""
    n = duration_s * control_hz
    k = round(n)
    if k < 1 or abs(n - k) > WHOLE_INTERVALS_RTOL * max(1.0, n):
        lo = max(1, math.floor(n)) / control_hz
        hi = max(1, math.ceil(n)) / control_hz
        raise ConfigError(
            f"duration_s: {duration_s:g} s is {n:.6g} intervals of 1/{rate_name} = "
            f"{1.0 / control_hz:g} s; allowed: a whole number of intervals (e.g. {lo:.9g} "
            f"or {hi:.9g} s)")
    return int(k)


def _config(config: object) -> dict[str, Any]:
    if isinstance(config, str | Path):
        config = load_yaml(config)
    if config is None:
        return {}
    if not isinstance(config, Mapping):
        raise ConfigError(f"config: expected a YAML path or a mapping with sections design, "
                          f"vehicle, simulation, env; got {type(config).__name__}")
    return check_sections(config, (*MODEL_SECTIONS, "env"))


def make_settings(**kwargs: Unpack[EnvKwargs]) -> EnvSettings:
    """Check every env argument at the boundary and resolve configs (one-line errors).

    Arguments not given take their defaults from :func:`env_defaults`. Python and numpy
    scalars are accepted alike. ``duration_s`` must be a whole number of control intervals;
    the work an episode asks for is bounded (:func:`~capsule_gym.physics.fleet.check_work`).
    """
    unknown = sorted(set(kwargs) - set(ENV_ARGUMENTS))
    if unknown:  # a TypeError, as Python's own for an unexpected keyword argument
        raise TypeError(f"{unknown[0]}: unknown argument; allowed arguments: "
                        + ", ".join(ENV_ARGUMENTS) + ", render_mode")
    a: dict[str, Any] = {**env_defaults(), **kwargs}
    design, speed_kmh, control = a["design"], a["speed_kmh"], a["control"]
    irregularity, duration_s, control_hz = a["irregularity"], a["duration_s"], a["control_hz"]
    coil_ripple, observation, config = a["coil_ripple"], a["observation"], a["config"]
    if not isinstance(design, str):
        raise ConfigError(f"design: {show(design)} is not a design; allowed values: A, B, C")
    check_design(design)
    if not isinstance(control, str) or control not in CONTROLS:
        raise ConfigError(f"control: {show(control)} is not allowed; allowed values: passive, "
                          "active")
    if not isinstance(observation, str) or observation not in OBSERVATIONS:
        raise ConfigError(f"observation: {show(observation)} is not allowed; allowed values: "
                          + ", ".join(OBSERVATIONS))
    if not isinstance(coil_ripple, bool | np.bool_):
        raise ConfigError(f"coil_ripple: expected true or false, got {show(coil_ripple)}")
    duration = _number("duration_s", duration_s)
    hz = _number("control_hz", control_hz)
    steps = episode_steps(duration, hz)
    config = _config(config)
    env_over = config.pop("env", None)
    model = load_model_config(str(design), config)
    envp = load_env_params(env_over)
    if isinstance(speed_kmh, list | tuple) or (isinstance(speed_kmh, np.ndarray)
                                               and speed_kmh.ndim > 0):
        if len(speed_kmh) != 2:
            raise ConfigError(f"speed_kmh: a range must be [lo, hi], got {show(speed_kmh)}")
        lo, hi = (_speed(model, f"speed_kmh[{i}]", v) for i, v in enumerate(speed_kmh))
        if lo > hi:
            raise ConfigError(f"speed_kmh: range [{lo:g}, {hi:g}] has lo > hi")
    else:
        lo = hi = _speed(model, "speed_kmh", speed_kmh)
    specs = _irregularities(irregularity)
    ripple = bool(coil_ripple)
    interval = 1.0 / hz
    for spec in specs:
        check_work(model, hi, interval, steps * interval, spec, coil_ripple=ripple,
                   interval_name="control_hz", duration_name="duration_s")
    tau = envp.actuator.tau_s
    dt = step_plan(model, lo, interval, ripple).dt_s
    if tau > 0 and dt > ACTUATOR_LAG_MAX_STEP * tau:
        raise ConfigError(
            f"env.actuator.bandwidth_hz: {envp.actuator.bandwidth_hz:g} Hz (lag {tau:.3g} s) "
            f"is not resolved by the RK4 step {dt:.3g} s at {lo:g} km/h; allowed: at most "
            f"{ACTUATOR_LAG_MAX_STEP / (2 * math.pi * dt):.4g} Hz here, or 0 (ideal actuator)")
    variation = _variation(a["variation"], model, lo, interval, dt, control == "active")
    return EnvSettings(str(design), (lo, hi), cast(Control, control), specs, duration, hz,
                       ripple, cast(ObservationMode, observation), model, envp, variation)


def _variation(value: object, model: ModelConfig, speed_lo_kmh: float, interval_s: float,
               dt_s: float, active: bool) -> VariationSpec:
    """The ``variation`` argument resolved and checked against the env: the delay within a
    control interval, the fastest actuator resolved by the RK4 step, the heaviest payload
    still levitated at the lowest speed (one-line errors)."""
    spec = resolve_variation(value)  # type: ignore[arg-type]
    delay = spec.get("actuator_delay_s")
    if delay is not None and delay[1] > interval_s * (1 + 1e-12):
        raise ConfigError(f"variation.actuator_delay_s: up to {delay[1]:g} s exceeds the "
                          f"control interval 1/control_hz = {interval_s:g} s; allowed: "
                          f"0 <= delay <= {interval_s:g} s")
    band = spec.get("actuator_bandwidth_hz")
    top = ACTUATOR_LAG_MAX_STEP / (2 * math.pi * dt_s)
    if active and band is not None and band[1] > top:
        raise ConfigError(f"variation.actuator_bandwidth_hz: up to {band[1]:g} Hz is not "
                          f"resolved by the RK4 step {dt_s:.3g} s at {speed_lo_kmh:g} km/h; "
                          f"allowed: at most {top:.4g} Hz here")
    payload = spec.get("payload")
    if payload is not None:
        heavy = resolve_variation({"payload": payload[1]}).corners(model)
        try:
            check_speed(apply_to_model(model, heavy[0]) if heavy else model, speed_lo_kmh)
        except ConfigError as exc:
            raise ConfigError(f"variation.payload: up to {payload[1]:g} (fraction of the "
                              f"carbody mass) does not levitate at {speed_lo_kmh:g} km/h: "
                              f"{exc}") from None
    return spec
