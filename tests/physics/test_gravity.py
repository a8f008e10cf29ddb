"""Gravity in roll (the pendulum term) and the anti-roll bar.

The moments are checked against the statics written out by hand from Table 10's masses and
the geometry in configs/vehicle.yaml, not against model.pendulum_stiffness; the switch off
must leave the core's right-hand side exactly as without the term.
"""

from __future__ import annotations

import numpy as np
import pytest

from capsule_gym.physics import core, layout
from capsule_gym.physics.linear import linearize
from capsule_gym.physics.model import param_row
from capsule_gym.physics.params import load_model_config
from capsule_gym.studies.simulate import simulate

SPEED = 600.0
ON = {"simulation": {"roll_gravity": True}}


def _rhs(p: np.ndarray, s: np.ndarray) -> np.ndarray:
    e = np.zeros((core.NPOS, 5))
    ds = np.empty(core.NS)
    core.rhs(s, p, e, np.zeros(core.NU), ds)
    return ds


def _flat(p: np.ndarray) -> np.ndarray:
    p = p.copy()
    p[core.P_RIP] = 0.0
    return p


def test_switch_off_is_the_model_without_the_term() -> None:
    cfg = load_model_config("A")
    assert cfg.simulation.roll_gravity is False  # the paper's reading is the default
    off = param_row(cfg, SPEED)
    on = param_row(load_model_config("A", ON), SPEED)
    assert np.array_equal(off[: core.P_GRAV], on[: core.P_GRAV])
    assert off[core.P_GRAV] == 0.0 and on[core.P_GRAV] == 1.0
    # off: the gravity entries are not read at all, whatever they hold
    junk = off.copy()
    junk[core.P_KGC:core.P_KAR + 1] = (1e9, -1e9, 1e9)
    rng = np.random.default_rng(0)
    for _ in range(5):
        s = 1e-3 * rng.standard_normal(core.NS)
        assert np.array_equal(_rhs(off, s), _rhs(junk, s))


def test_pendulum_and_anti_roll_moments_by_hand() -> None:
    cfg = load_model_config("A", ON)
    veh = cfg.vehicle
    g, mc, mb = 9.81, 17060.0, 4759.0  # Table 10 masses, standard gravity
    h_c = 1.0   # carbody CoM above its secondary attachment (vehicle.yaml: -1.0 m)
    h_b = 0.3   # secondary attachment above the bogie CoM
    k_ar = veh.anti_roll_stiffness_N_m_rad
    on = _flat(param_row(cfg, SPEED))
    off = _flat(param_row(load_model_config("A"), SPEED))
    phi = 1e-3
    s = np.zeros(core.NS)
    s[core.RC] = phi  # carbody roll only
    d = _rhs(on, s) - _rhs(off, s)
    # the weight m_c g rests on points h_c below the CoM: they shift by h_c phi sideways
    assert d[core.NQ + core.RC] * veh.carbody_roll_inertia_kg_m2 == pytest.approx(
        (mc * g * h_c - 2 * k_ar) * phi, rel=1e-9)
    assert d[core.NQ + core.RF] * veh.bogie_roll_inertia_kg_m2 == pytest.approx(k_ar * phi,
                                                                                 rel=1e-9)
    s = np.zeros(core.NS)
    s[core.RF] = phi  # front bogie roll only
    d = _rhs(on, s) - _rhs(off, s)
    # the secondary presses m_c g / 2 down h_b above the bogie CoM; magnets at CoM height
    assert d[core.NQ + core.RF] * veh.bogie_roll_inertia_kg_m2 == pytest.approx(
        (0.5 * mc * g * h_b - k_ar) * phi, rel=1e-9)
    assert d[core.NQ + layout.RR] == 0.0
    assert d[core.NQ + core.RC] * veh.carbody_roll_inertia_kg_m2 == pytest.approx(
        k_ar * phi, rel=1e-9)
    # nothing else moves: the term is a roll moment only
    others = [i for i in range(core.NQ) if i not in (core.RC, core.RF, layout.RR)]
    assert np.all(d[core.NQ + np.array(others)] == 0.0)
    assert mb > 0


def _max_growth(cfg_over: dict) -> float:
    return float(np.linalg.eigvals(linearize(load_model_config("A", cfg_over), SPEED).A)
                 .real.max())


def test_gravity_without_anti_roll_tips_the_carbody() -> None:
    # m_c g h = 167 kN m/rad against the secondary's 2 (k_sv / 2) b_s^2 x 2 = 37 kN m/rad
    grow = _max_growth({**ON, "vehicle": {"anti_roll_stiffness_N_m_rad": 0.0}})
    assert grow > 1.0
    # a bar too weak to make up the difference (below (167 - 37) / 2 = 65 kN m/rad)
    assert _max_growth({**ON, "vehicle": {"anti_roll_stiffness_N_m_rad": 60e3}}) > 0.0


def test_shipped_anti_roll_keeps_it_stable() -> None:
    for design in "ABC":
        for speed in (300.0, 600.0, 900.0):
            lam = np.linalg.eigvals(linearize(load_model_config(design, ON), speed).A)
            assert lam.real.max() < 0.0, (design, speed)
    res = simulate("A", 600.0, 10.0, 0, "paper", ON)
    assert np.all(np.isfinite(res.q))
    assert np.max(np.abs(res.q[:, core.RC])) < 0.01  # rad
