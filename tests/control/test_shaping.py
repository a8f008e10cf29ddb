"""The training reward's RMS shaping (capsule_gym.control.shaping): bounded like the env's
reward, falling with the interval's mean square, and fed with the mean square the engine
integrates.

The reference for the mean square is the engine's own comfort term: with the quadratic
comfort form at the carbody centre only, ``-comfort * C_max * a_ref^2`` is the interval's
``ms_v + ms_l``, integrated in the RK4 loop. The wrapper instead differences the episode's
running RMS in the infos; the two must agree across autoresets."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from capsule_gym.config import ConfigError
from capsule_gym.control.shaping import RMSShaping, parse_shaping

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[2]
unit = st.floats(0.0, 1.0)
ms = st.floats(0.0, 1.0)


@settings(max_examples=300, deadline=None)
@given(r=unit, mv=ms, ml=ms, dv=ms, weight=st.floats(1e-3, 100.0),
       knee=st.floats(1e-3, 1.0))
def test_the_shaped_reward_stays_in_0_1_and_falls_with_the_mean_square(
        r: float, mv: float, ml: float, dv: float, weight: float, knee: float) -> None:
    sh = RMSShaping(weight=weight, knee_m_s2=knee)
    out = float(sh.reward(np.array([r]), np.array([mv]), np.array([ml]))[0])
    louder = float(sh.reward(np.array([r]), np.array([mv + dv]), np.array([ml]))[0])
    assert 0.0 <= out <= 1.0  # so ending early never pays (env docstring's proof)
    assert louder <= out + 1e-12
    quiet = float(sh.reward(np.array([r]), np.zeros(1), np.zeros(1))[0])
    assert quiet == pytest.approx((r + weight) / (1.0 + weight))
    loud = float(sh.reward(np.array([r]), np.array([knee ** 2]), np.array([2 * knee ** 2]))[0])
    assert loud == pytest.approx(r / (1.0 + weight))


def test_the_wrapper_reads_the_interval_mean_square_the_engine_integrates() -> None:
    from capsule_gym.control.shaping_sb3 import RMSShapingVecEnv
    from capsule_gym.envs.sb3 import make_sb3_vec_env

    # the mean-square form below its knee (1 m/s^2, which no interval reaches): linear
    quadratic_at_centre = {"env": {"reward": {"comfort_form": "mean_square",
                                              "comfort_knee_m_s2": 1.0, "acc_max_m_s2": 1.0,
                                              "floor_points_m": [[0.0, 0.0, 0.0]]}}}
    venv = make_sb3_vec_env(2, design="B", speed_kmh=600.0, duration_s=0.3,
                            config=quadratic_at_centre)
    weight, knee = 2.0, 1.0  # knee 1 m/s^2: no interval reaches the cap
    env = RMSShapingVecEnv(venv, RMSShaping(weight=weight, knee_m_s2=knee))
    env.seed(3)
    env.reset()
    c_max = venv.venv.settings.env.reward.cost_bound
    a_ref = venv.venv.settings.env.reward.comfort_knee_m_s2  # the knee
    rng = np.random.default_rng(0)
    dones = 0
    for _ in range(70):  # 30 steps per episode: two autoresets on each sub-env
        env.step_async(rng.uniform(-1, 1, (2, 6)).astype(np.float32))
        _, shaped, done, infos = env.step_wait()
        dones += int(np.sum(done))
        for i, info in enumerate(infos):
            terms = info["reward_terms"]
            r = sum(float(v) for v in terms.values())
            ms_sum = -float(terms["comfort"]) * c_max * a_ref ** 2
            expected = (r + weight * (1.0 - ms_sum / (2.0 * knee ** 2))) / (1.0 + weight)
            assert shaped[i] == pytest.approx(expected, rel=1e-5, abs=1e-7)
    assert dones == 4


@pytest.mark.parametrize(("value", "match"), [
    ({"weight": 0.0}, r"weight: must be in \(0, 100\], got 0.0"),
    ({"knee_m_s2": 2.0}, r"knee_m_s2: must be in \(0, 1\], got 2.0"),
    ({"wieght": 1.0}, "wieght"),
    ("heavy", "rms_shaping: expected a mapping"),
])
def test_bad_shaping_settings_are_one_line_errors(value: Any, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        parse_shaping(value)
    assert "\n" not in str(err.value)


def test_a_shaping_file_entry_is_parsed_and_checked_before_any_work(tmp_path: Path) -> None:
    from capsule_gym.control.hyperparams import split_hyperparams
    from capsule_gym.control.training import train

    parts = split_hyperparams({"rms_shaping": "dict(weight=3.0, knee_m_s2=0.02)"})
    assert parts["rms_shaping"] == RMSShaping(weight=3.0, knee_m_s2=0.02)
    assert "rms_shaping" not in parts["algo_kwargs"]
    run = tmp_path / "never-made"
    with pytest.raises(ConfigError, match="rms_shaping: 'heavy' must be dict"):
        train("td3", "A", run, timesteps=100, conf_file=ROOT / "configs/agents/td3.yml",
              progress_bar=False, resume=False, select=False,
              overrides={"rms_shaping": "heavy"})
    assert not run.exists()


def test_the_saturation_diagnosis_runs_on_a_shipped_policy() -> None:
    """``tools/measure/diagnose_saturation.py`` (the analysis behind the shaping) on one episode:
    the LQR's row is its own reference (ratio 1), the LQR rebuilt from its tuned weights by
    ``--lqr-weights`` gives the same row, all controllers are reported, and a bad episode
    count is refused in one line before any work."""
    import subprocess
    import sys

    script = str(ROOT / "tools" / "measure" / "diagnose_saturation.py")
    from capsule_gym.control.controllers import load_gains

    tuned = load_gains("A").lqr
    same = f"{tuned.force_weight:g}:{tuned.stroke_weight:g}"  # the LQR by another route
    out = subprocess.run([sys.executable, script, "--design", "A", "--episodes", "1",
                          "--lqr-weights", same], capture_output=True, text=True,
                         check=True).stdout
    rows = {line.split("|")[1].strip(): line for line in out.splitlines()
            if line.startswith("| ") and "controller" not in line}
    variant = f"lqr, force {tuned.force_weight:g}, stroke {tuned.stroke_weight:g}"
    assert set(rows) == {"lqr", "policy", "policy, LQR's lateral", "policy, LQR's vertical",
                         variant}
    assert "| 1.000 / 1.000 |" in rows["lqr"]
    assert rows[variant].split("|")[2:4] == rows["lqr"].split("|")[2:4]
    assert "of the intervals" in out and "of it in those intervals" in out
    bad = subprocess.run([sys.executable, script, "--design", "A", "--episodes", "0"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--episodes: must be a positive integer" in bad.stderr
