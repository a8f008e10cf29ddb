"""Classical controllers: one interface on single and vector envs, and they work.

Second part, exact expectations (formerly ``test_controllers_exact.py``): Classical
controllers on constructed observations, against their documented laws.

Skyhook (module docstring of ``capsule_gym.control.controllers``): at each actuator point
F = c_sec * stroke rate - c_sky * v_abs, with c_sec the passive damper there (half of
c_sv per side, c_sl per bogie) and v_abs the carbody point's absolute velocity; from
sensors the velocity is the complementary filter of the accelerometers and the height above
the guideway (its branches sum to one; a constant accelerometer bias b gives the velocity
error b t e^(-w t) (order 2), b (t + w t^2) e^(-w t) (order 3), written here from the
Laplace inverse of 1 / (s + w)^2 and (s + 3 w) / (s + w)^3), or the leaky integral
v' = a - 2 pi f_hp v of the accelerometer. The
kinematics of the actuator points is written here from configs/vehicle.yaml. LQR: the
closed loop it makes with the linearised plant is stable, and the gain used at a speed is
the one designed at the nearest grid speed.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy.linalg import expm

from capsule_gym import ENV_ID
from capsule_gym.config import ConfigError
from capsule_gym.control.controllers import LQRController, load_gains, lqr_gain
from capsule_gym.control.evaluate import run_episodes
from capsule_gym.control.factory import make_controller
from capsule_gym.control.skyhook import (
    SkyhookController,
    SkyhookGains,
    complementary_velocity_filter,
)
from capsule_gym.envs.sensors import observation_size, observation_structure
from capsule_gym.envs.settings import make_settings
from capsule_gym.physics import core
from capsule_gym.physics.linear import linearize

SHORT = {"design": "B", "speed_kmh": 600.0, "duration_s": 5.0, "coil_ripple": False}


def _mean_rms(ms) -> tuple[float, float]:
    return (float(np.mean([m.rms_acc_vertical for m in ms])),
            float(np.mean([m.rms_acc_lateral for m in ms])))


@pytest.fixture(scope="module")
def passive_rms() -> tuple[float, float]:
    kw = {**SHORT, "control": "passive"}
    ctl = make_controller("passive", make_settings(**kw))
    return _mean_rms(run_episodes(ctl.act, [7, 8], kw))


@pytest.mark.parametrize("name,observation", [("skyhook", "sensors"), ("skyhook", "full"),
                                              ("lqr", "full")])
def test_controller_lowers_rms_against_passive(passive_rms, name: str, observation: str
                                               ) -> None:
    kw = {**SHORT, "observation": observation}
    ctl = make_controller(name, make_settings(**kw))
    v, lat = _mean_rms(run_episodes(ctl.act, [7, 8], kw, reset=ctl.reset))
    assert v < 0.8 * passive_rms[0]
    assert lat < 0.8 * passive_rms[1]


@pytest.mark.parametrize("name", ["passive", "skyhook", "lqr"])
def test_same_interface_single_and_vector(name: str) -> None:
    kw = {**SHORT, "duration_s": 0.2}
    st = make_settings(**kw)
    ctl = make_controller(name, st)
    env = gym.make(ENV_ID, **kw)
    obs, _ = env.reset(seed=0)
    ctl.reset(1)
    a = ctl.act(obs)
    assert a.shape == (6,) and a.dtype == np.float32
    env.step(a)
    venv = gym.make_vec(ENV_ID, num_envs=3, **kw)
    obs, _ = venv.reset(seed=0)
    ctl.reset(3)
    acts = ctl.act(obs)
    assert acts.shape == (3, 6)
    venv.step(acts)
    assert np.all(np.abs(acts) <= 1.0)


def test_lqr_needs_full_state() -> None:
    with pytest.raises(ConfigError, match="lqr: needs observation='full'"):
        make_controller("lqr", make_settings(**{**SHORT, "observation": "sensors"}))


def test_unknown_controller() -> None:
    with pytest.raises(ConfigError, match="controller: 'pid' is not known; allowed values"):
        make_controller("pid", make_settings(**SHORT))


def test_gains_come_from_the_tuning_file() -> None:
    from capsule_gym.control.controllers import load_gains

    g = load_gains("A")
    assert g.skyhook.c_vertical_N_s_m > 0
    assert g.lqr.tuned_rms_mm_s2 is not None


def test_gains_file_is_validated(tmp_path: Path) -> None:
    """A gains file goes through the validated loader: unknown keys and bad values are
    one-line errors naming the field."""
    from capsule_gym.config import ConfigError
    from capsule_gym.control.controllers import load_gains

    bad = tmp_path / "controllers.yaml"
    bad.write_text("A:\n  skyhook: {c_vertical_N_s_m: 1.0, c_lateral_N_s_m: 1.0, gain: 2}\n"
                   "  lqr: {force_weight: 0.01, stroke_weight: 0.1}\n")
    with pytest.raises(ConfigError, match=r"controllers\.A\.skyhook\.gain: unknown key"):
        load_gains("A", bad)
    bad.write_text("A:\n  skyhook: {c_vertical_N_s_m: -1.0, c_lateral_N_s_m: 1.0}\n"
                   "  lqr: {force_weight: 0.01, stroke_weight: 0.1}\n")
    with pytest.raises(ConfigError, match="c_vertical_N_s_m"):
        load_gains("A", bad)


POLICIES = Path(__file__).resolve().parents[2] / "policies"


@pytest.mark.parametrize("design", sorted(p.name for p in POLICIES.iterdir() if p.is_dir())
                         if POLICIES.is_dir() else [])
def test_shipped_policy_lowers_rms_against_passive(design: str) -> None:
    """Each shipped policy folder (``<design>``, ``<design>_preview``, the sensor-based
    ``<design>_sensors[_preview]`` and the adaptive LQGs ``<design>_adaptive[_seed<k>]``)
    runs in the env it was trained for and lowers the RMS
    against passive."""
    pytest.importorskip("stable_baselines3")
    import json

    from capsule_gym.control.factory import load_policy
    from capsule_gym.control.policy_env import policy_env_kwargs

    meta = json.loads((POLICIES / design / "meta.json").read_text())
    assert design.split("_")[0] == meta["design"] and "train" in meta["command"]
    # the nominal vehicle on the default guideway for both (a policy trained on varied
    # vehicles and guideways records them as its env arguments)
    base = {"design": meta["design"], "speed_kmh": 600.0, "duration_s": 5.0,
            "coil_ripple": False, "variation": "none", "irregularity": "paper"}
    kw_p = {**base, "control": "passive"}
    passive = _mean_rms(run_episodes(make_controller("passive", make_settings(**kw_p)).act,
                                     [7, 8], kw_p))
    kw = policy_env_kwargs(POLICIES / design, **base)
    pol = load_policy(POLICIES / design, make_settings(**kw))
    v, lat = _mean_rms(run_episodes(pol.act, [7, 8], kw, reset=pol.reset))
    assert v < 0.8 * passive[0] and lat < 0.8 * passive[1]


# ---- exact expectations (formerly test_controllers_exact.py) ------------------------------------

NQ = core.NQ
BODY = {"fb": (0, 3, 6, 9, 12), "rb": (1, 4, 7, 10, 13), "c": (2, 5, 8, 11, 14)}


def _point(q: np.ndarray, body: str, x: float, y: float, z: float) -> tuple[float, float]:
    iz, iy, ir, ip, iw = BODY[body]
    return q[iz] + q[ir] * y - q[ip] * x, q[iy] + q[iw] * x - q[ir] * z


def _actuator_points(veh: object, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Carbody absolute velocity and stroke rate at the 6 actuator points (4 vertical at
    (+-l/2, +-b_s), 2 lateral at (+-l/2, 0), at h_c / h_b)."""
    lh = 0.5 * veh.bogie_spacing_m  # type: ignore[attr-defined]
    bs = veh.secondary_half_track_m  # type: ignore[attr-defined]
    hc = veh.secondary_height_carbody_m  # type: ignore[attr-defined]
    hb = veh.secondary_height_bogie_m  # type: ignore[attr-defined]
    v_abs, rate = [], []
    for bogie, xb in (("fb", lh), ("rb", -lh)):
        for y in (bs, -bs):
            vc = _point(dq, "c", xb, y, hc)[0]
            v_abs.append(vc)
            rate.append(vc - _point(dq, bogie, 0.0, y, hb)[0])
    for bogie, xb in (("fb", lh), ("rb", -lh)):
        vc = _point(dq, "c", xb, 0.0, hc)[1]
        v_abs.append(vc)
        rate.append(vc - _point(dq, bogie, 0.0, 0.0, hb)[1])
    return np.array(v_abs), np.array(rate)


def _full_obs(settings: object, q: np.ndarray, dq: np.ndarray, speed_kmh: float
              ) -> np.ndarray:
    env = settings.env  # type: ignore[attr-defined]
    op = env.observation
    st = observation_structure("full")
    obs = np.zeros(st["speed"].stop)
    rot = np.arange(NQ) >= 6  # 6 translations, then 9 rotations (Eq. 37 order)
    obs[st["q"]] = q / np.where(rot, op.rotation_scale_rad, op.displacement_scale_m)
    obs[st["dq"]] = dq / np.where(rot, op.rotation_rate_scale_rad_s, op.velocity_scale_m_s)
    obs[st["speed"]] = speed_kmh / op.speed_scale_kmh
    return obs.astype(np.float32)


def _force_max(settings: object) -> np.ndarray:
    act = settings.env.actuator  # type: ignore[attr-defined]
    return np.array([act.vertical_force_max_kN] * 4 + [act.lateral_force_max_kN] * 2) * 1e3


@pytest.mark.parametrize("observation", ["full", "full_preview"])
def test_skyhook_full_state_law(observation: str) -> None:
    """On both observations that carry the state (``full_preview`` once raised a KeyError:
    it took the sensors' path), the law on the state's velocities."""
    s = make_settings(design="A", speed_kmh=600.0, observation=observation)
    veh = s.model.vehicle
    gains = SkyhookGains(c_vertical_N_s_m=3.0e4, c_lateral_N_s_m=2.0e4, cancel_passive=True)
    ctl = SkyhookController(s, gains)
    rng = np.random.default_rng(0)
    dq = 1e-3 * rng.standard_normal(NQ)
    dq[6:] *= 0.05  # rotation rates (rad/s) in proportion
    obs = _full_obs(s, np.zeros(NQ), dq, 600.0)
    if observation == "full_preview":  # the state's fields first, then a preview
        size = observation_structure(observation)["speed"].stop
        obs = np.concatenate([obs, np.full(observation_size(observation) - size, 0.5,
                                           dtype=np.float32)])
    # the controller reads the float32 observation: use the same rounded rates
    st = observation_structure("full")
    op = s.env.observation
    rot = np.arange(NQ) >= 6
    dq32 = obs[st["dq"]].astype(np.float64) * np.where(
        rot, op.rotation_rate_scale_rad_s, op.velocity_scale_m_s)
    v_abs, rate = _actuator_points(veh, dq32)
    c_sec = np.array([0.5 * veh.secondary_vertical_damping_N_s_m] * 4
                     + [veh.secondary_lateral_damping_N_s_m] * 2)
    c_sky = np.array([3.0e4] * 4 + [2.0e4] * 2)
    want = (c_sec * rate - c_sky * v_abs) / _force_max(s)
    assert np.abs(want).max() < 1.0  # unclipped
    ctl.reset(1)
    np.testing.assert_allclose(ctl.act(obs), want, rtol=1e-5, atol=1e-7)


def test_skyhook_sensors_integrator() -> None:
    """Constant accelerometer readings a and constant strokes for k steps: v_k =
    a dt (1 - d^k) / (1 - d), d = exp(-2 pi f_hp dt), and F = -c_sky v_k."""
    s = make_settings(design="A", speed_kmh=600.0, observation="sensors")
    gains = SkyhookGains(c_vertical_N_s_m=3.0e4, c_lateral_N_s_m=2.0e4, highpass_hz=0.5,
                         velocity_estimate="leaky")
    ctl = SkyhookController(s, gains)
    st = observation_structure("sensors")
    op = s.env.observation
    acc = np.array([0.02, -0.01, 0.015, 0.005, -0.02, 0.01])
    obs = np.zeros(st["speed"].stop, dtype=np.float32)
    obs[st["accelerometer"]] = acc / op.acc_scale_m_s2
    obs[st["stroke"]] = 0.3
    obs[st["speed"]] = 0.6
    acc32 = obs[st["accelerometer"]].astype(np.float64) * op.acc_scale_m_s2
    ctl.reset(1)
    dt = 1.0 / s.control_hz
    d = math.exp(-2 * math.pi * 0.5 * dt)
    c_sky = np.array([3.0e4] * 4 + [2.0e4] * 2)
    for k in range(1, 31):
        a = ctl.act(obs)
        v = acc32 * dt * (1 - d ** k) / (1 - d)
        np.testing.assert_allclose(a, -c_sky * v / _force_max(s), rtol=1e-5, atol=1e-7)



@pytest.mark.parametrize("order", [2, 3])
def test_skyhook_constant_accelerometer_bias_leaves_no_steady_velocity_error(order: int
                                                                            ) -> None:
    """At rest, then a constant accelerometer reading b on every channel (a bias): the
    complementary estimate is the step response of H(s) / s, b t e^(-w t) (order 2) or
    b (t + w t^2) e^(-w t) (order 3), which returns to zero; the leaky integrator's stays at
    b / w."""
    s = make_settings(design="A", speed_kmh=600.0, observation="sensors")
    f_hz = 0.5
    c = np.array([3.0e4] * 4 + [2.0e4] * 2)
    st = observation_structure("sensors")
    op = s.env.observation
    bias = np.array([0.005, -0.005, 0.004, -0.003, 0.005, -0.002])  # m/s^2: +-0.5 mg
    rest = np.zeros(st["speed"].stop, dtype=np.float32)
    rest[st["speed"]] = 0.6
    obs = rest.copy()
    obs[st["accelerometer"]] = bias / op.acc_scale_m_s2
    b32 = obs[st["accelerometer"]].astype(np.float64) * op.acc_scale_m_s2
    w, dt = 2 * math.pi * f_hz, 1.0 / s.control_hz
    for est in ("complementary", "leaky"):
        ctl = SkyhookController(s, SkyhookGains(c[0], c[-1], highpass_hz=f_hz,
                                                velocity_estimate=est,
                                                complementary_order=order))
        ctl.reset(1)
        ctl.act(rest)
        for k in range(1, 3001):  # 30 s: 94 time constants
            v = -ctl.act(obs).astype(np.float64) * _force_max(s) / c
            t = k * dt
            if est == "leaky":
                want = b32 * dt * (1 - math.exp(-w * t)) / (1 - math.exp(-w * dt))
            elif order == 2:
                want = b32 * t * math.exp(-w * t)
            else:
                want = b32 * (t + w * t * t) * math.exp(-w * t)
            np.testing.assert_allclose(v, want, rtol=1e-4, atol=1e-9)
        if est == "complementary":
            assert np.abs(v).max() < 1e-9  # no steady error
        else:
            # the leaky one's b / w (the discrete integrator's, to first order in w dt)
            np.testing.assert_allclose(v, b32 / w, rtol=w * dt)


@pytest.mark.parametrize("order", [2, 3])
def test_complementary_filter_branches_sum_to_one(order: int) -> None:
    """v = Ga a + Gh h with a = s v and h = v / s: Ga(s) s + Gh(s) / s = 1 at every
    frequency, the accelerometer branch Ga(s) s = H has a double zero at s = 0 (a bias gives
    no steady error) and the height branch Gh(s) / s = 1 - H is one there."""
    a, b, c, d = complementary_velocity_filter(0.2, order)
    for om in (1e-4, 0.1, 1.0, 1.26, 10.0, 300.0):
        s = 1j * om
        g = (c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b) + d)[0]
        assert abs(g[0] * s + g[1] / s - 1.0) < 1e-9
        if om == 1e-4:
            assert abs(g[0] * s) < 1e-6 and abs(g[1] / s - 1.0) < 1e-3


@pytest.mark.parametrize("order", [2, 3])
def test_skyhook_complementary_estimate_follows_a_consistent_motion(order: int) -> None:
    """A carbody bouncing and swaying, h(t) = A sin(W t) at every actuator point, with the
    bogies still on a flat guideway: strokes h, gaps 0, accelerometers h''. The estimate
    (force / -c_sky, passive damper not cancelled) follows dh/dt = A W cos(W t) within the
    rectangle rule's error once the start transient has decayed."""
    s = make_settings(design="A", speed_kmh=600.0, observation="sensors")
    c = 1.0e3
    ctl = SkyhookController(s, SkyhookGains(c, c, highpass_hz=0.5, cancel_passive=False,
                                            velocity_estimate="complementary",
                                            complementary_order=order))
    st = observation_structure("sensors")
    op = s.env.observation
    amp, om, dt = 1e-3, 2 * math.pi * 1.0, 1.0 / s.control_hz
    ctl.reset(1)
    err = []
    for k in range(1000):
        t = k * dt
        obs = np.zeros(st["speed"].stop, dtype=np.float32)
        obs[st["speed"]] = 0.6
        obs[st["stroke"]] = amp * math.sin(om * t) / op.stroke_scale_m
        obs[st["accelerometer"]] = -amp * om * om * math.sin(om * t) / op.acc_scale_m_s2
        v = -ctl.act(obs).astype(np.float64) * _force_max(s) / c
        if t > 8.0:
            err.append(np.abs(v - amp * om * math.cos(om * t)).max())
    assert max(err) < 0.05 * amp * om


def test_skyhook_bad_options_refused_in_one_line() -> None:
    for kw, match in (({"velocity_estimate": "kalman"},
                       r"^velocity_estimate: 'kalman' is not allowed; allowed values: "
                       r"'leaky', 'complementary'$"),
                      ({"complementary_order": 4},
                       r"^complementary_order: 4 is not allowed; allowed values: 2, 3$"),
                      # a float or a bool equal to an order is no order (3.0 once passed,
                      # then np.full(3.0, ...) raised a TypeError)
                      ({"complementary_order": 3.0},
                       r"^complementary_order: 3\.0 is not allowed; allowed values: 2, 3$"),
                      ({"complementary_order": True},
                       r"^complementary_order: True is not allowed; allowed values: 2, 3$"),
                      ({"cancel_vertical": 1.5}, r"^cancel_vertical: must be in \[0, 1\]")):
        with pytest.raises(ConfigError, match=match):
            SkyhookGains(1.0, 1.0, **kw)  # type: ignore[arg-type]


def _zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = b.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = a * dt, b * dt
    e = expm(blk)
    return e[:n, :n], e[:n, n:]


def test_lqr_closes_a_stable_loop_with_the_nearest_speed_gain() -> None:
    s = make_settings(design="A", speed_kmh=[300.0, 900.0], observation="full")
    weights = load_gains("A").lqr
    ctl = LQRController(s, weights)
    speed = 620.0  # nearest grid speed 600
    # probe the controller's (linear) law column by column with tiny states
    fmax = _force_max(s)
    eps_q, eps_v = 1e-6, 1e-5
    k_probe = np.zeros((6, 2 * NQ))
    for i in range(2 * NQ):
        q, dq = np.zeros(NQ), np.zeros(NQ)
        eps = eps_q if i < NQ else eps_v
        (q if i < NQ else dq)[i % NQ] = eps
        ctl.reset(1)
        obs = _full_obs(s, q, dq, speed)
        k_probe[:, i] = -ctl.act(obs).astype(np.float64) * fmax / eps
    # the probe equals the state part of the gain designed at 600 km/h
    k600 = lqr_gain(s, 600.0, weights)[:, :2 * NQ]
    np.testing.assert_allclose(k_probe, k600, rtol=2e-3, atol=2e-3 * np.abs(k600).max())
    # and it stabilises the plant at the actual speed (actuator lag included)
    lin = linearize(s.model, speed)
    tau = s.env.actuator.tau_s
    nx, nu = lin.A.shape[0], lin.B.shape[1]
    a_aug = np.block([[lin.A, lin.B], [np.zeros((nu, nx)), -np.eye(nu) / tau]])
    b_aug = np.vstack([np.zeros((nx, nu)), np.eye(nu) / tau])
    ad, bd = _zoh(a_aug, b_aug, 1.0 / s.control_hz)
    k_full = lqr_gain(s, 600.0, weights)
    rho = np.abs(np.linalg.eigvals(ad - bd @ k_full)).max()
    rho_probe = np.abs(np.linalg.eigvals(
        ad - bd @ np.hstack([k_probe, k_full[:, 2 * NQ:]]))).max()
    assert rho < 1.0 and rho_probe < 1.0


@pytest.mark.parametrize("observation", ["full", "sensors"])
def test_sensors_accelerometers_equal_the_point_kinematics(observation: str) -> None:
    """Noise off: the sensors observation's accelerometers equal the carbody accelerations
    of the "full" observation carried to the actuator points (same seed, same run)."""
    from capsule_gym.envs.env import CapsuleEDSEnv

    quiet = {"env": {"sensors": {"accelerometer_noise_m_s2": 0.0, "gap_noise_m": 0.0,
                                 "stroke_noise_m": 0.0}}}
    full = CapsuleEDSEnv(control="passive", observation="full", duration_s=1.0,
                         coil_ripple=False, config=quiet)
    sens = CapsuleEDSEnv(control="passive", observation=observation, duration_s=1.0,
                         coil_ripple=False, config=quiet)
    full.reset(seed=4)
    sens.reset(seed=4)
    veh = full.settings.model.vehicle
    op = full.settings.env.observation
    lh, bs, hc = 0.5 * veh.bogie_spacing_m, veh.secondary_half_track_m, \
        veh.secondary_height_carbody_m
    fs, ss = observation_structure("full"), observation_structure(observation)
    for _ in range(40):
        of, *_ = full.step(np.zeros(0))
        os_, *_ = sens.step(np.zeros(0))
    a5 = of[fs["carbody_acc"]].astype(np.float64) * np.array(
        [op.acc_scale_m_s2] * 2 + [op.rotation_acc_scale_rad_s2] * 3)
    az, ay, ar, ap, aw = a5
    want = [az + ar * y - ap * x for x in (lh, -lh) for y in (bs, -bs)]
    want += [ay + aw * x - ar * hc for x in (lh, -lh)]
    if observation == "sensors":
        got = os_[ss["accelerometer"]].astype(np.float64) * op.acc_scale_m_s2
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-6 * np.abs(want).max())
    else:
        np.testing.assert_array_equal(of, os_)


def test_lqr_designs_for_a_slow_actuator() -> None:
    """A 4 Hz actuator lag beside the fast EDS modes made scipy's balanced QZ reordering fail
    (a raw ValueError from inside scipy); the LQR and the preview LQR are designed, and the
    closed loop they give is stable (every eigenvalue of Ad - Bd K inside the unit circle)."""
    from capsule_gym.control.controllers import _lqr_problem, lqr_gain, preview_lqr_gain

    st = make_settings(design="A", config={"env": {"actuator": {"bandwidth_hz": 4.0}}})
    w = load_gains("A").lqr
    k = lqr_gain(st, 600.0, w)
    ad, bd, *_ = _lqr_problem(st, 600.0, w)
    assert np.abs(np.linalg.eigvals(ad - bd @ k)).max() < 1.0
    kx, kw, _ = preview_lqr_gain(st, 600.0, w)
    assert np.allclose(kx, k) and np.isfinite(kw).all()
