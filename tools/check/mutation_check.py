"""Curated mutation check: does the test suite catch real, physically meaningful bugs?

Each mutant below is one small change a developer could plausibly make (a sign, a factor,
a wrong weighting, an off-by-one). For each, the repository is copied to a temporary
folder (without .venv, .git, runs and caches), the change is applied to the COPY by replacing an
exact source snippet, and the suite runs on the copy with the repository's own Python:

1. the test files most likely to catch the mutant first (``pytest -x -q``), so a killed
   mutant stops early;
2. if they all pass, the rest of the default suite (``tests/``, without ``test_lint.py``:
   a mutant must be caught by a behaviour test, not by the linter).

A mutant survives only if the whole default suite passes on it. ``PYTHONPATH`` points at
the copy and every mutant checks that the module it changed is imported from the copy and
carries the change; ``NUMBA_CACHE_DIR`` points into the temporary folder (one cache per
mutant of a numba-compiled module), so a mutated core is really compiled.

If the exact snippet of a mutant is no longer in the source (the code moved on), the
mutant is reported as "mutation not applicable" and the check fails: update the snippet.

Usage::

    .venv/bin/python tools/check/mutation_check.py --out results/mutation_check
    .venv/bin/python tools/check/mutation_check.py --only core-csv-sign,wb-gain --out out/mutants
    .venv/bin/python tools/check/mutation_check.py --list

Writes ``<out>/mutation_check.json`` and ``<out>/mutation_check.md`` (atomically) and
prints the table: mutant -> killed by which test (or survived). Exit status 0 when every
applicable mutant is killed (or listed as equivalent) and none is inapplicable.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
NUMBA_MODULES = ("capsule_gym/physics/core.py", "capsule_gym/physics/eds.py")
IGNORE = shutil.ignore_patterns(".venv", ".git", "runs", "__pycache__", "*.egg-info",
                                ".mypy_cache", ".ruff_cache", ".pytest_cache", "*.nbi", "*.nbc")


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str
    old: str
    new: str
    why: str
    tests: tuple[str, ...]  # test files / node ids most likely to kill it, tried first
    equivalent: str = ""    # non-empty: why the mutant cannot change behaviour (not run)


CORE = "capsule_gym/physics/core.py"
MODEL = "capsule_gym/physics/model.py"
COMFORT = "capsule_gym/comfort.py"
RIDE = "capsule_gym/ride_indices.py"
ENGINE = "capsule_gym/envs/engine.py"
SENSORS = "capsule_gym/envs/sensors.py"
TASK = "capsule_gym/envs/task.py"
ENVPY = "capsule_gym/envs/env.py"
CTRL = "capsule_gym/control/controllers.py"
EVAL = "capsule_gym/control/evaluate.py"
BENCH = "capsule_gym/studies/benchmark_report.py"
BSTATS = "capsule_gym/studies/benchmark_stats.py"
BVERD = "capsule_gym/studies/benchmark_verdicts.py"
T_BSTATS = "tests/studies/test_benchmark_stats.py"
T_BENCH = "tests/studies/test_benchmark.py"
SB3 = "capsule_gym/envs/sb3.py"
TD3 = "capsule_gym/control/td3.py"
RESID = "capsule_gym/control/residual.py"
RESID_SB3 = "capsule_gym/control/residual_sb3.py"
POLICY = "capsule_gym/control/policy.py"

T_INV = "tests/physics/test_invariants.py"
T_ENVX = "tests/envs/test_env.py"
T_ENV = "tests/envs/test_env.py"
T_DYN = "tests/physics/test_dynamics.py"
T_W = "tests/physics/test_weighting_vectors.py"
T_COMF = "tests/physics/test_comfort.py"
T_MET = "tests/control/test_metrics.py"
T_CTRLX = "tests/control/test_controllers.py"
T_CTRL = "tests/control/test_controllers.py"

MUTANTS: tuple[Mutant, ...] = (
    # ---------------------------------------------------------------- physics: core
    Mutant("core-csv-sign", CORE, "fv = -ksv * dz - csv * dzd + f_act",
           "fv = -ksv * dz + csv * dzd + f_act",
           "secondary vertical damping pumps energy in", (T_INV,)),
    Mutant("core-bogie-roll-hb", CORE, "ds[NQ + RF + b] += hb * fl - mr_b",
           "ds[NQ + RF + b] += -hb * fl - mr_b",
           "sign of the secondary lateral force's roll moment on the bogie", (T_INV,)),
    Mutant("core-carbody-roll-hc", CORE, "m_rc += mr_b - hc * fl", "m_rc += mr_b + hc * fl",
           "sign of the secondary lateral force's roll moment on the carbody", (T_INV,)),
    Mutant("core-carbody-pitch", CORE, "m_pc -= xb * fz_b", "m_pc += xb * fz_b",
           "pitch moment of the secondary vertical forces on the carbody", (T_INV,)),
    Mutant("core-carbody-yaw", CORE, "m_wc += xb * fl", "m_wc -= xb * fl",
           "yaw moment of the secondary lateral forces on the carbody", (T_INV,)),
    Mutant("core-magnet-pitch", CORE, "m_pitch -= xm * fz", "m_pitch += xm * fz",
           "pitch moment of the magnet forces on the bogie", (T_INV,)),
    Mutant("core-magnet-yaw", CORE, "m_yaw += xm * fy_pair", "m_yaw -= xm * fy_pair",
           "yaw moment of the guidance forces on the bogie", (T_INV,)),
    Mutant("core-magnet-roll", CORE, "m_roll += sg * bm * fz", "m_roll -= sg * bm * fz",
           "roll moment of the left/right levitation forces on the bogie", (T_INV,)),
    Mutant("core-magnet-height-arm", CORE, "m_roll -= hm * fy_pair", "m_roll += hm * fy_pair",
           "roll arm of the guidance force at the magnet height", (T_INV,)),
    Mutant("core-gap-yaw-kinematics", CORE, "y_rel = yb + xm * wb - hm * rb - e[j, 2]",
           "y_rel = yb - xm * wb - hm * rb - e[j, 2]",
           "lateral magnet gap ignores the documented yaw kinematics dy = yaw * x", (T_INV,)),
    Mutant("core-primary-damping-sign", CORE, "fz = -kl * (z_rel + zoff) - cz * z_reld",
           "fz = -kl * (z_rel + zoff) + cz * z_reld",
           "EDS vertical magnetic damping of the wrong sign", (T_INV,)),
    Mutant("core-guidance-damping-sign", CORE, "fy = -kg * y_rel - cy * y_reld",
           "fy = -kg * y_rel + cy * y_reld",
           "EDS lateral magnetic damping of the wrong sign", (T_INV,)),
    Mutant("core-secondary-roll-bogie", CORE,
           "- (s[ZF + b] + sg * bs * rb)\n", "- (s[ZF + b] - sg * bs * rb)\n",
           "bogie roll enters the vertical secondary stroke with the wrong side", (T_INV,)),
    Mutant("core-lateral-stroke-yaw", CORE,
           "dy = (yc + xb * wc - hc * rc) - (s[YF + b] - hb * rb)",
           "dy = (yc - xb * wc - hc * rc) - (s[YF + b] - hb * rb)",
           "carbody yaw enters the lateral secondary stroke with the wrong sign", (T_INV,)),
    Mutant("core-ripple-phase-sign", CORE, "e[j, 4] = st * p[P_CPH + j] + ct * p[P_SPH + j]",
           "e[j, 4] = st * p[P_CPH + j] - ct * p[P_SPH + j]",
           "coil-ripple phase of each magnet with the wrong sign", (T_INV,)),
    Mutant("core-actuator-lag", CORE, "ds[30 + k] = (u[k] - s[30 + k]) * inv_tau",
           "ds[30 + k] = (u[k] - s[30 + k]) * inv_tau * 0.5",
           "actuator lag at half the configured bandwidth", (T_ENV, T_MET)),
    Mutant("core-no-rollback", CORE, "s[q] = prev[q]  # leave the last finite state",
           "s[q] = s[q]  # leave the last finite state",
           "non-finite state not rolled back", (T_ENVX, T_DYN)),
    Mutant("core-msq-lateral-on-bogie", CORE, "ac[1] = k1[NQ + YC]", "ac[1] = k1[NQ + YF]",
           "lateral comfort integrated on the front bogie instead of the carbody", (T_ENVX,)),
    Mutant("core-sense-stroke-yaw", CORE,
           "stroke_l[i, b] = ((s[YC] + xb * s[WC] - p[P_HC] * s[RC])",
           "stroke_l[i, b] = ((s[YC] - xb * s[WC] - p[P_HC] * s[RC])",
           "sensed lateral stroke with the wrong yaw sign", (T_ENVX,)),
    Mutant("core-sense-gap-guideway", CORE,
           "gap_y[i, j] = s[YF + b] + xm * s[WF + b] - hm * s[RF + b] - e[j, 2]",
           "gap_y[i, j] = s[YF + b] + xm * s[WF + b] - hm * s[RF + b] + e[j, 2]",
           "sensed lateral magnet gap adds the guideway alignment instead of subtracting",
           (T_ENVX,)),
    # ---------------------------------------------------------------- physics: model
    Mutant("model-ripple-frequency-half", MODEL,
           "p[core.P_WRIP] = 2.0 * math.pi * v / des.pole_pitch_m",
           "p[core.P_WRIP] = math.pi * v / des.pole_pitch_m",
           "coil-ripple frequency halved (Eq. 3)", (T_INV,)),
    Mutant("model-rear-magnets-mirrored", MODEL, "return np.concatenate([lh + xm, -lh + xm])",
           "return np.concatenate([lh + xm, -lh - xm])",
           "rear bogie's magnets mirrored along the track", (T_INV,)),
    Mutant("model-rear-delay", MODEL, "lh = 0.5 * cfg.vehicle.bogie_spacing_m\n    xm",
           "lh = 0.45 * cfg.vehicle.bogie_spacing_m\n    xm",
           "front/rear guideway delay 10 % short", (T_INV, T_DYN)),
    Mutant("model-ksv-not-split", MODEL,
           "p[core.P_KSV] = 0.5 * veh.secondary_vertical_stiffness_N_m",
           "p[core.P_KSV] = 1.0 * veh.secondary_vertical_stiffness_N_m",
           "Table 10's per-bogie k_sv used for each side's unit (doubled)", (T_INV,)),
    Mutant("model-primary-damping", MODEL,
           "p[core.P_CZ] = 2 * veh.primary_damping_ratio_vertical * math.sqrt(",
           "p[core.P_CZ] = 0.2 * veh.primary_damping_ratio_vertical * math.sqrt(",
           "primary vertical damping 10x below its documented damping ratio", (T_INV, T_DYN)),
    # ---------------------------------------------------------------- comfort
    Mutant("wb-gain", COMFORT, "0.55, 2.5, 0.9, 4.0, 0.95, 1.024)",
           "0.55, 2.5, 0.9, 4.0, 0.95, 1.0)", "Wb gain 1.024 -> 1.0", (T_W,)),
    Mutant("wb-f4", COMFORT, "16.0, 16.0, 0.55,", "16.0, 12.0, 0.55,", "Wb f4 16 -> 12 Hz",
           (T_W,)),
    Mutant("wb-q4", COMFORT, "16.0, 16.0, 0.55,", "16.0, 16.0, 0.65,", "Wb Q4 0.55 -> 0.65",
           (T_W,)),
    Mutant("wc-f3-f4", COMFORT, "100.0, 8.0, 8.0, 0.63,", "100.0, 7.0, 7.0, 0.63,",
           "Wc f3, f4 8 -> 7 Hz", (T_W,)),
    Mutant("wk-q4", COMFORT, "12.5, 12.5, 0.63,", "12.5, 12.5, 0.68,", "Wk Q4 0.63 -> 0.68",
           (T_W, T_COMF)),
    Mutant("wd-f1", COMFORT, '"Wd": _WeightingParams(0.4,', '"Wd": _WeightingParams(0.5,',
           "Wd high-pass corner 0.4 -> 0.5 Hz", (T_W,)),
    Mutant("sperling-lateral-factor", RIDE, "b = 1.25 * b", "b = 1.0 * b",
           "Sperling B_y = B_z instead of 1.25 B_z", (T_COMF,)),
    Mutant("en12299-vertical-weighting", RIDE, '(z, "Wb"))', '(z, "Wk"))',
           "EN 12299 N_MV weights vertical with Wk instead of Wb", (T_COMF,)),
    Mutant("en12299-factor", RIDE, "return 6.0 * math.sqrt(sum(v * v for v in p95))",
           "return 5.0 * math.sqrt(sum(v * v for v in p95))", "EN 12299 N_MV factor 6 -> 5",
           (T_COMF,)),
    Mutant("streaming-recursion", COMFORT, "zi[i, :, 0] = b1 * cur - a1 * out + z1",
           "zi[i, :, 0] = b1 * cur + a1 * out + z1",
           "streaming weighting recursion sign", (T_COMF, T_ENVX)),
    # ---------------------------------------------------------------- env
    Mutant("env-iso-vertical-wd", TASK,
           'self.wk = StreamingWeighting("Wk", control_hz',
           'self.wk = StreamingWeighting("Wd", control_hz',
           "ISO-weighted reward uses Wd for vertical", (T_ENVX,)),
    Mutant("env-iso-no-reset", TASK, "self.wk.reset(idx)", "self.wk.reset(idx[:0])",
           "ISO reward's vertical filter not reset with the episode", (T_ENVX,)),
    Mutant("env-comfort-no-lateral", TASK,
           "+ rew.lateral_weight * rew.comfort_of(ms_l))",
           "+ 0.0 * rew.comfort_of(ms_l))",
           "comfort reward drops the lateral term", (T_ENVX,)),
    Mutant("env-floor-point-roll", "capsule_gym/physics/linear.py",
           "lat = np.stack([np.zeros(k), np.ones(k), -pts[:, 2], np.zeros(k), pts[:, 0]], axis=1)",
           "lat = np.stack([np.zeros(k), np.ones(k), pts[:, 2], np.zeros(k), pts[:, 0]], axis=1)",
           "carbody point lateral acceleration with the wrong roll arm sign", (T_ENVX,)),
    Mutant("env-offset-missing", TASK, "offset = np.ones(self.n)",
           "offset = np.zeros(self.n)", "offset formulation without its offset 1",
           (T_ENVX,)),
    Mutant("env-cost-bound-no-stroke", TASK,
           "+ self.force_weight + self.stroke_weight + self.gap_weight)",
           "+ self.force_weight + self.gap_weight)",
           "C_max misses the stroke term (rewards can go negative)", (T_ENVX,)),
    Mutant("env-gap-penalty-off", TASK,
           "gap_pen = -rew.gap_weight * rew.stroke_cost(",
           "gap_pen = -0.0 * rew.stroke_cost(",
           "the magnet-gap term ignores its weight", ("tests/envs/test_env.py",)),
    Mutant("env-comfort-uncapped", TASK,
           "x = np.minimum(np.maximum(x, 0.0), cap)", "x = np.maximum(x, 0.0)",
           "comfort cost not capped at a_max", (T_ENVX,)),
    Mutant("env-not-normalised", TASK, "stroke_pen /= bound\n", "stroke_pen /= 1.0\n",
           "stroke penalty not divided by C_max like the other terms", (T_ENVX,)),
    Mutant("env-clip-2", ENGINE, "clipped = np.clip(a, -1.0, 1.0)",
           "clipped = np.clip(a, -2.0, 2.0)", "actions clipped at +-2 instead of +-1",
           (T_ENVX,)),
    Mutant("env-stroke-penalty-no-lateral", TASK,
           "np.square(sl / lim.stroke_lateral_m).max(1)))",
           "0.0 * np.square(sl / lim.stroke_lateral_m).max(1)))",
           "stroke penalty drops the lateral strokes", (T_ENVX,)),
    Mutant("env-lateral-gap-limit", TASK,
           "(np.abs(y_gap).max(axis=1) > lim.magnet_lateral_m, 2)",
           "(np.abs(y_gap).max(axis=1) > lim.magnet_vertical_m, 2)",
           "lateral gap checked against the vertical limit", (T_ENVX,)),
    Mutant("env-accelerometer-pitch", "capsule_gym/physics/linear.py",
           "vert = np.stack([np.ones(k), np.zeros(k), pts[:, 1], -pts[:, 0], np.zeros(k)], axis=1)",
           "vert = np.stack([np.ones(k), np.zeros(k), pts[:, 1], pts[:, 0], np.zeros(k)], axis=1)",
           "pitch sign of a carbody point's vertical acceleration (accelerometers, floor points)",
           (T_CTRLX, T_ENVX, T_CTRL)),
    Mutant("env-accelerometer-noise", SENSORS,
           'accel += (dv["accelerometer_noise_m_s2"][:, None]',
           'accel += (0.5 * dv["accelerometer_noise_m_s2"][:, None]',
           "accelerometer noise half its configured sigma", (T_ENVX,)),
    Mutant("env-reset-speed-ignored", ENGINE, 'if "speed_kmh" in opts:',
           'if "speed_kmh" in opts and False:', "reset(options={'speed_kmh'}) ignored",
           (T_ENVX,)),
    Mutant("env-truncate-late", TASK,
           "truncated = ~terminated & (step_count >= self.episode_steps)",
           "truncated = ~terminated & (step_count > self.episode_steps)",
           "truncation one step late", (T_ENV, T_ENVX)),
    Mutant("env-step-after-end", ENVPY, "if self.batch.needs_reset[0]:", "if False:",
           "step after the end of an episode does not raise", (T_ENVX,)),
    Mutant("vector-same-seed", "capsule_gym/envs/vector_env.py",
           "seeds = [int(seed) + i for i in range(self.num_envs)]",
           "seeds = [int(seed) for i in range(self.num_envs)]",
           "every sub-env of the vector env gets the same seed", (T_ENVX, T_ENV)),
    Mutant("sb3-timelimit", SB3,
           'infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])',
           'infos[i]["TimeLimit.truncated"] = bool(term[i])',
           "SB3 adapter's TimeLimit.truncated flags terminations", ("tests/envs/test_sb3.py",)),
    # ---------------------------------------------------------------- controllers
    Mutant("skyhook-sign", "capsule_gym/control/skyhook.py", "f = self.c_sec * rel - self.c * v",
           "f = self.c_sec * rel + self.c * v", "anti-skyhook (sign of the sky damper)",
           (T_CTRLX, T_CTRL)),
    Mutant("skyhook-cancel-sign", "capsule_gym/control/skyhook.py",
           "f = self.c_sec * rel - self.c * v",
           "f = -self.c_sec * rel - self.c * v",
           "skyhook adds the passive damper instead of cancelling it", (T_CTRLX, T_CTRL)),
    Mutant("skyhook-highpass", "capsule_gym/control/skyhook.py",
           "self.decay = math.exp(-2 * math.pi * gains.highpass_hz * self.g.dt)",
           "self.decay = math.exp(-2 * math.pi * gains.highpass_hz * self.g.dt * 10)",
           "skyhook velocity integrator leaks at 10x its high-pass corner", (T_CTRLX,)),
    Mutant("skyhook-complementary-single-zero", "capsule_gym/control/skyhook.py",
           "low[-1], low[-2] = w ** order, order * w ** (order - 1)",
           "low[-1], low[-2] = w ** order, (order - 1) * w ** (order - 1)",
           "complementary filter whose accelerometer branch has one zero at s = 0 (a bias "
           "leaves a steady error)", (T_CTRLX,)),
    Mutant("kalman-bias-sign", "capsule_gym/control/estimation.py",
           "c[:, bias_at[field]] += np.eye(c.shape[0])",
           "c[:, bias_at[field]] -= np.eye(c.shape[0])",
           "sensor-bias states enter the measurements with the wrong sign",
           ("tests/control/test_estimation.py",)),
    Mutant("mpc-no-terminal-cost", "capsule_gym/control/mpc.py",
           "term[:nz, :nz], term[:nz, nz:], term[nz:, :nz] = pxx, pxw, pxw.T",
           "term[:nz, :nz], term[:nz, nz:], term[nz:, :nz] = 0 * pxx, pxw, pxw.T",
           "MPC without the Riccati terminal cost (no longer the LQG where nothing is active)",
           ("tests/control/test_mpc.py",)),
    Mutant("mpc-stroke-margin-sign", "capsule_gym/control/mpc.py",
           "np.full(4, lim.stroke_vertical_m * (1.0 - mpc.stroke_margin)),",
           "np.full(4, lim.stroke_vertical_m * (1.0 + mpc.stroke_margin)),",
           "MPC's vertical stroke constraint outside the limit instead of inside it",
           ("tests/control/test_mpc.py",)),
    Mutant("lqg-guideway-relative-sign", "capsule_gym/control/lqg.py",
           "t -= np.outer(shift, mean_row)", "t += np.outer(shift, mean_row)",
           "guideway-relative gain adds the guideway mean instead of removing it",
           ("tests/control/test_lqg.py",)),
    Mutant("known-lqg-nominal-actuator", "capsule_gym/control/lqg.py",
           "bandwidth_hz=float(draw.actuator_bandwidth_hz))",
           "bandwidth_hz=envp.actuator.bandwidth_hz)",
           "the known-vehicle LQG is not told the drawn actuator bandwidth",
           ("tests/control/test_known_lqg.py",)),
    Mutant("known-lqg-nominal-model", "capsule_gym/control/lqg.py",
           "model=apply_to_model(settings.model, draw),",
           "model=settings.model,",
           "the known-vehicle LQG is designed on the nominal model, not the drawn one",
           ("tests/control/test_known_lqg.py",)),
    Mutant("lqr-sign", CTRL, 'u = -np.einsum("nij,nj->ni", gains, z)',
           'u = np.einsum("nij,nj->ni", gains, z)', "LQR feedback sign", (T_CTRLX, T_CTRL)),
    Mutant("lqr-speed-grid", CTRL,
           "argmin(axis=1)\n        gains = self.gains[k]",
           "argmax(axis=1)\n        gains = self.gains[k]",
           "LQR picks the gain of the farthest speed", (T_CTRLX,)),
    # ---------------------------------------------------------------- studies
    Mutant("targets-point-estimate", BSTATS,
           'return all(r["ci"] is not None and r["ci"][1] < 1.0 for r in ratios)',
           'return all(r["ratio"] is not None and r["ratio"] < 1.0 for r in ratios)',
           "a target met by the ratio's point estimate, not its interval", (T_BSTATS, T_BENCH)),
    Mutant("targets-ignore-endings", BSTATS, "    if not a_ended <= b_ended:\n        return False",
           "    if False:\n        return False",
           "a row that ended a draw its rival ran through still beats it", (T_BSTATS, T_BENCH)),
    Mutant("targets-rivals-cross-class", BVERD,
           'o not in (c, "passive") and rank(e["class"]) <= k)',
           'o not in (c, "passive") and rank(e["class"]) <= k + 1)',
           "a target compares a row with rivals of more information", (T_BENCH,)),
    Mutant("tail-count-floor", BSTATS, "max(1, math.ceil(TAIL_SHARE * n - 1e-9))",
           "max(1, math.floor(TAIL_SHARE * n - 1e-9))", "the tail averages too few draws",
           (T_BSTATS,)),
    Mutant("evaluate-iso-vertical-wd", EVAL, 'comfort.weighted_rms(a[:, 0], fs, "Wk")',
           'comfort.weighted_rms(a[:, 0], fs, "Wd")', "ISO vertical metric weighted with Wd",
           (T_MET,)),
    Mutant("evaluate-length-off-by-one", EVAL, "length[i] = k + 1", "length[i] = k",
           "episode length one step short", (T_MET,)),
    Mutant("evaluate-peak-force", EVAL, "peak_force_kN=float(force[i] / 1e3)",
           "peak_force_kN=float(force[i] / 1e3 / 2)", "peak force halved", (T_MET,)),
    Mutant("ci95-quantile", BENCH, "stats.t.ppf(0.975, x.size - 1)",
           "stats.t.ppf(0.95, x.size - 1)", "95 % CI with the one-sided quantile",
           ("tests/studies/test_benchmark.py",)),
    Mutant("td3-penalty-on-actions", TD3, "loss = loss + self.action_l2 * pre.pow(2).mean()",
           "loss = loss + self.action_l2 * th.tanh(pre).pow(2).mean()",
           "TD3 penalty on the actions, which passes no gradient at the bounds",
           ("tests/control/test_td3.py",)),
    Mutant("irregularity-list-first-only", ENGINE,
           "spec = specs[0] if len(specs) == 1 else specs[int(rng.integers(len(specs)))]",
           "spec = specs[0]", "a list of guideways always runs the first",
           ("tests/envs/test_irregularity_choice.py",)),
    Mutant("residual-unscaled", RESID,
           "np.asarray(base, np.float64) + scale * np.asarray(agent, np.float64)",
           "np.asarray(base, np.float64) + np.asarray(agent, np.float64)",
           "a residual policy's network acts at full scale", ("tests/control/test_residual.py",)),
    Mutant("residual-policy-drops-its-base", POLICY,
           "        if self.base is not None:\n            a = self.base.act(raw, a)",
           "        if self.base is not None:\n            a = a",
           "a loaded residual policy runs without its LQR", ("tests/control/test_residual.py",)),
    Mutant("residual-base-on-normalised-obs", POLICY, "a = self.base.act(raw, a)",
           "a = self.base.act(o, a)", "the LQR of a residual policy reads the normalised "
           "observation", ("tests/control/test_residual.py",)),
    Mutant("residual-training-stale-obs", RESID_SB3,
           "            self.base.reset(self.num_envs, np.asarray(dones, dtype=bool))\n"
           "        self._obs = np.asarray(obs)",
           "            self.base.reset(self.num_envs, np.asarray(dones, dtype=bool))",
           "the training env's LQR acts on the first observation forever",
           ("tests/control/test_residual.py",)),
)


#: tests failing on the unmutated copy, deselected for every mutant (filled at run time)
BASELINE_FAILURES: set[str] = set()
#: killing tests confirmed to pass on the unmutated copy
VERIFIED: set[str] = set()
#: mutated files whose import from the copy has been checked
CHECKED: set[str] = set()


@dataclass
class Result:
    id: str
    file: str
    why: str
    status: str  # killed / survived / equivalent / not applicable / error
    killed_by: str = ""
    seconds: float = 0.0
    stage: str = ""
    detail: str = field(default="", repr=False)


def _env(copy: Path, cache: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CI")}
    env.update(PYTHONPATH=str(copy), NUMBA_CACHE_DIR=str(cache), MPLBACKEND="Agg",
               PYTHONDONTWRITEBYTECODE="1")
    return env


def _check_import(copy: Path, env: dict[str, str], rel: str, snippet: str | None) -> str:
    """'' if module ``rel`` is imported from the copy (and carries ``snippet``)."""
    mod = rel[:-3].replace("/", ".")
    code = ("import importlib, sys; m = importlib.import_module(sys.argv[1]); "
            "print(m.__file__)")
    r = subprocess.run([sys.executable, "-c", code, mod], cwd=copy, env=env,
                       capture_output=True, text=True, timeout=300)
    if r.returncode != 0:
        return f"import of {mod} failed: {r.stderr.strip().splitlines()[-1:]}"
    path = Path(r.stdout.strip().splitlines()[-1]).resolve()
    if copy.resolve() not in path.parents:
        return f"{mod} imported from {path}, not from the copy {copy}"
    if snippet is not None and snippet not in path.read_text():
        return f"{path} does not carry the mutation"
    return ""


_FAIL = re.compile(r"^(FAILED|ERROR) (\S+)")


def _pytest(copy: Path, env: dict[str, str], args: list[str], timeout: float,
            stop: bool = True, deselect: tuple[str, ...] = ()) -> tuple[int, str, str]:
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
           "--ignore=tests/repo/test_lint.py", *(["-x"] if stop else []),
           *(f"--deselect={d}" if "::" in d else f"--ignore={d}" for d in deselect), *args]
    try:
        r = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return -1, "timeout", ""
    out = r.stdout + r.stderr
    first = ""
    for line in out.splitlines():
        m = _FAIL.match(line)
        if m:
            first = m.group(2)
            break
    return r.returncode, first, out


#: pristine text and mtime of every file of the copy a mutant touches (taken from the copy,
#: never re-read from the working tree, which others may be editing meanwhile)
_PRISTINE: dict[str, tuple[str, int]] = {}


def _pristine(copy: Path, rel: str) -> str:
    if rel not in _PRISTINE:
        path = copy / rel
        _PRISTINE[rel] = (path.read_text(), path.stat().st_mtime_ns)
    return _PRISTINE[rel][0]


def _restore(copy: Path, rel: str) -> None:
    text, mtime = _PRISTINE[rel]
    path = copy / rel
    path.write_text(text)
    os.utime(path, ns=(mtime, mtime))  # same stamp: the clean numba cache stays valid


def run(mutants: list[Mutant], work: Path, targeted_timeout: float, full_timeout: float,
        skip_full: bool) -> list[Result]:
    copy = work / "repo"
    shutil.copytree(ROOT, copy, ignore=IGNORE)
    caches = work / "numba"
    clean_cache = caches / "clean"
    env0 = _env(copy, clean_cache)
    problem = _check_import(copy, env0, "capsule_gym/__init__.py", None)
    if problem:
        raise SystemExit(f"mutation_check: {problem}")
    results: list[Result] = []
    for k, m in enumerate(mutants, 1):
        t0 = time.perf_counter()
        res = Result(m.id, m.file, m.why, "error")
        if m.equivalent:
            res.status, res.detail = "equivalent", m.equivalent
            results.append(res)
            continue
        src = _pristine(copy, m.file)
        count = src.count(m.old)
        if count != 1:
            res.status = "not applicable"
            res.detail = (f"snippet found {count} times in {m.file} (expected exactly once): "
                          f"{m.old!r}")
            results.append(res)
            print(f"[{k}/{len(mutants)}] {m.id}: MUTATION NOT APPLICABLE ({res.detail})",
                  flush=True)
            continue
        (copy / m.file).write_text(src.replace(m.old, m.new))
        cache = caches / m.id if m.file in NUMBA_MODULES else clean_cache
        env = _env(copy, cache)
        try:
            # once per mutated file: the module is imported from the copy, with the change
            problem = "" if m.file in CHECKED else _check_import(copy, env, m.file, m.new)
            CHECKED.add(m.file)
            if problem:
                res.status, res.killed_by, res.stage = "killed", "import", "import"
                res.detail = problem
                if "does not carry" in problem or "not from the copy" in problem:
                    raise SystemExit(f"mutation_check: {m.id}: {problem}")
            else:
                tests = [t for t in m.tests if (copy / t.split("::")[0]).exists()]

                def stage(args: list[str], timeout: float, m: Mutant = m,
                          env: dict[str, str] = env, src: str = src) -> tuple[int, str, str]:
                    """Run ``args`` on the mutant; a kill counts only if the killing test
                    passes on the unmutated copy (checked once per test), else that test
                    is deselected for good (another change in progress broke it)."""
                    while True:
                        code, first, out = _pytest(copy, env, args, timeout,
                                                   deselect=tuple(sorted(BASELINE_FAILURES)))
                        if (code in (0, -1, 5) or not first or first in VERIFIED
                                or first in BASELINE_FAILURES):
                            return code, first, out
                        _restore(copy, m.file)
                        ok = _pytest(copy, env0, [first], targeted_timeout)[0] == 0
                        (copy / m.file).write_text(src.replace(m.old, m.new))
                        if ok:
                            VERIFIED.add(first)
                            return code, first, out
                        BASELINE_FAILURES.add(first)
                        print(f"    {first} fails on the unmutated copy too: deselected",
                              flush=True)

                code, first, out = stage(tests, targeted_timeout)
                res.stage = "targeted"
                if code == 0 and not skip_full:
                    rest = [f"--ignore={t}" for t in tests if "::" not in t]
                    res.stage = "full suite"
                    code, first, out = stage(["tests", *rest], full_timeout)
                if code == 0:
                    res.status = "survived" if not skip_full else "survived targeted"
                elif code == 5:
                    res.status, res.detail = "error", "no tests collected"
                else:
                    res.status = "killed"
                    res.killed_by = first or ("timeout" if code == -1 else f"exit {code}")
                    res.detail = out[-2000:]
        finally:
            _restore(copy, m.file)
        res.seconds = round(time.perf_counter() - t0, 1)
        results.append(res)
        print(f"[{k}/{len(mutants)}] {m.id}: {res.status}"
              f"{' by ' + res.killed_by if res.killed_by else ''} ({res.seconds:.0f} s)",
              flush=True)
    return results


def _summary(out: str) -> str:
    """The assertion lines of a pytest failure (what the killing test saw)."""
    keep = [ln for ln in out.splitlines() if ln.startswith(("E ", ">", "FAILED", "ERROR"))]
    return "\n".join(keep[:12])[-1500:]


def _markdown(results: list[Result], total_s: float) -> str:
    killed = sum(r.status == "killed" for r in results)
    equiv = sum(r.status == "equivalent" for r in results)
    lines = [
        "# Mutation check",
        "",
        f"{killed} of {len(results) - equiv} applicable mutants killed"
        f" ({equiv} equivalent), {total_s / 60:.1f} min.",
        "",
        "| mutant | file | change | result | killed by |",
        "|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(f"| {r.id} | {r.file} | {r.why} | {r.status} | {r.killed_by} |")
    return "\n".join(lines) + "\n"


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, help="folder for mutation_check.json / .md")
    ap.add_argument("--only", default="", help="comma-separated mutant ids")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--targeted-only", action="store_true",
                    help="do not run the full suite on mutants the targeted tests miss")
    ap.add_argument("--targeted-timeout", type=float, default=300.0)
    ap.add_argument("--full-timeout", type=float, default=900.0)
    args = ap.parse_args(argv)
    mutants = list(MUTANTS)
    if args.list:
        for m in mutants:
            print(f"{m.id:32s} {m.file:38s} {m.why}")
        return 0
    if args.only:
        ids = [s.strip() for s in args.only.split(",") if s.strip()]
        unknown = sorted(set(ids) - {m.id for m in mutants})
        if unknown:
            ap.error(f"--only: unknown mutant {unknown[0]!r}; see --list")
        mutants = [m for m in mutants if m.id in ids]
    if args.out is None:
        ap.error("--out: a folder for the report is required")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="capsule-mutation-") as tmp:
        results = run(mutants, Path(tmp), args.targeted_timeout, args.full_timeout,
                      args.targeted_only)
    total = time.perf_counter() - t0
    md = _markdown(results, total)
    print("\n" + md)
    if BASELINE_FAILURES:
        md += ("\nDeselected (failing on the unmutated copy): "
               + ", ".join(sorted(BASELINE_FAILURES)) + "\n")
    payload = {"total_seconds": round(total, 1), "n": len(results),
               "baseline_failures": sorted(BASELINE_FAILURES),
               "killed": sum(r.status == "killed" for r in results),
               "results": [{k: v for k, v in asdict(r).items() if k != "detail"}
                           | {"detail": _summary(r.detail)}
                           for r in results]}
    _write(args.out / "mutation_check.json", json.dumps(payload, indent=2) + "\n")
    _write(args.out / "mutation_check.md", md)
    bad = [r for r in results if r.status not in ("killed", "equivalent")]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
