"""LQG controllers and the closed-loop stability of the nominal designs on vehicles that
differ (issue 22)."""

from __future__ import annotations

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control.controllers import Controller, LQRController, LQRWeights
from capsule_gym.control.estimation import LQGWeights
from capsule_gym.control.evaluate import run_episodes
from capsule_gym.control.factory import make_controller
from capsule_gym.control.lqg import LQGController, PreviewLQGController, closed_loop_lqr
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv
from capsule_gym.studies.robustness import Vehicle, spectral_growth

BASE = {"design": "A", "speed_kmh": 600.0, "irregularity": "paper", "duration_s": 10.0}
SEEDS = [900_000, 900_001]
#: the shipped LQR's weights of design A (the nominal-tuned ones)
LQR_W = (0.001, 0.1)


def _rms(ctl: Controller, obs: str) -> tuple[float, float, bool]:
    kw = {**BASE, "observation": obs}
    ms = run_episodes(ctl.act, SEEDS, kw, reset=ctl.reset)
    return (float(np.mean([m.rms_acc_vertical for m in ms])),
            float(np.mean([m.rms_acc_lateral for m in ms])),
            any(m.terminated for m in ms))


def test_lqg_on_sensors_keeps_comfort_near_the_full_state_lqr() -> None:
    """The same LQR cost on the Kalman estimate from noisy sensors: measured ratio to the
    oracle LQR (design A, 600 km/h, paper, 2 held-out seeds, 10 s); no episode ends."""
    lqr = LQRController(make_settings(**BASE, observation="full"), LQRWeights(*LQR_W))
    lqg = LQGController(make_settings(**BASE, observation="sensors"),
                        LQGWeights(*LQR_W, model_acc_noise_m_s2=1e-5))
    lv, ll, lend = _rms(lqr, "full")
    gv, gl, gend = _rms(lqg, "sensors")
    assert not lend and not gend
    assert gv / lv < 1.25 and gl / ll < 1.25, (gv / lv, gl / ll)
    # and it is a controller: far below passive (3.5 / 2.8 mm/s^2 here)
    assert gv < 0.5 * 3.5e-3 and gl < 0.5 * 2.8e-3


def test_lqg_refuses_the_full_state() -> None:
    with pytest.raises(ConfigError, match="observation='sensors'"):
        LQGController(make_settings(**BASE, observation="full"), LQGWeights(*LQR_W))


def test_lqg_reads_nothing_but_the_observation() -> None:
    """Run on a vehicle that differs (stiffness -10 %, mass +30 %), a fresh controller fed
    the recorded observations gives the same actions: nothing but the observation (no
    draw, no env internals) enters; and its design is the nominal one."""
    nominal = make_settings(**BASE, observation="sensors")
    w = LQGWeights(*LQR_W)
    ctl = LQGController(nominal, w)
    varied = Vehicle("x", stiffness=-0.1, mass=0.3).config("A")
    venv = CapsuleEDSVectorEnv(num_envs=2, **{**BASE, "duration_s": 1.0},
                               observation="sensors", config=varied)
    obs, _ = venv.reset(seed=[1, 2])
    ctl.reset(2)
    seen, acts = [], []
    for _ in range(50):
        a = ctl.act(obs)
        seen.append(obs.copy())
        acts.append(a.copy())
        obs, *_ = venv.step(a)
    venv.close()
    replay = LQGController(nominal, w)
    replay.reset(2)
    for o, a in zip(seen, acts, strict=True):
        np.testing.assert_array_equal(replay.act(o), a)
    # a controller built for the varied vehicle's settings would differ: the gains above
    # are the nominal model's
    other = LQGController(make_settings(**BASE, observation="sensors", config=varied), w)
    assert not np.allclose(other.designs[0].K, ctl.designs[0].K)
    np.testing.assert_array_equal(replay.designs[0].K, ctl.designs[0].K)


def _stroke_growth(stiffness: float, seconds: float = 20.0) -> float:
    """Growth rate (1/s) of the mean vertical stroke of the nonlinear env under the nominal
    LQR on a vehicle with the secondary stiffness changed by ``stiffness`` (relative), on a
    smooth guideway (the coil ripple excites it), fitted over the last 60 %."""
    nominal = make_settings(design="A", observation="full")
    ctl = LQRController(nominal, LQRWeights(*LQR_W))
    venv = CapsuleEDSVectorEnv(num_envs=1, design="A", observation="full", irregularity="none",
                               duration_s=seconds,
                               config=Vehicle("x", stiffness=stiffness).config("A"))
    obs, _ = venv.reset(seed=[0])
    ctl.reset(1)
    mean = []
    for _ in range(int(seconds * 100)):
        obs, _r, te, tr, info = venv.step(ctl.act(obs))
        mean.append(float(info["secondary_stroke_m"][0, :4].mean()))
        if te[0]:
            break
    venv.close()
    t = np.arange(len(mean)) / 100.0
    sel = t > 0.4 * seconds
    return float(np.polyfit(t[sel], np.log(np.abs(np.array(mean)[sel]) + 1e-15), 1)[0])


def test_nominal_lqr_loses_stability_with_the_stiffness_5_percent_low() -> None:
    """Issue 22: the nominal LQR's discrete closed loop is stable at nominal and a real
    eigenvalue crosses 1 with the secondary stiffness 5 % low; the nonlinear simulation
    (an independent path: the integrator, not the linear model) drifts at that rate."""
    nominal = make_settings(design="A")
    w = LQRWeights(*LQR_W)
    r0, g0, _ = spectral_growth(closed_loop_lqr(nominal, w, nominal, 600.0), 100.0)
    soft = make_settings(design="A", config=Vehicle("x", stiffness=-0.05).config("A"))
    a_cl = closed_loop_lqr(nominal, w, soft, 600.0)
    r5, g5, f5 = spectral_growth(a_cl, 100.0)
    assert r0 < 1.0 < r5
    lam = np.linalg.eigvals(a_cl)
    assert abs(lam[np.argmax(np.abs(lam))].imag) < 1e-9 and f5 == 0.0  # a real eigenvalue
    sim = _stroke_growth(-0.05)
    assert sim == pytest.approx(g5, rel=0.15), (sim, g5)


def test_vehicle_cases_scale_what_they_name() -> None:
    nominal = make_settings(design="A").model.vehicle
    case = make_settings(design="A", config=Vehicle(
        "x", stiffness=-0.1, mass=0.3, bandwidth_hz=4.0).config("A"))
    v = case.model.vehicle
    assert v.secondary_vertical_stiffness_N_m == pytest.approx(
        0.9 * nominal.secondary_vertical_stiffness_N_m)
    assert v.secondary_lateral_stiffness_N_m == pytest.approx(
        0.9 * nominal.secondary_lateral_stiffness_N_m)
    assert v.carbody_pitch_inertia_kg_m2 == pytest.approx(
        1.3 * nominal.carbody_pitch_inertia_kg_m2)
    assert v.secondary_vertical_damping_N_s_m == nominal.secondary_vertical_damping_N_s_m
    assert v.bogie_mass_kg == nominal.bogie_mass_kg
    assert case.env.actuator.bandwidth_hz == 4.0


@pytest.mark.parametrize("name", ["lqg", "robust_lqg", "robust_lqr"])
def test_lqg_family_is_never_told_the_draw(name: str) -> None:
    """Made on settings with any variation, the controller's gains and filter are those
    made on the nominal settings (the variation is drawn per episode, in the env)."""
    obs = "full" if name == "robust_lqr" else "sensors"
    wild = {"payload": 0.5, "secondary_vertical_stiffness": -0.5,
            "actuator_bandwidth_hz": 4.0}
    a, b = (make_controller(name, make_settings(**BASE, observation=obs, variation=v))
            for v in ("none", wild))
    for key, val in vars(a).items():
        if isinstance(val, np.ndarray):
            np.testing.assert_array_equal(val, vars(b)[key])
    for da, db in zip(getattr(a, "designs", []), getattr(b, "designs", []), strict=True):
        np.testing.assert_array_equal(da.K, db.K)
        np.testing.assert_array_equal(da.kf.L, db.kf.L)


def test_preview_lqg_uses_the_preview() -> None:
    """The preview samples as measurements and the preview gain: well below the LQG's RMS
    on the nominal vehicle (measured 0.21 / 0.12 against 0.64 / 0.32 mm/s^2, 30 s)."""
    w = LQGWeights(*LQR_W, model_acc_noise_m_s2=1e-5)
    kw = {**BASE, "duration_s": 5.0}
    rms = {}
    for cls, obs in ((LQGController, "sensors"), (PreviewLQGController, "sensors_preview")):
        ctl = cls(make_settings(**kw, observation=obs), w)
        ms = run_episodes(ctl.act, SEEDS, {**kw, "observation": obs}, reset=ctl.reset)
        assert not any(m.terminated for m in ms)
        rms[obs] = (np.mean([m.rms_acc_vertical for m in ms]),
                    np.mean([m.rms_acc_lateral for m in ms]))
    assert rms["sensors_preview"][0] < 0.7 * rms["sensors"][0]
    assert rms["sensors_preview"][1] < 0.7 * rms["sensors"][1]


def test_guideway_feedforward_from_the_filters_own_estimate() -> None:
    """With ``guideway_feedforward`` the LQG acts on the guideway line its filter estimates
    from the gap sensors (no preview observation): its RMS falls well below the plain
    LQG's (measured on 10 s: 0.19-0.24 against 0.48-0.68 mm/s^2 vertical)."""
    kw = {**BASE, "duration_s": 5.0, "observation": "sensors"}
    rms = []
    for ff in (False, True):
        w = LQGWeights(*LQR_W, model_acc_noise_m_s2=1e-5, guideway_feedforward=ff)
        ctl = LQGController(make_settings(**kw), w)
        ms = run_episodes(ctl.act, SEEDS, kw, reset=ctl.reset)
        assert not any(m.terminated for m in ms)
        rms.append(np.mean([m.rms_acc_vertical for m in ms]))
    assert rms[1] < 0.6 * rms[0], rms


@pytest.mark.parametrize("feedforward", [False, True])
def test_guideway_relative_gain_ignores_a_common_shift(feedforward: bool) -> None:
    """With ``guideway_relative`` the command does not move when the vehicle and the
    guideway under it shift together (every bogie, carbody and delay-line height by 1 mm, or
    every lateral offset: no gap or stroke changes), while the plain LQR gain pushes; on a
    guideway whose mean under the magnets is zero the two gains agree."""
    from capsule_gym.control.lqg import lqg_design
    from capsule_gym.physics import core, layout

    st = make_settings(design="A", speed_kmh=600.0, observation="sensors")
    designs = {rel: lqg_design(st, LQGWeights(*LQR_W, guideway_feedforward=feedforward,
                                              guideway_relative=rel), 600.0)
               for rel in (False, True)}
    m = designs[True].model
    nl = m.line_x.size
    for dofs, block in (((core.ZF, layout.ZR, core.ZC), slice(0, nl)),
                        ((core.YF, layout.YR, core.YC), slice(nl, 2 * nl))):
        s = np.zeros(m.A.shape[0])
        s[list(dofs)] = 1e-3
        s[m.line.start + block.start:m.line.start + block.stop] = 1e-3
        if not feedforward:  # the absolute-position gain pushes (N); with the line's gain
            # the certainty-equivalent command nearly ignores the shift already
            assert np.abs(designs[False].K @ s).max() > 1.0
        assert np.abs(designs[True].K @ s).max() < 1e-8
    # relative motion on a guideway with zero mean under the magnets: the same command
    rng = np.random.default_rng(2)
    s = np.zeros(m.A.shape[0])
    s[:m.n_plant] = 1e-3 * rng.standard_normal(m.n_plant)
    np.testing.assert_allclose(designs[True].K @ s, designs[False].K @ s, rtol=1e-12)
