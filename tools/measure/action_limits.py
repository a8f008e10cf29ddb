"""Could a limit on the action keep SB3's library defaults from ending episodes? The
forces the controllers use against the forces that end episodes.

``python tools/measure/action_limits.py [--design A]
[--out results/library_defaults/action_limits.json]``

Two measurements on design A at 600 km/h (seed 11, coil ripple off, 10 s, the env's
defaults otherwise), written to ``--out`` (JSON) and printed as a table:

* **what the controllers use** (the validation seeds 900000-900001, configs/seeds.yaml,
  30 s, both benchmark guideways): the peak applied force and the 99th percentile and peak
  of its slew rate (kN/s, the change of ``info["actuator_force_N"]`` per control interval);
* **what ends an episode**: the adversaries of ``tests/envs/test_task.py`` (constant
  full-scale biases, 4 s ramps and stroke pumping on every actuator pattern) run through a
  rate limit (the action a force target that the command follows at at most R kN/s:
  ``library_defaults.slew_step``, the rule of its ``SlewLimit``) for several R, and with a
  smaller force limit (``actuator.*_force_max_kN``) for several F_max: which of them end
  their episode, when.

A limit that kept the defaults' exploration and their bound-seeking actors from ending
episodes, while the task kept its controllers, would have to stop the adversaries at a
rate or force that the controllers stay below.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("CAPSULE_GYM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from adversaries import adversaries as adversary_policies  # noqa: E402
from adversaries import adversary_actions  # noqa: E402
from library_defaults import slew_step  # noqa: E402

from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv  # noqa: E402

SLEWS_KN_S = (None, 10.0, 2.5, 1.0)
FORCE_MAX_KN = (0.3, 0.2, 0.15, 0.1)
CONTROLLERS = ("skyhook", "lqr", "policy", "sensor_policy")


def adversaries(design: str, slew_kN_s: float | None, fmax_kN: float | None,
                duration_s: float = 10.0) -> list[dict[str, Any]]:
    """The adversaries that end their episode: name, time (s), reason."""
    advs = adversary_policies(int(round(duration_s * 100)), 100.0)
    n = 1 + len(advs)
    cfg = ({} if fmax_kN is None else
           {"env": {"actuator": {"vertical_force_max_kN": fmax_kN,
                                 "lateral_force_max_kN": fmax_kN}}})
    venv = CapsuleEDSVectorEnv(num_envs=n, design=design, speed_kmh=600.0,
                               duration_s=duration_s, coil_ripple=False, config=cfg)
    venv.reset(seed=[11] * n)
    hz = venv.settings.control_hz
    step_max = np.full(6, 2.0) if slew_kN_s is None else slew_step(slew_kN_s, venv.settings)
    cmd = np.zeros((n, 6))
    strokes = [np.zeros((n, 6)), np.zeros((n, 6))]
    ended: dict[int, tuple[float, str]] = {}
    for k in range(venv.batch.steps_per_episode):
        a = adversary_actions(advs, k, strokes[-1] - strokes[-2])
        cmd = cmd + np.clip(a - cmd, -step_max, step_max)
        _, _, te, tr, info = venv.step(cmd.astype(np.float32))
        strokes = [strokes[-1], np.asarray(info["secondary_stroke_m"]).copy()]
        for i in map(int, np.nonzero(te)[0]):
            ended.setdefault(i, ((k + 1) / hz, str(info["termination_reason"][i])))
        if all(i in ended for i in range(n)) or tr.all():
            break
    venv.close()
    names = ["passive"] + [nm for nm, *_ in advs]
    return [{"name": names[i], "time_s": t, "reason": r} for i, (t, r) in sorted(ended.items())]


def controller_use(design: str) -> list[dict[str, Any]]:
    """Peak force and slew rate of the controllers on the validation seeds."""
    from capsule_gym.control.factory import controller_with_env
    from capsule_gym.control.policy_format import shipped_policy_dir
    from capsule_gym.studies.benchmark_spec import HELD_OUT_SEED0

    out = []
    for irr in ("paper", "german-low"):
        for name in CONTROLLERS:
            kw0 = {"design": design, "speed_kmh": 600.0, "irregularity": irr,
                   "variation": "none"}  # a policy would otherwise take its training draws
            ctl, kw = controller_with_env(name, kw0, shipped_policy_dir())
            venv = CapsuleEDSVectorEnv(num_envs=2, **kw)
            obs, _ = venv.reset(seed=[HELD_OUT_SEED0, HELD_OUT_SEED0 + 1])
            ctl.reset(2)
            forces = []
            for _ in range(venv.batch.steps_per_episode):
                obs, _, _, _, info = venv.step(ctl.act(obs))
                forces.append(np.asarray(info["actuator_force_N"]).copy())
            venv.close()
            f = np.array(forces) / 1e3
            slew = np.abs(np.diff(f, axis=0)) * venv.settings.control_hz
            out.append({"controller": name, "irregularity": irr,
                        "peak_force_kN": float(np.abs(f).max()),
                        "slew_p99_kN_s": float(np.percentile(slew, 99)),
                        "slew_max_kN_s": float(slew.max())})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--design", default="A", choices=("A", "B", "C"))
    ap.add_argument("--out", default=str(ROOT / "results" / "library_defaults"
                                         / "action_limits.json"))
    args = ap.parse_args(argv)
    res: dict[str, Any] = {
        "command": " ".join(["python", "tools/measure/action_limits.py", *(argv or sys.argv[1:])]),
        "design": args.design, "controllers": controller_use(args.design),
        "rate_limit": [{"slew_kN_s": s, "ended": adversaries(args.design, s, None)}
                       for s in SLEWS_KN_S],
        "force_limit": [{"force_max_kN": f, "ended": adversaries(args.design, None, f)}
                        for f in FORCE_MAX_KN]}
    from capsule_gym.io import write_atomic

    write_atomic(Path(args.out), json.dumps(res, indent=1) + "\n")
    print("| controller | guideway | peak force kN | slew p99 kN/s | slew max kN/s |")
    print("|---|---|---|---|---|")
    for c in res["controllers"]:
        print(f"| {c['controller']} | {c['irregularity']} | {c['peak_force_kN']:.3f} | "
              f"{c['slew_p99_kN_s']:.2f} | {c['slew_max_kN_s']:.2f} |")
    print()
    print("| limit | adversaries ended | first end (s) |")
    print("|---|---|---|")
    for r in res["rate_limit"]:
        lim = "none (the 10 Hz actuator)" if r["slew_kN_s"] is None else f"{r['slew_kN_s']} kN/s"
        first = min((e["time_s"] for e in r["ended"]), default=None)
        print(f"| slew {lim} | {len(r['ended'])} | {first} |")
    for r in res["force_limit"]:
        first = min((e["time_s"] for e in r["ended"]), default=None)
        print(f"| F_max {r['force_max_kN']} kN | {len(r['ended'])} | {first} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
