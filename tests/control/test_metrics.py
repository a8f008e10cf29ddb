"""Studies on hand-computable inputs: the metrics of ``control.evaluate.run_episodes`` and
the targets of ``studies.benchmark.targets``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from capsule_gym.comfort import weighted_rms
from capsule_gym.control.evaluate import run_episodes
from capsule_gym.envs.env import CapsuleEDSEnv
from capsule_gym.envs.params import load_env_params
from capsule_gym.ride_indices import sperling_wz

ENV = load_env_params()


def test_peak_force_of_a_constant_command_is_the_lag_response() -> None:
    """A constant command c on one channel from rest through the first-order lag
    (tau = 1 / (2 pi f_b)): the peak applied force is c F_max (1 - exp(-T / tau)) at the
    episode's end T."""
    duration = 0.03
    kw = {"duration_s": duration, "irregularity": "none", "coil_ripple": False}
    a = np.zeros(6)
    a[2] = 0.5

    def act(obs: np.ndarray) -> np.ndarray:
        return np.tile(a, (obs.shape[0], 1))

    (m,) = run_episodes(act, [0], kw)
    tau = 1.0 / (2 * math.pi * ENV.actuator.bandwidth_hz)
    want = 0.5 * ENV.actuator.vertical_force_max_kN * (1 - math.exp(-duration / tau))
    assert m.peak_force_kN == pytest.approx(want, rel=1e-6)
    assert m.steps == 3 and not m.terminated and m.termination_reason == ""


def _single(seed: int, kw: dict[str, Any], act: np.ndarray) -> dict[str, Any]:
    """The same episode on a separate single env, metrics written here from their
    definitions (EpisodeMetrics): RMS of the centre's accelerations over the samples of
    the episode, ISO 2631-1 Wk / Wd weighted RMS, Sperling Wz, peak |force|, max
    |stroke| / limit, the sum of rewards."""
    env = CapsuleEDSEnv(**kw)
    env.reset(seed=seed)
    acc, forces, strokes, rew = [], [], [], 0.0
    lim = env.settings.env.limits
    limits = np.array([lim.stroke_vertical_m] * 4 + [lim.stroke_lateral_m] * 2)
    steps, te, reason = 0, False, ""
    for _ in range(env.settings.episode_steps):
        _, r, te, tr, info = env.step(act)
        steps += 1
        acc.append(info["carbody_acc_m_s2"])
        forces.append(np.abs(info["actuator_force_N"]).max())
        strokes.append((np.abs(info["secondary_stroke_m"]) / limits).max())
        rew += r
        if te or tr:
            reason = info["termination_reason"]
            break
    a = np.array(acc)
    fs = env.settings.control_hz
    return {
        "steps": steps, "terminated": te, "termination_reason": reason,
        "rms_acc_vertical": float(np.sqrt(np.mean(a[:, 0] ** 2))),
        "rms_acc_lateral": float(np.sqrt(np.mean(a[:, 1] ** 2))),
        "iso_acc_vertical": float(weighted_rms(a[:, 0], fs, "Wk")),
        "iso_acc_lateral": float(weighted_rms(a[:, 1], fs, "Wd")),
        "sperling_vertical": sperling_wz(a[:, 0], fs, "vertical"),
        "sperling_lateral": sperling_wz(a[:, 1], fs, "lateral"),
        "peak_force_kN": float(max(forces)) / 1e3, "stroke_use": float(max(strokes)),
        "episode_reward": rew,
    }


@pytest.mark.parametrize("terminating", [False, True])
def test_run_episodes_metrics_equal_their_definitions(terminating: bool) -> None:
    kw: dict[str, Any] = {"duration_s": 1.5, "coil_ripple": False}
    if terminating:  # a stroke limit crossed mid-episode: metrics over the steps run only
        kw["config"] = {"env": {"limits": {"stroke_vertical_m": 2e-4}}}
    act = np.array([0.05, -0.03, 0.02, 0.0, 0.25, -0.15])  # strokes ~1 cm: no termination
    seeds = [21, 22]
    got = run_episodes(lambda obs: np.tile(act, (obs.shape[0], 1)), seeds, kw)
    for seed, m in zip(seeds, got, strict=True):
        want = _single(seed, kw, act)
        assert m.seed == seed
        assert m.steps == want["steps"]
        assert m.terminated == want["terminated"] == terminating
        assert m.termination_reason == want["termination_reason"]
        if terminating:
            assert 1 < m.steps < 150 and m.termination_reason == "secondary_stroke_vertical"
        for key in ("rms_acc_vertical", "rms_acc_lateral", "iso_acc_vertical",
                    "iso_acc_lateral", "sperling_vertical", "sperling_lateral",
                    "peak_force_kN", "stroke_use", "episode_reward"):
            assert getattr(m, key) == pytest.approx(want[key], rel=1e-9), key


# ------------------------------------------------------------------ benchmark targets
def _e(v_mm: float, l_mm: float) -> dict[str, Any]:
    return {"rms_acc_vertical": (v_mm * 1e-3, 0.0), "rms_acc_lateral": (l_mm * 1e-3, 0.0),
            "n": 2, "terminated": 0}


@pytest.mark.parametrize("case", ["one_step", "ends_at_first_step"])
def test_one_sample_episodes_get_their_metrics_and_a_stated_nan(case: str) -> None:
    """An episode of one control step (``duration_s`` 0.01 s) and one that ends at its first
    step (a 1 um magnet-gap limit) crashed run_episodes (Sperling's Wz needs >= 2 samples).
    Now every metric that one sample defines equals its definition on a single env, and
    the Wz, which it does not, is NaN with its reason named."""
    kw: dict[str, Any] = {"duration_s": 0.01 if case == "one_step" else 1.0,
                          "coil_ripple": False}
    if case == "ends_at_first_step":
        kw["config"] = {"env": {"limits": {"magnet_vertical_m": 1e-6}}}
    act = np.array([0.05, -0.03, 0.02, 0.0, 0.25, -0.15])
    got = run_episodes(lambda obs: np.tile(act, (obs.shape[0], 1)), [21, 22], kw)
    for seed, m in zip([21, 22], got, strict=True):
        env = CapsuleEDSEnv(**kw)
        env.reset(seed=seed)
        _, r, te, tr, info = env.step(act)
        assert (te or tr) and m.steps == 1
        assert m.terminated == bool(te) == (case == "ends_at_first_step")
        a = np.asarray(info["carbody_acc_m_s2"])
        assert m.rms_acc_vertical == pytest.approx(abs(a[0]), rel=1e-9)
        assert m.rms_acc_lateral == pytest.approx(abs(a[1]), rel=1e-9)
        assert m.episode_reward == pytest.approx(r, rel=1e-9)
        assert m.peak_force_kN == pytest.approx(np.abs(info["actuator_force_N"]).max() / 1e3)
        assert math.isfinite(m.iso_acc_vertical) and math.isfinite(m.iso_acc_lateral)
        assert math.isnan(m.sperling_vertical) and math.isnan(m.sperling_lateral)
        assert "sperling_vertical, sperling_lateral" in m.not_computed
        assert "at least 2 samples" in m.not_computed and "has 1" in m.not_computed
