"""Stable-Baselines3 training of ride-comfort controllers, and loading of trained policies.

Hyperparameters come from ``configs/agents/<algo>.yml`` in rl_zoo3's format (top-level key
the env id), so ``rl_zoo3 train --algo sac --env CapsuleEDS-v0 --gym-packages capsule_gym
--conf-file configs/agents/sac.yml`` reads the same file. It is read with a safe YAML
loader (:class:`HyperparamLoader`): no tag that builds Python objects is accepted. A run
writes into its folder:

* ``policy.json`` + ``policy.safetensors`` (the policy in the safe format of
  :mod:`capsule_gym.control.policy`), ``meta.json`` (algorithm, design, env arguments, the
  resolved env settings, the command with portable paths), ``config.yml``;
  ``model.zip`` / ``vecnormalize.pkl`` (SB3's own files, to continue training with SB3);
* ``checkpoints/`` (model, VecNormalize and replay buffer, each written atomically, the
  model last so that its presence marks a complete checkpoint), from which an interrupted
  run resumes: the newest complete checkpoint is taken, corrupt ones are skipped and named;
* ``eval/evaluations.npz`` (EvalCallback on held-out irregularity seeds; kept across
  restarts), ``tb/`` (TensorBoard); ``best/`` (the selected policy, safe format only).

SIGINT and SIGTERM stop training at the next step, save a checkpoint and raise
:class:`TrainingInterrupted` (the CLI prints its one line and exits with 130 / 143).
"""

from __future__ import annotations

import ast
import io
import json
import os
import pickle
import re
import shlex
import signal
import sys
import threading
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import yaml

from .. import ENV_ID
from ..config import ConfigError, config_dir
from ..io import _write_with, remove_stale_temporaries, write_atomic, write_bytes
from .policy import (
    PolicyController,
    algo_class,
    export_policy,
    load_sb3,
    policy_env_kwargs,
    policy_meta,
    read_meta,
)
from .residual import ResidualBase, parse_residual
from .sb3_export import load_policy_weights
from .shaping import parse_shaping

#: seeds of the checkpoint selection after training (disjoint from all others)
VALID_SEED0 = 60_000
#: seeds of the evaluation env during training: disjoint from training (seed + i) and from
#: the benchmark's held-out seeds (capsule_gym.studies.benchmark.HELD_OUT_SEED0)
EVAL_SEED0 = 50_000


# ------------------------------------------------------------------ hyperparameter files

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
    """The ``CapsuleEDS-v0`` entry of an rl_zoo3 hyperparameter file (safe YAML)."""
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
    if not isinstance(data, dict) or ENV_ID not in data:
        raise ConfigError(f"conf_file: {path} has no top-level key {ENV_ID!r}")
    if not isinstance(data[ENV_ID], dict):
        raise ConfigError(f"conf_file: {path}: {ENV_ID} must be a mapping")
    return dict(data[ENV_ID])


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


def zero_output_layer(model: Any) -> None:
    """Zero the weights and bias of the layer that outputs the actor's action mean (and of
    its target copy, TD3): the residual of a fresh model is then 0 on every observation
    (Silver et al. 2018 start residual policies the same way)."""
    import torch
    import torch.nn as nn

    pol = model.policy
    nets = [getattr(pol, n) for n in ("actor", "actor_target") if hasattr(pol, n)]
    if hasattr(pol, "action_net"):  # PPO / A2C
        nets = [pol.action_net]
    for net in nets:
        mod = net.mu if hasattr(net, "mu") else net
        layers = [m for m in (mod.modules() if isinstance(mod, nn.Module) else [])
                  if isinstance(m, nn.Linear)]
        if not layers:
            raise ConfigError(f"residual: no output layer found in {type(net).__name__}")
        with torch.no_grad():
            layers[-1].weight.zero_()
            layers[-1].bias.zero_()


def _make_venv(n_envs: int, seed: int, env_kwargs: Mapping[str, Any]) -> Any:
    from stable_baselines3.common.vec_env import VecMonitor

    from ..envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=n_envs, **env_kwargs)
    venv.seed(seed)
    return VecMonitor(venv)  # episode returns and lengths for SB3's logs and EvalCallback


# ------------------------------------------------------------------ portable command line

def _repo_root(start: Path) -> Path:
    for p in (start, *start.parents):
        if (p / "pyproject.toml").is_file() and (p / "capsule_gym").is_dir():
            return p
    return start


def portable_command(argv: Sequence[str], run: Path) -> str:
    """``argv`` as one shell line whose paths are relative: the run folder is ``<run>``
    (``<run>/x`` below it), a path inside the repository (or the working folder) is relative
    to it, any other absolute path keeps only its name (``<outside>/name``)."""
    cwd = Path.cwd()
    root = _repo_root(cwd)
    run = run.resolve()
    out = []
    prev = ""
    for tok in argv:
        is_path = prev in ("--out", "--conf-file", "--config", "--policy-dir") \
            or tok.startswith("/")
        if is_path and tok and not tok.startswith("-"):
            p = (cwd / tok).resolve()
            if p == run or run in p.parents:
                tok = "<run>" + ("" if p == run else "/" + p.relative_to(run).as_posix())
            elif p == root or root in p.parents:
                tok = p.relative_to(root).as_posix() or "."
            else:
                tok = f"<outside>/{p.name}"
        out.append(tok)
        prev = tok if tok.startswith("--") else ""
    return " ".join(shlex.quote(c) if not c.startswith("<") else c for c in out)


# ------------------------------------------------------------------ checkpoints

class _KeepOpen(io.BytesIO):
    """A buffer SB3's ``save`` may "close" (it closes what it opens) without losing it."""

    def close(self) -> None:
        return None


def _model_bytes(model: Any) -> bytes:
    buf = _KeepOpen()
    model.save(buf)
    return buf.getvalue()


def _pickle_to(path: Path, obj: Any) -> None:
    """``obj`` pickled into ``path`` atomically (what SB3's VecNormalize.save and
    save_replay_buffer write, through a temporary file and a rename)."""
    _write_with(path, lambda fh: pickle.dump(obj, fh, protocol=pickle.HIGHEST_PROTOCOL))


def save_checkpoint(model: Any, folder: Path, vecnorm: Any = None) -> Path:
    """Save ``model`` (and its VecNormalize, and its replay buffer if it has one) as the
    checkpoint ``model_<steps>_steps.zip`` of ``folder``; every file atomically, the model
    last, so that a checkpoint whose model file exists is complete."""
    steps = int(model.num_timesteps)
    folder.mkdir(parents=True, exist_ok=True)
    if getattr(model, "replay_buffer", None) is not None:
        _pickle_to(folder / f"model_replay_buffer_{steps}_steps.pkl", model.replay_buffer)
    if vecnorm is not None:
        _pickle_to(folder / f"model_vecnormalize_{steps}_steps.pkl", vecnorm)
    path = folder / f"model_{steps}_steps.zip"
    write_bytes(path, _model_bytes(model))
    return path


def _zip_ok(path: Path) -> str | None:
    """None for a readable SB3 zip; else what is wrong with it."""
    if path.stat().st_size == 0:
        return "empty"
    try:
        with zipfile.ZipFile(path) as zf:
            if zf.testzip() is not None:
                return "bad CRC"
            if "data" not in zf.namelist():
                return "truncated or not an SB3 model"
    except (zipfile.BadZipFile, OSError, EOFError):
        return "truncated or not a zip file"
    return None


def _pickle_ok(path: Path) -> str | None:
    try:
        with path.open("rb") as fh:
            pickle.load(fh)  # noqa: S301 (the run's own checkpoint)
    except (pickle.UnpicklingError, EOFError, AttributeError, ValueError, OSError):
        return "truncated or corrupt"
    return None


def find_resume_checkpoint(folder: Path, normalize: bool) -> tuple[int, Path] | None:
    """The newest complete checkpoint of ``folder`` (None if there is none).

    Checkpoints whose model zip (or VecNormalize pickle) is empty, truncated or corrupt are
    skipped and named in one line on stderr. A checkpoint whose VecNormalize statistics are
    missing altogether is refused (:class:`ConfigError`): resuming would restart them.
    """
    found = []
    for p in folder.glob("model_*_steps.zip"):
        m = re.fullmatch(r"model_(\d+)_steps\.zip", p.name)
        if m:
            found.append((int(m.group(1)), p))
    skipped = []
    chosen = None
    for steps, p in sorted(found, reverse=True):
        why = _zip_ok(p)
        vn = folder / f"model_vecnormalize_{steps}_steps.pkl"
        if why is None and normalize:
            if not vn.is_file():
                raise ConfigError(
                    f"resume: {p.name} has no normalisation statistics ({vn.name} is "
                    "missing); resuming would restart them: delete the checkpoint to resume "
                    "from an older one, or train into a new --out")
            why = _pickle_ok(vn)
            if why is not None:
                why = f"{vn.name} {why}"
        if why is None:
            chosen = (steps, p)
            break
        skipped.append(f"{p.name} ({why})")
    if skipped:
        print("train: skipped corrupt checkpoints: " + ", ".join(skipped), file=sys.stderr)
    return chosen


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by SIGINT or SIGTERM after saving a checkpoint.

    ``exit_code`` is the conventional status 128 + signal number (130, 143); ``str()`` is
    the one line to print.
    """

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def _callbacks(ckpt_dir: Path, save_every: int, vecnorm: Any, eval_env: Any,
               eval_dir: Path, keep_evals_until: int, n_eval_episodes: int,
               eval_every: int, stop: dict[str, Any]) -> list[Any]:
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    class AtomicCheckpoint(BaseCallback):
        """SB3's CheckpointCallback, with every file written atomically (model last)."""

        def _on_step(self) -> bool:
            if self.n_calls % save_every == 0:
                save_checkpoint(self.model, ckpt_dir, vecnorm)
            return True

    class MergingEval(EvalCallback):
        """EvalCallback whose history (``evaluations.npz``) survives restarts: entries up
        to the resumed checkpoint are kept, and the file is replaced atomically."""

        def __init__(self) -> None:
            super().__init__(eval_env, n_eval_episodes=n_eval_episodes, eval_freq=eval_every,
                             best_model_save_path=None, log_path=str(eval_dir),
                             deterministic=True, verbose=0)
            self.final = eval_dir / "evaluations.npz"
            self.log_path = str(eval_dir / ".evaluations.tmp")  # np.savez adds .npz
            if self.final.is_file():
                try:
                    with np.load(self.final) as old:
                        t, r, n = old["timesteps"], old["results"], old["ep_lengths"]
                except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
                    print(f"train: {self.final} was corrupt; evaluation history restarts",
                          file=sys.stderr)
                    return
                keep = t <= keep_evals_until
                if keep.any() and r.shape[1] != n_eval_episodes:
                    print(f"train: {self.final} has {r.shape[1]} episodes per evaluation, "
                          f"not {n_eval_episodes}; evaluation history restarts",
                          file=sys.stderr)
                    return
                self.evaluations_timesteps = [int(x) for x in t[keep]]
                self.evaluations_results = [list(map(float, x)) for x in r[keep]]
                self.evaluations_length = [list(map(int, x)) for x in n[keep]]

        def _on_step(self) -> bool:
            ok = super()._on_step()
            tmp = Path(f"{self.log_path}.npz")
            if tmp.is_file():
                os.replace(tmp, self.final)
            return ok

    class StopOnSignal(BaseCallback):
        """Ends ``learn`` at the next step once SIGINT or SIGTERM arrived."""

        def _on_step(self) -> bool:
            return stop["signum"] is None

    return [AtomicCheckpoint(), MergingEval(), StopOnSignal()]


# ------------------------------------------------------------------ training

def train(algo: str, design: str, out: str | Path, *, seed: int = 0,
          timesteps: int | None = None, conf_file: str | Path | None = None,
          n_eval_episodes: int = 4, eval_freq: int = 10_000, checkpoint_freq: int = 10_000,
          progress_bar: bool = True, resume: bool = True,
          command: Sequence[str] | None = None,
          overrides: Mapping[str, Any] | None = None,
          env_overrides: Mapping[str, Any] | None = None,
          extra_callbacks: Sequence[Any] = (), select: bool = True,
          init_policy: str | Path | None = None) -> Path:
    """Train ``algo`` on CapsuleEDS-v0 for ``design``; resume from ``out/checkpoints``.

    Returns the run folder. ``timesteps`` overrides the file's ``n_timesteps``;
    ``overrides`` replaces hyperparameters of the file (rl_zoo3 keys), ``env_overrides``
    entries of its ``env_kwargs`` (sweeps and hyperparameter search use both). With
    ``select`` the policy to ship is chosen by :func:`select_best` into ``out/best``.
    Raises :class:`TrainingInterrupted` (after saving a checkpoint) on SIGINT / SIGTERM.
    ``init_policy``: a policy folder (a shipped one, a run's ``best/``) whose actor weights
    and observation statistics a new run starts from, to fine-tune it
    (:func:`~capsule_gym.control.sb3_export.load_policy_weights`; ignored on resume).
    """
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.vec_env import VecNormalize

    from ..envs.settings import make_settings
    from ..physics.params import check_design

    torch.set_num_threads(1)  # small MLPs: one thread is fastest and keeps runs reproducible
    cls = algo_class(algo)
    check_design(design)
    hp = {**load_hyperparams(algo, conf_file), **dict(overrides or {})}
    parts = split_hyperparams(hp)
    env_kwargs = {**parts["env_kwargs"], **dict(env_overrides or {}), "design": design}
    settings = make_settings(**env_kwargs)
    # the residual's base controller, checked against the observation before any work
    base = ResidualBase(parts["residual"], settings) if parts["residual"] else None
    shaping = parts["rms_shaping"]
    if shaping is not None and settings.env.reward.formulation != "offset":
        # its proof that ending early never pays needs per-step rewards >= 0
        raise ConfigError("rms_shaping: needs the reward formulation 'offset', got "
                          f"{settings.env.reward.formulation!r}")
    total = int(timesteps) if timesteps is not None else parts["n_timesteps"]
    if total <= 0:
        raise ConfigError(f"timesteps: must be a positive integer, got {timesteps!r}")
    run = Path(out)
    ckpt_dir = run / "checkpoints"
    run.mkdir(parents=True, exist_ok=True)
    for folder in (run, ckpt_dir, run / "eval"):
        remove_stale_temporaries(folder)  # left by a process killed mid-write
    n_envs = parts["n_envs"]
    norm = parts["normalize"]
    latest = find_resume_checkpoint(ckpt_dir, norm is not None) if resume else None
    venv = _make_venv(n_envs, seed, env_kwargs)
    eval_env = _make_venv(1, EVAL_SEED0, env_kwargs)
    if base is not None:  # under VecNormalize: the base reads raw observations
        from .residual_sb3 import ResidualVecEnv

        venv = ResidualVecEnv(venv, base)
        eval_env = ResidualVecEnv(eval_env, base.for_settings(settings))
    if shaping is not None:  # the training reward (and EvalCallback's ranking)
        from .shaping_sb3 import RMSShapingVecEnv

        venv = RMSShapingVecEnv(venv, shaping)
        # the same wrappers on both: SB3 syncs VecNormalize down matching wrapper chains
        eval_env = RMSShapingVecEnv(eval_env, shaping)
    if norm is not None:
        if latest is not None:
            vn_path = ckpt_dir / f"model_vecnormalize_{latest[0]}_steps.pkl"
            venv = VecNormalize.load(str(vn_path), venv)
            venv.training = True
        else:
            venv = VecNormalize(venv, gamma=hp.get("gamma", 0.99), **norm)
        eval_env = VecNormalize(eval_env, training=False, norm_obs=norm.get("norm_obs", True),
                                norm_reward=False)
    kwargs = dict(parts["algo_kwargs"])
    noise_type, noise_std = parts["noise"]
    if noise_type == "normal":
        kwargs["action_noise"] = NormalActionNoise(np.zeros(6), noise_std * np.ones(6))
    if latest is not None:
        try:
            model = cls.load(str(latest[1]), env=venv, device="cpu",
                             tensorboard_log=str(run / "tb"))
        except (ValueError, KeyError, RuntimeError, EOFError, pickle.UnpicklingError) as exc:
            raise ConfigError(f"resume: {latest[1]} does not load as an SB3 {algo} model "
                              f"({type(exc).__name__}); delete it to resume from an older "
                              "checkpoint") from None
        rb = ckpt_dir / f"model_replay_buffer_{latest[0]}_steps.pkl"
        if rb.is_file() and hasattr(model, "load_replay_buffer"):
            try:
                model.load_replay_buffer(str(rb))
            except (pickle.UnpicklingError, EOFError, AttributeError, ValueError):
                raise ConfigError(f"resume: {rb} is corrupt; delete it to resume with an "
                                  "empty replay buffer") from None
        buf = getattr(model, "replay_buffer", None)
        extra = (f", replay buffer of {buf.size() * buf.n_envs} transitions"
                 if buf is not None else "")
        print(f"train: resuming from {latest[1].name} ({model.num_timesteps} steps{extra})",
              file=sys.stderr)
    else:
        model = cls(env=venv, seed=seed, device="cpu", tensorboard_log=str(run / "tb"),
                    verbose=0, **kwargs)
        if base is not None:
            zero_output_layer(model)  # a residual policy starts as its base, exactly
        if init_policy is not None:  # fine-tuning: the actor and statistics of a policy
            load_policy_weights(model, init_policy, venv if norm is not None else None)
    remaining = whole_rollouts(model, total - model.num_timesteps, algo)
    meta = {
        "algo": algo, "design": design, "env_id": ENV_ID, "seed": seed,
        **policy_meta(settings, env_kwargs), "total_timesteps": total,
        **({"residual": base.record()} if base is not None else {}),
        "obs_dim": int(venv.observation_space.shape[0]),
        "hyperparams_file": (portable_command([str(conf_file)], run) if conf_file
                             else f"configs/agents/{algo}.yml"),
        **({"init_policy": portable_command([str(init_policy)], run)} if init_policy else {}),
        "command": portable_command(command or sys.argv, run),
    }
    write_atomic(run / "config.yml", yaml.safe_dump({ENV_ID: _plain(hp)}, sort_keys=False))
    stop: dict[str, Any] = {"signum": None}
    callbacks = CallbackList([
        *_callbacks(ckpt_dir, max(1, checkpoint_freq // n_envs),
                    venv if norm is not None else None, eval_env, run / "eval",
                    int(model.num_timesteps) if latest is not None else -1,
                    n_eval_episodes, max(1, eval_freq // n_envs), stop),
        *extra_callbacks,
    ])

    def _on_signal(signum: int, frame: FrameType | None) -> None:
        if stop["signum"] is not None:  # a second signal: stop now
            raise KeyboardInterrupt
        stop["signum"] = signum

    # SIGINT (Ctrl-C) and SIGTERM (a scheduler stopping the job) end training at the next
    # step and checkpoint; only the main thread may set handlers (Ray Tune uses threads)
    main = threading.current_thread() is threading.main_thread()
    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)} \
        if main else {}
    try:
        if remaining > 0:
            model.learn(remaining, callback=callbacks, progress_bar=progress_bar,
                        reset_num_timesteps=latest is None, tb_log_name=algo)
        if stop["signum"] is not None:
            path = save_checkpoint(model, ckpt_dir, venv if norm is not None else None)
            name = signal.Signals(stop["signum"]).name
            raise TrainingInterrupted(
                f"interrupted by {name} at {model.num_timesteps} steps; saved "
                f"{path.parent.name}/{path.name}; run the same command again to resume",
                128 + int(stop["signum"]))
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    write_bytes(run / "model.zip", _model_bytes(model))
    if norm is not None:
        _pickle_to(run / "vecnormalize.pkl", venv)
    export_policy(model, venv if norm is not None else None, run)
    meta["trained_timesteps"] = int(model.num_timesteps)
    write_atomic(run / "meta.json", json.dumps(meta, indent=2) + "\n")
    if select:
        select_best(run)
    return run


def whole_rollouts(model: Any, steps: int, algo: str = "") -> int:
    """``steps`` rounded up to what ``model.learn`` really runs: whole rollouts of
    ``n_steps x n_envs`` for an on-policy algorithm (PPO), whole collection rounds of
    ``train_freq x n_envs`` steps for an off-policy one (SAC, TD3). Says so on stderr when it
    rounds, so that the progress bar's total is the work done (0 stays 0)."""
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.type_aliases import TrainFrequencyUnit

    if steps <= 0:
        return steps
    n_envs = int(model.n_envs)
    if isinstance(model, OnPolicyAlgorithm):
        chunk, what = int(model.n_steps) * n_envs, f"rollouts of n_steps {model.n_steps:,}"
    else:
        tf = model.train_freq
        k = int(tf.frequency) if tf.unit == TrainFrequencyUnit.STEP else 1
        chunk, what = k * n_envs, f"rounds of train_freq {k:,}"
    rounded = -(-steps // chunk) * chunk
    if rounded != steps:
        print(f"train: {algo or type(model).__name__} collects {what} x {n_envs} envs = "
              f"{chunk:,} steps: {steps:,} steps asked, {rounded:,} run", file=sys.stderr)
    return rounded


def select_best(run: str | Path, top: int = 5, episodes: int = 8,
                duration_s: float | None = None) -> Path:
    """Pick the policy to ship from a finished run and write it to ``run/best``.

    Candidates: the final model and the ``top`` checkpoints with the highest EvalCallback
    reward. Each is scored by its mean episode reward on ``episodes`` validation seeds
    (``VALID_SEED0`` + k, used nowhere else) in the training env, but with episodes of
    ``duration_s`` (the benchmark's length, longer than training episodes, so that slow
    drift of the secondary strokes counts); the best one wins. On-policy training is not
    monotonic (PPO's reward can fall late in a run), so the last model is not always the
    best one. ``run/best`` gets the safe format only (``policy.json``,
    ``policy.safetensors``, ``meta.json``, ``config.yml``). The candidates are the run's
    own SB3 files, loaded with SB3 (trusted: this run wrote them).
    """
    from ..envs.settings import env_default, make_settings
    from .evaluate import run_episodes

    run = Path(run)
    meta = read_meta(run)
    cands: list[tuple[str, str, str]] = [("final", "model.zip", "vecnormalize.pkl")]
    ev = run / "eval" / "evaluations.npz"
    if ev.is_file():
        with np.load(ev) as data:
            order = np.argsort(data["results"].mean(axis=1))[::-1]
            steps = [int(t) for t in data["timesteps"][order]]
        for t in steps:
            m = f"checkpoints/model_{t}_steps.zip"
            if (run / m).is_file() and len(cands) <= top and _zip_ok(run / m) is None:
                cands.append((f"checkpoint {t}", m,
                              f"checkpoints/model_vecnormalize_{t}_steps.pkl"))
    seeds = [VALID_SEED0 + k for k in range(episodes)]
    if duration_s is None:  # the benchmark's (the env's default) episode length
        duration_s = float(env_default("duration_s"))
    kw = policy_env_kwargs(run, duration_s=duration_s)
    settings = make_settings(**kw)
    scores = []
    tmp = run / ".candidate"
    tmp.mkdir(exist_ok=True)
    (tmp / "meta.json").write_text(json.dumps(meta))
    for name, model_file, vn_file in cands:
        model, vn = load_sb3(run, model_file, vn_file)
        export_policy(model, vn, tmp)
        pol = PolicyController(tmp, settings)
        ms = run_episodes(pol.act, seeds, kw)
        scores.append((float(np.mean([m.episode_reward for m in ms])), name, model, vn))
    score, name, model, vn = max(scores, key=lambda x: x[0])
    best_dir = run / "best"
    best_dir.mkdir(exist_ok=True)
    for stale in ("model.zip", "vecnormalize.pkl"):  # from an older capsule-gym
        (best_dir / stale).unlink(missing_ok=True)
    export_policy(model, vn, best_dir)
    if (run / "config.yml").is_file():
        write_bytes(best_dir / "config.yml", (run / "config.yml").read_bytes())
    meta["selected"] = {
        "model": name, "validation_mean_episode_reward": score,
        "validation_seeds": seeds,
        "candidates": {n: sc for sc, n, _, _ in scores},
        "procedure": "capsule_gym.control.training.select_best (run by capsule-gym train)",
    }
    write_atomic(best_dir / "meta.json", json.dumps(meta, indent=2) + "\n")
    for f in tmp.iterdir():
        f.unlink()
    tmp.rmdir()
    return best_dir


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    return obj
