"""The policy a training run ships: :func:`select_best` picks it on validation seeds.

The candidates are the final model and the checkpoints of the best evaluations, scored in
the training env on the validation seeds (role ``train``, entry ``select`` of
``configs/seeds.yaml``: :data:`VALID_SEED0` + k); :func:`selection_note` is the line a run
prints about when it evaluates and what ``best/`` will be.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..io import write_atomic, write_bytes
from .checkpoints import zip_ok
from .policy import PolicyController
from .policy_env import policy_env_kwargs, read_meta
from .policy_format import WEIGHTS_DIGEST, weights_digest
from .sb3_export import export_policy, load_sb3

#: seeds of the checkpoint selection after training (disjoint from all others)
VALID_SEED0 = 60_000


def selection_note(steps: int, eval_freq: int, select: bool) -> str:
    """The one line saying when a run of ``steps`` steps evaluates and what ``best/`` is."""
    n = steps // eval_freq
    when = ("one evaluation, at the end" if n == 1 and eval_freq == steps
            else f"an evaluation every {eval_freq:,} steps ({n} in all)")
    if not select:
        return f"{steps:,} steps, {when}; no best/ (select off)"
    if eval_freq == steps:  # its only checkpoint is the final model
        return (f"{steps:,} steps, {when}; best/ is the final model, checked on the "
                "validation seeds")
    return (f"{steps:,} steps, {when}; best/ is chosen on the validation seeds among the "
            "final model and the checkpoints of the best evaluations")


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
            if (run / m).is_file() and len(cands) <= top and zip_ok(run / m) is None:
                cands.append((f"checkpoint {t}", m,
                              f"checkpoints/model_vecnormalize_{t}_steps.pkl"))
    seeds = [VALID_SEED0 + k for k in range(episodes)]
    if duration_s is None:  # the benchmark's (the env's default) episode length
        duration_s = float(env_default("duration_s"))
    # the training env's reward (an older id's preset too): what the run maximised
    kw = policy_env_kwargs(run, as_trained=True, duration_s=duration_s)
    settings = make_settings(**kw)
    scores = []
    tmp = run / ".candidate"
    tmp.mkdir(exist_ok=True)
    # the candidates' weights are not the final ones: no digest to check them against
    (tmp / "meta.json").write_text(json.dumps({k: v for k, v in meta.items()
                                               if k != WEIGHTS_DIGEST}))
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
        "procedure": "capsule_gym.control.selection.select_best (run by capsule-gym train)",
    }
    meta[WEIGHTS_DIGEST] = weights_digest(best_dir)
    write_atomic(best_dir / "meta.json", json.dumps(meta, indent=2) + "\n")
    for f in tmp.iterdir():
        f.unlink()
    tmp.rmdir()
    return best_dir
