"""Stable-Baselines3 training of ride-comfort controllers: the training loop.

:func:`train` runs one training run in named steps (:func:`_plan` reads and checks
everything before any work; :func:`_make_envs`, :func:`_make_model`, :func:`_learn`,
:func:`_write_run`); :func:`~.selection.select_best` picks the policy to ship. Hyperparameter
files are read by :mod:`.hyperparams`, checkpoints written and found by :mod:`.checkpoints`,
the SB3 callbacks (checkpoints, evaluations, signals, progress lines) are
:mod:`.callbacks`, the policy exported by :mod:`.sb3_export`. A run writes into its folder:

* ``policy.json`` + ``policy.safetensors`` (the policy in the safe format of
  :mod:`capsule_gym.control.policy`), ``meta.json`` (algorithm, design, env arguments, the
  resolved env settings, the command with portable paths), ``config.yml``;
  ``model.zip`` / ``vecnormalize.pkl`` (SB3's own files, to continue training with SB3);
* ``checkpoints/`` (:mod:`.checkpoints`), from which an interrupted run resumes: the newest
  complete checkpoint is taken, corrupt ones are skipped and named;
* ``eval/evaluations.npz`` (EvalCallback on held-out irregularity seeds; kept across
  restarts), ``tb/`` (TensorBoard); ``best/`` (the selected policy, safe format only).

SIGINT and SIGTERM stop training at the next step, save a checkpoint and raise
:class:`TrainingInterrupted` (the CLI prints its one line and exits with 130 / 143); a
second signal stops it at once and says how many steps since the last checkpoint are lost.
One run holds its folder at a time (:func:`capsule_gym.io.lock_folder`).
"""

from __future__ import annotations

import json
import pickle
import re
import shlex
import signal
import sys
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import yaml

from .. import ENV_ID
from ..config import INT_RANGE, ConfigError, show
from ..envs.params import ACTION_SIZE
from ..envs.settings import EnvSettings
from ..io import lock_folder, remove_stale_temporaries, write_atomic, write_bytes
from .callbacks import training_callbacks
from .checkpoints import (
    find_resume_checkpoint,
    model_bytes,
    pickle_to,
    save_checkpoint,
)
from .hyperparams import (
    check_hyperparams,
    load_hyperparams_with_id,
    plain,
    split_hyperparams,
)
from .policy_env import policy_meta
from .policy_format import WEIGHTS_DIGEST, weights_digest
from .residual import ResidualBase
from .sb3_export import (
    algo_class,
    check_init_policy,
    check_init_policy_fits,
    export_policy,
    load_policy_weights,
)
from .selection import select_best, selection_note

#: seeds of the evaluation env during training: disjoint from training (seed + i) and from
#: every other role of configs/seeds.yaml (role ``train``, entry ``eval``)
EVAL_SEED0 = 50_000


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


# ------------------------------------------------------------------ interruption and callbacks

class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by SIGINT or SIGTERM after saving a checkpoint.

    ``exit_code`` is the conventional status 128 + signal number (130, 143); ``str()`` is
    the one line to print.
    """

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


#: steps between two progress lines of a run whose stdout is not a terminal
#: (:func:`train`'s ``log_every``)
LOG_EVERY = 10_000


# ------------------------------------------------------------------ training

@dataclass(frozen=True)
class _Plan:
    """A training run, read and checked before any work: the algorithm's class, the
    hyperparameters (``hp``, and split: ``parts``), the env and its settings, the residual
    base (or None), the total timesteps."""

    algo: str
    cls: Any
    hp: dict[str, Any]
    parts: dict[str, Any]
    env_kwargs: dict[str, Any]
    settings: EnvSettings
    base: ResidualBase | None
    total: int
    #: the hyperparameter file's env id (an older id trains on its defaults)
    env_id: str = ENV_ID

    @property
    def norm(self) -> dict[str, Any] | None:
        """VecNormalize's arguments, or None for no normalisation."""
        return self.parts["normalize"]


def _plan(algo: str, design: str, conf_file: str | Path | None, timesteps: int | None,
          overrides: Mapping[str, Any] | None, env_overrides: Mapping[str, Any] | None,
          init_policy: str | Path | None = None) -> _Plan:
    """Everything :func:`train` needs to know, checked: one-line errors before any work
    (the init policy's files before torch is imported, its fit to the run before an env is
    built)."""
    from ..envs.settings import make_settings
    from ..physics.params import check_design

    check_design(design)
    # exists, loads, same algorithm: before torch is imported
    init = check_init_policy(init_policy, algo) if init_policy is not None else None
    cls = algo_class(algo)
    env_id, hp = load_hyperparams_with_id(algo, conf_file)
    source = conf_file if conf_file else f"configs/agents/{algo}.yml"
    hp = check_hyperparams(algo, {**hp, **dict(overrides or {})}, source)
    parts = split_hyperparams(hp)
    env_kwargs = {**parts["env_kwargs"], **dict(env_overrides or {}), "design": design}
    if env_id != ENV_ID:
        # an older id's defaults under every config, the one given with --config too
        # (which replaces the file's config): the fields it sets win
        from ..envs.versions import version_config

        env_kwargs["config"] = version_config(env_id, env_kwargs.get("config"))
    settings = make_settings(**env_kwargs)
    # the residual's base controller, checked against the observation before any work
    base = ResidualBase(parts["residual"], settings) if parts["residual"] else None
    total = int(timesteps) if timesteps is not None else parts["n_timesteps"]
    if not 0 < total <= INT_RANGE[1]:  # SB3 takes its float: no OverflowError later
        raise ConfigError(f"timesteps: must be a positive integer up to 2**63 - 1, got "
                          f"{show(timesteps)}")
    if init_policy is not None and init is not None:  # its fit to the env, kind and network
        pk = parts["algo_kwargs"].get("policy_kwargs") or {}
        check_init_policy_fits(init_policy, *init, settings, parts["residual"],
                               parts["normalize"],
                               pk.get("net_arch") if isinstance(pk, Mapping) else None)
    return _Plan(algo, cls, hp, parts, env_kwargs, settings, base, total, env_id)


def _make_envs(plan: _Plan, seed: int, ckpt_dir: Path, latest: tuple[int, Path] | None
               ) -> tuple[Any, Any]:
    """The training and evaluation vector envs, with the residual base and VecNormalize (its
    statistics from the resumed checkpoint) wrapped around them."""
    from stable_baselines3.common.vec_env import VecNormalize

    base, norm = plan.base, plan.norm
    venv = _make_venv(plan.parts["n_envs"], seed, plan.env_kwargs)
    eval_env = _make_venv(1, EVAL_SEED0, plan.env_kwargs)
    if base is not None:  # under VecNormalize: the base reads raw observations
        from .residual_sb3 import ResidualVecEnv

        venv = ResidualVecEnv(venv, base)
        eval_env = ResidualVecEnv(eval_env, base.for_settings(plan.settings))
    if norm is not None:
        if latest is not None:
            vn_path = ckpt_dir / f"model_vecnormalize_{latest[0]}_steps.pkl"
            venv = VecNormalize.load(str(vn_path), venv)
            venv.training = True
        else:
            venv = VecNormalize(venv, gamma=plan.hp.get("gamma", 0.99), **norm)
        eval_env = VecNormalize(eval_env, training=False, norm_obs=norm.get("norm_obs", True),
                                norm_reward=False)
    return venv, eval_env


def _make_model(plan: _Plan, venv: Any, seed: int, run: Path, ckpt_dir: Path,
                latest: tuple[int, Path] | None) -> Any:
    """The SB3 model: loaded from the resumed checkpoint (with its replay buffer), or new
    (a residual policy's output layer zeroed, so that it starts as its base)."""
    from stable_baselines3.common.noise import NormalActionNoise

    kwargs = dict(plan.parts["algo_kwargs"])
    noise_type, noise_std = plan.parts["noise"]
    if noise_type == "normal":
        kwargs["action_noise"] = NormalActionNoise(np.zeros(ACTION_SIZE),
                                                   noise_std * np.ones(ACTION_SIZE))
    if latest is None:
        model = plan.cls(env=venv, seed=seed, device="cpu", tensorboard_log=str(run / "tb"),
                         verbose=0, **kwargs)
        if plan.base is not None:
            from .residual_sb3 import zero_output_layer

            zero_output_layer(model)  # a residual policy starts as its base, exactly
        return model
    try:
        model = plan.cls.load(str(latest[1]), env=venv, device="cpu",
                              tensorboard_log=str(run / "tb"))
    except (ValueError, KeyError, RuntimeError, EOFError, pickle.UnpicklingError) as exc:
        raise ConfigError(f"resume: {latest[1]} does not load as an SB3 {plan.algo} model "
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
    return model


def lost_steps_message(signum: int, steps: int, saved: int | None) -> str:
    """The line a second SIGINT / SIGTERM ends training with: it stops at once, without the
    checkpoint the first one asked for, so the steps since the last checkpoint (``saved``
    steps, None: none yet) are lost."""
    name = signal.Signals(signum).name
    if saved is None:
        lost = (f"no checkpoint was saved, so all {steps} steps of this run are lost; run the "
                "same command again to start over")
    else:
        lost = (f"the {steps - saved} steps since the last checkpoint "
                f"(checkpoints/model_{saved}_steps.zip) are lost; run the same command again "
                "to resume from it")
    return f"stopped at once by a second {name} at {steps} steps: {lost}"


def _learn(model: Any, remaining: int, callbacks: Any, stop: dict[str, Any],
           ckpt_dir: Path, vecnorm: Any, progress_bar: bool, fresh: bool, algo: str) -> None:
    """``model.learn`` for ``remaining`` steps; SIGINT (Ctrl-C) and SIGTERM (a scheduler
    stopping the job) end it at the next step with a checkpoint and
    :class:`TrainingInterrupted`; a second one ends it at once, with no checkpoint, and a
    :class:`TrainingInterrupted` saying how many steps are lost
    (:func:`lost_steps_message`; ``stop["saved"]``: the last checkpoint's steps). Only
    the main thread may set handlers (Ray Tune uses threads)."""

    def _on_signal(signum: int, frame: FrameType | None) -> None:
        if stop["signum"] is not None:  # a second signal: stop now, saving nothing
            raise TrainingInterrupted(lost_steps_message(signum, int(model.num_timesteps),
                                                         stop.get("saved")),
                                      128 + int(signum))
        stop["signum"] = signum

    main = threading.current_thread() is threading.main_thread()
    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)} \
        if main else {}
    try:
        if remaining > 0:
            model.learn(remaining, callback=callbacks, progress_bar=progress_bar,
                        reset_num_timesteps=fresh, tb_log_name=algo)
        if stop["signum"] is not None:
            path = save_checkpoint(model, ckpt_dir, vecnorm)
            name = signal.Signals(stop["signum"]).name
            raise TrainingInterrupted(
                f"interrupted by {name} at {model.num_timesteps} steps; saved "
                f"{path.parent.name}/{path.name}; run the same command again to resume",
                128 + int(stop["signum"]))
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _write_run(run: Path, model: Any, vecnorm: Any, meta: dict[str, Any]) -> None:
    """The finished run's files: SB3's own, the safe policy, ``meta.json``."""
    write_bytes(run / "model.zip", model_bytes(model))
    if vecnorm is not None:
        pickle_to(run / "vecnormalize.pkl", vecnorm)
    export_policy(model, vecnorm, run)
    meta["trained_timesteps"] = int(model.num_timesteps)
    meta[WEIGHTS_DIGEST] = weights_digest(run)
    write_atomic(run / "meta.json", json.dumps(meta, indent=2) + "\n")


def train(algo: str, design: str, out: str | Path, *, seed: int = 0,
          timesteps: int | None = None, conf_file: str | Path | None = None,
          n_eval_episodes: int = 4, eval_freq: int = 10_000, checkpoint_freq: int = 10_000,
          progress_bar: bool = True, resume: bool = True,
          command: Sequence[str] | None = None,
          overrides: Mapping[str, Any] | None = None,
          env_overrides: Mapping[str, Any] | None = None,
          extra_callbacks: Sequence[Any] = (), select: bool = True,
          init_policy: str | Path | None = None, restart: bool = False,
          log_every: int | None = None) -> Path:
    """Train ``algo`` for ``design`` on the hyperparameter file's env id (CapsuleEDS-v1, or an
    older id's defaults, recorded as ``env_id`` in ``meta.json``); resume from
    ``out/checkpoints``.

    Returns the run folder. ``timesteps`` overrides the file's ``n_timesteps``;
    ``overrides`` replaces hyperparameters of the file (rl_zoo3 keys), ``env_overrides``
    entries of its ``env_kwargs`` (sweeps and hyperparameter search use both). With
    ``select`` the policy to ship is chosen by :func:`select_best` into ``out/best``.
    Raises :class:`TrainingInterrupted` (after saving a checkpoint) on SIGINT / SIGTERM.
    ``init_policy``: a policy folder (a shipped one, a run's ``best/``) whose actor weights
    and observation statistics a new run starts from, to fine-tune it
    (:func:`~capsule_gym.control.sb3_export.load_policy_weights`; ignored on resume).

    The run holds ``out`` for itself (:func:`capsule_gym.io.lock_folder`): a second
    training into the same folder, while this one runs, raises
    :class:`~capsule_gym.io.FolderLocked` before any work. A folder with a finished run
    (``policy.safetensors`` or ``model.zip``) but no checkpoint to resume from is refused
    (:class:`ConfigError`: training would start from 0 and overwrite it) unless
    ``restart``; ``restart`` starts from 0 in any case, deleting the folder's checkpoints
    and evaluation history first (``resume=False`` starts from 0 and keeps them).

    Evaluations (``eval_freq`` steps apart) run at least once, at the end, when the run is
    shorter than ``eval_freq``; a line on stderr says so and how ``best/`` is chosen.
    ``log_every``: steps between progress lines on stdout (steps, steps per second, the last
    evaluation's carbody RMS), with a line per evaluation; None: :data:`LOG_EVERY` when
    stdout is not a terminal (output to a file or a pipe), else none (0).
    """
    plan = _plan(algo, design, conf_file, timesteps, overrides, env_overrides,
                 init_policy)
    import torch

    torch.set_num_threads(1)  # small MLPs: one thread is fastest and keeps runs reproducible
    run = Path(out)
    with lock_folder(run, "capsule-gym train"):  # one run per folder (FolderLocked)
        return _train_in(plan, run, seed=seed, conf_file=conf_file,
                         n_eval_episodes=n_eval_episodes, eval_freq=eval_freq,
                         checkpoint_freq=checkpoint_freq, progress_bar=progress_bar,
                         resume=resume, restart=restart, command=command,
                         extra_callbacks=extra_callbacks, select=select,
                         init_policy=init_policy, log_every=log_every)


#: the files of a checkpoint (:mod:`.checkpoints`)
_CHECKPOINT_FILE = re.compile(r"model_(?:replay_buffer_|vecnormalize_)?\d+_steps\.(?:zip|pkl)")
#: the files a finished run leaves in its folder (:func:`_write_run`)
_FINISHED_FILES = ("policy.safetensors", "model.zip")


def _train_in(plan: _Plan, run: Path, *, seed: int, conf_file: str | Path | None,
              n_eval_episodes: int, eval_freq: int, checkpoint_freq: int,
              progress_bar: bool, resume: bool, restart: bool,
              command: Sequence[str] | None, extra_callbacks: Sequence[Any], select: bool,
              init_policy: str | Path | None, log_every: int | None) -> Path:
    """:func:`train`'s work, in the run folder it holds."""
    from stable_baselines3.common.callbacks import CallbackList

    algo, design = plan.algo, plan.env_kwargs["design"]
    ckpt_dir = run / "checkpoints"
    for folder in (run, ckpt_dir, run / "eval"):
        remove_stale_temporaries(folder)  # left by a process killed mid-write
    if restart:  # the old run's checkpoints and evaluation history (they would rank ours)
        for p in ckpt_dir.iterdir() if ckpt_dir.is_dir() else ():
            if _CHECKPOINT_FILE.fullmatch(p.name) and p.is_file():
                p.unlink()
        (run / "eval" / "evaluations.npz").unlink(missing_ok=True)
    n_envs = plan.parts["n_envs"]
    latest = (find_resume_checkpoint(ckpt_dir, plan.norm is not None)
              if resume and not restart else None)
    finished = [f for f in _FINISHED_FILES if (run / f).is_file()]
    if latest is None and resume and not restart and finished:
        raise ConfigError(f"resume: {run} holds a finished run ({finished[0]}) but no "
                          "checkpoint to resume from; training would start from 0 and "
                          "overwrite it: add --restart to do that, or choose another --out")
    venv, eval_env = _make_envs(plan, seed, ckpt_dir, latest)
    vecnorm = venv if plan.norm is not None else None
    model = _make_model(plan, venv, seed, run, ckpt_dir, latest)
    if latest is None and init_policy is not None:  # fine-tuning: a policy's actor and statistics
        load_policy_weights(model, init_policy, vecnorm)
    meta = {
        "algo": algo, "design": design, "env_id": plan.env_id, "seed": seed,
        **policy_meta(plan.settings, plan.env_kwargs), "total_timesteps": plan.total,
        **({"residual": plan.base.record()} if plan.base is not None else {}),
        "obs_dim": int(venv.observation_space.shape[0]),
        "hyperparams_file": (portable_command([str(conf_file)], run) if conf_file
                             else f"configs/agents/{algo}.yml"),
        **({"init_policy": portable_command([str(init_policy)], run)} if init_policy else {}),
        "command": portable_command(command or sys.argv, run),
    }
    write_atomic(run / "config.yml", yaml.safe_dump({plan.env_id: plain(plan.hp)},
                                                    sort_keys=False))
    stop: dict[str, Any] = {"signum": None, "saved": None if latest is None else latest[0]}
    remaining = whole_rollouts(model, plan.total - model.num_timesteps, algo)
    if 0 < remaining < eval_freq:  # at least one evaluation (and checkpoint), at the end
        eval_freq = checkpoint_freq = remaining
    if remaining > 0:
        print(f"train: {selection_note(remaining, eval_freq, select)}", file=sys.stderr)
    if log_every is None:
        log_every = 0 if sys.stdout.isatty() else LOG_EVERY
    callbacks = CallbackList([
        *training_callbacks(ckpt_dir, max(1, checkpoint_freq // n_envs), vecnorm, eval_env,
                            run / "eval",
                            int(model.num_timesteps) if latest is not None else -1,
                            n_eval_episodes, max(1, eval_freq // n_envs), stop, log_every),
        *extra_callbacks,
    ])
    _learn(model, remaining, callbacks, stop, ckpt_dir, vecnorm, progress_bar, latest is None,
           algo)
    _write_run(run, model, vecnorm, meta)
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


