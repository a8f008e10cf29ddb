"""CapsuleEDS-v1: Gymnasium contract, vector/single equivalence, determinism, baselines.

Second part, exact expectations (formerly ``test_env_exact.py``): CapsuleEDS-v1 behaviour
with exact expectations.

Expected values are written here from the definitions documented in ``configs/env.yaml``
and the env docstring, with the attachment-point kinematics of the documented geometry
(``configs/vehicle.yaml``; a point at body coordinates (x, y, z) moves by
dz = roll*y - pitch*x, dy = yaw*x - roll*z). Observations are read by name through
:func:`capsule_gym.envs.sensors.observation_structure`, never by raw index.
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy import signal
from scipy.integrate import solve_ivp

import capsule_gym
from capsule_gym import ENV_ID
from capsule_gym.comfort import weighting_sos
from capsule_gym.config import ConfigError
from capsule_gym.envs.env import CapsuleEDSEnv
from capsule_gym.envs.params import load_env_params
from capsule_gym.envs.sensors import observation_structure
from capsule_gym.physics import core
from capsule_gym.physics.layout import DOF_NAMES
from capsule_gym.physics.params import load_model_config
from capsule_gym.studies.simulate import simulate

FAST = {"duration_s": 2.0, "coil_ripple": False}


@pytest.mark.parametrize("env_id", [ENV_ID, f"capsule_gym:{ENV_ID}"])
@pytest.mark.parametrize("control", ["passive", "active"])
@pytest.mark.parametrize("observation", ["full", "sensors"])
def test_gymnasium_check_env(env_id: str, control: str, observation: str) -> None:
    env = gym.make(env_id, control=control, observation=observation, **FAST)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_registration_is_idempotent() -> None:
    capsule_gym.register_envs()
    capsule_gym.register_envs()
    assert gym.spec(ENV_ID).vector_entry_point is not None


def test_make_vec_is_native_batched() -> None:
    from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

    venv = gym.make_vec(ENV_ID, num_envs=3, **FAST)
    assert isinstance(venv.unwrapped, CapsuleEDSVectorEnv)
    assert venv.unwrapped.batch.n == 3  # one core batch, not three envs
    obs, info = venv.reset(seed=7)
    assert obs.shape == (3, 42) and obs.dtype == np.float32
    venv.close()


def _rollout_single(seed: int, actions: np.ndarray, kwargs: dict) -> list[tuple]:
    env = gym.make(ENV_ID, **kwargs)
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
                                                      on_core_threads: Any) -> None:
    """threads 2: every step of the vector env is handed to the core's helper threads (the
    threshold set to 0), the single envs step alone; the bits must agree."""
    on_core_threads(threads)
    _vector_equals_single(observation)


def _vector_equals_single(observation: str) -> None:
    n, steps = 3, 130  # duration 0.5 s at 100 Hz: two autoresets per sub-env
    kwargs = {"duration_s": 0.5, "coil_ripple": True, "speed_kmh": [350.0, 800.0],
              "observation": observation}
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.2, 1.2, size=(steps, n, 6))
    venv = gym.make_vec(ENV_ID, num_envs=n, autoreset_mode="same_step", **kwargs)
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
        f"env = gym.make({ENV_ID!r}, duration_s=1.0, speed_kmh=[300, 900])\n"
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
    env = gym.make(ENV_ID, design="B", speed_kmh=450.0, control="passive",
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
    for key in ("rms_acc_vertical_m_s2", "rms_acc_vertical"):  # unit-named and the old name
        assert info[key] == pytest.approx(
            res.summary["rms"]["carbody_vertical_acc_mm_s2"] / 1e3, rel=0.02)
    for key in ("rms_acc_lateral_m_s2", "rms_acc_lateral"):
        assert info[key] == pytest.approx(
            res.summary["rms"]["carbody_lateral_acc_mm_s2"] / 1e3, rel=0.02)


def test_zero_action_equals_passive() -> None:
    kw = {"design": "C", "speed_kmh": 700.0, "duration_s": 1.0}
    p = gym.make(ENV_ID, control="passive", **kw)
    a = gym.make(ENV_ID, control="active", **kw)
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
    """The applied force lags the command; with a force weight (0 by default) it costs."""
    env = gym.make(ENV_ID, duration_s=1.0, irregularity="none", coil_ripple=False,
                   config={"env": {"reward": {"force_weight": 0.5}}})
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, 0, 0, 0, 0, 0]))
    act = load_env_params().actuator  # configs/env.yaml: bandwidth and force limit
    tau = 1 / (2 * np.pi * act.bandwidth_hz)
    assert info["actuator_force_N"][0] == pytest.approx(
        1e3 * act.vertical_force_max_kN * (1 - np.exp(-0.01 / tau)), rel=1e-6)
    assert info["reward_terms"]["force_penalty"] < 0


def test_active_force_moves_the_carbody() -> None:
    env = gym.make(ENV_ID, duration_s=1.0, irregularity="none", coil_ripple=False)
    env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(np.array([1.0, 1.0, 1.0, 1.0, 0, 0]))
    q = obs[observation_structure("full")["q"]]
    assert q[DOF_NAMES.index("z_c")] > 0.01  # lifted (scaled displacement)
    assert abs(q[DOF_NAMES.index("y_c")]) < 1e-6


def test_reward_terms_sum_to_reward_and_rms_in_info() -> None:
    env = gym.make(ENV_ID, duration_s=1.0)
    env.reset(seed=1)
    for _ in range(30):
        _, r, _, _, info = env.step(env.action_space.sample())
    assert r == pytest.approx(sum(info["reward_terms"].values()), rel=1e-12)
    assert info["reward_terms"]["comfort"] < 0
    assert info["rms_acc_vertical"] > 0 and info["rms_acc_lateral"] > 0


def test_episode_truncates_at_duration() -> None:
    env = gym.make(ENV_ID, duration_s=0.3, control="passive", coil_ripple=False)
    env.reset(seed=0)
    flags = [env.step(np.zeros(0))[3] for _ in range(30)]
    assert flags == [False] * 29 + [True]


def test_gap_limit_terminates_with_reason_and_no_nan() -> None:
    env = gym.make(ENV_ID, duration_s=5.0, coil_ripple=False,
                   irregularity={"preset": "fra1", "vertical_scale": 20.0})
    env.reset(seed=0)
    for _ in range(500):
        obs, r, te, tr, info = env.step(np.zeros(6))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        if te:
            break
    # the exact penalty of each reason, triggered on purpose: tests/envs/test_env.py
    assert te and info["termination_reason"].startswith(("magnet_gap", "secondary_stroke"))


def test_action_clipped_and_counted() -> None:
    env = gym.make(ENV_ID, duration_s=1.0)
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
    ({"config": {"env": {"reward": {"comfort_knee_m_s2": "big"}}}}, "env.reward.comfort_knee_m_s2"),
    ({"config": {"vehicle": {"bogie_mass_kg": -1.0}}}, "vehicle.bogie_mass_kg"),
    ({"config": {"wheels": {}}}, "config.wheels: unknown key"),
])
def test_bad_constructor_arguments(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace("[", r"\[")):
        gym.make(ENV_ID, **kwargs)


def test_unknown_kwarg_names_the_argument() -> None:
    with pytest.raises(TypeError, match="colour"):
        gym.make(ENV_ID, colour="red")


@pytest.mark.parametrize("action,message", [
    (np.zeros(5), r"action: expected shape \(6,\)"),
    (np.array([np.nan, 0, 0, 0, 0, 0]), "action: contains NaN or inf"),
    (np.array([np.inf, 0, 0, 0, 0, 0]), "action: contains NaN or inf"),
])
def test_bad_actions(action: np.ndarray, message: str) -> None:
    env = gym.make(ENV_ID, duration_s=1.0).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_vector_bad_actions() -> None:
    venv = gym.make_vec(ENV_ID, num_envs=2, **FAST)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="action: expected shape"):
        venv.step(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="NaN or inf"):
        venv.step(np.full((2, 6), np.nan))


def test_render_rgb_array_and_record_video(tmp_path) -> None:
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gym.make(ENV_ID, render_mode="rgb_array", duration_s=0.3,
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
    env = gym.make(ENV_ID, render_mode="rgb_array", **FAST)
    check_env(env.unwrapped)


# ---- exact expectations (formerly test_env_exact.py) --------------------------------------------

ENV = load_env_params()
VEH = load_model_config("A").vehicle
NQ = core.NQ
FULL = observation_structure("full")
SENS = observation_structure("sensors")
QUIET: dict[str, Any] = {"irregularity": "none", "coil_ripple": False}
FORCE_MAX = np.array([ENV.actuator.vertical_force_max_kN] * 4
                     + [ENV.actuator.lateral_force_max_kN] * 2) * 1e3


def _q(obs: np.ndarray, name: str) -> float:
    """Scaled displacement ``name`` of a "full" observation (sign = physical sign)."""
    return float(obs[FULL["q"]][DOF_NAMES.index(name)])


BODY = {"fb": (0, 3, 6, 9, 12), "rb": (1, 4, 7, 10, 13), "c": (2, 5, 8, 11, 14)}


def _point(q: np.ndarray, body: str, x: float, y: float, z: float) -> tuple[float, float]:
    iz, iy, ir, ip, iw = BODY[body]
    return q[iz] + q[ir] * y - q[ip] * x, q[iy] + q[iw] * x - q[ir] * z


def _strokes(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Secondary strokes from the documented geometry: vertical (front left, front right,
    rear left, rear right) and lateral (front, rear), carbody point minus bogie point."""
    lh, bs = 0.5 * VEH.bogie_spacing_m, VEH.secondary_half_track_m
    hc, hb = VEH.secondary_height_carbody_m, VEH.secondary_height_bogie_m
    sv, sl = [], []
    for bogie, xb in (("fb", lh), ("rb", -lh)):
        for y in (bs, -bs):
            sv.append(_point(q, "c", xb, y, hc)[0] - _point(q, bogie, 0.0, y, hb)[0])
        sl.append(_point(q, "c", xb, 0.0, hc)[1] - _point(q, bogie, 0.0, 0.0, hb)[1])
    return np.array(sv), np.array(sl)


def _floor_acc(a5: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertical and lateral acceleration of floor points (x, y, z) from the carbody's
    (bounce, lateral, roll, pitch, yaw) accelerations; a5 (..., 5) -> (..., n_points)."""
    az, ay, ar, ap, aw = (a5[..., k, None] for k in range(5))
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    return az + ar * y - ap * x, ay + aw * x - ar * z


# ------------------------------------------------------------------ reward terms
POINTS = [[0.0, 0.0, 0.0], [8.35, 0.8, 0.5], [-8.35, -0.6, 1.2]]
W_V, W_L, W_F, W_S = 1.0, 0.7, 0.3, 0.2
A_REF, A_MAX = 2e-3, 1.0


def _reward_cfg(form: str, **extra: Any) -> dict[str, Any]:
    rew = {"floor_points_m": POINTS, "vertical_weight": W_V, "lateral_weight": W_L,
           "force_weight": W_F, "stroke_weight": W_S, "comfort_form": form,
           "comfort_knee_m_s2": A_REF, "acc_max_m_s2": A_MAX,
           "stroke_free_fraction": 0.0}  # the stroke cost from zero (its free part: elsewhere)
    rew.update(extra)
    return {"env": {"reward": rew}}


def _c(ms: np.ndarray | float, form: str, a_ref: float = A_REF, a_max: float = A_MAX
       ) -> np.ndarray:
    """configs/env.yaml: c(ms) = log(1 + x) ("log"), or x up to 1 and 1 + ln x above it
    ("mean_square"), of x = min(ms, a_max^2) / a_ref^2."""
    x = np.minimum(np.asarray(ms, dtype=float), a_max ** 2) / a_ref ** 2
    if form == "log":
        return np.log1p(x)
    return np.where(x <= 1.0, x, 1.0 + np.log(np.maximum(x, 1.0)))


def _c_max(form: str, w_v: float = W_V, w_l: float = W_L, w_f: float = W_F,
           w_s: float = W_S, a_ref: float = A_REF, a_max: float = A_MAX) -> float:
    """C_max = (w_v + w_l) c(a_max^2) + w_f + w_s (configs/env.yaml)."""
    return float((w_v + w_l) * _c(a_max ** 2, form, a_ref, a_max) + w_f + w_s)


@pytest.mark.parametrize("form", ["log", "mean_square"])
def test_each_reward_term_on_a_constructed_state(form: str) -> None:
    """From a constructed state (the carbody displaced and moving in all 5 DOF, actuator
    forces applied), one control step: comfort from a DOP853 solve of the same interval
    and the floor points' kinematics, force and stroke penalties from the state at the
    step's end; each term divided by C_max, the reward 1 - cost / C_max."""
    env = CapsuleEDSEnv(control="active", duration_s=1.0, config=_reward_cfg(form), **QUIET)
    env.reset(seed=0)
    b = env.batch
    s0 = np.zeros(core.NS)
    # the actuators at their commanded force and the carbody moving slowly: the
    # accelerations vary little over the interval, where the core's left-point
    # quadrature of the mean square (h = 1 ms) is accurate to ~0.1 %
    s0[[2, 5, 8, 11, 14]] = [8e-3, 6e-3, 2e-3, 4e-4, 3e-4]
    s0[NQ + np.array([2, 5, 8, 11, 14])] = [-2e-2, 1e-2, 3e-3, -1e-3, 8e-4]
    action = np.array([0.5, -0.25, 0.1, 0.75, -0.6, 0.3])
    u = action * FORCE_MAX
    s0[2 * NQ:] = u
    b.fleet.states[0] = s0
    p, prof = b.fleet.params[0].copy(), b.fleet.prof[0].copy()
    interval = 1.0 / env.settings.control_hz
    _, r, te, tr, info = env.step(action)
    terms = info["reward_terms"]

    # comfort: -(w_v c(ms_v) + w_l c(ms_l)), ms the time and floor-point mean square
    sol = solve_ivp(lambda t, s: core.rhs_at(t, s, p, prof, u), (0.0, interval), s0,
                    method="DOP853", rtol=1e-11, atol=1e-14, dense_output=True)
    t = np.linspace(0.0, interval, 2001)
    a5 = np.array([core.rhs_at(tt, sol.sol(tt), p, prof, u)[NQ:2 * NQ][[2, 5, 8, 11, 14]]
                   for tt in t])
    av, al = _floor_acc(a5, np.array(POINTS))
    from scipy.integrate import simpson

    ms_v = simpson(np.mean(av ** 2, axis=1), x=t) / interval
    ms_l = simpson(np.mean(al ** 2, axis=1), x=t) / interval
    assert ms_l > 0.1 * ms_v and ms_v > A_REF ** 2  # both directions matter in this state
    cmax = _c_max(form)
    comfort = -(W_V * _c(ms_v, form) + W_L * _c(ms_l, form)) / cmax
    assert terms["comfort"] == pytest.approx(comfort, rel=3e-3)

    # force penalty: -w_f mean(min((F / F_max)^2, 1)), F the applied force at the end
    force = -W_F * np.mean(np.minimum((u / FORCE_MAX) ** 2, 1.0)) / cmax
    assert terms["force_penalty"] == pytest.approx(force, rel=1e-6)
    np.testing.assert_allclose(info["actuator_force_N"], u, rtol=1e-6)

    # stroke penalty: -w_s x min(the largest (stroke / limit)^2 of the six, 1), strokes of
    # the state at the end of the step
    sv, sl = _strokes(b.fleet.states[0, :NQ])
    lim = ENV.limits
    stroke = -W_S * min(max(np.max((sv / lim.stroke_vertical_m) ** 2),
                            np.max((sl / lim.stroke_lateral_m) ** 2)), 1.0) / cmax
    assert terms["stroke_penalty"] == pytest.approx(stroke, rel=1e-9)
    np.testing.assert_allclose(info["secondary_stroke_m"], np.concatenate([sv, sl]),
                               rtol=1e-9, atol=1e-15)
    assert not te and not tr
    assert terms["offset"] == 1.0
    assert r == pytest.approx(1.0 + comfort + force + stroke, rel=3e-3, abs=1e-9)
    assert 0.0 <= r <= 1.0


def test_stroke_penalty_takes_the_largest_stroke_lateral_included() -> None:
    """With the carbody displaced sideways only, the lateral stroke is the largest of the
    six: the penalty is -w_s (s_l / l_l)^2 / C_max from the documented geometry."""
    env = CapsuleEDSEnv(control="active", duration_s=1.0, config=_reward_cfg("log"),
                        **QUIET)
    env.reset(seed=0)
    s0 = np.zeros(core.NS)
    s0[5] = 0.02  # carbody lateral (m): 0.4 of the lateral stroke limit
    env.batch.fleet.states[0] = s0
    _, _, te, _, info = env.step(np.zeros(6))
    sv, sl = _strokes(env.batch.fleet.states[0, :NQ])
    lim = ENV.limits
    lateral = np.max((sl / lim.stroke_lateral_m) ** 2)
    assert lateral > 10 * np.max((sv / lim.stroke_vertical_m) ** 2) and not te
    expected = -W_S * min(lateral, 1.0) / _c_max("log")
    assert info["reward_terms"]["stroke_penalty"] == pytest.approx(expected, rel=1e-9)


def test_comfort_cost_is_capped_at_a_max() -> None:
    """A mean square above a_max^2 costs c(a_max^2) per axis, the most a step can cost."""
    a_max = 1e-3  # far below the accelerations of the constructed state
    env = CapsuleEDSEnv(control="passive", duration_s=1.0,
                        config=_reward_cfg("log", acc_max_m_s2=a_max), **QUIET)
    env.reset(seed=0)
    env.batch.fleet.states[0, [2, 5, 8]] = [8e-3, 6e-3, 2e-3]
    _, r, *_, info = env.step(np.zeros(0))
    cap = _c(a_max ** 2, "log", a_max=a_max)
    cmax = _c_max("log", a_max=a_max)
    assert info["reward_terms"]["comfort"] == pytest.approx(-(W_V + W_L) * cap / cmax,
                                                            rel=1e-12)
    assert r >= 0.0


def test_iso_weighted_comfort_and_its_filter_reset_per_episode() -> None:
    """iso_weighting: the comfort term of each step is -(w_v c(mean_pts(Wk(a_v)^2)) +
    w_l c(mean_pts(Wd(a_l)^2))) of the floor accelerations sampled at the control rate
    (ISO 2631-1: Wk vertical, Wd horizontal), the filters starting from rest at each
    episode (the reset sample included)."""
    cfg = _reward_cfg("mean_square", iso_weighting=True)
    env = CapsuleEDSEnv(control="passive", duration_s=0.6, coil_ripple=False, config=cfg)
    hz = env.settings.control_hz
    pts = np.array(POINTS)
    for seed in (3, 4):  # the second episode checks the per-episode filter reset
        env.reset(seed=seed)
        samples = [env.batch.rec_a[0, 0, [2, 5, 8, 11, 14]].copy()]
        got = []
        for _ in range(60):
            _, _, _, _, info = env.step(np.zeros(0))
            samples.append(env.batch.rec_a[0, 0, [2, 5, 8, 11, 14]].copy())
            got.append(info["reward_terms"]["comfort"])
        av, al = _floor_acc(np.array(samples), pts)
        wv = signal.sosfilt(weighting_sos("Wk", hz), av, axis=0)[1:]
        wl = signal.sosfilt(weighting_sos("Wd", hz), al, axis=0)[1:]
        want = -(W_V * _c(np.mean(wv ** 2, axis=1), "mean_square")
                 + W_L * _c(np.mean(wl ** 2, axis=1), "mean_square")) / _c_max("mean_square")
        assert np.abs(al).max() > 0 and np.abs(av).max() > 0
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


# ------------------------------------------------------------------ termination
def _limits(**tiny: float) -> dict[str, Any]:
    lim = {"magnet_vertical_m": ENV.limits.magnet_vertical_m,
           "magnet_lateral_m": ENV.limits.magnet_lateral_m,
           "stroke_vertical_m": ENV.limits.stroke_vertical_m,
           "stroke_lateral_m": ENV.limits.stroke_lateral_m}
    lim.update(tiny)
    cfg = _reward_cfg("log")
    cfg["env"]["limits"] = lim
    return cfg


def _quantity(env: CapsuleEDSEnv, which: str) -> float:
    """The limited quantity of the current state, by the documented kinematics: magnet gap
    deviations (bogie point minus guideway input at the magnet) and secondary strokes."""
    q = env.batch.fleet.states[0, :NQ]
    e = env.batch.fleet.exc[0]
    if which.startswith("stroke"):
        sv, sl = _strokes(q)
        return float(np.abs(sv if which == "stroke_vertical_m" else sl).max())
    out = 0.0
    lh, bm, hm = 0.5 * VEH.bogie_spacing_m, VEH.magnet_half_track_m, VEH.magnet_height_m
    del lh
    for b, bogie in enumerate(("fb", "rb")):
        for m, xm in enumerate(VEH.magnet_x_m):
            j = 4 * b + m
            for y in (bm, -bm):
                dz, dy = _point(q, bogie, xm, y, hm)
                val = dz - e[j, 0] if which == "magnet_vertical_m" else dy - e[j, 2]
                out = max(out, abs(val))
    return out


REASONS = {"magnet_vertical_m": "magnet_gap_vertical", "magnet_lateral_m": "magnet_gap_lateral",
           "stroke_vertical_m": "secondary_stroke_vertical",
           "stroke_lateral_m": "secondary_stroke_lateral"}


@pytest.mark.parametrize("which", list(REASONS))
def test_each_limit_ends_the_episode_at_the_step_it_is_crossed(which: str) -> None:
    """A limit set between the quantity's values of an unlimited run ends the episode at
    the first step the quantity exceeds it, with its reason, and adds nothing to that
    step's reward (in [0, 1])."""
    kw: dict[str, Any] = {"control": "passive", "duration_s": 1.0, "coil_ripple": False,
                          "irregularity": "paper"}
    free = CapsuleEDSEnv(config=_limits(), **kw)  # the default limits: never reached here
    free.reset(seed=5)
    values = []
    for _ in range(100):
        assert not free.step(np.zeros(0))[2]
        values.append(_quantity(free, which))
    values_a = np.array(values)
    running = np.maximum.accumulate(values_a)
    limit = float(running[39] + 0.5 * (running[-1] - running[39]))  # crossed after step 40
    k = int(np.argmax(values_a > limit)) + 1
    assert 40 < k < 100

    env = CapsuleEDSEnv(config=_limits(**{which: limit}), **kw)
    env.reset(seed=5)
    n_steps = round(1.0 * env.settings.control_hz)
    for step in range(1, 101):
        _, r, te, tr, info = env.step(np.zeros(0))
        if step < k:
            assert not te
        else:
            break
    assert te and not tr and step == k < n_steps
    assert info["termination_reason"] == REASONS[which]
    assert 0.0 <= r <= 1.0 and "termination_penalty" not in info["reward_terms"]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(0))


def test_non_finite_interval_is_rolled_back_and_terminates() -> None:
    """A state that overflows within the interval: the env reports non_finite_state, the
    state, time and observation are those before the interval (no NaN), comfort is 0."""
    env = CapsuleEDSEnv(control="passive", duration_s=1.0, config=_limits(), **QUIET)
    obs0, _ = env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(0))
    b = env.batch
    b.fleet.states[0, NQ + core.ZF] = 1e150  # runs the magnets far past the fold at once
    before = b.fleet.states[0].copy()
    t_before = float(b.fleet.times[0])
    obs_before = b.observe()[0]
    obs, r, te, tr, info = env.step(np.zeros(0))
    assert te and not tr and info["termination_reason"] == "non_finite_state"
    np.testing.assert_array_equal(b.fleet.states[0], before)
    assert info["time_s"] == t_before
    assert np.all(np.isfinite(obs)) and np.isfinite(r)
    np.testing.assert_array_equal(obs, obs_before)
    assert info["reward_terms"]["comfort"] == 0.0
    with pytest.raises(RuntimeError, match="episode has ended"):
        env.step(np.zeros(0))


def test_step_after_truncation_raises_and_reset_restarts() -> None:
    env = CapsuleEDSEnv(control="passive", duration_s=0.05, **QUIET)
    env.reset(seed=0)
    flags = [env.step(np.zeros(0))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(0))
    env.reset(seed=0)
    assert env.step(np.zeros(0))[3] is False


# ------------------------------------------------------------------ actions
def _run(action: np.ndarray, steps: int = 25) -> tuple[np.ndarray, list[float], int]:
    env = CapsuleEDSEnv(duration_s=1.0, coil_ripple=False)
    env.reset(seed=9)
    obs_l, rew = [], []
    for _ in range(steps):
        obs, r, _, _, info = env.step(action)
        obs_l.append(obs)
        rew.append(r)
    return np.array(obs_l), rew, int(info["action_clipped"])


def test_actions_are_clipped_at_exactly_one() -> None:
    sign = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    o1, r1, c1 = _run(sign)
    o2, r2, c2 = _run(2.0 * sign)
    o3, r3, c3 = _run(0.999 * sign)
    np.testing.assert_array_equal(o1, o2)
    assert r1 == r2
    assert (c1, c2, c3) == (0, 6 * 25, 0)
    assert not np.array_equal(o1, o3)
    assert np.abs(o1 - o3).max() > 0


# (channel, expected sign of: z_c, roll_c, pitch_c, y_c, yaw_c, its bogie's z or y)
CHANNELS = [
    (0, {"z_c": 1, "roll_c": 1, "pitch_c": -1, "z_fb": -1}),   # front left vertical
    (1, {"z_c": 1, "roll_c": -1, "pitch_c": -1, "z_fb": -1}),  # front right vertical
    (2, {"z_c": 1, "roll_c": 1, "pitch_c": 1, "z_rb": -1}),    # rear left vertical
    (3, {"z_c": 1, "roll_c": -1, "pitch_c": 1, "z_rb": -1}),   # rear right vertical
    (4, {"y_c": 1, "yaw_c": 1, "y_fb": -1}),                   # front lateral
    (5, {"y_c": 1, "yaw_c": -1, "y_rb": -1}),                  # rear lateral
]


@pytest.mark.parametrize(("channel", "signs"), CHANNELS)
def test_each_actuator_moves_the_body_it_names(channel: int, signs: dict[str, int]) -> None:
    """Positive lifts the carbody / pushes it left (env docstring) and the bogie the other
    way; a channel at +y (left) rolls the carbody positive (dz = roll * y), one ahead of
    the centre (x > 0) pitches it negative (dz = -pitch * x) and yaws it positive under a
    leftward push (dy = yaw * x)."""
    env = CapsuleEDSEnv(duration_s=1.0, **QUIET)
    env.reset(seed=0)
    a = np.zeros(6)
    a[channel] = 1.0
    for _ in range(10):
        obs, *_ = env.step(a)
    for name, sign in signs.items():
        assert np.sign(_q(obs, name)) == sign, name
        assert abs(_q(obs, name)) > 1e-3, name


@pytest.mark.parametrize(("pair", "moved", "still"), [
    ((0, 1), "z_c", ("roll_c", "y_c", "yaw_c")),   # left + right: bounce, no roll
    ((0, 2), "z_c", ("pitch_c",)),                 # front + rear left: no pitch
    ((4, 5), "y_c", ("yaw_c",)),                   # front + rear lateral: no yaw
])
def test_actuator_pairs_cancel_their_moments(pair: tuple[int, int], moved: str,
                                             still: tuple[str, ...]) -> None:
    env = CapsuleEDSEnv(duration_s=1.0, **QUIET)
    env.reset(seed=0)
    a = np.zeros(6)
    a[list(pair)] = 1.0
    for _ in range(10):
        obs, *_ = env.step(a)
    assert _q(obs, moved) > 1e-2
    for name in still:
        assert abs(_q(obs, name)) < 1e-6 * abs(_q(obs, moved)) + 1e-7, name


# ------------------------------------------------------------------ sensors, reset
def test_sensor_noise_statistics() -> None:
    """At rest on a flat guideway the sensors observation is pure noise: its std per field
    is the configs/env.yaml sigma (accelerometer, gap, stroke), zero mean, white."""
    quiet = CapsuleEDSEnv(control="passive", observation="sensors", duration_s=1.0,
                          config={"env": {"sensors": {"accelerometer_noise_m_s2": 0.0,
                                                      "gap_noise_m": 0.0,
                                                      "stroke_noise_m": 0.0}}}, **QUIET)
    quiet.reset(seed=1)
    clean = np.array([quiet.step(np.zeros(0))[0] for _ in range(20)])
    env = CapsuleEDSEnv(control="passive", observation="sensors", duration_s=4.0, **QUIET)
    env.reset(seed=1)
    obs = np.array([env.step(np.zeros(0))[0] for _ in range(400)], dtype=np.float64)
    op, sen = ENV.observation, ENV.sensors
    fields = [("accelerometer", op.acc_scale_m_s2, sen.accelerometer_noise_m_s2),
              ("gap_vertical", op.gap_scale_m, sen.gap_noise_m),
              ("gap_lateral", op.gap_scale_m, sen.gap_noise_m),
              ("stroke", op.stroke_scale_m, sen.stroke_noise_m)]
    for name, scale, sigma in fields:
        assert np.abs(clean[:, SENS[name]]).max() * scale < 1e-3 * sigma, name
        x = obs[:, SENS[name]] * scale
        n = x.size
        assert x.std() == pytest.approx(sigma, rel=4.5 / np.sqrt(2 * n)), name
        assert abs(x.mean()) < 4.5 * sigma / np.sqrt(n), name
        lag1 = np.mean(x[1:] * x[:-1]) / x.var()
        assert abs(lag1) < 4.5 / np.sqrt(n), name


def test_reset_option_sets_the_speed() -> None:
    env = CapsuleEDSEnv(control="passive", speed_kmh=[400.0, 800.0], duration_s=0.1,
                        **QUIET)
    obs, info = env.reset(seed=0, options={"speed_kmh": 512.0})
    assert info["speed_kmh"] == 512.0
    assert obs[FULL["speed"]][0] == pytest.approx(512.0 / ENV.observation.speed_scale_kmh)
    _, info = env.reset(seed=0)
    assert 400.0 <= info["speed_kmh"] <= 800.0 and info["speed_kmh"] != 512.0
    with pytest.raises(ConfigError, match="options.speed_kmh"):
        env.reset(options={"speed_kmh": 900.0})


def test_vector_reset_with_one_seed_seeds_sub_env_i_with_seed_plus_i() -> None:
    """Documented in the vector env: reset(seed=s) seeds sub-environment i with s + i; each
    sub-env then runs the episode of a single env reset with that seed."""
    from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

    kw: dict[str, Any] = {"control": "passive", "duration_s": 0.2, "coil_ripple": False}
    venv = CapsuleEDSVectorEnv(num_envs=3, **kw)
    obs, _ = venv.reset(seed=40)
    traj = [obs.copy()]
    for _ in range(15):
        traj.append(venv.step(np.zeros((3, 0)))[0].copy())
    venv.close()
    for i in range(3):
        env = CapsuleEDSEnv(**kw)
        one = [env.reset(seed=40 + i)[0]]
        one += [env.step(np.zeros(0))[0] for _ in range(15)]
        np.testing.assert_array_equal(np.array(traj)[:, i], np.array(one))
    assert not np.array_equal(np.array(traj)[:, 0], np.array(traj)[:, 1])


def test_termination_adds_nothing_to_the_reward() -> None:
    """The reward stays in [0, 1] and termination adds nothing."""
    cfg = _reward_cfg("log")
    env = CapsuleEDSEnv(control="passive", duration_s=1.0, config=cfg, **QUIET)
    env.reset(seed=0)
    env.batch.fleet.states[0, NQ + core.ZF] = 1e150  # overflows within the interval
    _, r, te, _, info = env.step(np.zeros(0))
    assert te and info["termination_reason"] == "non_finite_state"
    assert info["reward_terms"]["offset"] == 1.0
    assert 1.0 - r == pytest.approx(-sum(v for k, v in info["reward_terms"].items()
                                          if k != "offset"), abs=1e-12)
    assert 0.0 <= r <= 1.0


def test_gap_penalty_takes_the_largest_magnet_gap_with_its_free_fraction() -> None:
    """With the front bogie lifted by z (m) and nothing else displaced, every front magnet's
    vertical gap deviation is z (no irregularity, no ripple) and the rear ones 0: the gap
    penalty is -w_g min(max(z / l_m - d, 0)^2 / (1 - d)^2, 1) / C_max, d the free fraction,
    l_m the magnet's vertical limit; with w_g = 0 it is 0 (the v0 reward)."""
    from capsule_gym.physics.layout import ZF

    lim = ENV.limits
    w_g, d = 3.0, 0.5
    for z in (0.4 * lim.magnet_vertical_m, 0.8 * lim.magnet_vertical_m):
        env = CapsuleEDSEnv(control="active", duration_s=1.0, config=_reward_cfg(
            "log", gap_weight=w_g, stroke_free_fraction=d), **QUIET)
        env.reset(seed=0)
        s0 = np.zeros(core.NS)
        s0[ZF] = z
        env.batch.fleet.states[0] = s0
        _, _, te, _, info = env.step(np.zeros(6))
        gap = float(np.max(np.abs(env.batch.gap_z[0])))  # the state at the step's end
        assert gap == pytest.approx(z, rel=0.05)  # the bogie moved little in 10 ms
        cmax = _c_max("log") + w_g
        want = -w_g * min(max(gap / lim.magnet_vertical_m - d, 0.0) ** 2 / (1 - d) ** 2,
                          1.0) / cmax
        assert info["reward_terms"]["gap_penalty"] == pytest.approx(want, rel=1e-9, abs=1e-15)
        assert (want == 0.0) == (z < d * lim.magnet_vertical_m) and not te
    env = CapsuleEDSEnv(control="active", duration_s=1.0, config=_reward_cfg("log"),
                        **QUIET)
    env.reset(seed=0)
    s0 = np.zeros(core.NS)
    s0[ZF] = 0.8 * lim.magnet_vertical_m
    env.batch.fleet.states[0] = s0
    _, _, _, _, info = env.step(np.zeros(6))
    assert info["reward_terms"]["gap_penalty"] == 0.0


def test_sensors_object_states_what_each_mode_carries() -> None:
    """EnvSettings.sensors: the mode's attributes agree with its published fields, and the
    accelerometer map is the small-rotation kinematics at the actuator points
    (dz = z + y roll - x pitch, dy = y + x yaw - h roll), written here independently."""
    from capsule_gym.envs.sensors import OBSERVATION_MODES
    from capsule_gym.envs.settings import make_settings

    for mode in OBSERVATION_MODES:
        s = make_settings(observation=mode, duration_s=0.1).sensors
        assert s.is_full == ("q" in s.fields) == (mode != "sensors"
                                                  and not mode.startswith("sensors_"))
        assert s.measures == ("accelerometer" in s.fields) == mode.startswith("sensors")
        assert s.has_preview == ("preview_vertical" in s.fields) == mode.endswith("_preview")
        assert s.has_variation == (mode == "privileged")
    veh = make_settings(duration_s=0.1).model.vehicle
    m = make_settings(duration_s=0.1).sensors.acc_matrix
    lx, bs, hc = 0.5 * veh.bogie_spacing_m, veh.secondary_half_track_m, \
        veh.secondary_height_carbody_m
    a = np.array([0.3, -0.2, 0.05, 0.07, -0.04])  # bounce, lateral, roll, pitch, yaw
    want = [a[0] + y * a[2] - x * a[3] for x in (lx, -lx) for y in (bs, -bs)]
    want += [a[1] + x * a[4] - hc * a[2] for x in (lx, -lx)]
    assert np.allclose(m @ a, want)


def test_privileged_observation_publishes_state_guideway_and_draw() -> None:
    """``privileged``: the full state, the guideway under every magnet (the core's input),
    the preview noise-free, and the draw as (value - nominal) / nominal, checked against
    the core's arrays, info["variation"] and the nominal vehicle of configs/."""
    import gymnasium as gym

    env = gym.make("CapsuleEDS-v1", observation="privileged", variation="realistic",
                   duration_s=0.2)
    obs, info = env.reset(seed=3)
    st = env.unwrapped.observation_structure  # type: ignore[attr-defined]
    assert obs.shape == (st["variation"].stop,)
    b = env.unwrapped.batch  # type: ignore[attr-defined]
    op = ENV.observation
    g = obs[st["guideway"]].reshape(-1, 4)
    np.testing.assert_allclose(g[:, 0] * op.gap_scale_m, b.fleet.exc[0, :, 0], rtol=1e-6,
                               atol=1e-9)
    np.testing.assert_allclose(g[:, 3] * op.velocity_scale_m_s, b.fleet.exc[0, :, 3],
                               rtol=1e-6, atol=1e-8)
    zp, _ = b.guideway_preview()  # exact here, though the gap sensors are noisy
    np.testing.assert_allclose(obs[st["guideway_vertical"]] * op.gap_scale_m, zp[0],
                               rtol=1e-6, atol=1e-9)
    v = obs[st["variation"]]
    mass = info["variation"]["carbody_mass_kg"]
    assert v[0] == pytest.approx(mass / VEH.carbody_mass_kg - 1.0, rel=1e-5)
    env.close()
