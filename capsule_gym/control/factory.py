"""Any controller by name, classical or learned: :func:`make_controller`, and
:func:`controller_with_env`, which also gives the env arguments the controller runs with.

Both read the table of :mod:`capsule_gym.control.registry`; this module is its one reader
that also knows trained policies (:mod:`capsule_gym.control.policy`), so that the classical
controllers, residual policies and the registry need not.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..config import ConfigError, from_dict
from ..envs.settings import EnvSettings, make_settings
from .adaptive import is_adaptive_folder, load_adaptive
from .controllers import Controller, DesignGains, load_gains
from .policy import PolicyController
from .policy_env import policy_env_kwargs
from .registry import controller_spec


def make_controller(name: str, settings: EnvSettings,
                    gains: DesignGains | Mapping[str, Any] | None = None,
                    policy: str | Path | None = None) -> Controller:
    """The controller ``name`` (:data:`~capsule_gym.control.registry.CONTROLLERS`) for
    ``settings``.

    A classical one takes ``gains`` (default: the design's tuned ones,
    ``configs/controllers.yaml``); a learned one (``policy``, ``policy_preview``) runs the
    trained policy in folder ``policy``.
    """
    spec = controller_spec(name)
    if spec.learned:
        if policy is None:
            raise ConfigError(f"controller {name}: needs the policy folder (policy=...)")
        return load_policy(policy, settings)
    if not spec.gains:
        return spec.build(settings)
    if gains is None:
        g = load_gains(settings.design)
    elif isinstance(gains, DesignGains):
        g = gains
    else:
        g = from_dict(DesignGains, gains, "gains")
    return spec.build(settings, spec.gains_of(g))


def load_policy(policy: str | Path, settings: EnvSettings, allow_pickle: bool = False
                ) -> Controller:
    """The learned controller of a policy folder: an adaptive LQG's (its
    ``identifier.json``, :mod:`capsule_gym.control.adaptive`) or a network policy's
    (:class:`~capsule_gym.control.policy.PolicyController`)."""
    if is_adaptive_folder(policy):
        return load_adaptive(policy, settings)
    return PolicyController(policy, settings, allow_pickle=allow_pickle)


def controller_with_env(name: str, env_kwargs: Mapping[str, Any], policy_dir: str | Path,
                        allow_pickle: bool = False, policy_path: str | Path | None = None
                        ) -> tuple[Controller, dict[str, Any]]:
    """The controller ``name`` for the env of ``env_kwargs`` (its ``design`` at least), and
    the env arguments it runs with: a classical controller's observation (and ``control``),
    or a learned one's recorded settings (its shipped folder below ``policy_dir``).

    ``allow_pickle`` lets a policy folder holding only SB3 pickles load (runs their code:
    trusted folders only, see :data:`capsule_gym.control.policy_format.PICKLE_WARNING`).
    ``policy_path``: a policy of the user's (``--policy NAME=PATH``), run as ``name`` with
    the settings it records."""
    if policy_path is not None:
        kw = policy_env_kwargs(policy_path, **env_kwargs)
        return load_policy(policy_path, make_settings(**kw), allow_pickle), kw
    spec = controller_spec(name, "controllers")
    if spec.policy_folder is not None:
        design = env_kwargs["design"]
        run = Path(policy_dir) / spec.policy_folder.format(design=design)
        if not (run / "meta.json").is_file():
            raise ConfigError(f"{name}: no shipped policy for design {design} in {run}")
        # the policy runs with the actuator and env settings it was trained with
        kw = policy_env_kwargs(run, **env_kwargs)
        if spec.observation is not None and kw["observation"] != spec.observation:
            raise ConfigError(f"{name}: the policy in {run} reads observation "
                              f"{kw['observation']!r}; {name} must read {spec.observation!r}")
        return load_policy(run, make_settings(**kw), allow_pickle), kw
    kw = spec.env_kwargs(env_kwargs)
    return make_controller(name, make_settings(**kw)), kw
