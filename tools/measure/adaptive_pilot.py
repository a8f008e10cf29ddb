"""Pilot for issue 31: can memory and reward centring / normalisation make a sensor policy,
trained on varied vehicles, ride better than ``robust_lqg`` on the validation draws?

``python tools/measure/adaptive_pilot.py --variants window12,frame1 [--timesteps 200000]
[--max-wall-min 18] [--draws 10] [--seed 0] [--out runs/adaptive_pilot]
[--results results/adaptive_pilot]``; ``--baselines`` (alone or with variants) drives the
classical rows and the shipped ``sensor_policy`` on the same episodes; ``--summarise``
writes ``summary.md`` / ``summary.json`` from the results files (paired ratios to
``robust_lqg``, the gap to the known-vehicle LQG closed).

What a variant is (all: design A, ``observation: sensors``, ``variation: realistic``, the
``paper`` guideway, 600 km/h, 4 envs, TD3 with the pre-activation penalty of
``capsule_gym.control.td3.RegularisedTD3``, as a residual at scale 0.5 on ``robust_lqg``,
the residual machinery of ``capsule_gym.control.residual``, output layer zeroed so that a
fresh policy is its base, Silver et al. 2018):

* memory (Hausknecht & Stone 2015 argue for it in partially observed control; here a
  window, the cheaper form): the actor and critic read the last ``window`` sensor frames
  (43 channels), each with the env action that preceded it, and the base's action for
  the current step (a projection of the base's Kalman estimate). A window of 12 covers the
  10 control steps in which the rear bogie reaches what the front bogie's gap sensors
  measured, at 600 km/h; ``frame1`` is the same inputs without history (the ablation);
* reward centring (Naik et al. 2024, "Reward centering"): the running mean of the reward
  (an exponential average, rate 1e-3) is subtracted, and a termination costs
  ``gamma r_mean / (1 - gamma)``, the share of the offset an ended episode loses, so that
  ending early is ranked as before; then VecNormalize's ``norm_reward`` scales it
  (``norm_obs`` as the shipped recipe).

Each variant trains once (seed ``--seed``), for ``--timesteps`` or until ``--max-wall-min``
of wall time, whichever comes first (the steps reached are recorded); the final policy
then drives the first ``--draws`` validation draws (``configs/variation.yaml``
``robust_benchmark``) and the nominal vehicle (seeds 900000-900001), 30 s episodes with
coil ripple, as the benchmark runs them. Results: ``results/adaptive_pilot/<variant>.json``
and ``baselines.json`` (written atomically). A variant whose results file exists is skipped
(an interrupted pilot resumes at the next variant; a variant interrupted mid-training starts
again); a training seed other than 0 adds ``_seed<N>`` to the file's name. Run it with one
torch thread and ``NUMBA_NUM_THREADS=1`` (set here by default).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DESIGN = "A"
SPEED_KMH = 600.0
NOMINAL_SEEDS = (900_000, 900_001)
BASELINES = ("robust_lqg", "lqg", "skyhook", "sensor_policy")
SCALE = 0.5  # the residual's share of the actuator range (the shipped sensor recipe's)


@dataclass(frozen=True)
class Variant:
    """One pilot training run: the history ``window`` (frames), the discount, whether the
    reward is centred and normalised, and the actor / critic widths."""

    window: int
    gamma: float = 0.8
    center_reward: bool = True
    net: tuple[int, ...] = (256, 256)


VARIANTS: dict[str, Variant] = {
    "window12": Variant(12),
    "frame1": Variant(1),
    "window12_g95": Variant(12, gamma=0.95),
    "window12_raw": Variant(12, center_reward=False),
}


def _threads() -> None:
    for var in ("CAPSULE_GYM_THREADS", "NUMBA_NUM_THREADS", "OMP_NUM_THREADS",
                "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def env_kwargs(variation: str) -> dict[str, Any]:
    """The env of training and evaluation (design A, sensors, `paper`, 600 km/h)."""
    return {"design": DESIGN, "speed_kmh": SPEED_KMH, "observation": "sensors",
            "irregularity": "paper", "variation": variation}


class History:
    """The last ``window`` frames ``[sensors_t, env action_(t-1)]`` of ``n`` vehicles, and
    the feature vector the agent reads: the flattened window and the base's action."""

    def __init__(self, n: int, window: int, obs_dim: int, act_dim: int = 6) -> None:
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.buf = np.zeros((n, window, obs_dim + act_dim), np.float32)

    @property
    def size(self) -> int:
        """Length of :meth:`features`' vectors."""
        return int(self.buf.shape[1] * self.buf.shape[2] + self.act_dim)

    def reset(self, obs: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Start the vehicles in ``mask`` (all if None): the window holds their first frame
        and no past action."""
        idx = np.arange(len(self.buf)) if mask is None else np.nonzero(mask)[0]
        self.buf[idx] = 0.0
        self.buf[idx, :, : self.obs_dim] = obs[idx, None, :]

    def push(self, obs: np.ndarray, action: np.ndarray) -> None:
        """The newest frame: observation ``obs`` (n, d), reached after env ``action``."""
        self.buf[:, :-1] = self.buf[:, 1:]
        self.buf[:, -1, : self.obs_dim] = obs
        self.buf[:, -1, self.obs_dim:] = action

    def features(self, base_action: np.ndarray) -> np.ndarray:
        return np.concatenate([self.buf.reshape(len(self.buf), -1), base_action], axis=1)


def make_train_env(variant: Variant, seed: int, n_envs: int = 4) -> Any:
    """The training ``VecEnv``: the env, the residual on ``robust_lqg`` with the history
    window as the agent's observation, reward centring, VecNormalize."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor, VecNormalize

    from capsule_gym.control.residual import ResidualBase, ResidualSpec, compose
    from capsule_gym.envs.sb3 import make_sb3_vec_env
    from capsule_gym.envs.settings import make_settings

    kw = env_kwargs("realistic")
    base = ResidualBase(ResidualSpec("robust_lqg", SCALE), make_settings(**kw))

    class AdaptiveVecEnv(VecEnvWrapper):
        """Residual on the base, the agent reading :class:`History`'s features; centred
        rewards (module docstring)."""

        def __init__(self, venv: Any) -> None:
            obs_dim = int(venv.observation_space.shape[0])
            self.hist = History(venv.num_envs, variant.window, obs_dim)
            space = gym.spaces.Box(-np.inf, np.inf, (self.hist.size,), np.float32)
            super().__init__(venv, observation_space=space)
            self.base_action = np.zeros((venv.num_envs, 6), np.float32)
            self.env_action = np.zeros((venv.num_envs, 6), np.float32)
            self.r_mean: float | None = None

        def reset(self) -> Any:
            obs = np.asarray(self.venv.reset())
            base.reset(self.num_envs)
            self.hist.reset(obs)
            self.base_action = base.controller.act(obs)
            return self.hist.features(self.base_action)

        def step_async(self, actions: np.ndarray) -> None:
            self.env_action = compose(self.base_action, actions, SCALE)
            self.venv.step_async(self.env_action)

        def step_wait(self) -> Any:
            obs, rew, dones, infos = self.venv.step_wait()
            obs = np.asarray(obs)
            dones = np.asarray(dones, bool)
            if dones.any():  # the finished episodes' last window, then a fresh one
                for i in np.nonzero(dones)[0]:
                    last = np.concatenate([self.hist.buf[i, 1:].reshape(-1),
                                           infos[i]["terminal_observation"],
                                           self.env_action[i], self.base_action[i]])
                    infos[i]["terminal_observation"] = last.astype(np.float32)
                base.reset(self.num_envs, dones)
            self.hist.push(obs, self.env_action)
            if dones.any():
                self.hist.reset(obs, dones)
            self.base_action = base.controller.act(obs)
            rew = np.asarray(rew, np.float64)
            if variant.center_reward:
                m = float(rew.mean()) if self.r_mean is None else self.r_mean
                self.r_mean = m + 1e-3 * (float(rew.mean()) - m)
                ended = np.array([bool(d and not inf.get("TimeLimit.truncated", False))
                                  for d, inf in zip(dones, infos, strict=True)])
                rew = rew - self.r_mean - ended * (variant.gamma * self.r_mean
                                                   / (1.0 - variant.gamma))
            return self.hist.features(self.base_action), rew.astype(np.float32), dones, infos

    venv = make_sb3_vec_env(num_envs=n_envs, **kw)
    venv.seed(seed)
    wrapped = AdaptiveVecEnv(VecMonitor(venv))
    return VecNormalize(wrapped, gamma=variant.gamma, norm_obs=True,
                        norm_reward=variant.center_reward)


class PilotPolicy:
    """A trained variant as a controller (``act`` / ``reset`` on raw sensor observations),
    for :func:`capsule_gym.control.evaluate.run_episodes`."""

    def __init__(self, model: Any, vecnorm: Any, variant: Variant, settings: Any) -> None:
        from capsule_gym.control.residual import ResidualBase, ResidualSpec

        self.model, self.vecnorm, self.variant = model, vecnorm, variant
        self.base = ResidualBase(ResidualSpec("robust_lqg", SCALE), settings)
        self.hist: History | None = None
        self.last = np.zeros((0, 6), np.float32)

    def reset(self, n: int) -> None:
        self.base.reset(n)
        self.hist = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        from capsule_gym.control.residual import compose

        obs = np.asarray(obs, np.float32)
        if self.hist is None:
            self.hist = History(len(obs), self.variant.window, obs.shape[1])
            self.hist.reset(obs)
        else:
            self.hist.push(obs, self.last)
        base_action = self.base.controller.act(obs)
        feat = self.vecnorm.normalize_obs(self.hist.features(base_action))
        agent, _ = self.model.predict(feat, deterministic=True)
        self.last = compose(base_action, agent, SCALE)
        return self.last


def stats(ms: list[Any]) -> dict[str, Any]:
    """Episodes ended, mean and worst RMS (mm/s^2) over those that ran to the end, and the
    per-seed values (NaN-free: an ended episode is listed with ``ended``)."""
    ran = [m for m in ms if not m.terminated]
    out: dict[str, Any] = {"n": len(ms), "ended": len(ms) - len(ran),
                           "per_seed": [{"seed": m.seed, "ended": m.terminated,
                                         "vertical": 1e3 * m.rms_acc_vertical,
                                         "lateral": 1e3 * m.rms_acc_lateral} for m in ms]}
    for ax in ("vertical", "lateral"):
        vals = [1e3 * getattr(m, f"rms_acc_{ax}") for m in ran]
        out[f"{ax}_mean"] = float(np.mean(vals)) if vals else None
        out[f"{ax}_worst"] = float(np.max(vals)) if vals else None
    return out


def validation_seeds(n: int) -> list[int]:
    """The first ``n`` validation draws (``configs/variation.yaml`` ``robust_benchmark``)."""
    from capsule_gym.envs.variation import variation_seeds

    seeds = variation_seeds("robust_benchmark")
    if not 1 <= n <= len(seeds):
        raise SystemExit(f"--draws: must be 1-{len(seeds)}, got {n}")
    return seeds[:n]


def run_baselines(n_draws: int) -> dict[str, Any]:
    """The classical rows and the shipped ``sensor_policy`` on the pilot's episodes."""
    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.control.factory import controller_with_env
    from capsule_gym.control.policy_format import shipped_policy_dir

    out: dict[str, Any] = {}
    for name in BASELINES:
        row: dict[str, Any] = {}
        for vehicles, seeds, var in (("varied", validation_seeds(n_draws), "realistic"),
                                     ("nominal", list(NOMINAL_SEEDS), "none")):
            kw = {**env_kwargs(var)}
            kw.pop("observation")
            ctl, ekw = controller_with_env(name, kw, shipped_policy_dir())
            row[vehicles] = stats(run_episodes(ctl.act, seeds, ekw, reset=ctl.reset))
        out[name] = row
        print(f"baseline {name}: {_cell(row['varied'])}; nominal {_cell(row['nominal'])}",
              flush=True)
    return out


def train_variant(name: str, variant: Variant, args: argparse.Namespace, tag: str
                  ) -> dict[str, Any]:
    """Train one variant (wall-time capped) into ``--out``/``tag`` and evaluate its final
    policy."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.control.residual_sb3 import zero_output_layer
    from capsule_gym.control.td3 import RegularisedTD3
    from capsule_gym.envs.settings import make_settings

    torch.set_num_threads(1)
    venv = make_train_env(variant, args.seed)
    model = RegularisedTD3(
        "MlpPolicy", venv, learning_rate=_linear_lr, buffer_size=200_000,
        batch_size=args.batch_size, gamma=variant.gamma, tau=0.005, train_freq=1,
        gradient_steps=1, learning_starts=4000, action_l2=1.0,
        action_noise=NormalActionNoise(np.zeros(6), 0.1 * np.ones(6)),
        policy_kwargs={"net_arch": list(variant.net)}, seed=args.seed, device="cpu",
        verbose=0)
    zero_output_layer(model)
    deadline = time.perf_counter() + 60.0 * args.max_wall_min

    class Budget(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % 20_000 < venv.num_envs:
                print(f"{name}: {self.num_timesteps} steps, "
                      f"{(time.perf_counter() - t0) / 60:.1f} min", flush=True)
            return time.perf_counter() < deadline

    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps, callback=Budget(), progress_bar=False)
    wall = time.perf_counter() - t0
    run = Path(args.out) / tag
    run.mkdir(parents=True, exist_ok=True)
    model.save(str(run / "model.zip"))
    venv.save(str(run / "vecnormalize.pkl"))
    venv.training = False
    result: dict[str, Any] = {"variant": name, **variant.__dict__, "net": list(variant.net),
                              "timesteps": int(model.num_timesteps),
                              "timesteps_asked": args.timesteps, "train_wall_s": wall,
                              "seed": args.seed, "batch_size": args.batch_size}
    for vehicles, seeds, var in (("varied", validation_seeds(args.draws), "realistic"),
                                 ("nominal", list(NOMINAL_SEEDS), "none")):
        kw = env_kwargs(var)
        pol = PilotPolicy(model, venv, variant, make_settings(**kw))
        result[vehicles] = stats(run_episodes(pol.act, seeds, kw, reset=pol.reset))
    print(f"{name} ({model.num_timesteps} steps, {wall / 60:.1f} min): "
          f"{_cell(result['varied'])}; nominal {_cell(result['nominal'])}", flush=True)
    return result


def _linear_lr(progress_remaining: float) -> float:
    """rl_zoo3's ``lin_3e-4``, the shipped sensor recipe's learning rate."""
    return 3e-4 * progress_remaining


def _cell(s: dict[str, Any]) -> str:
    if s["vertical_mean"] is None:
        return f"all {s['n']} ended"
    return (f"{s['vertical_mean']:.2f} / {s['lateral_mean']:.2f} (worst "
            f"{s['vertical_worst']:.2f} / {s['lateral_worst']:.2f}), {s['ended']} of "
            f"{s['n']} ended")


def _known_reference(seeds: list[int]) -> dict[str, float] | None:
    """Mean RMS (mm/s^2) of ``known_lqg`` (privileged: the LQG designed on each draw's own
    model) on ``seeds``, design A, from ``results/robustness/known_vehicle.json`` (None if
    that file lacks them)."""
    path = ROOT / "results" / "robustness" / "known_vehicle.json"
    if not path.is_file():
        return None
    eps = [e for e in json.loads(path.read_text())["episodes"]
           if e["design"] == DESIGN and e["controller"] == "known_lqg"
           and e["seed"] in seeds and not e["terminated"]]
    if sorted(e["seed"] for e in eps) != sorted(seeds):
        return None
    return {ax: float(np.mean([1e3 * e[f"rms_acc_{ax}"] for e in eps]))
            for ax in ("vertical", "lateral")}


def paired_ratio(rows: list[dict[str, Any]], ref: list[dict[str, Any]], ax: str
                 ) -> dict[str, Any]:
    """Geometric-mean ratio of ``rows`` to ``ref`` (per-seed dicts) on ``ax`` over the
    seeds both ran to the end, with a 95 % percentile bootstrap interval (2000 resamples of
    the draws, fixed generator) and the number of draws on which ``rows`` is lower."""
    by_seed = {r["seed"]: r for r in ref}
    pairs = [(r[ax], by_seed[r["seed"]][ax]) for r in rows
             if not r["ended"] and not by_seed[r["seed"]]["ended"]]
    logs = np.log([a / b for a, b in pairs])
    rng = np.random.default_rng(0)
    boot = logs[rng.integers(0, len(logs), (2000, len(logs)))].mean(axis=1)
    return {"ratio": float(np.exp(logs.mean())),
            "ci95": [float(np.exp(np.quantile(boot, 0.025))),
                     float(np.exp(np.quantile(boot, 0.975)))],
            "lower_on": int((logs < 0).sum()), "pairs": len(pairs)}


def summarise(res: Path) -> str:
    """``summary.md`` (and ``summary.json``) of the results folder ``res``: every variant
    and baseline on the varied draws and the nominal vehicle, its paired ratio to
    ``robust_lqg`` and the share of the gap to ``known_lqg`` it closes (vertical)."""
    from capsule_gym.io import write_atomic

    base = json.loads((res / "baselines.json").read_text())
    seeds = base["draws"]
    ref = base["rows"]["robust_lqg"]["varied"]
    known = _known_reference(seeds)
    rows: list[tuple[str, dict[str, Any], dict[str, Any] | None]] = [
        (name, row, None) for name, row in base["rows"].items()]
    for f in sorted(res.glob("*.json")):
        if f.stem not in ("baselines", "summary"):
            r = json.loads(f.read_text())
            rows.append((f.stem, {"varied": r["varied"], "nominal": r["nominal"]}, r))
    lines = ["# Adaptive sensor policies: pilot (issue 31)", "",
             "Written by `python tools/measure/adaptive_pilot.py --summarise`. Design A, "
             f"`paper`, {SPEED_KMH:g} km/h; varied: the validation draws {seeds[0]}-"
             f"{seeds[-1]} (`realistic`); nominal: seeds {NOMINAL_SEEDS[0]}-"
             f"{NOMINAL_SEEDS[-1]}. RMS carbody acceleration vertical / lateral, mm/s^2: "
             "mean (worst) over the draws run to the end. Ratio: paired geometric mean "
             "against `robust_lqg` on the same draws, 95 % bootstrap interval, draws "
             "lower. Gap closed: (robust_lqg - row) / (robust_lqg - known_lqg), vertical "
             "mean, for rows that end no draw"
             + (f"; known_lqg (privileged) {known['vertical']:.2f} / "
                f"{known['lateral']:.2f} on these draws "
                "(`results/robustness/known_vehicle.json`)." if known else "."),
             "", "| row | steps | train wall (min) | varied | ended | ratio vertical | "
             "ratio lateral | gap closed | nominal |", "|---|---|---|---|---|---|---|---|---|"]
    out: dict[str, Any] = {"draws": seeds, "known_lqg": known, "rows": {}}
    for name, row, r in rows:
        v = row["varied"]
        rat = {ax: paired_ratio(v["per_seed"], ref["per_seed"], ax)
               for ax in ("vertical", "lateral")}
        gap = (None if known is None or v["ended"] else
               (ref["vertical_mean"] - v["vertical_mean"])
               / (ref["vertical_mean"] - known["vertical"]))
        out["rows"][name] = {"ratio": rat, "gap_closed_vertical": gap}
        cells = [f"{x['ratio']:.2f} [{x['ci95'][0]:.2f}, {x['ci95'][1]:.2f}], "
                 f"{x['lower_on']} of {x['pairs']}" for x in rat.values()]
        vm = (f"{v['vertical_mean']:.2f} / {v['lateral_mean']:.2f} "
              f"({v['vertical_worst']:.2f} / {v['lateral_worst']:.2f})")
        nm = row["nominal"]
        steps = f"{r['timesteps']:,}" if r else "-"
        wall = f"{r['train_wall_s'] / 60:.1f}" if r else "-"
        lines.append(f"| {name} | {steps} | {wall} | {vm} | {v['ended']} of {v['n']} | "
                     f"{cells[0]} | {cells[1]} | "
                     + ("-" if gap is None else f"{100 * gap:.0f} %")
                     + f" | {nm['vertical_mean']:.2f} / {nm['lateral_mean']:.2f} |")
    text = "\n".join(lines) + "\n"
    write_atomic(res / "summary.md", text)
    write_atomic(res / "summary.json", json.dumps(out, indent=1) + "\n")
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--variants", default="", help="comma-separated: " + ", ".join(VARIANTS))
    ap.add_argument("--baselines", action="store_true",
                    help="drive " + ", ".join(BASELINES) + " on the same episodes")
    ap.add_argument("--timesteps", type=int, default=200_000)
    ap.add_argument("--max-wall-min", type=float, default=18.0)
    ap.add_argument("--batch-size", type=int, default=256)
    ap.add_argument("--draws", type=int, default=10, help="first N validation draws")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "runs" / "adaptive_pilot"))
    ap.add_argument("--results", default=str(ROOT / "results" / "adaptive_pilot"))
    ap.add_argument("--summarise", action="store_true",
                    help="only write summary.md / summary.json of the results folder")
    args = ap.parse_args(argv)
    if args.summarise:
        print(summarise(Path(args.results)), end="")
        return 0
    names = [v for v in args.variants.split(",") if v]
    for v in names:
        if v not in VARIANTS:
            ap.error(f"--variants: {v!r} is not known; allowed: " + ", ".join(VARIANTS))
    if args.timesteps <= 0:
        ap.error(f"--timesteps: must be a positive integer, got {args.timesteps}")
    if args.max_wall_min <= 0:
        ap.error(f"--max-wall-min: must be > 0, got {args.max_wall_min}")
    if not names and not args.baselines:
        ap.error("nothing to do: give --variants and / or --baselines")
    validation_seeds(args.draws)
    _threads()
    from capsule_gym.io import write_atomic

    res = Path(args.results)
    res.mkdir(parents=True, exist_ok=True)
    command = "python tools/measure/adaptive_pilot.py " + " ".join(sys.argv[1:])
    if args.baselines and not (res / "baselines.json").is_file():
        out = {"command": command, "draws": validation_seeds(args.draws),
               "nominal_seeds": list(NOMINAL_SEEDS), "rows": run_baselines(args.draws)}
        write_atomic(res / "baselines.json", json.dumps(out, indent=1) + "\n")
    for name in names:
        tag = name if args.seed == 0 else f"{name}_seed{args.seed}"
        path = res / f"{tag}.json"
        if path.is_file():
            print(f"{name}: {path} exists, skipped", flush=True)
            continue
        result = train_variant(name, VARIANTS[name], args, tag)
        result["command"] = command
        write_atomic(path, json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
