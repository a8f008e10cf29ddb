"""Training sweeps on Ray Tune and hyperparameter search with Optuna.

* :func:`run_sweep`: a grid of designs x training speeds x algorithms x seeds, one Ray Tune
  trial each (a :func:`capsule_gym.control.training.train` run plus an evaluation with the
  benchmark's metrics on its held-out seeds). Ray runs embedded on this machine by default
  and joins a cluster with ``address``. An interrupted sweep resumes through Tune's restore
  without redoing finished trials. Results are aggregated into the benchmark's CSV and
  Markdown format.
* :func:`run_hpo`: an Optuna study (TPE sampler, median pruner on the evaluation reward),
  stored in SQLite by default or any SQLAlchemy URL (PostgreSQL lets several machines
  share one study); the best parameters are written as an rl_zoo3 YAML file.

Both need the ``sweep`` extra (``pip install -e ".[sweep]"``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .. import ENV_ID
from ..config import ConfigError, config_dir, from_dict, load_yaml, redact_url
from ..control.evaluate import EpisodeMetrics
from ..envs.settings import env_default
from ..io import write_atomic
from .benchmark import write_csv
from .benchmark_report import report, summarize
from .benchmark_spec import HELD_OUT_SEED0, Row


def _need(module: str) -> Any:
    try:
        return __import__(module)
    except ImportError:
        raise ConfigError(f"{module} is not installed: the sweep commands need the sweep extra "
                          "(pip install -e '.[sweep]')") from None


@dataclass(frozen=True)
class SweepConfig:
    """A sweep grid (``configs/sweeps/*.yml``); every field is validated on load."""

    designs: tuple[str, ...]
    speeds_kmh: tuple[Any, ...]
    algos: tuple[str, ...]
    seeds: tuple[int, ...]
    timesteps: int
    overrides: dict[str, Any] = field(default_factory=dict)
    env_overrides: dict[str, Any] = field(default_factory=dict)
    eval_seeds: int = 5
    # evaluation at the env's default speed and episode length (configs/env.yaml)
    eval_speed_kmh: float = field(default_factory=lambda: float(env_default("speed_kmh")))
    eval_duration_s: float = field(default_factory=lambda: float(env_default("duration_s")))
    cpus_per_trial: float = 1.0

    def __post_init__(self) -> None:
        from ..control.algorithms import ALGOS
        from ..physics.params import check_design

        for d in self.designs:
            check_design(d)
        for a in self.algos:
            if a not in ALGOS:
                raise ConfigError(f"algos: {a!r} is not known; allowed values: "
                                  + ", ".join(ALGOS))
        if self.timesteps <= 0 or self.eval_seeds < 2 or self.cpus_per_trial <= 0:
            raise ConfigError("timesteps, cpus_per_trial: must be > 0; eval_seeds: must be >= 2")

    def grid(self) -> list[dict[str, Any]]:
        return [{"design": d, "speed_kmh": v, "algo": a, "seed": s}
                for d in self.designs for v in self.speeds_kmh for a in self.algos
                for s in self.seeds]


def load_sweep_config(path: str | Path, overrides: Mapping[str, Any] | None = None
                      ) -> SweepConfig:
    p = Path(path)
    if not p.is_file() and not p.is_absolute() and p.parts[:1] == ("configs",):
        # the shipped sweeps (configs/sweeps/*.yml), also when run outside the checkout
        p = config_dir().joinpath(*p.parts[1:])
    data = {**load_yaml(p), **dict(overrides or {})}
    return from_dict(SweepConfig, data, "sweep")


def _trial_name(p: Mapping[str, Any]) -> str:
    v = p["speed_kmh"]
    speed = f"{v[0]:g}-{v[1]:g}" if isinstance(v, list | tuple) else f"{v:g}"
    return f"{p['algo']}_{p['design']}_v{speed}_s{p['seed']}"


def _evaluate_run(run: Path, design: str, cfg: SweepConfig) -> list[EpisodeMetrics]:
    from ..control.evaluate import run_episodes
    from ..control.policy import PolicyController
    from ..control.policy_env import policy_env_kwargs
    from ..envs.settings import make_settings

    kw = policy_env_kwargs(run, speed_kmh=cfg.eval_speed_kmh,
                           duration_s=cfg.eval_duration_s, coil_ripple=True)
    pol = PolicyController(run, make_settings(**kw))
    seeds = [HELD_OUT_SEED0 + k for k in range(cfg.eval_seeds)]
    return run_episodes(pol.act, seeds, kw)


def _trainable(config: dict[str, Any]) -> None:
    """One Ray Tune trial: train, evaluate, report the benchmark metrics."""
    from ray import tune

    from ..control.training import train
    from ..physics import pool

    cfg = SweepConfig(**config["sweep"])
    # trials run side by side: each steps the core on its own share of the cores
    pool.set_threads(max(1, min(pool.threads(), int(cfg.cpus_per_trial))))
    p = config["trial"]
    out = Path(config["out"]) / "trials" / _trial_name(p)
    out.mkdir(parents=True, exist_ok=True)
    env_over = {**cfg.env_overrides, "speed_kmh": p["speed_kmh"]}
    run = train(p["algo"], p["design"], out / "run", seed=int(p["seed"]),
                timesteps=cfg.timesteps, overrides=cfg.overrides, env_overrides=env_over,
                progress_bar=False, eval_freq=max(cfg.timesteps // 2, 1),
                checkpoint_freq=max(cfg.timesteps // 4, 1), select=False)
    ms = _evaluate_run(run, p["design"], cfg)
    write_atomic(out / "eval.json", json.dumps([m.as_dict() for m in ms], indent=1))
    tune.report({
        "rms_acc_vertical": float(np.mean([m.rms_acc_vertical for m in ms])),
        "rms_acc_lateral": float(np.mean([m.rms_acc_lateral for m in ms])),
        "episode_reward": float(np.mean([m.episode_reward for m in ms])),
    })


def run_sweep(config_path: str | Path, out: str | Path, *, address: str | None = None,
              cpus_per_trial: float | None = None, name: str = "sweep",
              overrides: Mapping[str, Any] | None = None,
              progress: Callable[[str], None] = print) -> dict[str, Any]:
    """Run (or resume) the sweep; aggregate into ``out/sweep.csv`` and ``out/sweep.md``."""
    ray = _need("ray")
    from ray import tune

    cfg = load_sweep_config(config_path, overrides)
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    cpus = float(cpus_per_trial if cpus_per_trial is not None else cfg.cpus_per_trial)
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(include_dashboard=False, log_to_driver=False)
    trainable = tune.with_resources(_trainable, {"cpu": cpus})
    exp = out / "ray" / name
    grid = cfg.grid()
    space = {"trial": tune.grid_search(grid), "out": str(out), "sweep": asdict(cfg)}
    if tune.Tuner.can_restore(str(exp)):
        progress(f"sweep: resuming {exp} (finished trials are kept)")
        tuner = tune.Tuner.restore(str(exp), trainable=trainable, resume_errored=True,
                                   param_space=space)
    else:
        tuner = tune.Tuner(
            trainable, param_space=space,
            tune_config=tune.TuneConfig(trial_name_creator=lambda t: _trial_name(
                t.config["trial"]), trial_dirname_creator=lambda t: _trial_name(
                t.config["trial"])),
            run_config=tune.RunConfig(name=name, storage_path=str(out / "ray"),
                                      verbose=0))
    results = tuner.fit()
    errors = [results[i].error for i in range(len(results)) if results[i].error is not None]
    rows = []
    for p in grid:
        f = out / "trials" / _trial_name(p) / "eval.json"
        if not f.is_file():
            continue
        for d in json.loads(f.read_text()):
            m = EpisodeMetrics(**d)
            rows.append(Row(_trial_name(p), p["design"], cfg.eval_speed_kmh, m))
    write_csv(rows, out / "sweep.csv")
    md = report(summarize(rows), rows, [HELD_OUT_SEED0 + k for k in range(cfg.eval_seeds)],
                cfg.eval_duration_s, True, math.nan, seeds_role="validate")
    write_atomic(out / "sweep.md",
                 md.replace("# capsule-gym benchmark", "# capsule-gym sweep", 1))
    progress(f"sweep: {len(grid)} trials, {len(errors)} failed; wrote {out / 'sweep.md'}")
    return {"csv": out / "sweep.csv", "md": out / "sweep.md", "rows": rows, "errors": errors,
            "results": results}


# --------------------------------------------------------------------------- Optuna

def sample_params(trial: Any, algo: str) -> dict[str, Any]:
    """The search space per algorithm (rl_zoo3-style keys)."""
    if algo == "ppo":
        return {
            "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
            "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99]),
            "n_steps": trial.suggest_categorical("n_steps", [64, 128, 256, 512]),
            "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256, 512]),
            "ent_coef": trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
            "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        }
    return {
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99]),
        "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256]),
        "tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
    }


def run_hpo(algo: str, design: str, out: str | Path, *, n_trials: int = 20,
            timesteps: int = 100_000, storage: str | None = None,
            study_name: str | None = None, n_evals: int = 4,
            overrides: Mapping[str, Any] | None = None,
            env_overrides: Mapping[str, Any] | None = None,
            write_yaml: str | Path | None = None, seed: int = 0,
            progress: Callable[[str], None] = print) -> dict[str, Any]:
    """Optuna study: TPE, median pruner on the evaluation reward; best params to YAML."""
    optuna = _need("optuna")
    from stable_baselines3.common.callbacks import BaseCallback

    from ..control.hyperparams import load_hyperparams
    from ..control.training import train

    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    storage = storage or f"sqlite:///{out / 'optuna.db'}"
    study_name = study_name or f"{algo}_{design}"
    eval_every = max(1, timesteps // n_evals)

    class Report(BaseCallback):
        """Reports the EvalCallback's mean reward to Optuna and prunes."""

        def __init__(self, trial: Any, log: Path) -> None:
            super().__init__()
            self.trial, self.log, self.last = trial, log, 0

        def _on_step(self) -> bool:
            if self.num_timesteps - self.last < eval_every:
                return True
            self.last = self.num_timesteps
            f = self.log / "evaluations.npz"
            if f.is_file():
                value = float(np.load(f)["results"][-1].mean())
                self.trial.report(value, self.num_timesteps)
                if self.trial.should_prune():
                    raise optuna.TrialPruned()
            return True

    def objective(trial: Any) -> float:
        params = {**dict(overrides or {}), **sample_params(trial, algo)}
        run = out / "trials" / f"trial_{trial.number}"
        train(algo, design, run, seed=seed, timesteps=timesteps, overrides=params,
              env_overrides=env_overrides, progress_bar=False, eval_freq=eval_every,
              checkpoint_freq=timesteps, resume=False, select=False,
              extra_callbacks=[Report(trial, run / "eval")])
        res = np.load(run / "eval" / "evaluations.npz")["results"]
        return float(res[-1].mean())

    progress(f"hpo: study {study_name!r} in {redact_url(storage)}")
    study = optuna.create_study(
        study_name=study_name, storage=storage, load_if_exists=True, direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=seed),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=2, n_warmup_steps=eval_every))
    study.optimize(objective, n_trials=n_trials, catch=(ValueError,))
    best = study.best_trial
    hp = load_hyperparams(algo)
    hp.update(best.params)
    hp["env_kwargs"] = {**hp.get("env_kwargs", {}), "design": design}
    path = Path(write_yaml) if write_yaml else out / f"{algo}_best.yml"
    text = (f"# Best of Optuna study {study_name!r} ({len(study.trials)} trials, storage "
            f"{redact_url(storage)}); value = mean evaluation reward {best.value:.4g}\n"
            + yaml.safe_dump({ENV_ID: hp}, sort_keys=False))
    write_atomic(path, text)
    progress(f"hpo: best trial {best.number} reward {best.value:.4g}; wrote {path}")
    return {"study": study, "best_params": best.params, "yaml": path}
