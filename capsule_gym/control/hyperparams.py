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
import inspect
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from .. import ENV_ID, OLD_ENV_IDS
from ..config import INT_RANGE, ConfigError, config_dir, is_number, show
from .policy_format import is_layer_width
from .residual import parse_residual
from .sb3_export import algo_class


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
    env_id, entry = read_agent_file(path)
    hp = dict(entry)
    if env_id != ENV_ID:
        from ..envs.versions import version_config

        kw = hp.get("env_kwargs") or {}
        if not isinstance(kw, dict):
            raise ConfigError(f"conf_file: {path}: {env_id}.env_kwargs must be a mapping")
        hp["env_kwargs"] = {**kw, "config": version_config(env_id, kw.get("config"))}
    return env_id, hp


def read_agent_file(path: Path) -> tuple[str, dict[str, Any]]:
    """(env id, entry) of the rl_zoo3-format file ``path``, read with
    :class:`HyperparamLoader`: its one top-level key, the current env id or an older one,
    and the mapping under it (unchecked: the reader of its keys checks them).

    Raises
    ------
    ConfigError
        A missing or malformed file, a tag not allowed, or not exactly one env id holding a
        mapping.
    """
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
    return env_id, dict(data[env_id])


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


#: keys of an entry that capsule-gym takes out before the rest goes to SB3's constructor:
#: rl_zoo3's (n_timesteps, n_envs, env_kwargs, normalize, noise_type, noise_std) and its own
#: (residual: control/residual.py)
OWN_KEYS: tuple[str, ...] = ("n_timesteps", "n_envs", "env_kwargs", "normalize", "residual",
                             "noise_type", "noise_std")
#: SB3 constructor arguments that ``capsule-gym train`` sets itself (--seed, the env, the
#: log folder, the noise of noise_type / noise_std), so a file may not
SET_BY_TRAIN: tuple[str, ...] = ("env", "seed", "device", "tensorboard_log", "verbose",
                                 "action_noise", "_init_setup_model")
#: policy constructor arguments that SB3 itself passes
_SET_BY_SB3: tuple[str, ...] = ("observation_space", "action_space", "lr_schedule")
#: the SB3 policies a file may name: the env's observation is one flat vector, and the
#: safe policy format (control/sb3_export.py) holds MLPs only
POLICIES: tuple[str, ...] = ("MlpPolicy",)
#: the most parallel envs a file may ask for (each is a batch slot of one process)
MAX_ENVS = 4096


def _signature(cls: Any) -> dict[str, inspect.Parameter]:
    """The named constructor arguments of ``cls``, following ``**kwargs`` up its base
    classes (RegularisedTD3 adds ``action_l2`` and passes the rest to SB3's TD3)."""
    out: dict[str, inspect.Parameter] = {}
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        params = inspect.signature(init).parameters
        for name, par in params.items():
            if name != "self" and par.kind not in (par.VAR_POSITIONAL, par.VAR_KEYWORD):
                out.setdefault(name, par)
        if not any(par.kind == par.VAR_KEYWORD for par in params.values()):
            break
    return out


def _annotation(par: inspect.Parameter) -> str:
    a = par.annotation
    if isinstance(a, str):
        return a
    return a.__name__ if isinstance(a, type) else str(a).replace("typing.", "")


_TEXT_NUMBER = ("is text, not a number (YAML 1.1 reads an exponent without a dot, 3e-4, as a "
                "string); write 3.0e-4 or !!float 3e-4 (rl_zoo3 reads this file too and does "
                "not convert it)")


def _is_num(v: Any) -> bool:
    return is_number(v) and math.isfinite(float(v))


def _check_value(name: str, value: Any, kind: str, where: str) -> Any:
    """``value`` checked against SB3's annotation ``kind``; the value to pass (a whole
    float for an int argument becomes an int). One-line errors naming ``where`` and
    ``name``."""

    def bad(why: str) -> ConfigError:
        return ConfigError(f"{where}: {name}: {why}")

    def text_number(v: Any) -> bool:
        return isinstance(v, str) and _check_text(v)

    numeric = kind in ("int", "float") or kind.startswith(("float |", "float|")) \
        or kind in ("str | float", "int | tuple[int, str]")
    if numeric and text_number(value):
        raise bad(f"{show(value)} {_TEXT_NUMBER}")
    if kind == "bool":
        if not isinstance(value, bool):
            raise bad(f"expected true or false, got {show(value)}")
    elif kind == "int" or (kind == "int | tuple[int, str]" and not isinstance(value, list
                                                                              | tuple)):
        value = _integral(value)
        if not _is_int(value, *INT_RANGE):
            raise bad(f"expected an integer, got {show(value)}")
    elif kind == "int | tuple[int, str]":
        if not (len(value) == 2 and isinstance(value[0], int) and not isinstance(value[0], bool)
                and value[1] in ("step", "episode")):
            raise bad(f"expected an integer or [integer, 'step' or 'episode'], got "
                      f"{show(value)}")
        value = (int(value[0]), str(value[1]))
    elif kind == "float":
        if not _is_num(value):
            raise bad(f"expected a finite number, got {show(value)}")
    elif "Callable" in kind and "float" in kind:  # a schedule: a number or lin_<number>
        if isinstance(value, str) and value.startswith("lin_") and text_number(value[4:]) \
                and math.isfinite(float(value[4:])):
            return value
        if not (_is_num(value) or callable(value) or (value is None and "None" in kind)):
            raise bad(f"expected a number or lin_<number> (a linear schedule), got "
                      f"{show(value)}")
    elif kind == "str | float":
        if not (_is_num(value) or isinstance(value, str)):
            raise bad(f"expected a number or a string such as 'auto', got {show(value)}")
    elif kind in ("float | None", "Optional[float]"):
        if not (value is None or _is_num(value)):
            raise bad(f"expected a finite number or null, got {show(value)}")
    elif kind.startswith("dict"):
        if not (value is None or isinstance(value, Mapping)):
            raise bad(f"expected a mapping or null, got {show(value)}")
    elif kind.startswith("type[") and value is not None:
        raise bad(f"a class cannot be given in a hyperparameter file (got {show(value)}); "
                  "allowed: null")
    return value


def _integral(value: Any) -> Any:
    """An integral finite float as an int (YAML and Optuna give ``1e5`` and ``64.0``);
    anything else as it is."""
    if isinstance(value, float) and _is_num(value) and value.is_integer():
        return int(value)
    return value


def _is_int(value: Any, lo: int, hi: int) -> bool:
    """Whether ``value`` is an int (not a bool) from ``lo`` to ``hi``."""
    return isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi


def _check_net_arch(value: Any, where: str) -> None:
    def layers(v: Any) -> bool:
        return isinstance(v, list | tuple) and all(is_layer_width(x) for x in v)

    if value is None or layers(value):
        return
    if isinstance(value, Mapping) and all(layers(v) for v in value.values()):
        return
    raise ConfigError(f"{where}: policy_kwargs.net_arch: expected a list of positive layer "
                      f"widths or a mapping such as dict(pi=[64], qf=[64]), got {show(value)}")


def check_hyperparams(algo: str, hp: Mapping[str, Any], source: str | Path) -> dict[str, Any]:
    """Check an entry of a hyperparameter file (with its overrides) against what it feeds,
    before any work: the keys against the algorithm's SB3 constructor (its signature, with
    RegularisedTD3's ``action_l2`` for TD3) plus :data:`OWN_KEYS`, each value against the
    argument's annotation (numbers where numbers are expected), ``policy`` against SB3's
    policy names, ``policy_kwargs`` against the policy class's constructor, and
    capsule-gym's own keys. A number written as text (``learning_rate: 3e-4``, which YAML 1.1
    reads as a string) is refused, not converted: rl_zoo3 reads the same file and would not
    convert it either. Returns the entry with whole floats of integer arguments as ints.

    Raises
    ------
    ConfigError
        One line naming ``source`` (the file), the key and the allowed keys or values.
    """
    cls = algo_class(algo)
    where = f"conf_file: {source}"
    params = _signature(cls)
    allowed = sorted({*(k for k in params if k not in SET_BY_TRAIN), *OWN_KEYS})
    out = dict(hp)
    for key in out:
        if key in SET_BY_TRAIN:
            raise ConfigError(f"{where}: {key}: set by capsule-gym train (--seed, the env, its "
                              "logs), not by the file; allowed keys: " + ", ".join(allowed))
        if key not in params and key not in OWN_KEYS:
            raise ConfigError(f"{where}: {key}: not an argument of {algo} "
                              f"({cls.__name__}); allowed keys: " + ", ".join(allowed))
    for key, value in list(out.items()):
        if key in params and key != "policy_kwargs":  # policy_kwargs: checked below
            out[key] = _check_value(key, value, _annotation(params[key]), where)
    policy = out.get("policy", "MlpPolicy")
    aliases = getattr(cls, "policy_aliases", {})
    if policy not in POLICIES:  # the env's observation is flat; the export reads MLPs only
        raise ConfigError(f"{where}: policy: {show(policy)} is not allowed; allowed values: "
                          + ", ".join(POLICIES))
    pk = out.get("policy_kwargs")
    if isinstance(pk, str):
        pk = _literal_call(pk)
    if pk is not None:
        if not isinstance(pk, Mapping):
            raise ConfigError(f"{where}: policy_kwargs: expected a mapping, got {show(pk)}")
        pparams = {k: v for k, v in _signature(aliases[policy]).items() if k not in _SET_BY_SB3}
        for key, value in pk.items():
            if key not in pparams:
                raise ConfigError(f"{where}: policy_kwargs.{key}: not an argument of "
                                  f"{aliases[policy].__name__}; allowed keys: "
                                  + ", ".join(pparams))
            if key == "net_arch":
                _check_net_arch(value, where)
            else:
                _check_value(f"policy_kwargs.{key}", value, _annotation(pparams[key]), where)
    for key, lo, hi in (("n_timesteps", 1, INT_RANGE[1]), ("n_envs", 1, MAX_ENVS)):
        if key not in out:
            continue
        v = out[key]
        if isinstance(v, str) and _check_text(v):
            raise ConfigError(f"{where}: {key}: {show(v)} {_TEXT_NUMBER}")
        v = _integral(v)
        if not _is_int(v, lo, hi):
            raise ConfigError(f"{where}: {key}: expected an integer from {lo} to {hi:,}, got "
                              f"{show(out[key])}")
    if out.get("noise_type") not in (None, "normal"):
        raise ConfigError(f"{where}: noise_type: {show(out['noise_type'])} is not allowed; "
                          "allowed values: normal, null")
    if "noise_std" in out and not (_is_num(out["noise_std"]) and out["noise_std"] >= 0):
        raise ConfigError(f"{where}: noise_std: expected a finite number >= 0, got "
                          f"{show(out['noise_std'])}")
    if not isinstance(out.get("env_kwargs") or {}, Mapping):
        raise ConfigError(f"{where}: env_kwargs: expected a mapping of env arguments, got "
                          f"{show(out['env_kwargs'])}")
    norm = out.get("normalize", False)
    if not isinstance(norm, bool | str | Mapping):
        raise ConfigError(f"{where}: normalize: expected true, false or a mapping, got "
                          f"{show(norm)}")
    return out


def _check_text(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return False
    return True


def split_hyperparams(hp: Mapping[str, Any]) -> dict[str, Any]:
    """rl_zoo3 entry -> n_timesteps, n_envs, normalize kwargs, env kwargs, residual base
    (:class:`~capsule_gym.control.residual.ResidualSpec` or None), noise, algo kwargs."""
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
    # capsule-gym's key, not rl_zoo3's: see control/residual.py
    value = hp.pop("residual", None)
    out["residual"] = parse_residual(_literal_call(value, "residual")
                                     if isinstance(value, str) else value)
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
