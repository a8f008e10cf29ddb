"""The batched physics core: 15-DOF capsule right-hand side and a fixed-step RK4 integrator.

This is the only hot loop of capsule-gym. It steps ``n`` vehicles at once; the single
simulation, the Gymnasium env and its vector env all call :func:`advance`. Parameters
arrive as one flat float64 row per vehicle (built by :mod:`capsule_gym.physics.model`), so vehicles
in one batch may differ in design, speed and configuration.

State of one vehicle (length ``NS = 36``; names in :mod:`.layout`)::

    s[0:15]  q  : displacements in the paper's order (Eq. 37)
                  z_fb z_rb z_c | y_fb y_rb y_c | roll_fb roll_rb roll_c |
                  pitch_fb pitch_rb pitch_c | yaw_fb yaw_rb yaw_c
                  (the paper's theta, O, phi are roll, pitch, yaw: Table 10's inertias)
    s[15:30] dq : their rates
    s[30:36] f  : applied secondary actuator forces (N), first-order lag of the command

Axes: x forward, y left, z up; small rotations. A point at body coordinates (x, y, z)
moves by dz = roll*y - pitch*x and dy = yaw*x - roll*z. Displacements are measured from
the static equilibrium (running height ``z_eq`` below the coil centre for the magnets).

Actuator channels: 0/1 front bogie left/right vertical, 2/3 rear bogie left/right
vertical, 4/5 front/rear lateral. Positive pushes the carbody up / to the left and the
bogie the other way.

Above ~500 lines on purpose: numba's on-disk cache is keyed to this file, so every compiled
function of the hot loop and the compile-time constants they read (the parameter-row layout
``P_*``, the claim intrinsic) change together here; the Python side of the threads is in
:mod:`.pool`. Split across files, a cached caller would keep running a changed callee's old
code (measured: docs/experiments.md, 2026-12-24, "numba's cache across files").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .layout import NPOS, NQ, NS, NU, PC, PF, RC, RF, WC, WF, YC, YF, ZC, ZF
from .pool import Helpers, threads

#: carbody acceleration pairs (k, l), k <= l, over (bounce, lateral, roll, pitch, yaw),
#: in the order :func:`advance` accumulates their products into ``msq``
MSQ_PAIRS: tuple[tuple[int, int], ...] = tuple((a, b) for a in range(5) for b in range(a, 5))
NMSQ = 15
MSQ_VV = MSQ_PAIRS.index((0, 0))  # bounce^2
MSQ_LL = MSQ_PAIRS.index((1, 1))  # lateral^2

# Layout of a vehicle's parameter row. Module-level ints are compile-time constants.
P_V = 0          # speed (m/s)
P_SFL = 1        # levitation speed factor
P_SFG = 2        # guidance speed factor
P_SCALE = 3      # traveling-body forces per magnet (4.6 / 4)
P_ZEQ = 4        # running height of the magnets z_abs at equilibrium (m, < 0)
P_LAW = 5        # 0 force law, 1 deviation law
P_RIP = 6        # 1.0 coil ripple on, 0.0 off
P_WRIP = 7       # ripple angular frequency 2 pi v / tau_l (rad/s)
P_LOAD = 8       # weight carried by each bogie's magnets (N); 0 for the deviation law
P_CZ = 9         # primary vertical damping per magnet (N s/m)
P_CY = 10        # primary lateral damping per magnet (N s/m)
P_KSV = 11       # secondary vertical stiffness of ONE side's unit (N/m)
P_KSL = 12       # secondary lateral stiffness of a whole bogie (N/m)
P_CSV = 13       # secondary vertical damping of one side's unit (N s/m)
P_CSL = 14       # secondary lateral damping of a whole bogie (N s/m)
P_LH = 15        # half bogie spacing (m)
P_BS = 16        # secondary half track (m)
P_HC = 17        # secondary height relative to carbody CoM (m)
P_HB = 18        # secondary height relative to bogie CoM (m)
P_BM = 19        # magnet half track (m)
P_HM = 20        # magnet height relative to bogie CoM (m)
P_TAU = 21       # actuator lag time constant (s); 0 = no lag
P_X0 = 22        # track position of profile sample 0 relative to the vehicle centre at t=0
P_DX = 23        # profile sample spacing (m)
P_MINV = 24      # 15 inverse generalised masses (diagonal mass matrix)
P_XM = P_MINV + 15       # 4 magnet x positions on a bogie (m)
P_COEF = P_XM + 4        # 12 stiffness polynomial coefficients (eds.design_coefficients)
P_CPH = P_COEF + 12      # cos of the ripple phase at each of the 8 magnet positions
P_SPH = P_CPH + NPOS     # sin of the ripple phase
P_XPOS = P_SPH + NPOS    # track offset of each of the 8 magnet positions from the centre
P_GRAV = P_XPOS + NPOS  # 1.0 gravity's overturning (pendulum) moments in roll, 0.0 off
P_KGC = P_GRAV + 1       # carbody pendulum stiffness m_c g h (N m/rad, destabilising)
P_KGB = P_GRAV + 2       # bogie pendulum stiffness of its preloads (N m/rad, destabilising)
P_KAR = P_GRAV + 3       # anti-roll stiffness between carbody and each bogie (N m/rad)
P_KSV_R = P_KAR + 1      # rear bogie's secondary: P_KSV, P_KSL, P_CSV, P_CSL are the front's
P_KSL_R = P_KAR + 2
P_CSV_R = P_KAR + 3
P_CSL_R = P_KAR + 4
P_DELAY = P_KAR + 5      # pure actuator / computation delay (s), 0 <= delay <= the interval
P_UPREV = P_KAR + 6      # 6 commands in force until the delay has passed (the previous ones)
NP = P_UPREV + NU


@njit(cache=True, error_model="numpy", inline="always")
def _sample(u: float, n: int) -> tuple[int, float]:
    """The sample interval k (clipped to the profile's n samples) and the fraction r in it
    of ``u``, a track position in sample spacings."""
    k = int(math.floor(u))
    if k < 0:
        k = 0
    elif k > n - 2:
        k = n - 2
    return k, u - k


@njit(cache=True, error_model="numpy", inline="always")
def _hermite(prof: np.ndarray, row: int, k: int, r: float, dx: float) -> float:
    """The cubic Hermite interpolation of profile row ``row`` (its slopes in ``row + 1``) at
    the fraction ``r`` of sample interval ``k`` (spacing ``dx``): the one interpolation of
    the guideway, under the magnets (:func:`excitation`) and at the preview points
    (:func:`profile_at`)."""
    r2 = r * r
    r3 = r2 * r
    h00 = 2.0 * r3 - 3.0 * r2 + 1.0
    h10 = (r3 - 2.0 * r2 + r) * dx
    h01 = -2.0 * r3 + 3.0 * r2
    h11 = (r3 - r2) * dx
    return (h00 * prof[row, k] + h10 * prof[row + 1, k] + h01 * prof[row, k + 1]
            + h11 * prof[row + 1, k + 1])


@njit(cache=True, error_model="numpy")
def excitation(t: float, p: np.ndarray, prof: np.ndarray, e: np.ndarray) -> None:
    """Guideway input at the 8 magnet positions at time ``t`` into ``e`` (8 x 5).

    Columns: vertical profile, its time rate, lateral alignment, its rate, and the ripple
    sin(2 pi x / tau_l) (Eqs. 18, 33). The profile is cubic-Hermite interpolated from its
    samples and slopes (``prof`` rows z, dz/dx, y, dy/dx), so input and rate agree.
    """
    v = p[P_V]
    dx = p[P_DX]
    inv_dx = 1.0 / dx
    n = prof.shape[1]
    s = v * t
    if p[P_RIP] != 0.0:
        wt = p[P_WRIP] * t
        st = math.sin(wt)
        ct = math.cos(wt)
    else:
        st = 0.0
        ct = 0.0
    for j in range(NPOS):
        k, r = _sample((s + p[P_XPOS + j] - p[P_X0]) * inv_dx, n)
        r2 = r * r
        g00 = (6.0 * r2 - 6.0 * r) * inv_dx
        g10 = 3.0 * r2 - 4.0 * r + 1.0
        g01 = -g00
        g11 = 3.0 * r2 - 2.0 * r
        e[j, 0] = _hermite(prof, 0, k, r, dx)
        e[j, 1] = v * (g00 * prof[0, k] + g10 * prof[1, k] + g01 * prof[0, k + 1]
                       + g11 * prof[1, k + 1])
        e[j, 2] = _hermite(prof, 2, k, r, dx)
        e[j, 3] = v * (g00 * prof[2, k] + g10 * prof[3, k] + g01 * prof[2, k + 1]
                       + g11 * prof[3, k + 1])
        # sin(w t + phi_j) by angle addition: two trig calls per time instead of eight
        e[j, 4] = st * p[P_CPH + j] + ct * p[P_SPH + j]


@njit(cache=True, error_model="numpy")
def rhs(s: np.ndarray, p: np.ndarray, e: np.ndarray, u: np.ndarray, ds: np.ndarray) -> None:
    """Time derivative ``ds`` of the state ``s`` under guideway input ``e``.

    ``u`` holds the 6 commanded actuator forces (N). The stiffness terms are
    :func:`capsule_gym.physics.eds.stiffnesses` expanded by hand: the factors that depend only on
    the magnet's lateral offset are shared by its left and right magnet, and the constant
    factors 1e3 * speed factor * force scale are folded once (this is the hot loop).
    """
    # Table 6/9 coefficients (eds.design_coefficients order)
    lp0 = p[P_COEF + 0]
    lp2 = p[P_COEF + 1]
    lq0 = p[P_COEF + 2]
    lop0 = p[P_COEF + 3]
    lop2 = p[P_COEF + 4]
    loq0 = p[P_COEF + 5]
    gp0 = p[P_COEF + 6]
    gp2 = p[P_COEF + 7]
    gq0 = p[P_COEF + 8]
    gop0 = p[P_COEF + 9]
    gop2 = p[P_COEF + 10]
    goq0 = p[P_COEF + 11]
    # 1e3 (Tables 6, 9 are in kN/m) x speed factor x traveling bodies per magnet
    cl = 1e3 * p[P_SFL] * p[P_SCALE]
    cg = 1e3 * p[P_SFG] * p[P_SCALE]
    zeq = p[P_ZEQ]
    # force law (Eq. 4 read as k = F / z_abs): F_z = -k_l(z_abs) z_abs; the paper's
    # deviation law springs on z_abs - zeq instead, gravity implicit
    zoff = 0.0 if p[P_LAW] != 0.0 else zeq
    rip_on = p[P_RIP]
    cz = p[P_CZ]
    cy = p[P_CY]
    bm = p[P_BM]
    hm = p[P_HM]
    # --- primary: 16 magnets, each a force element at its own track position
    for b in range(2):
        zb = s[ZF + b]
        yb = s[YF + b]
        rb = s[RF + b]
        pb = s[PF + b]
        wb = s[WF + b]
        zbd = s[NQ + ZF + b]
        ybd = s[NQ + YF + b]
        rbd = s[NQ + RF + b]
        pbd = s[NQ + PF + b]
        wbd = s[NQ + WF + b]
        fz_sum = 0.0
        fy_sum = 0.0
        m_roll = 0.0
        m_pitch = 0.0
        m_yaw = 0.0
        for m in range(4):
            j = 4 * b + m
            xm = p[P_XM + m]
            rip = e[j, 4] * rip_on  # sin(2 pi x / tau_l), Eqs. 18 and 33
            y_rel = yb + xm * wb - hm * rb - e[j, 2]
            y_reld = ybd + xm * wbd - hm * rbd - e[j, 3]
            z_com = zb - xm * pb - e[j, 0]
            z_comd = zbd - xm * pbd - e[j, 1]
            y2 = 1e4 * y_rel * y_rel
            # Table 6 / Table 9: k = (p0 + p2 z^2)(q0 + 1e4 y^2) [+ ripple term]
            ly = lq0 + y2
            loy = (loq0 + y2) * rip
            gy = gq0 + y2
            goy = (goq0 + y2) * rip
            fy_pair = 0.0
            for side in range(2):
                sg = 1.0 - 2.0 * side  # +1 left, -1 right
                z_rel = z_com + sg * bm * rb
                z_reld = z_comd + sg * bm * rbd
                z_abs = zeq + z_rel
                z2 = z_abs * z_abs
                kl = cl * ((lp0 + lp2 * z2) * ly + (lop0 + lop2 * z2) * loy)
                kg = cg * ((gp0 + gp2 * z2) * gy + (gop0 + gop2 * z2) * goy)
                fz = -kl * (z_rel + zoff) - cz * z_reld
                fy = -kg * y_rel - cy * y_reld  # Eq. (5): F_y = -k_g y
                fz_sum += fz
                fy_pair += fy
                m_roll += sg * bm * fz
                m_pitch -= xm * fz
            fy_sum += fy_pair
            m_roll -= hm * fy_pair
            m_yaw += xm * fy_pair
        ds[NQ + ZF + b] = fz_sum - p[P_LOAD]
        ds[NQ + YF + b] = fy_sum
        ds[NQ + RF + b] = m_roll
        ds[NQ + PF + b] = m_pitch
        ds[NQ + WF + b] = m_yaw
    # --- secondary: a vertical and a lateral spring-damper per bogie side, plus actuators
    lag = p[P_TAU] > 0.0
    ksv = p[P_KSV]
    ksl = p[P_KSL]
    csv = p[P_CSV]
    csl = p[P_CSL]
    bs = p[P_BS]
    hc = p[P_HC]
    hb = p[P_HB]
    zc = s[ZC]
    yc = s[YC]
    rc = s[RC]
    pc = s[PC]
    wc = s[WC]
    zcd = s[NQ + ZC]
    ycd = s[NQ + YC]
    rcd = s[NQ + RC]
    pcd = s[NQ + PC]
    wcd = s[NQ + WC]
    f_zc = 0.0
    f_yc = 0.0
    m_rc = 0.0
    m_pc = 0.0
    m_wc = 0.0
    for b in range(2):
        xb = p[P_LH] * (1.0 - 2.0 * b)  # front bogie ahead of the carbody centre
        if b == 1:  # each bogie its own secondary (vehicle variation draws them apart)
            ksv = p[P_KSV_R]
            ksl = p[P_KSL_R]
            csv = p[P_CSV_R]
            csl = p[P_CSL_R]
        rb = s[RF + b]
        rbd = s[NQ + RF + b]
        dy = (yc + xb * wc - hc * rc) - (s[YF + b] - hb * rb)
        dyd = (ycd + xb * wcd - hc * rcd) - (s[NQ + YF + b] - hb * rbd)
        f_lat_act = s[30 + 4 + b] if lag else u[4 + b]
        fl = -ksl * dy - csl * dyd + f_lat_act  # P_KSL/P_CSL: whole bogie (both sides)
        fz_b = 0.0
        mr_b = 0.0
        for side in range(2):
            sg = 1.0 - 2.0 * side
            dz = (zc + sg * bs * rc - xb * pc) - (s[ZF + b] + sg * bs * rb)
            dzd = (zcd + sg * bs * rcd - xb * pcd) - (s[NQ + ZF + b] + sg * bs * rbd)
            f_act = s[30 + 2 * b + side] if lag else u[2 * b + side]
            fv = -ksv * dz - csv * dzd + f_act
            fz_b += fv
            mr_b += sg * bs * fv
        f_zc += fz_b
        m_rc += mr_b - hc * fl
        m_pc -= xb * fz_b
        f_yc += fl
        m_wc += xb * fl
        ds[NQ + ZF + b] -= fz_b
        ds[NQ + RF + b] += hb * fl - mr_b
        ds[NQ + YF + b] -= fl
    if p[P_GRAV] != 0.0:
        # gravity in roll: the vertical preloads act at points that shift sideways by
        # -roll * z when a body rolls, a moment +K_g roll about its centre of mass
        # (model.pendulum_stiffness); an anti-roll bar per bogie resists carbody roll
        # relative to the bogie. Off, this block is skipped: results stay bit-identical.
        kar = p[P_KAR]
        m_rc += p[P_KGC] * rc
        for b in range(2):
            rb = s[RF + b]
            m_ar = kar * (rc - rb)
            m_rc -= m_ar
            ds[NQ + RF + b] += m_ar + p[P_KGB] * rb
    ds[NQ + ZC] = f_zc
    ds[NQ + YC] = f_yc
    ds[NQ + RC] = m_rc
    ds[NQ + PC] = m_pc
    ds[NQ + WC] = m_wc
    for i in range(NQ):
        ds[i] = s[NQ + i]
        ds[NQ + i] *= p[P_MINV + i]
    if lag:
        inv_tau = 1.0 / p[P_TAU]
        for k in range(NU):
            ds[30 + k] = (u[k] - s[30 + k]) * inv_tau
    else:
        for k in range(NU):
            ds[30 + k] = 0.0


@njit(cache=True, error_model="numpy")
def _finite(s: np.ndarray) -> bool:
    acc = 0.0
    for i in range(s.shape[0]):
        acc += s[i] * 0.0
    return acc == 0.0  # NaN or inf anywhere makes the sum NaN


@njit(cache=True, error_model="numpy")
def _culprit(prev: np.ndarray) -> int:
    """Index of the state component to blame when an interval produced non-finite
    numbers: a non-finite one in the state before it, else the displacement that had run
    away furthest (NaN spreads to every DOF within one RK4 step)."""
    for q in range(NS):
        if not math.isfinite(prev[q]):
            return q
    worst = 0
    for q in range(NQ):
        if abs(prev[q]) > abs(prev[worst]):
            worst = q
    return worst


def advance(
    states: np.ndarray,   # (n, NS), updated in place
    times: np.ndarray,    # (n,), updated in place
    params: np.ndarray,   # (n, NP); the previous commands (P_UPREV) updated in place
    profiles: np.ndarray,  # (n, 4, G)
    u: np.ndarray,        # (n, NU) actuator commands, held over the call
    dt: np.ndarray,       # (n,) RK4 step
    nsub: np.ndarray,     # (n,) RK4 steps per output sample
    averaged: np.ndarray,  # (n,) 1: coil ripple averaged (smooth step), 0: resolved or off
    nout: int,            # output samples to produce
    rec_s: np.ndarray,    # (n, nout, NS) state at each sample (may have 0 samples)
    rec_a: np.ndarray,    # (n, nout, NQ) accelerations at each sample
    msq: np.ndarray,      # (n, NMSQ) accumulated carbody acceleration products * dt
    exc: np.ndarray,      # (n, NPOS, 5) guideway input at the final time (output)
    status: np.ndarray,   # (n,) 0 ok; on failure 1 + index of the state to blame
) -> None:
    """Advance every vehicle by ``nout * nsub[i]`` RK4 steps, recording after each
    ``nsub[i]`` steps.

    ``msq`` integrates (left-point rule over the RK4 steps) the products a_k a_l of the
    carbody accelerations a = (bounce, lateral, roll, pitch, yaw), k <= l, in
    :data:`MSQ_PAIRS` order: the mean square acceleration of any carbody floor point over
    the interval is a quadratic form in them, so rewards need no extra pass.

    **Actuator delay.** The commands ``u`` of a call take effect ``params[i, P_DELAY]``
    seconds after the call's start (0: at once, the same arithmetic as without the delay;
    the env keeps it within one control interval); until then the commands in force at
    the end of the previous call hold (``params[i, P_UPREV:P_UPREV + NU]``, which the call
    then sets to ``u``; 0 for a vehicle just loaded). The RK4 step that the switch falls
    inside is split in two at the switch, so the delay is exact, not rounded to the step.

    A vehicle whose state stops being finite within an output interval is put back to
    the start of that interval and frozen with ``status`` set; the caller raises or
    terminates it. Checking once per interval keeps the check out of the inner loop.

    **Threads.** The vehicles are spread over :func:`threads` threads (the environment
    variable ``CAPSULE_GYM_THREADS`` or ``NUMBA_NUM_THREADS`` sets the count, 1 for
    reproducible timing): the calling thread and helper threads (:class:`~.pool.Helpers`) take
    the vehicles one at a time from a shared counter, so a thread held up by other work on
    the machine, or slow to wake, does not hold up the call. Each vehicle is stepped by the
    same compiled code on whichever thread takes it, so results are bit-identical for any
    thread count and any batch (a vehicle alone or among others). A call with fewer than
    :data:`PARALLEL_MIN_SUBSTEPS` substeps in all runs on the calling thread alone.

    **Coil ripple averaged** (``averaged[i] = 1`` with the ripple on; ``ripple_integration:
    smooth`` in ``configs/simulation.yaml``). The ripple (Eqs. 18, 33; 150-930 Hz at
    300-900 km/h) lies far above every body mode (<= 7.5 Hz), so the motion splits into a
    slow part and the ripple's high-frequency particular solution. RK4 advances the slow
    part, ``states``, with the ripple off at the smooth step (``max_step_s``). The ripple
    enters the generalised accelerations linearly through sin(w t + phi_j) (all 8 magnet
    positions share w = 2 pi v / tau_l, Eq. 3), a_r = sum_j c_j(state) sin(w t + phi_j),
    a single frequency at a given slow state; for forcing far above the modes the
    response is mass-dominated: x_p = -a_r / w^2, v_p = -a_c / w with a_c the same sum
    over cos(w t + phi_j) (:func:`ripple_particular`). The recorded state is slow state +
    (x_p, v_p) and the recorded acceleration the full right-hand side (ripple on) there,
    which adds the ripple's pass-through to the carbody (secondary damper on v_p). The
    neglected terms are relative (f_mode / f_ripple)^2 and 2 zeta f_mode / f_ripple in
    quadrature, and the ripple's rectified mean force (second order in x_p). A vehicle
    loaded at rest starts from the slow state of :func:`ripple_onset` (Fleet.load), so the
    full state starts at rest as in a resolved run. ``msq`` accumulates the slow carbody
    accelerations and leaves out the ripple's own carbody mean square, small against the
    total on the paper runs (tools/check/verify_ripple_integrator.py measures it against the
    resolved integration).
    """
    args = (states, times, params, profiles, u, dt, nsub, averaged, nout, rec_s, rec_a, msq,
            exc, status)
    k = min(states.shape[0], threads())
    if k > 1 and int(nsub.sum()) * nout >= PARALLEL_MIN_SUBSTEPS:
        _HELPERS.run(k, args)
    else:  # one thread, or too little work to pay for handing it out
        _advance_claimed(np.zeros(1, np.int64), *args)


@njit(cache=True, error_model="numpy")
def rhs_at(t: float, s: np.ndarray, p: np.ndarray, prof: np.ndarray, u: np.ndarray
           ) -> np.ndarray:
    """The right-hand side at time ``t`` for one vehicle (for solve_ivp and linearisation).

    It calls the same :func:`excitation` and :func:`rhs` as :func:`advance`.
    """
    e = np.empty((NPOS, 5))
    excitation(t, p, prof, e)
    ds = np.empty(NS)
    rhs(s, p, e, u, ds)
    return ds


@njit(cache=True, error_model="numpy")
def evaluate(states: np.ndarray, times: np.ndarray, params: np.ndarray, profiles: np.ndarray,
             u: np.ndarray, averaged: np.ndarray, exc: np.ndarray, acc: np.ndarray) -> None:
    """Guideway input ``exc`` (n, NPOS, 5) and accelerations ``acc`` (n, NQ) at the current
    state of every vehicle, without stepping (an episode's first observation). With the
    coil ripple averaged (``averaged[i]``) the acceleration is the one :func:`advance`
    records: the right-hand side at the slow state plus the ripple's particular solution."""
    ds = np.empty(NS)
    x = np.empty(NS)
    a_on = np.empty(NS)
    eq = np.empty((NPOS, 5))
    for i in range(states.shape[0]):
        p = params[i]
        excitation(times[i], p, profiles[i], exc[i])
        if averaged[i] != 0 and p[P_RIP] != 0.0:
            ripple_particular(times[i], states[i], p, exc[i], u[i], eq, ds, a_on, x)
            rhs(x, p, exc[i], u[i], ds)
        else:
            rhs(states[i], p, exc[i], u[i], ds)
        for q in range(NQ):
            acc[i, q] = ds[NQ + q]


@njit(cache=True, error_model="numpy")
def sense(states: np.ndarray, params: np.ndarray, exc: np.ndarray, gap_z: np.ndarray,
          gap_y: np.ndarray, stroke_v: np.ndarray, stroke_l: np.ndarray) -> None:
    """Magnet gap deviations and secondary strokes, with the kinematics of :func:`rhs`.

    gap_z (n, 16): vertical gap deviation of each magnet (positions 0-7 left, then right);
    gap_y (n, 8): lateral gap deviation at each magnet position; stroke_v (n, 4): vertical
    secondary strokes (front left, front right, rear left, rear right); stroke_l (n, 2).
    """
    for i in range(states.shape[0]):
        s = states[i]
        p = params[i]
        e = exc[i]
        bm = p[P_BM]
        hm = p[P_HM]
        for b in range(2):
            for m in range(4):
                j = 4 * b + m
                xm = p[P_XM + m]
                z_com = s[ZF + b] - xm * s[PF + b] - e[j, 0]
                gap_z[i, j] = z_com + bm * s[RF + b]
                gap_z[i, NPOS + j] = z_com - bm * s[RF + b]
                gap_y[i, j] = s[YF + b] + xm * s[WF + b] - hm * s[RF + b] - e[j, 2]
            xb = p[P_LH] * (1.0 - 2.0 * b)
            for side in range(2):
                sg = 1.0 - 2.0 * side
                stroke_v[i, 2 * b + side] = (
                    (s[ZC] + sg * p[P_BS] * s[RC] - xb * s[PC])
                    - (s[ZF + b] + sg * p[P_BS] * s[RF + b]))
            stroke_l[i, b] = ((s[YC] + xb * s[WC] - p[P_HC] * s[RC])
                              - (s[YF + b] - p[P_HB] * s[RF + b]))


@njit(cache=True, error_model="numpy")
def profile_at(times: np.ndarray, params: np.ndarray, profiles: np.ndarray,
               offsets: np.ndarray, z: np.ndarray, y: np.ndarray) -> None:
    """The guideway's vertical profile ``z`` and lateral alignment ``y`` (m), (n, k), at
    the track ``offsets`` (m, (k,), from each vehicle's centre, positive ahead) at each
    vehicle's time: the interpolation of :func:`excitation` (:func:`_hermite`) at other
    points (the preview's)."""
    for i in range(times.shape[0]):
        p = params[i]
        dx = p[P_DX]
        prof = profiles[i]
        n = prof.shape[1]
        for c in range(offsets.shape[0]):
            k, r = _sample((p[P_V] * times[i] + offsets[c] - p[P_X0]) / dx, n)
            z[i, c] = _hermite(prof, 0, k, r, dx)
            y[i, c] = _hermite(prof, 2, k, r, dx)


# ---------------------------------------------------------------- the batch loop

#: below this many RK4 substeps per call (all vehicles), :func:`advance` stays on the
#: calling thread: handing a call out costs more than the threads gain on the vector env's
#: short steps (measured with benchmarks/bench_launch.py: docs/experiments.md, "core
#: threads"). Long runs (passive simulations, the reproduction, sweeps) step many intervals
#: per call and stay far above it.
PARALLEL_MIN_SUBSTEPS = 512


@intrinsic
def _claim_intrinsic(typingctx: Any, counter: Any) -> Any:
    """Atomically increment ``counter[0]`` (int64) and return its value before: the index of
    the next vehicle for the calling thread. numba has no atomics on the CPU, so this is
    LLVM's ``atomicrmw add``; monotonic order suffices, since only the counter is shared
    while the threads run, and :class:`~.pool.Helpers`' lock orders everything else (a helper
    leaves a job under it; the caller returns only after that)."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    sig = types.int64(counter)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        zero = context.get_constant(types.intp, 0)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [zero])
        one = context.get_constant(types.int64, 1)
        return builder.atomic_rmw("add", ptr, one, "monotonic")

    return sig, codegen


#: :func:`_claim_intrinsic` as compiled code calls it: ``_claim(counter) -> int``
_claim = cast("Callable[[np.ndarray], int]", _claim_intrinsic)


@njit(cache=True, error_model="numpy")
def ripple_quadrature(t: float, p: np.ndarray, e: np.ndarray) -> None:
    """Column 4 of ``e`` set to cos(w t + phi_j), the ripple's quadrature (its sin a
    quarter period later), by angle addition as in :func:`excitation`."""
    wt = p[P_WRIP] * t
    st = math.sin(wt)
    ct = math.cos(wt)
    for j in range(NPOS):
        e[j, 4] = ct * p[P_CPH + j] - st * p[P_SPH + j]


@njit(cache=True, error_model="numpy")
def ripple_particular(t: float, s: np.ndarray, p: np.ndarray, e: np.ndarray, u: np.ndarray,
                      eq: np.ndarray, a_off: np.ndarray, a_r: np.ndarray, x: np.ndarray
                      ) -> None:
    """Slow state ``s`` plus the coil ripple's particular solution, into ``x``.

    ``e`` is the guideway input at ``t`` with the ripple on (:func:`excitation`). The ripple
    acceleration a_r = rhs(ripple on) - rhs(ripple off) at ``s`` and its quadrature a_c
    (the same with cos for sin, :func:`ripple_quadrature`) give the mass-dominated
    response x_p = -a_r / w^2, v_p = -a_c / w (see :func:`advance`). ``eq``, ``a_off`` and
    ``a_r`` are scratch; on return ``a_off`` holds rhs(ripple off) at ``s``.
    """
    for j in range(NPOS):
        for c in range(4):
            eq[j, c] = e[j, c]
        eq[j, 4] = 0.0
    rhs(s, p, eq, u, a_off)
    rhs(s, p, e, u, a_r)
    w = p[P_WRIP]
    for q in range(NS):
        x[q] = s[q]
    for q in range(NQ):
        x[q] -= (a_r[NQ + q] - a_off[NQ + q]) / (w * w)
    ripple_quadrature(t, p, eq)
    rhs(s, p, eq, u, a_r)
    for q in range(NQ):
        x[NQ + q] -= (a_r[NQ + q] - a_off[NQ + q]) / w


@njit(cache=True, error_model="numpy", nogil=True)
def _rk4_step(s: np.ndarray, ps: np.ndarray, ea: np.ndarray, eh: np.ndarray, eb: np.ndarray,
              ui: np.ndarray, h: float, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray,
              k4: np.ndarray, tmp: np.ndarray, ac: np.ndarray, acc_msq: np.ndarray) -> None:
    """One classical RK4 step of ``h`` of the state ``s`` in place, under the commands ``ui``
    held over the step and the guideway input ``ea``, ``eh``, ``eb`` at its start, middle
    and end; the carbody acceleration products at the start, times ``h``, added to
    ``acc_msq`` (the left-point rule of :func:`advance`'s ``msq``)."""
    rhs(s, ps, ea, ui, k1)
    ac[0] = k1[NQ + ZC]
    ac[1] = k1[NQ + YC]
    ac[2] = k1[NQ + RC]
    ac[3] = k1[NQ + PC]
    ac[4] = k1[NQ + WC]
    m = 0
    for a1 in range(5):
        for a2 in range(a1, 5):
            acc_msq[m] += ac[a1] * ac[a2] * h
            m += 1
    for q in range(NS):
        tmp[q] = s[q] + 0.5 * h * k1[q]
    rhs(tmp, ps, eh, ui, k2)
    for q in range(NS):
        tmp[q] = s[q] + 0.5 * h * k2[q]
    rhs(tmp, ps, eh, ui, k3)
    for q in range(NS):
        tmp[q] = s[q] + h * k3[q]
    rhs(tmp, ps, eb, ui, k4)
    for q in range(NS):
        s[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q])


@njit(cache=True, error_model="numpy", nogil=True)
def _advance_claimed(counter: np.ndarray, states: np.ndarray, times: np.ndarray,
                     params: np.ndarray, profiles: np.ndarray, u: np.ndarray, dt: np.ndarray,
                     nsub: np.ndarray, averaged: np.ndarray, nout: int, rec_s: np.ndarray,
                     rec_a: np.ndarray, msq: np.ndarray, exc: np.ndarray, status: np.ndarray
                     ) -> None:
    """:func:`advance` on one thread for the vehicles it claims from ``counter`` (int64,
    shape (1,), the next unclaimed vehicle; :func:`_claim`), until none is left.

    Each vehicle is stepped in this thread's own buffers (``s``, ``acc_msq``) and written
    back once per call: rows of neighbouring vehicles share cache lines, which threads
    writing them every substep would pass back and forth (false sharing), which matters on
    machines with many cores. The arithmetic is the same, so are the bits.
    """
    n = states.shape[0]
    record = rec_s.shape[1] > 0
    s = np.empty(NS)
    acc_msq = np.empty(NMSQ)
    k1 = np.empty(NS)
    k2 = np.empty(NS)
    k3 = np.empty(NS)
    k4 = np.empty(NS)
    tmp = np.empty(NS)
    prev = np.empty(NS)
    prev_msq = np.empty(NMSQ)
    ac = np.empty(5)
    ebuf = np.empty((2, NPOS, 5))  # input at the step start and end, swapped each step
    eh = np.empty((NPOS, 5))
    eq = np.empty((NPOS, 5))
    em = np.empty((NPOS, 5))  # input at a delayed command's switch
    uprev = np.empty(NU)
    ps = np.empty(NP)  # the row RK4 sees: the ripple off when it is averaged
    while True:
        i = _claim(counter)
        if i >= n:
            break
        if status[i] != 0:
            continue
        for q in range(NS):
            s[q] = states[i, q]
        for q in range(NMSQ):
            acc_msq[q] = msq[i, q]
        p = params[i]
        for q in range(NP):
            ps[q] = p[q]
        avg = averaged[i] != 0 and p[P_RIP] != 0.0
        if avg:
            ps[P_RIP] = 0.0  # RK4 advances the slow (ripple-averaged) motion
        prof = profiles[i]
        ui = u[i]
        h = dt[i]
        t = times[i]
        cur = 0
        for k in range(NU):
            uprev[k] = p[P_UPREV + k]
        # the switch from uprev to ui, in RK4 steps from the call's start (<= 0: none); a
        # switch within 1e-9 of a step boundary falls on it
        switch = p[P_DELAY] / h
        if abs(switch - round(switch)) < 1e-9:
            switch = float(round(switch))
        excitation(t, ps, prof, ebuf[cur])
        for o in range(nout):
            t_start = t
            for q in range(NS):
                prev[q] = s[q]
            for q in range(NMSQ):
                prev_msq[q] = acc_msq[q]
            for j in range(nsub[i]):
                ea = ebuf[cur]
                eb = ebuf[1 - cur]
                # the delayed command: uprev until delay s into the call
                sw = switch - (o * nsub[i] + j)  # the switch, in RK4 steps from this one
                if sw <= 0.0:  # the new command over the whole step (no delay: always)
                    excitation(t + 0.5 * h, ps, prof, eh)
                    excitation(t + h, ps, prof, eb)
                    _rk4_step(s, ps, ea, eh, eb, ui, h, k1, k2, k3, k4, tmp, ac, acc_msq)
                elif sw >= 1.0:  # the previous command over the whole step
                    excitation(t + 0.5 * h, ps, prof, eh)
                    excitation(t + h, ps, prof, eb)
                    _rk4_step(s, ps, ea, eh, eb, uprev, h, k1, k2, k3, k4, tmp, ac, acc_msq)
                else:  # the switch inside the step: two RK4 steps, before and after it
                    h1 = sw * h
                    h2 = h - h1
                    excitation(t + 0.5 * h1, ps, prof, eh)
                    excitation(t + h1, ps, prof, em)
                    _rk4_step(s, ps, ea, eh, em, uprev, h1, k1, k2, k3, k4, tmp, ac, acc_msq)
                    excitation(t + h1 + 0.5 * h2, ps, prof, eh)
                    excitation(t + h, ps, prof, eb)
                    _rk4_step(s, ps, em, eh, eb, ui, h2, k1, k2, k3, k4, tmp, ac, acc_msq)
                t += h
                cur = 1 - cur
            if not _finite(s):
                status[i] = 1 + _culprit(prev)
                for q in range(NS):
                    s[q] = prev[q]  # leave the last finite state for the caller
                for q in range(NMSQ):
                    acc_msq[q] = prev_msq[q]
                t = t_start
                excitation(t, ps, prof, ebuf[cur])
                break
            if record:
                if avg:
                    # slow state + the ripple's particular solution, and the full rhs there
                    excitation(t, p, prof, eh)
                    ripple_particular(t, s, p, eh, ui, eq, k1, k2, tmp)
                    rhs(tmp, p, eh, ui, k1)
                    for q in range(NS):
                        rec_s[i, o, q] = tmp[q]
                else:
                    rhs(s, p, ebuf[cur], ui, k1)
                    for q in range(NS):
                        rec_s[i, o, q] = s[q]
                for q in range(NQ):
                    rec_a[i, o, q] = k1[NQ + q]
        for q in range(NS):
            states[i, q] = s[q]
        for q in range(NMSQ):
            msq[i, q] = acc_msq[q]
        times[i] = t
        for k in range(NU):
            p[P_UPREV + k] = ui[k]  # in force now: what the next call's delay holds
        if avg:
            excitation(t, p, prof, ebuf[cur])  # the input with the ripple, as when resolved
        for j in range(NPOS):
            for c in range(5):
                exc[i, j, c] = ebuf[cur, j, c]


_HELPERS = Helpers(_advance_claimed)


@njit(cache=True, error_model="numpy")
def ripple_onset(t: float, s: np.ndarray, p: np.ndarray, prof: np.ndarray, u: np.ndarray
                 ) -> None:
    """Turn the full state ``s`` at ``t`` into the slow state of the averaged ripple
    integration, in place: ``s`` minus the ripple's particular solution.

    A vehicle put at rest (or anywhere) when the ripple is switched on then starts from
    that very state, as in a resolved run, and the free oscillation the onset excites (at
    the body modes, tens of micrometres for a bogie) is carried by the slow state.
    """
    e = np.empty((NPOS, 5))
    eq = np.empty((NPOS, 5))
    a_off = np.empty(NS)
    a_r = np.empty(NS)
    x = np.empty(NS)
    excitation(t, p, prof, e)
    ripple_particular(t, s, p, e, u, eq, a_off, a_r, x)
    for q in range(NS):
        s[q] -= x[q] - s[q]
