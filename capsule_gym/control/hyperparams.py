"""rl_zoo3 hyperparameter files: read safely, split into what SB3 and capsule-gym take.

Hyperparameters come from ``configs/agents/<algo>.yml`` in rl_zoo3's format (top-level key
the env id), so ``rl_zoo3 train --algo sac --env CapsuleEDS-v1 --gym-packages capsule_gym
--conf-file configs/agents/sac.yml`` reads the same file. A file whose key is an older id
(``CapsuleEDS-v0``) trains on that id's defaults: its ``env_kwargs`` get the id's reward
preset under their ``config`` (:func:`~capsule_gym.envs.versions.version_config`), as
``gym.make`` of that id gives. It is read with a safe YAML
loader (:class:`HyperparamLoader`): no tag that builds Python objects is accepted, and
``policy_kwargs``-style strings are parsed as literals, never evaluated.
"""

from __future__ import annotations

import ast
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from .. import ENV_ID, OLD_ENV_IDS
from ..config import ConfigError, config_dir
from .residual import parse_residual
from .sb3_export import algo_class
from .shaping import parse_shaping


class HyperparamLoader(yaml.SafeLoader):
    """Safe YAML for rl_zoo3 hyperparameter files.

    PyYAML's SafeLoader: plain YAML and the standard scalar tags rl_zoo3 files use
    (``!!float 2e5``, ``!!int``, ``!!str``, ``!!bool``, ``!!null``), plus ``!!python/tuple``
    (a list read as a tuple, which rl_zoo3 uses for ``train_freq``). Any other tag, in
    particular ``!!python/object...`` and ``!!python/name``, is refused: reading a
    hyperparameter file never builds an object or runs code.
    """


def _tuple(loader: yaml.SafeLoader, node: yaml.Node) -> tuple[Any, ...]:
    if not isinstance(node, yaml.SequenceNode):
        raise yaml.constructor.ConstructorError(None, None, "!!python/tuple needs a list",
                                                node.start_mark)
    return tuple(loader.construct_sequence(node, deep=True))


HyperparamLoader.add_constructor("tag:yaml.org,2002:python/tuple", _tuple)


def load_hyperparams(algo: str, conf_file: str | Path | None = None) -> dict[str, Any]:
    """The env id's entry of an rl_zoo3 hyperparameter file (safe YAML): the current id's
    (:data:`capsule_gym.ENV_ID`), or an older id's with that id's reward preset put under its
    ``env_kwargs``' ``config``."""
    return load_hyperparams_with_id(algo, conf_file)[1]


def load_hyperparams_with_id(algo: str, conf_file: str | Path | None = None
                             ) -> tuple[str, dict[str, Any]]:
    """(the file's env id, its entry) of an rl_zoo3 hyperparameter file; see
    :func:`load_hyperparams`.

    Parameters
    ----------
    algo : str
        The algorithm (``ppo``, ``sac``, ``td3``).
    conf_file : str or Path, optional
        The file; default ``configs/agents/<algo>.yml``.

    Returns
    -------
    env_id : str
        The file's one top-level key: the current env id or an older one.
    hp : dict
        Its entry; for an older id, ``env_kwargs.config`` carries that id's reward preset
        under the file's own config (:func:`~capsule_gym.envs.versions.version_config`).

    Raises
    ------
    ConfigError
        A missing or malformed file, a tag not allowed, or not exactly one env id.
    """
    algo_class(algo)
    path = Path(conf_file) if conf_file else config_dir() / "agents" / f"{algo}.yml"
    if not path.is_file():
        raise ConfigError(f"conf_file: {path} not found")
    try:
        data = yaml.load(path.read_text(), Loader=HyperparamLoader)  # noqa: S506 (safe)
    except yaml.constructor.ConstructorError as exc:
        tag = str(getattr(exc, "problem", "") or "").split("tag")[-1].strip(" '")
        line = f" at line {exc.problem_mark.line + 1}" if exc.problem_mark else ""
        raise ConfigError(f"conf_file: {path}: tag {tag or '?'}{line} is not allowed (only "
                          "plain YAML and !!float, !!int, !!str, !!bool, !!null, "
                          "!!python/tuple)") from None
    except yaml.YAMLError:
        raise ConfigError(f"conf_file: {path} is malformed YAML") from None
    ids = [k for k in (ENV_ID, *OLD_ENV_IDS) if isinstance(data, dict) and k in data]
    if len(ids) != 1:
        raise ConfigError(f"conf_file: {path} needs one top-level key {ENV_ID!r} (or an "
                          "older id: " + ", ".join(OLD_ENV_IDS) + f"), has {len(ids)}")
    env_id = ids[0]
    if not isinstance(data[env_id], dict):
        raise ConfigError(f"conf_file: {path}: {env_id} must be a mapping")
    hp = dict(data[env_id])
    if env_id != ENV_ID:
        from ..envs.versions import version_config

        kw = hp.get("env_kwargs") or {}
        if not isinstance(kw, dict):
            raise ConfigError(f"conf_file: {path}: {env_id}.env_kwargs must be a mapping")
        hp["env_kwargs"] = {**kw, "config": version_config(env_id, kw.get("config"))}
    return env_id, hp


def _schedule(value: Any) -> Any:
    """rl_zoo3's ``lin_<x>`` linear schedule, or the value itself."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress: progress * start
    return value


def _literal_call(text: str, name: str = "policy_kwargs") -> dict[str, Any]:
    """Parse ``dict(net_arch=[64, 64], log_std_init=-1.0)`` without eval."""
    try:
        tree = ast.parse(text, mode="eval").body
        if isinstance(tree, ast.Dict):
            return dict(ast.literal_eval(text))
        if not (isinstance(tree, ast.Call) and isinstance(tree.func, ast.Name)
                and tree.func.id == "dict" and not tree.args):
            raise ValueError
        return {kw.arg: ast.literal_eval(kw.value) for kw in tree.keywords if kw.arg}
    except (ValueError, SyntaxError, TypeError):
        raise ConfigError(f"{name}: {text!r} must be dict(...) or {{...}} of literals"
                          ) from None


def split_hyperparams(hp: Mapping[str, Any]) -> dict[str, Any]:
    """rl_zoo3 entry -> n_timesteps, n_envs, normalize kwargs, env kwargs, residual base
    (:class:`~capsule_gym.control.residual.ResidualSpec` or None), training reward shaping
    (:class:`~capsule_gym.control.shaping.RMSShaping` or None), noise, algo kwargs."""
    hp = dict(hp)
    out: dict[str, Any] = {
        "n_timesteps": int(float(hp.pop("n_timesteps", 1e5))),
        "n_envs": int(hp.pop("n_envs", 1)),
        "env_kwargs": dict(hp.pop("env_kwargs", {}) or {}),
    }
    norm = hp.pop("normalize", False)
    if isinstance(norm, str):
        norm = (_literal_call(norm, "normalize") if norm.strip().startswith(("dict", "{"))
                else norm)
    out["normalize"] = ({"norm_obs": True, "norm_reward": True} if norm is True
                        else dict(norm) if isinstance(norm, dict) else None)
    if "policy_kwargs" in hp and isinstance(hp["policy_kwargs"], str):
        hp["policy_kwargs"] = _literal_call(hp["policy_kwargs"])
    for key in ("learning_rate", "clip_range"):
        if key in hp:
            hp[key] = _schedule(hp[key])
    # capsule-gym's keys, not rl_zoo3's: see control/residual.py and control/shaping.py
    for key, parse in (("residual", parse_residual), ("rms_shaping", parse_shaping)):
        value = hp.pop(key, None)
        out[key] = parse(_literal_call(value, key) if isinstance(value, str) else value)
    noise_type = hp.pop("noise_type", None)
    noise_std = float(hp.pop("noise_std", 0.1))
    out["noise"] = (noise_type, noise_std)
    out["algo_kwargs"] = hp
    return out


def plain(obj: Any) -> Any:
    """``obj`` with tuples as lists, for ``yaml.safe_dump`` (the run's ``config.yml``)."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v) for v in obj]
    return obj
