"""The MPC under the limits (capsule_gym.control.mpc): without active constraints its first
move is the (preview) LQR's, checked against scipy's Riccati gain; under a tight force or
stroke limit its plan keeps them, the strokes checked by an independent simulation of the
linear model; bad settings fail in one line; a vector-env episode is deterministic."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control.controllers import (
    load_gains,
    lqr_gain,
    lqr_problem,
    preview_lqr_gain,
)
from capsule_gym.control.factory import make_controller
from capsule_gym.control.lqg import lqr_weights
from capsule_gym.control.mpc import MPCController, MPCProblem, MPCSettings, load_mpc_settings
from capsule_gym.envs.env import CapsuleEDSEnv
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv
from capsule_gym.physics.linear import stroke_matrix
from capsule_gym.physics.model import param_row

GAINS = load_gains("A")
#: tight solver settings for the equivalence checks (the shipped ones stop at 1e-3)
EXACT = MPCSettings(eps_abs=1e-7, eps_rel=1e-7, max_iter=20000)
SHORT = {"design": "A", "speed_kmh": 600.0, "duration_s": 0.3, "coil_ripple": False}


def _state(rng: np.random.Generator, n: int, scale: float = 1e-5) -> np.ndarray:
    return rng.normal(size=n) * scale


@pytest.mark.parametrize("horizon", [1, 25])
@pytest.mark.parametrize("preview", [False, True], ids=["lqr", "preview_lqr"])
def test_unconstrained_first_move_is_the_riccati_gain(horizon: int, preview: bool) -> None:
    """Far from every limit, the QP's first move is -K_x z (- K_w w with the guideway
    model), K from scipy's Riccati solver (controllers.lqr_gain / preview_lqr_gain): the
    MPC's cost is the LQR's and its terminal cost the exact cost to go, at a horizon of one
    step (where only the terminal cost decides) and of 25."""
    mode = "sensors_preview" if preview else "sensors"
    w = GAINS.preview_lqg if preview else GAINS.lqg
    assert w is not None
    s = make_settings(**SHORT, observation=mode)
    prob = MPCProblem(s, 600.0, w, preview, dataclasses.replace(EXACT, horizon_steps=horizon,
                                                               control_moves=horizon))
    rng = np.random.default_rng(7)
    z0, w0 = _state(rng, prob.nz), _state(rng, prob.nw)
    zeta = prob.zeta(z0, w0)
    x, res = prob.solve(zeta, None)
    assert res.info.status == "solved"
    if preview:
        kx, kw, _ = preview_lqr_gain(s, 600.0, lqr_weights(w))
        ref = -kx @ z0 - kw @ w0
    else:
        ref = -lqr_gain(s, 600.0, lqr_weights(w)) @ z0
    assert np.abs(ref).max() > 1.0  # a command the test can see (N)
    np.testing.assert_allclose(prob.commands(zeta, x)[0], ref, rtol=0, atol=1e-4 * np.abs(
        ref).max())
    assert np.all(prob.slacks(x) < 1e-6)


@pytest.fixture(scope="module")
def mpc_sensors() -> MPCController:
    """The ``mpc`` row of design A (the LQG's guideway-relative weights), 600 km/h."""
    ctl = make_controller("mpc", make_settings(**SHORT, observation="sensors"))
    assert isinstance(ctl, MPCController)
    return ctl


def test_the_controller_acts_as_its_lqg_far_from_the_limits(mpc_sensors: MPCController
                                                              ) -> None:
    """On a filter estimate far from every limit the controller's command is its LQG's,
    u = -K s_hat (lqg.LQGDesign's gain with the guideway-relative map), to the solver's
    tolerance: the map and the state's slices are the LQG's."""
    ctl = mpc_sensors
    ctl.reset(1)
    d = ctl.designs[0]
    post = _state(np.random.default_rng(3), d.model.A.shape[0])
    post[d.model.line] *= 100.0  # a guideway far from the vehicle's mean: T matters
    u = ctl._command(0, post)
    ref = -d.K @ post
    assert np.abs(ref).max() > 1.0
    np.testing.assert_allclose(u, ref, rtol=0, atol=0.02 * np.abs(ref).max())


def test_a_tight_force_limit_holds_and_the_qp_solves() -> None:
    """With a 20 N force limit on the rough guideway the LQG's command passes the limit,
    the MPC's planned first move (before any clipping) stays within it, and every QP
    reports solved (with an iteration budget to converge in)."""
    kw = {**SHORT, "irregularity": "german-low", "observation": "sensors",
          "config": {"env": {"actuator": {"vertical_force_max_kN": 0.02,
                                          "lateral_force_max_kN": 0.02}}}}
    s = make_settings(**kw)
    assert GAINS.lqg is not None
    # tolerances and an iteration budget that let every step converge tightly: the check is
    # the constraint's, not the shipped budget's
    ctl = MPCController(s, GAINS.lqg, MPCSettings(max_iter=8000, eps_abs=1e-5, eps_rel=1e-5))
    env = CapsuleEDSEnv(**kw)
    obs, _ = env.reset(seed=5)
    ctl.reset(1)
    over = 0
    for _ in range(30):
        act = ctl.act(obs)
        last = ctl.last[0]
        assert last is not None
        zeta, x = last
        prob = ctl.problem(0)
        planned = prob.commands(zeta, x)[0]
        assert np.all(np.abs(planned) <= prob.force_max * (1 + 1e-3)), planned
        assert np.all(np.abs(act) <= 1.0)
        # the LQG's command on the same estimate: the QP's c = 0, -K zeta0
        over += int(np.any(np.abs(prob.uz[:6] @ zeta) > prob.force_max))
        obs, *_ = env.step(act)
    assert ctl.status_counts["solved"] == 30 and ctl.status_counts["fallback"] == 0
    assert over > 0  # the LQG's own command would have passed the limit


def test_a_tight_stroke_limit_is_kept_in_the_plan() -> None:
    """With a 2 mm vertical stroke limit and a carbody heaving at 5 cm/s the LQR's own
    prediction passes the limit; the MPC's plan keeps every predicted stroke within the
    limit less its margin plus the slack, the strokes recomputed by simulating the linear
    model (its own discretisation, the core's stroke kinematics) under the planned
    commands."""
    from capsule_gym.physics import core

    s = make_settings(**SHORT, observation="sensors",
                      config={"env": {"limits": {"stroke_vertical_m": 0.002}}})
    w = GAINS.lqg
    assert w is not None
    prob = MPCProblem(s, 600.0, w, False, dataclasses.replace(
        EXACT, constraint_stride=1, max_iter=40000))
    z0 = np.zeros(prob.nz)
    z0[core.NQ + core.ZC] = 0.05  # carbody heave rate (m/s)
    zeta = prob.zeta(z0, np.zeros(prob.nw))
    x, res = prob.solve(zeta, None)
    assert res.info.status == "solved"
    lqr_only = (prob.yz @ zeta)[:len(prob.steps) * prob.n_out].reshape(len(prob.steps), -1)
    assert np.abs(lqr_only[:, 24:28]).max() > 1.2  # the LQR's plan passes the soft limit
    # independent prediction: z+ = Ad z + Bd u, strokes = S q
    ad, bd, *_ = lqr_problem(s, 600.0, lqr_weights(w))
    smat = stroke_matrix(param_row(s.model, 600.0, coil_ripple=False))
    u = prob.commands(zeta, x)
    z, strokes = z0.copy(), []
    for k in range(prob.nh):
        z = ad @ z + bd @ u[k]
        strokes.append(smat @ z[:core.NQ])
    st = np.array(strokes)[np.array(prob.steps) - 1]
    slack = prob.slacks(x)[24:30]
    bound = 0.002 * (1 - prob.mpc.stroke_margin) * (1 + slack[:4])
    assert np.all(np.abs(st[:, :4]) <= bound + 1e-6), (np.abs(st[:, :4]).max(), bound)
    # and the MPC's plan does better than the LQR's against the limit
    assert np.abs(st[:, :4]).max() < 0.002 * (1 - prob.mpc.stroke_margin) * np.abs(
        lqr_only[:, 24:28]).max()


@pytest.mark.parametrize(("field", "value", "message"), [
    ("horizon_steps", 0, "horizon_steps: must be an integer >= 1, got 0"),
    ("horizon_steps", 1.5, "horizon_steps: must be an integer >= 1, got 1.5"),
    ("stroke_margin", -0.1, r"stroke_margin: must be in \[0, 1\), got -0.1"),
    ("gap_margin", 1.0, r"gap_margin: must be in \[0, 1\), got 1.0"),
    ("max_iter", 0, "max_iter: must be an integer >= 1, got 0"),
])
def test_bad_settings_fail_in_one_line(field: str, value: object, message: str,
                                       tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=message) as e:
        MPCSettings(**{field: value})  # type: ignore[arg-type]
    assert "\n" not in str(e.value)
    # the same from a settings file: one line naming the key and the value
    cfg = tmp_path / "mpc.yaml"
    cfg.write_text(f"{field}: {value}\n")
    with pytest.raises(ConfigError, match=f"mpc.{field}: .*{value}") as e:
        load_mpc_settings(cfg)
    assert "\n" not in str(e.value)


def test_the_shipped_settings_load() -> None:
    assert load_mpc_settings() == MPCSettings()


def test_a_vector_episode_runs_and_is_deterministic(mpc_sensors: MPCController) -> None:
    """Two vehicles on the vector env, twice: the same actions; the first vehicle's are
    the single env's on its seed (one QP per vehicle, its own warm start)."""
    ctl = mpc_sensors
    kw = {**SHORT, "observation": "sensors", "irregularity": "german-low"}

    def actions(env: Any, seed: Any, n: int) -> np.ndarray:
        obs, _ = env.reset(seed=seed)
        ctl.reset(n)
        acts = []
        for _ in range(30):
            a = ctl.act(obs)
            acts.append(a)
            obs, *_ = env.step(a)
        env.close()
        return np.array(acts)

    first = actions(CapsuleEDSVectorEnv(num_envs=2, **kw), [11, 12], 2)
    second = actions(CapsuleEDSVectorEnv(num_envs=2, **kw), [11, 12], 2)
    np.testing.assert_array_equal(first, second)
    assert np.abs(first).max() > 0.0
    single = actions(CapsuleEDSEnv(**kw), 11, 1)
    np.testing.assert_allclose(single, first[:, 0], rtol=0, atol=1e-6)
