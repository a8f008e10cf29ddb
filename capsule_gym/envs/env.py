"""CapsuleEDS-v1: the single Gymnasium environment (one vehicle of the batched engine)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..physics.layout import EXC_Y, EXC_Z, YC, ZC
from .engine import CapsuleBatch
from .settings import EnvSettings, make_settings
from .variation import VariationSpec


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
    return spaces.Box(-1.0, 1.0, (settings.action_size,), np.float32)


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
    ``env.actuator.vertical_force_max_kN`` / ``lateral_force_max_kN`` into commanded
    forces: 0/1 front bogie left/right vertical, 2/3 rear bogie left/right vertical, 4/5
    front/rear lateral (positive lifts the carbody / pushes it left). Each goes through a
    first-order lag (``env.actuator.bandwidth_hz``). Values outside [-1, 1] are clipped and
    counted in ``info["action_clipped"]``; NaN or inf raises. ``control="passive"``: an
    empty ``Box(-1, 1, (0,))``. The force limits are sized to the task (``docs/env.md``):
    the ``rough`` benchmark scenario is where they bind.

    ## Observation Space

    ``Box(-10, 10, float32)``, scaled to order one and clipped (scales in
    ``configs/env.yaml``).

    The fields are published by name in ``env.unwrapped.observation_structure`` (field ->
    slice, :func:`capsule_gym.envs.sensors.observation_structure`); read them by name.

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

    ``"privileged"`` (193): what no vehicle measures, for teachers, critics and contextual
    policies (read the fields a deployable policy should not see by name, as CARL hides its
    context): the ``"full"`` fields, the guideway under each of the 8 magnet positions
    (vertical input and rate, lateral input and rate), the guideway at the preview's points
    (exact, where the preview modes carry the gap sensors' noise) and
    the vehicle's draw as numbers (``info["variation"]``, each (draw - nominal) / nominal;
    0 is the nominal vehicle). The guideway beyond the leading magnet is not in it: each
    episode's track ends a few metres past the leading magnet's last position.

    | index | field | size | unit |
    |---|---|---|---|
    | 0-14 | ``q`` | 15 | m or rad / displacement_scale_m, rotation_scale_rad |
    | 15-29 | ``dq`` | 15 | m/s or rad/s / velocity_scale_m_s, rotation_rate_scale_rad_s |
    | 30-34 | ``carbody_acc`` | 5 | m/s^2 or rad/s^2 / acc_scale_m_s2, rotation_acc_scale_rad_s2 |
    | 35-40 | ``actuator_force`` | 6 | applied force / its maximum |
    | 41 | ``speed`` | 1 | km/h / speed_scale_kmh |
    | 42-73 | ``guideway`` | 32 | m, m/s / gap_scale_m, velocity_scale_m_s: z, dz/dt, y, dy/dt |
    | 74-105 | ``guideway_vertical`` | 32 | m / gap_scale_m (exact), rearmost to leading magnet |
    | 106-137 | ``guideway_lateral`` | 32 | m / gap_scale_m (exact), rearmost to leading magnet |
    | 138-192 | ``variation`` | 55 | (draw - nominal) / nominal (Sensors.variation_vector) |

    ``"full"`` and ``"full_preview"`` are privileged too (no vehicle measures its state),
    but not a superset of ``"sensors"``: they hold no guideway, which the gap sensors see.

    ## Rewards

    Per step ``reward = 1 - cost / C_max`` in [0, 1], nothing on termination; the cost is a
    weighted sum of ride comfort (the mean square floor accelerations, vertical and
    lateral), actuator force, secondary stroke and magnet gap terms; each term, divided by
    C_max, in ``info["reward_terms"]``. The formula, its parameters (``env.reward`` in
    ``configs/env.yaml``) and its bound C_max are stated once, in :mod:`capsule_gym.envs.task`.

    **Contract: ending early never pays.** No policy scores more (discounted or not) by
    ending an episode than by carrying on at the worst possible cost (proof:
    ``docs/env.md``; ``tests/envs/test_task.py`` checks it). Per-step rewards of the
    reference controllers are in ``docs/experiments.md``.

    ``info["rms_acc_vertical_m_s2"]`` and ``info["rms_acc_lateral_m_s2"]`` hold the
    episode's running RMS carbody acceleration at the centre (m/s^2; ``rms_acc_vertical``
    and ``rms_acc_lateral``, the same values, are kept for compatibility).
    ``info["actuator_force_N"]`` holds the applied forces.

    ## Starting State

    At rest in the static equilibrium of the episode's speed (magnets at their running
    height). The guideway is a new irregularity realisation drawn from ``np_random``; it
    fades in over its first 50 m. A speed range draws the speed first, then a list of
    irregularity settings draws one of them.

    ## Episode End

    ``terminated`` when any magnet's vertical gap deviation exceeds
    ``env.limits.magnet_vertical_m`` (m), a lateral one exceeds ``magnet_lateral_m``, a
    secondary stroke exceeds its limit (``stroke_vertical_m``, ``stroke_lateral_m``), or the
    state stops being finite (the interval is rolled back, so no NaN is
    returned). ``info["termination_reason"]`` names the cause. ``truncated`` at
    ``duration_s``.

    ## Arguments

    Keyword arguments; their defaults are the signature's, which are those of
    ``configs/env.yaml`` (section ``arguments``, read by the vector env, passive runs, the
    benchmark and the CLI; a test keeps the two equal).

    * ``design``: ``"A"``, ``"B"`` or ``"C"``, the levitation-coil design.
    * ``speed_kmh``: the speed (km/h), or ``[lo, hi]`` drawn per episode. It must be above
      lift-off and at most 1000.
    * ``control``: ``"active"`` or ``"passive"``.
    * ``irregularity``: a preset name (``"paper"``, ``"none"``, ``"fra1"``..``"fra6"``,
      ``"german-low"``, ``"german-high"``) or a spec dict; or a list of them, one drawn per
      episode with equal probability (``["paper", "german-low"]``: domain randomisation over
      the benchmark's two guideways; repeat an entry to weight it).
    * ``duration_s``: episode length (s), a whole number of control intervals.
    * ``control_hz``: control rate (Hz).
    * ``coil_ripple``: the coil-passing ripple (Eqs. 18 and 33), on or off.
    * ``observation``: ``"full"``, ``"sensors"``, ``"full_preview"``, ``"sensors_preview"``
      (with the guideway preview of the front bogie's gap sensors) or ``"privileged"``.
    * ``variation``: the vehicle variation, ``"none"`` (the nominal vehicle); a preset of
      ``configs/variation.yaml`` (``"realistic"``: payload, secondary stiffness and damping
      per bogie, EDS primary damping, actuator bandwidth and delay, sensor noise and bias)
      or a spec dict (parameter -> ``[lo, hi]`` or a fixed number,
      :mod:`capsule_gym.envs.variation`). Each episode draws one vehicle from
      ``np_random``, after the guideway (a seed's guideway does not depend on it), and
      ``info["variation"]`` reports it (SI units; per-bogie values front, rear). The
      controllers are never told the draw.
    * ``config``: a YAML path or a dict of overrides with sections ``design``, ``vehicle``,
      ``simulation`` and ``env``, validated like the physics configs.
    * ``render_mode``: ``None``, ``"rgb_array"`` or ``"human"``.

    Any other keyword is refused with the allowed names (a one-line ``TypeError``).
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

    def __init__(self, render_mode: str | None = None, *, design: str = "A",
                 speed_kmh: float | Sequence[float] = 600.0, control: str = "active",
                 irregularity: str | Mapping[str, Any] | Sequence[str | Mapping[str, Any]]
                 | None = "paper",
                 duration_s: float = 30.0, control_hz: float = 100.0, coil_ripple: bool = True,
                 observation: str = "full",
                 variation: str | Mapping[str, Any] | VariationSpec | None = "none",
                 config: str | Path | Mapping[str, Any] | None = None,
                 **unknown: Any) -> None:
        modes = self._metadata["render_modes"]
        if render_mode is not None and (not isinstance(render_mode, str)
                                        or render_mode not in modes):
            raise ValueError(f"render_mode: {render_mode!r} is not allowed; allowed values: "
                             "None, 'human', 'rgb_array'")
        self.settings = make_settings(  # ``unknown``: refused there, naming the allowed ones
            design=design, speed_kmh=speed_kmh, control=control, irregularity=irregularity,
            duration_s=duration_s, control_hz=control_hz, coil_ripple=coil_ripple,
            observation=observation, variation=variation, config=config, **unknown)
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
