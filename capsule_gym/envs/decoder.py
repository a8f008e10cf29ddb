"""Observations back to physical quantities: the inverse of the engine's scaling.

A controller that reads the env's observation vector (rather than the simulator) needs the
state in SI units, the speed in km/h and the force limits that scale its actions.
:class:`ObservationDecoder` gives them, read by name through the published observation
structure (:func:`~capsule_gym.envs.observation.observation_structure`) and scaled by the
engine's own factors (:func:`~capsule_gym.envs.settings.full_obs_scale`,
:func:`~capsule_gym.envs.settings.force_limits_N`): nothing is restated here. The secondary
stroke kinematics (carbody point minus bogie point at the 6 actuators) are read off the
core's (:func:`capsule_gym.physics.linear.stroke_matrix`).
"""

from __future__ import annotations

import numpy as np

from ..physics.layout import CARBODY, NQ
from ..physics.linear import stroke_matrix
from ..physics.model import param_row
from .observation import observation_structure
from .settings import EnvSettings, force_limits_N, full_obs_scale


class ObservationDecoder:
    """What a controller needs to know of the env: scales, stroke kinematics, force limits.

    Parameters
    ----------
    settings : EnvSettings
        The env whose observations are decoded (its observation mode, scales and limits).

    Attributes
    ----------
    fields : dict
        Field name -> slice of the observation vector (:func:`observation_structure`).
    acc_scale, speed_scale : float
        The observation scales of accelerations (m/s^2) and speed (km/h).
    force_max : ndarray
        Force limit of each actuator (N, 6): an action of 1 commands it.
    dt : float
        Control interval (s).
    stroke : ndarray
        Stroke matrix S (6 x 15): strokes = S q (carbody point minus bogie point).
    """

    def __init__(self, settings: EnvSettings) -> None:
        self.settings = settings
        op = settings.env.observation
        self.obs_mode = settings.observation
        self.fields = observation_structure(settings.observation)
        self.inv_scale = 1.0 / full_obs_scale(settings.env)[: 2 * NQ]
        self.acc_scale = op.acc_scale_m_s2
        self.speed_scale = op.speed_scale_kmh
        self.force_max = force_limits_N(settings.env)
        self.dt = 1.0 / settings.control_hz
        row = param_row(settings.model, settings.speed_kmh[0], coil_ripple=False)
        self.stroke = stroke_matrix(row)  # stroke = S q: carbody point minus bogie point
        carbody = list(CARBODY)
        self.stroke_carbody = np.zeros_like(self.stroke)
        self.stroke_carbody[:, carbody] = self.stroke[:, carbody]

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
