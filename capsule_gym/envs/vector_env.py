"""CapsuleEDS-v1 as a native batched Gymnasium ``VectorEnv``: N vehicles stepped by one call
of the compiled core per control step (``gym.make_vec("CapsuleEDS-v1", num_envs=N)``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .engine import CapsuleBatch
from .env import action_space, check_action, observation_space
from .settings import EnvKwargs, make_settings

if TYPE_CHECKING:
    from typing_extensions import Unpack


def _with_masks(info: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """Gymnasium's vector-info convention: every key ``k`` has a boolean mask ``_k``."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        out[k] = _with_masks(v, mask) if isinstance(v, dict) else v
        out[f"_{k}"] = mask.copy()
    return out


def _autoreset_mode(mode: object) -> AutoresetMode:
    """``mode`` as an :class:`AutoresetMode` (NEXT_STEP or SAME_STEP), else a one-line error."""
    allowed = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
    m = mode
    if isinstance(mode, str) and not isinstance(mode, AutoresetMode):
        # "next_step", "NextStep", "NEXT_STEP" alike
        key = mode.replace("_", "").lower()
        m = next((a for a in allowed if a.value.lower() == key), None)
    if m not in allowed:
        raise ValueError(f"autoreset_mode: {mode!r} is not allowed; allowed values: "
                         "'next_step', 'same_step'")
    return m


def _merge_rows(info: dict[str, Any], fresh: dict[str, Any], rows: np.ndarray) -> None:
    """Overwrite the ``rows`` of every array of the batched ``info`` with ``fresh``'s."""
    for k, v in fresh.items():
        if isinstance(v, dict):
            _merge_rows(info[k], v, rows)
        else:
            info[k][rows] = v[rows]


class CapsuleEDSVectorEnv(VectorEnv):
    """``num_envs`` capsules in one batch; arguments as :class:`CapsuleEDSEnv`.

    ``reset(seed=s)`` seeds sub-environment ``i`` with ``s + i`` (as ``SyncVectorEnv``), so
    the batch is step-for-step identical to ``num_envs`` single environments.

    Autoreset (``autoreset_mode``, recorded in ``metadata["autoreset_mode"]``):

    * ``"next_step"`` (default, Gymnasium's): the step that ends an episode returns its last
      observation; the next ``step`` resets that sub-environment (its action is ignored) and
      returns the reset observation with reward 0 and terminated = truncated = False. Every
      Gymnasium vector wrapper supports this mode.
    * ``"same_step"``: a finished sub-environment is reset inside the step that ends it; its
      last observation is in ``info["final_obs"]`` and its last info in
      ``info["final_info"]`` (masks ``_final_obs`` and ``_final_info``). The SB3 adapter
      uses it.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30,
                                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None,
                 max_episode_steps: int | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 **env_kwargs: Unpack[EnvKwargs]) -> None:
        """``env_kwargs`` are :class:`~capsule_gym.envs.env.CapsuleEDSEnv`'s arguments (design,
        speed_kmh, control, irregularity, duration_s, control_hz, coil_ripple, observation,
        config); ``max_episode_steps`` (from ``make_vec``) caps the episode length;
        ``autoreset_mode`` is ``"next_step"`` (default) or ``"same_step"``."""
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) \
                or num_envs < 1:
            raise ValueError(f"num_envs: must be a positive integer, got {num_envs!r}")
        num_envs = int(num_envs)
        if render_mode is not None and (not isinstance(render_mode, str)
                                        or render_mode != "rgb_array"):
            raise ValueError(f"render_mode: {render_mode!r} is not allowed; allowed values: "
                             "None, 'rgb_array'")
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.settings = make_settings(**env_kwargs)
        if max_episode_steps is not None:
            # make_vec's cap on the episode length, in control intervals
            if isinstance(max_episode_steps, bool) or not isinstance(
                    max_episode_steps, int | np.integer) or max_episode_steps < 1:
                raise ValueError(f"max_episode_steps: must be a positive integer (control "
                                 f"intervals) or None, got {max_episode_steps!r}")
            s = self.settings
            if max_episode_steps < s.episode_steps:
                env_kwargs["duration_s"] = int(max_episode_steps) / s.control_hz
                self.settings = make_settings(**env_kwargs)
        self.num_envs = num_envs
        self.batch = CapsuleBatch(num_envs, self.settings)
        self.single_observation_space = observation_space(self.batch)
        #: field name -> slice of one sub-environment's observation vector
        self.observation_structure = dict(self.batch.structure)
        self.single_action_space = action_space(self.settings)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": float(self.settings.control_hz),
                         "autoreset_mode": self.autoreset_mode}
        # next-step mode: sub-environments whose episode ended on the previous step
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds, got {len(seeds)}")
        for i, s in enumerate(seeds):
            if s is not None:
                self.batch.seed(i, s)
            self.batch.reset_one(i, options)
        self._autoreset[:] = False
        info = self.batch.evaluate()
        info["reward_terms"] = {k: np.zeros(self.num_envs) for k in info["reward_terms"]}
        for k in ("reward", "terminated", "truncated"):
            info.pop(k)
        info["variation"] = self.batch.variation_info()
        return self.batch.observe(), _with_masks(info, np.ones(self.num_envs, dtype=bool))

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray, dict[str, Any]]:
        if self.batch.needs_reset.any():
            raise RuntimeError("step: call reset() before the first step")
        a = check_action(actions, tuple(self.action_space.shape or ()))
        forces = self.batch.forces_from_action(a) if a.size else None
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            return self._step_next(forces)
        info = self.batch.step(forces)
        info["variation"] = self.batch.variation_info()
        obs = self.batch.observe()
        reward = info.pop("reward")
        terminated = info.pop("terminated")
        truncated = info.pop("truncated")
        done = terminated | truncated
        out = _with_masks(info, np.ones(self.num_envs, dtype=bool))
        if done.any():
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.nonzero(done)[0]:
                final_obs[i] = obs[i].copy()
                self.batch.reset_one(int(i))
            # what a single env's reset() does after reset_one: the info at t = 0 (it feeds
            # the ISO filters their first sample) and one observation
            self._evaluate_rows(done)
            # the new episodes' vehicles (the ended ones' are in final_info)
            out["variation"] = _with_masks(self.batch.variation_info(),
                                           np.ones(self.num_envs, dtype=bool))
            out["final_obs"] = final_obs
            out["_final_obs"] = done.copy()
            out["final_info"] = _with_masks(info, done)
            out["_final_info"] = done.copy()
            obs = np.where(done[:, None], self._observe_rows(done), obs)
        return obs, reward.astype(np.float64), terminated.copy(), truncated.copy(), out

    def _step_next(self, forces: np.ndarray | None) -> tuple[
            np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """NEXT_STEP autoreset: sub-environments that ended on the previous step are reset
        (their action ignored) and report their reset observation and info, reward 0."""
        reset = self._autoreset.copy()
        if reset.any() and forces is not None:
            forces = forces.copy()
            forces[reset] = 0.0
        # the whole batch is advanced in one core call; the vehicles being reset are then
        # reloaded from scratch, so their advanced interval leaves no trace
        info = self.batch.step(forces)
        if reset.any():
            for i in map(int, np.nonzero(reset)[0]):
                self.batch.reset_one(i)
            _merge_rows(info, self._evaluate_rows(reset), reset)
        info["variation"] = self.batch.variation_info()
        obs = self.batch.observe()
        reward = info.pop("reward").astype(np.float64)
        terminated = info.pop("terminated").copy()
        truncated = info.pop("truncated").copy()
        reward[reset] = 0.0
        terminated[reset] = False
        truncated[reset] = False
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, _with_masks(
            info, np.ones(self.num_envs, dtype=bool))

    def _observe_rows(self, rows: np.ndarray) -> np.ndarray:
        """Observations after resetting ``rows``; the sensor-noise streams of the other
        vehicles are left where they were (each vehicle draws once per step, as alone)."""
        b = self.batch
        keep = [int(i) for i in np.nonzero(~rows)[0]]
        saved = [b.rngs[i].bit_generator.state for i in keep]
        obs = b.observe()
        for i, state in zip(keep, saved, strict=True):
            b.rngs[i].bit_generator.state = state
        return obs

    def _evaluate_rows(self, rows: np.ndarray) -> dict[str, Any]:
        """The batch's info at reset for the vehicles ``rows`` (just reset), leaving the
        running state (mean-square baseline, ISO filters) of the other vehicles untouched."""
        b = self.batch
        running = b.task.running_state()
        info = b.evaluate()
        b.task.restore(running, ~rows)
        info["reward_terms"] = {k: np.zeros(b.n) for k in info["reward_terms"]}
        return info

    def render(self) -> tuple[np.ndarray, ...] | None:
        """Frames are not drawn for batches; use the single env for videos."""
        return None
