"""Train the shipped policies: SB3 SAC, TD3 and PPO per design, learning curves, selection.

``python tools/regenerate/train_policies.py [--designs A,B,C] [--algos sac,td3,ppo,td3_residual]
[--jobs 2] [--preview-algo td3_residual_preview|td3|...] [--out runs/policies] [--ship]``

Procedure (reproducible; the numbers it prints are what the README quotes):

* every run is ``capsule_gym.control.training.train`` with ``configs/agents/<algo>.yml``
  (rl_zoo3 format) on the default env arguments, apart from the documented
  randomisation: the speed drawn per episode from 300-900 km/h and the training seeds.
  ``td3_residual`` is TD3 as a residual on the LQR (``configs/agents/td3_residual.yml``,
  :mod:`capsule_gym.control.residual`). ``--preview-algo`` also trains that algorithm on
  ``observation="full_preview"``: by default ``td3_residual_preview``, TD3 as a residual on
  the preview LQR, which runs only there;
* during training, every ``--curve-every`` steps the deterministic policy drives two
  30 s episodes at 600 km/h (seeds 70000 and 70001, used nowhere else, coil ripple on):
  its RMS carbody acceleration (vertical, lateral) is the learning curve, drawn with
  the passive, skyhook and LQR levels on the same episodes into
  ``results/learning_curves/<design>.png``; ``summary.json`` / ``summary.md`` there give
  the steps each algorithm needs to reach a 50 % reduction of both RMS values against
  passive, and the training wall time;
* each run's selected policy (``best/``, chosen by ``select_best`` on validation seeds)
  drives the curve episodes and the same seeds on the benchmark's `rough` guideway; its
  :func:`score` is the largest of its four RMS ratios to the LQR there;
* ``--ship``: per design the run with the lowest score (no curve episode ended) is copied
  into ``policies/<design>/`` (safe format); the preview run chosen by the same rule into
  ``policies/<design>_preview/``;
* ``--seed k`` > 0 (a further training run of each, as the benchmark reports a learned row
  over its runs): runs in ``<out>/<design>_<algo>_<observation>_seed<k>/``, results in
  ``<results>/seed<k>/``, shipped to ``policies/<design>[_preview]_seed<k>/``.

Runs go ``--jobs`` at a time (2 on a 2-core machine), one torch thread each.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

CURVE_SEEDS = (70_000, 70_001)
CURVE_SPEED = 600.0
#: what a run trains: an algorithm with ``configs/agents/<name>.yml``
ALGOS = ("sac", "td3", "ppo", "td3_residual", "td3_residual_preview")
#: the SB3 algorithm of each (td3_residual[_preview]: TD3 as a residual on the [preview] LQR)
ALGO_OF = {"sac": "sac", "td3": "td3", "ppo": "ppo", "td3_residual": "td3",
           "td3_residual_preview": "td3"}
#: learning-curve, EvalCallback and checkpoint interval per algorithm (PPO runs 10x the steps)
EVERY = {"sac": 10_000, "td3": 10_000, "ppo": 100_000, "td3_residual": 10_000,
         "td3_residual_preview": 10_000}
#: the benchmark scenario the selected policies are also evaluated on
ROUGH = "rough"
ROOT = Path(__file__).resolve().parents[2]


def _conf(algo: str) -> Path:
    """The hyperparameter file of ``algo``."""
    return ROOT / "configs" / "agents" / f"{algo}.yml"


def only_on(algo: str) -> str | None:
    """The one observation a residual run can have (its base controller's, read from its
    file's ``residual`` entry), or None for a plain run (any observation)."""
    from capsule_gym.control.hyperparams import load_hyperparams, split_hyperparams
    from capsule_gym.control.registry import RESIDUAL_BASES

    spec = split_hyperparams(load_hyperparams(ALGO_OF[algo], _conf(algo)))["residual"]
    return None if spec is None else RESIDUAL_BASES[spec.controller]


def _allowed(observation: str) -> list[str]:
    """The algorithms that can run on ``observation``."""
    return [a for a in ALGOS if only_on(a) in (None, observation)]


def _curve_kwargs(observation: str, scenario: str = "paper") -> dict[str, Any]:
    """Env arguments of the curve episodes: the default guideway (also for a policy trained
    on a list of them), or the guideway of benchmark ``scenario``."""
    from capsule_gym.envs.settings import env_default
    from capsule_gym.studies.benchmark_spec import SCENARIOS

    irr = env_default("irregularity") if scenario == "paper" else \
        SCENARIOS[scenario].irregularity
    return {"speed_kmh": CURVE_SPEED, "duration_s": env_default("duration_s"),
            "irregularity": irr, "observation": observation}


def _evaluate_selected(best: Path, observation: str) -> dict[str, tuple[float, float, int]]:
    """RMS (vertical, lateral, terminated) of the selected policy in ``best`` on the curve
    episodes of `paper` and of `rough`."""
    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.control.policy import PolicyController
    from capsule_gym.control.policy_env import policy_env_kwargs
    from capsule_gym.envs.settings import make_settings

    out = {}
    for scenario in ("paper", ROUGH):
        pkw = policy_env_kwargs(best, **_curve_kwargs(observation, scenario))
        pol = PolicyController(best, make_settings(**pkw))
        out[scenario] = _rms(run_episodes(pol.act, list(CURVE_SEEDS), pkw, reset=pol.reset))
    return out


def _rms(ms: list[Any]) -> tuple[float, float, int]:
    return (float(np.mean([m.rms_acc_vertical for m in ms])),
            float(np.mean([m.rms_acc_lateral for m in ms])),
            int(sum(m.terminated for m in ms)))


def _job(algo: str, design: str, observation: str, out: str, curve_every: int,
         seed: int, timesteps: int | None = None,
         overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """One training run (in a worker process) with the RMS learning-curve callback."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.control.training import train
    from capsule_gym.envs.settings import make_settings

    torch.set_num_threads(1)
    run = Path(out)
    curve: list[dict[str, Any]] = []
    kw = {"design": design, **_curve_kwargs(observation)}

    class Curve(BaseCallback):
        def _evaluate(self) -> None:
            from capsule_gym.control.residual_sb3 import find_base

            env = self.model.get_env()
            norm = env if hasattr(env, "normalize_obs") else None
            train_base = find_base(env)  # a residual policy acts on top of its LQR
            base = None if train_base is None else train_base.for_settings(make_settings(**kw))

            def act(obs: np.ndarray) -> np.ndarray:
                o = norm.normalize_obs(obs) if norm is not None else obs
                a, _ = self.model.predict(o, deterministic=True)
                return np.asarray(a) if base is None else base.act(obs, a)

            v, lat, term = _rms(run_episodes(act, list(CURVE_SEEDS), kw))
            curve.append({"steps": int(self.model.num_timesteps), "rms_vertical": v,
                          "rms_lateral": lat, "terminated": term,
                          "wall_s": time.perf_counter() - t0})
            (run / "curve.json").write_text(json.dumps(curve, indent=1))

        def _on_training_start(self) -> None:
            self._evaluate()

        def _on_step(self) -> bool:
            n = self.model.n_envs
            if (self.model.num_timesteps // n) % max(1, curve_every // n) == 0:
                self._evaluate()
            return True

    env_over = {} if observation == "full" else {"observation": observation}
    t0 = time.perf_counter()
    train(ALGO_OF[algo], design, run, seed=seed, progress_bar=False, env_overrides=env_over,
          timesteps=timesteps, overrides=overrides, conf_file=_conf(algo),
          extra_callbacks=[Curve()], resume=False, eval_freq=curve_every,
          checkpoint_freq=curve_every, n_eval_episodes=2,
          command=["python", "tools/regenerate/train_policies.py", "--designs", design, "--algos",
                   algo, *(["--seed", str(seed)] if seed else [])])
    wall = time.perf_counter() - t0
    meta = json.loads((run / "best" / "meta.json").read_text())
    sel = _evaluate_selected(run / "best", observation)
    result = {"algo": algo, "design": design, "observation": observation, "run": str(run),
              "wall_s": wall, "curve": curve, "best_rms": sel["paper"],
              "best_rms_rough": sel[ROUGH], "selected": meta.get("selected", {}).get("model")}
    (run / "result.json").write_text(json.dumps(result, indent=1))
    return result


def levels(design: str) -> dict[str, tuple[float, float, int]]:
    """RMS (vertical, lateral, terminated) of passive, skyhook, LQR and the preview LQR
    on the learning-curve episodes, and of passive and the LQR (``<name>_rough``) on the
    same episodes on the `rough` guideway."""
    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.control.factory import make_controller
    from capsule_gym.control.registry import BY_NAME
    from capsule_gym.envs.settings import make_settings

    out = {}
    for name, scenario in (("passive", "paper"), ("skyhook", "paper"), ("lqr", "paper"),
                           ("preview_lqr", "paper"), ("passive", ROUGH), ("lqr", ROUGH)):
        kw = BY_NAME[name].env_kwargs({"design": design,
                                       **_curve_kwargs(BY_NAME[name].observation, scenario)})
        ctl = make_controller(name, make_settings(**kw))
        key = name if scenario == "paper" else f"{name}_{scenario}"
        out[key] = _rms(run_episodes(ctl.act, list(CURVE_SEEDS), kw, reset=ctl.reset))
    return out


def steps_to_half(curve: list[dict[str, Any]], passive: tuple[float, float, int]
                  ) -> int | None:
    """First curve point with both RMS at most half passive's and no episode ended."""
    for p in curve:
        if (p["rms_vertical"] <= 0.5 * passive[0] and p["rms_lateral"] <= 0.5 * passive[1]
                and p["terminated"] == 0):
            return int(p["steps"])
    return None


def plot(design: str, results: list[dict[str, Any]], lev: dict[str, Any], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from capsule_gym.io import save_figure

    fig = Figure(figsize=(11, 4.2), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    styles = {"passive": ("k", "--"), "skyhook": ("C7", ":"), "lqr": ("C3", "-."),
              "preview_lqr": ("C5", ":")}
    for k, ax_name in enumerate(("vertical", "lateral")):
        ax = axes[k]
        for r in results:
            xs = [p["steps"] for p in r["curve"]]
            ys = [1e3 * p[f"rms_{ax_name}"] for p in r["curve"]]
            label = r["algo"] + (" (preview)" if r["observation"] != "full" else "")
            ax.plot(xs, ys, "-o", ms=3, label=label)
        for name, (color, ls) in styles.items():
            ax.axhline(1e3 * lev[name][k], ls=ls, color=color, label=name)
        ax.set_yscale("log")
        ax.set_xscale("symlog", linthresh=1e4)
        ax.set_xlim(left=0)
        ax.set_xlabel("training steps (linear below 10k, log above)")
        ax.set_ylabel(f"RMS {ax_name} carbody acceleration (mm/s²)")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Design {design}: learning curves, 600 km/h, seeds {list(CURVE_SEEDS)} "
                 "(deterministic policy, 30 s, ripple on)")
    fig.tight_layout()
    save_figure(fig, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--designs", default="A,B,C")
    ap.add_argument("--algos", default=",".join(_allowed("full")))
    ap.add_argument("--preview-algo", default="td3_residual_preview", help="'' for none")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--curve-every", type=int, default=0,
                    help="steps between learning-curve points (0: per algorithm, EVERY)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "runs" / "policies"))
    ap.add_argument("--results", default=str(ROOT / "results" / "learning_curves"))
    ap.add_argument("--ship", action="store_true")
    ap.add_argument("--timesteps", type=int, default=None, help="override n_timesteps (smoke)")
    ap.add_argument("--summarise-only", action="store_true",
                    help="only summarise the runs' result.json files found in --out")
    ap.add_argument("--keep-others", action="store_true",
                    help="take the runs not trained now (other algorithms or observations) "
                         "from the existing --results summary.json, so that one algorithm "
                         "can be retrained alone; a kept winner is already in policies/")
    ap.add_argument("--override", action="append", default=[], metavar="KEY=VALUE",
                    help="replace a hyperparameter of configs/agents/<algo>.yml (VALUE read "
                         "as safe YAML), repeatable: the diagnostic runs quoted in those "
                         "files' comments; not with --ship")
    args = ap.parse_args(argv)
    overrides = _overrides(args.override)
    if overrides and args.ship:
        ap.error("--override: the shipped policies are trained on the files as they are; "
                 "drop --ship")
    designs = args.designs.split(",")
    algos = [a for a in args.algos.split(",") if a]  # '' (only the preview run) is allowed
    for flag, names, obs in (("--algos", algos, "full"),
                             ("--preview-algo", [args.preview_algo] if args.preview_algo
                              else [], "full_preview")):
        allowed = _allowed(obs)
        for a in names:
            if a not in allowed:
                ap.error(f"{flag}: {a!r} is not known for observation {obs!r}; allowed: "
                         + ", ".join(allowed))
    # the long PPO runs first, so that the two workers stay busy to the end
    jobs = [(a, d, "full") for a in sorted(algos, key=lambda a: a != "ppo") for d in designs]
    if args.preview_algo:
        jobs[len(designs):len(designs)] = [(args.preview_algo, d, "full_preview")
                                           for d in designs]
    out = Path(args.out)
    # a further training seed k: its runs, results and shipped folders carry _seed<k>
    tag = f"_seed{args.seed}" if args.seed else ""
    t0 = time.perf_counter()
    if args.summarise_only:
        results = [json.loads((f / "result.json").read_text()) for f in sorted(out.glob("*"))
                   if (f / "result.json").is_file() and f.name.endswith(tag)
                   and (tag or "_seed" not in f.name)]
        results = [r for r in results if r["design"] in designs]
    else:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futs = [pool.submit(_job, a, d, o, str(out / f"{d}_{a}_{o}{tag}"),
                                args.curve_every or EVERY[a], args.seed, args.timesteps,
                                overrides)
                    for a, d, o in jobs]
            results = [f.result() for f in futs]
    wall = time.perf_counter() - t0
    if args.summarise_only:  # the runs' own wall times, as if run --jobs at a time
        wall = sum(r["wall_s"] for r in results) / args.jobs
    res_dir = Path(args.results) / (f"seed{args.seed}" if args.seed else "")
    if args.keep_others:
        results += _kept_runs(res_dir / "summary.json", designs, results, out)
    res_dir.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {"total_wall_s": wall, "jobs": args.jobs, "designs": {}}
    lines = ["# Learning curves: steps to a 50 % RMS reduction against passive", "",
             f"600 km/h, seeds {list(CURVE_SEEDS)}, deterministic policy, 30 s, ripple on; "
             f"{args.jobs} runs at a time on this machine; total {wall / 60:.1f} min"
             + (f" (the runs' wall times / {args.jobs})" if args.summarise_only else "")
             + (f" for the {sum(not r.get('kept') for r in results)} runs trained now; the "
                "runs marked 'earlier run' are kept from the previous summary (--keep-others)"
                if any(r.get("kept") for r in results) else "") + ".", "",
             "Selected policy: the run's policy chosen by `select_best`, on the curve "
             "episodes and on the same episodes on the `rough` guideway; score: the largest "
             "of its four RMS ratios to the LQR (below 1: it beats the LQR on both guideways "
             "and axes); the lowest score ships.", "",
             "| design | algorithm | observation | steps to 50 % | final RMS vert / lat "
             "(mm/s^2) | selected policy RMS vert / lat | selected policy on rough | score "
             "| wall (min) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for d in designs:
        lev = levels(d)
        rs = [r for r in results if r["design"] == d]
        plot(d, rs, lev, res_dir / f"{d}.png")
        entry: dict[str, Any] = {"levels": lev, "runs": {}}
        for r in rs:
            key = r["algo"] + ("_preview" if r["observation"] != "full" else "")
            half = steps_to_half(r["curve"], lev["passive"])
            last = r["curve"][-1]
            rough = r.get("best_rms_rough")
            sc = score(r, lev)
            entry["runs"][key] = {"steps_to_50pct": half, "wall_s": r["wall_s"],
                                  "final_rms": [last["rms_vertical"], last["rms_lateral"]],
                                  "selected_rms": list(r["best_rms"]),
                                  "selected_rms_rough": None if rough is None else list(rough),
                                  "score": sc, "selected": r["selected"], "curve": r["curve"]}
            rough_txt = ("not evaluated" if rough is None else
                         f"{1e3 * rough[0]:.3f} / {1e3 * rough[1]:.3f} ({rough[2]} ended)")
            lines.append(f"| {d} | {r['algo']} | {r['observation']} | "
                         f"{half if half is not None else 'not reached'} | "
                         f"{1e3 * last['rms_vertical']:.3f} / {1e3 * last['rms_lateral']:.3f} |"
                         f" {1e3 * r['best_rms'][0]:.3f} / {1e3 * r['best_rms'][1]:.3f}"
                         f" ({r['best_rms'][2]} ended) | {rough_txt} | "
                         f"{'-' if sc is None else f'{sc:.2f}'} | {r['wall_s'] / 60:.1f}"
                         f"{' (earlier run)' if r.get('kept') else ''} |")
        entry["design_wall_s"] = sum(r["wall_s"] for r in rs) / args.jobs
        lines.append(f"| {d} | levels | | passive {1e3 * lev['passive'][0]:.3f} / "
                     f"{1e3 * lev['passive'][1]:.3f}, skyhook {1e3 * lev['skyhook'][0]:.3f} / "
                     f"{1e3 * lev['skyhook'][1]:.3f}, LQR {1e3 * lev['lqr'][0]:.3f} / "
                     f"{1e3 * lev['lqr'][1]:.3f}, preview LQR "
                     f"{1e3 * lev['preview_lqr'][0]:.3f} / {1e3 * lev['preview_lqr'][1]:.3f}"
                     f" | | rough: passive {1e3 * lev['passive_rough'][0]:.3f} / "
                     f"{1e3 * lev['passive_rough'][1]:.3f}, LQR {1e3 * lev['lqr_rough'][0]:.3f}"
                     f" / {1e3 * lev['lqr_rough'][1]:.3f} | | | |")
        for obs, folder, key in (("full", d, "shipped"),
                                 ("full_preview", f"{d}_preview", "shipped_preview")):
            win = _winner(rs, obs, lev)
            if win is not None:
                entry[key] = win["algo"]
                if args.ship:
                    _ship_or_keep(win, ROOT / "policies" / f"{folder}{tag}")
        summary["designs"][d] = entry
    (res_dir / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    (res_dir / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


def _overrides(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs to a dict, each value read as safe YAML (``0.8``, ``lin_3e-4``)."""
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise SystemExit(f"--override: expected KEY=VALUE, got {item!r}")
        parsed = yaml.safe_load(value)
        if isinstance(parsed, str):  # YAML 1.1 reads 3e-4 (no dot) as a string
            try:
                parsed = float(parsed)
            except ValueError:
                pass
        out[key.strip()] = parsed
    return out


def _kept_runs(summary: Path, designs: list[str], trained: list[dict[str, Any]],
               runs: Path) -> list[dict[str, Any]]:
    """The runs of an earlier summary that this call did not train (``--keep-others``).

    A kept run that the summary does not give on `rough` is evaluated there now if its
    selected policy is still in ``runs``; otherwise it has no :func:`score` and is not
    shipped."""
    if not summary.is_file():
        raise SystemExit(f"--keep-others: {summary} not found")
    old = json.loads(summary.read_text())["designs"]
    done = {(r["design"], r["algo"], r["observation"]) for r in trained}
    out = []
    for d in designs:
        for key, e in old.get(d, {}).get("runs", {}).items():
            preview = key.endswith("_preview")
            algo = key.removesuffix("_preview")
            obs = "full_preview" if preview else "full"
            if (d, algo, obs) in done:
                continue
            rough = e.get("selected_rms_rough")
            best = runs / f"{d}_{algo}_{obs}" / "best"
            if rough is None and (best / "meta.json").is_file():
                rough = _evaluate_selected(best, obs)[ROUGH]
            out.append({"algo": algo, "design": d, "observation": obs, "run": None, "kept": True,
                        "wall_s": e["wall_s"], "curve": e["curve"],
                        "best_rms": tuple(e["selected_rms"]),
                        "best_rms_rough": None if rough is None else tuple(rough),
                        "selected": e["selected"]})
    return out


def score(run: dict[str, Any], lev: dict[str, Any]) -> float | None:
    """The largest of the selected policy's four RMS ratios to the LQR (vertical and
    lateral, `paper` and `rough` curve episodes): below 1, it beats the LQR on both
    guideways and both axes, which is what the benchmark's targets ask. None if the policy
    ended a curve episode or was not evaluated on `rough`."""
    rough = run.get("best_rms_rough")
    if rough is None or run["best_rms"][2] or rough[2]:
        return None
    return max(run["best_rms"][0] / lev["lqr"][0], run["best_rms"][1] / lev["lqr"][1],
               rough[0] / lev["lqr_rough"][0], rough[1] / lev["lqr_rough"][1])


def _winner(runs: list[dict[str, Any]], observation: str, lev: dict[str, Any]
            ) -> dict[str, Any] | None:
    """The run on ``observation`` with the lowest :func:`score` (None if none has one)."""
    scored = [(sc, r) for r in runs if r["observation"] == observation
              and (sc := score(r, lev)) is not None]
    return min(scored, key=lambda x: x[0])[1] if scored else None


def _ship_or_keep(win: dict[str, Any], dst: Path) -> None:
    """Copy the winner's selected policy into ``dst``; a kept run (no folder) must be the
    one already shipped there."""
    if win["run"] is not None:
        _ship(Path(win["run"]) / "best", dst)
        return
    meta = json.loads((dst / "meta.json").read_text())
    if (meta.get("algo"), "residual" in meta) != (ALGO_OF[win["algo"]],
                                                 only_on(win["algo"]) is not None):
        raise SystemExit(f"--ship: the kept winner {win['algo']} is not the policy in {dst} "
                         f"({meta.get('algo')}); retrain it")


def _ship(src: Path, dst: Path) -> None:
    """Copy a selected policy (safe format only) into ``dst``."""
    dst.mkdir(parents=True, exist_ok=True)
    for stale in dst.iterdir():
        if stale.is_file():
            stale.unlink()
    for f in ("policy.json", "policy.safetensors", "meta.json", "config.yml"):
        shutil.copyfile(src / f, dst / f)


if __name__ == "__main__":
    sys.exit(main())
