"""The policy file format: what a policy folder holds, read and checked without running code.

A policy folder holds, in a format that loads without running any code:

* ``policy.safetensors``: the weights of the policy network (safetensors: raw tensors and
  a JSON header, no pickle);
* ``policy.json``: the network's architecture (a list of layers: ``linear`` with the names
  of its weight and bias tensors, or an activation), the action bounds and the output
  transform SB3's ``predict(deterministic=True)`` applies, and the VecNormalize
  observation statistics (mean, variance, epsilon, clip) as plain numbers;
* ``meta.json``: what the policy was trained on (:mod:`.policy_env`: algorithm, design, env
  arguments, resolved env settings and parameters, the command, the weights' digest), and
  ``config.yml``: hyperparameters.

This module reads and checks the files themselves (:func:`read_spec`, :func:`check_weights`,
:func:`check_weights_digest`, every metadata file capped at :data:`METADATA_MAX_BYTES`) and
finds the shipped policies. Stable-Baselines3's own files (``model.zip``,
``vecnormalize.pkl``) are pickles: loading one runs whatever code it carries
(:data:`PICKLE_WARNING`); :mod:`.sb3_export` writes and converts them, :mod:`.sb3_zip` reads a
bare SB3 ``.zip``'s metadata without unpickling.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..config import ConfigError, finite_float, resource_dir, show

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
#: the largest action bound a policy file may state: the env's actions are in [-1, 1], and
#: bounds far beyond float32's range make the rescaled action infinite
ACTION_BOUND_MAX = 1e6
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


def read_json(path: Path) -> dict[str, Any]:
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


def read_spec(run: str | Path) -> dict[str, Any]:
    """``policy.json`` of a policy folder, checked for its format, version and keys."""
    path = Path(run) / POLICY_FILE
    spec = read_json(path)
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


def is_layer_width(value: object) -> bool:
    """Whether ``value`` is a layer width a policy may state: a positive integer (not a
    bool) of at most :data:`MAX_UNITS`."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 < value <= MAX_UNITS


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
        if not is_layer_width(v):
            raise bad(key, f"expected a positive integer (at most {MAX_UNITS}), got {show(v)}")
        dims[key] = v
    low = _numbers(path, "action_low", spec["action_low"], dims["action_dim"])
    high = _numbers(path, "action_high", spec["action_high"], dims["action_dim"])
    if any(lo >= hi for lo, hi in zip(low, high, strict=True)):
        raise bad("action_low", "must be below action_high in every channel")
    for key, values in (("action_low", low), ("action_high", high)):
        big = [v for v in values if abs(v) > ACTION_BOUND_MAX]
        if big:  # (high - low) of 1e300 in float32 is inf: a non-finite action
            raise bad(key, f"{big[0]!r} exceeds {ACTION_BOUND_MAX:g} in magnitude; allowed: "
                      "bounds within +-1e6 (the env's actions are in [-1, 1])")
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
            if not is_layer_width(v):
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
