"""CapsuleEDS-v0: Gymnasium contract, vector/single equivalence, determinism, baselines."""

from __future__ import annotations

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import capsule_gym
from capsule_gym.config import ConfigError
from capsule_gym.envs.observation import observation_structure
from capsule_gym.envs.settings import load_env_params
from capsule_gym.physics import core
from capsule_gym.physics.layout import DOF_NAMES
from capsule_gym.studies.simulate import simulate

FAST = {"duration_s": 2.0, "coil_ripple": False}


@pytest.mark.parametrize("env_id", ["CapsuleEDS-v0", "capsule_gym:CapsuleEDS-v0"])
@pytest.mark.parametrize("control", ["passive", "active"])
@pytest.mark.parametrize("observation", ["full", "sensors"])
def test_gymnasium_check_env(env_id: str, control: str, observation: str) -> None:
    env = gym.make(env_id, control=control, observation=observation, **FAST)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_registration_is_idempotent() -> None:
    capsule_gym.register_envs()
    capsule_gym.register_envs()
    assert gym.spec("CapsuleEDS-v0").vector_entry_point is not None


def test_make_vec_is_native_batched() -> None:
    from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

    venv = gym.make_vec("CapsuleEDS-v0", num_envs=3, **FAST)
    assert isinstance(venv.unwrapped, CapsuleEDSVectorEnv)
    assert venv.unwrapped.batch.n == 3  # one core batch, not three envs
    obs, info = venv.reset(seed=7)
    assert obs.shape == (3, 42) and obs.dtype == np.float32
    venv.close()


def _rollout_single(seed: int, actions: np.ndarray, kwargs: dict) -> list[tuple]:
    env = gym.make("CapsuleEDS-v0", **kwargs)
    obs, _ = env.reset(seed=seed)
    out = [(obs.copy(), 0.0, False, False)]
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        if te or tr:
            obs, _ = env.reset()
        out.append((obs.copy(), r, te, tr))
    return out


@pytest.mark.parametrize(("observation", "threads"), [("full", 1), ("sensors", 1), ("full", 2)])
def test_vector_env_equals_single_envs_with_autoreset(observation: str, threads: int,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """threads 2: every step of the vector env is handed to the core's helper threads (the
    threshold set to 0), the single envs step alone; the bits must agree."""
    if threads > core.max_threads():
        pytest.skip("needs NUMBA_NUM_THREADS >= 2")
    before = core.threads()
    monkeypatch.setattr(core, "PARALLEL_MIN_SUBSTEPS", 0 if threads > 1 else
                        core.PARALLEL_MIN_SUBSTEPS)
    core.set_threads(threads)
    try:
        _vector_equals_single(observation)
    finally:
        core.set_threads(before)


def _vector_equals_single(observation: str) -> None:
    n, steps = 3, 130  # duration 0.5 s at 100 Hz: two autoresets per sub-env
    kwargs = {"duration_s": 0.5, "coil_ripple": True, "speed_kmh": [350.0, 800.0],
              "observation": observation}
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.2, 1.2, size=(steps, n, 6))
    venv = gym.make_vec("CapsuleEDS-v0", num_envs=n, autoreset_mode="same_step", **kwargs)
    obs, _ = venv.reset(seed=100)
    vec = [[(obs[i].copy(), 0.0, False, False)] for i in range(n)]
    for t in range(steps):
        obs, r, te, tr, info = venv.step(actions[t])
        for i in range(n):
            vec[i].append((obs[i].copy(), r[i], te[i], tr[i]))
        if tr.any():
            assert info["_final_obs"].any()
    for i in range(n):
        single = _rollout_single(100 + i, actions[:, i], kwargs)
        assert sum(x[3] for x in single) == 2
        for (o1, r1, te1, tr1), (o2, r2, te2, tr2) in zip(single, vec[i], strict=True):
            np.testing.assert_array_equal(o1, o2)
            assert r1 == r2 and te1 == te2 and tr1 == tr2


def test_same_seed_same_trajectory_across_processes() -> None:
    code = (
        "import gymnasium as gym, numpy as np, capsule_gym, json\n"
        "env = gym.make('CapsuleEDS-v0', duration_s=1.0, speed_kmh=[300, 900])\n"
        "o, _ = env.reset(seed=42)\n"
        "rs = []\n"
        "for k in range(60):\n"
        "    o, r, te, tr, _ = env.step(np.full(6, 0.3 * np.sin(k)))\n"
        "    rs.append(float(r).hex())\n"
        "print(json.dumps([rs, o.astype(float).tolist()]))\n"
    )
    outs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout for _ in range(2)]
    assert outs[0] == outs[1]
    assert len(json.loads(outs[0])[0]) == 60


def test_passive_env_equals_simulate() -> None:
    """Same seed: the env's carbody accelerations are simulate()'s, to 1e-12."""
    env = gym.make("CapsuleEDS-v0", design="B", speed_kmh=450.0, control="passive",
                   duration_s=3.0, irregularity="paper")
    env.reset(seed=9)
    acc = []
    while True:
        _, _, te, tr, info = env.step(np.zeros(0))
        acc.append(info["carbody_acc_m_s2"])
        if te or tr:
            break
    res = simulate("B", 450.0, 3.0, 9, "paper")
    ref = res.acc[:, [core.ZC, core.YC]]
    assert np.max(np.abs(np.array(acc) - ref)) < 1e-12
    assert info["rms_acc_vertical"] == pytest.approx(
        res.summary["rms"]["carbody_vertical_acc_mm_s2"] / 1e3, rel=0.02)


def test_zero_action_equals_passive() -> None:
    kw = {"design": "C", "speed_kmh": 700.0, "duration_s": 1.0}
    p = gym.make("CapsuleEDS-v0", control="passive", **kw)
    a = gym.make("CapsuleEDS-v0", control="active", **kw)
    op, _ = p.reset(seed=3)
    oa, _ = a.reset(seed=3)
    np.testing.assert_array_equal(op, oa)
    for _ in range(100):
        op, rp, *_ = p.step(np.zeros(0))
        oa, ra, _, _, info = a.step(np.zeros(6, dtype=np.float32))
        np.testing.assert_array_equal(op, oa)
        assert rp == ra
    assert np.all(info["actuator_force_N"] == 0)


def test_actuator_force_follows_first_order_lag() -> None:
    env = gym.make("CapsuleEDS-v0", duration_s=1.0, irregularity="none", coil_ripple=False)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, 0, 0, 0, 0, 0]))
    act = load_env_params().actuator  # configs/env.yaml: bandwidth and force limit
    tau = 1 / (2 * np.pi * act.bandwidth_hz)
    assert info["actuator_force_N"][0] == pytest.approx(
        1e3 * act.vertical_force_max_kN * (1 - np.exp(-0.01 / tau)), rel=1e-6)
    assert info["reward_terms"]["force_penalty"] < 0


def test_active_force_moves_the_carbody() -> None:
    env = gym.make("CapsuleEDS-v0", duration_s=1.0, irregularity="none", coil_ripple=False)
    env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(np.array([1.0, 1.0, 1.0, 1.0, 0, 0]))
    q = obs[observation_structure("full")["q"]]
    assert q[DOF_NAMES.index("z_c")] > 0.01  # lifted (scaled displacement)
    assert abs(q[DOF_NAMES.index("y_c")]) < 1e-6


def test_reward_terms_sum_to_reward_and_rms_in_info() -> None:
    env = gym.make("CapsuleEDS-v0", duration_s=1.0)
    env.reset(seed=1)
    for _ in range(30):
        _, r, _, _, info = env.step(env.action_space.sample())
    assert r == pytest.approx(sum(info["reward_terms"].values()), rel=1e-12)
    assert info["reward_terms"]["comfort"] < 0
    assert info["rms_acc_vertical"] > 0 and info["rms_acc_lateral"] > 0


def test_episode_truncates_at_duration() -> None:
    env = gym.make("CapsuleEDS-v0", duration_s=0.3, control="passive", coil_ripple=False)
    env.reset(seed=0)
    flags = [env.step(np.zeros(0))[3] for _ in range(30)]
    assert flags == [False] * 29 + [True]


def test_gap_limit_terminates_with_reason_and_no_nan() -> None:
    env = gym.make("CapsuleEDS-v0", duration_s=5.0, coil_ripple=False,
                   irregularity={"preset": "fra1", "vertical_scale": 20.0})
    env.reset(seed=0)
    for _ in range(500):
        obs, r, te, tr, info = env.step(np.zeros(6))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        if te:
            break
    # the exact penalty of each reason, triggered on purpose: tests/test_env_exact.py
    assert te and info["termination_reason"].startswith(("magnet_gap", "secondary_stroke"))


def test_action_clipped_and_counted() -> None:
    env = gym.make("CapsuleEDS-v0", duration_s=1.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([2.0, -3.0, 0.5, 0, 0, 0]))
    assert info["action_clipped"] == 2
    assert np.all(np.abs(info["actuator_force_N"]) <= 2000)


@pytest.mark.parametrize("kwargs,message", [
    ({"design": "D"}, "design: 'D' is not a design"),
    ({"speed_kmh": 50.0}, "below the lift-off speed"),
    ({"speed_kmh": float("nan")}, "speed_kmh"),
    ({"speed_kmh": [900.0, 400.0]}, "lo > hi"),
    ({"control": "semi"}, "control: 'semi' is not allowed; allowed values: passive, active"),
    ({"observation": "pixels"}, "observation: 'pixels' is not allowed"),
    ({"irregularity": "rough"}, "irregularity: 'rough' is not a preset"),
    ({"duration_s": -1}, "duration_s: must be a positive"),
    ({"control_hz": 0}, "control_hz: must be a positive"),
    ({"config": {"env": {"reward": {"acc_scale_m_s2": "big"}}}}, "env.reward.acc_scale_m_s2"),
    ({"config": {"vehicle": {"bogie_mass_kg": -1.0}}}, "vehicle.bogie_mass_kg"),
    ({"config": {"wheels": {}}}, "config.wheels: unknown key"),
])
def test_bad_constructor_arguments(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace("[", r"\[")):
        gym.make("CapsuleEDS-v0", **kwargs)


def test_unknown_kwarg_names_the_argument() -> None:
    with pytest.raises(TypeError, match="colour"):
        gym.make("CapsuleEDS-v0", colour="red")


@pytest.mark.parametrize("action,message", [
    (np.zeros(5), r"action: expected shape \(6,\)"),
    (np.array([np.nan, 0, 0, 0, 0, 0]), "action: contains NaN or inf"),
    (np.array([np.inf, 0, 0, 0, 0, 0]), "action: contains NaN or inf"),
])
def test_bad_actions(action: np.ndarray, message: str) -> None:
    env = gym.make("CapsuleEDS-v0", duration_s=1.0).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_vector_bad_actions() -> None:
    venv = gym.make_vec("CapsuleEDS-v0", num_envs=2, **FAST)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="action: expected shape"):
        venv.step(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="NaN or inf"):
        venv.step(np.full((2, 6), np.nan))


def test_render_rgb_array_and_record_video(tmp_path) -> None:
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gym.make("CapsuleEDS-v0", render_mode="rgb_array", duration_s=0.3,
                   coil_ripple=False)
    assert env.metadata["render_fps"] == 100.0
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 640, 3) and frame.dtype == np.uint8
    done = False
    while not done:
        _, _, te, tr, _ = env.step(env.action_space.sample())
        done = te or tr
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000


def test_check_env_with_render() -> None:
    env = gym.make("CapsuleEDS-v0", render_mode="rgb_array", **FAST)
    check_env(env.unwrapped)
