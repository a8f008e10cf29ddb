"""The published observation structure of CapsuleEDS-v1: name -> slice, per mode.

Everything that reads an observation (controllers, renderer, tests, users) reads it by name
through :func:`observation_structure`, as MuJoCo's v5 environments publish theirs. Adding a
field here moves every reader with it; nothing else spells an index.

``"full"``: the state relative to equilibrium, carbody accelerations, actuator forces, speed.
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
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..physics.layout import ACTUATOR_NAMES, CARBODY, DOF_NAMES, NPOS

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
OBSERVATION_MODES: tuple[str, ...] = tuple(_FIELDS)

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
}


#: what a controller reads, by class: ``sensors`` (what a vehicle measures),
#: ``sensors_preview`` (the same and the guideway its front gap sensors measured ahead) and
#: ``privileged`` (the simulator's state, which no vehicle has); a controller is compared
#: with the rivals of its own class (:func:`information_class`)
INFORMATION_CLASSES: tuple[str, ...] = ("sensors", "sensors_preview", "privileged")


def information_class(observation: str) -> str:
    """The information class (:data:`INFORMATION_CLASSES`) of observation mode
    ``observation``: ``sensors`` and ``sensors_preview`` are their own class; ``full``,
    ``full_preview`` and any mode reading the simulator's state are ``privileged``.
    A one-line error names ``observation`` and the modes for anything else."""
    _check_mode(observation)
    return observation if observation in ("sensors", "sensors_preview") else "privileged"


def has_preview(mode: str) -> bool:
    """Whether observation ``mode`` carries the guideway preview."""
    _check_mode(mode)
    return mode.endswith("_preview")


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


