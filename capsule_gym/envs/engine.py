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
from .observation import (
    has_preview,
    observation_size,
    observation_structure,
    preview_offsets_m,
)
from .settings import EnvSettings, force_limits_N, full_obs_scale
from .variation import VehicleDraw, apply_to_model

CARBODY = (core.ZC, core.YC, core.RC, core.PC, core.WC)
CARBODY_IDX = np.array(CARBODY)

#: Termination reasons reported in ``info["termination_reason"]`` ("" while running).
REASONS: tuple[str, ...] = (
    "", "magnet_gap_vertical", "magnet_gap_lateral", "secondary_stroke_vertical",
    "secondary_stroke_lateral", "non_finite_state",
)

_REASONS_ARR = np.array(REASONS, dtype=object)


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
        veh = cfg.vehicle
        self.interval = 1.0 / settings.control_hz
        self.steps_per_episode = settings.episode_steps
        self.active = settings.control == "active"
        self.tau = settings.env.actuator.tau_s if self.active else 0.0
        self.force_max = force_limits_N(settings.env)
        # geometry for gaps, strokes and floor points (vectorised over the batch)
        # accelerometer positions of the sensors observation (the actuator points)
        self.xb = np.array([0.5 * veh.bogie_spacing_m, -0.5 * veh.bogie_spacing_m])
        self.bs = veh.secondary_half_track_m
        self.hc = veh.secondary_height_carbody_m
        pts = np.asarray(settings.env.reward.floor_points_m, dtype=float)
        # floor point acceleration = W @ (a_z, a_y, a_roll, a_pitch, a_yaw)
        self.w_vert = np.stack([np.ones(len(pts)), np.zeros(len(pts)), pts[:, 1], -pts[:, 0],
                                np.zeros(len(pts))], axis=1)
        self.w_lat = np.stack([np.zeros(len(pts)), np.ones(len(pts)), -pts[:, 2],
                               np.zeros(len(pts)), pts[:, 0]], axis=1)
        # mean over floor points of (w . a)^2 = sum over pairs k <= l of c_kl a_k a_l:
        # the core integrates the products a_k a_l, so the reward is a dot product
        self.msq_to_vert = self._pair_weights(self.w_vert)
        self.msq_to_lat = self._pair_weights(self.w_lat)
        self.gap_z = np.zeros((n, 2 * core.NPOS))
        self.gap_y = np.zeros((n, core.NPOS))
        self.stroke_v = np.zeros((n, 4))
        self.stroke_l = np.zeros((n, 2))
        self.obs_inv_scale = 1.0 / full_obs_scale(settings.env)
        self.structure = observation_structure(settings.observation)
        self.preview = has_preview(settings.observation)
        #: track offsets (m, from the vehicle centre, positive ahead) of the preview samples
        self.preview_x = preview_offsets_m(veh)
        self._sensed = False
        self.iso = settings.env.reward.iso_weighting
        # C_max, fixed by the reward parameters: computed once, not every step
        self.cost_bound = settings.env.reward.cost_bound
        if self.iso:
            from ..comfort import StreamingWeighting

            self.wk = StreamingWeighting("Wk", settings.control_hz, n * len(pts))
            self.wd = StreamingWeighting("Wd", settings.control_hz, n * len(pts))
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(n)]
        # vehicle variation: each vehicle's draw (the nominal one until its first reset)
        self.variation = settings.variation
        self.varied = not self.variation.is_nominal
        sen = settings.env.sensors
        self.nominal = VehicleDraw.nominal(
            cfg, actuator_bandwidth_hz=settings.env.actuator.bandwidth_hz,
            accelerometer_noise_m_s2=sen.accelerometer_noise_m_s2, gap_noise_m=sen.gap_noise_m,
            stroke_noise_m=sen.stroke_noise_m)
        self.draws: list[VehicleDraw] = [self.nominal] * n
        self._draw_arrays = {k: np.array([np.asarray(v, dtype=np.float64)] * n)
                             for k, v in self.nominal.as_dict().items()}
        self._draw_snapshot: dict[str, np.ndarray] | None = None
        self._noise_groups = self._noise_layout()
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
        self.msq_prev = np.zeros((n, core.NMSQ))
        self.clipped = np.zeros(n, dtype=np.int64)
        self.needs_reset = np.ones(n, dtype=bool)

    @staticmethod
    def _pair_weights(w: np.ndarray) -> np.ndarray:
        out = np.zeros(core.NMSQ)
        for m, (k, j) in enumerate(core.MSQ_PAIRS):
            out[m] = np.mean(w[:, k] * w[:, j]) * (1.0 if k == j else 2.0)
        return out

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
        self.msq_prev[i] = 0.0
        self.clipped[i] = 0
        self.needs_reset[i] = False
        self._sensed = False
        if self.iso:
            k = len(self.settings.env.reward.floor_points_m)
            idx = np.arange(i * k, (i + 1) * k)
            self.wk.reset(idx)
            self.wd.reset(idx)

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
        """Reward, termination and info for the state after a step (or at reset).

        Per step, cost = w_v c(ms_v) + w_l c(ms_l) + w_f mean(min((F / F_max)^2, 1))
        + w_s stroke_cost(max_i (s_i / l_i)^2) over the six strokes
        + w_g stroke_cost(max_j (g_j / L_j)^2) over the magnet gap deviations (vertical and
        lateral, over their limits), with the comfort cost c(ms) = phi(min(ms, a_max^2) / a_ref^2)
        (:meth:`~capsule_gym.envs.settings.RewardParams.comfort_of`,
        :meth:`~capsule_gym.envs.settings.RewardParams.stroke_cost`). Every term is at least 0
        and at most its bound, so
        0 <= cost <= C_max = (w_v + w_l) c(a_max^2) + w_f + w_s + w_g
        (:attr:`~capsule_gym.envs.settings.RewardParams.cost_bound`). The reward is
        normalised by C_max: the ``offset`` formulation returns 1 - cost / C_max (in
        [0, 1]) and nothing on termination; the ``penalty`` formulation returns
        -cost / C_max, and -(steps left) on termination.
        Either way ending early never pays (proof in the env docstring, "Rewards").
        """
        st = self.settings.env
        rew = st.reward
        lim = st.limits
        dmsq = self.fleet.msq - self.msq_prev
        self.msq_prev = self.fleet.msq.copy()
        acc5 = self.rec_a[:, 0, CARBODY_IDX]
        if self.iso:
            av = (acc5[:, None, :] * self.w_vert[None]).sum(axis=2).reshape(-1)
            al = (acc5[:, None, :] * self.w_lat[None]).sum(axis=2).reshape(-1)
            ms_v = (self.wk(av) ** 2).reshape(self.n, -1).mean(axis=1)
            ms_l = (self.wd(al) ** 2).reshape(self.n, -1).mean(axis=1)
        else:
            # row-wise sums, not BLAS: a vehicle's reward must not depend on the batch size
            ms_v = (dmsq * self.msq_to_vert).sum(axis=1) / self.interval
            ms_l = (dmsq * self.msq_to_lat).sum(axis=1) / self.interval
        # a NaN mean square (an overflowing interval, rolled back below) costs nothing here
        # (nan_to_num only when one is not finite: the same values, a tenth of the time)
        if not (np.isfinite(ms_v).all() and np.isfinite(ms_l).all()):
            ms_v = np.nan_to_num(ms_v, nan=0.0, posinf=0.0)
            ms_l = np.nan_to_num(ms_l, nan=0.0, posinf=0.0)
        comfort = -(rew.vertical_weight * rew.comfort_of(ms_v)
                    + rew.lateral_weight * rew.comfort_of(ms_l))
        applied = self.applied_forces()
        force_pen = -rew.force_weight / core.NU * np.minimum(
            np.square(applied / self.force_max), 1.0).sum(1)
        z_gap, y_gap, sv, sl = self._gaps_and_strokes()
        # the largest of the six strokes: one stroke near its limit ends the episode
        stroke_pen = -rew.stroke_weight * rew.stroke_cost(np.maximum(
            np.square(sv / lim.stroke_vertical_m).max(1),
            np.square(sl / lim.stroke_lateral_m).max(1)))
        # the same cost on the largest magnet gap deviation: the levitation's own limit
        gap_pen = -rew.gap_weight * rew.stroke_cost(np.maximum(
            np.square(z_gap / lim.magnet_vertical_m).max(1),
            np.square(y_gap / lim.magnet_lateral_m).max(1)))
        reason = np.zeros(self.n, dtype=np.int64)
        checks = [
            (np.abs(z_gap).max(axis=1) > lim.magnet_vertical_m, 1),
            (np.abs(y_gap).max(axis=1) > lim.magnet_lateral_m, 2),
            (np.abs(sv).max(axis=1) > lim.stroke_vertical_m, 3),
            (np.abs(sl).max(axis=1) > lim.stroke_lateral_m, 4),
            (self.fleet.status != 0, 5),
        ]
        for hit, code in reversed(checks):  # the first listed reason wins
            reason[hit] = code
        terminated = reason != 0
        # the NaN that ended a run never reaches a reward: its interval was rolled back
        comfort[terminated & (self.fleet.status != 0)] = 0.0
        # normalised by C_max: every per-step reward in [0, 1] (offset) or [-1, 0] (penalty)
        bound = self.cost_bound
        comfort /= bound
        force_pen /= bound
        stroke_pen /= bound
        gap_pen /= bound
        left = np.maximum(self.steps_per_episode - self.step_count, 0)
        if rew.formulation == "offset":
            offset = np.ones(self.n)
            term_pen = np.zeros(self.n)
        else:
            offset = np.zeros(self.n)
            term_pen = np.where(terminated, -1.0 * left, 0.0)
        truncated = ~terminated & (self.step_count >= self.steps_per_episode)
        reward = offset + comfort + force_pen + stroke_pen + gap_pen + term_pen
        t = np.maximum(self.fleet.times, 1e-12)
        rms_v = np.sqrt(self.fleet.msq[:, core.MSQ_VV] / t)
        rms_l = np.sqrt(self.fleet.msq[:, core.MSQ_LL] / t)
        return {
            "reward": reward, "terminated": terminated, "truncated": truncated,
            "reward_terms": {"offset": offset, "comfort": comfort, "force_penalty": force_pen,
                             "stroke_penalty": stroke_pen, "gap_penalty": gap_pen,
                             "termination_penalty": term_pen},
            "rms_acc_vertical_m_s2": rms_v,
            "rms_acc_lateral_m_s2": rms_l,
            # the names before units were in the keys, kept for compatibility (m/s^2)
            "rms_acc_vertical": rms_v.copy(),
            "rms_acc_lateral": rms_l.copy(),
            "actuator_force_N": applied,
            "action_clipped": self.clipped.copy(),
            "termination_reason": _REASONS_ARR[reason],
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
        and measured, which the rear bogie meets next. The same cubic Hermite
        interpolation of the profile samples as the physics core's excitation."""
        f = self.fleet
        p = f.params
        dx = p[:, core.P_DX][:, None]
        n_samp = f.prof.shape[2]
        u = ((p[:, core.P_V] * f.times)[:, None] + self.preview_x[None, :]
             - p[:, core.P_X0][:, None]) / dx
        k = np.clip(np.floor(u).astype(np.int64), 0, n_samp - 2)
        r = u - k
        r2, r3 = r * r, r * r * r
        h00 = 2 * r3 - 3 * r2 + 1
        h10 = (r3 - 2 * r2 + r) * dx
        h01 = -2 * r3 + 3 * r2
        h11 = (r3 - r2) * dx
        rows = np.arange(self.n)[:, None]
        out = []
        for val, slope in ((0, 1), (2, 3)):
            v0, v1 = f.prof[rows, val, k], f.prof[rows, val, k + 1]
            d0, d1 = f.prof[rows, slope, k], f.prof[rows, slope, k + 1]
            out.append(h00 * v0 + h10 * d0 + h01 * v1 + h11 * d1)
        return out[0], out[1]

    # ------------------------------------------------------------------ observations
    def observation_size(self) -> int:
        """Length of this batch's observation vector."""
        return observation_size(self.settings.observation)

    def _noise_layout(self) -> list[tuple[str, int]]:
        """The noisy sensor groups of this batch and their widths, in the order each
        vehicle draws them: accelerometers, gaps, strokes (``sensors`` modes, when a noise
        level or the variation is on), then the preview's vertical and lateral points
        (preview modes, when the gap noise or the variation is on)."""
        sen = self.settings.env.sensors
        st = self.structure

        def size(*keys: str) -> int:
            return sum(st[k].stop - st[k].start for k in keys)

        groups: list[tuple[str, int]] = []
        if "accelerometer" in st and (self.varied or sen.accelerometer_noise_m_s2
                                      or sen.gap_noise_m or sen.stroke_noise_m):
            groups += [("accelerometer", size("accelerometer")),
                       ("gaps", size("gap_vertical", "gap_lateral")),
                       ("strokes", size("stroke"))]
        if self.preview and (self.varied or sen.gap_noise_m):
            groups += [("preview_vertical", size("preview_vertical")),
                       ("preview_lateral", size("preview_lateral"))]
        return groups

    def _sensor_noise(self) -> dict[str, np.ndarray]:
        """This step's standard normal draws of every noisy sensor group
        (:meth:`_noise_layout`), (n, k) each: each vehicle draws from its own stream, once
        per step. One call per vehicle gives the numbers one call per group gives (a
        Generator fills an array from its stream in order)."""
        groups = self._noise_groups
        if not groups:
            return {}
        z = np.stack([r.standard_normal(sum(k for _, k in groups)) for r in self.rngs])
        out, at = {}, 0
        for name, k in groups:
            out[name] = z[:, at:at + k]
            at += k
        return out

    def observe(self) -> np.ndarray:
        """Scaled, clipped float32 observations (n, obs_dim) of the current state."""
        op = self.settings.env.observation
        s = self.fleet.states
        acc = self.rec_a[:, 0, :]
        force = self.applied_forces() / self.force_max
        st = self.structure
        obs = np.empty((self.n, self.observation_size()))
        noise = self._sensor_noise()
        obs[:, st["speed"]] = (self.speed_kmh / op.speed_scale_kmh)[:, None]
        obs[:, st["actuator_force"]] = force
        if self.settings.observation in ("full", "full_preview"):
            obs[:, st["q"]] = s[:, : core.NQ]
            obs[:, st["dq"]] = s[:, core.NQ: 2 * core.NQ]
            obs[:, st["carbody_acc"]] = acc[:, CARBODY_IDX]
            scaled = slice(st["q"].start, st["carbody_acc"].stop)
            obs[:, scaled] *= self.obs_inv_scale
        else:
            a5 = acc[:, CARBODY_IDX]
            vert = []
            for b in range(2):
                for sg in (1.0, -1.0):
                    vert.append(a5[:, 0] + sg * self.bs * a5[:, 2] - self.xb[b] * a5[:, 3])
            lat = [a5[:, 1] + self.xb[b] * a5[:, 4] - self.hc * a5[:, 2] for b in range(2)]
            accel = np.stack(vert + lat, axis=1)
            z_gap, y_gap, sv, sl = self._gaps_and_strokes()
            gaps = np.concatenate([z_gap, y_gap], axis=1)
            strokes = np.concatenate([sv, sl], axis=1)
            # each vehicle's noise level and bias: its draw, or the nominal sensors (no bias)
            dv = self._draw_arrays
            if "accelerometer" in noise:
                accel += (dv["accelerometer_noise_m_s2"][:, None] * noise["accelerometer"]
                          + dv["accelerometer_bias_m_s2"])
                gaps += dv["gap_noise_m"][:, None] * noise["gaps"] + dv["gap_bias_m"]
                strokes += (dv["stroke_noise_m"][:, None] * noise["strokes"]
                            + dv["stroke_bias_m"])
            obs[:, st["accelerometer"]] = accel / op.acc_scale_m_s2
            nz = z_gap.shape[1]
            obs[:, st["gap_vertical"]] = gaps[:, :nz] / op.gap_scale_m
            obs[:, st["gap_lateral"]] = gaps[:, nz:] / op.gap_scale_m
            obs[:, st["stroke"]] = strokes / op.stroke_scale_m
        if self.preview:
            zp, yp = self.guideway_preview()
            if "preview_vertical" in noise:  # each vehicle's gap-sensor noise level
                gn = self._draw_arrays["gap_noise_m"][:, None]
                zp += gn * noise["preview_vertical"]
                yp += gn * noise["preview_lateral"]
            obs[:, st["preview_vertical"]] = zp / op.gap_scale_m
            obs[:, st["preview_lateral"]] = yp / op.gap_scale_m
        if not np.isfinite(obs).all():
            obs = np.nan_to_num(obs, nan=0.0, posinf=op.clip, neginf=-op.clip)
        return np.clip(obs, -op.clip, op.clip).astype(np.float32)
