"""Linearisation of the capsule about its static equilibrium, and its modes.

A and B come from central differences of the compiled core's own right-hand side
(:func:`capsule_gym.physics.core.rhs_at`) on a smooth guideway with the coil ripple averaged out:
the stiffness is affine in sin(2 pi x / tau_l) (Eqs. 18, 33), so its average over one coil
pitch is the ripple-free value. One model, one code path: the modal table describes the
same equations that the integrator steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import core, layout
from .model import mass_vector, param_row
from .params import ModelConfig

ACTUATOR_NAMES: tuple[str, ...] = (
    "front_left_vertical", "front_right_vertical", "rear_left_vertical",
    "rear_right_vertical", "front_lateral", "rear_lateral",
)


@dataclass(frozen=True)
class LinearModel:
    """x' = A x + B u about equilibrium, x = (q, dq) (30 states), u = 6 actuator forces (N).

    ``E`` maps the guideway input (vertical and lateral offset and rate at the 8 magnet
    positions, 32 columns ordered position-major as z, dz/dt, y, dy/dt) to x'.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    speed_kmh: float
    design: str


def _row(cfg: ModelConfig, speed_kmh: float) -> np.ndarray:
    p = param_row(cfg, speed_kmh, coil_ripple=False)
    p[core.P_TAU] = 0.0  # forces act directly: B is for forces, not commands through a lag
    return p


def linearize(cfg: ModelConfig, speed_kmh: float, eps: float = 1e-6) -> LinearModel:
    """Jacobians of the ripple-averaged right-hand side at equilibrium.

    Central differences with step ``eps`` (m, rad, m/s, N scaled to 1e4 eps): the model is
    polynomial in the state, so the truncation error is O(eps^2) of the curvature.
    """
    p = _row(cfg, speed_kmh)
    nx = 2 * core.NQ
    p[core.P_X0] = -1e9
    p[core.P_DX] = 1e9  # one interval spans everything: the profile is flat zero
    e = np.zeros((core.NPOS, 5))
    u0 = np.zeros(core.NU)
    s0 = np.zeros(core.NS)
    ds = np.empty(core.NS)

    def f(s: np.ndarray, u: np.ndarray, ex: np.ndarray) -> np.ndarray:
        core.rhs(s, p, ex, u, ds)
        return ds[:nx].copy()

    A = np.zeros((nx, nx))
    for k in range(nx):
        sp = s0.copy()
        sm = s0.copy()
        sp[k] += eps
        sm[k] -= eps
        A[:, k] = (f(sp, u0, e) - f(sm, u0, e)) / (2 * eps)
    B = np.zeros((nx, core.NU))
    du = 1e4 * eps
    for k in range(core.NU):
        up = u0.copy()
        um = u0.copy()
        up[k] += du
        um[k] -= du
        B[:, k] = (f(s0, up, e) - f(s0, um, e)) / (2 * du)
    E = np.zeros((nx, 4 * core.NPOS))
    for j in range(core.NPOS):
        for c in range(4):
            ep = e.copy()
            em = e.copy()
            ep[j, c] += eps
            em[j, c] -= eps
            E[:, 4 * j + c] = (f(s0, u0, ep) - f(s0, u0, em)) / (2 * eps)
    return LinearModel(A, B, E, float(speed_kmh), cfg.design.name)


def stroke_matrix(p: np.ndarray) -> np.ndarray:
    """S (6 x 15): secondary strokes (4 vertical, 2 lateral) = S q, for parameter row ``p``.

    Read off :func:`capsule_gym.physics.core.sense` (linear in q on a flat guideway), so the
    controllers use the environment's own stroke kinematics.
    """
    s_mat = np.zeros((6, core.NQ))
    states = np.zeros((1, core.NS))
    exc = np.zeros((1, core.NPOS, 5))
    gz, gy = np.zeros((1, 2 * core.NPOS)), np.zeros((1, core.NPOS))
    sv, sl = np.zeros((1, 4)), np.zeros((1, 2))
    for k in range(core.NQ):
        states[:] = 0.0
        states[0, k] = 1.0
        core.sense(states, p[None, :], exc, gz, gy, sv, sl)
        s_mat[:4, k], s_mat[4:, k] = sv[0], sl[0]
    return s_mat


@dataclass(frozen=True)
class Mode:
    """One vibration mode (a complex-conjugate pair, or a real root)."""

    frequency_hz: float      # undamped natural frequency |lambda| / 2 pi
    damping_ratio: float     # -Re(lambda) / |lambda|
    dominant_dof: str        # DOF with the largest share of the mode's kinetic energy
    eigenvalue: complex

    def as_dict(self) -> dict[str, object]:
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "dominant_dof": self.dominant_dof,
                "eigenvalue_re": self.eigenvalue.real, "eigenvalue_im": self.eigenvalue.imag}


def modes(cfg: ModelConfig, speed_kmh: float) -> list[Mode]:
    """Modes of the linearised capsule, sorted by frequency.

    Dominance is judged by kinetic energy m_i |v_i|^2 of the eigenvector's velocity part,
    so translations (kg) and rotations (kg m^2) compare on one footing.
    """
    lin = linearize(cfg, speed_kmh)
    lam, vec = np.linalg.eig(lin.A)
    m = mass_vector(cfg)
    out: list[Mode] = []
    for k in range(lam.size):
        lk = lam[k]
        if lk.imag < -1e-9:
            continue  # keep one of each conjugate pair
        vel = vec[core.NQ:, k]
        energy = m * np.abs(vel) ** 2
        dom = layout.DOF_NAMES[int(np.argmax(energy))]
        w = abs(lk)
        zeta = -lk.real / w if w > 0 else 1.0
        out.append(Mode(w / (2 * np.pi), float(zeta), dom, complex(lk)))
    out.sort(key=lambda md: md.frequency_hz)
    return out


def point_acc_rows(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, L), each (k, 5): the vertical and lateral acceleration of ``k`` carbody points
    (x, y, z) (m, from the carbody CoM) from the 5 carbody accelerations a = (bounce,
    lateral, roll, pitch, yaw): vertical = V a, lateral = L a (small rotations: a point
    moves by dz = roll y - pitch x, dy = yaw x - roll z). The reward's floor points and the
    accelerometers both read it."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    k = len(pts)
    vert = np.stack([np.ones(k), np.zeros(k), pts[:, 1], -pts[:, 0], np.zeros(k)], axis=1)
    lat = np.stack([np.zeros(k), np.ones(k), -pts[:, 2], np.zeros(k), pts[:, 0]], axis=1)
    return vert, lat
