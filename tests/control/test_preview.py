"""The guideway preview observation and the preview LQR."""

from __future__ import annotations

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control.controllers import (
    LQRWeights,
    PreviewLQRController,
    _lqr_problem,
    load_gains,
    preview_line,
    preview_lqr_gain,
)
from capsule_gym.control.evaluate import run_episodes
from capsule_gym.control.factory import make_controller
from capsule_gym.envs.env import CapsuleEDSEnv
from capsule_gym.envs.sensors import PREVIEW_POINTS, observation_structure
from capsule_gym.envs.settings import make_settings
from capsule_gym.physics.layout import EXC_Y, EXC_Z
from capsule_gym.physics.params import load_model_config

VEH = load_model_config("A").vehicle
#: track span of the preview, from the rearmost to the leading magnet (the vehicle's
#: geometry, configs/vehicle.yaml)
HALF = 0.5 * VEH.bogie_spacing_m + max(abs(x) for x in VEH.magnet_x_m)
NOISELESS = {"env": {"sensors": {"accelerometer_noise_m_s2": 0.0, "gap_noise_m": 0.0,
                                 "stroke_noise_m": 0.0}}}


def _preview(env: CapsuleEDSEnv, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    st = env.observation_structure
    scale = env.settings.env.observation.gap_scale_m
    return obs[st["preview_vertical"]] * scale, obs[st["preview_lateral"]] * scale


@pytest.mark.parametrize("mode,base", [("full_preview", "full"),
                                       ("sensors_preview", "sensors")])
def test_preview_modes_extend_their_base_mode(mode: str, base: str) -> None:
    """The preview modes are the base mode's fields, unchanged, plus 2 x 32 samples."""
    st, sb = observation_structure(mode), observation_structure(base)
    assert {k: v for k, v in st.items() if k in sb} == sb
    assert st["preview_vertical"].stop - st["preview_vertical"].start == PREVIEW_POINTS
    assert st["preview_lateral"].start == st["preview_vertical"].stop
    env = CapsuleEDSEnv(observation=mode, duration_s=1.0, coil_ripple=False)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (st["preview_lateral"].stop,)


def test_preview_ends_are_the_inputs_at_the_rearmost_and_the_leading_magnet() -> None:
    """Noise off: the first preview sample is the guideway input the core applies at the
    rearmost magnet, the last the one at the leading magnet (the core's own ``exc``)."""
    env = CapsuleEDSEnv(observation="full_preview", duration_s=2.0, coil_ripple=False,
                        config=NOISELESS)
    obs, _ = env.reset(seed=4)
    offs = env.batch.fleet.params[0]
    from capsule_gym.physics import core

    pos = offs[core.P_XPOS:core.P_XPOS + core.NPOS]
    rear, lead = int(np.argmin(pos)), int(np.argmax(pos))
    assert pos[lead] == pytest.approx(HALF) and pos[rear] == pytest.approx(-HALF)
    moved = 0.0
    for _ in range(120):
        obs, *_ = env.step(np.zeros(6))
        z, y = _preview(env, obs)
        e = env.batch.fleet.exc[0]
        assert z[0] == pytest.approx(e[rear, EXC_Z], rel=1e-6, abs=1e-11)
        assert z[-1] == pytest.approx(e[lead, EXC_Z], rel=1e-6, abs=1e-11)
        assert y[0] == pytest.approx(e[rear, EXC_Y], rel=1e-6, abs=1e-11)
        assert y[-1] == pytest.approx(e[lead, EXC_Y], rel=1e-6, abs=1e-11)
        moved = max(moved, abs(z[-1]))
    assert moved > 1e-5  # the guideway is not flat here


def test_preview_holds_only_what_the_front_bogie_has_measured() -> None:
    """At a speed where the preview span takes exactly 12 control steps, what the leading
    magnet measures now is what the rearmost magnet meets 12 steps later: the preview is
    the past input at the front, which is the future input at the rear."""
    span = 2 * HALF
    speed_kmh = span / 0.12 * 3.6
    env = CapsuleEDSEnv(observation="full_preview", speed_kmh=speed_kmh, duration_s=2.0,
                        coil_ripple=False, config=NOISELESS)
    obs, _ = env.reset(seed=9)
    lead, rear = [], []
    for _ in range(150):
        obs, *_ = env.step(np.zeros(6))
        z, y = _preview(env, obs)
        lead.append((z[-1], y[-1]))
        rear.append((z[0], y[0]))
    lead_a, rear_a = np.array(lead), np.array(rear)
    np.testing.assert_allclose(rear_a[12:], lead_a[:-12], rtol=1e-6, atol=1e-11)
    assert np.abs(lead_a[60:]).max() > 1e-5


def test_preview_noise_is_the_gap_sensor_noise() -> None:
    """With gap noise, the preview deviates from the noiseless one by ~gap_noise_m."""
    kw = {"observation": "full_preview", "duration_s": 1.0, "coil_ripple": False}
    clean = CapsuleEDSEnv(config=NOISELESS, **kw)
    noisy = CapsuleEDSEnv(config={"env": {"sensors": {"gap_noise_m": 1e-4}}}, **kw)
    oc, _ = clean.reset(seed=2)
    on, _ = noisy.reset(seed=2)
    diff = np.concatenate(_preview(noisy, on)) - np.concatenate(_preview(clean, oc))
    assert 0.5e-4 < diff.std() < 2e-4


def test_preview_line_interpolates_the_magnet_inputs() -> None:
    """G maps a line holding a linear profile z = s x (and y = -s x) onto the exact input
    at every magnet: z = s o_j and dz/dt = v s."""
    st = make_settings(design="A", speed_kmh=450.0)
    x, g = preview_line(st, 450.0)
    assert x[0] == pytest.approx(HALF) and x[-1] <= -HALF + 1e-9
    slope, v = 2e-3, 450.0 / 3.6
    w = np.concatenate([slope * x, -slope * x])
    u = g @ w
    from capsule_gym.physics.model import magnet_track_offsets

    offs = magnet_track_offsets(st.model)
    for j, o in enumerate(offs):
        assert u[4 * j] == pytest.approx(slope * o, abs=1e-12)
        assert u[4 * j + 1] == pytest.approx(v * slope, rel=1e-9)
        assert u[4 * j + 2] == pytest.approx(-slope * o, abs=1e-12)
        assert u[4 * j + 3] == pytest.approx(-v * slope, rel=1e-9)


def test_preview_gain_solves_the_augmented_riccati_equation() -> None:
    """The preview gains equal those of the augmented system's Riccati equation, iterated
    with the generic update (no block structure) from the plain LQR's solution (to the
    accuracy of scipy's solution of the plain one: ~1e-3 on this stiff plant)."""
    from scipy.linalg import solve_discrete_are

    st = make_settings(design="A", speed_kmh=900.0, observation="full_preview")
    w = LQRWeights(0.01, 0.1)
    kx, kw, x = preview_lqr_gain(st, 900.0, w)
    ad, bd, q, r, nm, ed = _lqr_problem(st, 900.0, w)
    _, g = preview_line(st, 900.0)
    n = x.size
    sh = np.zeros((n, n))
    sh[np.arange(1, n), np.arange(n - 1)] = 1.0
    sw = np.kron(np.eye(2), sh)
    nz, nw = ad.shape[0], sw.shape[0]
    a = np.block([[ad, ed @ g], [np.zeros((nw, nz)), sw]])
    b = np.vstack([bd, np.zeros((nw, bd.shape[1]))])
    qb = np.zeros((nz + nw, nz + nw))
    qb[:nz, :nz] = q
    nb = np.vstack([nm, np.zeros((nw, bd.shape[1]))])
    p = np.zeros_like(qb)
    p[:nz, :nz] = solve_discrete_are(ad, bd, q, r, s=nm)
    for _ in range(3 * n):
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a + nb.T)
        p = qb + a.T @ p @ a - (a.T @ p @ b + nb) @ k
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a + nb.T)
    np.testing.assert_allclose(kx, k[:, :nz], rtol=3e-3, atol=1e-6 * np.abs(kx).max())
    np.testing.assert_allclose(kw, k[:, nz:], rtol=3e-3, atol=1e-6 * np.abs(kw).max())


def test_preview_lqr_beats_the_lqr_and_needs_the_preview() -> None:
    """On design A at 600 km/h (tuning seeds, 10 s), the preview LQR's RMS carbody
    acceleration is below the LQR's on both axes; it refuses an env without preview."""
    gains = load_gains("A")
    kw = {"design": "A", "speed_kmh": 600.0, "duration_s": 10.0, "coil_ripple": False}
    res = {}
    for name, obs in (("lqr", "full"), ("preview_lqr", "full_preview")):
        k = {**kw, "observation": obs}
        ctl = make_controller(name, make_settings(**k), gains)
        ms = run_episodes(ctl.act, [1000, 1001], k, reset=ctl.reset)
        assert not any(m.terminated for m in ms)
        res[name] = (np.mean([m.rms_acc_vertical for m in ms]),
                     np.mean([m.rms_acc_lateral for m in ms]))
    assert res["preview_lqr"][0] < res["lqr"][0] and res["preview_lqr"][1] < res["lqr"][1]
    with pytest.raises(ConfigError, match="preview_lqr: needs observation='full_preview'"):
        PreviewLQRController(make_settings(**kw), gains.lqr)
