"""The batched environment engine: N capsules on the physics core, with observations,
rewards, limits and episode bookkeeping vectorised over the batch.

:class:`~capsule_gym.envs.env.CapsuleEDSEnv` is its one-vehicle case and
:class:`~capsule_gym.envs.vector_env.CapsuleEDSVectorEnv` its N-vehicle case: one physics code
path (:func:`capsule_gym.physics.core.advance`), one observation and reward code path.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from ..config import ConfigError
from ..physics import core
from ..physics.fleet import Fleet, make_slot, placeholder_slot
from ..physics.model import check_speed
from .params import force_limits_N
from .sensors import CARBODY_IDX
from .settings import EnvSettings
from .task import Task
from .variation import VehicleDraw, apply_to_model


class CapsuleBatch:
    """``n`` capsules with their own random streams, episodes and counters.

    Parameters
    ----------
    n : int
        Number of vehicles.
    settings : EnvSettings
    """

    def __init__(self, n: int, settings: EnvSettings) -> None:
        self.n = n
        self.settings = settings
        cfg = settings.model
        self.cfg = cfg
        self.interval = 1.0 / settings.control_hz
        self.steps_per_episode = settings.episode_steps
        self.active = settings.control == "active"
        self.tau = settings.env.actuator.tau_s if self.active else 0.0
        self.force_max = force_limits_N(settings.env)
        #: the reward, limits and termination (:mod:`.task`)
        self.task = Task(n, settings.env.reward, settings.env.limits, settings.control_hz,
                         self.steps_per_episode, self.force_max)
        self.gap_z = np.zeros((n, 2 * core.NPOS))
        self.gap_y = np.zeros((n, core.NPOS))
        self.stroke_v = np.zeros((n, 4))
        self.stroke_l = np.zeros((n, 2))
        #: what the vehicle measures (fields, scales, noise, kinematics)
        self.sensors = settings.sensors
        self.structure = self.sensors.fields
        #: track offsets (m, from the vehicle centre, positive ahead) of the preview samples
        self.preview_x = self.sensors.preview_x
        self._sensed = False
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(n)]
        # vehicle variation: each vehicle's draw (the nominal one until its first reset)
        self.variation = settings.variation
        self.varied = not self.variation.is_nominal
        self.nominal = settings.nominal_vehicle
        self.draws: list[VehicleDraw] = [self.nominal] * n
        self._draw_arrays = {k: np.array([np.asarray(v, dtype=np.float64)] * n)
                             for k, v in self.nominal.as_dict().items()}
        self._draw_snapshot: dict[str, np.ndarray] | None = None
        # the ``privileged`` observation's draw numbers: built at a reset, not every step
        self._variation_obs: np.ndarray | None = None
        self._nominal_arrays = {k: np.asarray(v, dtype=np.float64)
                                for k, v in self.nominal.as_dict().items()}
        self._noise_groups = self.sensors.noise_layout(self.varied)
        # a placeholder vehicle fills every slot until its first reset; the guideway arrays
        # are sized for the longest episode track (the top speed)
        slot, capacity = placeholder_slot(cfg, settings.speed_kmh, self.interval,
                                          self.steps_per_episode * self.interval,
                                          coil_ripple=settings.coil_ripple,
                                          actuator_tau_s=self.tau)
        self.fleet = Fleet.from_slots([slot] * n, capacity)
        self.speed_kmh = np.full(n, settings.speed_kmh[0])
        self.step_count = np.zeros(n, dtype=np.int64)
        self.rec_s = np.zeros((n, 1, core.NS))
        self.rec_a = np.zeros((n, 1, core.NQ))
        self.clipped = np.zeros(n, dtype=np.int64)
        self.needs_reset = np.ones(n, dtype=bool)

    # ------------------------------------------------------------------ episodes
    def seed(self, i: int, seed: int | None) -> None:
        """Give vehicle ``i`` a fresh random stream (Gymnasium's ``np_random``)."""
        self.rngs[i] = seeding.np_random(seed)[0]

    def reset_one(self, i: int, options: Mapping[str, Any] | None = None) -> None:
        """Start a new episode for vehicle ``i``: draw speed (if a range) and guideway."""
        opts = dict(options or {})
        unknown = sorted(set(opts) - {"speed_kmh"})
        if unknown:
            raise ConfigError(f"options.{unknown[0]}: unknown reset option; allowed: speed_kmh")
        rng = self.rngs[i]
        lo, hi = self.settings.speed_kmh
        if "speed_kmh" in opts:
            speed = check_speed(self.cfg, opts["speed_kmh"])
            if not lo <= speed <= hi:
                raise ConfigError(f"options.speed_kmh: {speed:g} outside the env's range "
                                  f"[{lo:g}, {hi:g}] km/h")
        elif hi > lo:
            speed = float(rng.uniform(lo, hi))
        else:
            speed = lo
        specs = self.settings.irregularity
        # one spectrum: no draw, so that a single-preset env's stream is what it always was
        spec = specs[0] if len(specs) == 1 else specs[int(rng.integers(len(specs)))]
        duration = self.steps_per_episode * self.interval
        if self.varied:
            drawn: list[VehicleDraw] = []

            def vehicle(r: np.random.Generator) -> tuple[Any, float, float]:
                d = self.variation.draw(r, self.nominal)
                drawn.append(d)
                if not self.active:  # no actuators: their lag and delay do not apply
                    return apply_to_model(self.cfg, d), 0.0, 0.0
                return apply_to_model(self.cfg, d), d.actuator_tau_s, d.actuator_delay_s

            slot = make_slot(self.cfg, speed, self.interval, duration, spec, rng,
                             coil_ripple=self.settings.coil_ripple, vehicle=vehicle)
            self.draws[i] = drawn[0]
            for key, val in drawn[0].as_dict().items():
                self._draw_arrays[key][i] = val
            self._draw_snapshot = None
            self._variation_obs = None
        else:
            slot = make_slot(self.cfg, speed, self.interval, duration, spec, rng,
                             coil_ripple=self.settings.coil_ripple, actuator_tau_s=self.tau)
        self.fleet.load_slot(i, slot)
        # guideway input and accelerations at t = 0 (the first observation)
        f = self.fleet
        core.evaluate(f.states[i:i + 1], f.times[i:i + 1], f.params[i:i + 1],
                      f.prof[i:i + 1], f.u[i:i + 1], f.averaged[i:i + 1], f.exc[i:i + 1],
                      self.rec_a[i:i + 1, 0])
        self.speed_kmh[i] = speed
        self.step_count[i] = 0
        self.rec_s[i] = 0.0
        self.task.reset(i)
        self.clipped[i] = 0
        self.needs_reset[i] = False
        self._sensed = False

    def variation_info(self) -> dict[str, np.ndarray]:
        """Every vehicle's draw (:meth:`~.variation.VehicleDraw.as_dict`), batched: each key
        a read-only array of shape (n,) or (n, k) (per-bogie pairs, per-channel biases), a
        snapshot that later draws do not change."""
        if self._draw_snapshot is None:
            snap = {k: v.copy() for k, v in self._draw_arrays.items()}
            for v in snap.values():
                v.flags.writeable = False
            self._draw_snapshot = snap
        return dict(self._draw_snapshot)

    # ------------------------------------------------------------------ stepping
    def forces_from_action(self, action: np.ndarray) -> np.ndarray:
        """Normalised actions (n, 6) in [-1, 1] to commanded forces (N); clipping counted."""
        a = np.asarray(action, dtype=np.float64)
        clipped = np.clip(a, -1.0, 1.0)
        self.clipped += np.count_nonzero(clipped != a, axis=1)
        return clipped * self.force_max

    def step(self, forces: np.ndarray | None) -> dict[str, Any]:
        """Advance all vehicles one control interval under commanded ``forces`` (n, 6)."""
        f = self.fleet
        if forces is not None:
            f.u[:] = forces
        core.advance(f.states, f.times, f.params, f.prof, f.u, f.dt, f.nsub, f.averaged, 1,
                     self.rec_s, self.rec_a, f.msq, f.exc, f.status)
        self.step_count += 1
        self._sensed = False
        return self.evaluate()

    def _gaps_and_strokes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        # reward and sensors observation both need them: computed once per new state
        if not self._sensed:
            f = self.fleet
            core.sense(f.states, f.params, f.exc, self.gap_z, self.gap_y, self.stroke_v,
                       self.stroke_l)
            self._sensed = True
        return self.gap_z, self.gap_y, self.stroke_v, self.stroke_l

    def evaluate(self) -> dict[str, Any]:
        """Reward, termination and info for the state after a step (or at reset): the
        task's (:meth:`~capsule_gym.envs.task.Task.evaluate`, the formula in
        :mod:`capsule_gym.envs.task`) and the episode's running records."""
        applied = self.applied_forces()
        z_gap, y_gap, sv, sl = self._gaps_and_strokes()
        out = self.task.evaluate(msq=self.fleet.msq, acc5=self.rec_a[:, 0, CARBODY_IDX],
                                 applied=applied, gaps_strokes=(z_gap, y_gap, sv, sl),
                                 status=self.fleet.status, step_count=self.step_count)
        t = np.maximum(self.fleet.times, 1e-12)
        rms_v = np.sqrt(self.fleet.msq[:, core.MSQ_VV] / t)
        rms_l = np.sqrt(self.fleet.msq[:, core.MSQ_LL] / t)
        return {
            "reward": out["reward"], "terminated": out["terminated"],
            "truncated": out["truncated"], "reward_terms": out["reward_terms"],
            "rms_acc_vertical_m_s2": rms_v,
            "rms_acc_lateral_m_s2": rms_l,
            # the names before units were in the keys, kept for compatibility (m/s^2)
            "rms_acc_vertical": rms_v.copy(),
            "rms_acc_lateral": rms_l.copy(),
            "actuator_force_N": applied,
            "action_clipped": self.clipped.copy(),
            "termination_reason": out["termination_reason"],
            "speed_kmh": self.speed_kmh.copy(),
            "time_s": self.fleet.times.copy(),
            "carbody_acc_m_s2": self.rec_a[:, 0, [core.ZC, core.YC]],
            "secondary_stroke_m": np.concatenate([sv, sl], axis=1),
        }

    def applied_forces(self) -> np.ndarray:
        """Forces the actuators apply now (N): the lagged state, or the command if ideal."""
        if not self.active:
            return np.zeros((self.n, core.NU))
        if self.varied:  # each vehicle its own actuator lag (0: ideal)
            lagged = self.fleet.params[:, core.P_TAU] > 0
            return np.where(lagged[:, None], self.fleet.states[:, 2 * core.NQ:], self.fleet.u)
        if self.tau > 0:
            return self.fleet.states[:, 2 * core.NQ:].copy()
        return self.fleet.u.copy()

    # ------------------------------------------------------------------ observations
    def guideway_preview(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertical profile and lateral alignment (m), (n, PREVIEW_POINTS) each, at the
        track offsets :attr:`preview_x` from the vehicle centre (rearmost rear magnet to
        the leading front magnet): the input the front bogie's magnets have passed over
        and measured, which the rear bogie meets next. The physics core's own guideway
        interpolation (:func:`~capsule_gym.physics.core.profile_at`)."""
        f = self.fleet
        z = np.empty((self.n, self.preview_x.size))
        y = np.empty_like(z)
        core.profile_at(f.times, f.params, f.prof, self.preview_x, z, y)
        return z, y

    def observation_size(self) -> int:
        """Length of this batch's observation vector."""
        return self.sensors.size

    def observe(self) -> np.ndarray:
        """Scaled, clipped float32 observations (n, obs_dim) of the current state
        (:meth:`~capsule_gym.envs.sensors.Sensors.observe`)."""
        return self.sensors.observe(
            states=self.fleet.states, acc=self.rec_a[:, 0, :],
            force=self.applied_forces() / self.force_max, speed_kmh=self.speed_kmh,
            gaps_strokes=self._gaps_and_strokes, guideway=self.guideway_preview,
            noise=self.sensors.draw_noise(self.rngs, self._noise_groups),
            draws=self._draw_arrays, exc=self.fleet.exc, variation=self._variation())

    def _variation(self) -> np.ndarray | None:
        """The ``privileged`` observation's draw numbers
        (:meth:`~capsule_gym.envs.sensors.Sensors.variation_vector`), rebuilt only after a
        reset drew a vehicle; None for the other modes."""
        if not self.sensors.has_variation:
            return None
        if self._variation_obs is None:
            self._variation_obs = self.sensors.variation_vector(self._draw_arrays,
                                                                self._nominal_arrays)
        return self._variation_obs
