"""The ``ranking`` reward (CapsuleEDS-v1's default, configs/env.yaml): its episode sum
ranks acceleration records like their RMS, it stays bounded, ending early never pays, and
it ranks the reference controllers as the benchmark's RMS does."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _reward_formulas import mean_square_cost

from capsule_gym.config import ConfigError, merge
from capsule_gym.control.factory import controller_with_env
from capsule_gym.envs.params import load_env_params
from capsule_gym.envs.task import RewardParams, reward_preset
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

ROOT = Path(__file__).resolve().parents[2]
#: the default reward (configs/env.yaml): no preset overrides
PRESET: dict[str, object] = {}
RANKING = load_env_params().reward
KNEE2 = RANKING.comfort_knee_m_s2 ** 2
#: CapsuleEDS-v0's logarithmic reward
LOG = load_env_params({"reward": reward_preset("v0")}).reward


def _episode_reward(rp: RewardParams, ms: np.ndarray) -> float:
    """Sum of the comfort part of the offset reward over intervals ``ms`` (vertical only)."""
    return float(np.sum(1.0 - rp.vertical_weight * rp.comfort_of(ms) / rp.cost_bound))


def test_mean_square_form_matches_its_formula() -> None:
    for ms in (0.0, 0.3 * KNEE2, KNEE2, 1.0000001 * KNEE2, math.e * KNEE2, 40 * KNEE2, 1.0):
        want = mean_square_cost(ms, RANKING.comfort_knee_m_s2, RANKING.acc_max_m_s2)
        assert float(RANKING.comfort_of(np.array(ms))) == pytest.approx(want, rel=1e-12)
    # bounded by its value at a_max, continuous at the knee
    assert RANKING.comfort_cap == pytest.approx(
        1.0 + math.log((RANKING.acc_max_m_s2 / RANKING.comfort_knee_m_s2) ** 2))
    below = float(RANKING.comfort_of(np.array(KNEE2 * (1 - 1e-9))))
    above = float(RANKING.comfort_of(np.array(KNEE2 * (1 + 1e-9))))
    assert abs(above - below) < 1e-8


def test_episode_sum_ranks_like_rms_for_random_records() -> None:
    """Random pairs of synthetic records (interval mean squares below the knee, of
    different spreads): the reward order is the RMS order (sqrt of the mean), exactly; the
    log form of CapsuleEDS-v0 gets some of the same pairs wrong (geometric mean)."""
    rng = np.random.default_rng(0)
    log_rp = LOG
    wrong_log = 0
    for _ in range(400):
        recs = []
        for _ in range(2):
            spread = rng.uniform(0.0, 3.0)
            ms = KNEE2 * np.minimum(rng.uniform(0.01, 0.3) * rng.lognormal(0.0, spread, 300), 1.0)
            recs.append(ms)
        rms = [math.sqrt(float(np.mean(m))) for m in recs]
        if abs(rms[0] - rms[1]) < 1e-9 * max(rms):
            continue
        r = [_episode_reward(RANKING, m) for m in recs]
        assert (r[0] > r[1]) == (rms[0] < rms[1])
        rl = [_episode_reward(log_rp, m) for m in recs]
        wrong_log += (rl[0] > rl[1]) != (rms[0] < rms[1])
    assert wrong_log > 10, "the log form ranks these like the RMS too: the test is void"


def test_louder_interval_never_pays() -> None:
    """Above the knee too: raising any interval's mean square lowers the episode's sum."""
    rng = np.random.default_rng(1)
    for _ in range(100):
        ms = KNEE2 * rng.lognormal(0.0, 2.0, 50)
        k = int(rng.integers(50))
        louder = ms.copy()
        louder[k] *= rng.uniform(1.01, 5.0)
        if ms[k] >= RANKING.acc_max_m_s2 ** 2:
            continue
        assert _episode_reward(RANKING, louder) < _episode_reward(RANKING, ms)


def test_stroke_cost_free_fraction() -> None:
    d = RANKING.stroke_free_fraction
    ratio = np.array([0.0, 0.5 * d, d, 0.5 * (1 + d), 1.0, 1.5])
    want = [0.0, 0.0, 0.0, 0.25, 1.0, 1.0]
    assert RANKING.stroke_cost(ratio ** 2) == pytest.approx(want)
    # a free fraction of 0 is the shipped term, bit for bit
    rp0 = replace(RANKING, stroke_free_fraction=0.0)
    r2 = np.linspace(0.0, 2.0, 101)
    assert np.array_equal(rp0.stroke_cost(r2), np.minimum(r2, 1.0))


def test_bad_values_refused() -> None:
    with pytest.raises(ConfigError, match="stroke_free_fraction"):
        load_env_params({"reward": {"stroke_free_fraction": 1.0}})
    with pytest.raises(ConfigError, match="comfort_form"):
        load_env_params({"reward": {"comfort_form": "mean"}})
    with pytest.raises(ConfigError, match="reward preset"):
        reward_preset("nope")


def test_bounded_and_ending_early_never_pays() -> None:
    """With the preset: per-step rewards in [0, 1] for passive and for full-scale bias
    steps (which end episodes on design A), and each ended episode scores below passive."""
    cfg = {"env": {"reward": PRESET}}
    pats = [np.zeros(6), np.array([1, 1, 1, 1, 0, 0.0]), -np.array([1, 1, 1, 1, 0, 0.0]),
            np.array([1, 1, -1, -1, 0, 0.0]), np.array([1, -1, 1, -1, 0, 0.0])]
    n = len(pats)
    venv = CapsuleEDSVectorEnv(num_envs=n, design="A", duration_s=6.0, coil_ripple=False,
                               config=cfg)
    venv.reset(seed=[11] * n)
    ret = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    ended = np.zeros(n, dtype=bool)
    for _ in range(venv.batch.steps_per_episode):
        _, r, te, tr, _ = venv.step(np.array(pats, dtype=np.float32))
        ra = r[alive]
        assert ra.min() >= 0.0 and ra.max() <= 1.0
        ret += np.where(alive, r, 0.0)
        ended |= alive & te
        alive &= ~(te | tr)
        if not alive.any():
            break
    venv.close()
    assert not ended[0] and ended.sum() >= 2, "too few patterns ended: the test is void"
    assert (ret[ended] < ret[0]).all()


def _run(name: str, duration_s: float) -> tuple[float, float, float]:
    """(mean reward per step with the preset, RMS vertical, RMS lateral), averaged over the
    benchmark's first two held-out seeds, on design A at 600 km/h on its `rough` guideway
    (german-low); each controller on its own observation, a shipped policy on its recorded
    settings (as the benchmark runs them)."""
    base = {"design": "A", "speed_kmh": 600.0, "irregularity": "german-low",
            "duration_s": duration_s}
    if name == "passive":
        ctl, kw = None, {**base, "control": "passive"}
    else:
        ctl, kw = controller_with_env(name, base, ROOT / "policies")
    kw["config"] = merge(kw.get("config") or {}, {"env": {"reward": PRESET}})
    venv = CapsuleEDSVectorEnv(num_envs=2, **kw)
    obs, _ = venv.reset(seed=[900_000, 900_001])
    if ctl is not None:
        ctl.reset(2)
    total, info = np.zeros(2), {}
    for _ in range(venv.batch.steps_per_episode):
        act = np.zeros((2, 0)) if ctl is None else ctl.act(obs)
        obs, r, te, tr, info = venv.step(np.asarray(act, dtype=np.float32))
        total += r
        assert not te.any()
    venv.close()
    return (float(total.mean()) / venv.batch.steps_per_episode,
            float(np.mean(info["rms_acc_vertical"])), float(np.mean(info["rms_acc_lateral"])))


@pytest.mark.long
def test_controllers_ranked_like_their_rms() -> None:
    """The LQR and the shipped privileged policy (TD3 as a residual on it) on `rough` (30 s,
    two seeds, the benchmark's settings): the one lower on both axes (the core's exact RMS at
    the carbody centre, the benchmark's metric) earns the higher reward with the preset. (The
    pair of docs/experiments.md, 2026-12-17, that CapsuleEDS-v0's log reward got wrong, the
    preview LQR and the v0-era preview policy, is no longer a dominated pair: the v1 preview
    policy is the lower of the two laterally and the higher vertically.)"""
    res = {n: _run(n, 30.0) for n in ("lqr", "policy")}
    (a, (ra, va, la)), (b, (rb, vb, lb)) = sorted(res.items(), key=lambda kv: kv[1][1])
    assert va < vb and la < lb, f"no dominated pair: {res}"
    assert ra > rb, f"{a} ({va:.2e}, {la:.2e}) earns {ra:.6f} <= {b} {rb:.6f}"
