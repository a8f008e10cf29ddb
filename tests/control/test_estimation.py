"""The Kalman filter of capsule_gym.control.estimation against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from capsule_gym.config import ConfigError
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


def _guideway_part_of_c(n_out: int) -> np.ndarray:
    """The guideway columns of the sensor model's C, written out: every vertical gap (both
    sides of each magnet position, rows 6 on) is minus the guideway's profile there and
    every lateral gap minus its alignment (the excitation's columns z, dz, y, dy per
    position)."""
    c_guide = np.zeros((n_out, 4 * core.NPOS))
    gz = slice(6, 6 + 2 * core.NPOS)
    gy = slice(gz.stop, gz.stop + core.NPOS)
    for j in range(core.NPOS):
        c_guide[gz.start + j, 4 * j] = -1.0
        c_guide[gz.start + core.NPOS + j, 4 * j] = -1.0
        c_guide[gy.start + j, 4 * j + 2] = -1.0
    return c_guide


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
    c_guide = _guideway_part_of_c(km.C.shape[0])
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


#: 1-sigma of a bias uniform on +-0.5 mg (the ``realistic`` variation's accelerometer bias)
ACC_BIAS_SIGMA = 0.005 / math.sqrt(3.0)


def _simulate_own_model(km: object, kf: SteadyStateKalman, n: int, steps: int,
                        constant_bias: bool, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(posterior estimate, true state) after ``steps`` of the filter on ``n`` runs of its
    own linear model (noise Q, R), the biases drawn from their stationary spread and held
    constant (``constant_bias``) or evolving as the model says."""
    m = km
    rng = np.random.default_rng(seed)
    ns = m.A.shape[0]  # type: ignore[attr-defined]
    bs = m.bias  # type: ignore[attr-defined]
    q = m.Q.copy()  # type: ignore[attr-defined]
    a = m.A.copy()  # type: ignore[attr-defined]
    sd = np.sqrt(np.diag(q)[bs] / (1.0 - np.diag(a)[bs] ** 2))
    if constant_bias:
        q[bs, bs] = 0.0
        a[bs, bs] = np.eye(bs.stop - bs.start)
    ev, vec = np.linalg.eigh(q)
    sq = vec * np.sqrt(np.clip(ev, 0.0, None))
    rs = np.sqrt(np.diag(m.R))  # type: ignore[attr-defined]
    x = np.zeros((n, ns))
    x[:, bs] = sd * rng.standard_normal((n, bs.stop - bs.start))
    prior = np.zeros((n, ns))
    for _ in range(steps):
        post = kf.update(prior, x @ m.C.T + rs * rng.standard_normal((n, rs.size)))  # type: ignore[attr-defined]
        prior = kf.predict(post, np.zeros((n, kf.B.shape[1])))
        last = x
        x = x @ a.T + rng.standard_normal((n, ns)) @ sq.T
    return post, last


def test_bias_states_estimate_a_constant_accelerometer_bias() -> None:
    """The filter with accelerometer-bias states (prior: +-0.5 mg uniform's 1-sigma) on its
    own linear model (design A, 600 km/h), 200 runs: with the bias a constant, after 10 s
    its estimate has an error under a tenth of the prior and no larger than the posterior
    covariance says (mean normalised squared error <= 1: a constant is the bias process
    without its slow walk); with the bias the random walk the model states, the normalised
    squared error is one (the filter's P is the error covariance)."""
    st = make_settings(design="A", speed_kmh=600.0, observation="sensors")
    w = LQGWeights(0.01, 30.0, model_acc_noise_m_s2=1e-5, disturbance_force_N=1.0,
                   accelerometer_bias_m_s2=ACC_BIAS_SIGMA)
    km = kalman_model(st, 600.0, w)
    assert km.n_bias == 6
    kf = SteadyStateKalman.design(km.A, km.B, km.C, km.Q, km.R, km.state_scale)
    p_b = kf.P_post[km.bias, km.bias]
    inv = np.linalg.inv(p_b)
    for constant in (True, False):
        post, x = _simulate_own_model(km, kf, 200, 1000, constant, seed=11)
        e = (post - x)[:, km.bias]
        nees = float(np.einsum("ni,ij,nj->n", e, inv, e).mean()) / 6
        if constant:
            assert np.sqrt((e ** 2).mean(axis=0)).max() < 0.1 * ACC_BIAS_SIGMA
            assert nees < 1.1
        else:
            assert 0.85 < nees < 1.15


def test_bias_states_read_the_env_sensor_biases() -> None:
    """Noise-free sensors of the env with drawn per-channel biases (accelerometers, gaps,
    strokes): the filter's C on the true state, guideway and the drawn biases predicts them;
    without the bias states the same C misses them by the bias."""
    over = {"env": {"sensors": {"accelerometer_noise_m_s2": 0.0, "gap_noise_m": 0.0,
                                "stroke_noise_m": 0.0}}}
    var = {"accelerometer_bias_m_s2": [-0.005, 0.005], "gap_bias_m": [-5e-4, 5e-4],
           "stroke_bias_m": [-5e-4, 5e-4]}
    kw = {"design": "A", "observation": "sensors", "duration_s": 1.0, "config": over,
          "coil_ripple": False}
    st = make_settings(**kw)
    km = kalman_model(st, 600.0, LQGWeights(0.001, 0.1, accelerometer_bias_m_s2=1e-3,
                                            gap_bias_m=1e-4, stroke_bias_m=1e-4))
    assert km.n_bias == 6 + 24 + 6
    venv = CapsuleEDSVectorEnv(num_envs=1, variation=var, **kw)
    _, info = venv.reset(seed=[5])
    draw = info["variation"]
    b = np.concatenate([np.asarray(draw[k], dtype=float).reshape(-1)
                        for k in ("accelerometer_bias_m_s2", "gap_bias_m", "stroke_bias_m")])
    assert np.abs(b).max() > 1e-4
    nz = km.n_plant
    c_guide = _guideway_part_of_c(km.C.shape[0])
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, *_ = venv.step(rng.uniform(-0.5, 0.5, (1, 6)).astype(np.float32))
        f = venv.batch.fleet
        z = np.concatenate([f.states[0, :2 * core.NQ], venv.batch.applied_forces()[0]])
        e = f.exc[0, :, :4].reshape(-1)
        y = obs[0, km.obs_index] * km.obs_scale
        pred = km.C[:, :nz] @ z + c_guide @ e
        with_bias = pred + km.C[:, km.bias] @ b
        assert np.abs(y - with_bias)[:36].max() < 1e-6
        assert np.abs(y - pred)[:36].max() > 1e-4
    venv.close()


@pytest.mark.parametrize("field,value,match", [
    ("accelerometer_bias_m_s2", -1e-3, r"^accelerometer_bias_m_s2: must be a non-negative "
                                       r"finite number, got -0\.001$"),
    ("gap_bias_m", float("nan"), r"^gap_bias_m: must be a non-negative finite number"),
    ("bias_time_s", 0.0, r"^bias_time_s: must be a positive finite number, got 0\.0$"),
])
def test_bad_bias_options_refused_in_one_line(field: str, value: float, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        LQGWeights(0.01, 1.0, **{field: value})  # type: ignore[arg-type]
