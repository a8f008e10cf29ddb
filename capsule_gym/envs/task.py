"""The task: what the capsule is asked to do, and when an episode ends.

* **The reward** (:class:`RewardParams`, ``env.reward`` of ``configs/env.yaml``; presets in
  ``configs/reward_presets.yaml``, :func:`reward_preset`): per step a cost in [0, C_max],
  normalised by C_max. The formula, stated once here:

  cost = w_v c(ms_v) + w_l c(ms_l) + w_f mean(min((F / F_max)^2, 1))
  + w_s stroke_cost(max_i (s_i / l_i)^2) over the six secondary strokes
  + w_g stroke_cost(max_j (g_j / L_j)^2) over the magnet gap deviations (vertical and
  lateral, each over its limit),

  ms_v, ms_l the mean square carbody vertical / lateral acceleration over the control
  interval (m^2/s^4), averaged over ``floor_points_m`` (integrated in the RK4 loop; with
  ``iso_weighting``, ISO 2631-1 Wk / Wd weighted), the comfort cost
  c(ms) = phi(min(ms, a_max^2) / a_ref^2) (:meth:`RewardParams.comfort_of`; a_ref the knee
  ``comfort_knee_m_s2``, a_max ``acc_max_m_s2``) and the stroke cost
  (:meth:`RewardParams.stroke_cost`) with its free fraction d = ``stroke_free_fraction``.
  Every term is at least 0 and at most its bound, so
  0 <= cost <= C_max = (w_v + w_l) c(a_max^2) + w_f + w_s + w_g
  (:attr:`RewardParams.cost_bound`). The reward is ``1 - cost / C_max``, in [0, 1]
  (``info["reward_terms"]``: ``offset``, the 1, and each cost term divided by C_max), and
  nothing on termination: ending early never pays (proof in ``docs/env.md``;
  ``tests/envs/test_task.py`` checks it).
* **The limits** (:class:`LimitParams`, ``env.limits``) and **termination**
  (:data:`REASONS`): a magnet gap deviation or a secondary stroke beyond its limit, or a
  state that stops being finite, ends the episode.

:class:`Task` evaluates both for a batch from the signals the engine hands it (mean-square
increments, carbody accelerations, applied forces, gaps and strokes, the core's status).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import (
    ConfigError,
    check_nonnegative,
    check_positive,
    check_range,
    config_dir,
    load_yaml,
    show,
)
from ..physics import core
from ..physics.linear import point_acc_rows

#: comfort forms of the reward (``env.reward.comfort_form``): ``mean_square``, the default
#: since CapsuleEDS-v1, and ``log``, CapsuleEDS-v0's (its reward preset ``v0``)
COMFORT_FORMS: tuple[str, ...] = ("log", "mean_square")


#: former names of reward fields (``env.reward``), still read from configs, reward presets
#: and policies' ``meta.json``: former name -> current name
REWARD_RENAMED: dict[str, str] = {"acc_scale_m_s2": "comfort_knee_m_s2"}
#: the range a reward acceleration (the knee, a_max) may take, m/s^2
ACC_RANGE_M_S2: tuple[float, float] = (1e-9, 100.0)


def renamed_fields(data: Mapping[str, Any], path: str = "env.reward",
                   renamed: Mapping[str, str] | None = None) -> dict[str, Any]:
    """``data`` (reward fields) with each former name of :data:`REWARD_RENAMED` (or
    ``renamed``) replaced by its current name: an old config or ``meta.json`` means what it
    meant.

    Parameters
    ----------
    data : mapping
        Fields by name.
    path : str, optional
        Where ``data`` sits, for the error message.
    renamed : mapping, optional
        Former name -> current name (default :data:`REWARD_RENAMED`).

    Returns
    -------
    dict
        A copy of ``data`` under the current names.

    Raises
    ------
    ConfigError
        If a former name and its current name are both given with different values (one
        line naming both).
    """
    out = dict(data)
    for old, new in (REWARD_RENAMED if renamed is None else renamed).items():
        if old not in out:
            continue
        val = out.pop(old)
        if new in out and not _same(out[new], val):
            raise ConfigError(f"{path}.{old}: {show(val)}, under the former name of "
                              f"{path}.{new}, which is {show(out[new])}; allowed: one of the "
                              "two names (or both equal)")
        out.setdefault(new, val)
    return out


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(a == b)
    except (TypeError, ValueError):  # e.g. arrays
        return False


@dataclass(frozen=True)
class RewardParams:
    """The reward of ``configs/env.yaml`` (section ``reward``; formula in :mod:`.task`)."""

    comfort_form: str
    #: a_ref, the comfort cost's knee (m/s^2 RMS); formerly ``acc_scale_m_s2``, a name
    #: still read (:data:`REWARD_RENAMED`) but no longer shared with the observation scale
    comfort_knee_m_s2: float
    acc_max_m_s2: float
    vertical_weight: float
    lateral_weight: float
    iso_weighting: bool
    floor_points_m: tuple[tuple[float, float, float], ...]
    force_weight: float
    stroke_weight: float
    stroke_free_fraction: float
    #: w_g: weight of the magnet-gap cost (the stroke cost's form on the largest magnet gap
    #: deviation over its limit); 0: the reward ignores the gaps until one ends the episode
    gap_weight: float

    def __post_init__(self) -> None:
        # an RMS acceleration of 1 nm/s^2 to 100 m/s^2 (10 g): the squares and their ratio
        # that the cost forms stay finite (a knee of 1e211 overflowed them)
        for name in ("comfort_knee_m_s2", "acc_max_m_s2"):
            check_range(self, name, ACC_RANGE_M_S2[0], ACC_RANGE_M_S2[1], unit=" m/s^2")
        check_nonnegative(self, "vertical_weight", "lateral_weight", "force_weight",
                          "stroke_weight", "gap_weight")
        check_range(self, "stroke_free_fraction", 0.0, 1.0, hi_open=True)
        if self.comfort_form not in COMFORT_FORMS:
            raise ConfigError(f"comfort_form: {self.comfort_form!r} is not allowed; allowed "
                              "values: " + ", ".join(COMFORT_FORMS))
        if not self.floor_points_m:
            raise ConfigError("floor_points_m: needs at least one (x, y, z) point")

    def comfort_of(self, ms: np.ndarray) -> np.ndarray:
        """Comfort cost of one axis from its mean square acceleration ``ms`` (m^2/s^4):
        phi(x) of x = min(ms, a_max^2) / a_ref^2: for ``mean_square``, x up to the knee
        x = 1 and 1 + ln x above it (continuous with its slope: linear in ms, so that an
        episode's sum ranks like its mean square, for every interval below a_ref); for
        ``log``, log1p(x)."""
        x = np.asarray(ms, dtype=np.float64) / self.comfort_knee_m_s2 ** 2
        cap = (self.acc_max_m_s2 / self.comfort_knee_m_s2) ** 2
        x = np.minimum(np.maximum(x, 0.0), cap)
        if self.comfort_form == "log":
            return np.log1p(x)
        return np.where(x <= 1.0, x, 1.0 + np.log(np.maximum(x, 1.0)))

    def stroke_cost(self, ratio_sq: np.ndarray) -> np.ndarray:
        """Stroke cost in [0, 1] (before ``stroke_weight``) of ``ratio_sq``, the square of
        the largest stroke over its limit: ``min(ratio_sq, 1)``, or with a free fraction
        d = ``stroke_free_fraction`` > 0, ``min(max(r - d, 0)^2 / (1 - d)^2, 1)``, r the
        ratio: strokes up to d of their limit cost nothing."""
        if self.stroke_free_fraction == 0.0:
            return np.minimum(ratio_sq, 1.0)
        d = self.stroke_free_fraction
        r = np.sqrt(np.maximum(ratio_sq, 0.0))
        return np.minimum(np.square(np.maximum(r - d, 0.0) / (1.0 - d)), 1.0)

    @property
    def comfort_cap(self) -> float:
        """Largest comfort cost of one axis (at ``acc_max_m_s2``)."""
        return float(self.comfort_of(np.array(self.acc_max_m_s2 ** 2)))

    @property
    def cost_bound(self) -> float:
        """C_max: the largest per-step cost (comfort of both axes at the cap, full force,
        strokes and magnet gaps at their limits)."""
        return ((self.vertical_weight + self.lateral_weight) * self.comfort_cap
                + self.force_weight + self.stroke_weight + self.gap_weight)


@dataclass(frozen=True)
class LimitParams:
    magnet_vertical_m: float
    magnet_lateral_m: float
    stroke_vertical_m: float
    stroke_lateral_m: float

    def __post_init__(self) -> None:
        check_positive(self, "magnet_vertical_m", "magnet_lateral_m", "stroke_vertical_m",
                       "stroke_lateral_m")



def reward_preset(name: str) -> dict[str, Any]:
    """The reward fields of preset ``name`` of ``configs/reward_presets.yaml``, to pass as
    ``config={"env": {"reward": reward_preset(name)}}`` (e.g. ``ranking``).

    Parameters
    ----------
    name : str
        A preset of ``configs/reward_presets.yaml`` (``v0``, ``ranking``).

    Returns
    -------
    dict
        The fields that replace ``configs/env.yaml``'s reward (empty: its own).

    Raises
    ------
    ConfigError
        If ``name`` is not a preset (one line naming the allowed values).
    """
    presets = load_yaml(config_dir() / "reward_presets.yaml")
    if not isinstance(name, str) or name not in presets:
        raise ConfigError(f"reward preset: {name!r} is not allowed; allowed values: "
                          + ", ".join(presets))
    return renamed_fields(presets[name], f"reward preset {name}")



#: Termination reasons reported in ``info["termination_reason"]`` ("" while running).
REASONS: tuple[str, ...] = (
    "", "magnet_gap_vertical", "magnet_gap_lateral", "secondary_stroke_vertical",
    "secondary_stroke_lateral", "non_finite_state",
)

_REASONS_ARR = np.array(REASONS, dtype=object)


def _pair_weights(w: np.ndarray) -> np.ndarray:
    """c_kl with mean over floor points of (w . a)^2 = sum over pairs k <= l of c_kl a_k a_l."""
    out = np.zeros(core.NMSQ)
    for m, (k, j) in enumerate(core.MSQ_PAIRS):
        out[m] = np.mean(w[:, k] * w[:, j]) * (1.0 if k == j else 2.0)
    return out


class Task:
    """Reward and termination of ``n`` vehicles (module docstring).

    Parameters
    ----------
    n : int
        Number of vehicles.
    reward : RewardParams
    limits : LimitParams
    control_hz : float
        The control rate (Hz): the interval the mean squares are taken over.
    episode_steps : int
        Control intervals of an episode (truncation).
    force_max_N : ndarray
        Force limit of each actuator (N, 6).
    """

    def __init__(self, n: int, reward: RewardParams, limits: LimitParams, control_hz: float,
                 episode_steps: int, force_max_N: np.ndarray) -> None:
        self.n = n
        self.reward = reward
        self.limits = limits
        self.interval = 1.0 / control_hz
        self.episode_steps = episode_steps
        self.force_max = force_max_N
        pts = np.asarray(reward.floor_points_m, dtype=float)
        self.n_points = len(pts)
        # floor point acceleration = W @ (a_z, a_y, a_roll, a_pitch, a_yaw)
        self.w_vert, self.w_lat = point_acc_rows(pts)
        # mean over floor points of (w . a)^2 = sum over pairs k <= l of c_kl a_k a_l:
        # the core integrates the products a_k a_l, so the reward is a dot product
        self.msq_to_vert = _pair_weights(self.w_vert)
        self.msq_to_lat = _pair_weights(self.w_lat)
        self.msq_prev = np.zeros((n, core.NMSQ))
        self.iso = reward.iso_weighting
        # C_max, fixed by the reward parameters: computed once, not every step
        self.cost_bound = reward.cost_bound
        if self.iso:
            from ..comfort import StreamingWeighting

            self.wk = StreamingWeighting("Wk", control_hz, n * len(pts))
            self.wd = StreamingWeighting("Wd", control_hz, n * len(pts))

    def reset(self, i: int) -> None:
        """Start vehicle ``i``'s episode: its mean-square baseline and ISO filters."""
        self.msq_prev[i] = 0.0
        if self.iso:
            k = self.n_points
            idx = np.arange(i * k, (i + 1) * k)
            self.wk.reset(idx)
            self.wd.reset(idx)

    def running_state(self) -> tuple[np.ndarray, list[np.ndarray]]:
        """A copy of the running state (mean-square baseline, ISO filter states)."""
        return self.msq_prev.copy(), [w.zi.copy() for w in (self.wk, self.wd)] if self.iso else []

    def restore(self, state: tuple[np.ndarray, list[np.ndarray]], keep: np.ndarray) -> None:
        """Put back the running state of the vehicles ``keep`` (bool, (n,))."""
        msq_prev, filters = state
        self.msq_prev[keep] = msq_prev[keep]
        if self.iso:
            chan = np.repeat(keep, self.n_points)
            for w, zi in zip((self.wk, self.wd), filters, strict=True):
                w.zi[:, chan, :] = zi[:, chan, :]

    def evaluate(self, *, msq: np.ndarray, acc5: np.ndarray, applied: np.ndarray,
                 gaps_strokes: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                 status: np.ndarray, step_count: np.ndarray) -> dict[str, Any]:
        """Reward, its terms, termination and truncation of the state after a step.

        Parameters
        ----------
        msq : ndarray, (n, NMSQ)
            The episode's integrals of the carbody acceleration products (the core's).
        acc5 : ndarray, (n, 5)
            The carbody accelerations at the interval's end.
        applied : ndarray, (n, 6)
            The applied actuator forces (N).
        gaps_strokes : tuple
            Vertical and lateral magnet gap deviations, vertical and lateral strokes (m).
        status : ndarray, (n,)
            The core's status (non-zero: the state stopped being finite).
        step_count : ndarray, (n,)
            Control steps done in the episode.
        """
        rew = self.reward
        lim = self.limits
        dmsq = msq - self.msq_prev
        self.msq_prev = msq.copy()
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
        force_pen = -rew.force_weight / core.NU * np.minimum(
            np.square(applied / self.force_max), 1.0).sum(1)
        z_gap, y_gap, sv, sl = gaps_strokes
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
            (status != 0, 5),
        ]
        for hit, code in reversed(checks):  # the first listed reason wins
            reason[hit] = code
        terminated = reason != 0
        # the NaN that ended a run never reaches a reward: its interval was rolled back
        comfort[terminated & (status != 0)] = 0.0
        # normalised by C_max: every per-step reward in [0, 1], nothing on termination
        bound = self.cost_bound
        comfort /= bound
        force_pen /= bound
        stroke_pen /= bound
        gap_pen /= bound
        offset = np.ones(self.n)
        truncated = ~terminated & (step_count >= self.episode_steps)
        reward = offset + comfort + force_pen + stroke_pen + gap_pen
        return {
            "reward": reward, "terminated": terminated, "truncated": truncated,
            "reward_terms": {"offset": offset, "comfort": comfort, "force_penalty": force_pen,
                             "stroke_penalty": stroke_pen, "gap_penalty": gap_pen},
            "termination_reason": _REASONS_ARR[reason],
        }
