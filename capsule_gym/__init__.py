"""capsule-gym: a maglev capsule on a sidewall EDS, as a Gymnasium environment.

Importing the package registers ``CapsuleEDS-v0`` (idempotently)::

    import gymnasium as gym
    import capsule_gym  # noqa: F401
    env = gym.make("CapsuleEDS-v0", design="A")
    venv = gym.make_vec("CapsuleEDS-v0", num_envs=64)   # native batched VectorEnv
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:  # one place: pyproject.toml's version, through the installed metadata
    __version__: str = _version("capsule-gym")
except PackageNotFoundError:  # pragma: no cover - run from a source tree never installed
    __version__ = "0+unknown"

ENV_ID = "CapsuleEDS-v0"


def register_envs() -> None:
    """Register CapsuleEDS-v0 with Gymnasium unless it already is (re-imports, workers)."""
    import gymnasium as gym

    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="capsule_gym.envs.env:CapsuleEDSEnv",
        vector_entry_point="capsule_gym.envs.vector_env:CapsuleEDSVectorEnv",
    )


register_envs()
