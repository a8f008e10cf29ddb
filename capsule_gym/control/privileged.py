"""The privileged channel: how a reference controller is told the vehicle it runs on.

Every controller runs on its observation alone (:class:`~.controllers.Controller`:
``reset(n, mask)`` at episode starts, ``act(obs)``): the vehicle it is on may differ from
the nominal one, and it is never told how. A **privileged** controller is a reference, not
a controller a vehicle could run: it also reads what no vehicle measures, the vehicle's
draw (:class:`~capsule_gym.envs.variation.VehicleDraw`, what the env reports in
``info["variation"]``). It says so with the class attribute ``privileged = True`` (the
registry's :attr:`~.registry.ControllerSpec.privileged`) and has
``set_context(draws, mask)`` (:class:`PrivilegedController`); the known-vehicle LQG
(``known_lqg``, ``known_preview_lqg``: :class:`~.lqg.KnownLQGController`) is one.

The channel, at every episode start:

1. ``controller.reset(n, mask)``, as for every controller;
2. :func:`tell_vehicles` ``(controller, draws, mask)``: one draw per vehicle, ``mask`` the
   vehicles whose episode starts (None: all). :func:`vehicle_draws` rebuilds the draws from
   the info of the single env (``reset``'s) or of the vector env (``reset``'s, and every
   ``step``'s: after an autoreset its rows hold the new episodes' vehicles).

:func:`~capsule_gym.control.evaluate.run_episodes` (``context=``) and the benchmark do it.
A loop of one's own, on the vector env with its default (next-step) autoreset::

    obs, info = venv.reset(seed=0)
    ctl.reset(n)
    tell_vehicles(ctl, vehicle_draws(info["variation"]))
    starts = np.zeros(n, dtype=bool)
    while True:
        obs, reward, terminated, truncated, info = venv.step(ctl.act(obs))
        if starts.any():  # these rows were reset by this step: new vehicles
            ctl.reset(n, starts)
            tell_vehicles(ctl, vehicle_draws(info["variation"]), starts)
        starts = terminated | truncated

(with ``autoreset_mode="same_step"`` the rows that end are reset in the same step:
``starts = terminated | truncated`` before the ``if``.) :func:`tell_vehicles` refuses a
controller that is not privileged in one line, so that a draw is never silently dropped on
a controller that cannot use it; a privileged controller that acts on a vehicle it was not
told of raises.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..config import ConfigError
from ..envs.variation import VehicleDraw

#: what a context callback takes: the draws, one per vehicle, and the mask of the vehicles
#: whose episode starts (None: all)
ContextFn = Callable[[Sequence[VehicleDraw], "np.ndarray | None"], None]


@runtime_checkable
class PrivilegedController(Protocol):
    """A controller that is also told each vehicle's draw (the module docstring)."""

    name: str
    privileged: bool

    def reset(self, n: int, mask: np.ndarray | None = None) -> None: ...

    def act(self, obs: np.ndarray) -> np.ndarray: ...

    def set_context(self, draws: Sequence[VehicleDraw], mask: np.ndarray | None = None
                    ) -> None: ...


def is_privileged(controller: object) -> bool:
    """Whether ``controller`` reads the privileged channel (``privileged = True``)."""
    return getattr(controller, "privileged", False) is True


def tell_vehicles(controller: object, draws: Sequence[VehicleDraw],
                  mask: np.ndarray | None = None) -> None:
    """Tell a privileged ``controller`` the draw of each vehicle whose episode starts.

    Parameters
    ----------
    controller : PrivilegedController
        The controller; one that is not privileged is refused (a one-line
        :class:`~capsule_gym.config.ConfigError`), before anything is done.
    draws : sequence of VehicleDraw
        One draw per vehicle of the batch (:func:`vehicle_draws`).
    mask : ndarray of bool, shape (n,), optional
        The vehicles whose episode starts (their draws are read); None: all.
    """
    if not is_privileged(controller):
        name = getattr(controller, "name", type(controller).__name__)
        raise ConfigError(f"controller {name}: is not privileged and is never told the "
                          "vehicle (it runs on its observation alone); allowed: a "
                          "privileged controller (privileged = True, e.g. known_lqg, "
                          "known_preview_lqg)")
    controller.set_context(draws, mask)  # type: ignore[attr-defined]


def context_channel(controller: object) -> ContextFn | None:
    """The context callback of ``controller`` for
    :func:`~capsule_gym.control.evaluate.run_episodes`: :func:`tell_vehicles` on it if it
    is privileged, else None (it is told nothing)."""
    return partial(tell_vehicles, controller) if is_privileged(controller) else None


def vehicle_draws(variation: Mapping[str, Any]) -> list[VehicleDraw]:
    """The vehicles of an env's ``info["variation"]``, one per vehicle.

    Parameters
    ----------
    variation : mapping
        The single env's (each value a number or a tuple: one vehicle) or the vector env's
        (each value an array whose first axis is the vehicle; its ``_``-masks are ignored).

    Returns
    -------
    list of VehicleDraw
        One draw (single env) or ``num_envs`` draws (vector env), in the env's order.
    """
    if not isinstance(variation, Mapping):
        raise ConfigError("variation: expected the env's info['variation'] (a mapping), got "
                          f"{type(variation).__name__}")
    fields = [f.name for f in dataclasses.fields(VehicleDraw)]
    missing = [f for f in fields if f not in variation]
    if missing:
        raise ConfigError(f"variation: {missing[0]!r} is missing; expected the info"
                          "['variation'] of a CapsuleEDS env (keys: " + ", ".join(fields) + ")")
    batched = all(isinstance(variation[f], np.ndarray) for f in fields)
    if not batched:
        return [VehicleDraw(**{f: _value(variation[f]) for f in fields})]  # type: ignore[arg-type]
    n = {int(np.shape(variation[f])[0]) for f in fields}
    if len(n) != 1:
        raise ConfigError("variation: its arrays differ in their number of vehicles "
                          f"({sorted(n)}); expected a vector env's info['variation']")
    return [VehicleDraw(**{f: _value(variation[f][i]) for f in fields})  # type: ignore[arg-type]
            for i in range(n.pop())]


def _value(v: Any) -> float | tuple[float, ...]:
    """One vehicle's value of a draw field: a number, or a tuple (per bogie, per channel)."""
    a = np.asarray(v, dtype=np.float64)
    return float(a) if a.ndim == 0 else tuple(float(x) for x in a.reshape(-1))
