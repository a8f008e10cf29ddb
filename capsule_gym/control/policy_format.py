"""The policy file format: what a policy folder holds and what it was trained on.

A policy folder holds, in a format that loads without running any code:

* ``policy.safetensors``: the weights of the policy network (safetensors: raw tensors and
  a JSON header, no pickle);
* ``policy.json``: the network's architecture (a list of layers: ``linear`` with the names
  of its weight and bias tensors, or an activation), the action bounds and the output
  transform SB3's ``predict(deterministic=True)`` applies, and the VecNormalize
  observation statistics (mean, variance, epsilon, clip) as plain numbers;
* ``meta.json``: algorithm, design, the env arguments it was trained with, the resolved
  env settings it depends on (``env_settings``: design, observation and control mode,
  control rate, actuator, reward and observation-scaling parameters) and all resolved env
  parameters (``env_params``), the command that made it, and for a residual policy
  (:mod:`capsule_gym.control.residual`) ``residual``: its base controller, scale and the LQR
  weights it was trained on; ``config.yml``: hyperparameters.

Stable-Baselines3's own files (``model.zip``, ``vecnormalize.pkl``) are pickles: loading one
runs whatever code it carries (:data:`PICKLE_WARNING`); :mod:`.sb3_export` writes and
converts them. This module reads only JSON and YAML: for a bare SB3 ``.zip`` (an rl_zoo3
run, say) it reads the algorithm from the zip's JSON ``data`` entry and the env arguments
from a ``meta.json`` or rl_zoo3 ``config.yml`` beside it, never unpickling.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from ..config import ConfigError, merge, resource_dir, to_dict
from ..envs.settings import EnvSettings, make_settings
from .algorithms import ALGOS

POLICY_FILE = "policy.json"
WEIGHTS_FILE = "policy.safetensors"
POLICY_FORMAT = "capsule-gym-policy"
POLICY_FORMAT_VERSION = 1
#: activations a policy network may use (torch.nn class names)
ACTIVATIONS: tuple[str, ...] = ("Tanh", "ReLU", "ELU", "SiLU", "GELU", "LeakyReLU")
#: why SB3 files need an explicit option (shared by the CLI help and the errors)
PICKLE_WARNING = ("SB3 model.zip and vecnormalize.pkl are pickles: loading one runs any code "
                  "it carries, so only load folders from a source you trust")




def shipped_policy_dir() -> Path:
    """Folder of the shipped policies, one subfolder per design (``policies/`` at the
    repository root, shipped as the package resource ``capsule_gym._policies``)."""
    return resource_dir("capsule_gym._policies")


def shipped_policy_names() -> tuple[str, ...]:
    """The shipped policies' names (``A``, ``A_sensors``, ...): the folders of
    :func:`shipped_policy_dir` that hold a ``meta.json``."""
    root = shipped_policy_dir()
    return tuple(sorted(p.name for p in root.iterdir() if (p / "meta.json").is_file()))


def resolve_policy(policy: str | Path, where: str = "policy") -> Path:
    """The policy ``policy`` names: a file or folder that exists (a policy folder, a run, an
    SB3 ``.zip``), else a shipped policy's name (:func:`shipped_policy_names`, e.g.
    ``A_sensors``), found in the installed package from any folder. Anything else is a
    one-line error naming ``where`` and the shipped names. Reads only the folder listing."""
    path = Path(policy)
    if path.exists():
        return path
    names = shipped_policy_names()
    if str(policy) in names:
        return shipped_policy_dir() / str(policy)
    raise ConfigError(f"{where}: {str(policy)!r} is neither a file or folder here nor a "
                      "shipped policy; allowed: the path of a policy folder (a training run "
                      "or its best/), of an SB3 .zip (with --allow-pickle), or a shipped "
                      "policy's name: " + ", ".join(names))


def read_meta(run: str | Path) -> dict[str, Any]:
    """``meta.json`` of a policy folder, with one-line errors; for an SB3 ``.zip`` file, the
    same keys as far as its files tell them (:func:`sb3_zip_meta`)."""
    if is_sb3_zip(run):
        return sb3_zip_meta(run)
    path = Path(run) / "meta.json"
    if not path.is_file():
        raise ConfigError(f"policy: {Path(run)} has no meta.json (train one with "
                          "capsule-gym train)")
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ConfigError(f"policy: {path} is corrupt (not JSON)") from None
    if not isinstance(meta, dict):
        raise ConfigError(f"policy: {path} is corrupt (not a JSON object)")
    return meta




# ------------------------------------------------------------------ bare SB3 zips (rl_zoo3)

def is_sb3_zip(path: str | Path) -> bool:
    """Whether ``path`` names a file ending in ``.zip`` (an SB3 model saved by ``save``)."""
    p = Path(path)
    return p.suffix == ".zip" and p.is_file()


class _ZooLoader(yaml.SafeLoader):
    """Safe YAML plus the one tag rl_zoo3's ``config.yml`` uses (an OrderedDict written as
    a list of [key, value] pairs), built as a plain dict: no code runs."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[str, Any]:
    seq = loader.construct_sequence(node, deep=True)  # type: ignore[arg-type]
    pairs = seq[0] if len(seq) == 1 and isinstance(seq[0], list) else seq
    return {str(k): v for k, v in pairs}


_ZooLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                           _ordered_dict)


def sb3_zip_files(path: str | Path) -> dict[str, Path | None]:
    """The files around an SB3 zip: ``meta.json`` beside it, and ``vecnormalize.pkl`` and
    rl_zoo3's ``config.yml`` (hyperparameters) and ``args.yml`` (its command line) beside it
    or in rl_zoo3's ``<folder>/<env id>/``."""
    p = Path(path)
    dirs = [p.parent, *sorted(d for d in p.parent.glob("*") if d.is_dir())]

    def first(name: str) -> Path | None:
        return next((d / name for d in dirs if (d / name).is_file()), None)

    meta = p.parent / "meta.json"
    return {"meta": meta if meta.is_file() else None, "vecnormalize": first("vecnormalize.pkl"),
            "config": first("config.yml"), "args": first("args.yml")}


def sb3_zip_algo(path: str | Path) -> str:
    """The algorithm of an SB3 zip, from the policy class's module named in its JSON
    ``data`` entry (``stable_baselines3.sac.policies``, ``...td3.policies``; PPO's generic
    ``common.policies`` with its ``clip_range``); nothing is unpickled."""
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
        module = str(data["policy_class"]["__module__"])
    except (zipfile.BadZipFile, KeyError, TypeError, ValueError, OSError):
        raise ConfigError(f"policy: {path} is not an SB3 model zip (no readable 'data' "
                          "entry)") from None
    for algo in ALGOS:
        if f".{algo}." in f".{module}.":
            return algo
    if module.endswith("common.policies") and "clip_range" in data:
        return "ppo"  # PPO saves SB3's generic ActorCriticPolicy and its clip range
    raise ConfigError(f"policy: {path} holds a {module} policy; allowed: "
                      + ", ".join(ALGOS))


def sb3_zip_meta(path: str | Path) -> dict[str, Any]:
    """``meta.json``'s keys for a bare SB3 zip: ``algo`` (from the zip), ``env_kwargs``
    (from a ``meta.json`` beside it, else rl_zoo3's ``config.yml``, else the defaults), and
    the ``design``, ``observation`` and ``control`` they resolve to."""
    files = sb3_zip_files(path)
    if files["meta"] is not None:
        meta = read_meta(Path(path).parent)
    else:
        kwargs: dict[str, Any] = {}
        for key in ("config", "args"):  # the file's env_kwargs, then the command line's
            yml = files[key]
            if yml is None:
                continue
            try:
                conf = yaml.load(yml.read_text(), Loader=_ZooLoader)  # noqa: S506
            except yaml.YAMLError as exc:
                raise ConfigError(f"policy: {yml} is not safe YAML "
                                  f"({str(exc).splitlines()[0]})") from None
            raw = conf.get("env_kwargs") if isinstance(conf, dict) else None
            kwargs.update(raw if isinstance(raw, Mapping) else {})
        meta = {"env_kwargs": kwargs}
    meta["algo"] = sb3_zip_algo(path)
    settings = make_settings(**meta.get("env_kwargs", {}))
    for key in ("design", "observation", "control"):
        meta.setdefault(key, getattr(settings, key))
    return meta


def read_spec(run: str | Path) -> dict[str, Any]:
    """``policy.json`` of a policy folder, checked for its format, version and keys."""
    path = Path(run) / POLICY_FILE
    try:
        spec = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ConfigError(f"policy: {path} is corrupt (not JSON)") from None
    if not isinstance(spec, dict) or spec.get("format") != POLICY_FORMAT:
        raise ConfigError(f"policy: {path} is not a {POLICY_FORMAT} file")
    if spec.get("version") != POLICY_FORMAT_VERSION:
        raise ConfigError(f"policy: {path} has format version {spec.get('version')!r}; "
                          f"this capsule-gym reads version {POLICY_FORMAT_VERSION}")
    missing = [k for k in ("obs_dim", "action_low", "action_high", "layers", "output")
               if k not in spec]
    if missing or spec["output"] not in ("clip", "unscale"):
        raise ConfigError(f"policy: {path} is incomplete (missing {missing or 'output'})")
    return spec


# ------------------------------------------------------------------ env settings of a policy

def env_settings_record(settings: EnvSettings) -> dict[str, Any]:
    """The resolved env settings a policy depends on, flattened to dotted names.

    Recorded in ``meta.json`` (``env_settings``) at training time and compared by
    :class:`PolicyController` with the env it is asked to run in: design, observation and
    control mode, control rate, and every actuator, reward and observation-scaling
    parameter. JSON-normalised (tuples become lists) so that a record read back from
    ``meta.json`` compares equal.
    """
    rec: dict[str, Any] = {"design": settings.design, "observation": settings.observation,
                           "control": settings.control, "control_hz": settings.control_hz}
    for section in ("actuator", "reward", "observation"):
        for key, val in to_dict(getattr(settings.env, section)).items():
            rec[f"env.{section}.{key}"] = val
    return dict(json.loads(json.dumps(rec)))


def policy_meta(settings: EnvSettings, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """The env part of ``meta.json``: the env arguments, the settings a policy depends on
    (:func:`env_settings_record`), the scenario it was trained on and every resolved env
    parameter (``env_params``, the ``env`` section of ``configs/env.yaml`` as resolved)."""
    return {
        "observation": settings.observation, "control": settings.control,
        "env_kwargs": json.loads(json.dumps(dict(env_kwargs), default=str)),
        "env_settings": {**env_settings_record(settings),
                         "speed_kmh": list(settings.speed_kmh),
                         "duration_s": settings.duration_s,
                         "coil_ripple": settings.coil_ripple},
        "env_params": json.loads(json.dumps(to_dict(settings.env))),
    }


#: sections of the env parameters that define what a policy sees and does (its observation
#: scaling and its actuators): restored from ``meta.json`` to run it, and checked on load
POLICY_SECTIONS: tuple[str, ...] = ("actuator", "observation")


#: sections of the env parameters that score an episode: a policy runs with the scenario's
#: (:func:`policy_env_kwargs`), not with those its training config set
SCENARIO_SECTIONS: tuple[str, ...] = ("reward", "limits", "sensors")


def policy_env_kwargs(run: str | Path, *, as_trained: bool = False, **scenario: Any
                      ) -> dict[str, Any]:
    """Env arguments to run the policy in ``run`` on ``scenario`` (speed, duration, guideway,
    ripple, ...).

    The env arguments it was trained with, the scenario's on top, always its own
    observation mode, and the actuator and observation-scaling parameters it was trained
    with (from ``env_params`` of ``meta.json``, so that a later edit of ``configs/env.yaml``
    does not change what the policy sees and does; keys the current schema no longer has are
    left out). The reward, limits and sensors stay the scenario's (``configs/env.yaml``, or
    the scenario's ``config``), so that every controller of a benchmark is scored alike: the
    ``config`` recorded at training (``env_kwargs`` of ``meta.json``, e.g. an older env id's
    reward preset) loses its ``env`` sections :data:`SCENARIO_SECTIONS`.

    Parameters
    ----------
    run : str or Path
        The policy folder (``meta.json``).
    as_trained : bool, optional
        Keep the recorded ``config`` whole (its reward, limits and sensors): the training
        env's scoring, as :func:`~capsule_gym.control.training.select_best` validates with.
    **scenario
        Env arguments that replace the recorded ones (a ``config`` among them replaces the
        recorded config).

    Returns
    -------
    dict
        Keyword arguments of the env (``gym.make``, ``make_settings``).
    """
    from ..envs.settings import load_env_params

    meta = read_meta(run)
    recorded = dict(meta.get("env_kwargs", {}))
    own = recorded.get("config")
    if not as_trained and isinstance(own, Mapping) and isinstance(own.get("env"), Mapping):
        env = {k: v for k, v in own["env"].items() if k not in SCENARIO_SECTIONS}
        recorded["config"] = {**own, "env": env}
    kw = {**recorded, **scenario, "observation": meta.get("observation", "full")}
    params = meta.get("env_params")
    config = kw.get("config")
    if isinstance(params, Mapping) and (config is None or isinstance(config, Mapping)):
        current = to_dict(load_env_params())
        restored = {sec: {k: v for k, v in params[sec].items() if k in current[sec]}
                    for sec in POLICY_SECTIONS if isinstance(params.get(sec), Mapping)}
        config = dict(config or {})
        config["env"] = merge(restored, config.get("env") or {})
        kw["config"] = config
    return kw


def check_env_settings(run: str | Path, meta: Mapping[str, Any], settings: EnvSettings,
                       check_reward: bool = False) -> None:
    """Refuse (one line naming the setting) an env whose settings differ from the policy's:
    design, observation and control mode, control rate, actuator and observation-scaling
    parameters; with ``check_reward`` also the reward parameters (the reward does not change
    what a deterministic policy does, and a benchmark scores every controller with one
    reward, so it is not checked by default)."""
    rec = meta.get("env_settings")
    have = env_settings_record(settings)
    sections = (*POLICY_SECTIONS, *(("reward",) if check_reward else ()))
    if isinstance(rec, Mapping):
        keys = [k for k in have if k in rec
                and (not k.startswith("env.") or k.split(".")[1] in sections)]
        want = dict(rec)
    else:  # a folder from before env_settings were recorded
        keys = ["design", "observation", "control"]
        want = {k: meta.get(k) for k in keys}
    for key in keys:
        if want[key] != have[key]:
            raise ConfigError(f"policy: {Path(run)} was trained for {key}={want[key]!r}, "
                              f"the environment has {key}={have[key]!r}")


def settings_of(run: str | Path, **scenario: Any) -> EnvSettings:
    """The env settings to run the policy in ``run`` on ``scenario``."""
    return make_settings(**policy_env_kwargs(run, **scenario))
