"""``capsule-gym`` command line.

Physics: ``forces`` (Tables 2 and 3 beside the model), ``equilibrium``, ``modes``,
``simulate`` (one passive run). Studies: ``reproduce`` (the paper's figures and claims
C1-C8), ``benchmark`` (passive against active suspension). Control: ``train`` (SB3),
``sweep`` (Ray Tune grid), ``hpo`` (Optuna search).

Every user error (bad design, speed, preset, config) ends as one line on stderr naming the
argument and the allowed values, with exit status 2; never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from .config import ConfigError
from .control.algorithms import ALGOS  # the training algorithms (no heavy import)


def _print_json(obj: Any) -> None:
    print(json.dumps(obj, indent=2))


def check_out(path: str | Path, name: str = "--out") -> Path:
    """Make sure ``path`` can be the output folder, before any work: not an existing file,
    and writable (the folder is created and probed with a temporary file, named the way
    :mod:`capsule_gym.io` names its temporaries, so a killed probe is removed by a rerun).
    Stale temporaries of an earlier killed run are removed. One-line error otherwise."""
    import os
    import tempfile

    from .io import remove_stale_temporaries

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
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", suffix=".tmp", dir=out)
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


def cmd_equilibrium(args: argparse.Namespace) -> int:
    from .physics.model import equilibrium
    from .physics.params import load_model_config

    cfg = load_model_config(args.design, args.config)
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

    cfg = load_model_config(args.design, args.config)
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
                   args.config, coil_ripple=args.coil_ripple)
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
    info = run_reproduction(Path(args.out), duration_s=args.duration_s, seed=args.seed,
                            irregularity=args.irregularity, config=args.config)
    print(f"wrote {info['report']}")
    return 0


def cmd_benchmark(args: argparse.Namespace) -> int:
    from .studies.benchmark import run_benchmark

    def _list(text: str, name: str) -> list[str]:
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            raise ConfigError(f"{name}: expected a comma-separated list")
        return items

    from .envs.settings import make_settings
    from .studies.benchmark import CONTROLLERS

    try:
        speeds = [float(x) for x in _list(args.speeds, "speeds")]
    except ValueError:
        raise ConfigError(f"speeds: expected numbers in km/h, got {args.speeds!r}") from None
    designs = _list(args.designs, "designs")
    controllers = _list(args.controllers, "controllers")
    for c in controllers:
        if c not in CONTROLLERS:
            raise ConfigError(f"controllers: {c!r} is not known; allowed values: "
                              + ", ".join(CONTROLLERS))
    if "passive" not in controllers:
        # the comparison column and the targets are relative to the passive reference
        controllers.insert(0, "passive")
        print("capsule-gym benchmark: note: added passive, the reference the others are "
              "compared with", file=sys.stderr)
    if args.seeds < 2:
        raise ConfigError(f"seeds: need at least 2 held-out seeds for a confidence interval, "
                          f"got {args.seeds}")
    for d in designs:  # every cell's env arguments, checked before the first episode
        for v in speeds:
            make_settings(design=d, speed_kmh=v, irregularity="paper", control="passive",
                          **({} if args.duration_s is None else
                             {"duration_s": args.duration_s}))
    check_out(args.out)
    from .studies.benchmark import SCENARIOS

    scenarios = _list(args.scenarios, "scenarios")
    for sc in scenarios:
        if sc not in SCENARIOS:
            raise ConfigError(f"scenarios: {sc!r} is not known; allowed values: "
                              + ", ".join(SCENARIOS))
    info = run_benchmark(args.out, designs=designs, speeds=speeds, scenarios=scenarios,
                         n_seeds=args.seeds, controllers=controllers,
                         duration_s=args.duration_s, policy_dir=args.policy_dir, progress=print,
                         allow_pickle=args.allow_pickle, jobs=args.jobs)
    print(f"wrote {info['md']}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .studies.sweep import run_sweep

    check_out(args.out)
    info = run_sweep(args.config, args.out, address=args.address,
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


def cmd_train(args: argparse.Namespace) -> int:
    from .control.training import train
    from .physics.params import check_design

    check_design(args.design)
    out = args.out or f"runs/{args.algo}_{args.design}_seed{args.seed}"
    check_out(out)
    run = train(args.algo, args.design, out, seed=args.seed, timesteps=args.timesteps,
                conf_file=args.conf_file, progress_bar=not args.no_progress,
                eval_freq=args.eval_freq, checkpoint_freq=args.eval_freq,
                n_eval_episodes=args.eval_episodes,
                command=["capsule-gym", *sys.argv[1:]], select=not args.no_select)
    print(f"wrote {run / 'policy.safetensors'}" + ("" if args.no_select else
                                          f" and the selected policy {run / 'best'}"))
    return 0


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


def _int_at_least(lo: int, what: str) -> Callable[[str], int]:
    """argparse type: an integer >= ``lo``, else a one-line error naming ``what``."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            v = lo - 1
        if v < lo:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {text!r}")
        return v

    return parse


_positive_int = _int_at_least(1, "positive")
_seed = _int_at_least(0, "non-negative")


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


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="capsule-gym", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(sp: argparse.ArgumentParser, speed: float | None = 600.0,
               design: bool = True) -> None:
        if design:
            sp.add_argument("--design", default="A", help="levitation-coil design: A, B or C")
        if speed is not None:
            sp.add_argument("--speed-kmh", dest="speed_kmh", type=_speed, default=speed,
                            help="running speed in km/h")
        sp.add_argument("--config", default=None,
                        help="YAML file of overrides {design:, vehicle:, simulation:}")
        sp.add_argument("--json", action="store_true", help="print JSON")

    sp = sub.add_parser("forces", help="Tables 2 and 3 of the paper beside the model")
    sp.add_argument("--json", action="store_true", help="print JSON rows")
    sp.set_defaults(func=cmd_forces)

    sp = sub.add_parser("equilibrium", help="running height, stiffness, lift-off speed")
    common(sp, 300.0)
    sp.set_defaults(func=cmd_equilibrium)

    sp = sub.add_parser("modes", help="modes of the linearised capsule")
    common(sp, 600.0)
    sp.set_defaults(func=cmd_modes)

    sp = sub.add_parser("simulate", help="one passive run; summary and time histories")
    common(sp, 600.0)
    sp.add_argument("--duration-s", dest="duration_s", type=_positive, default=None,
                    help="run length in s (default: the env's, configs/env.yaml)")
    sp.add_argument("--seed", type=_seed, default=0)
    sp.add_argument("--irregularity", default="paper", help="irregularity preset name")
    sp.add_argument("--coil-ripple", dest="coil_ripple", type=_bool, default=None,
                    help="on/off (default: configs/simulation.yaml)")
    sp.add_argument("--out", default=None, help="folder for summary.json and timeseries.csv")
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("reproduce", help="the paper's Figs. 18-25 and claims C1-C8")
    sp.add_argument("--out", default="reproduction", help="output folder")
    sp.add_argument("--duration-s", dest="duration_s", type=_positive, default=None,
                    help="run length in s (default: the env's, configs/env.yaml)")
    sp.add_argument("--seed", type=_seed, default=0)
    sp.add_argument("--irregularity", default="paper")
    sp.add_argument("--config", default=None)
    sp.set_defaults(func=cmd_reproduce)

    sp = sub.add_parser("benchmark", help="passive vs skyhook vs LQR vs trained policies")
    sp.add_argument("--out", default="benchmark", help="output folder")
    sp.add_argument("--designs", default="A,B,C")
    sp.add_argument("--speeds", default="300,600,900", help="km/h, comma-separated")
    sp.add_argument("--seeds", type=_positive_int, default=5,
                    help="number of held-out seeds (>= 2)")
    sp.add_argument("--controllers",
                    default="passive,skyhook,lqr,preview_lqr,policy,policy_preview")
    sp.add_argument("--scenarios", default="paper,rough",
                    help="paper (the calibrated guideway, at --speeds) and/or rough (German "
                         "low interference, full band, 600 km/h)")
    sp.add_argument("--duration-s", dest="duration_s", type=_positive, default=None,
                    help="run length in s (default: the env's, configs/env.yaml)")
    sp.add_argument("--policy-dir", dest="policy_dir", default=None,
                    help="folder with <design>/policy.json and policy.safetensors (default: "
                         "the shipped policies/)")
    sp.add_argument("--allow-pickle", dest="allow_pickle", action="store_true",
                    help="also load SB3 model.zip / vecnormalize.pkl policy folders. These are "
                         "pickles: loading one runs any code it carries, so use this only "
                         "for folders from a source you trust")
    sp.add_argument("--jobs", type=_positive_int, default=None,
                    help="processes the cells run in (default: CAPSULE_GYM_THREADS, else "
                         "all cores; 1: this process); the results do not depend on it")
    sp.set_defaults(func=cmd_benchmark)

    sp = sub.add_parser("sweep", help="grid of training runs on Ray Tune (resumes)")
    sp.add_argument("--config", default="configs/sweeps/default.yml")
    sp.add_argument("--out", default="runs/sweep")
    sp.add_argument("--name", default="sweep", help="experiment name (resume key)")
    sp.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    sp.add_argument("--cpus-per-trial", dest="cpus_per_trial", type=_positive, default=None)
    sp.set_defaults(func=cmd_sweep)

    sp = sub.add_parser("hpo", help="Optuna hyperparameter search (TPE, median pruner)")
    sp.add_argument("--algo", default="ppo", choices=ALGOS)
    sp.add_argument("--design", default="A")
    sp.add_argument("--trials", type=_positive_int, default=20)
    sp.add_argument("--timesteps", type=_positive_int, default=100_000)
    sp.add_argument("--storage", default=None,
                    help="SQLAlchemy URL (default sqlite:///<out>/optuna.db)")
    sp.add_argument("--study-name", dest="study_name", default=None)
    sp.add_argument("--out", default="runs/hpo")
    sp.add_argument("--write-yaml", dest="write_yaml", default=None,
                    help="rl_zoo3 YAML for the best parameters (default <out>/<algo>_best.yml)")
    sp.set_defaults(func=cmd_hpo)

    sp = sub.add_parser("train", help="train an SB3 ride-comfort controller (resumes)")
    sp.add_argument("--algo", default="sac", choices=ALGOS, help="sac, ppo or td3")
    sp.add_argument("--design", default="A")
    sp.add_argument("--seed", type=_seed, default=0)
    sp.add_argument("--timesteps", type=_positive_int, default=None,
                    help="override n_timesteps of the hyperparameter file")
    sp.add_argument("--conf-file", dest="conf_file", default=None,
                    help="rl_zoo3-format YAML (default configs/agents/<algo>.yml)")
    sp.add_argument("--out", default=None,
                    help="run folder (default runs/<algo>_<design>_seed<seed>)")
    sp.add_argument("--no-progress", dest="no_progress", action="store_true")
    sp.add_argument("--eval-freq", dest="eval_freq", type=_positive_int, default=50_000,
                    help="steps between evaluations and checkpoints")
    sp.add_argument("--eval-episodes", dest="eval_episodes", type=_positive_int, default=2)
    sp.add_argument("--no-select", dest="no_select", action="store_true",
                    help="skip choosing the policy to ship (run/best) after training")
    sp.set_defaults(func=cmd_train)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``capsule-gym`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except ConfigError as exc:
        print(f"capsule-gym {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # train: SIGINT/SIGTERM saved a checkpoint (its message)
        print(f"capsule-gym {args.command}: {exc or 'interrupted'}", file=sys.stderr)
        return int(getattr(exc, "exit_code", 130))


if __name__ == "__main__":
    sys.exit(main())
