"""CapsuleEDS-v0: the single Gymnasium environment (one vehicle of the batched engine)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..physics.layout import EXC_Y, EXC_Z, YC, ZC
from .engine import CapsuleBatch
from .settings import EnvKwargs, EnvSettings, make_settings

if TYPE_CHECKING:
    from typing_extensions import Unpack


def check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Validate an action at the boundary: shape and finiteness, one-line errors."""
    if isinstance(action, str | bytes):
        raise ValueError(f"action: expected an array of numbers of shape {shape}, got a string")
    try:
        a = np.asarray(action, dtype=np.float64) if action is not None else np.zeros(0)
    except (TypeError, ValueError):
        raise ValueError(f"action: expected an array of numbers of shape {shape}, got "
                         f"{type(action).__name__} {str(action)[:40]!r}") from None
    if a.shape != shape:
        raise ValueError(f"action: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("action: contains NaN or inf; allowed: finite numbers "
                         "(values outside [-1, 1] are clipped)")
    return a


def scalar_info(info: Mapping[str, Any], i: int) -> dict[str, Any]:
    """The ``i``-th vehicle's entries of a batched info dict, as plain Python values."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        if k in ("reward", "terminated", "truncated"):
            continue
        if isinstance(v, dict):
            out[k] = {kk: float(vv[i]) for kk, vv in v.items()}
        elif isinstance(v, np.ndarray) and v.ndim > 1:
            out[k] = v[i].copy()
        elif isinstance(v, np.ndarray) and v.dtype == object:
            out[k] = str(v[i])
        elif isinstance(v, np.ndarray) and np.issubdtype(v.dtype, np.integer):
            out[k] = int(v[i])
        else:
            out[k] = float(v[i])
    return out


def observation_space(batch: CapsuleBatch) -> spaces.Box:
    clip = batch.settings.env.observation.clip
    return spaces.Box(-clip, clip, (batch.observation_size(),), np.float32)


def action_space(settings: EnvSettings) -> spaces.Box:
    n = 6 if settings.control == "active" else 0
    return spaces.Box(-1.0, 1.0, (n,), np.float32)


class CapsuleEDSEnv(gym.Env[np.ndarray, np.ndarray]):
    """Maglev capsule on a sidewall electrodynamic suspension, for ride-comfort control.

    ## Description

    A 15-DOF capsule (carbody plus front and rear bogie; bounce, lateral, roll, pitch and
    yaw of each) runs at constant speed over an irregular guideway. Its 16 superconducting
    magnets are levitated and guided by the paper's equivalent EDS stiffness model
    (levitation-coil design A, B or C, with the coil-passing ripple). The secondary
    suspension carries six optional actuators. The goal is ride comfort: small carbody
    accelerations. Passive mode reproduces the paper's baseline; this environment is the
    one-vehicle case of :class:`~capsule_gym.envs.vector_env.CapsuleEDSVectorEnv`.

    ## Action Space

    ``control="active"``: ``Box(-1, 1, (6,), float32)``, scaled by
    ``env.actuator.vertical_force_max_kN`` / ``lateral_force_max_kN`` (default 0.3 kN each)
    into commanded forces: 0/1 front bogie left/right vertical, 2/3 rear bogie left/right
    vertical, 4/5 front/rear lateral (positive lifts the carbody / pushes it left). Each goes
    through a first-order lag (``env.actuator.bandwidth_hz``, default 10 Hz). Values
    outside [-1, 1] are clipped and counted in ``info["action_clipped"]``; NaN or inf
    raises. ``control="passive"``: an empty ``Box(-1, 1, (0,))``.

    The scale is the task's: on the ``paper`` guideway skyhook and the LQR peak at
    0.07-0.17 kN (at most 0.55 of the limit, 300-900 km/h, designs A-C), while standard
    exploration stays benign: uniform random actions, PPO's initial Gaussian (std 1) and
    SAC's initial tanh-Gaussian run 30 s episodes to the end at ~3.5x passive RMS
    acceleration. The ``rough`` benchmark scenario (German guideway spectrum) is where
    the limit binds.

    ## Observation Space

    ``Box(-10, 10, float32)``, scaled to order one and clipped (scales in
    ``configs/env.yaml``).

    The fields are published by name in ``env.unwrapped.observation_structure`` (field ->
    slice, :func:`capsule_gym.envs.observation.observation_structure`); read them by name.

    ``"full"`` (42): the 15 displacements and 15 rates relative to equilibrium (order of
    Eq. 37), the 5 carbody accelerations (bounce, lateral, roll, pitch, yaw), the 6 applied
    actuator forces (zero when passive) and the speed:

    | index | field | size | unit |
    |---|---|---|---|
    | 0-14 | ``q`` | 15 | m or rad / displacement_scale_m, rotation_scale_rad |
    | 15-29 | ``dq`` | 15 | m/s or rad/s / velocity_scale_m_s, rotation_rate_scale_rad_s |
    | 30-34 | ``carbody_acc`` | 5 | m/s^2 or rad/s^2 / acc_scale_m_s2, rotation_acc_scale_rad_s2 |
    | 35-40 | ``actuator_force`` | 6 | applied force / its maximum |
    | 41 | ``speed`` | 1 | km/h / speed_scale_kmh |

    ``"sensors"`` (43): what a vehicle can measure, with noise: accelerometers at the 6
    actuator points (4 vertical, 2 lateral), the 16 vertical (left side first) and 8 lateral
    magnet gap deviations, the 6 secondary strokes, the 6 actuator load cells and the speed:

    | index | field | size | unit |
    |---|---|---|---|
    | 0-5 | ``accelerometer`` | 6 | m/s^2 / acc_scale_m_s2 (with noise) |
    | 6-21 | ``gap_vertical`` | 16 | m / gap_scale_m (with noise) |
    | 22-29 | ``gap_lateral`` | 8 | m / gap_scale_m (with noise) |
    | 30-35 | ``stroke`` | 6 | m / stroke_scale_m (with noise) |
    | 36-41 | ``actuator_force`` | 6 | applied force / its maximum |
    | 42 | ``speed`` | 1 | km/h / speed_scale_kmh |

    ``"full_preview"`` (106) and ``"sensors_preview"`` (107): ``"full"`` / ``"sensors"``
    followed by the guideway preview: the vertical profile and lateral alignment (m, with
    the gap sensors' noise) at 32 evenly spaced track points from the rearmost rear-bogie
    magnet to the leading front-bogie magnet. Every magnet meets the same guideway at its
    own track position, so the front bogie's gap sensors (gap = magnet position minus
    guideway, the magnet position from the bogie's accelerometers) have measured these
    points during the last (bogie spacing + magnet span) / v seconds, and the rear bogie
    meets them within the next spacing / v: the sensors a real vehicle has, nothing read
    from the future. The preview LQR (``capsule_gym.control.controllers``) uses it.

    | index | field | size | unit |
    |---|---|---|---|
    | 0-14 | ``q`` | 15 | m or rad / displacement_scale_m, rotation_scale_rad |
    | 15-29 | ``dq`` | 15 | m/s or rad/s / velocity_scale_m_s, rotation_rate_scale_rad_s |
    | 30-34 | ``carbody_acc`` | 5 | m/s^2 or rad/s^2 / acc_scale_m_s2, rotation_acc_scale_rad_s2 |
    | 35-40 | ``actuator_force`` | 6 | applied force / its maximum |
    | 41 | ``speed`` | 1 | km/h / speed_scale_kmh |
    | 42-73 | ``preview_vertical`` | 32 | m / gap_scale_m (with noise), rearmost to leading magnet |
    | 74-105 | ``preview_lateral`` | 32 | m / gap_scale_m (with noise), rearmost to leading magnet |

    | index | field | size | unit |
    |---|---|---|---|
    | 0-5 | ``accelerometer`` | 6 | m/s^2 / acc_scale_m_s2 (with noise) |
    | 6-21 | ``gap_vertical`` | 16 | m / gap_scale_m (with noise) |
    | 22-29 | ``gap_lateral`` | 8 | m / gap_scale_m (with noise) |
    | 30-35 | ``stroke`` | 6 | m / stroke_scale_m (with noise) |
    | 36-41 | ``actuator_force`` | 6 | applied force / its maximum |
    | 42 | ``speed`` | 1 | km/h / speed_scale_kmh |
    | 43-74 | ``preview_vertical`` | 32 | m / gap_scale_m (with noise), rearmost to leading magnet |
    | 75-106 | ``preview_lateral`` | 32 | m / gap_scale_m (with noise), rearmost to leading magnet |

    ## Rewards

    Per step, a cost in [0, C_max] (``env.reward`` in ``configs/env.yaml``; each term, divided
    by C_max, in ``info["reward_terms"]``):

    * ``comfort``: ``w_v c(ms_v) + w_l c(ms_l)``, ms the mean square carbody vertical /
      lateral acceleration over the control interval, averaged over ``floor_points_m``
      (exact: integrated in the RK4 loop; with ``iso_weighting``, ISO 2631 Wk / Wd weighted
      samples), and ``c(ms) = log(1 + min(ms, a_max^2) / a_ref^2)`` (``comfort_form: log``;
      ``rms``: the square root of the ratio; ``quadratic``: the ratio), a_ref =
      ``acc_scale_m_s2`` (0.2 mm/s^2), a_max = ``acc_max_m_s2`` (0.1 m/s^2). Halving the
      RMS acceleration gains ~2 ln 2 = 1.39 per axis at the passive level and at the LQR's.
    * ``force_penalty``: ``w_f mean(min((F / F_max)^2, 1))`` of the applied forces.
    * ``stroke_penalty``: ``w_s min(max_i (s_i / l_i)^2, 1)``, the largest of the six
      secondary strokes against its limit. Cancelling the secondary stiffness (letting the
      carbody "float") removes most of the acceleration until a stroke reaches its limit;
      this term (w_s = 20) makes the strokes pay for it as they grow.

    Each term lies between 0 and its bound, so 0 <= cost <= C_max = (w_v + w_l)
    c(a_max^2) + w_f + w_s (45.36 by default; ``RewardParams.cost_bound``). The reward is
    normalised by C_max. ``formulation: offset`` (default): ``reward = 1 - cost / C_max``
    (the ``offset`` term is 1), in [0, 1], and nothing extra on termination.
    ``formulation: penalty``: ``reward = -cost / C_max``, in [-1, 0], and
    ``termination_penalty = -(steps left)`` on termination.

    **Ending early never pays, by construction.** Take any policy and an episode of N
    steps that terminates after step T < N with rewards r_1..r_T. Let the same episode
    instead continue from T, with any rewards r'_{T+1}..r'_N the env can give. Offset: every
    r' >= 0, so the terminated return sum(r_t) <= sum(r_t) + sum(r'_t). Penalty: every
    r' >= -1, so sum(r_t) - (N - T) <= sum(r_t) + sum(r'_t). The same holds for
    discounted returns (gamma^t > 0, and sum_{k<N-T} gamma^k <= N - T). So no policy
    scores more by ending an episode than by carrying on at the worst possible cost: a
    policy that ends episodes can beat passive only by what it earned while running
    (``tests/test_task.py`` checks this with ramps, biases and stroke pumping of each
    actuator channel and mode on A/B/C at 300/600/900 km/h).

    Measured per-step rewards (default env, 600 km/h, ``paper``, coil ripple on, seeds
    0 and 1, 30 s; ``python agents/measure_rewards.py``):

    | controller | reward / step A, B, C | RMS vert / lat, A (mm/s^2) | peak force / limit, A |
    |---|---|---|---|
    | passive (and zero action) | 0.752, 0.746, 0.748 | 3.44 / 2.72 | 0 |
    | uniform random actions | 0.639, 0.638, 0.638 | 12.4 / 9.3 | 0.90 / 0.92 |
    | PPO's initial Gaussian (std 1, clipped) | 0.621, 0.620, 0.620 | 15.1 / 10.9 | 0.98 / 0.96 |
    | SAC's initial tanh-Gaussian (std 1) | 0.634, 0.633, 0.633 | 13.3 / 9.6 | 0.90 / 0.91 |
    | skyhook (``sensors``) | 0.886, 0.878, 0.877 | 0.79 / 0.64 | 0.33 / 0.46 |
    | LQR (``full``) | 0.933, 0.927, 0.930 | 0.60 / 0.28 | 0.28 / 0.39 |
    | preview LQR (``full_preview``) | 0.995, 0.993, 0.993 | 0.077 / 0.026 | 0.30 / 0.41 |

    No episode of these ended early (30 s each); peak force vertical / lateral. Exploration
    costs ~1.5x passive per step in the reward's cost (C_max (1 - reward)) and ~3.5-4.5x
    passive's RMS acceleration (13-20x its mean square).

    ``info["rms_acc_vertical"]`` and ``info["rms_acc_lateral"]`` hold the episode's running
    RMS carbody acceleration at the centre (m/s^2). ``info["actuator_force_N"]`` holds the
    applied forces.

    ## Starting State

    At rest in the static equilibrium of the episode's speed (magnets at their running
    height). The guideway is a new irregularity realisation drawn from ``np_random``; it
    fades in over its first 50 m. A speed range draws the speed first, then a list of
    irregularity settings draws one of them.

    ## Episode End

    ``terminated`` when any magnet's vertical gap deviation exceeds
    ``env.limits.magnet_vertical_m`` (0.03 m, below the force maximum of the fits), a lateral
    one exceeds ``magnet_lateral_m`` (0.04 m), a secondary stroke exceeds its limit
    (0.05 m), or the state stops being finite (the interval is rolled back, so no NaN is
    returned). ``info["termination_reason"]`` names the cause. ``truncated`` at
    ``duration_s``.

    ## Arguments

    All keyword arguments; their defaults are stated once, in ``configs/env.yaml`` (section
    ``arguments``), and read by the env, the vector env, passive runs and the benchmark.

    * ``design``: ``"A"`` (default), ``"B"`` or ``"C"``, the levitation-coil design.
    * ``speed_kmh``: the speed, 600 by default, or ``[lo, hi]`` drawn per episode. It must be
      above lift-off and at most 1000.
    * ``control``: ``"active"`` (default) or ``"passive"``.
    * ``irregularity``: a preset name (``"paper"`` by default, ``"none"``, ``"fra1"``..``"fra6"``,
      ``"german-low"``, ``"german-high"``) or a spec dict; or a list of them, one drawn per
      episode with equal probability (``["paper", "german-low"]``: domain randomisation over
      the benchmark's two guideways; repeat an entry to weight it).
    * ``duration_s``: episode length, 30 s by default.
    * ``control_hz``: control rate, 100 Hz by default.
    * ``coil_ripple``: the coil-passing ripple, on (True) by default.
    * ``observation``: ``"full"`` (default), ``"sensors"``, ``"full_preview"`` or
      ``"sensors_preview"`` (with the guideway preview of the front bogie's gap sensors).
    * ``variation``: the vehicle variation, ``"none"`` by default (the nominal vehicle); a
      preset of ``configs/variation.yaml`` (``"realistic"``: payload, secondary stiffness and
      damping per bogie, EDS primary damping, actuator bandwidth and delay, sensor noise
      and bias) or a spec dict (parameter -> ``[lo, hi]`` or a fixed number,
      :mod:`capsule_gym.envs.variation`). Each episode draws one vehicle from
      ``np_random``, after the guideway (a seed's guideway does not depend on it), and
      ``info["variation"]`` reports it (SI units; per-bogie values front, rear). The
      controllers are never told the draw.
    * ``config``: a YAML path or a dict of overrides with sections ``design``, ``vehicle``,
      ``simulation`` and ``env``, validated like the physics configs.
    * ``render_mode``: ``None``, ``"rgb_array"`` or ``"human"``.
    """

    _metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    # A property, so that gym.make leaves a bad render_mode to __init__'s one-line error
    # (Gymnasium skips its render-mode handling for an entry point whose metadata is one;
    # this env renders "human" and "rgb_array" natively, so nothing else is lost).
    @property
    def metadata(self) -> dict[str, Any]:
        return self._metadata

    @metadata.setter
    def metadata(self, value: dict[str, Any]) -> None:
        self._metadata = value

    def __init__(self, render_mode: str | None = None, **kwargs: Unpack[EnvKwargs]) -> None:
        modes = self._metadata["render_modes"]
        if render_mode is not None and (not isinstance(render_mode, str)
                                        or render_mode not in modes):
            raise ValueError(f"render_mode: {render_mode!r} is not allowed; allowed values: "
                             "None, 'human', 'rgb_array'")
        self.settings = make_settings(**kwargs)
        self.batch = CapsuleBatch(1, self.settings)
        self.observation_space = observation_space(self.batch)
        #: field name -> slice of the observation vector (see the docstring's tables)
        self.observation_structure = dict(self.batch.structure)
        self.action_space = action_space(self.settings)
        self.render_mode = render_mode
        # frames are emitted once per control step
        self.metadata = {**self.metadata, "render_fps": float(self.settings.control_hz)}
        self._renderer: Any = None
        self._last: dict[str, Any] | None = None
        self._variation: dict[str, Any] = {}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.batch.rngs[0] = self.np_random  # the env's np_random drives the episode
        self.batch.reset_one(0, options)
        info = self.batch.evaluate()
        info["reward_terms"] = {k: np.zeros(1) for k in info["reward_terms"]}
        self._last = info
        obs = self.batch.observe()[0]
        if self._renderer is not None:
            self._renderer.reset()
        self._push_frame()
        self._variation = self.batch.draws[0].as_dict()
        return obs, {**scalar_info(info, 0), "variation": dict(self._variation)}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool,
                                                dict[str, Any]]:
        if self.batch.needs_reset[0]:
            raise RuntimeError("step: the episode has ended (or never started); call reset()")
        a = check_action(action, tuple(self.action_space.shape or ()))
        forces = self.batch.forces_from_action(a[None, :]) if a.size else None
        info = self.batch.step(forces)
        self._last = info
        obs = self.batch.observe()[0]
        terminated = bool(info["terminated"][0])
        truncated = bool(info["truncated"][0])
        if terminated or truncated:
            self.batch.needs_reset[0] = True
        self._push_frame()
        return obs, float(info["reward"][0]), terminated, truncated, {
            **scalar_info(info, 0), "variation": dict(self._variation)}

    # ------------------------------------------------------------------ rendering
    def _push_frame(self) -> None:
        if self.render_mode is None:
            return
        if self._renderer is None:
            from .render import CapsuleRenderer

            self._renderer = CapsuleRenderer(self.settings.model.vehicle)
        b = self.batch
        acc = b.rec_a[0, 0]
        guide = b.fleet.exc[0][:, [EXC_Z, EXC_Y]]
        self._renderer.push(float(b.fleet.times[0]), b.fleet.states[0, :15].copy(),
                            (float(acc[ZC]), float(acc[YC])), guide,
                            speed_kmh=float(b.speed_kmh[0]))

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render: no render_mode was set when the env was made")
            return None
        if self._renderer is None:
            self._push_frame()
        frame = self._renderer.frame()
        if self.render_mode == "human":
            from .render import show_frame

            show_frame(frame)
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
