"""Fingerprint of the project's behaviour: SHA-256 hashes of what a restructuring must keep.

A refactoring that moves code but changes no behaviour prints the same lines before and
after. Hashed: observations, rewards and ends of seeded episodes (every observation mode
and design; single and vector env; active with a seeded action sequence, and passive),
the rows of a small benchmark run (classical controllers and the shipped policies),
each classical controller's gains and closed-loop actions, and the paper-claim verdicts
of short runs. Run it on two trees and compare the output (``diff``)::

    OMP_NUM_THREADS=1 CAPSULE_GYM_THREADS=1 python tools/check/fingerprint.py > before.txt
    ... restructure ...
    OMP_NUM_THREADS=1 CAPSULE_GYM_THREADS=1 python tools/check/fingerprint.py > after.txt
    diff before.txt after.txt

``--quick`` leaves out the benchmark and the claims. BLAS threads change the last bits of
the LQR designs: pin them (``OMP_NUM_THREADS=1``) on both trees. ``--env-id`` fingerprints
the episodes and the controllers' closed loops on an older id (its defaults), to compare a
tree against one from before that id's successor.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import capsule_gym  # noqa: F401  (registers the env ids)
from capsule_gym import ENV_ID
from capsule_gym.envs.sensors import OBSERVATION_MODES

DESIGNS = ("A", "B", "C")
STEPS = 60          # control steps per fingerprinted episode
N_VEC = 3           # sub-environments of the vector env
SEED = 1234
#: the env id of the episodes and closed loops (``--env-id``)
env_id = ENV_ID


def id_kwargs() -> dict[str, Any]:
    """Env arguments that give :data:`env_id`'s defaults to ``make_settings``."""
    if env_id == ENV_ID:
        return {}
    from capsule_gym.envs.versions import version_config

    return {"config": version_config(env_id, None)}


def digest(parts: Iterable[Any]) -> str:
    """SHA-256 of arrays (bytes, dtype and shape) and JSON-able values, in order."""
    h = hashlib.sha256()
    for p in parts:
        if isinstance(p, np.ndarray) or isinstance(p, np.generic):
            a = np.ascontiguousarray(p)
            h.update(str((a.dtype.str, a.shape)).encode())
            h.update(a.tobytes())
        else:
            h.update(json.dumps(p, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def single_episode(design: str, mode: str, control: str) -> str:
    env = gym.make(env_id, design=design, observation=mode, control=control,
                   duration_s=STEPS / 100.0)
    rng = np.random.default_rng(SEED)
    obs, _ = env.reset(seed=SEED)
    parts: list[Any] = [obs]
    for _ in range(STEPS):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, r, term, trunc, _ = env.step(a)
        parts += [obs, np.float64(r), bool(term), bool(trunc)]
        if term or trunc:
            break
    env.close()
    return digest(parts)


def vector_episode(design: str, mode: str, control: str) -> str:
    venv = gym.make_vec(env_id, num_envs=N_VEC, design=design, observation=mode,
                        control=control, duration_s=STEPS / 100.0)
    rng = np.random.default_rng(SEED)
    obs, _ = venv.reset(seed=SEED)
    parts: list[Any] = [obs]
    for _ in range(STEPS + 2):  # past the end: the autoreset too
        a = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
        obs, r, term, trunc, _ = venv.step(a)
        parts += [obs, np.asarray(r), np.asarray(term), np.asarray(trunc)]
    venv.close()
    return digest(parts)


def episodes() -> None:
    obs, _ = gym.make(env_id, duration_s=0.5).reset(seed=SEED)
    print(f"env default reset            {digest([obs])}")
    for mode in OBSERVATION_MODES:
        for design in DESIGNS:
            for control in ("active", "passive"):
                print(f"env {mode:16s} {design} {control:7s} single "
                      f"{single_episode(design, mode, control)} vector "
                      f"{vector_episode(design, mode, control)}")


def controllers() -> None:
    from capsule_gym.control.controllers import load_gains
    try:
        from capsule_gym.control.factory import make_controller
    except ImportError:  # the tree before the controller registry
        from capsule_gym.control.controllers import make_controller  # type: ignore
    from capsule_gym.control.evaluate import run_episodes
    from capsule_gym.envs.settings import make_settings

    modes = {"passive": "full", "skyhook": "sensors", "lqr": "full",
             "preview_lqr": "full_preview"}
    for design in DESIGNS:
        print(f"gains {design} {digest([json.dumps(str(load_gains(design)))])}")
        for name, mode in modes.items():
            kw: dict[str, Any] = {"design": design, "observation": mode,
                                  "duration_s": STEPS / 100.0, **id_kwargs()}
            if name == "passive":
                kw["control"] = "passive"
            ctl = make_controller(name, make_settings(**kw))
            arrays: list[Any] = []
            for k in ("c", "c_sec", "decay", "gains", "speeds", "lag"):
                v = getattr(ctl, k, None)
                if v is not None:  # a dataclass of gains by its fields, not its address
                    arrays.append(np.asarray(v) if isinstance(v, np.ndarray | float | int)
                                  else repr(v))
            for d in getattr(ctl, "designs", []):
                arrays += list(d)
            ms = run_episodes(ctl.act, [SEED, SEED + 1], kw, reset=ctl.reset)
            print(f"controller {name:12s} {design} gains {digest(arrays)} "
                  f"closed-loop {digest([m.as_dict() for m in ms])}")


def benchmark() -> None:
    from capsule_gym.studies.benchmark import run_benchmark
    from capsule_gym.studies.benchmark_spec import CONTROLLERS

    with tempfile.TemporaryDirectory() as tmp:
        run_benchmark(Path(tmp), designs=DESIGNS, speeds=(600.0,), n_seeds=2,
                      controllers=CONTROLLERS, duration_s=2.0, jobs=1,
                      progress=None, seeds_role="validate")
        rows = (Path(tmp) / "benchmark.csv").read_text()
    print(f"benchmark rows ({rows.count(chr(10)) - 1}) {digest([rows])}")
    for line in rows.splitlines()[1:]:
        print(f"  row {digest([line])} {','.join(line.split(',')[:5])}")


def claims() -> None:
    from capsule_gym.studies.reproduce import judge

    verdicts = judge(duration_s=4.0, slow_duration_s=4.0)
    print(f"claims {digest([v.as_dict() for v in verdicts])}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="episodes and controllers only")
    ap.add_argument("--env-id", default=ENV_ID, help="the env id (default: the current one)")
    args = ap.parse_args()
    global env_id
    env_id = args.env_id
    episodes()
    controllers()
    if not args.quick:
        benchmark()
        claims()


if __name__ == "__main__":
    main()
