"""The LQR's magnet-gap cost (``gap_vertical_weight``, ``gap_lateral_weight``): its rows are
the mean squared gap over its limit that the physics core's kinematics give, and the gain
that weights it keeps the gaps smaller (the LQ optimum's monotonicity)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from capsule_gym.control.controllers import (
    LQRWeights,
    _gap_cost_rows,
    lqr_gain,
    lqr_problem,
)
from capsule_gym.envs.settings import make_settings
from capsule_gym.physics import core
from capsule_gym.physics.model import param_row

BASE = LQRWeights(force_weight=0.03, stroke_weight=1.0)


def _core_gaps(settings, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertical and lateral gaps of positions ``q`` on a flat guideway, from core.sense."""
    p = param_row(settings.model, 600.0, coil_ripple=False)[None, :]
    states = np.zeros((1, core.NS))
    states[0, :core.NQ] = q
    gz, gy = np.zeros((1, 2 * core.NPOS)), np.zeros((1, core.NPOS))
    core.sense(states, p, np.zeros((1, core.NPOS, 5)), gz, gy, np.zeros((1, 4)),
               np.zeros((1, 2)))
    return gz[0], gy[0]


@pytest.mark.parametrize("wv, wl", [(300.0, 0.0), (0.0, 50.0), (1000.0, 10.0)])
def test_the_gap_rows_are_the_mean_squared_gap_over_its_limit(wv: float, wl: float) -> None:
    settings = make_settings(design="A")
    lim = settings.env.limits
    rng = np.random.default_rng(3)
    w = dataclasses.replace(BASE, gap_vertical_weight=wv, gap_lateral_weight=wl)
    rows = _gap_cost_rows(settings.model, 600.0, lim, w)
    for _ in range(5):
        q = rng.normal(0.0, 1e-3, core.NQ)
        x = np.concatenate([q, rng.normal(0.0, 1e-2, core.NQ)])  # rates cost nothing
        gz, gy = _core_gaps(settings, q)
        expected = (wv * np.mean((gz / lim.magnet_vertical_m) ** 2)
                    + wl * np.mean((gy / lim.magnet_lateral_m) ** 2)) / 2.0
        assert float(np.sum((rows @ x) ** 2)) == pytest.approx(expected, rel=1e-9)


def test_a_gap_weight_keeps_the_closed_loop_gaps_smaller() -> None:
    """The LQR gain of weight w minimises J_rest + w J_gap for any white input, so a larger
    w cannot raise J_gap: the stationary gap cost under the guideway input falls."""
    settings = make_settings(design="A")
    lim = settings.env.limits
    gap_rows = _gap_cost_rows(settings.model, 600.0, lim,
                              dataclasses.replace(BASE, gap_vertical_weight=2.0))
    costs = []
    for wv in (0.0, 300.0, 3000.0):
        w = dataclasses.replace(BASE, gap_vertical_weight=wv)
        ad, bd, _, _, _, ed = lqr_problem(settings, 600.0, w)
        k = lqr_gain(settings, 600.0, w)
        acl = ad - bd @ k
        assert np.abs(np.linalg.eigvals(acl)).max() < 1.0
        cov = solve_discrete_lyapunov(acl, ed @ ed.T)
        g = np.hstack([gap_rows, np.zeros((gap_rows.shape[0], acl.shape[0] - 2 * core.NQ))])
        costs.append(float(np.trace(g @ cov @ g.T)))
    # strictly, beyond rounding: without the rows in the Riccati equation the three agree
    assert costs[1] < costs[0] * (1 - 1e-3) and costs[2] < costs[1] * (1 - 1e-3)
