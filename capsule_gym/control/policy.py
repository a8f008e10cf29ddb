"""Running a trained policy: :class:`PolicyController`, observation in, action out.

The file format (what a policy folder holds) is :mod:`.policy_format`, what it was trained on
and the checks against an env :mod:`.policy_env`; writing and converting SB3 models is
:mod:`.sb3_export` (import their names from there). Everything that evaluates a policy (the
benchmark, ``capsule-gym evaluate``, checkpoint selection after training, sweeps) goes
through :func:`~.policy_env.policy_env_kwargs` and :class:`PolicyController`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..envs.settings import EnvSettings
from .policy_env import check_env_settings, read_meta, settings_of
from .policy_format import (
    PICKLE_WARNING,
    POLICY_FILE,
    WEIGHTS_FILE,
    check_weights,
    check_weights_digest,
    read_spec,
)
from .residual import base_from_meta
from .sb3_export import load_sb3
from .sb3_zip import is_sb3_zip


class _Network:
    """The policy network of ``policy.json``, built in torch from its recorded layers."""

    def __init__(self, run: Path, spec: Mapping[str, Any]) -> None:
        import torch
        import torch.nn as nn
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        try:
            tensors = load_file(str(run / WEIGHTS_FILE), device="cpu")
        except (SafetensorError, OSError, ValueError) as exc:
            raise ConfigError(f"policy: {run / WEIGHTS_FILE} is corrupt "
                              f"({type(exc).__name__})") from None
        check_weights(run, spec, tensors)
        mods: list[Any] = []
        for layer in spec["layers"]:  # read_spec checked the layers, check_weights the tensors
            op = layer["op"]
            if op == "linear":
                lin = nn.Linear(int(layer["in"]), int(layer["out"]), bias="bias" in layer)
                state = {"weight": tensors[layer["weight"]]}
                if "bias" in layer:
                    state["bias"] = tensors[layer["bias"]]
                lin.load_state_dict(state, strict=True)
                mods.append(lin)
            else:
                mods.append(getattr(nn, op)())
        self.net = nn.Sequential(*mods).eval()
        self.torch = torch

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            out = self.net(self.torch.as_tensor(obs).float())
        return np.asarray(out.cpu().numpy())


class PolicyController:
    """A trained policy as a controller (observation in, action out), observation
    normalisation applied; deterministic (SB3's ``predict(deterministic=True)``).

    ``run`` is a policy folder (a shipped one, a training run or its ``best/``) or an SB3
    ``.zip`` file (with its ``vecnormalize.pkl`` and rl_zoo3 ``config.yml`` beside it or in
    rl_zoo3's ``<folder>/<env id>/``). Loads the safe format (``policy.json`` +
    ``policy.safetensors``). SB3 pickles (``model.zip``, ``vecnormalize.pkl``, a bare zip)
    load only with ``allow_pickle=True`` (see :data:`PICKLE_WARNING`).

    :meth:`act` maps observations to actions; :meth:`predict` is SB3's
    ``predict(observation, state, episode_start, deterministic)``, so that
    ``stable_baselines3.common.evaluation.evaluate_policy(policy, venv)`` and loops written
    for SB3 models run it. Raises :class:`~capsule_gym.config.ConfigError` for a
    missing or corrupt file and for an env (``settings``) whose design, observation or
    control mode, control rate, actuator or observation-scaling parameters (and, with
    ``check_reward``, reward parameters) differ from those the policy was trained with.
    A residual policy (``meta.json`` key ``residual``, :mod:`capsule_gym.control.residual`)
    adds its network's action, scaled, to the recorded LQR's, on the raw observation.
    """

    name = "policy"

    def __init__(self, run: str | Path, settings: EnvSettings | None = None, *,
                 allow_pickle: bool = False, check_reward: bool = False) -> None:
        run = Path(run)
        zipped = is_sb3_zip(run)
        has_safe = not zipped and (run / POLICY_FILE).is_file() and (run / WEIGHTS_FILE).is_file()
        has_sb3 = zipped or (run / "model.zip").is_file()
        if not zipped and (not (run / "meta.json").is_file() or not (has_safe or has_sb3)):
            raise ConfigError(f"policy: {run} has no {POLICY_FILE}, {WEIGHTS_FILE} and "
                              "meta.json (train one with capsule-gym train)")
        self.path = run
        self.meta = read_meta(run)
        if settings is not None:
            check_env_settings(run, self.meta, settings, check_reward)
        # a residual policy's base controller (the LQR it was trained on), rebuilt from the
        # weights it recorded
        try:
            self.base = (base_from_meta(self.meta, settings or settings_of(run))
                         if "residual" in self.meta else None)
        except ConfigError as exc:
            where = run.parent / "meta.json" if zipped else run / "meta.json"
            raise ConfigError(f"policy: {where}: {exc}") from None
        self.model: Any = None
        self.net: _Network | None = None
        if has_safe:
            spec = read_spec(run)
            self.net = _Network(run, spec)
            check_weights_digest(run, self.meta)
            n_obs = int(spec["obs_dim"])
            self.low = np.asarray(spec["action_low"], dtype=spec.get("action_dtype", "float32"))
            self.high = np.asarray(spec["action_high"], dtype=self.low.dtype)
            self.output = str(spec["output"])
            nr = spec.get("normalization")
            self.norm = None if nr is None else (
                np.asarray(nr["mean"], dtype=np.float64), np.asarray(nr["var"], np.float64),
                float(nr["epsilon"]), float(nr["clip_obs"]))
        elif not allow_pickle:
            raise ConfigError(f"policy: {run} holds only SB3 pickles "
                              f"({run.name if zipped else 'model.zip'}); "
                              f"{PICKLE_WARNING}: pass allow_pickle=True (--allow-pickle) or "
                              "convert it with capsule_gym.control.sb3_export.convert_sb3_policy")
        else:
            self.model, vn = load_sb3(run)
            n_obs = int(self.model.observation_space.shape[0])
            self.norm = None
            if vn is not None and getattr(vn, "norm_obs", True):
                self.norm = (vn.obs_rms.mean, vn.obs_rms.var, vn.epsilon, vn.clip_obs)
        n_act = int(self.low.shape[0]) if self.net is not None else \
            int(self.model.action_space.shape[0])
        recorded = self.meta.get("obs_dim")
        if recorded is not None and recorded != n_obs:
            raise ConfigError(f"policy: {run / 'meta.json'}: obs_dim: {recorded}, but the "
                              f"network takes {n_obs} observations (a mixed-up folder)")
        if settings is not None:
            want = settings.sensors.size
            if n_obs != want:
                raise ConfigError(f"policy: {run} expects {n_obs} observations, the "
                                  f"environment gives {want}")
            takes = settings.action_size
            if n_act != takes:
                raise ConfigError(f"policy: {run} gives {n_act} actions, the environment "
                                  f"takes {takes}")

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        """Start new episodes: all ``n`` (``mask`` None) or those where ``mask`` is true
        (the residual's base controller keeps per-vehicle state, e.g. the preview)."""
        self._n = n
        if self.base is not None:
            self.base.reset(n, mask)

    def predict(self, observation: np.ndarray, state: tuple[np.ndarray, ...] | None = None,
                episode_start: np.ndarray | None = None, deterministic: bool = True
                ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict``: the action for ``observation`` (one, shape (d,), or a batch
        (n, d)) and the recurrent state, always None (the network has none).

        ``episode_start`` (n,) marks the observations that begin an episode, as SB3's
        ``evaluate_policy`` passes it; the controller's per-episode state is reset there
        (and for all at the first call or when the batch size changes). Only the
        deterministic action exists (the file holds the actor's mean, not its noise):
        ``deterministic=False`` raises ValueError.
        """
        if not deterministic:
            raise ValueError("deterministic: a capsule-gym policy holds only its "
                             "deterministic action; pass deterministic=True")
        obs = np.asarray(observation, dtype=np.float32)
        n = 1 if obs.ndim == 1 else int(obs.shape[0])
        if getattr(self, "_n", None) != n:
            self.reset(n)
        elif episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.any():
                self.reset(n, starts)
        return self.act(obs), None

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32)
        single = o.ndim == 1
        if single:
            o = o[None, :]
        raw = o
        if self.norm is not None:
            mean, var, eps, clip = self.norm
            o = np.clip((o - mean) / np.sqrt(var + eps), -clip, clip).astype(np.float32)
        if self.net is not None:
            # the same operations as SB3's predict(deterministic=True)
            a = self.net(o).reshape((-1, self.low.shape[0]))
            if self.output == "unscale":
                a = self.low + 0.5 * (a + 1.0) * (self.high - self.low)
            else:
                a = np.clip(a, self.low, self.high)
        else:
            a, _ = self.model.predict(o, deterministic=True)
        a = np.asarray(a, dtype=np.float32)
        if self.base is not None:
            a = self.base.act(raw, a)
        return a[0] if single else a


