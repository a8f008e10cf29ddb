"""``capsule-gym`` command line.

Physics: ``forces`` (Tables 2 and 3 beside the model), ``equilibrium``, ``modes``,
``simulate`` (one passive run). Studies: ``reproduce`` (the paper's figures and claims
C1-C8), ``benchmark`` (passive against active suspension), ``evaluate`` (one policy with the
benchmark's metrics). Control: ``train`` (SB3), ``sweep`` (Ray Tune grid), ``hpo`` (Optuna
search).

Conventions: an option in the singular takes one value (``--design A``, ``--speed-kmh 600``,
``--seed 0``), in the plural a comma-separated list (``--designs A,B``, ``--speeds-kmh
300,600``); units are in the names; ``--config`` (overrides of the shipped configs) is taken
by every command that builds a model or an env (``equilibrium``, ``modes``, ``simulate``,
``reproduce``, ``benchmark``, ``evaluate``, ``train``). A closed pipe ends quietly (status
141), Ctrl-C with one line (status 130).

Every user error (bad design, speed, preset, config) ends as one line on stderr naming the
argument and the allowed values, with exit status 2; never a traceback.
"""

# One module, above ~500 lines, for one idea, the command line: one argument parser
# (which tools/regenerate/gen_docs.py turns into docs/cli.md) and a thin handler per command
# that imports its layer only when it runs, so that ``--help`` imports no physics.

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from .config import ConfigError
from .control.algorithms import ALGOS, RECIPES, TRAINABLE  # the names (no heavy import)


def _print_json(obj: Any) -> None:
    """``obj`` as indented JSON; a NaN (a metric not computed) as null, as in the files."""
    from .io import jsonable

    print(json.dumps(jsonable(obj), indent=2))


def check_out(path: str | Path, name: str = "--out") -> Path:
    """Make sure ``path`` can be the output folder, before any work: not an existing file,
    and writable (the folder is created and probed with a temporary file, named the way
    :mod:`capsule_gym.io` names its temporaries, so a killed probe is removed by a rerun).
    Temporaries that killed processes left are removed (only those:
    :func:`capsule_gym.io.is_stale_temporary`). One-line error otherwise."""
    import os
    import tempfile

    from .io import TMP_SUFFIX, remove_stale_temporaries, temp_prefix

    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{name}: {str(out)!r} is an existing file; allowed: a folder "
                          "(existing or new)")
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise ConfigError(f"{name}: {str(parent)!r} is a file, so {str(out)!r} cannot be "
                              "a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=temp_prefix("write-probe"), suffix=TMP_SUFFIX,
                                     dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(f"{name}: cannot write to {str(out)!r} ({exc.strerror or exc}); "
                          "allowed: a writable folder") from None
    remove_stale_temporaries(out)
    return out


def check_storage(url: str) -> str:
    """Validate an Optuna ``--storage`` SQLAlchemy URL's form and dialect up front; the
    message never shows its password."""
    try:
        from sqlalchemy.engine import make_url
        from sqlalchemy.exc import ArgumentError, NoSuchModuleError
    except ImportError:  # pragma: no cover - sqlalchemy comes with optuna
        return url
    try:
        u = make_url(url)
    except ArgumentError:
        raise ConfigError("storage: not a SQLAlchemy URL; allowed: dialect[+driver]://..., "
                          "e.g. sqlite:///runs/hpo/optuna.db") from None
    try:
        dialect = u.get_dialect()
    except NoSuchModuleError:
        raise ConfigError(f"storage: unknown database dialect {u.drivername!r}; allowed: "
                          "sqlite, postgresql, mysql, ... (SQLAlchemy dialects)") from None
    try:
        dialect.import_dbapi()
    except ImportError as exc:
        raise ConfigError(f"storage: the {u.drivername!r} driver is not installed "
                          f"({exc.name or exc}); install it or use sqlite:///...") from None
    return url


def _speed(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in km/h, got {text!r}") from None


def cmd_forces(args: argparse.Namespace) -> int:
    from .studies.reference import compare_forces

    rows = compare_forces()
    if args.json:
        _print_json([r.as_dict() for r in rows])
        return 0
    print("Traveling body at 500 km/h: paper (Tables 2, 3, Eq. 3) vs model")
    print(f"{'design':6} {'quantity':32} {'paper':>10} {'model':>10} {'rel_error':>10}")
    for r in rows:
        print(f"{r.design:6} {r.quantity:32} {r.paper:10.4f} {r.model:10.4f} "
              f"{100 * r.rel_error:+9.2f}%  {r.note}")
    return 0


def _model_overrides(path: str | None) -> dict[str, Any] | None:
    """The ``--config`` file of a command that builds the passive model (``equilibrium``,
    ``modes``, ``simulate``): its sections design, vehicle and simulation; an ``env``
    section (the same file as for ``train`` or ``benchmark``) is checked and left out, as it
    does not change the passive model (one-line errors)."""
    if path is None:
        return None
    from .config import check_sections, load_yaml
    from .envs.params import load_env_params

    data = check_sections(load_yaml(path), ("design", "vehicle", "simulation", "env"))
    env = data.pop("env", None)
    if env:
        load_env_params(env)  # its fields checked like an env's
    return data


def cmd_equilibrium(args: argparse.Namespace) -> int:
    from .physics.model import equilibrium
    from .physics.params import load_model_config

    cfg = load_model_config(args.design, _model_overrides(args.config))
    eq = equilibrium(cfg, args.speed_kmh)
    out = {
        "design": args.design, "speed_kmh": eq.speed_kmh, "force_law": cfg.simulation.force_law,
        "running_height_front_bogie_mm": 1e3 * eq.z_abs_m,
        "running_height_rear_bogie_mm": 1e3 * eq.z_abs_m,
        "magnet_force_kN": eq.magnet_force_N / 1e3,
        "bogie_load_kN": cfg.vehicle.bogie_load_N / 1e3,
        "k_lev_tangent_per_magnet_kN_m": eq.k_lev_tangent_N_m / 1e3,
        "k_lev_secant_per_magnet_kN_m": eq.k_lev_secant_N_m / 1e3,
        "k_guid_per_magnet_kN_m": eq.k_guid_N_m / 1e3,
        "k_lev_tangent_per_bogie_kN_m": 8 * eq.k_lev_tangent_N_m / 1e3,
        "k_guid_per_bogie_kN_m": 8 * eq.k_guid_N_m / 1e3,
        "liftoff_speed_kmh": eq.liftoff_speed_kmh,
        "balance_residual": eq.balance_residual,
    }
    if args.json:
        _print_json(out)
    else:
        for k, v in out.items():
            print(f"{k:34} {v:.6g}" if isinstance(v, float) else f"{k:34} {v}")
    return 0


def cmd_modes(args: argparse.Namespace) -> int:
    from .physics.linear import modes
    from .physics.params import load_model_config

    cfg = load_model_config(args.design, _model_overrides(args.config))
    ms = modes(cfg, args.speed_kmh)
    if args.json:
        _print_json([m.as_dict() for m in ms])
        return 0
    print(f"Modes of design {args.design} at {args.speed_kmh:g} km/h (ripple averaged)")
    print(f"{'frequency_hz':>12} {'damping_ratio':>14}  dominant_dof")
    for m in ms:
        print(f"{m.frequency_hz:12.3f} {m.damping_ratio:14.4f}  {m.dominant_dof}")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from .studies.simulate import simulate, write_result

    if args.out:
        check_out(args.out)
    res = simulate(args.design, args.speed_kmh, args.duration_s, args.seed, args.irregularity,
                   _model_overrides(args.config), coil_ripple=args.coil_ripple)
    if args.out:
        write_result(res, Path(args.out))
    if args.json:
        _print_json(res.summary)
    else:
        s = res.summary
        print(f"design {s['design']}, {s['speed_kmh']:g} km/h, {s['duration_s']:g} s, "
              f"seed {s['seed']}, irregularity {s['irregularity']}")
        print(f"{'channel':32} {'rms':>10} {'peak':>10}")
        for k in s["rms"]:
            print(f"{k:32} {s['rms'][k]:10.3f} {s['peak'][k]:10.3f}")
        if args.out:
            print(f"wrote {Path(args.out) / 'summary.json'} and timeseries.csv")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .studies.reproduce import run_reproduction

    check_out(args.out)
    run_reproduction(Path(args.out), duration_s=args.duration_s, seed=args.seed,
                     irregularity=args.irregularity, config=args.config)  # says what it wrote
    return 0


def _env_config(path: str | None) -> dict[str, Any] | None:
    """The ``--config`` file as a mapping (one-line errors; its sections are checked where
    an env is built)."""
    from .config import load_yaml

    return None if path is None else load_yaml(path)


def _named_paths(entries: Sequence[str] | None) -> dict[str, str]:
    """``--policy NAME=PATH[,PATH...]`` entries as name -> paths (one-line errors)."""
    out: dict[str, str] = {}
    for text in entries or ():
        name, sep, path = text.partition("=")
        if not sep or not name.strip() or not path.strip():
            raise ConfigError(f"policy: expected NAME=PATH, got {text!r}")
        if name.strip() in out:
            raise ConfigError(f"policy: the name {name.strip()!r} is given twice")
        out[name.strip()] = path.strip()
    return out


def cmd_benchmark(args: argparse.Namespace) -> int:
    from .studies.benchmark import run_benchmark

    def _list(text: str, name: str) -> list[str]:
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            raise ConfigError(f"{name}: expected a comma-separated list")
        return items

    from .envs.settings import make_settings
    from .studies.benchmark_spec import CONTROLLERS, SCENARIOS, default_controllers

    try:
        speeds = [float(x) for x in _list(args.speeds, "speeds-kmh")]
    except ValueError:
        raise ConfigError(f"speeds-kmh: expected numbers in km/h, got {args.speeds!r}") from None
    designs = _list(args.designs, "designs")
    if args.full and (args.controllers is not None or args.scenarios is not None):
        raise ConfigError("full: runs every controller on every scenario; drop --controllers "
                          "and --scenarios, or drop --full")
    scenarios = (list(BENCHMARK_SCENARIOS) if args.full else
                 _list(args.scenarios or ",".join(BENCHMARK_DEFAULT_SCENARIOS), "scenarios"))
    for sc in scenarios:
        if sc not in SCENARIOS:
            raise ConfigError(f"scenarios: {sc!r} is not known; allowed values: "
                              + ", ".join(SCENARIOS))
    controllers = (list(default_controllers(scenarios)) if args.controllers is None
                   else list(CONTROLLERS) if args.controllers == "all"
                   else _list(args.controllers, "controllers"))
    for c in controllers:
        if c not in CONTROLLERS:
            raise ConfigError(f"controllers: {c!r} is not known; allowed values: "
                              + ", ".join(CONTROLLERS))
    if "passive" not in controllers:
        # the comparison column and the targets are relative to the passive reference
        controllers.insert(0, "passive")
        print("capsule-gym benchmark: note: added passive, the reference the others are "
              "compared with", file=sys.stderr)
    if args.episodes < 2:
        raise ConfigError(f"episodes: need at least 2 sealed test seeds for a confidence "
                          f"interval, got {args.episodes}")
    config = _env_config(args.config)
    for d in designs:  # every cell's env arguments, checked before the first episode
        for v in speeds:
            make_settings(design=d, speed_kmh=v, irregularity="paper", control="passive",
                          config=config,
                          **({} if args.duration_s is None else
                             {"duration_s": args.duration_s}))
    policies = _named_paths(args.policies)
    check_out(args.out)
    say = (lambda msg: print(msg, file=sys.stderr)) if args.json else print
    info = run_benchmark(args.out, designs=designs, speeds=speeds, scenarios=scenarios,
                         n_seeds=args.episodes, controllers=controllers,
                         duration_s=args.duration_s, policy_dir=args.policy_dir, progress=say,
                         allow_pickle=args.allow_pickle, jobs=args.jobs, policies=policies,
                         config=config)
    if args.json:
        print(Path(info["json"]).read_text(), end="")
    else:
        print(f"wrote {info['md']} (and benchmark.csv, benchmark.json and the plots beside "
              "it)")
    failed = info.get("failed", [])
    for line in failed:  # the cells that finished are written; these are not
        print(f"capsule-gym benchmark: error: cell {line}", file=sys.stderr)
    return 1 if failed else 0


def _policy_path(text: str, where: str = "policy") -> Path:
    """``--policy``'s value as a path, a shipped policy's name resolved (one-line error),
    before the commands import torch or build an env."""
    from .control.policy_format import resolve_policy

    return resolve_policy(text, where)


def cmd_evaluate(args: argparse.Namespace) -> int:
    _policy_path(args.policy)  # a missing policy fails here, before torch and the envs
    if args.variation is not None:
        from .envs.variation import resolve_variation

        resolve_variation(args.variation)
    from .studies.policy_eval import evaluate, format_summary

    if args.video is not None:
        check_out(args.video, "--video")
    result = evaluate(args.policy, episodes=args.episodes, seed=args.seed, design=args.design,
                      allow_pickle=args.allow_pickle, video=args.video,
                      speed_kmh=args.speed_kmh, irregularity=args.irregularity,
                      variation=args.variation or "none", duration_s=args.duration_s,
                      config=_env_config(args.config))
    if args.json:
        _print_json(result)
    else:
        print(format_summary(result))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .studies.sweep import run_sweep

    check_out(args.out)
    info = run_sweep(args.sweep_file, args.out, address=args.address,
                     cpus_per_trial=args.cpus_per_trial, name=args.name)
    return 1 if info["errors"] else 0


def cmd_hpo(args: argparse.Namespace) -> int:
    from .physics.params import check_design
    from .studies.sweep import run_hpo

    check_design(args.design)
    if args.storage is not None:
        check_storage(args.storage)
    check_out(args.out)
    if args.write_yaml:
        check_out(Path(args.write_yaml).parent, "--write-yaml")
        if Path(args.write_yaml).is_dir():
            raise ConfigError(f"--write-yaml: {args.write_yaml!r} is a folder; allowed: a "
                              "YAML file path")
    try:
        run_hpo(args.algo, args.design, args.out, n_trials=args.trials,
                timesteps=args.timesteps, storage=args.storage, study_name=args.study_name,
                write_yaml=args.write_yaml)
    except Exception as exc:
        if type(exc).__module__.split(".")[0] != "sqlalchemy":
            raise
        # the database refused (connection, permissions, driver): one line, no URL
        raise ConfigError(f"storage: the database could not be used "
                          f"({type(exc).__name__}); check the --storage URL") from None
    return 0


#: the SB3 options the adaptive recipes refuse: (dest, option, why)
_SB3_ONLY: tuple[tuple[str, str, str], ...] = (
    ("timesteps", "--timesteps", "it trains on episodes: episodes and refine_episodes of its "
                                 "--conf-file"),
    ("eval_freq", "--eval-freq", "it validates each candidate once, on the validation draws"),
    ("eval_episodes", "--eval-episodes", "its validation draws are validation_draws of its "
                                         "--conf-file"),
    ("no_select", "--no-select", "its selection on the validation draws is part of the recipe"),
    ("init_policy", "--init-policy", "it fits its identifiers from the start"),
    ("variation", "--variation", "its labels are the realistic variation's vehicle draws"),
    ("config", "--config", "it designs its LQGs on the shipped model"),
)


def cmd_train(args: argparse.Namespace) -> int:
    from .physics.params import check_design

    if args.algo in RECIPES:
        return _train_recipe(args)
    check_design(args.design)
    args.eval_freq = 50_000 if args.eval_freq is None else args.eval_freq
    args.eval_episodes = 2 if args.eval_episodes is None else args.eval_episodes
    # checked before the run folder exists and before torch and the envs load
    init_policy = (None if args.init_policy is None
                   else _policy_path(args.init_policy, "init-policy"))
    if args.variation:
        from .envs.variation import resolve_variation

        resolve_variation(args.variation)
    out = Path(args.out or f"runs/{args.algo}_{args.design}_seed{args.seed}")
    config = _env_config(args.config)
    new = not out.exists()
    check_out(out)
    env_overrides = {**({} if config is None else {"config": config}),
                     **({"variation": args.variation} if args.variation else {})}
    from .control.training import train

    try:
        run = train(args.algo, args.design, out, seed=args.seed, timesteps=args.timesteps,
                    env_overrides=env_overrides or None,
                    conf_file=args.conf_file, progress_bar=not args.no_progress,
                    eval_freq=args.eval_freq, checkpoint_freq=args.eval_freq,
                    n_eval_episodes=args.eval_episodes,
                    command=["capsule-gym", *sys.argv[1:]], select=not args.no_select,
                    init_policy=init_policy, restart=args.restart)
    except ConfigError:
        if new and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # refused before any work: no empty run folder left behind
        raise
    print(f"wrote {run / 'policy.safetensors'}" + ("" if args.no_select else
                                          f" and the selected policy {run / 'best'}"))
    return 0


def _train_recipe(args: argparse.Namespace) -> int:
    """``train --algo adaptive_lqg`` (or ``adaptive_preview_lqg``): one seed of the recipe
    into a policy folder; the SB3-only options refused in one line, before any work."""
    from .physics.params import check_design

    for dest, option, why in _SB3_ONLY:
        if getattr(args, dest, None) not in (None, False):
            raise ConfigError(f"{option}: not an option of the {args.algo} recipe ({why}); "
                              "allowed with it: --design, --seed, --conf-file, --out, "
                              "--restart, --no-progress")
    check_design(args.design)
    from .control.adaptive_training import load_recipe

    recipe = load_recipe(args.algo, args.conf_file)  # checked before the run folder exists
    out = Path(args.out or f"runs/{args.algo}_{args.design}_seed{args.seed}")
    new = not out.exists()
    check_out(out)
    from .control.adaptive_training import is_finished, train_adaptive
    from .control.training import portable_command

    done_before = not args.restart and is_finished(out)
    try:
        run = train_adaptive(args.algo, args.design, out, seed=args.seed,
                             conf_file=args.conf_file, recipe=recipe, restart=args.restart,
                             command=portable_command(["capsule-gym", *args.argv], out))
    except ConfigError:
        if new and out.is_dir() and not [p for p in out.iterdir()
                                         if p.name != ".capsule-gym.lock"]:
            import shutil

            shutil.rmtree(out)  # refused before any work: no empty run folder left behind
        raise
    if not done_before:
        print(f"wrote the policy folder {run} (capsule-gym evaluate --policy {run})")
    return 0


def _shown(text: str) -> str:
    """``text`` to echo in an error: a long one cut (a 400-digit number is one line)."""
    return repr(text if len(text) <= 40 else f"{text[:20]}... ({len(text)} characters)")


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {_shown(text)}"
                                         ) from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got "
                                         f"{_shown(text)}")
    return v


#: the largest count an option takes (steps, frequencies, trials): numpy's int64, which
#: SB3 and numpy hold counts in (a larger one ends in an OverflowError inside SB3)
INT_MAX = 2 ** 63 - 1
#: the most episodes ``evaluate`` and ``benchmark`` run per cell: they run as one batch,
#: holding every step's accelerations (10,000 episodes of the default 10 s at 100 Hz are
#: 160 MB); a larger number is a typo, not a study
EPISODES_MAX = 10_000
#: the largest seed: numpy's legacy seeding, which SB3's set_random_seed uses, takes seeds
#: below 2**32
SEED_MAX = 2 ** 32 - 1


def _int_at_least(lo: int, what: str, hi: int = INT_MAX) -> Callable[[str], int]:
    """argparse type: an integer from ``lo`` to ``hi``, else a one-line error naming
    ``what`` and the range (the text of a number too long to show is not echoed)."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = lo - 1
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected a {what} integer (at most {hi:,}), "
                                             f"got {_shown(text)}")
        return v

    return parse


_positive_int = _int_at_least(1, "positive")
_episodes = _int_at_least(1, "positive", EPISODES_MAX)
_seed = _int_at_least(0, "non-negative", SEED_MAX)


def _bool(text: str) -> bool:
    if text.lower() in ("on", "true", "1", "yes"):
        return True
    if text.lower() in ("off", "false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"expected on or off, got {text!r}")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), like the rest of the CLI."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Help with every option's default (argparse's ``(default: ...)``; an option whose
    default is None says in its text what it falls back to, a flag is off unless given) and
    the descriptions' line breaks kept."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or isinstance(action, argparse._StoreTrueAction):
            return action.help
        return super()._get_help_string(action)


class _Deprecated(argparse.Action):
    """An old spelling of an option: works, says which spelling replaces it, hidden from
    ``--help``."""

    def __init__(self, option_strings: Sequence[str], dest: str, new: str = "",
                 **kwargs: Any) -> None:
        kwargs["help"] = argparse.SUPPRESS
        kwargs["default"] = argparse.SUPPRESS
        super().__init__(option_strings, dest, **kwargs)
        self.new = new

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        print(f"{parser.prog}: note: {option_string} is deprecated; use {self.new}",
              file=sys.stderr)
        setattr(namespace, self.dest, values)


#: the benchmark's controllers (the registry's, :data:`capsule_gym.control.registry.NAMES`),
#: those of a default run, and its scenarios (``capsule_gym.studies.benchmark.SCENARIOS``),
#: kept here so that ``--help`` does not import the physics; a test keeps them equal
BENCHMARK_CONTROLLERS: tuple[str, ...] = (
    "passive", "skyhook", "lqr", "preview_lqr", "policy", "policy_preview", "lqg",
    "preview_lqg", "robust_lqr", "robust_lqg", "robust_preview_lqg", "known_lqg",
    "known_preview_lqg", "sensor_policy", "sensor_policy_preview", "adaptive_lqg",
    "adaptive_preview_lqg", "mpc", "robust_mpc",
    "preview_mpc", "robust_preview_mpc")
BENCHMARK_VARIATION_TUNED: tuple[str, ...] = ("robust_lqr", "robust_lqg", "robust_preview_lqg")
BENCHMARK_PRIVILEGED: tuple[str, ...] = ("known_lqg", "known_preview_lqg")
BENCHMARK_OPT_IN: tuple[str, ...] = ("mpc", "robust_mpc", "preview_mpc", "robust_preview_mpc")
BENCHMARK_DEFAULT_CONTROLLERS: tuple[str, ...] = tuple(
    c for c in BENCHMARK_CONTROLLERS
    if c not in BENCHMARK_VARIATION_TUNED + BENCHMARK_PRIVILEGED + BENCHMARK_OPT_IN)
BENCHMARK_SCENARIOS: tuple[str, ...] = ("paper", "rough", "robust")
BENCHMARK_DEFAULT_SCENARIOS: tuple[str, ...] = ("paper", "rough")
#: levitation-coil designs (``capsule_gym.physics.params.DESIGNS``; a test keeps them equal)
DESIGNS: tuple[str, ...] = ("A", "B", "C")


def _irregularities() -> list[str]:
    """Guideway presets of ``configs/irregularity.yaml`` (the ``--irregularity`` choices)."""
    from .config import config_dir, load_yaml

    return list(load_yaml(config_dir() / "irregularity.yaml"))


def _version() -> str:
    from . import ENV_ID, __version__

    return f"capsule-gym {__version__} (environment {ENV_ID})"


#: what ``--config`` holds wherever a command builds a model or an env
CONFIG_HELP = ("YAML file of overrides of the shipped configs: sections design, vehicle, "
               "simulation and env (configs/*.yaml)")


def build_parser() -> argparse.ArgumentParser:
    """The ``capsule-gym`` argument parser (docs/cli.md is generated from it)."""
    from . import ENV_ID

    p = _Parser(prog="capsule-gym",
                description=f"{ENV_ID}, a maglev capsule on a sidewall electrodynamic "
                            "suspension: its physics,\nthe paper's reproduction, the benchmark "
                            "and training from the command line.",
                epilog="Run capsule-gym COMMAND --help for a command's options "
                       "(docs/cli.md has them all).",
                formatter_class=_Formatter)
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser,
                           metavar="COMMAND")
    presets = _irregularities()

    def command(name: str, help: str, description: str | None = None) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=description or help,
                              formatter_class=_Formatter)

    def design(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--design", default="A", choices=DESIGNS,
                        help="levitation-coil design of the paper")

    def speed(sp: argparse.ArgumentParser, default: float) -> None:
        sp.add_argument("--speed-kmh", dest="speed_kmh", type=_speed, default=default,
                        help="running speed in km/h")

    def config(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--config", default=None, help=CONFIG_HELP)

    def json_flag(sp: argparse.ArgumentParser, what: str = "print JSON instead of text"
                  ) -> None:
        sp.add_argument("--json", action="store_true", help=what)

    def duration(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--duration-s", dest="duration_s", type=_positive, default=None,
                        help="episode length in s (default: the env's, configs/env.yaml)")

    def irregularity(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--irregularity", default="paper", choices=presets, metavar="PRESET",
                        help="guideway irregularity preset (configs/irregularity.yaml): "
                             + ", ".join(presets))

    def seed(sp: argparse.ArgumentParser, default: int = 0, what: str = "random seed") -> None:
        sp.add_argument("--seed", type=_seed, default=default, help=what)

    def allow_pickle(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--allow-pickle", dest="allow_pickle", action="store_true",
                        help="also load SB3 model.zip / vecnormalize.pkl files. These are "
                             "pickles: loading one runs any code it carries, so use this "
                             "only for files from a source you trust")

    sp = command("forces", "Tables 2 and 3 of the paper beside the model")
    json_flag(sp, "print JSON rows")
    sp.set_defaults(func=cmd_forces)

    for name, what, speed_kmh, func in (
            ("equilibrium", "running height, stiffness, lift-off speed", 300.0, cmd_equilibrium),
            ("modes", "modes of the linearised capsule", 600.0, cmd_modes)):
        sp = command(name, what)
        design(sp)
        speed(sp, speed_kmh)
        config(sp)
        json_flag(sp)
        sp.set_defaults(func=func)

    sp = command("simulate", "one passive run; summary and time histories")
    design(sp)
    speed(sp, 600.0)
    duration(sp)
    seed(sp)
    irregularity(sp)
    sp.add_argument("--coil-ripple", dest="coil_ripple", type=_bool, default=None,
                    metavar="on|off", help="coil ripple (default: configs/simulation.yaml)")
    sp.add_argument("--out", default=None, help="folder for summary.json and timeseries.csv")
    config(sp)
    json_flag(sp)
    sp.set_defaults(func=cmd_simulate)

    sp = command("reproduce", "the paper's Figs. 18-25 and claims C1-C8")
    sp.add_argument("--out", default="reproduction", help="output folder")
    duration(sp)
    seed(sp)
    irregularity(sp)
    config(sp)
    sp.set_defaults(func=cmd_reproduce)

    sp = command("benchmark", "passive vs classical controllers vs trained policies",
                 "Passive against active suspension on sealed test seeds: per scenario, design "
                 "and speed,\nthe benchmark's metrics with 95 % confidence intervals, written "
                 "to --out as\nbenchmark.md, benchmark.csv, benchmark.json and plots.")
    sp.add_argument("--out", default="benchmark", help="output folder")
    sp.add_argument("--designs", default="A,B,C",
                    help="designs, comma-separated: " + ", ".join(DESIGNS))
    sp.add_argument("--speeds-kmh", dest="speeds", default="300,600,900",
                    help="speeds of the paper scenario in km/h, comma-separated")
    sp.add_argument("--speeds", dest="speeds", action=_Deprecated, new="--speeds-kmh")
    sp.add_argument("--episodes", dest="episodes", type=_episodes, default=5,
                    help="episodes per cell, one per sealed test seed (2-20)")
    sp.add_argument("--seeds", dest="episodes", type=_episodes, action=_Deprecated,
                    new="--episodes")
    sp.add_argument("--controllers", default=None,
                    help="rows, comma-separated, or all: " + ", ".join(BENCHMARK_CONTROLLERS)
                         + " (default: all but " + ", ".join(BENCHMARK_VARIATION_TUNED)
                         + ", which are tuned on varied vehicles, and "
                         + ", ".join(BENCHMARK_PRIVILEGED) + ", which are told each "
                           "vehicle's draw, unless --scenarios has robust; never "
                         + ", ".join(BENCHMARK_OPT_IN) + ", slow: name them)")
    sp.add_argument("--full", action="store_true",
                    help="every controller on every scenario (" + ", ".join(BENCHMARK_SCENARIOS)
                         + "), the default run's and the robust one's together")
    sp.add_argument("--policy", dest="policies", action="append", default=None,
                    metavar="NAME=PATH[,PATH...]",
                    help="a further row NAME: a policy folder (meta.json), a shipped policy's "
                         "name (e.g. mine=A_sensors), an SB3 .zip (with --allow-pickle) or a "
                         "folder of <design>/ policies; further PATHs: the row's other "
                         "training runs (mean and spread over the runs); repeatable")
    sp.add_argument("--scenarios", default=None,
                    help="comma-separated (default: " + ",".join(BENCHMARK_DEFAULT_SCENARIOS)
                         + "): paper (the calibrated guideway, at --speeds-kmh), "
                         "rough (German low interference, full band, 600 km/h), robust "
                         "(sealed realistic vehicle draws on both at 600 km/h, "
                         "docs/variation.md)")
    duration(sp)
    sp.add_argument("--policy-dir", dest="policy_dir", default=None,
                    help="folder with <design>/ and <design>_preview/ policies for the policy "
                         "and policy_preview rows (default: the shipped policies/)")
    allow_pickle(sp)
    sp.add_argument("--jobs", type=_positive_int, default=None,
                    help="processes the cells run in (default: CAPSULE_GYM_THREADS, else all "
                         "cores, for runs of 50k control steps or more; 1: this process); "
                         "the results do not depend on it")
    config(sp)
    json_flag(sp, "print the tables and targets as JSON (benchmark.json) instead of text")
    sp.set_defaults(func=cmd_benchmark)

    sp = command("evaluate", "run one policy; print the benchmark's metrics; record a video",
                 "Run a policy (a shipped policy's name, a training run folder or its best/, "
                 "or with\n--allow-pickle an SB3 .zip) with the observation and actuator "
                 "settings it was trained\nwith on the benchmark's cell (nominal vehicle, "
                 "validation seeds, env episode length),\none episode per seed, and print the "
                 "benchmark's metrics (mean and 95 % confidence\nhalf-width) beside passive's "
                 "on the same seeds and the change against it.")
    sp.add_argument("--policy", required=True, metavar="NAME|PATH",
                    help="a shipped policy's name (A, A_sensors, A_sensors_preview, A_preview, "
                         "B, ...; found from any folder), a policy folder (e.g. "
                         "runs/sac_A_seed0/best) or an SB3 .zip")
    sp.add_argument("--episodes", type=_episodes, default=5, help="episodes (seeds)")
    sp.add_argument("--seed", type=_seed, default=None,
                    help="first seed (default: the validation seeds of configs/seeds.yaml: "
                         "900000 on the nominal vehicle, the validation vehicle draws, "
                         "910000, with --variation; the benchmark's sealed test seeds are "
                         "its own)")
    sp.add_argument("--design", default=None, choices=DESIGNS,
                    help="check that the policy is this design's (default: the policy's own)")
    speed(sp, 600.0)
    irregularity(sp)
    sp.add_argument("--variation", default=None, metavar="PRESET",
                    help="vehicle variation drawn per episode, a preset of "
                         "configs/variation.yaml (none, realistic, model); default: none, the "
                         "nominal vehicle, as the benchmark's paper and rough rows, whatever "
                         "the policy was trained on")
    duration(sp)
    sp.add_argument("--video", default=None, metavar="DIR",
                    help="also record the first episode as a video in DIR (needs moviepy)")
    allow_pickle(sp)
    config(sp)
    json_flag(sp, "print the per-episode metrics and the summary as JSON")
    sp.set_defaults(func=cmd_evaluate)

    sp = command("train", "train a ride-comfort controller: SB3, or an adaptive LQG's "
                          "recipe (resumes)")
    sp.add_argument("--algo", default="sac", choices=TRAINABLE,
                    help="SB3 algorithm, or adaptive_lqg / adaptive_preview_lqg: the adaptive "
                         "LQGs' recipe (identifier fit, DAgger round, selection on the "
                         "validation draws) into a policy folder; it takes --design, --seed, "
                         "--conf-file, --out, --restart and refuses the SB3-only options")
    design(sp)
    seed(sp)
    sp.add_argument("--timesteps", type=_positive_int, default=None,
                    help="environment steps (default: n_timesteps of the hyperparameter file; "
                         "rounded up to whole rollouts); SB3 only")
    sp.add_argument("--conf-file", dest="conf_file", default=None,
                    help="rl_zoo3-format YAML (default: configs/agents/<algo>.yml)")
    sp.add_argument("--out", default=None,
                    help="run folder (default: runs/<algo>_<design>_seed<seed>)")
    sp.add_argument("--no-progress", dest="no_progress", action="store_true",
                    help="no progress bar (the adaptive recipes have none: they print a line "
                         "per batch and stage either way)")
    sp.add_argument("--variation", default=None,
                    help="vehicle variation drawn per episode: a preset of "
                         "configs/variation.yaml (none, realistic, model); default: the "
                         "agent file's env_kwargs, else none; SB3 only")
    sp.add_argument("--eval-freq", dest="eval_freq", type=_positive_int, default=None,
                    help="steps between evaluations and checkpoints (default: 50000); SB3 only")
    sp.add_argument("--eval-episodes", dest="eval_episodes", type=_episodes, default=None,
                    help="episodes of each evaluation (default: 2); SB3 only")
    sp.add_argument("--no-select", dest="no_select", action="store_true",
                    help="skip choosing the policy to ship (run/best) after training; SB3 "
                         "only")
    sp.add_argument("--restart", action="store_true",
                    help="train from 0 in --out even where it holds checkpoints or a "
                         "finished run (its checkpoints, or the adaptive recipe's stages, are "
                         "deleted first); without it, training resumes from the newest "
                         "checkpoint or completed stage, and a finished run without "
                         "checkpoints is refused (an adaptive one is left as it is)")
    sp.add_argument("--init-policy", dest="init_policy", default=None, metavar="PATH",
                    help="fine-tune: start from this policy folder's actor weights and "
                         "observation statistics (e.g. policies/A with --conf-file "
                         "policies/A/config.yml); SB3 only")
    config(sp)
    sp.set_defaults(func=cmd_train)

    sp = command("sweep", "grid of training runs on Ray Tune (resumes)")
    sp.add_argument("--sweep-file", dest="sweep_file", default="configs/sweeps/default.yml",
                    help="the sweep's YAML (grid, designs, seeds, timesteps)")
    sp.add_argument("--config", dest="sweep_file", action=_Deprecated, new="--sweep-file")
    sp.add_argument("--out", default="runs/sweep", help="output folder")
    sp.add_argument("--name", default="sweep", help="experiment name (resume key)")
    sp.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    sp.add_argument("--cpus-per-trial", dest="cpus_per_trial", type=_positive, default=None,
                    help="CPUs per trial (default: the sweep file's)")
    sp.set_defaults(func=cmd_sweep)

    sp = command("hpo", "Optuna hyperparameter search (TPE, median pruner)")
    sp.add_argument("--algo", default="ppo", choices=ALGOS, help="SB3 algorithm")
    design(sp)
    sp.add_argument("--trials", type=_positive_int, default=20, help="trials")
    sp.add_argument("--timesteps", type=_positive_int, default=100_000,
                    help="environment steps per trial")
    sp.add_argument("--storage", default=None,
                    help="SQLAlchemy URL (default: sqlite:///<out>/optuna.db)")
    sp.add_argument("--study-name", dest="study_name", default=None,
                    help="Optuna study name (resume key; None: <algo>_<design>)")
    sp.add_argument("--out", default="runs/hpo", help="output folder")
    sp.add_argument("--write-yaml", dest="write_yaml", default=None,
                    help="rl_zoo3 YAML for the best parameters (default: <out>/<algo>_best.yml)")
    sp.set_defaults(func=cmd_hpo)
    return p


def _quiet_broken_pipe() -> int:
    """After a reader closed stdout (``capsule-gym modes | head -c 1``): point stdout at
    devnull, so that the interpreter's final flush does not raise again; exit status 141
    (128 + SIGPIPE), as a shell tool killed by the signal."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # pragma: no cover - stdout without a file descriptor
        pass
    return 141


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``capsule-gym`` console script."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        args.argv = list(sys.argv[1:] if argv is None else argv)  # the command, as typed
        try:
            code = int(args.func(args))
            sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
            return code
        except ConfigError as exc:
            print(f"capsule-gym {args.command}: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as exc:  # train: SIGINT/SIGTERM saved a checkpoint
            print(f"capsule-gym {args.command}: {str(exc) or 'interrupted'}", file=sys.stderr)
            return int(getattr(exc, "exit_code", 130))
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except KeyboardInterrupt:  # Ctrl-C while parsing or importing
        print("capsule-gym: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
