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

import hashlib
import json
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from ..config import (
    ConfigError,
    finite_float,
    from_dict,
    merge,
    resource_dir,
    show,
    to_dict,
    whole_int,
)
from ..envs.settings import EnvParams, EnvSettings, make_settings
from ..envs.task import REWARD_RENAMED, renamed_fields
from .algorithms import ALGOS

POLICY_FILE = "policy.json"
WEIGHTS_FILE = "policy.safetensors"
POLICY_FORMAT = "capsule-gym-policy"
POLICY_FORMAT_VERSION = 1
#: the largest layer width (and observation or action size) a policy file may state: far
#: above any policy of the env (42 inputs, 6 outputs, 64-256 units), and small enough that
#: building a layer from a tampered size cannot exhaust memory before its tensor is checked
MAX_UNITS = 65_536
#: the largest metadata file capsule-gym reads (``meta.json``, ``policy.json``, rl_zoo3's
#: ``config.yml`` and ``args.yml``, an SB3 zip's JSON ``data`` entry), checked before it is
#: read: these are a few kB (the largest shipped one, a meta.json, is ~10 kB; SB3's
#: ``data`` ~10-50 kB), so 4 MiB leaves ~100x room while a tampered or zip-bombed file
#: costs at most that much memory
METADATA_MAX_BYTES = 4 * 2 ** 20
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
    meta = _read_json(path)
    check_meta(path, meta)
    return meta


def read_capped(path: Path) -> str:
    """The text of a metadata file, refused in one line (before reading) if it is larger
    than :data:`METADATA_MAX_BYTES`."""
    size = path.stat().st_size
    if size > METADATA_MAX_BYTES:
        raise ConfigError(f"policy: {path} is {size:,} bytes; allowed: at most "
                          f"{METADATA_MAX_BYTES:,} (a metadata file of a few kB)")
    try:
        return path.read_text()
    except UnicodeDecodeError:
        raise ConfigError(f"policy: {path} is corrupt (not UTF-8 text)") from None


def _read_json(path: Path) -> dict[str, Any]:
    """A JSON object from ``path``, one-line errors (too large, not JSON, an integer too
    long to read, not an object)."""
    if not path.is_file():
        raise ConfigError(f"policy: {path}: no such file")
    text = read_capped(path)
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ConfigError(f"policy: {path} is corrupt (not JSON)") from None
    except ValueError:  # an integer of more than 4300 digits
        raise ConfigError(f"policy: {path} is corrupt (an integer too long to read)") from None
    if not isinstance(data, dict):
        raise ConfigError(f"policy: {path} is corrupt (not a JSON object)")
    return data


#: meta.json's keys that must hold a JSON object if present
_META_OBJECTS: tuple[str, ...] = ("env_kwargs", "env_settings", "env_params")


def check_meta(path: str | Path, meta: Mapping[str, Any]) -> EnvSettings:
    """Check a policy's ``meta.json`` (already read as ``meta``) before anything runs on it;
    return the env settings its ``env_kwargs`` resolve to.

    One-line :class:`ConfigError` naming the file and the field, for: a key that must be a
    JSON object and is not (``env_kwargs``, ``env_settings``, ``env_params`` and its
    sections), an ``env_kwargs`` entry that is no env argument or whose value the env
    refuses (the env's own checks, :func:`~capsule_gym.envs.settings.make_settings`), an
    ``algo``, ``design``, ``observation`` or ``control`` that is not a known name, and a
    record that contradicts itself: the labels ``design``, ``observation``, ``control``
    against what ``env_kwargs`` resolve to and against ``env_settings``, and the actuator
    and observation-scaling parameters of ``env_params`` against ``env_settings`` (the env a
    policy runs in is built from ``env_kwargs`` and ``env_params``; a label edited alone
    would name a design the policy does not run on).
    """
    from ..envs.settings import ENV_ARGUMENTS, load_env_params

    where = f"policy: {Path(path)}"

    def bad(field: str, why: str) -> ConfigError:
        return ConfigError(f"{where}: {field}: {why}")

    for key in _META_OBJECTS:
        if key in meta and not isinstance(meta[key], Mapping):
            raise bad(key, f"expected a JSON object, got {show(meta[key])}")
    kw = dict(meta.get("env_kwargs") or {})
    unknown = sorted(str(k) for k in kw if k not in ENV_ARGUMENTS)
    if unknown:
        raise bad(f"env_kwargs.{unknown[0]}", "unknown env argument; allowed: "
                  + ", ".join(ENV_ARGUMENTS))
    if "algo" in meta and meta["algo"] not in ALGOS:
        raise bad("algo", f"{show(meta['algo'])} is not allowed; allowed values: "
                  + ", ".join(ALGOS))
    for key in ("design", "observation", "control"):
        if key in meta and not isinstance(meta[key], str):
            raise bad(key, f"expected a name, got {show(meta[key])}")
    if "obs_dim" in meta:
        try:
            whole_int(meta["obs_dim"], "obs_dim")
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
    params = meta.get("env_params") or {}
    for sec, val in params.items():
        if not isinstance(val, Mapping):
            raise bad(f"env_params.{sec}", f"expected a JSON object, got {show(val)}")
    try:
        # the env the policy is run in: its recorded arguments, its own observation mode
        run_kw = {**kw, **({"observation": meta["observation"]} if "observation" in meta
                           else {})}
        settings = make_settings(**run_kw)
    except ConfigError as exc:
        raise ConfigError(f"{where}: env_kwargs.{exc}") from None
    rec = current_record(meta.get("env_settings") or {}, where)
    for key in ("design", "observation", "control"):
        have = getattr(settings, key)
        for field, want in ((key, meta.get(key)), (f"env_settings.{key}", rec.get(key))):
            if want is not None and want != have:
                raise bad(field, f"{show(want)}, but env_kwargs give {key}={have!r} (the "
                          "record contradicts itself: an edited or mixed-up file)")
    if params:
        current = to_dict(load_env_params())
        restored = {sec: {k: v for k, v in params[sec].items() if k in current.get(sec, {})}
                    for sec in POLICY_SECTIONS if isinstance(params.get(sec), Mapping)}
        try:  # the values the policy runs with: the env's own checks
            from_dict(EnvParams, merge(current, restored), "env_params")
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        for sec, values in restored.items():
            for k, v in values.items():
                dotted = f"env.{sec}.{k}"
                if dotted in rec and rec[dotted] != v:
                    raise bad(f"env_params.{sec}.{k}", f"{show(v)} differs from "
                              f"env_settings.{dotted} = {show(rec[dotted])} (an edited file)")
    return settings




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


def sb3_zip_data(path: str | Path) -> bytes:
    """The JSON ``data`` entry of an SB3 zip, read only after the zip's central directory
    says it is at most :data:`METADATA_MAX_BYTES` (and read with that bound, whatever the
    directory claims): a zip bomb is refused in one line before it is decompressed."""
    try:
        with zipfile.ZipFile(path) as zf:
            info = zf.getinfo("data")
            if info.file_size > METADATA_MAX_BYTES:
                raise ConfigError(
                    f"policy: {path}: its 'data' entry is {info.file_size:,} bytes "
                    f"uncompressed; allowed: at most {METADATA_MAX_BYTES:,} (SB3 writes a few "
                    "kB of JSON there; a larger one is a zip bomb or not an SB3 model)")
            with zf.open(info) as fh:
                raw = fh.read(METADATA_MAX_BYTES + 1)
        if len(raw) > METADATA_MAX_BYTES:
            raise ConfigError(f"policy: {path}: its 'data' entry holds more than the "
                              f"{METADATA_MAX_BYTES:,} bytes its directory states")
        json.loads(raw)
    except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError,
            NotImplementedError, RuntimeError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"policy: {path} is not an SB3 model zip (no readable 'data' "
                          "entry)") from None
    return raw


def sb3_zip_algo(path: str | Path) -> str:
    """The algorithm of an SB3 zip, from the policy class's module named in its JSON
    ``data`` entry (``stable_baselines3.sac.policies``, ``...td3.policies``; PPO's generic
    ``common.policies`` with its ``clip_range``); nothing is unpickled."""
    data = json.loads(sb3_zip_data(path))
    try:
        module = str(data["policy_class"]["__module__"])
    except (KeyError, TypeError):
        raise ConfigError(f"policy: {path} is not an SB3 model zip (its 'data' entry names "
                          "no policy class)") from None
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
            text = read_capped(yml)
            try:
                conf = yaml.load(text, Loader=_ZooLoader)  # noqa: S506
            except yaml.YAMLError as exc:
                raise ConfigError(f"policy: {yml} is not safe YAML "
                                  f"({str(exc).splitlines()[0]})") from None
            except ValueError:  # not UTF-8, or an integer of more than 4300 digits
                raise ConfigError(f"policy: {yml} is not readable YAML (not UTF-8 text, or an "
                                  "integer too long to read)") from None
            raw = conf.get("env_kwargs") if isinstance(conf, dict) else None
            kwargs.update(raw if isinstance(raw, Mapping) else {})
        meta = {"env_kwargs": kwargs}
    meta["algo"] = sb3_zip_algo(path)
    settings = check_meta(files["meta"] or path, meta)
    for key in ("design", "observation", "control"):
        meta.setdefault(key, getattr(settings, key))
    return meta


def read_spec(run: str | Path) -> dict[str, Any]:
    """``policy.json`` of a policy folder, checked for its format, version and keys."""
    path = Path(run) / POLICY_FILE
    spec = _read_json(path)
    if spec.get("format") != POLICY_FORMAT:
        raise ConfigError(f"policy: {path} is not a {POLICY_FORMAT} file")
    if spec.get("version") != POLICY_FORMAT_VERSION:
        raise ConfigError(f"policy: {path} has format version {show(spec.get('version'))}; "
                          f"this capsule-gym reads version {POLICY_FORMAT_VERSION}")
    missing = [k for k in ("obs_dim", "action_low", "action_high", "layers", "output")
               if k not in spec]
    if missing or spec["output"] not in ("clip", "unscale"):
        raise ConfigError(f"policy: {path} is incomplete (missing {missing or 'output'})")
    check_spec(path, spec)
    return spec


#: the action dtypes a policy may record (the env's action space is float32)
ACTION_DTYPES: tuple[str, ...] = ("float32", "float64")


def _numbers(path: Path, field: str, value: object, n: int | None) -> list[float]:
    """``value`` as a list of ``n`` finite numbers (any length if None), else one line."""
    if not isinstance(value, list) or (n is not None and len(value) != n):
        raise ConfigError(f"policy: {path}: {field}: expected a list of "
                          f"{n if n is not None else 'some'} numbers, got {show(value)}")
    try:
        return [finite_float(x, f"{field}[{i}]") for i, x in enumerate(value)]
    except ConfigError as exc:
        raise ConfigError(f"policy: {path}: {exc}") from None


def check_spec(path: str | Path, spec: Mapping[str, Any]) -> None:
    """Check ``policy.json`` (read as ``spec``) field by field, before a tensor is read:
    ``obs_dim`` and ``action_dim`` positive integers, the action bounds ``action_dim``
    finite numbers with low < high, ``action_dtype`` one of :data:`ACTION_DTYPES`, the
    layers a list of ``linear`` (positive integer sizes, each taking the size the one
    before gives: ``obs_dim`` first, ``action_dim`` last) and activations, the
    normalisation None or ``obs_dim`` means and non-negative variances with a positive
    epsilon and clip. One-line :class:`ConfigError` naming the file and the field."""
    path = Path(path)

    def bad(field: str, why: str) -> ConfigError:
        return ConfigError(f"policy: {path}: {field}: {why}")

    dims: dict[str, int] = {}
    for key in ("obs_dim", "action_dim"):
        v = spec.get(key, len(spec["action_low"]) if key == "action_dim"
                     and isinstance(spec.get("action_low"), list) else None)
        if isinstance(v, bool) or not isinstance(v, int) or not 0 < v <= MAX_UNITS:
            raise bad(key, f"expected a positive integer (at most {MAX_UNITS}), got {show(v)}")
        dims[key] = v
    low = _numbers(path, "action_low", spec["action_low"], dims["action_dim"])
    high = _numbers(path, "action_high", spec["action_high"], dims["action_dim"])
    if any(lo >= hi for lo, hi in zip(low, high, strict=True)):
        raise bad("action_low", "must be below action_high in every channel")
    dtype = spec.get("action_dtype", "float32")
    if dtype not in ACTION_DTYPES:
        raise bad("action_dtype", f"{show(dtype)} is not allowed; allowed values: "
                  + ", ".join(ACTION_DTYPES))
    layers = spec["layers"]
    if not isinstance(layers, list) or not layers:
        raise bad("layers", f"expected a non-empty list of layers, got {show(layers)}")
    width = dims["obs_dim"]
    for i, layer in enumerate(layers):
        op = layer.get("op") if isinstance(layer, Mapping) else None
        if op in ACTIVATIONS:
            continue
        if op != "linear":
            raise bad(f"layers[{i}]", f"unknown layer {show(op if op is not None else layer)}"
                      "; allowed: linear, " + ", ".join(ACTIVATIONS))
        for key in ("in", "out"):
            v = layer.get(key)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 < v <= MAX_UNITS:
                raise bad(f"layers[{i}].{key}", f"expected a positive integer (at most "
                          f"{MAX_UNITS}), got {show(v)}")
        if layer["in"] != width:
            raise bad(f"layers[{i}].in", f"{layer['in']}, but the layer before gives {width}")
        for key in ("weight", "bias"):
            if (key in layer or key == "weight") and not isinstance(layer.get(key), str):
                raise bad(f"layers[{i}].{key}", f"expected a tensor name, got "
                          f"{show(layer.get(key))}")
        width = layer["out"]
    if width != dims["action_dim"]:
        raise bad("layers", f"the network gives {width} outputs, action_dim is "
                  f"{dims['action_dim']}")
    norm = spec.get("normalization")
    if norm is None:
        return
    if not isinstance(norm, Mapping):
        raise bad("normalization", f"expected a JSON object or null, got {show(norm)}")
    _numbers(path, "normalization.mean", norm.get("mean"), dims["obs_dim"])
    var = _numbers(path, "normalization.var", norm.get("var"), dims["obs_dim"])
    if min(var) < 0:
        raise bad("normalization.var", "variances must be >= 0")
    for key in ("epsilon", "clip_obs"):
        try:
            v = finite_float(norm.get(key), f"normalization.{key}")
        except ConfigError as exc:
            raise ConfigError(f"policy: {path}: {exc}") from None
        if v <= 0:
            raise bad(f"normalization.{key}", f"must be > 0, got {show(norm.get(key))}")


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


#: the former dotted names of ``env_settings`` (reward fields renamed since): former -> current
RECORD_RENAMED: dict[str, str] = {f"env.reward.{old}": f"env.reward.{new}"
                                  for old, new in REWARD_RENAMED.items()}


def current_record(rec: Mapping[str, Any], where: str) -> dict[str, Any]:
    """A recorded ``env_settings`` (:func:`env_settings_record`) under the current names: a
    ``meta.json`` written before a reward field was renamed (``env.reward.acc_scale_m_s2``,
    now ``env.reward.comfort_knee_m_s2``) is compared field for field as it was meant.
    Both names with different values: a one-line :class:`ConfigError` (``where`` first)."""
    try:
        return renamed_fields(rec, "env_settings", RECORD_RENAMED)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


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
    from ..envs.params import load_env_params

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
    if isinstance(rec, Mapping):
        rec = current_record(rec, f"policy: {Path(run)}")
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


def check_weights(run: str | Path, spec: Mapping[str, Any], tensors: Mapping[str, Any]) -> None:
    """Refuse (one line naming ``policy.safetensors`` and the tensor) weights that do not
    fit ``policy.json``'s layers: a tensor missing, of another shape (weight (out, in), bias
    (out,)) or not floating point, or holding NaN or inf (which would make every action
    NaN). ``tensors``: torch tensors or numpy arrays (safetensors' ``load_file``)."""
    import numpy as np

    where = f"policy: {Path(run) / WEIGHTS_FILE}"
    for i, layer in enumerate(spec["layers"]):
        if layer["op"] != "linear":
            continue
        shapes = {"weight": (int(layer["out"]), int(layer["in"])), "bias": (int(layer["out"]),)}
        for key, shape in shapes.items():
            if key not in layer:
                continue
            name = layer[key]
            if name not in tensors:
                raise ConfigError(f"{where}: no tensor {name!r} (policy.json layers[{i}].{key})")
            t = tensors[name]
            floating = (t.is_floating_point() if hasattr(t, "is_floating_point")
                        else np.issubdtype(t.dtype, np.floating))
            if tuple(t.shape) != shape or not floating:
                raise ConfigError(f"{where}: tensor {name!r} is {t.dtype} {tuple(t.shape)}; "
                                  f"policy.json layers[{i}] needs floating point {shape}")
            finite = (bool(t.isfinite().all()) if hasattr(t, "isfinite")
                      else bool(np.isfinite(t).all()))
            if not finite:
                raise ConfigError(f"{where}: tensor {name!r} holds NaN or inf; allowed: "
                                  "finite weights")


def check_init_policy(run: str | Path, algo: str, settings: EnvSettings | None = None,
                      residual: Any = None, normalize: Mapping[str, Any] | None = None,
                      net_arch: Any = None) -> None:
    """Check a policy to fine-tune from (``train(init_policy=...)``) before any work, without
    torch: it exists, is in the safe format and loads (:func:`read_meta`, :func:`read_spec`,
    :func:`check_weights`), was trained with ``algo``; with ``settings`` (the run's env),
    for its design, observation mode, observation size and action size, and of the same
    kind: residual (``residual``: the run's :class:`~.residual.ResidualSpec`, same base
    controller) or plain, with observation normalisation or without (``normalize``: the
    run's VecNormalize arguments), and, where the run's ``net_arch`` is given, with its
    hidden layers. One-line :class:`ConfigError` naming ``init_policy``."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    from ..envs.sensors import observation_size

    p = Path(run)
    where = f"init_policy: {p}"
    if not p.exists():
        raise ConfigError(f"{where}: no such folder; allowed: a policy folder in the safe "
                          "format (policy.json, policy.safetensors, meta.json), e.g. policies/A")
    if is_sb3_zip(p) or not all((p / f).is_file() for f in (POLICY_FILE, WEIGHTS_FILE,
                                                             "meta.json")):
        raise ConfigError(f"{where} is not a policy folder in the safe format (needs "
                          f"{POLICY_FILE}, {WEIGHTS_FILE} and meta.json; convert SB3 files "
                          "with capsule_gym.control.policy.convert_sb3_policy)")
    meta = read_meta(p)
    spec = read_spec(p)
    try:
        tensors = load_file(str(p / WEIGHTS_FILE))
    except (SafetensorError, OSError, ValueError) as exc:
        raise ConfigError(f"{where}/{WEIGHTS_FILE} is corrupt ({type(exc).__name__})") from None
    check_weights(p, spec, tensors)
    check_weights_digest(p, meta)
    if meta.get("algo") != algo:
        raise ConfigError(f"{where} was trained with {meta.get('algo')!r}; this run trains "
                          f"{algo!r} (an actor of one algorithm does not start another's)")
    if settings is None:
        return
    for key in ("design", "observation"):
        if meta.get(key) != getattr(settings, key):
            raise ConfigError(f"{where} was trained for {key}={meta.get(key)!r}; this run "
                              f"trains {key}={getattr(settings, key)!r}")
    n_obs = observation_size(settings.observation)
    n_act = 6 if settings.control == "active" else 0
    if spec["obs_dim"] != n_obs or len(spec["action_low"]) != n_act:
        raise ConfigError(f"{where} maps {spec['obs_dim']} observations to "
                          f"{len(spec['action_low'])} actions; this run's env has {n_obs} "
                          f"and {n_act}")
    rec = meta.get("residual")
    if (rec is None) != (residual is None):
        raise ConfigError(f"{where} is a {'plain' if rec is None else 'residual'} policy; this "
                          f"run trains a {'plain' if residual is None else 'residual'} one "
                          "(use the policy's own config.yml as --conf-file)")
    if rec is not None and isinstance(rec, Mapping) \
            and rec.get("controller") != residual.controller:
        raise ConfigError(f"{where} is a residual on {rec.get('controller')!r}; this run's "
                          f"base is {residual.controller!r}")
    has_norm = spec.get("normalization") is not None
    wants_norm = normalize is not None and bool(normalize.get("norm_obs", True))
    if has_norm != wants_norm:
        raise ConfigError(f"{where} was trained {'with' if has_norm else 'without'} "
                          "observation normalisation, this run "
                          f"{'with' if wants_norm else 'without'} (use the policy's own "
                          "config.yml as --conf-file)")
    hidden = [int(la["out"]) for la in spec["layers"] if la["op"] == "linear"][:-1]
    want = net_arch.get("pi") if isinstance(net_arch, Mapping) else net_arch
    if want is not None and list(want) != hidden:
        raise ConfigError(f"{where} has hidden layers {hidden}; this run's net_arch is "
                          f"{list(want)} (use the policy's own config.yml as --conf-file)")


#: meta.json's record of its weights: the SHA-256 of ``policy.safetensors`` (written by
#: training and the policy selection; an older folder without it is not checked)
WEIGHTS_DIGEST = "weights_sha256"


def weights_digest(run: str | Path) -> str:
    """SHA-256 (hex) of the policy folder's ``policy.safetensors``."""
    return hashlib.sha256((Path(run) / WEIGHTS_FILE).read_bytes()).hexdigest()


def check_weights_digest(run: str | Path, meta: Mapping[str, Any]) -> None:
    """Refuse, in one line, a ``meta.json`` that records the digest of other weights than
    the folder's (a meta.json copied from another policy's folder: the designs' networks
    have the same shapes, so nothing else can tell)."""
    want = meta.get(WEIGHTS_DIGEST)
    if want is None:
        return
    have = weights_digest(run)
    if want != have:
        raise ConfigError(f"policy: {Path(run) / 'meta.json'}: {WEIGHTS_DIGEST}: "
                          f"{show(want, 20)} is not the digest of {WEIGHTS_FILE} "
                          f"({have[:16]}...): the meta.json of another policy")
