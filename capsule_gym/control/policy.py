"""Trained policies: where they are, what they were trained on, and running one.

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
runs whatever code it carries. They load only with ``allow_pickle=True`` (CLI
``--allow-pickle``), for folders from a trusted source; :func:`convert_sb3_policy` turns
such a folder into the safe format once. Everything that evaluates a policy (the benchmark,
checkpoint selection after training, sweeps) goes through :func:`policy_env_kwargs` and
:class:`PolicyController`.
"""

from __future__ import annotations

import json
import pickle
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError, merge, resource_dir, to_dict
from ..envs.observation import observation_size
from ..envs.settings import EnvSettings, make_settings
from ..io import write_atomic, write_bytes
from .algorithms import ALGOS
from .residual import base_from_meta

POLICY_FILE = "policy.json"
WEIGHTS_FILE = "policy.safetensors"
POLICY_FORMAT = "capsule-gym-policy"
POLICY_FORMAT_VERSION = 1
#: activations a policy network may use (torch.nn class names)
ACTIVATIONS: tuple[str, ...] = ("Tanh", "ReLU", "ELU", "SiLU", "GELU", "LeakyReLU")
#: why SB3 files need an explicit option (shared by the CLI help and the errors)
PICKLE_WARNING = ("SB3 model.zip and vecnormalize.pkl are pickles: loading one runs any code "
                  "it carries, so only load folders from a source you trust")


def algo_class(algo: str) -> Any:
    """The Stable-Baselines3 class of ``algo``."""
    if algo not in ALGOS:
        raise ConfigError(f"algo: {algo!r} is not known; allowed values: " + ", ".join(ALGOS))
    import stable_baselines3 as sb3

    from .td3 import RegularisedTD3  # SB3's TD3 plus an optional actor penalty

    return {"sac": sb3.SAC, "ppo": sb3.PPO, "td3": RegularisedTD3}[algo]


def shipped_policy_dir() -> Path:
    """Folder of the shipped policies, one subfolder per design (``policies/`` at the
    repository root, shipped as the package resource ``capsule_gym._policies``)."""
    return resource_dir("capsule_gym._policies")


def read_meta(run: str | Path) -> dict[str, Any]:
    """``meta.json`` of a policy folder, with one-line errors."""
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


def policy_env_kwargs(run: str | Path, **scenario: Any) -> dict[str, Any]:
    """Env arguments to run the policy in ``run`` on ``scenario`` (speed, duration, guideway,
    ripple, ...): the env arguments it was trained with, the scenario's on top, always its
    own observation mode, and the actuator and observation-scaling parameters it was trained
    with (from ``env_params`` of ``meta.json``, so that a later edit of ``configs/env.yaml``
    does not change what the policy sees and does; keys the current schema no longer has are
    left out). The reward, limits and sensors stay the scenario's (``configs/env.yaml``), so
    that every controller of a benchmark is scored alike."""
    from ..envs.settings import load_env_params

    meta = read_meta(run)
    kw = {**meta.get("env_kwargs", {}), **scenario, "observation": meta.get("observation", "full")}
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


# ------------------------------------------------------------------ the safe policy format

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


def load_sb3(run: str | Path, model_file: str = "model.zip",
             norm_file: str = "vecnormalize.pkl") -> tuple[Any, Any]:
    """Load an SB3 model and its VecNormalize pickle. RUNS CODE from the files: only for
    folders from a trusted source (see :data:`PICKLE_WARNING`)."""
    run = Path(run)
    meta = read_meta(run)
    cls = algo_class(meta.get("algo", ""))
    model_path = run / model_file
    try:
        model = cls.load(str(model_path), device="cpu")
    except (zipfile.BadZipFile, ValueError, KeyError, RuntimeError, EOFError, OSError,
            pickle.UnpicklingError) as exc:
        raise ConfigError(f"policy: {model_path} is corrupt or not an SB3 "
                          f"{meta.get('algo')} model ({type(exc).__name__})") from None
    norm = None
    vn = run / norm_file
    if vn.is_file():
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
    return dst


class _Network:
    """The policy network of ``policy.json``, built in torch from its recorded layers."""

    def __init__(self, run: Path, spec: Mapping[str, Any]) -> None:
        import torch
        import torch.nn as nn
        from safetensors import SafetensorError
        from safetensors.torch import load_file

        try:
            tensors = load_file(str(run / WEIGHTS_FILE), device="cpu")
        except (SafetensorError, OSError, ValueError) as exc:
            raise ConfigError(f"policy: {run / WEIGHTS_FILE} is corrupt "
                              f"({type(exc).__name__})") from None
        mods: list[Any] = []
        try:
            for layer in spec["layers"]:
                op = layer["op"]
                if op == "linear":
                    lin = nn.Linear(int(layer["in"]), int(layer["out"]), bias="bias" in layer)
                    state = {"weight": tensors[layer["weight"]]}
                    if "bias" in layer:
                        state["bias"] = tensors[layer["bias"]]
                    lin.load_state_dict(state, strict=True)
                    mods.append(lin)
                elif op in ACTIVATIONS:
                    mods.append(getattr(nn, op)())
                else:
                    raise ConfigError(f"policy: {run / POLICY_FILE}: unknown layer {op!r}; "
                                      "allowed: linear, " + ", ".join(ACTIVATIONS))
        except (KeyError, TypeError, RuntimeError) as exc:
            raise ConfigError(f"policy: {run / POLICY_FILE} does not match "
                              f"{WEIGHTS_FILE} ({type(exc).__name__}: {exc})".splitlines()[0]
                              ) from None
        self.net = nn.Sequential(*mods).eval()
        self.torch = torch

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            out = self.net(self.torch.as_tensor(obs).float())
        return np.asarray(out.cpu().numpy())


class PolicyController:
    """A trained policy as a controller (observation in, action out), observation
    normalisation applied; deterministic (SB3's ``predict(deterministic=True)``).

    Loads the safe format (``policy.json`` + ``policy.safetensors``). A folder holding only
    SB3 pickles (``model.zip``, ``vecnormalize.pkl``) loads only with ``allow_pickle=True``
    (see :data:`PICKLE_WARNING`). Raises :class:`~capsule_gym.config.ConfigError` for a
    missing or corrupt file and for an env (``settings``) whose design, observation or
    control mode, control rate, actuator or observation-scaling parameters (and, with
    ``check_reward``, reward parameters) differ from those the policy was trained with.
    A residual policy (``meta.json`` key ``residual``, :mod:`capsule_gym.control.residual`)
    adds its network's action, scaled, to the recorded LQR's, on the raw observation.
    """

    name = "policy"

    def __init__(self, run: str | Path, settings: EnvSettings | None = None, *,
                 allow_pickle: bool = False, check_reward: bool = False) -> None:
        run = Path(run)
        has_safe = (run / POLICY_FILE).is_file() and (run / WEIGHTS_FILE).is_file()
        has_sb3 = (run / "model.zip").is_file()
        if not (run / "meta.json").is_file() or not (has_safe or has_sb3):
            raise ConfigError(f"policy: {run} has no {POLICY_FILE}, {WEIGHTS_FILE} and "
                              "meta.json (train one with capsule-gym train)")
        self.meta = read_meta(run)
        if settings is not None:
            check_env_settings(run, self.meta, settings, check_reward)
        # a residual policy's base controller (the LQR it was trained on), rebuilt from the
        # weights it recorded
        self.base = (base_from_meta(self.meta, settings or settings_of(run))
                     if "residual" in self.meta else None)
        self.model: Any = None
        self.net: _Network | None = None
        if has_safe:
            spec = self._read_spec(run)
            self.net = _Network(run, spec)
            n_obs = int(spec["obs_dim"])
            self.low = np.asarray(spec["action_low"], dtype=spec.get("action_dtype", "float32"))
            self.high = np.asarray(spec["action_high"], dtype=self.low.dtype)
            self.output = str(spec["output"])
            nr = spec.get("normalization")
            self.norm = None if nr is None else (
                np.asarray(nr["mean"], dtype=np.float64), np.asarray(nr["var"], np.float64),
                float(nr["epsilon"]), float(nr["clip_obs"]))
        elif not allow_pickle:
            raise ConfigError(f"policy: {run} holds only SB3 pickles (model.zip); "
                              f"{PICKLE_WARNING}: pass allow_pickle=True (--allow-pickle) "
                              "or convert it with capsule_gym.control.policy.convert_sb3_policy")
        else:
            self.model, vn = load_sb3(run)
            n_obs = int(self.model.observation_space.shape[0])
            self.norm = None
            if vn is not None and getattr(vn, "norm_obs", True):
                self.norm = (vn.obs_rms.mean, vn.obs_rms.var, vn.epsilon, vn.clip_obs)
        if settings is not None:
            want = observation_size(settings.observation)
            if n_obs != want:
                raise ConfigError(f"policy: {run} expects {n_obs} observations, the "
                                  f"environment gives {want}")

    @staticmethod
    def _read_spec(run: Path) -> dict[str, Any]:
        path = run / POLICY_FILE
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

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        if self.base is not None:
            self.base.reset(n, mask)

    def act(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float32)
        single = o.ndim == 1
        if single:
            o = o[None, :]
        raw = o
        if self.norm is not None:
            mean, var, eps, clip = self.norm
            o = np.clip((o - mean) / np.sqrt(var + eps), -clip, clip).astype(np.float32)
        if self.net is not None:
            # the same operations as SB3's predict(deterministic=True)
            a = self.net(o).reshape((-1, self.low.shape[0]))
            if self.output == "unscale":
                a = self.low + 0.5 * (a + 1.0) * (self.high - self.low)
            else:
                a = np.clip(a, self.low, self.high)
        else:
            a, _ = self.model.predict(o, deterministic=True)
        a = np.asarray(a, dtype=np.float32)
        if self.base is not None:
            a = self.base.act(raw, a)
        return a[0] if single else a


def settings_of(run: str | Path, **scenario: Any) -> EnvSettings:
    """The env settings to run the policy in ``run`` on ``scenario``."""
    return make_settings(**policy_env_kwargs(run, **scenario))
