"""The paper's Section 6 results as computable claims C1-C8, judged on nine passive runs.

The paper describes Figs. 18-25 only in words (its Section 6). Each claim
here turns those words into numbered checks with a named tolerance, so a reproduction can
say, claim by claim and with the measured numbers, which results hold and which do not.
Nothing in this module knows the values of any particular run: the verdicts and their
explanations are computed from the time histories handed in.

Conventions
-----------
* Bogie displacement of one run in one direction is judged on the front and rear bogie
  together: RMS over both records, peak = largest |x| of either.
* RMS is over the whole record, the same as ``SimResult.summary``.
* Ratios compare like with like ("B / A" is design B's value over design A's).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..physics.params import KMH
from .signals import (
    PeriodBand,
    bogie_peak_mm,
    bogie_rms_mm,
    carbody_acc_mm_s2,
    delay,
    dominant_period_s,
    rms,
    slow_oscillation,
)
from .simulate import SimResult
from .verdicts import BASES as BASES
from .verdicts import (
    CALIBRATED,
    CONSTRUCTION,
    REPEAT,
    Check,
    ClaimVerdict,
    check,
    fmt,
    make_verdict,
)
from .verdicts import PREDICTION as PREDICTION
from .verdicts import tally as tally

#: Designs and speeds (km/h) of the paper's Section 6 simulations.
DESIGNS: tuple[str, ...] = ("A", "B", "C")
SPEEDS_KMH: tuple[int, ...] = (300, 600, 900)

# ---- how the paper's words are read (every tolerance in one place) -----------------------

#: "slightly larger / slightly more": the ratio of the larger to the smaller quantity lies in
#: (SLIGHTLY_MIN, SLIGHTLY_MAX]; above that the paper would have said "much larger".
SLIGHTLY_MIN = 1.0
SLIGHTLY_MAX = 1.5
#: "much / significantly larger": ratio above this (the upper end of "slightly").
MUCH_LARGER_MIN = 1.5
#: "similar / largely the same over the designs": max / min of the RMS over A, B, C.
SIMILAR_MAX_RATIO = 1.2
#: "larger / higher / lowest" without qualifier: a strict ordering, ratio > this.
ORDER_MIN_RATIO = 1.0

#: C1: "a delay time of approximately 0.2 s" between front and rear bogie at 300 km/h.
C1_SPEED_KMH = 300
DELAY_PAPER_S = 0.2
#: "approximately 0.2 s": the measured lag lies within this fraction of 0.2 s.
DELAY_REL_TOL = 0.15
#: "the dynamic behaviour is almost the same": Pearson correlation of rear and front after
#: shifting the front record by the measured lag.
ALIGNED_CORR_MIN = 0.9
#: Cross-correlation lags searched (s): at least this, and at least twice spacing / v, so
#: both the paper's 0.2 s and the geometric delay lie well inside the window.
LAG_SEARCH_MIN_S = 1.0

#: C2: "fluctuations within +-10 mm for the vertical displacement" at 300 km/h.
BOGIE_VERTICAL_BOUND_MM = 10.0

#: C6: "within +-20 mm/s^2" for carbody vertical and lateral acceleration, every case.
CARBODY_ACC_BOUND_MM_S2 = 20.0
#: C6: the speed at which the paper says the vertical period is shorter (Fig. 22).
PERIOD_SPEED_KMH = 300
#: Welch segment length (s) for the dominant period: 0.1 Hz resolution, enough to separate
#: the carbody's bounce and sway modes (both below 1 Hz) without a single-segment estimate.
WELCH_SEGMENT_S = 10.0
#: C6: "an oscillation period of approximately 12 s after running for approximately 10 s"
#: at 900 km/h: periods in [8, 16] s (12 s +-1/3), judged on t > SLOW_ONSET_S.
SLOW_SPEED_KMH = 900
SLOW_PERIOD_MIN_S = 8.0
SLOW_PERIOD_MAX_S = 16.0
SLOW_ONSET_S = 10.0
#: Length (s) of the 900 km/h records the slow-oscillation check is judged on: 10 s onset
#: plus 90 s, i.e. 7.5 cycles of 12 s and 5.6 periodogram bins inside the 8-16 s band (a
#: 30 s record leaves 20 s, under two cycles, and 1.25 bins: no spectrum can see a 12 s
#: period there).
SLOW_RECORD_S = 100.0
#: At least this many of the longest period must follow SLOW_ONSET_S, else NaN (fails).
SLOW_MIN_CYCLES = 2.0
#: "appears" (is visible in the figure): at least this share of the power of the
#: acceleration, or of the fluctuation of its Hilbert envelope (a beat or an amplitude
#: modulation), lies in the 8-16 s band (see slow_oscillation). A random narrow-band response of
#: the lightly damped body modes (envelope spectrum a Lorentzian of half-width ~0.05 Hz)
#: puts about 0.2 of its envelope power there; a 12 s beat puts nearly all of it.
SLOW_SHARE_MIN = 0.3
#: The band, onset and minimum record of C6's slow-oscillation check.
SLOW_BAND = PeriodBand(SLOW_PERIOD_MIN_S, SLOW_PERIOD_MAX_S, SLOW_ONSET_S, SLOW_MIN_CYCLES)

#: C7: "increased by approximately 0.6 mm/s^2 ... decreased by approximately 0.65 mm/s^2".
VERTICAL_RISE_MM_S2 = 0.6
VERTICAL_FALL_MM_S2 = -0.65
#: "approximately X" for an RMS change: within +-ABOUT_REL_TOL * |X| of X.
ABOUT_REL_TOL = 0.5

# ---- how a check reads a word --------------------------------------------------------------


def _slightly(name: str, ratio: float) -> Check:
    return check(name, ratio, f"in ({SLIGHTLY_MIN:g}, {SLIGHTLY_MAX:g}] (slightly larger)",
                  lambda r: SLIGHTLY_MIN < r <= SLIGHTLY_MAX)


def _much(name: str, ratio: float) -> Check:
    return check(name, ratio, f"> {MUCH_LARGER_MIN:g} (much larger)",
                  lambda r: r > MUCH_LARGER_MIN)


def _larger(name: str, ratio: float) -> Check:
    return check(name, ratio, f"> {ORDER_MIN_RATIO:g} (larger)", lambda r: r > ORDER_MIN_RATIO)


def _similar(name: str, ratio: float) -> Check:
    return check(name, ratio, f"<= {SIMILAR_MAX_RATIO:g} (similar)",
                  lambda r: r <= SIMILAR_MAX_RATIO)


def _about(name: str, value: float, target: float) -> Check:
    lo, hi = sorted((target * (1 - ABOUT_REL_TOL), target * (1 + ABOUT_REL_TOL)))
    return check(name, value, f"in [{lo:.4g}, {hi:.4g}] (about {target:g}, "
                  f"+-{ABOUT_REL_TOL:.0%})", lambda x: lo <= x <= hi)


# ---- the claims -----------------------------------------------------------------------------


Results = Mapping[tuple[str, int], SimResult]


def _get(results: Results, design: str, speed: int) -> SimResult:
    return results[(design, speed)]


def _c1(results: Results, spacing_m: float) -> ClaimVerdict:
    v = C1_SPEED_KMH * KMH
    geo = spacing_m / v
    window = max(LAG_SEARCH_MIN_S, 2 * geo, 2 * DELAY_PAPER_S)
    lo, hi = DELAY_PAPER_S * (1 - DELAY_REL_TOL), DELAY_PAPER_S * (1 + DELAY_REL_TOL)
    checks: list[Check] = []
    for d in DESIGNS:
        res = _get(results, d, C1_SPEED_KMH)
        ch = res.channels()
        for direction in ("vertical", "lateral"):
            lag = delay(res.t, ch[f"bogie_front_{direction}_mm"],
                        ch[f"bogie_rear_{direction}_mm"], window)
            checks.append(check(
                f"{d} {C1_SPEED_KMH} km/h rear-behind-front {direction} lag (s)", lag.lag_s,
                f"in [{lo:.3g}, {hi:.3g}] (about {DELAY_PAPER_S:g} s; spacing/v = {geo:.4g} s)",
                lambda x: lo <= x <= hi, CONSTRUCTION))
            checks.append(check(
                f"{d} {C1_SPEED_KMH} km/h {direction} correlation after alignment",
                lag.correlation, f"> {ALIGNED_CORR_MIN:g} (almost the same)",
                lambda r: r > ALIGNED_CORR_MIN))
    return make_verdict(
        "C1", "Front and rear bogie move almost alike with a delay of about 0.2 s "
        f"at {C1_SPEED_KMH} km/h (spacing {spacing_m:g} m).", checks)


def _c2(results: Results) -> ClaimVerdict:
    s = SPEEDS_KMH[0]
    checks: list[Check] = []
    for d in DESIGNS:
        res = _get(results, d, s)
        checks.append(check(f"{d} {s} km/h peak |bogie vertical| (mm)",
                             bogie_peak_mm(res, "vertical"),
                             f"<= {BOGIE_VERTICAL_BOUND_MM:g} mm",
                             lambda x: x <= BOGIE_VERTICAL_BOUND_MM, CALIBRATED))
    for d in DESIGNS:
        res = _get(results, d, s)
        checks.append(_slightly(f"{d} {s} km/h bogie RMS lateral / vertical",
                                bogie_rms_mm(res, "lateral") / bogie_rms_mm(res, "vertical")))
    return make_verdict(
        "C2", f"At {s} km/h bogie vertical displacement stays within +-10 mm for all designs; "
        "lateral fluctuates slightly more than vertical.", checks)


def _c3(results: Results) -> ClaimVerdict:
    lo, mid = SPEEDS_KMH[0], SPEEDS_KMH[1]
    checks: list[Check] = []
    for d in DESIGNS:
        checks.append(_slightly(
            f"{d} bogie vertical RMS {mid}/{lo} km/h",
            bogie_rms_mm(_get(results, d, mid), "vertical")
            / bogie_rms_mm(_get(results, d, lo), "vertical")))
    for d in DESIGNS:
        checks.append(_much(
            f"{d} bogie lateral RMS {mid}/{lo} km/h",
            bogie_rms_mm(_get(results, d, mid), "lateral")
            / bogie_rms_mm(_get(results, d, lo), "lateral")))
    a = bogie_rms_mm(_get(results, "A", mid), "lateral")
    for d in ("B", "C"):
        checks.append(_slightly(f"{mid} km/h bogie lateral RMS {d} / A",
                                bogie_rms_mm(_get(results, d, mid), "lateral") / a))
    return make_verdict(
        "C3", f"At {mid} km/h bogie vertical is slightly larger than at {lo} km/h, lateral much "
        "larger; lateral of B and C slightly larger than A.", checks)


def _c4(results: Results) -> ClaimVerdict:
    s = SPEEDS_KMH[2]
    vert = [bogie_rms_mm(_get(results, d, s), "vertical") for d in DESIGNS]
    checks = [_similar(f"{s} km/h bogie vertical RMS max/min over designs",
                       max(vert) / min(vert))]
    a = bogie_rms_mm(_get(results, "A", s), "lateral")
    for d in ("B", "C"):
        checks.append(_larger(f"{s} km/h bogie lateral RMS {d} / A",
                              bogie_rms_mm(_get(results, d, s), "lateral") / a))
    return make_verdict(
        "C4", f"At {s} km/h bogie vertical is similar for all designs; lateral of B and C "
        "larger than A.", checks)


def _c5(results: Results) -> ClaimVerdict:
    checks: list[Check] = []
    for direction in ("vertical", "lateral"):
        for d in DESIGNS:
            r = [bogie_rms_mm(_get(results, d, s), direction) for s in SPEEDS_KMH]
            for s0, s1, r0, r1 in zip(SPEEDS_KMH, SPEEDS_KMH[1:], r, r[1:], strict=False):
                checks.append(_larger(f"{d} bogie {direction} RMS {s1}/{s0} km/h", r1 / r0))
    for s in SPEEDS_KMH[:2]:
        vert = [bogie_rms_mm(_get(results, d, s), "vertical") for d in DESIGNS]
        checks.append(_similar(f"{s} km/h bogie vertical RMS max/min over designs",
                               max(vert) / min(vert)))
    s = SPEEDS_KMH[2]
    vb = {d: bogie_rms_mm(_get(results, d, s), "vertical") for d in DESIGNS}
    checks.append(_larger(f"{s} km/h bogie vertical RMS B / max(A, C) (B highest)",
                          vb["B"] / max(vb["A"], vb["C"])))
    for s in SPEEDS_KMH:
        lat = {d: bogie_rms_mm(_get(results, d, s), "lateral") for d in DESIGNS}
        checks.append(_larger(f"{s} km/h bogie lateral RMS C / max(A, B) (C highest)",
                              lat["C"] / max(lat["A"], lat["B"])))
        checks.append(_larger(f"{s} km/h bogie lateral RMS min(B, C) / A (A lowest)",
                              min(lat["B"], lat["C"]) / lat["A"]))
    return make_verdict(
        "C5", "RMS bogie displacement (vertical and lateral) grows with speed for every "
        "design; vertical alike over designs up to 600 km/h, B highest at 900 km/h; lateral: "
        "C highest and A lowest at every speed.", checks)


def _c6(results: Results, slow: Mapping[str, SimResult] | None) -> ClaimVerdict:
    checks: list[Check] = []
    for s in SPEEDS_KMH:
        for direction in ("vertical", "lateral"):
            peaks = {d: float(np.max(np.abs(carbody_acc_mm_s2(_get(results, d, s), direction))))
                     for d in DESIGNS}
            worst = max(peaks, key=lambda k: peaks[k])
            checks.append(check(
                f"{s} km/h peak |carbody {direction} acc| (mm/s^2, max over designs: {worst})",
                peaks[worst], f"<= {CARBODY_ACC_BOUND_MM_S2:g} mm/s^2",
                lambda x: x <= CARBODY_ACC_BOUND_MM_S2, CALIBRATED))
    s = PERIOD_SPEED_KMH
    for d in DESIGNS:
        res = _get(results, d, s)
        tv = dominant_period_s(res.t, carbody_acc_mm_s2(res, "vertical"), WELCH_SEGMENT_S)
        tl = dominant_period_s(res.t, carbody_acc_mm_s2(res, "lateral"), WELCH_SEGMENT_S)
        checks.append(check(
            f"{d} {s} km/h dominant period vertical/lateral carbody acc "
            f"(T_v = {fmt(tv)} s, T_l = {fmt(tl)} s)", tv / tl,
            "< 1 (vertical period shorter)", lambda r: r < 1.0))
    s = SLOW_SPEED_KMH
    for d in DESIGNS:
        res = slow[d] if slow is not None else _get(results, d, s)
        for direction in ("vertical", "lateral"):
            so = slow_oscillation(res.t, carbody_acc_mm_s2(res, direction), SLOW_BAND)
            how = f"{so.kind}, period {fmt(so.period_s)} s" if so.kind else "not measurable"
            checks.append(check(
                f"{d} {s} km/h carbody {direction} acc: power share of the acc or of its "
                f"envelope in {SLOW_PERIOD_MIN_S:g}-{SLOW_PERIOD_MAX_S:g} s periods after "
                f"{SLOW_ONSET_S:g} s ({how}; {res.t[-1]:.0f} s record)", so.share,
                f">= {SLOW_SHARE_MIN:g} (a visible slow oscillation or beat)",
                lambda x: x >= SLOW_SHARE_MIN))
    return make_verdict(
        "C6", "Carbody vertical and lateral acceleration within +-20 mm/s^2 at every speed and "
        "design; vertical period shorter than lateral; at 900 km/h a slow oscillation of about "
        "12 s period after about 10 s.", checks)


def _c7(results: Results) -> ClaimVerdict:
    lo, mid, hi = SPEEDS_KMH

    def acc_rms(d: str, s: int, direction: str) -> float:
        return rms(carbody_acc_mm_s2(_get(results, d, s), direction))

    checks: list[Check] = []
    for d in DESIGNS:
        checks.append(_about(f"{d} carbody vertical acc RMS change {lo}->{mid} km/h (mm/s^2)",
                             acc_rms(d, mid, "vertical") - acc_rms(d, lo, "vertical"),
                             VERTICAL_RISE_MM_S2))
        checks.append(_about(f"{d} carbody vertical acc RMS change {mid}->{hi} km/h (mm/s^2)",
                             acc_rms(d, hi, "vertical") - acc_rms(d, mid, "vertical"),
                             VERTICAL_FALL_MM_S2))
    for d in DESIGNS:
        for s0, s1 in ((lo, mid), (mid, hi)):
            checks.append(check(
                f"{d} carbody lateral acc RMS {s1}/{s0} km/h",
                acc_rms(d, s1, "lateral") / acc_rms(d, s0, "lateral"), "< 1 (falls with speed)",
                lambda r: r < 1.0))
    lat = {d: acc_rms(d, mid, "lateral") for d in DESIGNS}
    checks.append(_larger(f"{mid} km/h carbody lateral acc RMS A / max(B, C) (A highest)",
                          lat["A"] / max(lat["B"], lat["C"])))
    lat = {d: acc_rms(d, hi, "lateral") for d in DESIGNS}
    checks.append(_larger(f"{hi} km/h carbody lateral acc RMS min(B, C) / A (A lowest)",
                          min(lat["B"], lat["C"]) / lat["A"]))
    return make_verdict(
        "C7", "RMS carbody vertical acceleration rises by about 0.6 mm/s^2 from 300 to 600 km/h "
        "and falls by about 0.65 mm/s^2 from 600 to 900 km/h; RMS lateral acceleration falls "
        "with speed; A highest at 600 km/h and lowest at 900 km/h.", checks)


def _c8(results: Results) -> ClaimVerdict:
    checks: list[Check] = []
    for s in SPEEDS_KMH:
        lat = {d: bogie_rms_mm(_get(results, d, s), "lateral") for d in DESIGNS}
        checks.append(check(f"{s} km/h bogie lateral RMS min(B, C) / A",
                             min(lat["B"], lat["C"]) / lat["A"],
                             f"> {ORDER_MIN_RATIO:g} (repeats C5's A-lowest check)",
                             lambda r: r > ORDER_MIN_RATIO, REPEAT))
    s = SPEEDS_KMH[2]
    acc = {d: rms(carbody_acc_mm_s2(_get(results, d, s), "lateral")) for d in DESIGNS}
    checks.append(check(f"{s} km/h carbody lateral acc RMS min(B, C) / A",
                         min(acc["B"], acc["C"]) / acc["A"],
                         f"> {ORDER_MIN_RATIO:g} (repeats C7's A-lowest check)",
                         lambda r: r > ORDER_MIN_RATIO, REPEAT))
    return make_verdict(
        "C8", "Design A is the most advantageous; read as: A has the lowest RMS bogie lateral "
        "displacement at every speed and the lowest RMS carbody lateral acceleration at "
        "900 km/h (the two measures on which the paper's conclusions (1)-(2) rank A best).",
        checks)


def evaluate_claims(results: Mapping[tuple[str, int], SimResult],
                    spacing_m: float,
                    slow: Mapping[str, SimResult] | None = None) -> list[ClaimVerdict]:
    """Judge the paper's claims C1-C8 on the nine passive runs.

    Parameters
    ----------
    results : mapping
        ``(design, speed_kmh) -> SimResult`` for designs A, B, C and speeds 300, 600,
        900 km/h. Only ``t``, ``q`` and ``acc`` are read (through ``channels()``), sampled
        uniformly.
    spacing_m : float
        Bogie-centre spacing (``cfg.vehicle.bogie_spacing_m``): the geometric front-rear
        delay spacing / v is reported beside the paper's 0.2 s in C1.
    slow : mapping, optional
        ``design -> SimResult`` at SLOW_SPEED_KMH, SLOW_RECORD_S long, on which C6's
        slow-oscillation check is judged; ``None``: the 900 km/h runs of ``results``
        (too short to show a 12 s period when 30 s long, so that check then fails).

    Returns
    -------
    list of ClaimVerdict
        C1..C8 in order.

    Raises
    ------
    ValueError
        If a case is missing or ``spacing_m`` is not a positive finite number.
    """
    missing = [(d, s) for d in DESIGNS for s in SPEEDS_KMH if (d, s) not in results]
    if missing:
        raise ValueError(f"results: missing cases {missing}; need designs {DESIGNS} "
                         f"at speeds {SPEEDS_KMH} km/h")
    if slow is not None and any(d not in slow for d in DESIGNS):
        raise ValueError(f"slow: needs a {SLOW_SPEED_KMH} km/h run for each design {DESIGNS}")
    if not (isinstance(spacing_m, int | float) and math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m: must be a positive finite length, got {spacing_m!r}")
    return [_c1(results, float(spacing_m)), _c2(results), _c3(results), _c4(results),
            _c5(results), _c6(results, slow), _c7(results), _c8(results)]

