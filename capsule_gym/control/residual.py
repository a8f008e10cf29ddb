"""Residual policies: a learned correction on top of a classical controller.

The action sent to the env is ::

    a = clip(a_base(obs) + scale * a_agent(obs), -1, 1)

where ``a_base`` is a classical controller of the registry that may serve as a base
(:data:`~capsule_gym.control.registry.RESIDUAL_BASES`: the full-state LQR and preview LQR,
or, on the vehicle's sensors, skyhook and the robust LQG and robust preview LQG) and
``a_agent``
the network's action in [-1, 1]. This is residual policy learning (Silver et
al., "Residual Policy Learning", 2018; Johannink et al., "Residual Reinforcement Learning
for Robot Control", ICRA 2019): the base controller carries what a short discount cannot
see, and the agent learns what the base's linear law does not know.

Why it is needed here: the discount that makes the comfort task learnable (gamma 0.8, a
horizon of ~5 control steps, ``configs/agents/``) sees the acceleration of the next steps,
not the drift of a secondary stroke over a guideway wavelength of seconds. On the `paper`
guideway the strokes stay small and a policy that lets the carbody "float" beats the LQR;
on the `rough` benchmark guideway (German low interference, wavelengths up to 305 m, ~0.5 Hz
at 600 km/h) the carbody must follow the guideway's long waves and the LQR's infinite
horizon wins. The agent's share is ``scale`` of the actuator range, so exploration around
the base controller never takes the vehicle far from it.

A residual policy records its base (``meta.json`` key ``residual``: the controller, the
scale and the gains it was trained with), so that it runs the same base wherever it is
loaded, whatever ``configs/controllers.yaml`` says later.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, get_args, get_type_hints

import numpy as np

from ..config import ConfigError, check_range, from_dict, optional_from_dict, show, to_dict
from ..envs.settings import EnvSettings
from .controllers import Controller, DesignGains, load_gains
from .registry import RESIDUAL_BASES, ControllerSpec, controller_spec


@dataclass(frozen=True)
class ResidualSpec:
    """The base of a residual policy: ``controller`` and the agent's share ``scale``.

    Attributes
    ----------
    controller : str
        The base controller, one of :data:`RESIDUAL_BASES` (each runs on one observation
        mode: ``lqr`` on ``"full"``, ``robust_lqg`` on ``"sensors"``, ...).
    scale : float
        The agent's action is multiplied by it before it is added to the base's, in
        (0, 1]: the agent commands at most ``scale`` of the actuator range.
    """

    controller: str = "lqr"
    scale: float = 0.3

    def __post_init__(self) -> None:
        if self.controller not in RESIDUAL_BASES:
            raise ConfigError(f"controller: {self.controller!r} is not allowed; "
                              "allowed values: " + ", ".join(RESIDUAL_BASES))
        check_range(self, "scale", 0.0, 1.0, lo_open=True)


def parse_residual(value: Any, where: str = "residual") -> ResidualSpec | None:
    """``None`` or a mapping to a validated :class:`ResidualSpec` (``None`` stays
    ``None``)."""
    return optional_from_dict(ResidualSpec, value, where, "dict(controller='lqr', scale=0.3)")


def compose(base: np.ndarray, agent: np.ndarray, scale: float) -> np.ndarray:
    """The env action of a residual policy: ``clip(base + scale * agent, -1, 1)``."""
    out = np.clip(np.asarray(base, np.float64) + scale * np.asarray(agent, np.float64),
                  -1.0, 1.0)
    return out.astype(np.float32)


class ResidualBase:
    """The base controller of a residual policy, and the composition with the agent.

    Parameters
    ----------
    spec : ResidualSpec
        Base controller and scale.
    settings : EnvSettings
        The env the policy runs in (its observation must be the base's).
    weights : gains dataclass or mapping, optional
        The base's gains (its part of :class:`~.controllers.DesignGains`: ``LQRWeights``,
        ``LQGWeights``, ``SkyhookGains``); default: the design's tuned ones
        (``configs/controllers.yaml``).
    """

    def __init__(self, spec: ResidualSpec, settings: EnvSettings,
                 weights: Any = None) -> None:
        need = RESIDUAL_BASES[spec.controller]
        if settings.observation != need:
            raise ConfigError(f"residual: a residual on the {spec.controller} needs "
                              f"observation={need!r}, got {settings.observation!r}")
        base = controller_spec(spec.controller)
        kind = _gains_class(base)  # the gains dataclass of this controller
        w: Any
        if weights is None:  # the design's tuned gains, read only when none are given
            w = base.gains_of(load_gains(settings.design))
        elif isinstance(weights, kind):
            w = weights
        elif isinstance(weights, Mapping):
            w = from_dict(kind, weights, "residual.weights")
        else:
            raise ConfigError(f"residual.weights: a {kind.__name__} or a mapping, got "
                              f"{type(weights).__name__}")
        self.spec = spec
        self.weights = w
        self.controller: Controller = base.build(settings, w)

    def for_settings(self, settings: EnvSettings) -> ResidualBase:
        """The same base (controller, scale, weights) for another env, with its own state."""
        return ResidualBase(self.spec, settings, self.weights)

    def record(self) -> dict[str, Any]:
        """What ``meta.json`` stores under ``residual``."""
        return {"controller": self.spec.controller, "scale": self.spec.scale,
                "weights": to_dict(self.weights)}

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        self.controller.reset(n, mask)

    def act(self, obs: np.ndarray, agent: np.ndarray) -> np.ndarray:
        """The env action for raw (unnormalised) ``obs`` and the agent's action on it."""
        return compose(self.controller.act(obs), agent, self.spec.scale)


def _gains_class(spec: ControllerSpec) -> type:
    """The gains dataclass of a classical controller with gains (the type of its first
    field of :class:`~.controllers.DesignGains`), without reading any tuned gains."""
    hint = get_type_hints(DesignGains)[spec.gains[0]]
    kinds = [a for a in get_args(hint) if a is not type(None)] or [hint]
    return kinds[0]


def base_from_meta(meta: Mapping[str, Any], settings: EnvSettings) -> ResidualBase | None:
    """The recorded base of a policy's ``meta.json`` (None for a plain policy)."""
    rec = meta.get("residual")
    if rec is None:
        return None
    if not isinstance(rec, Mapping) or "weights" not in rec:
        raise ConfigError("residual: expected a JSON object with controller, scale and "
                          f"weights, got {show(rec)}")
    spec = parse_residual({k: v for k, v in rec.items() if k != "weights"},
                          "policy residual")
    assert spec is not None
    return ResidualBase(spec, settings, rec["weights"])
