"""``ripple_integration: smooth`` (the coil ripple averaged at the ripple-off step) against
the fully resolved RK4, and its particular solution against the ripple's own definition.

The full check of all nine paper runs is tools/check/verify_ripple_integrator.py; here a
subset of them: design A at 300 and 900 km/h (the strongest ripple; 300 km/h also the
largest carbody share) and design B at 300 km/h (ripple 206 Hz, the lowest ripple-to-mode
ratio of a design whose ripple is not negligible).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.physics import core, layout
from capsule_gym.physics.fleet import Fleet
from capsule_gym.physics.guideway import Profile
from capsule_gym.physics.model import param_row, step_plan
from capsule_gym.physics.params import KMH, load_model_config
from capsule_gym.studies.simulate import RunSpec, simulate_many

DISP = ("bogie_front_vertical_mm", "bogie_front_lateral_mm", "bogie_rear_vertical_mm",
        "bogie_rear_lateral_mm")
ACC = ("carbody_vertical_acc_mm_s2", "carbody_lateral_acc_mm_s2")


def _spec(design: str, speed: float, mode: str | None, hz: float = 100.0,
          irregularity: str = "paper", duration: float = 30.0) -> RunSpec:
    sim = {"output_hz": hz, "ripple_integration": mode or "resolved"}
    return RunSpec(design=design, speed_kmh=speed, duration_s=duration, seed=0,
                   irregularity=irregularity, config={"simulation": sim},
                   coil_ripple=mode is not None)


def _lockin(x: np.ndarray, t: np.ndarray, w: float) -> complex:
    return complex(2.0 * np.mean(x * np.exp(-1j * w * t)))


CASES = [("A", 300.0), ("A", 900.0), ("B", 300.0)]


@pytest.fixture(scope="module")
def runs() -> dict[tuple[str, float], list]:
    specs = []
    for d, v in CASES:
        specs += [_spec(d, v, "resolved"), _spec(d, v, "smooth"),
                  _spec(d, v, "resolved", 1000.0), _spec(d, v, "smooth", 1000.0),
                  _spec(d, v, None, 1000.0)]
    res = simulate_many(specs)
    return {c: res[5 * k: 5 * k + 5] for k, c in enumerate(CASES)}


@pytest.mark.parametrize("case", CASES)
def test_rms_and_peak_match_the_resolved_run(runs, case) -> None:
    res, smo = runs[case][:2]
    assert res.summary["substeps"] > smo.summary["substeps"] == 10  # 1 ms steps
    for stat in ("rms", "peak"):
        for k in DISP + ACC:
            assert smo.summary[stat][k] == pytest.approx(res.summary[stat][k], rel=5e-3), (
                stat, k)


@pytest.mark.parametrize("case", CASES)
def test_bogie_ripple_amplitude_matches_the_resolved_run(runs, case) -> None:
    """Lock-in at v / tau_l (Eq. 3) of the bogie vertical accelerations on a 1 kHz record,
    minus the ripple-off run's phasor (the slow motion's share at that frequency)."""
    d, v = case
    res, smo, off = runs[case][2:]
    w = 2.0 * math.pi * v * KMH / load_model_config(d).design.pole_pitch_m
    for dof in (core.ZF, layout.ZR):
        z_off = _lockin(off.acc[:, dof], off.t, w)
        a_res = abs(_lockin(res.acc[:, dof], res.t, w) - z_off)
        a_smo = abs(_lockin(smo.acc[:, dof], smo.t, w) - z_off)
        assert a_res > 10 * abs(z_off)  # a real line, not the background
        assert a_smo == pytest.approx(a_res, rel=2e-2)


def test_rest_on_a_flat_guideway() -> None:
    """Ripple off: at rest. Ripple on: the same onset oscillation as the resolved run (the
    ripple switched on at t = 0 with the capsule at rest), the carbody within 1e-5 m."""
    off, res, smo = simulate_many([_spec("A", 600.0, None, irregularity="none", duration=5.0),
                                   _spec("A", 600.0, "resolved", irregularity="none",
                                         duration=5.0),
                                   _spec("A", 600.0, "smooth", irregularity="none",
                                         duration=5.0)])
    assert np.abs(off.q).max() < 1e-12
    q_res, q_smo = np.abs(res.q).max(), np.abs(smo.q).max()
    assert 0 < q_res < 1e-4
    assert q_smo == pytest.approx(q_res, rel=1e-2)
    assert np.abs(smo.q[:, [core.ZC, core.YC]]).max() < 1e-5


def test_particular_solution_is_the_mass_dominated_response() -> None:
    """At a random state on a flat guideway: x_p = -a_r(t) / w^2 and v_p = -a_r(t') / w,
    with a_r(t) = rhs(ripple on) - rhs(ripple off) from rhs_at, and v_p from the ripple a
    quarter period later, t' = t + T / 4 (sin(w t' + phi) = cos(w t + phi))."""
    cfg = load_model_config("A")
    speed = 600.0
    p_on = param_row(cfg, speed, coil_ripple=True)
    p_off = param_row(cfg, speed, coil_ripple=False)
    g = 64
    flat = Profile(x0_m=-1e3, dx_m=100.0, z=np.zeros(g), dz=np.zeros(g), y=np.zeros(g),
                   dy=np.zeros(g))
    prof = flat.as_array()
    for p in (p_on, p_off):
        p[core.P_X0], p[core.P_DX] = flat.x0_m, flat.dx_m
    rng = np.random.default_rng(4)
    s = np.zeros(core.NS)
    s[:2 * core.NQ] = 1e-3 * rng.standard_normal(2 * core.NQ)
    u = np.zeros(core.NU)
    w = p_on[core.P_WRIP]
    t = 0.0371
    acc = slice(core.NQ, 2 * core.NQ)
    a_r = (core.rhs_at(t, s, p_on, prof, u) - core.rhs_at(t, s, p_off, prof, u))[acc]
    tq = t + 0.5 * math.pi / w
    a_q = (core.rhs_at(tq, s, p_on, prof, u) - core.rhs_at(tq, s, p_off, prof, u))[acc]
    e = np.empty((core.NPOS, 5))
    core.excitation(t, p_on, prof, e)
    x = np.empty(core.NS)
    core.ripple_particular(t, s, p_on, e, u, np.empty((core.NPOS, 5)), np.empty(core.NS),
                           np.empty(core.NS), x)
    np.testing.assert_allclose(x[:core.NQ] - s[:core.NQ], -a_r / w ** 2,
                               rtol=1e-9, atol=1e-12 * np.abs(a_r).max() / w ** 2)
    np.testing.assert_allclose(x[core.NQ:2 * core.NQ] - s[core.NQ:2 * core.NQ], -a_q / w,
                               rtol=1e-9, atol=1e-12 * np.abs(a_q).max() / w)
    assert np.abs(a_r[[core.ZF, layout.ZR]]).min() > 0.1  # the ripple acts on both bogies
    assert np.abs(a_r[[core.ZC, core.YC, core.RC, core.PC, core.WC]]).max() == 0.0


def test_smooth_slow_state_is_the_ripple_off_motion() -> None:
    """The state RK4 advances with the ripple averaged is the ripple-off motion started from
    the onset state: bit for bit, when both start from the same state."""
    cfg = load_model_config("A", {"simulation": {"ripple_integration": "smooth"}})
    speed = 900.0
    plan = step_plan(cfg, speed, 0.01, coil_ripple=True)
    assert plan.ripple_averaged and plan.dt_s == cfg.simulation.max_step_s
    assert not step_plan(cfg, speed, 0.01, coil_ripple=False).ripple_averaged
    g = 64
    flat = Profile(x0_m=-1e3, dx_m=100.0, z=np.zeros(g), dz=np.zeros(g), y=np.zeros(g),
                   dy=np.zeros(g))
    on = Fleet(param_row(cfg, speed, coil_ripple=True)[None, :], [flat], [plan])
    off = Fleet(param_row(cfg, speed, coil_ripple=False)[None, :], [flat],
                [step_plan(cfg, speed, 0.01, coil_ripple=False)])
    off.states[:] = on.states  # the onset state (nonzero: minus the particular solution)
    assert np.abs(on.states).max() > 0
    on.run(50, record=False)
    off.run(50, record=False)
    assert on.states.tobytes() == off.states.tobytes()


def test_bad_ripple_integration_is_a_one_line_error() -> None:
    with pytest.raises(ConfigError, match="ripple_integration"):
        load_model_config("A", {"simulation": {"ripple_integration": "filon"}})
