"""Physics invariants that do not share the core's kinematics.

* Mirror symmetry (left/right): a mirrored state, input and actuator set gives the mirrored
  derivative; a mirrored guideway gives the mirrored trajectory.
* Front/rear symmetry: reversing x (front bogie <-> rear bogie, pitch and yaw change sign)
  maps the right-hand side onto itself, at the instant (no travel between the bogies).
* Generalised forces of every DOF, including roll, pitch and yaw, by virtual work against
  an attachment-point kinematics written here from the documented geometry
  (``configs/vehicle.yaml``) and the axis convention of ``capsule_gym/physics/core.py``:
  a point at body coordinates (x, y, z) moves by dz = roll*y - pitch*x, dy = yaw*x - roll*z.
* The stiffness and damping matrices about equilibrium are symmetric (conservative springs,
  dampers); the passive system's energy decays exactly by the power its dampers dissipate.
* The guideway input of each magnet (its track position and its ripple phase
  sin(2 pi x / tau_l), Eq. 18) and the ripple frequency v / tau_l (Eq. 3) in the bogie
  acceleration.
* RK4 time histories against a tight DOP853 solve of the same right-hand side.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from capsule_gym.physics import core, layout
from capsule_gym.physics.eds import TravelingBody
from capsule_gym.physics.fleet import Fleet, draw_episode
from capsule_gym.physics.guideway import Profile, resolve_irregularity
from capsule_gym.physics.model import mass_vector, param_row, step_plan
from capsule_gym.physics.params import KMH, ModelConfig, load_model_config

NQ, NS, NPOS = core.NQ, core.NS, core.NPOS
SPEED = 600.0
RNG_SEED = 12345

# the five DOF of each body: (z, y, roll, pitch, yaw) indices, from the documented order
BODIES = {"fb": (0, 3, 6, 9, 12), "rb": (1, 4, 7, 10, 13), "c": (2, 5, 8, 11, 14)}


@pytest.fixture(scope="module")
def cfg() -> ModelConfig:
    return load_model_config("A")


def _rhs(s: np.ndarray, p: np.ndarray, e: np.ndarray, u: np.ndarray) -> np.ndarray:
    ds = np.empty(NS)
    core.rhs(s, p, e, u, ds)
    return ds


def _random_state(rng: np.random.Generator, amp: float = 2e-3) -> np.ndarray:
    s = np.zeros(NS)
    s[:NQ] = amp * rng.standard_normal(NQ)
    s[NQ:2 * NQ] = 10 * amp * rng.standard_normal(NQ)
    s[2 * NQ:] = 500.0 * rng.standard_normal(6)
    return s


def _random_input(rng: np.random.Generator) -> np.ndarray:
    e = np.zeros((NPOS, 5))
    e[:, 0:4] = 1e-3 * rng.standard_normal((NPOS, 4))
    e[:, 4] = rng.uniform(-1, 1, NPOS)
    return e


# ------------------------------------------------------------------ mirror symmetry
def _mirror_state(s: np.ndarray) -> np.ndarray:
    """y -> -y: lateral, roll and yaw change sign; left and right actuators swap, the
    lateral ones change sign."""
    m = s.copy()
    for off in (0, NQ):
        for name in BODIES.values():
            for k in (1, 2, 4):  # y, roll, yaw
                m[off + name[k]] = -s[off + name[k]]
    a = s[2 * NQ:]
    m[2 * NQ:] = [a[1], a[0], a[3], a[2], -a[4], -a[5]]
    return m


def _mirror_input(e: np.ndarray) -> np.ndarray:
    m = e.copy()
    m[:, 2:4] = -e[:, 2:4]  # alignment and its rate; the vertical profile is shared
    return m


def _mirror_u(u: np.ndarray) -> np.ndarray:
    return np.array([u[1], u[0], u[3], u[2], -u[4], -u[5]])


@pytest.mark.parametrize("tau", [0.0, 0.016])
@pytest.mark.parametrize("magnet_height", [0.0, 0.2])
def test_rhs_is_mirror_symmetric(cfg: ModelConfig, tau: float, magnet_height: float) -> None:
    p = param_row(cfg, SPEED, coil_ripple=True, actuator_tau_s=tau)
    p[core.P_HM] = magnet_height  # exercise the magnet-height arms too
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(5):
        s, e = _random_state(rng), _random_input(rng)
        u = 1e3 * rng.standard_normal(6)
        lhs = _rhs(_mirror_state(s), p, _mirror_input(e), _mirror_u(u))
        rhs = _mirror_state(_rhs(s, p, e, u))
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-9 * np.abs(rhs).max())


def test_mirrored_guideway_gives_the_mirrored_trajectory(cfg: ModelConfig) -> None:
    speed, duration = 500.0, 1.5
    ep = draw_episode(cfg, speed, duration, resolve_irregularity("fra6"),
                      np.random.default_rng(7))
    pr = ep.profile
    mirrored = Profile(x0_m=pr.x0_m, dx_m=pr.dx_m, z=pr.z, dz=pr.dz, y=-pr.y, dy=-pr.dy)
    row = param_row(cfg, speed)
    plan = step_plan(cfg, speed, 0.01)
    fleet = Fleet(np.stack([row, row]), [pr, mirrored], [plan, plan])
    rec_s, _ = fleet.run(int(duration / 0.01))
    assert np.abs(rec_s[0, :, core.YC]).max() > 1e-5  # there is lateral motion to mirror
    want = np.array([_mirror_state(x) for x in rec_s[0]])
    scale = np.abs(rec_s[0]).max(axis=0) + 1e-30
    np.testing.assert_array_less(np.abs(rec_s[1] - want).max(axis=0) / scale, 1e-8)


# ------------------------------------------------------------------ front/rear symmetry
def _fr_state(s: np.ndarray) -> np.ndarray:
    """x -> -x: front and rear bogie swap, pitch and yaw of every body change sign."""
    m = np.empty_like(s)
    for off in (0, NQ):
        for k in range(5):
            f, r, c = BODIES["fb"][k], BODIES["rb"][k], BODIES["c"][k]
            sign = -1.0 if k in (3, 4) else 1.0
            m[off + f] = sign * s[off + r]
            m[off + r] = sign * s[off + f]
            m[off + c] = sign * s[off + c]
    a = s[2 * NQ:]
    m[2 * NQ:] = [a[2], a[3], a[0], a[1], a[5], a[4]]
    return m


def _fr_input(e: np.ndarray) -> np.ndarray:
    # magnet m of the front bogie at x_m sits, reflected, at -x_m of the rear bogie
    m = np.empty_like(e)
    for b in range(2):
        for k in range(4):
            m[4 * (1 - b) + (3 - k)] = e[4 * b + k]
    return m


def test_rhs_is_front_rear_symmetric(cfg: ModelConfig) -> None:
    xm = np.asarray(cfg.vehicle.magnet_x_m)
    assert np.allclose(np.sort(-xm), xm)  # the documented magnet layout is symmetric
    p = param_row(cfg, SPEED, coil_ripple=True, actuator_tau_s=0.016)
    p[core.P_HM] = 0.2
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(5):
        s, e = _random_state(rng), _random_input(rng)
        u = 1e3 * rng.standard_normal(6)
        ufr = np.array([u[2], u[3], u[0], u[1], u[5], u[4]])
        lhs = _rhs(_fr_state(s), p, _fr_input(e), ufr)
        rhs = _fr_state(_rhs(s, p, e, u))
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-9 * np.abs(rhs).max())


# ------------------------------------------------------------------ kinematics by hand
def _point(q: np.ndarray, body: str, x: float, y: float, z: float) -> tuple[float, float]:
    """Vertical and lateral displacement of a body-fixed point (core.py's convention)."""
    iz, iy, ir, ip, iw = BODIES[body]
    return (q[iz] + q[ir] * y - q[ip] * x, q[iy] + q[iw] * x - q[ir] * z)


def _secondary_elements(cfg: ModelConfig) -> list[tuple[str, int, object]]:
    """(direction, actuator channel, q -> elongation) of every secondary element, from the
    documented geometry: a vertical unit per bogie side at (+-x_b, +-b_s), a lateral unit
    per bogie on the centreline, attached h_c below the carbody CoM and h_b above the
    bogie CoM."""
    veh = cfg.vehicle
    lh, bs = 0.5 * veh.bogie_spacing_m, veh.secondary_half_track_m
    hc, hb = veh.secondary_height_carbody_m, veh.secondary_height_bogie_m
    out: list[tuple[str, int, object]] = []
    for b, (bogie, xb) in enumerate((("fb", lh), ("rb", -lh))):
        for side, yy in enumerate((bs, -bs)):
            def vert(q: np.ndarray, bogie: str = bogie, xb: float = xb, yy: float = yy
                     ) -> float:
                return _point(q, "c", xb, yy, hc)[0] - _point(q, bogie, 0.0, yy, hb)[0]
            out.append(("z", 2 * b + side, vert))

        def lat(q: np.ndarray, bogie: str = bogie, xb: float = xb) -> float:
            return _point(q, "c", xb, 0.0, hc)[1] - _point(q, bogie, 0.0, 0.0, hb)[1]
        out.append(("y", 4 + b, lat))
    return out


def _jacobian(fun: object, n: int = NQ) -> np.ndarray:
    # the kinematics is linear: the unit-vector differences are exact
    return np.array([fun(np.eye(n)[i]) - fun(np.zeros(n)) for i in range(n)])  # type: ignore[operator]


def test_secondary_generalised_forces_by_virtual_work(cfg: ModelConfig) -> None:
    """Magnets switched off: M q'' of every DOF equals sum_e f_e d(elongation_e)/dq, with
    f_e = -k_e x_e - c_e x_e' + actuator_e (positive pushes the carbody up / left)."""
    veh = cfg.vehicle
    p = param_row(cfg, SPEED, coil_ripple=False)
    p[core.P_COEF:core.P_COEF + 12] = 0.0
    p[core.P_CZ] = p[core.P_CY] = p[core.P_LOAD] = 0.0
    # documented units: Table 10's per-bogie vertical values split over a left and a right
    # unit; the lateral ones per bogie
    kc = {"z": (0.5 * veh.secondary_vertical_stiffness_N_m,
                0.5 * veh.secondary_vertical_damping_N_s_m),
          "y": (veh.secondary_lateral_stiffness_N_m, veh.secondary_lateral_damping_N_s_m)}
    mass = mass_vector(cfg)
    rng = np.random.default_rng(RNG_SEED + 2)
    for _ in range(4):
        s = _random_state(rng)
        u = 1e3 * rng.standard_normal(6)
        q, dq = s[:NQ], s[NQ:2 * NQ]
        gen = np.zeros(NQ)
        for direction, ch, fun in _secondary_elements(cfg):
            jac = _jacobian(fun)
            k, c = kc[direction]
            f = -k * float(jac @ q) - c * float(jac @ dq) + u[ch]
            gen += f * jac
        got = mass * _rhs(s, p, np.zeros((NPOS, 5)), u)[NQ:2 * NQ]
        np.testing.assert_allclose(got, gen, rtol=1e-9, atol=1e-9 * np.abs(gen).max())


def test_magnet_generalised_forces_by_virtual_work(cfg: ModelConfig) -> None:
    """Secondary switched off: each of the 16 magnets (bogie coordinates (x_m, +-b_m, h_m),
    track position +-l/2 + x_m) carries the traveling-body force of its own gap, scaled by
    force_factor / magnets per side; M q'' = sum of the magnet forces times the
    derivatives of its gaps, minus the bogie load on bounce."""
    veh = cfg.vehicle
    p = param_row(cfg, SPEED, coil_ripple=True)
    p[core.P_HM] = hm = 0.2  # a non-zero magnet height exercises its moment arms
    p[core.P_KSV] = p[core.P_KSL] = p[core.P_CSV] = p[core.P_CSL] = 0.0
    p[core.P_KSV_R] = p[core.P_KSL_R] = p[core.P_CSV_R] = p[core.P_CSL_R] = 0.0
    tb = TravelingBody(cfg.design)
    scale = veh.force_factor_per_side / veh.magnets_per_side
    bm = veh.magnet_half_track_m
    xm = veh.magnet_x_m
    zeq = p[core.P_ZEQ]
    cz, cy = p[core.P_CZ], p[core.P_CY]
    mass = mass_vector(cfg)
    rng = np.random.default_rng(RNG_SEED + 3)
    for _ in range(4):
        s = _random_state(rng, amp=1e-3)
        e = _random_input(rng)
        q, dq = s[:NQ], s[NQ:2 * NQ]
        gen = np.zeros(NQ)
        for b, bogie in enumerate(("fb", "rb")):
            gen[BODIES[bogie][0]] -= veh.bogie_load_N
            for m in range(4):
                j = 4 * b + m
                for yy in (bm, -bm):
                    def gz(qq: np.ndarray, bogie: str = bogie, x: float = xm[m],
                           yy: float = yy) -> float:
                        return _point(qq, bogie, x, yy, hm)[0]

                    def gy(qq: np.ndarray, bogie: str = bogie, x: float = xm[m],
                           yy: float = yy) -> float:
                        return _point(qq, bogie, x, yy, hm)[1]
                    jz, jy = _jacobian(gz), _jacobian(gy)
                    z_rel = float(jz @ q) - e[j, 0]
                    y_rel = float(jy @ q) - e[j, 2]
                    fz, fy = tb.forces(SPEED, zeq + z_rel, y_rel, e[j, 4])
                    fz = scale * fz - cz * (float(jz @ dq) - e[j, 1])
                    fy = scale * fy - cy * (float(jy @ dq) - e[j, 3])
                    gen += fz * jz + fy * jy
        got = mass * _rhs(s, p, e, np.zeros(6))[NQ:2 * NQ]
        np.testing.assert_allclose(got, gen, rtol=1e-9, atol=1e-9 * np.abs(gen).max())


# ------------------------------------------------------------------ K, C and energy
def _kc(p: np.ndarray, mass: np.ndarray, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness and damping matrices about equilibrium by central differences."""
    e = np.zeros((NPOS, 5))
    u = np.zeros(6)
    k = np.zeros((NQ, NQ))
    c = np.zeros((NQ, NQ))
    for i in range(NQ):
        for mat, off in ((k, 0), (c, NQ)):
            sp = np.zeros(NS)
            sm = np.zeros(NS)
            sp[off + i] = eps
            sm[off + i] = -eps
            d = (_rhs(sp, p, e, u) - _rhs(sm, p, e, u))[NQ:2 * NQ] / (2 * eps)
            mat[:, i] = -mass * d
    return k, c


@pytest.mark.parametrize("magnet_height", [0.0, 0.2])
def test_stiffness_and_damping_matrices_are_symmetric(cfg: ModelConfig,
                                                      magnet_height: float) -> None:
    p = param_row(cfg, SPEED, coil_ripple=False)
    p[core.P_HM] = magnet_height
    k, c = _kc(p, mass_vector(cfg))
    for mat in (k, c):
        big = np.maximum(np.abs(mat), np.abs(mat.T))
        # entry by entry: the coupling terms (~1e3 N/m) sit next to magnet terms (~1e7)
        np.testing.assert_array_less(np.abs(mat - mat.T), 1e-6 * big + 1e-3)
        assert np.all(np.linalg.eigvalsh(0.5 * (mat + mat.T)) > -1e-6 * np.abs(mat).max())


def test_energy_decays_by_the_dissipated_power(cfg: ModelConfig) -> None:
    """Passive, no input, ripple off, released from a small displacement of every DOF:
    E = 1/2 v'Mv + 1/2 q'Kq falls by the integral of v'Cv (RK4 trajectory)."""
    p = param_row(cfg, SPEED, coil_ripple=False)
    mass = mass_vector(cfg)
    k, c = _kc(p, mass)
    k = 0.5 * (k + k.T)
    c = 0.5 * (c + c.T)
    g = 64
    flat = Profile(x0_m=-1e3, dx_m=100.0, z=np.zeros(g), dz=np.zeros(g), y=np.zeros(g),
                   dy=np.zeros(g))
    dt = 2e-4
    fleet = Fleet(p[None, :], [flat], [type(step_plan(cfg, SPEED, 1e-3))(dt, 1, dt)])
    rng = np.random.default_rng(RNG_SEED + 4)
    fleet.states[0, :NQ] = 1e-5 * rng.standard_normal(NQ)
    fleet.states[0, NQ:2 * NQ] = 1e-4 * rng.standard_normal(NQ)
    s0 = fleet.states[0].copy()
    rec_s, _ = fleet.run(5000)  # 1 s
    traj = np.vstack([s0[None, :], rec_s[0]])
    q, v = traj[:, :NQ], traj[:, NQ:2 * NQ]
    energy = 0.5 * np.einsum("ti,i,ti->t", v, mass, v) + 0.5 * np.einsum("ti,ij,tj->t", q, k, q)
    power = np.einsum("ti,ij,tj->t", v, c, v)
    from scipy.integrate import cumulative_trapezoid

    dissipated = cumulative_trapezoid(power, dx=dt, initial=0.0)
    lost = energy[0] - energy
    assert lost[-1] > 0.2 * energy[0]  # the dampers do take out energy over 1 s
    np.testing.assert_allclose(lost, dissipated, atol=2e-3 * energy[0])


# ------------------------------------------------------------------ guideway input, ripple
def _poly_profile(x0: float, dx: float, n: int) -> tuple[Profile, object]:
    """A cubic profile (exact under Hermite interpolation) and its closed form."""
    def zf(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        u = x / 100.0
        return (1e-3 * (u + 0.5 * u ** 2 - 0.2 * u ** 3), 1e-5 * (1 + u - 0.6 * u ** 2),
                1e-3 * (-0.7 * u + 0.3 * u ** 3), 1e-5 * (-0.7 + 0.9 * u ** 2))
    x = x0 + dx * np.arange(n)
    z, dz, y, dy = zf(x)
    return Profile(x0_m=x0, dx_m=dx, z=z, dz=dz, y=y, dy=dy), zf


def test_each_magnet_sees_its_own_track_position_and_ripple_phase(cfg: ModelConfig) -> None:
    """Magnet positions from vehicle.yaml: front bogie at +l/2, rear at -l/2, magnets at
    x_m on each; the input at time t is the profile at v t + x_j and the ripple is
    sin(2 pi (v t + x_j) / tau_l) (Eq. 18, coil phase zero at x = 0)."""
    veh = cfg.vehicle
    lh = 0.5 * veh.bogie_spacing_m
    x_j = np.array([lh + x for x in veh.magnet_x_m] + [-lh + x for x in veh.magnet_x_m])
    tau_l = cfg.design.pole_pitch_m
    speed = 450.0
    v = speed * KMH
    prof, zf = _poly_profile(-30.0, 0.25, 2000)
    p = param_row(cfg, speed, coil_ripple=True)
    p[core.P_X0], p[core.P_DX] = prof.x0_m, prof.dx_m
    arr = prof.as_array()
    e = np.zeros((NPOS, 5))
    for t in (0.0, 0.0123, 0.31, 1.7):
        core.excitation(t, p, arr, e)
        x = v * t + x_j
        z, dz, y, dy = zf(x)  # type: ignore[operator]
        np.testing.assert_allclose(e[:, 0], z, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(e[:, 1], v * dz, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(e[:, 2], y, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(e[:, 3], v * dy, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(e[:, 4], np.sin(2 * np.pi * x / tau_l), atol=1e-9)


def test_ripple_frequency_in_the_bogie_acceleration(cfg: ModelConfig) -> None:
    """Flat guideway, ripple on: the front bogie's vertical acceleration is a line at
    v / tau_l (Eq. 3), found by an FFT of 1 s sampled at 2 kHz."""
    speed = 600.0
    v = speed * KMH
    f_expected = v / cfg.design.pole_pitch_m
    g = 64
    flat = Profile(x0_m=-1e3, dx_m=100.0, z=np.zeros(g), dz=np.zeros(g), y=np.zeros(g),
                   dy=np.zeros(g))
    row = param_row(cfg, speed, coil_ripple=True)
    fleet = Fleet(row[None, :], [flat], [step_plan(cfg, speed, 5e-4, coil_ripple=True)])
    fleet.run(2000, record=False)  # 1 s of start-up transient
    _, rec_a = fleet.run(2000)
    a = rec_a[0, :, core.ZF]
    spec = np.abs(np.fft.rfft((a - a.mean()) * np.hanning(a.size)))
    f = np.fft.rfftfreq(a.size, d=5e-4)
    assert f[np.argmax(spec)] == pytest.approx(f_expected, abs=1.5)


# ------------------------------------------------------------------ RK4 time history
@pytest.mark.parametrize("design,speed", [("A", 300.0), ("C", 800.0)])
def test_rk4_time_history_matches_dop853(design: str, speed: float) -> None:
    """Ripple on, irregular guideway: the whole RK4 time history of every bogie and carbody
    DOF and of the carbody accelerations against DOP853 at rtol 1e-10, not only RMS."""
    cfg = load_model_config(design)
    duration = 1.0
    ep = draw_episode(cfg, speed, duration, resolve_irregularity("fra6"),
                      np.random.default_rng(11))
    plan = step_plan(cfg, speed, 0.005)
    row = param_row(cfg, speed)
    fleet = Fleet(row[None, :], [ep.profile], [plan])
    nout = int(round(duration / plan.interval_s))
    rec_s, rec_a = fleet.run(nout)
    p, prof = fleet.params[0], fleet.prof[0]
    u = np.zeros(core.NU)
    t_eval = plan.interval_s * np.arange(1, nout + 1)
    sol = solve_ivp(lambda t, s: core.rhs_at(t, s, p, prof, u), (0.0, t_eval[-1]),
                    np.zeros(NS), method="DOP853", rtol=1e-10, atol=1e-14, t_eval=t_eval)
    assert sol.success
    ref_s = sol.y.T
    ref_a = np.array([core.rhs_at(t, s, p, prof, u)[NQ:2 * NQ]
                      for t, s in zip(t_eval, ref_s, strict=True)])
    for idx in range(NQ):
        amp = np.abs(ref_s[:, idx]).max()
        err = np.abs(rec_s[0, :, idx] - ref_s[:, idx]).max()
        assert err <= 2e-3 * amp, (layout.DOF_NAMES[idx], err / amp)
    for idx in (core.ZC, core.YC, core.RC, core.PC, core.WC, core.ZF, core.YF):
        amp = np.abs(ref_a[:, idx]).max()
        err = np.abs(rec_a[0, :, idx] - ref_a[:, idx]).max()
        assert err <= 5e-3 * amp, (layout.DOF_NAMES[idx], err / amp)
    assert not math.isnan(float(rec_s.sum()))


@pytest.mark.parametrize("design", ["A", "C"])
def test_primary_damping_ratio_is_the_documented_one(design: str) -> None:
    """configs/vehicle.yaml: primary_damping_ratio_vertical / _lateral is the damping ratio
    of the bogie's uncoupled bounce / lateral mode on its 8 magnets, zeta = C / (2 sqrt(K
    m_b)), with K and C read off the right-hand side (secondary switched off)."""
    cfg = load_model_config(design)
    veh = cfg.vehicle
    p = param_row(cfg, SPEED, coil_ripple=False)
    p[core.P_KSV] = p[core.P_KSL] = p[core.P_CSV] = p[core.P_CSL] = 0.0
    p[core.P_KSV_R] = p[core.P_KSL_R] = p[core.P_CSV_R] = p[core.P_CSL_R] = 0.0
    k, c = _kc(p, mass_vector(cfg))
    for idx, zeta in ((core.ZF, veh.primary_damping_ratio_vertical),
                      (core.YF, veh.primary_damping_ratio_lateral)):
        assert k[idx, idx] > 0
        got = c[idx, idx] / (2 * math.sqrt(k[idx, idx] * veh.bogie_mass_kg))
        assert got == pytest.approx(zeta, rel=1e-5)
