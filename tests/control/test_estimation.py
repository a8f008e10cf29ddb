"""The Kalman filter of capsule_gym.control.estimation against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from capsule_gym.control.estimation import (
    LQGWeights,
    SteadyStateKalman,
    guideway_shaping,
    kalman_model,
)
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv
from capsule_gym.physics import core
from capsule_gym.physics.guideway import FRA_A, FRA_A_CM2, FRA_K, resolve_irregularity


def _small_system(seed: int = 3) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    n, m = 5, 3
    a = rng.standard_normal((n, n))
    a *= 0.97 / np.abs(np.linalg.eigvals(a)).max()  # stable, lightly damped
    c = rng.standard_normal((m, n))
    g = rng.standard_normal((n, 2))
    q = g @ g.T * 0.1 + 1e-3 * np.eye(n)
    r = np.diag(rng.uniform(0.05, 0.2, m))
    return a, c, q, r


def _riccati_by_hand(a: np.ndarray, c: np.ndarray, q: np.ndarray, r: np.ndarray,
                     steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The filter's Riccati recursion iterated from P = Q (prior covariance), and the gain."""
    p = q.copy()
    for _ in range(steps):
        s = c @ p @ c.T + r
        p = a @ (p - p @ c.T @ np.linalg.inv(s) @ c @ p) @ a.T + q
    gain = p @ c.T @ np.linalg.inv(c @ p @ c.T + r)
    return p, gain


def test_gain_matches_the_iterated_riccati_recursion() -> None:
    a, c, q, r = _small_system()
    kf = SteadyStateKalman.design(a, np.zeros((5, 1)), c, q, r)
    p, gain = _riccati_by_hand(a, c, q, r, 3000)
    np.testing.assert_allclose(kf.P, p, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(kf.L, gain, rtol=1e-8, atol=1e-12)


def test_scaled_solve_is_the_same_filter() -> None:
    a, c, q, r = _small_system(5)
    plain = SteadyStateKalman.design(a, np.zeros((5, 1)), c, q, r)
    scaled = SteadyStateKalman.design(a, np.zeros((5, 1)), c, q, r,
                                      scale=np.array([1e-3, 1.0, 1e2, 1e-2, 10.0]))
    np.testing.assert_allclose(scaled.L, plain.L, rtol=1e-7, atol=1e-12)


def test_empirical_error_covariance_is_the_posterior_covariance() -> None:
    """A simulated linear system with the filter's own noise: the estimation error's sample
    covariance converges to P_post (relative sampling error ~ sqrt(2 / N_eff))."""
    a, c, q, r = _small_system(7)
    kf = SteadyStateKalman.design(a, np.zeros((5, 1)), c, q, r)
    rng = np.random.default_rng(11)
    lq, lr = np.linalg.cholesky(q), np.linalg.cholesky(r)
    n_steps = 40_000
    x = np.zeros(5)
    prior = np.zeros((1, 5))
    errs = np.empty((n_steps, 5))
    u0 = np.zeros((1, 1))
    for k in range(n_steps):
        y = c @ x + lr @ rng.standard_normal(3)
        post = kf.update(prior, y[None, :])
        errs[k] = x - post[0]
        prior = kf.predict(post, u0)
        x = a @ x + lq @ rng.standard_normal(5)
    emp = np.cov(errs[1000:].T)
    d = np.sqrt(np.diag(kf.P_post))
    np.testing.assert_allclose(emp / np.outer(d, d), kf.P_post / np.outer(d, d), atol=0.06)


@pytest.mark.parametrize(("design", "observation", "irregularity"), [
    ("A", "sensors", "paper"),
    # scipy's balanced QZ fails on this one: the unbalanced retry must give the fixed point
    ("B", "sensors_preview", "german-low"),
])
def test_capsule_filter_gain_matches_the_recursion(design: str, observation: str,
                                                   irregularity: str) -> None:
    """The capsule's own filter model (600 km/h): scipy's solution is the fixed point of
    the recursion."""
    st = make_settings(design=design, observation=observation, irregularity=irregularity)
    km = kalman_model(st, 600.0, LQGWeights(0.001, 0.1, model_acc_noise_m_s2=1e-5))
    kf = SteadyStateKalman.design(km.A, km.B, km.C, km.Q, km.R, km.state_scale)
    # one step of the recursion from the solution returns the solution
    p = km.A @ kf.P_post @ km.A.T + km.Q
    np.testing.assert_allclose(p, kf.P, rtol=1e-6, atol=1e-6 * np.abs(kf.P).max())
    assert np.abs(np.linalg.eigvals(km.A - km.A @ kf.L @ km.C)).max() < 1.0


def test_shaping_noise_is_the_fra_spectrum_random_walk() -> None:
    """In the 1/O^2 range the FRA spectrum S = k A / O^2 (one-sided) is a random walk whose
    variance grows pi k A per metre; the shaping filter's noise per small step says so."""
    spec = resolve_irregularity("fra3")
    step = 0.01
    phi, a, qn = guideway_shaping(spec, "vertical", step)
    expected = math.pi * FRA_K * FRA_A[3][0] * FRA_A_CM2 * step
    assert qn == pytest.approx(expected, rel=0.01)
    assert 0 < phi < 1 and 0 < a < 1


def test_sensor_model_predicts_the_env_sensors() -> None:
    """Noise-free sensors of the nonlinear env (ripple off; its own accelerometer formula, gap /
    stroke kinematics) against the filter's C applied to the true state and guideway."""
    over = {"env": {"sensors": {"accelerometer_noise_m_s2": 0.0, "gap_noise_m": 0.0,
                                "stroke_noise_m": 0.0}}}
    kw = {"design": "A", "observation": "sensors", "duration_s": 1.0, "config": over,
          "coil_ripple": False}
    st = make_settings(**kw)
    km = kalman_model(st, 600.0, LQGWeights(0.001, 0.1))
    venv = CapsuleEDSVectorEnv(num_envs=1, **kw)
    venv.reset(seed=[4])
    rng = np.random.default_rng(0)
    nz = km.n_plant
    # the guideway part of C: gaps = ... - guideway at each magnet (columns z, y)
    c_guide = np.zeros((km.C.shape[0], 4 * core.NPOS))
    gz = slice(6, 6 + 2 * core.NPOS)
    gy = slice(gz.stop, gz.stop + core.NPOS)
    for j in range(core.NPOS):
        c_guide[gz.start + j, 4 * j] = -1.0
        c_guide[gz.start + core.NPOS + j, 4 * j] = -1.0
        c_guide[gy.start + j, 4 * j + 2] = -1.0
    worst = np.zeros(km.C.shape[0])
    for _ in range(60):
        obs, *_ = venv.step(rng.uniform(-0.5, 0.5, (1, 6)).astype(np.float32))
        f = venv.batch.fleet
        z = np.concatenate([f.states[0, :2 * core.NQ], venv.batch.applied_forces()[0]])
        e = f.exc[0, :, :4].reshape(-1)
        pred = km.C[:, :nz] @ z + c_guide @ e
        worst = np.maximum(worst, np.abs(obs[0, km.obs_index] * km.obs_scale - pred))
    venv.close()
    assert worst[:6].max() < 1e-6  # m/s^2 (the noise the filter assumes: 5e-4)
    assert worst[6:36].max() < 1e-6  # m: gaps and strokes
    assert worst[36:42].max() < 1e-3 * 300  # N: load cells (float32)
