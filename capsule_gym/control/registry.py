"""The controllers capsule-gym knows, in one table: :data:`CONTROLLERS`.

Each :class:`ControllerSpec` says how one controller is made and run:

* its class (a classical controller, built from the env settings and its gains), or none
  for a learned one, whose network and settings come from a policy folder (its shipped
  folder below ``policies/`` is :attr:`ControllerSpec.policy_folder`);
* the observation mode it reads (a learned one reads what it was trained on: its
  ``meta.json``);
* where its gains come from: the fields of :class:`~.controllers.DesignGains`
  (``configs/controllers.yaml``), the first that is set;
* whether a residual policy may build on it (:data:`RESIDUAL_BASES`);
* whether it is privileged: told each vehicle's draw, which no vehicle measures
  (:mod:`capsule_gym.control.privileged`; the known-vehicle LQG).

:func:`~capsule_gym.control.factory.make_controller`, the benchmark, residual policies and
the command line read this table. Adding a controller is one entry here (with its class
and, if it is tuned, its field in ``DesignGains``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ..config import ConfigError
from ..envs.settings import EnvSettings
from .controllers import (
    Controller,
    DesignGains,
    LQRController,
    PassiveController,
    PreviewLQRController,
)
from .lqg import (
    KnownLQGController,
    KnownPreviewLQGController,
    LQGController,
    PreviewLQGController,
    RobustLQRController,
)
from .mpc import MPCController, PreviewMPCController
from .skyhook import SkyhookController


@dataclass(frozen=True)
class ControllerSpec:
    """How one controller is made and run (see the module docstring).

    Attributes
    ----------
    name : str
        The controller's name (``make_controller``, the benchmark's rows, the CLI).
    make : callable or None
        Classical controller: its class, called ``make(settings)`` when ``gains`` is empty,
        else ``make(settings, gains)``. None: a learned controller (a policy folder).
    observation : str or None
        Observation mode it reads; for a learned controller the mode its shipped policy
        must have been trained on (checked when it is loaded), or None: as the policy was
        trained (``meta.json``).
    gains : tuple of str
        Fields of :class:`~.controllers.DesignGains` holding its gains, in order of
        preference (the first that is set is used); empty: it has no gains.
    control : str
        The env's ``control`` it runs with (``"passive"``: no actuators).
    policy_folder : str or None
        A learned controller's shipped policy, below the policy folder; ``{design}`` is
        replaced by the design.
    residual_base : bool
        Whether a residual policy may build on it (it then needs ``observation``).
    privileged : bool
        Whether it knows what no vehicle measures although its observation is a vehicle's
        (e.g. a design on each vehicle draw's true model): the benchmark then classes it
        ``privileged`` (:func:`capsule_gym.studies.benchmark_spec.row_class`).
    """

    name: str
    make: Callable[..., Controller] | None
    observation: str | None
    gains: tuple[str, ...] = ()
    control: str = "active"
    policy_folder: str | None = None
    residual_base: bool = False
    privileged: bool = False

    @property
    def learned(self) -> bool:
        """Whether it is a trained policy (loaded from a folder) rather than a class."""
        return self.make is None

    def gains_of(self, gains: DesignGains) -> Any:
        """Its part of a design's tuned gains (the first of :attr:`gains` that is set)."""
        for field in self.gains:
            value = getattr(gains, field)
            if value is not None:
                return value
        raise ConfigError(f"controller {self.name}: no gains among {', '.join(self.gains)}")

    def env_kwargs(self, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
        """``env_kwargs`` with the observation and control this classical controller runs
        with."""
        kw = {**env_kwargs, "observation": self.observation}
        if self.control != "active":
            kw["control"] = self.control
        return kw

    def build(self, settings: EnvSettings, gains: Any = None) -> Controller:
        """The classical controller for ``settings`` with its own ``gains`` (its part of a
        :class:`~.controllers.DesignGains`, :meth:`gains_of`; ignored if it has none)."""
        if self.make is None:
            raise ConfigError(f"controller {self.name}: a learned controller is loaded from "
                              "its policy folder, not built")
        if not self.gains:
            return self.make(settings)
        return self.make(settings, gains)


#: every controller, in the order the benchmark reports them
CONTROLLERS: tuple[ControllerSpec, ...] = (
    ControllerSpec("passive", PassiveController, "full", control="passive"),
    ControllerSpec("skyhook", SkyhookController, "sensors", gains=("skyhook",),
                   residual_base=True),
    ControllerSpec("lqr", LQRController, "full", gains=("lqr",), residual_base=True),
    ControllerSpec("preview_lqr", PreviewLQRController, "full_preview",
                   gains=("preview_lqr", "lqr"), residual_base=True),
    ControllerSpec("policy", None, None, policy_folder="{design}"),
    ControllerSpec("policy_preview", None, None, policy_folder="{design}_preview"),
    # output feedback on the vehicle's sensors (Kalman filter + LQR), and the weights tuned
    # against the vehicle variation (tools/regenerate/tune_lqg.py)
    ControllerSpec("lqg", LQGController, "sensors", gains=("lqg",)),
    ControllerSpec("preview_lqg", PreviewLQGController, "sensors_preview",
                   gains=("preview_lqg",)),
    ControllerSpec("robust_lqr", RobustLQRController, "full", gains=("robust_lqr",)),
    ControllerSpec("robust_lqg", LQGController.robust, "sensors", gains=("robust_lqg",),
                   residual_base=True),
    ControllerSpec("robust_preview_lqg", PreviewLQGController.robust, "sensors_preview",
                   gains=("robust_preview_lqg",), residual_base=True),
    # privileged references: the LQG (preview LQG) designed on each vehicle draw's own
    # model parameters and actuator bandwidth, told them at each episode start
    ControllerSpec("known_lqg", KnownLQGController, "sensors", gains=("lqg",),
                   privileged=True),
    ControllerSpec("known_preview_lqg", KnownPreviewLQGController, "sensors_preview",
                   gains=("preview_lqg",), privileged=True),
    # learned on the vehicle's sensors, trained on varied vehicles
    # (tools/regenerate/train_sensor_policies.py)
    ControllerSpec("sensor_policy", None, "sensors", policy_folder="{design}_sensors"),
    ControllerSpec("sensor_policy_preview", None, "sensors_preview",
                   policy_folder="{design}_sensors_preview"),
    # a learned identifier of the vehicle scheduling the LQG designed on it
    # (capsule_gym.control.adaptive; tools/regenerate/train_adaptive.py)
    ControllerSpec("adaptive_lqg", None, "sensors", policy_folder="{design}_adaptive"),
    ControllerSpec("adaptive_preview_lqg", None, "sensors_preview",
                   policy_folder="{design}_adaptive_preview"),
    # model predictive control under the force, stroke and gap limits on the LQG's filter,
    # with the LQG's weights (configs/mpc.yaml: horizon and solver)
    ControllerSpec("mpc", MPCController, "sensors", gains=("lqg",)),
    ControllerSpec("robust_mpc", MPCController.robust, "sensors", gains=("robust_lqg",)),
    ControllerSpec("preview_mpc", PreviewMPCController, "sensors_preview",
                   gains=("preview_lqg",)),
    ControllerSpec("robust_preview_mpc", PreviewMPCController.robust, "sensors_preview",
                   gains=("robust_preview_lqg",)),
)
BY_NAME: dict[str, ControllerSpec] = {c.name: c for c in CONTROLLERS}
NAMES: tuple[str, ...] = tuple(BY_NAME)
#: controllers a residual policy may build on, and the observation each needs
RESIDUAL_BASES: dict[str, str] = {c.name: c.observation for c in CONTROLLERS
                                  if c.residual_base and c.observation is not None}


def controller_spec(name: str, what: str = "controller") -> ControllerSpec:
    """The entry of ``name``; a one-line error naming ``what`` and the allowed values."""
    try:
        return BY_NAME[name]
    except (KeyError, TypeError):
        raise ConfigError(f"{what}: {name!r} is not known; allowed values: "
                          + ", ".join(NAMES)) from None
