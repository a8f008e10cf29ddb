"""The 15-DOF capsule on the compiled core: equilibrium, rest, modes, accuracy, delay."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import correlate

from capsule_gym.physics import core, layout
from capsule_gym.physics.fleet import Fleet, IntegrationError, draw_episode
from capsule_gym.physics.guideway import resolve_irregularity
from capsule_gym.physics.linear import linearize, modes
from capsule_gym.physics.model import equilibrium, param_row, step_plan
from capsule_gym.physics.params import load_model_config
from capsule_gym.studies.simulate import simulate


@pytest.mark.parametrize("speed", [300.0, 600.0, 900.0])
def test_equilibrium_force_balance(cfg_any, speed: float) -> None:
    """The core's own forces at q = 0 (ripple off, smooth guideway) balance the load."""
    eq = equilibrium(cfg_any, speed)
    assert eq.balance_residual < 1e-9
    p = param_row(cfg_any, speed, coil_ripple=False)
    e = np.zeros((core.NPOS, 5))
    ds = np.empty(core.NS)
    core.rhs(np.zeros(core.NS), p, e, np.zeros(core.NU), ds)
    # net vertical force on a bogie relative to the load it carries
    veh = cfg_any.vehicle
    rel = np.abs(ds[core.NQ + core.ZF]) * veh.bogie_mass_kg / veh.bogie_load_N
    assert rel < 1e-9
    assert np.abs(ds).max() < 1e-9


@pytest.mark.parametrize("law", ["force", "deviation"])
def test_rest_at_equilibrium(cfg_a, law: str) -> None:
    """Smooth guideway, ripple off: the capsule stays at rest for 10 s (|q| < 1e-12 m)."""
    res = simulate("A", 600.0, 10.0, 0, "none", {"simulation": {"force_law": law}},
                   coil_ripple=False)
    assert np.abs(res.q).max() < 1e-12
    assert np.abs(res.acc).max() < 1e-9


@pytest.mark.parametrize("law", ["force", "deviation"])
@pytest.mark.parametrize("speed", [300.0, 600.0, 900.0])
def test_every_mode_damped(law: str, speed: float) -> None:
    for d in "ABC":
        cfg = load_model_config(d, {"simulation": {"force_law": law}})
        ms = modes(cfg, speed)
        assert len(ms) == 15
        assert all(m.damping_ratio > 0.005 for m in ms), [(m.dominant_dof, m.damping_ratio)
                                                           for m in ms]


def test_linearisation_matches_rhs_for_small_motion(cfg_a) -> None:
    """A x predicts the core's rhs for a small random state (polynomial model: O(x^2))."""
    lin = linearize(cfg_a, 600.0)
    p = param_row(cfg_a, 600.0, coil_ripple=False)
    rng = np.random.default_rng(1)
    x = np.zeros(core.NS)
    x[:30] = 1e-7 * rng.standard_normal(30)
    ds = np.empty(core.NS)
    core.rhs(x, p, np.zeros((core.NPOS, 5)), np.zeros(core.NU), ds)
    pred = lin.A @ x[:30]
    assert np.allclose(ds[:30], pred, rtol=1e-3, atol=1e-6 * np.abs(pred).max())
    # B: a vertical actuator force lifts the carbody by F / m_c
    assert lin.B[core.NQ + core.ZC, 0] == pytest.approx(1 / cfg_a.vehicle.carbody_mass_kg)


def _run_rk4(cfg, speed: float, duration: float, plan, ep) -> tuple[np.ndarray, np.ndarray]:
    row = param_row(cfg, speed)
    fleet = Fleet(row[None, :], [ep.profile], [plan])
    nout = round(duration / plan.interval_s)
    rec_s, rec_a = fleet.run(nout)
    fleet.raise_if_failed()
    return rec_s[0], rec_a[0]


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x)))


@pytest.mark.parametrize("design,speed", [("A", 300.0), ("C", 900.0)])
def test_rk4_matches_solve_ivp_and_converges(design: str, speed: float) -> None:
    """Same right-hand side, ripple on, irregular guideway: RK4 at its default step
    against DOP853 at rtol 1e-8, and against RK4 at half the step."""
    cfg = load_model_config(design)
    duration = 2.0
    ep = draw_episode(cfg, speed, duration, resolve_irregularity("fra6"),
                      np.random.default_rng(3))
    plan = step_plan(cfg, speed, 0.01)
    rec_s, rec_a = _run_rk4(cfg, speed, duration, plan, ep)
    half = step_plan(cfg, speed, 0.01)
    half = type(half)(half.interval_s, 2 * half.substeps, half.dt_s / 2)
    rec_s2, rec_a2 = _run_rk4(cfg, speed, duration, half, ep)

    row = param_row(cfg, speed)
    fleet = Fleet(row[None, :], [ep.profile], [plan])
    p, prof = fleet.params[0], fleet.prof[0]
    u = np.zeros(core.NU)
    t_eval = plan.interval_s * np.arange(1, rec_s.shape[0] + 1)
    sol = solve_ivp(lambda t, s: core.rhs_at(t, s, p, prof, u), (0.0, t_eval[-1]),
                    np.zeros(core.NS), method="DOP853", rtol=1e-8, atol=1e-12,
                    t_eval=t_eval)
    assert sol.success
    ref_s = sol.y.T
    ref_a = np.array([core.rhs_at(t, s, p, prof, u)[core.NQ:2 * core.NQ]
                      for t, s in zip(t_eval, ref_s, strict=True)])
    for idx in (core.ZF, layout.ZR, core.YF, layout.YR):
        assert _rms(rec_s[:, idx]) == pytest.approx(_rms(ref_s[:, idx]), rel=5e-3)
        assert _rms(rec_s[:, idx]) == pytest.approx(_rms(rec_s2[:, idx]), rel=1e-3)
    for idx in (core.ZC, core.YC):
        assert _rms(rec_a[:, idx]) == pytest.approx(_rms(ref_a[:, idx]), rel=5e-3)
        assert _rms(rec_a[:, idx]) == pytest.approx(_rms(rec_a2[:, idx]), rel=1e-3)


def test_rear_bogie_lags_front_by_spacing_over_speed(cfg_a) -> None:
    speed = 300.0
    res = simulate("A", speed, 20.0, 4, "fra6", coil_ripple=False)
    f = res.q[:, core.ZF] - res.q[:, core.ZF].mean()
    r = res.q[:, layout.ZR] - res.q[:, layout.ZR].mean()
    xc = correlate(r, f, mode="full")
    lag = (np.argmax(xc) - (f.size - 1)) * res.summary["dt_s"]
    expected = cfg_a.vehicle.bogie_spacing_m / (speed / 3.6)
    assert lag == pytest.approx(expected, abs=res.summary["dt_s"] + 1e-9)


def test_same_seed_same_trajectory_in_another_process() -> None:
    code = ("import json; from capsule_gym.studies.simulate import simulate; "
            "r = simulate('B', 450.0, 3.0, 11, 'fra5'); "
            "print(json.dumps([r.summary['rms'], float(r.acc[-1, 2]).hex()]))")
    outs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout for _ in range(2)]
    assert outs[0] == outs[1]
    here = simulate("B", 450.0, 3.0, 11, "fra5")
    assert json.loads(outs[0])[1] == float(here.acc[-1, 2]).hex()
    other = simulate("B", 450.0, 3.0, 12, "fra5")
    assert other.summary["rms"] != here.summary["rms"]


def test_non_finite_state_names_time_and_dof(cfg_a) -> None:
    row = param_row(cfg_a, 600.0)
    ep = draw_episode(cfg_a, 600.0, 1.0, resolve_irregularity("none"), np.random.default_rng(0))
    fleet = Fleet(row[None, :], [ep.profile], [step_plan(cfg_a, 600.0, 0.01)])
    fleet.states[0, core.NQ + core.YC] = np.nan
    fleet.run(5)
    with pytest.raises(IntegrationError, match=r"t = 0\.0000\d+ s in .*y_c"):
        fleet.raise_if_failed()


def test_magnets_far_beyond_fold_fail_cleanly() -> None:
    """An absurd irregularity drives the magnets past the force maximum; the run must end
    with a named error, never return NaN."""
    with pytest.raises(IntegrationError, match="non-finite"):
        simulate("A", 300.0, 5.0, 0, {"preset": "fra1", "vertical_scale": 200.0})


@pytest.mark.parametrize("law", ["force", "deviation"])
def test_core_magnet_forces_equal_the_traveling_body_model(law: str) -> None:
    """The hand-expanded stiffness in the core equals eds.TravelingBody (Tables 6, 9)."""
    from capsule_gym.physics.eds import TravelingBody

    cfg = load_model_config("B", {"simulation": {"force_law": law}})
    speed = 700.0
    p = param_row(cfg, speed, coil_ripple=True)
    p[core.P_CZ] = p[core.P_CY] = 0.0
    tb = TravelingBody(cfg.design)
    scale = cfg.vehicle.force_scale_per_magnet
    zeq = p[core.P_ZEQ]
    for dz, dy, rip in [(0.004, 0.003, 0.0), (-0.006, -0.01, 0.7), (0.0, 0.02, -1.0)]:
        s = np.zeros(core.NS)
        s[core.ZF], s[core.YF] = dz, dy
        e = np.zeros((core.NPOS, 5))
        e[:, 4] = rip
        ds = np.empty(core.NS)
        core.rhs(s, p, e, np.zeros(core.NU), ds)
        fz, fy = tb.forces(speed, zeq + dz, dy, rip)
        if law == "deviation":
            kl = -fz / (zeq + dz)
            fz = -kl * dz
        # secondary spring forces on the displaced bogie
        f_sec_z = -2 * p[core.P_KSV] * dz
        f_sec_y = -p[core.P_KSL] * dy
        mb = cfg.vehicle.bogie_mass_kg
        assert ds[core.NQ + core.ZF] * mb == pytest.approx(
            8 * scale * fz - p[core.P_LOAD] + f_sec_z, rel=1e-12)
        assert ds[core.NQ + core.YF] * mb == pytest.approx(8 * scale * fy + f_sec_y, rel=1e-12)
