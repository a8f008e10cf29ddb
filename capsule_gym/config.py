"""Typed, frozen parameter dataclasses loaded from YAML with validation.

Every loader in capsule-gym goes through :func:`from_dict`, so an unknown key, a wrong
type or a value outside its documented range is reported the same way everywhere: one
line naming the field (as a dotted path) and what is allowed.
"""

from __future__ import annotations

import collections
import copy
import dataclasses
import hashlib
import math
import os
import re
import sys
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar, Union, get_args, get_origin, get_type_hints

import numpy as np
import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value that is missing, unknown, mistyped or out of range."""


def resource_dir(package: str) -> Path:
    """Folder of a data package shipped inside the distribution, as a real path.

    ``configs/`` and ``policies/`` stay at the top of the repository; ``pyproject.toml``
    maps them to the packages ``capsule_gym._configs`` and ``capsule_gym._policies``, so
    they are found through :mod:`importlib.resources` in a source checkout, an editable
    install (``pip install -e .``), ``pip install .`` and an installed wheel alike.
    """
    import importlib.resources

    try:
        root = importlib.resources.files(package)
    except ModuleNotFoundError:
        raise ConfigError(f"{package}: data package not installed (reinstall capsule-gym, "
                          "or set CAPSULE_GYM_CONFIG_DIR)") from None
    if not isinstance(root, Path) or not root.is_dir():
        raise ConfigError(f"{package}: data is not on the file system ({root}); install "
                          "capsule-gym unzipped or set CAPSULE_GYM_CONFIG_DIR")
    return root


def config_dir() -> Path:
    """Folder holding the shipped YAML configs (``configs/`` at the repository root, shipped
    as the package resource ``capsule_gym._configs``).

    ``CAPSULE_GYM_CONFIG_DIR`` overrides it, for users who keep their own copies.
    """
    env = os.environ.get("CAPSULE_GYM_CONFIG_DIR")
    if env:
        return Path(env)
    return resource_dir("capsule_gym._configs")


_URL_PASSWORD = re.compile(r"(?P<head>[A-Za-z][A-Za-z0-9+.\-]*://[^/\s:@]*:)(?P<pw>[^\s/]*)@")


def redact_url(text: str) -> str:
    """``text`` with the password of every URL in it replaced by ``***``.

    ``postgresql://user:secret@host/db`` becomes ``postgresql://user:***@host/db``; URLs
    without a password, and text that is not a URL, are returned unchanged. Used for
    everything capsule-gym prints, logs or writes that may hold a database URL (Optuna's
    ``--storage``).
    """
    return _URL_PASSWORD.sub(lambda m: f"{m.group('head')}***@", str(text))


#: libyaml's parser where PyYAML was built with it (the same safe constructor: the same
#: values, no code run), else PyYAML's pure-Python one
_SAFE_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: parsed files by the BLAKE2b digest of their bytes (hashing is far cheaper than parsing,
#: and, unlike a file's modification time and size, cannot miss a rewrite): every env and
#: controller reads the same few files; the least recently used entry goes beyond
#: :data:`PARSED_CACHE_SIZE`
_PARSED: collections.OrderedDict[bytes, Any] = collections.OrderedDict()
#: entries of the parsed-YAML cache (the shipped configs are about ten files)
PARSED_CACHE_SIZE = 64


def content_digest(data: bytes) -> bytes:
    """The cache key of a file's content: the BLAKE2b digest (16 bytes) of its bytes."""
    return hashlib.blake2b(data, digest_size=16).digest()


def load_yaml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a YAML mapping, turning parse errors into a one-line :class:`ConfigError`.

    Each content is parsed once: the file's bytes are read and hashed on every call, and a
    file whose bytes were parsed before (under any name, at any time) is not parsed again;
    the cache keeps the :data:`PARSED_CACHE_SIZE` most recently used contents. Every call
    returns its own copy, so a caller may change what it gets."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file not found: {p}")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    key = content_digest(raw)
    if key in _PARSED:
        _PARSED.move_to_end(key)
        return copy.deepcopy(_PARSED[key])
    try:
        data = yaml.load(raw, Loader=_SAFE_LOADER)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{p}: malformed YAML{where}") from None
    except ValueError:  # an integer of more than 4300 digits (Python's int-string limit)
        raise ConfigError(f"{p}: malformed YAML (an integer too long to read; allowed: "
                          f"numbers of magnitude at most {FLOAT_MAX:.4g})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: top level must be a mapping, got {type(data).__name__}")
    _PARSED[key] = data
    while len(_PARSED) > PARSED_CACHE_SIZE:
        _PARSED.popitem(last=False)
    return copy.deepcopy(data)


def merge(base: Mapping[str, Any], override: Mapping[str, Any] | None) -> dict[str, Any]:
    """Recursive dict merge: ``override`` wins, nested mappings are merged key by key."""
    out = dict(base)
    for key, val in (override or {}).items():
        if isinstance(val, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], val)
        else:
            out[key] = val
    return out


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp: Any, path: str) -> Any:
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, path)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{path}: invalid value {show(value)}")
    if origin is typing.Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise ConfigError(
                f"{path}: {show(value)} is not allowed; allowed values: "
                + ", ".join(repr(a) for a in allowed)
            )
        return value
    if origin in (tuple, list):
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{path}: expected a list, got {type(value).__name__}")
        args = get_args(tp)
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{path}[{i}]") for i, v in enumerate(value))
        if origin is tuple:
            if len(value) != len(args):
                raise ConfigError(f"{path}: expected {len(args)} items, got {len(value)}")
            return tuple(_convert(v, a, f"{path}[{i}]")
                         for i, (v, a) in enumerate(zip(value, args, strict=True)))
        return [_convert(v, args[0], f"{path}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{path}: expected a mapping, got {type(value).__name__}")
        vt = get_args(tp)[1] if get_args(tp) else Any
        return {str(k): _convert(v, vt, f"{path}.{k}") for k, v in value.items()}
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"{path}: expected a mapping, got {type(value).__name__}")
        return from_dict(tp, value, path)
    if tp is float:
        return finite_float(value, path)
    if tp is int:
        return whole_int(value, path)
    if tp is bool:
        if not isinstance(value, bool | np.bool_):
            raise ConfigError(f"{path}: expected true or false, got {show(value)}")
        return bool(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {show(value)}")
        return value
    if tp is Any:
        return value
    raise ConfigError(f"{path}: unsupported field type {_type_name(tp)}")


#: the largest magnitude a number may have: the largest finite float (1.8e308). A Python
#: int beyond it (``10**400``, which YAML, JSON and Python read exactly) has no float, so
#: every number check refuses it rather than letting ``float()`` raise OverflowError later
FLOAT_MAX = sys.float_info.max
#: the range of an integer field: numpy's int64, what seeds, counts and steps are used as
INT_RANGE = (-(2 ** 63), 2 ** 63 - 1)


def _is_real(value: object) -> bool:
    return (not isinstance(value, bool | np.bool_)
            and isinstance(value, int | float | np.integer | np.floating))


def is_number(value: object) -> bool:
    """True for a Python or numpy real number (not a bool) that a float can hold: NaN and
    inf are numbers (the range checks refuse them), an int beyond :data:`FLOAT_MAX` is not."""
    return _is_real(value) and not (isinstance(value, int) and abs(value) > FLOAT_MAX)


def show(value: object, limit: int = 60) -> str:
    """``repr(value)`` for an error message, kept to one short line: an integer too long to
    print (Python refuses ints of more than 4300 digits) is named by its size, anything
    else is cut at ``limit`` characters."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > FLOAT_MAX:
        digits = int(value.bit_length() * math.log10(2)) + 1
        return f"{'-' if value < 0 else ''}an integer of about {digits} digits"
    try:
        text = repr(value)
    except ValueError:  # a container holding such an integer
        return f"a {type(value).__name__} holding an integer too long to print"
    text = text.replace("\n", " ")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def number_problem(value: object, expected: str = "a number") -> str | None:
    """Why ``value`` is not a finite number within float range (None if it is one);
    ``expected`` names what was expected in the message for a value that is no number."""
    if not _is_real(value):
        return f"expected {expected}, got {show(value)}"
    if not is_number(value):
        return f"{show(value)} is beyond the float range (magnitude at most {FLOAT_MAX:.4g})"
    if not math.isfinite(float(value)):  # type: ignore[arg-type]
        return f"must be a finite number, got {show(value)}"
    return None


def finite_float(value: object, name: str) -> float:
    """``value`` as a finite float (Python or numpy number), else a one-line error (a
    Python int beyond the float range included: :data:`FLOAT_MAX`)."""
    why = number_problem(value)
    if why is not None:
        raise ConfigError(f"{name}: {why}")
    return float(value)  # type: ignore[arg-type]


def whole_int(value: object, name: str) -> int:
    """``value`` as an int (a Python or numpy integer, not a bool or a float) within
    numpy's int64 (:data:`INT_RANGE`), else a one-line error."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{name}: expected an integer, got {show(value)}")
    if not INT_RANGE[0] <= int(value) <= INT_RANGE[1]:
        raise ConfigError(f"{name}: {show(value)} is out of range; allowed: integers from "
                          f"-2**63 to 2**63 - 1")
    return int(value)


def from_dict(cls: type[T], data: Mapping[str, Any], path: str = "") -> T:
    """Build the frozen dataclass ``cls`` from ``data``, validating every field.

    Unknown keys, missing required keys and wrong types raise :class:`ConfigError`.
    After construction the dataclass's own ``__post_init__`` checks ranges.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path or cls.__name__}: expected a mapping")
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    prefix = f"{path}." if path else ""
    if unknown:
        raise ConfigError(
            f"{prefix}{unknown[0]}: unknown key; allowed keys: " + ", ".join(sorted(fields))
        )
    kwargs: dict[str, Any] = {}
    for name, f in fields.items():
        if name in data:
            kwargs[name] = _convert(data[name], hints[name], prefix + name)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{prefix}{name}: required key is missing")
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        raise ConfigError(f"{prefix}{exc}" if prefix and not str(exc).startswith(prefix)
                          else str(exc)) from None


def optional_from_dict(cls: type[T], value: Any, path: str, example: str) -> T | None:
    """:func:`from_dict` of an optional setting: ``None`` stays ``None``; anything but a
    mapping is a one-line error that shows ``example``."""
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise ConfigError(f"{path}: expected a mapping such as {example}, got {value!r}")
    return from_dict(cls, value, path)


def check_sections(data: Mapping[str, Any], allowed: tuple[str, ...], path: str = "config"
                   ) -> dict[str, Any]:
    """``data`` as a dict whose keys are among ``allowed`` and whose values are mappings
    (or None); else a one-line :class:`ConfigError` naming the section."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: expected a mapping with sections "
                          + ", ".join(allowed) + f", got {type(data).__name__}")
    out = dict(data)
    for key, val in out.items():
        if key not in allowed:
            raise ConfigError(f"{path}.{key}: unknown key; allowed keys: " + ", ".join(allowed))
        if val is not None and not isinstance(val, Mapping):
            raise ConfigError(f"{path}.{key}: expected a mapping of fields, got "
                              f"{type(val).__name__}")
    return out


def to_dict(obj: Any) -> Any:
    """Plain-Python (YAML/JSON-ready) form of a config dataclass."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    return obj


def check_positive(obj: Any, *names: str) -> None:
    """Raise :class:`ConfigError` unless each named field is finite and > 0."""
    for n in names:
        v = getattr(obj, n)
        if not (is_number(v) and 0 < v < math.inf):
            raise ConfigError(f"{n}: must be a positive finite number, got {show(v)}")


def check_nonnegative(obj: Any, *names: str) -> None:
    """Raise :class:`ConfigError` unless each named field is finite and >= 0."""
    for n in names:
        v = getattr(obj, n)
        if not (is_number(v) and 0 <= v < math.inf):
            raise ConfigError(f"{n}: must be a non-negative finite number, got {show(v)}")


def check_finite(obj: Any, *names: str) -> None:
    """Raise :class:`ConfigError` unless each named field (a number or a sequence of
    numbers) is finite."""
    for n in names:
        v = getattr(obj, n)
        items = v if isinstance(v, tuple | list) else (v,)
        for x in items:
            if not (is_number(x) and math.isfinite(x)):
                raise ConfigError(f"{n}: must be finite numbers, got {show(v)}")


def check_range(obj: Any, name: str, lo: float, hi: float, *, lo_open: bool = False,
                hi_open: bool = False, unit: str = "") -> None:
    """Raise :class:`ConfigError` unless ``lo <= obj.name <= hi`` (``<`` where open)."""
    v = getattr(obj, name)
    ok = is_number(v) and math.isfinite(v) and (lo < v if lo_open else lo <= v) and (
        v < hi if hi_open else v <= hi)
    if not ok:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ConfigError(f"{name}: must be in {lb}{lo:g}, {hi:g}{rb}{unit}, got {show(v)}")


#: the seed roles of ``configs/seeds.yaml``, in the order of the work that reads them
SEED_ROLES: tuple[str, ...] = ("tune", "train", "validate", "test")


def seed_role(role: str, kind: str) -> list[int]:
    """The episode seeds of ``role``'s entry ``kind`` in ``configs/seeds.yaml``.

    Parameters
    ----------
    role : str
        One of :data:`SEED_ROLES`: ``tune`` (gain tuning), ``train`` (training and its
        evaluation), ``validate`` (policy selection, every ``tools/`` study, ``evaluate``'s
        default), ``test`` (sealed: ``capsule-gym benchmark`` only).
    kind : str
        An entry of the role (``guideway``, ``vehicles``, ...; see the file).

    Returns
    -------
    list of int
        ``first, first + 1, ..., first + count - 1``.
    """
    roles = load_yaml(config_dir() / "seeds.yaml").get("roles")
    if not isinstance(roles, Mapping) or role not in roles or role not in SEED_ROLES:
        raise ConfigError(f"seed role: {role!r} is not known; allowed values: "
                          + ", ".join(SEED_ROLES))
    entries = roles[role]
    if not isinstance(entries, Mapping) or kind not in entries:
        raise ConfigError(f"seed role {role}: {kind!r} is not known; allowed values: "
                          + ", ".join(entries or ()))
    first, count = entries[kind]
    return [int(first) + k for k in range(int(count))]
