"""Stable-Baselines3 models to and from the safe policy format (:mod:`.policy_format`).

:func:`export_policy` writes an SB3 model's deterministic actor (and its VecNormalize
observation statistics) as ``policy.safetensors`` + ``policy.json``; :func:`load_sb3` loads
SB3's own pickled files, which RUNS CODE they carry (:data:`~.policy_format.PICKLE_WARNING`:
trusted files only); :func:`convert_sb3_policy` turns such a folder into the safe format once.
The start of a fine-tuning run: :func:`check_init_policy` checks the policy it starts from
before any work (without torch), :func:`check_init_policy_fits` its fit to the run's env,
:func:`load_policy_weights` loads it into the new model.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..envs.settings import EnvSettings
from ..io import write_atomic, write_bytes
from .algorithms import ALGOS
from .policy_env import read_meta
from .policy_format import (
    ACTIVATIONS,
    POLICY_FILE,
    POLICY_FORMAT,
    POLICY_FORMAT_VERSION,
    WEIGHTS_DIGEST,
    WEIGHTS_FILE,
    check_weights,
    check_weights_digest,
    read_spec,
    weights_digest,
)
from .sb3_zip import is_sb3_zip, sb3_zip_files


def algo_class(algo: str) -> Any:
    """The Stable-Baselines3 class of ``algo``."""
    if algo not in ALGOS:
        raise ConfigError(f"algo: {algo!r} is not known; allowed values: " + ", ".join(ALGOS))
    import stable_baselines3 as sb3

    from .td3 import RegularisedTD3  # SB3's TD3 plus an optional actor penalty

    return {"sac": sb3.SAC, "ppo": sb3.PPO, "td3": RegularisedTD3}[algo]


def _layers_of(model: Any) -> tuple[list[tuple[str, Any]], str]:
    """The deterministic actor of an SB3 model as (op, module) pairs, and its output
    transform ("clip" or "unscale"), exactly as ``predict(deterministic=True)`` runs it."""
    import torch.nn as nn
    from stable_baselines3.common.torch_layers import FlattenExtractor

    pol = model.policy
    if getattr(model, "use_sde", False):
        raise ConfigError("policy: gSDE policies cannot be exported (use_sde=True)")
    ops: list[tuple[str, Any]] = []

    def add(mod: Any) -> None:
        if isinstance(mod, nn.Sequential):
            for m in mod:
                add(m)
        elif isinstance(mod, nn.Linear):
            ops.append(("linear", mod))
        elif type(mod).__name__ in ACTIVATIONS:
            ops.append((type(mod).__name__, mod))
        elif isinstance(mod, nn.Flatten | nn.Identity):
            return
        else:
            raise ConfigError(f"policy: layer {type(mod).__name__} cannot be exported")

    if hasattr(pol, "mlp_extractor"):  # PPO / A2C ActorCriticPolicy
        feats = pol.pi_features_extractor if hasattr(pol, "pi_features_extractor") \
            else pol.features_extractor
        if not isinstance(feats, FlattenExtractor):
            raise ConfigError("policy: only flat (MLP) observations can be exported")
        add(pol.mlp_extractor.policy_net)
        add(pol.action_net)
    else:  # SAC / TD3 actor
        actor = pol.actor
        if not isinstance(actor.features_extractor, FlattenExtractor):
            raise ConfigError("policy: only flat (MLP) observations can be exported")
        if hasattr(actor, "latent_pi"):  # SAC: tanh of the Gaussian mean
            add(actor.latent_pi)
            add(actor.mu)
            ops.append(("Tanh", nn.Tanh()))
        else:  # TD3: mu ends in Tanh
            add(actor.mu)
    return ops, ("unscale" if pol.squash_output else "clip")


def _norm_record(norm: Any) -> dict[str, Any] | None:
    if norm is None or not getattr(norm, "norm_obs", True):
        return None
    rms = norm.obs_rms
    return {"mean": np.asarray(rms.mean, dtype=np.float64).tolist(),
            "var": np.asarray(rms.var, dtype=np.float64).tolist(),
            "epsilon": float(norm.epsilon), "clip_obs": float(norm.clip_obs)}


def export_policy(model: Any, norm: Any, out: str | Path) -> None:
    """Write ``policy.safetensors`` and ``policy.json`` for an SB3 model (and its
    VecNormalize, or None) into ``out``, atomically."""
    from safetensors.torch import save

    out = Path(out)
    ops, output = _layers_of(model)
    tensors: dict[str, Any] = {}
    layers: list[dict[str, Any]] = []
    for i, (op, mod) in enumerate(ops):
        if op == "linear":
            w, b = f"layer{i}.weight", f"layer{i}.bias"
            tensors[w] = mod.weight.detach().cpu().contiguous()
            entry: dict[str, Any] = {"op": "linear", "in": int(mod.in_features),
                                     "out": int(mod.out_features), "weight": w}
            if mod.bias is not None:
                tensors[b] = mod.bias.detach().cpu().contiguous()
                entry["bias"] = b
            layers.append(entry)
        else:
            layers.append({"op": op})
    space = model.action_space
    spec = {
        "format": POLICY_FORMAT, "version": POLICY_FORMAT_VERSION,
        "obs_dim": int(model.observation_space.shape[0]),
        "action_dim": int(space.shape[0]),
        "action_low": np.asarray(space.low, dtype=np.float64).tolist(),
        "action_high": np.asarray(space.high, dtype=np.float64).tolist(),
        "action_dtype": str(space.dtype),
        "layers": layers, "output": output,
        "normalization": _norm_record(norm),
        "exported_from": f"stable-baselines3 {type(model).__name__}",
    }
    write_bytes(out / WEIGHTS_FILE, save(tensors))
    write_atomic(out / POLICY_FILE, json.dumps(spec, indent=1) + "\n")


def check_init_policy(run: str | Path, algo: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """Check a policy to fine-tune from (``train(init_policy=...)``) before any work, without
    torch: it exists, is in the safe format and loads (:func:`read_meta`, :func:`read_spec`,
    :func:`check_weights`), was trained with ``algo``. Returns its ``meta.json`` and
    ``policy.json`` (as read), for :func:`check_init_policy_fits`. One-line
    :class:`ConfigError` naming ``init_policy``."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    p = Path(run)
    where = f"init_policy: {p}"
    if not p.exists():
        raise ConfigError(f"{where}: no such folder; allowed: a policy folder in the safe "
                          "format (policy.json, policy.safetensors, meta.json), e.g. policies/A")
    if is_sb3_zip(p) or not all((p / f).is_file() for f in (POLICY_FILE, WEIGHTS_FILE,
                                                             "meta.json")):
        raise ConfigError(f"{where} is not a policy folder in the safe format (needs "
                          f"{POLICY_FILE}, {WEIGHTS_FILE} and meta.json; convert SB3 files "
                          "with capsule_gym.control.sb3_export.convert_sb3_policy)")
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
    return meta, spec


def check_init_policy_fits(run: str | Path, meta: Mapping[str, Any], spec: Mapping[str, Any],
                           settings: EnvSettings, residual: Any = None,
                           normalize: Mapping[str, Any] | None = None,
                           net_arch: Any = None) -> None:
    """Check that the policy to fine-tune from (``run``, its ``meta`` and ``spec`` as
    :func:`check_init_policy` read them) fits the run: ``settings`` (the run's env) for its
    design, observation mode, observation size and action size, and of the same kind:
    residual (``residual``: the run's :class:`~.residual.ResidualSpec`, same base
    controller) or plain, with observation normalisation or without (``normalize``: the
    run's VecNormalize arguments), and, where the run's ``net_arch`` is given, with its
    hidden layers. One-line :class:`ConfigError` naming ``init_policy``."""
    from ..envs.sensors import observation_size

    where = f"init_policy: {Path(run)}"
    for key in ("design", "observation"):
        if meta.get(key) != getattr(settings, key):
            raise ConfigError(f"{where} was trained for {key}={meta.get(key)!r}; this run "
                              f"trains {key}={getattr(settings, key)!r}")
    n_obs = observation_size(settings.observation)
    n_act = settings.action_size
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


def load_policy_weights(model: Any, run: str | Path, norm: Any = None) -> None:
    """Start ``model`` (a new SB3 model of the same algorithm family and architecture) from
    the policy in ``run`` (safe format), to fine-tune it: the deterministic actor's linear
    layers get the recorded weights (and a TD3 actor's target too), and ``norm`` (the
    training VecNormalize, or None) the recorded observation statistics. Refuses, with one
    line, a policy whose layers, observation size or normalisation do not match."""
    import torch
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    run = Path(run)
    spec = read_spec(run)
    ops, output = _layers_of(model)
    mine = [mod for op, mod in ops if op == "linear"]
    theirs = [layer for layer in spec["layers"] if layer["op"] == "linear"]
    shapes = [(int(m.in_features), int(m.out_features)) for m in mine]
    recorded = [(int(la["in"]), int(la["out"])) for la in theirs]
    if shapes != recorded or output != spec["output"]:
        raise ConfigError(f"init_policy: {run} has layers {recorded} ({spec['output']}), the "
                          f"model {shapes} ({output}); use the policy's own config.yml")
    try:
        tensors = load_file(str(run / WEIGHTS_FILE), device="cpu")
    except (SafetensorError, OSError, ValueError) as exc:
        raise ConfigError(f"init_policy: {run / WEIGHTS_FILE} is corrupt "
                          f"({type(exc).__name__})") from None
    with torch.no_grad():
        for mod, layer in zip(mine, theirs, strict=True):
            mod.weight.copy_(tensors[layer["weight"]])
            if "bias" in layer and mod.bias is not None:
                mod.bias.copy_(tensors[layer["bias"]])
    pol = model.policy
    if hasattr(pol, "actor_target"):  # TD3: the target starts equal to the actor
        pol.actor_target.load_state_dict(pol.actor.state_dict())
    rec = spec.get("normalization")
    if (rec is None) != (norm is None or not getattr(norm, "norm_obs", True)):
        raise ConfigError(f"init_policy: {run} was trained "
                          f"{'without' if rec is None else 'with'} observation normalisation; "
                          "use the policy's own config.yml")
    if rec is not None:
        norm.obs_rms.mean = np.asarray(rec["mean"], dtype=np.float64)
        norm.obs_rms.var = np.asarray(rec["var"], dtype=np.float64)
        norm.obs_rms.count = 1e4  # a recorded estimate: new data moves it slowly


def load_sb3(run: str | Path, model_file: str = "model.zip",
             norm_file: str = "vecnormalize.pkl") -> tuple[Any, Any]:
    """Load an SB3 model and its VecNormalize pickle (None if there is none) from a policy
    folder, or from an SB3 ``.zip`` with the ``vecnormalize.pkl`` found beside it
    (:func:`~.sb3_zip.sb3_zip_files`). RUNS CODE from the files: only for files from
    a trusted source (see :data:`~.policy_format.PICKLE_WARNING`)."""
    run = Path(run)
    meta = read_meta(run)
    cls = algo_class(meta.get("algo", ""))
    vn: Path | None
    if is_sb3_zip(run):
        model_path, vn = run, sb3_zip_files(run)["vecnormalize"]
    else:
        model_path, vn = run / model_file, run / norm_file
    try:
        model = cls.load(str(model_path), device="cpu")
    except (zipfile.BadZipFile, ValueError, KeyError, RuntimeError, EOFError, OSError,
            pickle.UnpicklingError) as exc:
        raise ConfigError(f"policy: {model_path} is corrupt or not an SB3 "
                          f"{meta.get('algo')} model ({type(exc).__name__})") from None
    norm = None
    if vn is not None and vn.is_file():
        try:
            with vn.open("rb") as fh:
                norm = pickle.load(fh)  # noqa: S301 (trusted, explicit opt-in)
        except (pickle.UnpicklingError, EOFError, AttributeError, ValueError) as exc:
            raise ConfigError(f"policy: {vn} is corrupt ({type(exc).__name__})") from None
        if not hasattr(norm, "obs_rms"):
            raise ConfigError(f"policy: {vn} is not a VecNormalize ({type(norm).__name__})")
    return model, norm


def convert_sb3_policy(src: str | Path, dst: str | Path | None = None) -> Path:
    """Convert an SB3 policy folder (``model.zip``, ``vecnormalize.pkl``, ``meta.json``)
    into the safe format in ``dst`` (default: in place). A trusted migration: it unpickles
    the SB3 files once."""
    src = Path(src)
    dst = Path(dst) if dst is not None else src
    model, norm = load_sb3(src)
    export_policy(model, norm, dst)
    if dst != src:
        for f in ("meta.json", "config.yml"):
            if (src / f).is_file():
                write_bytes(dst / f, (src / f).read_bytes())
    if (dst / "meta.json").is_file():  # a recorded weights digest names the new weights
        meta = json.loads((dst / "meta.json").read_text())
        if WEIGHTS_DIGEST in meta:
            meta[WEIGHTS_DIGEST] = weights_digest(dst)
            write_atomic(dst / "meta.json", json.dumps(meta, indent=2) + "\n")
    return dst


