"""Run controllers on the batched env and measure ride comfort per episode.

Shared by the gain tuning (``tools/regenerate/tune_classical.py``), the SB3 evaluation and
``capsule-gym benchmark``: one seed per sub-environment, all stepped together.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .. import comfort, ride_indices
from ..envs.params import stroke_limits_m
from ..envs.vector_env import CapsuleEDSVectorEnv
from .privileged import ContextFn, vehicle_draws

ActFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class EpisodeMetrics:
    """Ride comfort and actuator use of one episode (SI unless the name says otherwise)."""

    seed: int
    speed_kmh: float
    steps: int
    terminated: bool
    termination_reason: str
    rms_acc_vertical: float
    rms_acc_lateral: float
    iso_acc_vertical: float      # ISO 2631-1 Wk weighted RMS (sampled at the control rate)
    iso_acc_lateral: float       # Wd weighted RMS
    sperling_vertical: float
    sperling_lateral: float
    peak_force_kN: float
    stroke_use: float            # max |stroke| / limit over the episode
    episode_reward: float
    #: the metrics left NaN and why ("" when every metric was computed): an episode that
    #: ended after one step has no spectrum for Sperling's Wz
    not_computed: str = ""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


#: samples Sperling's Wz needs (its weighting acts on the record's spectrum,
#: :func:`capsule_gym.ride_indices.sperling_wz`); a shorter episode's Wz is NaN
SPERLING_MIN_SAMPLES = 2


def _sperling(a: np.ndarray, fs: float, direction: ride_indices.SperlingDirection) -> float:
    if a.size < SPERLING_MIN_SAMPLES:
        return math.nan
    return float(ride_indices.sperling_wz(a, fs, direction))


def run_episodes(act: ActFn, seeds: Sequence[int], env_kwargs: dict[str, Any],
                 reset: Callable[[int], None] | None = None,
                 context: ContextFn | None = None) -> list[EpisodeMetrics]:
    """One episode per seed, in one batch; ``act`` maps observations (n, d) to actions.

    ``reset(n)`` is called at the start; ``context`` (a privileged controller's channel,
    :func:`~capsule_gym.control.privileged.context_channel`) is then called with every
    vehicle's draw (:func:`~capsule_gym.control.privileged.vehicle_draws` of the reset's
    ``info["variation"]``) and mask None.

    Every episode gets its metrics, however short (one that ends at its first step too,
    with one sample); a metric that cannot be computed on so few samples is NaN and named
    with its reason in :attr:`EpisodeMetrics.not_computed`.
    """
    n = len(seeds)
    venv = CapsuleEDSVectorEnv(num_envs=n, **env_kwargs)
    obs, info = venv.reset(seed=[int(s) for s in seeds])
    if reset is not None:
        reset(n)
    if context is not None:
        context(vehicle_draws(info["variation"]), None)
    steps = venv.batch.steps_per_episode
    acc = np.zeros((steps, n, 2))
    force = np.zeros(n)
    stroke = np.zeros(n)
    reward = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    length = np.full(n, steps)
    term = np.zeros(n, dtype=bool)
    reason = [""] * n
    speed = venv.batch.speed_kmh.copy()
    limits = stroke_limits_m(venv.settings.env)
    for k in range(steps):
        # next-step autoreset: the step that ends an episode reports its own last info
        obs, r, te, tr, src = venv.step(act(obs))
        acc[k] = np.where(alive[:, None], src["carbody_acc_m_s2"], 0.0)
        force = np.where(alive, np.maximum(force, np.abs(src["actuator_force_N"]).max(1)),
                         force)
        stroke = np.where(alive, np.maximum(
            stroke, (np.abs(src["secondary_stroke_m"]) / limits).max(1)), stroke)
        reward += np.where(alive, r, 0.0)
        for i in map(int, np.nonzero(alive & (te | tr))[0]):
            alive[i] = False
            length[i] = k + 1
            term[i] = bool(te[i])
            reason[i] = str(src["termination_reason"][i])
        if not alive.any():
            break
    venv.close()
    fs = venv.settings.control_hz
    out = []
    for i in range(n):
        a = acc[: length[i], i]
        short = (f"sperling_vertical, sperling_lateral: NaN, Sperling's Wz needs at least "
                 f"{SPERLING_MIN_SAMPLES} samples and the episode has {length[i]}"
                 if length[i] < SPERLING_MIN_SAMPLES else "")
        out.append(EpisodeMetrics(
            seed=int(seeds[i]), speed_kmh=float(speed[i]), steps=int(length[i]),
            terminated=bool(term[i]), termination_reason=reason[i],
            rms_acc_vertical=float(np.sqrt(np.mean(a[:, 0] ** 2))),
            rms_acc_lateral=float(np.sqrt(np.mean(a[:, 1] ** 2))),
            iso_acc_vertical=float(comfort.weighted_rms(a[:, 0], fs, "Wk")),
            iso_acc_lateral=float(comfort.weighted_rms(a[:, 1], fs, "Wd")),
            sperling_vertical=_sperling(a[:, 0], fs, "vertical"),
            sperling_lateral=_sperling(a[:, 1], fs, "lateral"),
            peak_force_kN=float(force[i] / 1e3), stroke_use=float(stroke[i]),
            episode_reward=float(reward[i]), not_computed=short,
        ))
    return out
