"""The older environment ids, kept registered beside the current one with their defaults.

Gymnasium keeps an environment's older versions registered (``Hopper-v4`` beside
``Hopper-v5``) and warns when one is made. Each older id here is the current env with the
reward preset of ``configs/reward_presets.yaml`` that restores its defaults
(:data:`capsule_gym.OLD_ENV_IDS`); every other default is unchanged. A ``config`` given to an
older id is merged over its preset, so ``gym.make("CapsuleEDS-v0", config=...)`` keeps the
v0 reward in every field the config does not set.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .. import OLD_ENV_IDS
from ..config import ConfigError, load_yaml
from .env import CapsuleEDSEnv
from .task import renamed_fields, reward_preset
from .vector_env import CapsuleEDSVectorEnv


def version_config(env_id: str, config: Any) -> Any:
    """``config`` (an env ``config`` argument: None, a mapping or a YAML path) with the
    reward preset of the older id ``env_id`` under its ``env.reward``: the fields the config
    sets win. A config of another type is returned as is (the env refuses it in one line).

    Parameters
    ----------
    env_id : str
        An older env id (:data:`capsule_gym.OLD_ENV_IDS`).
    config : None, mapping or path
        The env's ``config`` argument.

    Returns
    -------
    dict or object
        The config with the preset under its reward (a mapping), or ``config`` unchanged if
        it is of another type.

    Raises
    ------
    ConfigError
        If ``env_id`` is not an older id.
    """
    if env_id not in OLD_ENV_IDS:
        raise ConfigError(f"env id: {env_id!r} is not an older id; allowed values: "
                          + ", ".join(OLD_ENV_IDS))
    if isinstance(config, str) or hasattr(config, "__fspath__"):
        config = load_yaml(config)
    if config is None:
        config = {}
    if not isinstance(config, Mapping):
        return config
    out = dict(config)
    env = out.get("env") or {}
    if not isinstance(env, Mapping):
        return out
    env = dict(env)
    own = env.get("reward") or {}
    if not isinstance(own, Mapping):
        return out
    # the config's own fields under their current names, so that an old name wins too
    env["reward"] = {**reward_preset(OLD_ENV_IDS[env_id]), **renamed_fields(own, "env.reward")}
    out["env"] = env
    return out


class CapsuleEDSEnvV0(CapsuleEDSEnv):
    """``CapsuleEDS-v0``: :class:`~capsule_gym.envs.env.CapsuleEDSEnv` with the reward of
    preset ``v0`` (the logarithmic comfort cost; ``docs/reward.md``)."""

    def __init__(self, render_mode: str | None = None, *, config: Any = None,
                 **kwargs: Any) -> None:
        super().__init__(render_mode, config=version_config("CapsuleEDS-v0", config), **kwargs)


class CapsuleEDSVectorEnvV0(CapsuleEDSVectorEnv):
    """``CapsuleEDS-v0`` as the native vector env (see :class:`CapsuleEDSEnvV0`)."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, *,
                 config: Any = None, **kwargs: Any) -> None:
        super().__init__(num_envs, render_mode,
                         config=version_config("CapsuleEDS-v0", config), **kwargs)
