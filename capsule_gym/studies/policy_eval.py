"""``capsule-gym evaluate``: run one policy, print the benchmark's metrics beside passive's,
record videos.

The policy is a shipped policy's name (``A_sensors``) or folder, a training run folder (or
its ``best/``), or, with ``allow_pickle``, an SB3 ``.zip``
(:class:`~capsule_gym.control.policy.PolicyController`). It runs with the observation and
actuator settings it was trained with (:func:`~capsule_gym.control.policy.
policy_env_kwargs`) on the benchmark's cell (:func:`~.benchmark_spec.cell_env_kwargs`): by
default the nominal vehicle (``variation: none``, whatever the policy was trained on), the
``paper`` guideway at 600 km/h, the env's episode length, the coil ripple on, and the
validation seeds (below); on the benchmark's seeds its numbers are the benchmark row's.
One episode per seed, all in one batch, scored with the metrics of ``capsule-gym benchmark``
(:data:`~capsule_gym.studies.benchmark.METRICS`: mean and 95 % confidence half-width over
the episodes, in the benchmark CSV's units), beside passive's on the same seeds and the
change against it. The default seeds are the validation ones (``configs/seeds.yaml`` role
``validate``): the benchmark's verdict runs on sealed test seeds that no other command
reads, so ``evaluate`` gives the benchmark row's numbers only when given its seeds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..config import ConfigError
from ..control.controllers import Controller
from ..control.evaluate import EpisodeMetrics, run_episodes
from ..control.factory import controller_with_env, load_policy
from ..control.policy_env import policy_env_kwargs, read_meta
from ..control.policy_format import resolve_policy, shipped_policy_dir
from ..envs.sensors import information_class
from ..envs.settings import make_settings
from ..envs.variation import variation_seeds
from .benchmark_report import ci95
from .benchmark_spec import CSV_UNITS, HELD_OUT_SEED0, METRICS, cell_env_kwargs


def default_seed(variation: str = "none") -> int:
    """The first default seed of ``evaluate`` for ``variation``: the validation guideways
    (:data:`~.benchmark_spec.HELD_OUT_SEED0`, 900000) on the nominal vehicle, the
    validation vehicle draws (``variation_seeds("validation")``, 910000) on a varied one;
    never the benchmark's sealed test seeds (``configs/seeds.yaml``)."""
    if variation == "none":
        return HELD_OUT_SEED0
    return variation_seeds("validation")[0]


def evaluate(policy: str | Path, *, episodes: int = 5, seed: int | None = None,
             design: str | None = None, allow_pickle: bool = False,
             video: str | Path | None = None, speed_kmh: float = 600.0,
             irregularity: str = "paper", variation: str = "none",
             duration_s: float | None = None, coil_ripple: bool = True,
             config: Mapping[str, Any] | None = None, baseline: bool = True
             ) -> dict[str, Any]:
    """Evaluate ``policy`` on ``episodes`` seeds (``seed``, ``seed + 1``, ...) of the
    benchmark's cell (:func:`~.benchmark_spec.cell_env_kwargs`), beside passive.

    Parameters
    ----------
    policy : str or Path
        A path (policy folder, run, SB3 ``.zip``) or a shipped policy's name
        (:func:`~capsule_gym.control.policy_format.resolve_policy`).
    episodes : int
        Episodes, one per seed.
    seed : int, optional
        The first seed; None: the benchmark's (:func:`default_seed` of ``variation``).
    design : str, optional
        Must be the policy's own if given.
    speed_kmh, irregularity, variation, duration_s, coil_ripple, config
        The cell: speed (km/h), guideway preset, vehicle variation preset (``none``: the
        nominal vehicle, as the benchmark's ``paper`` and ``rough`` rows), episode length
        in s (None: the env's), coil ripple, config overrides.
    baseline : bool
        Also run passive on the same seeds and cell (``passive``, ``change_vs_passive``).
    video : str or Path, optional
        A folder; the first episode is also run in a single env with
        ``render_mode="rgb_array"`` and written there by Gymnasium's ``RecordVideo`` (needs
        moviepy).

    Returns
    -------
    dict
        ``{"policy", "design", "algo", "observation", "information", "env_kwargs",
        "episodes": [per-episode metrics], "summary": {column: {"mean", "ci95"}},
        "passive": the same summary of passive or None, "change_vs_passive": {column:
        relative change of the mean, negative = lower than passive} or None, "duration_s",
        "video": path or None}``.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"episodes: expected a positive integer, got {episodes!r}")
    path = resolve_policy(policy)
    meta = read_meta(path)
    own = meta.get("design")
    if design is not None and design != own:
        raise ConfigError(f"design: {path} was trained for design {own!r}, not {design!r}")
    cell = cell_env_kwargs(str(own), speed_kmh, irregularity, variation, duration_s,
                           coil_ripple, config)
    kw = policy_env_kwargs(path, **cell)
    settings = make_settings(**kw)
    ctl = load_policy(path, settings, allow_pickle)
    first = default_seed(variation) if seed is None else seed
    seeds = [first + k for k in range(episodes)]
    ms = run_episodes(ctl.act, seeds, kw, reset=ctl.reset)
    observation = str(kw["observation"])
    out: dict[str, Any] = {"policy": str(policy), "path": str(path), "design": own,
                           "algo": meta.get("algo", meta.get("controller")),
                           "observation": observation,
                           "information": information_class(observation),
                           "env_kwargs": {k: v for k, v in kw.items() if k != "config"},
                           "duration_s": settings.duration_s,
                           "episodes": [_row(m) for m in ms], "summary": summary(ms),
                           "passive": None, "change_vs_passive": None, "video": None}
    if baseline:  # the benchmark's passive row: the same cell and seeds
        passive, pkw = controller_with_env("passive", cell, shipped_policy_dir())
        base = summary(run_episodes(passive.act, seeds, pkw, reset=passive.reset))
        out["passive"] = base
        out["change_vs_passive"] = {col: _change(v["mean"], base[col]["mean"])
                                    for col, v in out["summary"].items()}
    if video is not None:
        out["video"] = str(record_video(ctl, kw, seeds[0], Path(video)))
    return out


def _change(value: float | None, ref: float | None) -> float | None:
    """``value / ref - 1`` (negative: lower than the reference), None where it has no
    meaning (a reference of 0, as passive's force, or a metric not computed)."""
    if value is None or ref is None or ref == 0 or not math.isfinite(value / ref):
        return None
    return value / ref - 1.0


def _row(m: EpisodeMetrics) -> dict[str, Any]:
    d = m.as_dict()
    return {"seed": m.seed, **{CSV_UNITS[k][0]: d[k] * CSV_UNITS[k][1] for k in METRICS},
            "terminated": m.terminated, "termination_reason": m.termination_reason,
            "episode_reward": m.episode_reward, "steps": m.steps,
            "not_computed": m.not_computed}


def summary(ms: Sequence[EpisodeMetrics]) -> dict[str, dict[str, float | None]]:
    """Mean and 95 % Student-t half-width (None for one episode) of each benchmark metric,
    keyed by its CSV column (unit in the name)."""
    out: dict[str, dict[str, float | None]] = {}
    for k in METRICS:
        col, scale = CSV_UNITS[k]
        mean, half = ci95([getattr(m, k) * scale for m in ms])
        out[col] = {"mean": mean, "ci95": None if math.isnan(half) else half}
    return out


def record_video(ctl: Controller, env_kwargs: Mapping[str, Any], seed: int,
                 folder: Path) -> Path:
    """Run one episode of ``ctl`` in ``gym.make("CapsuleEDS-v1", render_mode="rgb_array")``
    wrapped in Gymnasium's ``RecordVideo``; returns the folder the video is in. An empty
    ``folder`` is taken as new (Gymnasium's overwrite warning is for one holding videos)."""
    import gymnasium as gym
    from gymnasium.wrappers import RecordVideo

    from .. import ENV_ID

    env = gym.make(ENV_ID, render_mode="rgb_array", **dict(env_kwargs))
    if folder.is_dir() and not any(folder.iterdir()):
        folder.rmdir()  # RecordVideo warns of "Overwriting existing videos" on any folder
    env = RecordVideo(env, str(folder), episode_trigger=lambda k: k == 0,
                      name_prefix="evaluate", disable_logger=True)
    obs, _ = env.reset(seed=seed)
    ctl.reset(1)
    done = False
    while not done:
        obs, _, term, trunc, _ = env.step(ctl.act(obs))
        done = bool(term or trunc)
    env.close()
    return folder


def format_summary(result: Mapping[str, Any]) -> str:
    """The text ``capsule-gym evaluate`` prints: the run (policy, what it reads, cell,
    vehicle, guideway, seeds), then one line per metric with passive's beside it."""
    n = len(result["episodes"])
    ended = sum(e["terminated"] for e in result["episodes"])
    kw = result["env_kwargs"]
    variation = kw.get("variation", "none")
    vehicle = ("the nominal vehicle (variation none)" if variation == "none"
               else f"vehicles drawn per seed from variation {variation}")
    lines = [f"policy {result['policy']} ({result['algo']}, design {result['design']}, "
             f"reads {result['observation']}"
             + (", privileged: the simulator's state, which no vehicle has)"
                if result["information"] == "privileged" else ")"),
             f"{n} episode{'s' if n > 1 else ''} of {result['duration_s']:g} s at "
             f"{kw.get('speed_kmh')} km/h on guideway {kw.get('irregularity')}, "
             f"{vehicle}; seeds {result['episodes'][0]['seed']}-"
             f"{result['episodes'][-1]['seed']}",
             f"{'metric':24} {'mean':>10} {'± 95 % CI':>10}"
             + (f" {'passive':>10} {'change':>8}" if result.get("passive") else "")]
    base = result.get("passive") or {}
    change = result.get("change_vs_passive") or {}
    for col, v in result["summary"].items():
        ci = "" if v["ci95"] is None else f"{v['ci95']:10.4g}"
        line = f"{col:24} {v['mean']:10.4g} {ci:>10}"
        if col in base:
            rel = change.get(col)
            line += f" {base[col]['mean']:10.4g} " + (
                f"{100 * rel:+7.0f}%" if rel is not None else f"{'-':>8}")
        lines.append(line)
    lines.append(f"terminated early: {ended}/{n}")
    why = sorted({e["not_computed"] for e in result["episodes"] if e.get("not_computed")})
    lines += [f"not computed ({sum(e.get('not_computed') == w for e in result['episodes'])}"
              f"/{n} episodes): {w}" for w in why]
    if result["video"]:
        lines.append(f"wrote the first episode's video to {result['video']}")
    return "\n".join(lines)
