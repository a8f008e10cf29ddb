"""``capsule-gym evaluate``: run one policy, print the benchmark's metrics, record videos.

The policy is a shipped policy folder, a training run folder (or its ``best/``), or, with
``allow_pickle``, an SB3 ``.zip`` (:class:`~capsule_gym.control.policy.PolicyController`).
It runs with the settings it was trained with (:func:`~capsule_gym.control.policy.
policy_env_kwargs`) on the scenario given (speed, guideway, duration, config), one episode
per seed, all in one batch, and is scored with the metrics of ``capsule-gym benchmark``
(:data:`~capsule_gym.studies.benchmark.METRICS`: mean and 95 % confidence half-width over
the episodes, in the benchmark CSV's units). The default seeds are the validation guideways
(``configs/seeds.yaml`` role ``validate``): the benchmark's verdict runs on sealed test seeds
that no other command reads, so its table and ``evaluate`` agree only when given the same
seeds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..config import ConfigError
from ..control.evaluate import EpisodeMetrics, run_episodes
from ..control.policy import PolicyController, policy_env_kwargs, read_meta
from ..envs.settings import make_settings
from .benchmark import CSV_UNITS, HELD_OUT_SEED0, METRICS, ci95


def evaluate(policy: str | Path, *, episodes: int = 5, seed: int = HELD_OUT_SEED0,
             design: str | None = None, allow_pickle: bool = False,
             video: str | Path | None = None, **scenario: Any) -> dict[str, Any]:
    """Evaluate ``policy`` on ``episodes`` seeds (``seed``, ``seed + 1``, ...).

    ``scenario``: env arguments on top of the policy's own (``speed_kmh``, ``irregularity``,
    ``duration_s``, ``coil_ripple``, ``config``). ``design`` must be the policy's own if
    given. ``video``: a folder; the first episode is also run in a single env with
    ``render_mode="rgb_array"`` and written there by Gymnasium's ``RecordVideo`` (needs
    moviepy). Returns ``{"policy", "design", "env_kwargs", "episodes": [per-episode
    metrics], "summary": {column: {"mean", "ci95"}}, "duration_s", "video": path or None}``.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ConfigError(f"episodes: expected a positive integer, got {episodes!r}")
    path = Path(policy)
    if not path.exists():
        raise ConfigError(f"policy: {path}: no such file or folder; allowed: a policy folder "
                          "(policies/A, a training run) or an SB3 .zip (with --allow-pickle)")
    meta = read_meta(path)
    own = meta.get("design")
    if design is not None and design != own:
        raise ConfigError(f"design: {path} was trained for design {own!r}, not {design!r}")
    kw = policy_env_kwargs(path, **scenario)
    settings = make_settings(**kw)
    ctl = PolicyController(path, settings, allow_pickle=allow_pickle)
    seeds = [seed + k for k in range(episodes)]
    ms = run_episodes(ctl.act, seeds, kw, reset=ctl.reset)
    out: dict[str, Any] = {"policy": str(path), "design": own, "algo": meta.get("algo"),
                           "env_kwargs": {k: v for k, v in kw.items() if k != "config"},
                           "duration_s": settings.duration_s,
                           "episodes": [_row(m) for m in ms], "summary": summary(ms),
                           "video": None}
    if video is not None:
        out["video"] = str(record_video(ctl, kw, seeds[0], Path(video)))
    return out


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


def record_video(ctl: PolicyController, env_kwargs: Mapping[str, Any], seed: int,
                 folder: Path) -> Path:
    """Run one episode of ``ctl`` in ``gym.make("CapsuleEDS-v1", render_mode="rgb_array")``
    wrapped in Gymnasium's ``RecordVideo``; returns the folder the video is in."""
    import gymnasium as gym
    from gymnasium.wrappers import RecordVideo

    from .. import ENV_ID

    env = gym.make(ENV_ID, render_mode="rgb_array", **dict(env_kwargs))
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
    """The text ``capsule-gym evaluate`` prints: the run, then one line per metric."""
    n = len(result["episodes"])
    ended = sum(e["terminated"] for e in result["episodes"])
    kw = result["env_kwargs"]
    lines = [f"policy {result['policy']} ({result['algo']}, design {result['design']}), "
             f"{n} episode{'s' if n > 1 else ''} of {result['duration_s']:g} s at "
             f"{kw.get('speed_kmh', 'the default')} km/h, guideway "
             f"{kw.get('irregularity', 'default')}; seeds "
             f"{result['episodes'][0]['seed']}-{result['episodes'][-1]['seed']}",
             f"{'metric':24} {'mean':>10} {'± 95 % CI':>10}"]
    for col, v in result["summary"].items():
        ci = "" if v["ci95"] is None else f"{v['ci95']:10.4g}"
        lines.append(f"{col:24} {v['mean']:10.4g} {ci:>10}")
    lines.append(f"terminated early: {ended}/{n}")
    why = sorted({e["not_computed"] for e in result["episodes"] if e.get("not_computed")})
    lines += [f"not computed ({sum(e.get('not_computed') == w for e in result['episodes'])}"
              f"/{n} episodes): {w}" for w in why]
    if result["video"]:
        lines.append(f"wrote the first episode's video to {result['video']}")
    return "\n".join(lines)
