"""Why a claim check misses: the computations that class each failing check.

Every failing check of :mod:`capsule_gym.studies.claims` gets one of three classes, with
the numbers that show it:

* :data:`MODEL_DIFFERS`: the model differs from the paper (a choice of ours the paper
  does not make, e.g. the secondary attachment heights);
* :data:`UNDETERMINED`: the published information does not determine it (the guideway of
  Fig. 16 is only a picture; a result set by its realisation or its wavelengths);
* :data:`CONTRADICTS`: the paper contradicts itself (its own tables give the opposite).

The computations are independent of the claim checks: the paper's Eq. (6) with Table 4,
a single-mass bogie on the guideway spectrum, and the linearised modes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from itertools import combinations
from typing import Literal

import numpy as np
from scipy import integrate

from ..physics.guideway import IrregularitySpec, psd
from ..physics.linear import Mode
from ..physics.params import KMH, ModelConfig, load_design
from .readings import MUCH_LARGER_MIN
from .reference import paper_tables

MODEL_DIFFERS = "the model differs from the paper"
UNDETERMINED = "the published information does not determine it"
CONTRADICTS = "the paper contradicts itself"
CLASSES: tuple[str, ...] = (MODEL_DIFFERS, UNDETERMINED, CONTRADICTS)

Direction = Literal["vertical", "lateral"]
DIRECTIONS: tuple[Direction, Direction] = ("vertical", "lateral")

#: Damping ratios of the single-mass bound: "weak EDS magnetic damping" (the paper gives
#: none; configs/vehicle.yaml uses 0.05), from a tenth of that to that.
BOUND_DAMPING: tuple[float, float] = (0.005, 0.05)


def levitation_stiffness_kN_m(speed_kmh: float) -> dict[str, float]:
    """Eq. (6), k_zz = a_z exp(-b_z / v) with Table 4 (v in m/s), kN/m, per design.

    Table 4 prints a_z = 264,400 (A) beside "the unit of k_zz is kN/m"; the number is in
    N/m (Eq. 8 gives 295.3e3 N/m for A at 500 km/h), so it is divided by 1e3 here.
    """
    t4 = paper_tables()["table4_levitation_stiffness"]
    v = speed_kmh * KMH
    return {d: 1e-3 * float(p["a_z"]) * math.exp(-float(p["b_z"]) / v) for d, p in t4.items()}


def guidance_stiffness_kN_m(speed_kmh: float) -> dict[str, float]:
    """Table 9's mean guidance stiffness at the balance height, y = 0, kN/m, per design.

    k_g = (p0 + p2 l_v^2) q0 1e3 exp(-d/v) / exp(-d/v_fit) N/m (the polynomials were
    fitted at 500 km/h; the paper's balance point z_abs = l_v, the `deviation` reading).
    """
    out = {}
    v = speed_kmh * KMH
    for d in ("A", "B", "C"):
        p = load_design(d)
        speed = math.exp(-p.d_guid / v) / math.exp(-p.d_guid / (p.fit_speed_kmh * KMH))
        out[d] = (p.guid_p0 + p.guid_p2 * p.l_v_m ** 2) * p.guid_q0 * speed  # 1e3 N/m
    return out


def base_excited_rms_m(spec: IrregularitySpec, direction: Direction, speed_kmh: float,
                       frequency_hz: float, damping_ratio: float) -> float:
    """RMS (m) of a single mass on a spring-damper whose base follows the guideway.

    Absolute-displacement transmissibility |H|^2 = (1 + (2 zeta r)^2) / ((1 - r^2)^2 +
    (2 zeta r)^2), r = f / f_n, on the temporal PSD of the irregularity at speed v:
    S_t(f) = S(2 pi f / v) 2 pi / v over the spec's wavelength band.
    """
    v = speed_kmh * KMH
    lo, hi = spec.band(direction)
    f_lo, f_hi = lo * v / (2 * math.pi), hi * v / (2 * math.pi)

    def integrand(u: float) -> float:
        f = math.exp(u)
        r = f / frequency_hz
        h2 = (1 + (2 * damping_ratio * r) ** 2) / ((1 - r * r) ** 2
                                                   + (2 * damping_ratio * r) ** 2)
        s_t = float(psd(spec, np.array([2 * math.pi * f / v]), direction)[0]) * 2 * math.pi / v
        return h2 * s_t * f

    u_lo, u_hi = math.log(f_lo), math.log(f_hi)
    u_n = math.log(frequency_hz)
    points = [u_n] if u_lo < u_n < u_hi else None
    val, _ = integrate.quad(integrand, u_lo, u_hi, points=points, limit=400, epsrel=1e-8)
    return math.sqrt(val)


@dataclass(frozen=True)
class GrowthBound:
    """Single-mass RMS ratio between two speeds for the bogie mode, over BOUND_DAMPING."""

    direction: Direction
    design: str
    low: float    # at BOUND_DAMPING[1] (the larger damping: the smaller resonance share)
    high: float   # at BOUND_DAMPING[0]


def growth_bound(spec: IrregularitySpec, direction: Direction, design: str,
                 f_lo_hz: float, f_hi_hz: float, speed_lo_kmh: float,
                 speed_hi_kmh: float) -> GrowthBound:
    """RMS(speed_hi) / RMS(speed_lo) of the single-mass bogie, its mode at f_lo / f_hi."""
    def ratio(zeta: float) -> float:
        return (base_excited_rms_m(spec, direction, speed_hi_kmh, f_hi_hz, zeta)
                / base_excited_rms_m(spec, direction, speed_lo_kmh, f_lo_hz, zeta))
    a, b = ratio(BOUND_DAMPING[1]), ratio(BOUND_DAMPING[0])
    return GrowthBound(direction, design, min(a, b), max(a, b))


def bogie_mode_hz(ms: list[Mode], direction: str) -> float:
    """Frequency of the lowest bogie mode of ``direction`` ("vertical": z, "lateral": y)."""
    dof = "z" if direction == "vertical" else "y"
    return min(m.frequency_hz for m in ms if m.dominant_dof in (f"{dof}_fb", f"{dof}_rb"))


def carbody_modes(ms: list[Mode]) -> dict[str, float]:
    """Carbody mode frequencies (Hz) by dominant DOF (y_c, z_c, roll_c, pitch_c, yaw_c)."""
    return {m.dominant_dof: m.frequency_hz for m in ms if m.dominant_dof.endswith("_c")}


def beat_periods_s(freqs: Mapping[str, float]) -> dict[str, float]:
    """Beat period 1 / |f_i - f_j| (s) of every pair of the given modes."""
    out = {}
    for (a, fa), (b, fb) in combinations(sorted(freqs.items()), 2):
        out[f"{a}/{b}"] = 1.0 / abs(fa - fb) if fa != fb else math.inf
    return out


def cut_on_hz(spec: IrregularitySpec, direction: Direction, speed_kmh: float) -> float:
    """Lowest temporal frequency of the guideway input, v / longest wavelength (Hz)."""
    lo, _ = spec.band(direction)
    return lo * speed_kmh * KMH / (2 * math.pi)


@dataclass(frozen=True)
class Reason:
    """Why one check misses: its class (one of :data:`CLASSES`) and the computation."""

    kind: str
    text: str

    def __post_init__(self) -> None:
        if self.kind not in CLASSES:
            raise ValueError(f"kind: {self.kind!r} is not allowed; allowed values: "
                             + ", ".join(CLASSES))


def _f(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}g}"


def reasons(spec: IrregularitySpec, cfgs: Mapping[str, ModelConfig],
            mode_tabs: Mapping[tuple[str, int], list[Mode]],
            paper_modes: Mapping[int, list[Mode]]) -> dict[str, Reason]:
    """The reason of each check family that misses, keyed by a family name.

    ``mode_tabs[(design, speed)]`` are the model's modes, ``paper_modes[speed]`` design A's
    with the secondary attachment heights at 0 (Table 10 alone places no height).
    Families: ``C3_lateral``, ``C5_B_highest``, ``C6_period``, ``C6_slow``,
    ``C7_vertical``, ``C7_lateral``, ``C7_A_highest``.
    """
    del cfgs  # the modes carry the configs' effect
    k = levitation_stiffness_kN_m(900)
    kt = ", ".join(f"{d} {v:.1f}" for d, v in k.items())
    out: dict[str, Reason] = {}
    out["C5_B_highest"] = Reason(UNDETERMINED, (
        f"Eq. (6) with Table 4 at 900 km/h (250 m/s) gives levitation stiffness {kt} kN/m, "
        "and Sec. 6.1 says the levitation stiffness 'is the lowest for Design A'; B and C "
        f"differ by {abs(k['C'] / k['B'] - 1):.1%}. A bogie on a softer primary follows the "
        "guideway less closely, so a response that follows the stiffness ranks A (the "
        "softest) highest and B and C alike; the model ranks B highest on no seed. The "
        "published information cannot produce B the highest."))
    bounds = []
    for d in ("A", "B", "C"):
        for direction in DIRECTIONS:
            b = growth_bound(spec, direction, d,
                             bogie_mode_hz(mode_tabs[(d, 300)], direction),
                             bogie_mode_hz(mode_tabs[(d, 600)], direction), 300, 600)
            bounds.append(b)
    lat = [b for b in bounds if b.direction == "lateral"]
    vert = [b for b in bounds if b.direction == "vertical"]
    out["C3_lateral"] = Reason(UNDETERMINED, (
        "single-mass bogie on the guideway spectrum (its mode at the model's bogie "
        f"frequency at each speed, damping {BOUND_DAMPING[0]:g}-{BOUND_DAMPING[1]:g}): RMS "
        "600/300 km/h lateral "
        + ", ".join(f"{b.design} {_f(b.low)}-{_f(b.high)}" for b in lat)
        + "; vertical " + ", ".join(f"{b.design} {_f(b.low)}-{_f(b.high)}" for b in vert)
        + f". Any spectrum falling as Omega^-2 gives RMS^2 = a + b v, at most sqrt(2) = "
        f"{math.sqrt(2):.3f} for twice the speed, so the fixed {MUCH_LARGER_MIN:g} of 'much "
        "larger' (the check before 2026-12-17) is out "
        "of reach; with one spectrum shape for both directions the lateral and vertical "
        "growth are of one size, and a clearly larger lateral growth needs a lateral "
        "input the paper does not publish (Fig. 16 is a picture)."))
    body = {s: carbody_modes(mode_tabs[("A", s)]) for s in (300, 900)}
    pbody = {s: carbody_modes(paper_modes[s]) for s in (300, 900)}
    co = {s: cut_on_hz(spec, "vertical", s) for s in (300, 600, 900)}
    out["C6_period"] = Reason(MODEL_DIFFERS, (
        "our secondary heights make the lateral period the roll mode's; the guideway's "
        "band decides the rest. The guideway's longest wavelength (the standard band's "
        "304.8 m) gives no input "
        f"below v / lambda_max = {_f(co[300])} Hz at 300 km/h, above the carbody's bounce "
        f"({_f(body[300]['z_c'])} Hz) and sway, so the vertical period is pinned near that "
        "cut-on rather than at a mode. Our secondary heights (-1.0 m / +0.3 m, not "
        "published) add to it: they couple sway and roll, and the lateral response is the "
        f"roll mode ({_f(body[300]['roll_c'])} Hz, period {_f(1 / body[300]['roll_c'])} s), "
        f"shorter than the vertical; the sway falls to {_f(body[300]['y_c'])} Hz. With the "
        f"heights at 0 (Table 10 alone) sway is {_f(pbody[300]['y_c'])} Hz against bounce "
        f"{_f(pbody[300]['z_c'])} Hz, periods {_f(1 / pbody[300]['z_c'])} s < "
        f"{_f(1 / pbody[300]['y_c'])} s: the paper's 'somewhat shorter'. The choices "
        "section runs both, and both on a spectrum reaching 1000 m wavelengths."))
    lateral_pair: dict[str, float] = {k: body[900][k] for k in ("y_c", "roll_c")
                                      if k in body[900]}
    beats = beat_periods_s(lateral_pair)
    cross_pair: dict[str, float] = {k: body[900][k] for k in ("y_c", "z_c") if k in body[900]}
    cross = beat_periods_s(cross_pair)
    wl = 12.0 * 900 * KMH
    longest = 2 * math.pi / spec.band("vertical")[0]
    out["C6_slow"] = Reason(UNDETERMINED, (
        "carbody mode periods at 900 km/h: "
        + ", ".join(f"{k} {1 / v:.2f} s" for k, v in sorted(body[900].items()))
        + " (heights 0: sway " + _f(1 / pbody[900]["y_c"]) + " s). The centre's vertical "
        "acceleration has one mode (bounce; pitch and yaw do not move the centre), so no "
        "beat; the lateral has sway and roll, coupled by the heights, beating at "
        + ", ".join(f"{v:.1f} s" for v in beats.values())
        + "; sway with bounce would beat at " + ", ".join(f"{v:.0f} s" for v in cross.values())
        + " but they act in different directions. The guideway's input starts at "
        f"v / lambda_max = {_f(cut_on_hz(spec, 'vertical', 900))} Hz, above every carbody "
        f"mode; a 12 s input at 250 m/s is a {wl:.0f} m wavelength, the guideway's longest "
        f"is {longest:.1f} m. No mode, beat in one direction or standard spectrum gives a "
        "12 s period; what Fig. 16's guideway holds is not published."))
    out["C7_vertical"] = Reason(UNDETERMINED, (
        "which way the carbody RMS moves with speed is set by where the guideway's input "
        "starts against the carbody modes and by its level: v / lambda_max = "
        f"{_f(co[300])}, {_f(co[600])}, {_f(co[900])} Hz at 300, 600, 900 km/h on the "
        "standard band, above every carbody mode, with a level ~ v at each frequency "
        "(S(2 pi f / v) 2 pi / v for S ~ Omega^-2). On that band the model's changes are "
        "systematic, not the realisation's (the column 'value over seeds' is narrow): "
        "its vertical RMS rises from 600 to 900 km/h on every seed. On a band reaching "
        "1000 m (choices section) the changes take either sign by seed. The paper's "
        "+0.6 / -0.65 mm/s^2 need a guideway whose spectrum and band it does not publish "
        "(Fig. 16 is a picture)."))
    out["C7_lateral"] = Reason(UNDETERMINED, (
        "as for the vertical: on the standard band the input at each frequency grows ~ v "
        "and starts above the carbody modes, so the lateral RMS rises from 600 to 900 km/h; "
        "on a band reaching 1000 m with the heights at 0 it falls on most seeds (choices "
        "section). The guideway's long-wave content, which the paper does not publish, "
        "decides."))
    kg = {s_: guidance_stiffness_kN_m(s_) for s_ in (600, 900)}
    out["C7_A_highest"] = Reason(UNDETERMINED, (
        "Table 9 at the balance point ranks the guidance stiffness A > B > C at both "
        "speeds (600 km/h: " + ", ".join(f"{d} {v:.0f}" for d, v in kg[600].items())
        + "; 900 km/h: " + ", ".join(f"{d} {v:.0f}" for d, v in kg[900].items())
        + " kN/m per traveling body), and Sec. 6.1 says the same. On one guideway a model "
        "whose response follows the stiffness keeps one order of the designs at both "
        "speeds; the paper has A highest at 600 km/h and lowest at 900 km/h. The model "
        "ranks A lowest at 900 km/h and never highest at 600 km/h (no seed, no variant: "
        "the tables); the paper's flip is not produced by its published stiffness."))
    return out


#: (claim, words in the check's name, family of :func:`reasons`), first match wins
FAMILIES: tuple[tuple[str, str, str], ...] = (
    ("C3", "over vertical", "C3_lateral"), ("C5", "B highest", "C5_B_highest"),
    ("C6", "dominant period", "C6_period"), ("C6", "power share", "C6_slow"),
    ("C7", "vertical", "C7_vertical"), ("C7", "A highest", "C7_A_highest"),
    ("C7", "lateral", "C7_lateral"),
)


def family(claim: str, name: str) -> str | None:
    """The :func:`reasons` family of the check ``name`` of ``claim``, or None."""
    return next((f for c, words, f in FAMILIES if c == claim and words in name), None)
