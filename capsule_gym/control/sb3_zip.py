"""Bare Stable-Baselines3 ``.zip`` files (an rl_zoo3 run, say), read without unpickling.

An SB3 ``model.zip`` holds pickles beside a JSON ``data`` entry: this module reads only the
JSON (:func:`sb3_zip_data`, refused before it is decompressed if it is larger than
:data:`~.policy_format.METADATA_MAX_BYTES`), the algorithm it names (:func:`sb3_zip_algo`),
the files around it (:func:`sb3_zip_files`) and the env arguments of rl_zoo3's
``config.yml`` and ``args.yml`` (:func:`zoo_env_kwargs`, safe YAML). What the zip's policy
was trained on, as ``meta.json`` would say, is :func:`~.policy_env.sb3_zip_meta`.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from ..config import ConfigError
from .algorithms import ALGOS
from .policy_format import METADATA_MAX_BYTES, read_capped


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


def zoo_env_kwargs(files: Mapping[str, Path | None]) -> dict[str, Any]:
    """The env arguments rl_zoo3 recorded beside an SB3 zip (``files``:
    :func:`sb3_zip_files`): ``env_kwargs`` of its ``config.yml``, then of its ``args.yml``
    (the command line's) on top; empty when neither is there. Safe YAML (no code runs),
    one-line :class:`ConfigError` for a file that is not."""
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
    return kwargs
