"""The paper's Section 6 results as computable claims C1-C8, judged on passive runs.

The paper describes Figs. 18-25 only in words (its Section 6). Each claim
here turns those words into numbered checks with a named tolerance, so a reproduction can
say, claim by claim and with the measured numbers, which results hold and which do not.
The runs are the nine Section 6 cases plus long records where an estimator needs them
(C6's period and slow oscillation). Every threshold, beside the words it reads, is
:mod:`.readings`.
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
from collections.abc import Callable, Mapping

import numpy as np

from ..physics.params import KMH
from .readings import (
    ABOUT_REL_TOL,
    ALIGNED_CORR_MIN,
    BOGIE_VERTICAL_BOUND_MM,
    C1_SPEED_KMH,
    CARBODY_ACC_BOUND_MM_S2,
    DELAY_PAPER_S,
    DELAY_REL_TOL,
    DESIGNS,
    FALL_OVER_RISE,
    LAG_SEARCH_MIN_S,
    ORDER_MIN_RATIO,
    PERIOD_SPEED_KMH,
    SIGNIFICANTLY_OVER_SLIGHTLY_MIN,
    SIMILAR_MAX_RATIO,
    SLIGHTLY_MAX,
    SLIGHTLY_MIN,
    SLOW_BAND,
    SLOW_ONSET_S,
    SLOW_PERIOD_MAX_S,
    SLOW_PERIOD_MIN_S,
    SLOW_SHARE_MIN,
    SLOW_SPEED_KMH,
    SPEEDS_KMH,
    VERTICAL_FALL_MM_S2,
    VERTICAL_RISE_MM_S2,
    WELCH_SEGMENT_S,
)
from .signals import (
    bogie_peak_mm,
    bogie_rms_mm,
    carbody_acc_mm_s2,
    delay,
    dominant_period_s,
    rms,
    slow_oscillation,
)
from .simulate import SimResult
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

# ---- how a check reads a word --------------------------------------------------------------


def _slightly(name: str, ratio: float) -> Check:
    return check(name, ratio, f"in ({SLIGHTLY_MIN:g}, {SLIGHTLY_MAX:g}] (slightly larger)",
                  lambda r: SLIGHTLY_MIN < r <= SLIGHTLY_MAX)


def _significantly(name: str, ratio: float, detail: str) -> Check:
    return check(name, ratio, f"> {SIGNIFICANTLY_OVER_SLIGHTLY_MIN:g} (significantly, where "
                 "the vertical grows slightly)", lambda r: r > SIGNIFICANTLY_OVER_SLIGHTLY_MIN,
                 detail=detail)


def _larger(name: str, ratio: float) -> Check:
    return check(name, ratio, f"> {ORDER_MIN_RATIO:g} (larger)", lambda r: r > ORDER_MIN_RATIO)


def _similar(name: str, ratio: float) -> Check:
    return check(name, ratio, f"<= {SIMILAR_MAX_RATIO:g} (similar)",
                  lambda r: r <= SIMILAR_MAX_RATIO)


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


def _lateral_over_a(results: Results, speed: int,
                    judge: Callable[[str, float], Check]) -> list[Check]:
    """The bogie lateral RMS of designs B and C over A's at ``speed`` km/h, each judged."""
    a = bogie_rms_mm(_get(results, "A", speed), "lateral")
    return [judge(f"{speed} km/h bogie lateral RMS {d} / A",
                  bogie_rms_mm(_get(results, d, speed), "lateral") / a) for d in ("B", "C")]


def _stands_out(what: str, values: Mapping[str, float], design: str, *,
                highest: bool) -> Check:
    """``design``'s ``what`` over the other designs' largest, or their smallest over it."""
    rest = {d: v for d, v in values.items() if d != design}
    if highest:
        return _larger(f"{what} {design} / max({', '.join(rest)}) ({design} highest)",
                       values[design] / max(rest.values()))
    return _larger(f"{what} min({', '.join(rest)}) / {design} ({design} lowest)",
                   min(rest.values()) / values[design])


def _c3(results: Results) -> ClaimVerdict:
    lo, mid = SPEEDS_KMH[0], SPEEDS_KMH[1]

    def growth(d: str, direction: str) -> float:
        return (bogie_rms_mm(_get(results, d, mid), direction)
                / bogie_rms_mm(_get(results, d, lo), direction))

    checks: list[Check] = []
    for d in DESIGNS:
        checks.append(_slightly(f"{d} bogie vertical RMS {mid}/{lo} km/h", growth(d, "vertical")))
    for d in DESIGNS:
        lat, vert = growth(d, "lateral"), growth(d, "vertical")
        checks.append(_significantly(
            f"{d} bogie lateral RMS {mid}/{lo} km/h over vertical RMS {mid}/{lo} km/h",
            lat / vert, f"lateral {mid}/{lo} = {fmt(lat)}, vertical {fmt(vert)}"))
    checks += _lateral_over_a(results, mid, _slightly)
    return make_verdict(
        "C3", f"At {mid} km/h bogie vertical is slightly larger than at {lo} km/h, lateral "
        "significantly larger; lateral of B and C slightly larger than A.", checks)


def _c4(results: Results) -> ClaimVerdict:
    s = SPEEDS_KMH[2]
    vert = [bogie_rms_mm(_get(results, d, s), "vertical") for d in DESIGNS]
    checks = [_similar(f"{s} km/h bogie vertical RMS max/min over designs",
                       max(vert) / min(vert))]
    checks += _lateral_over_a(results, s, _larger)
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
    checks.append(_stands_out(f"{s} km/h bogie vertical RMS", vb, "B", highest=True))
    for s in SPEEDS_KMH:
        lat = {d: bogie_rms_mm(_get(results, d, s), "lateral") for d in DESIGNS}
        checks.append(_stands_out(f"{s} km/h bogie lateral RMS", lat, "C", highest=True))
        checks.append(_stands_out(f"{s} km/h bogie lateral RMS", lat, "A", highest=False))
    return make_verdict(
        "C5", "RMS bogie displacement (vertical and lateral) grows with speed for every "
        "design; vertical alike over designs up to 600 km/h, B highest at 900 km/h; lateral: "
        "C highest and A lowest at every speed.", checks)


def _c6(results: Results, slow: Mapping[str, SimResult] | None,
        period: Mapping[str, SimResult] | None) -> ClaimVerdict:
    checks: list[Check] = []
    for s in SPEEDS_KMH:
        for direction in ("vertical", "lateral"):
            peaks = {d: float(np.max(np.abs(carbody_acc_mm_s2(_get(results, d, s), direction))))
                     for d in DESIGNS}
            worst = max(peaks, key=lambda k: peaks[k])
            checks.append(check(
                f"{s} km/h peak |carbody {direction} acc| (mm/s^2, max over designs)",
                peaks[worst], f"<= {CARBODY_ACC_BOUND_MM_S2:g} mm/s^2",
                lambda x: x <= CARBODY_ACC_BOUND_MM_S2, CALIBRATED, f"largest: {worst}"))
    s = PERIOD_SPEED_KMH
    for d in DESIGNS:
        res = period[d] if period is not None else _get(results, d, s)
        tv = dominant_period_s(res.t, carbody_acc_mm_s2(res, "vertical"), WELCH_SEGMENT_S)
        tl = dominant_period_s(res.t, carbody_acc_mm_s2(res, "lateral"), WELCH_SEGMENT_S)
        checks.append(check(
            f"{d} {s} km/h dominant period vertical/lateral carbody acc", tv / tl,
            "< 1 (vertical period somewhat shorter)", lambda r: r < 1.0,
            detail=f"T_v = {fmt(tv)} s, T_l = {fmt(tl)} s; {res.t[-1]:.0f} s record, "
            f"{WELCH_SEGMENT_S:g} s Welch segments"))
    s = SLOW_SPEED_KMH
    for d in DESIGNS:
        res = slow[d] if slow is not None else _get(results, d, s)
        for direction in ("vertical", "lateral"):
            so = slow_oscillation(res.t, carbody_acc_mm_s2(res, direction), SLOW_BAND)
            how = f"{so.kind}, period {fmt(so.period_s)} s" if so.kind else "not measurable"
            checks.append(check(
                f"{d} {s} km/h carbody {direction} acc: power share of the acc or of its "
                f"envelope in {SLOW_PERIOD_MIN_S:g}-{SLOW_PERIOD_MAX_S:g} s periods after "
                f"{SLOW_ONSET_S:g} s", so.share,
                f">= {SLOW_SHARE_MIN:g} (a visible slow oscillation or beat)",
                lambda x: x >= SLOW_SHARE_MIN, detail=f"{how}; {res.t[-1]:.0f} s record"))
    return make_verdict(
        "C6", "Carbody vertical and lateral acceleration within +-20 mm/s^2 at every speed and "
        "design; vertical period shorter than lateral; at 900 km/h a slow oscillation of about "
        "12 s period after about 10 s.", checks)


def _c7(results: Results) -> ClaimVerdict:
    lo, mid, hi = SPEEDS_KMH

    def acc_rms(d: str, s: int, direction: str) -> float:
        return rms(carbody_acc_mm_s2(_get(results, d, s), direction))

    lo_r, hi_r = FALL_OVER_RISE * (1 - ABOUT_REL_TOL), FALL_OVER_RISE * (1 + ABOUT_REL_TOL)
    checks: list[Check] = []
    for d in DESIGNS:
        rise = acc_rms(d, mid, "vertical") - acc_rms(d, lo, "vertical")
        fall = acc_rms(d, hi, "vertical") - acc_rms(d, mid, "vertical")
        checks.append(check(f"{d} carbody vertical acc RMS change {lo}->{mid} km/h (mm/s^2)",
                            rise, f"> 0 (increased; paper: about +{VERTICAL_RISE_MM_S2:g})",
                            lambda x: x > 0))
        checks.append(check(f"{d} carbody vertical acc RMS change {mid}->{hi} km/h (mm/s^2)",
                            fall, f"< 0 (decreased; paper: about {VERTICAL_FALL_MM_S2:g})",
                            lambda x: x < 0))
        ratio = -fall / rise if rise > 0 and fall < 0 else math.nan
        checks.append(check(
            f"{d} carbody vertical acc RMS fall {mid}->{hi} over rise {lo}->{mid} km/h", ratio,
            f"in [{lo_r:.3g}, {hi_r:.3g}] (about {-VERTICAL_FALL_MM_S2:g} / "
            f"{VERTICAL_RISE_MM_S2:g} = {FALL_OVER_RISE:.3g}, +-{ABOUT_REL_TOL:.0%})",
            lambda r: lo_r <= r <= hi_r,
            detail=f"rise {fmt(rise)}, change {fmt(fall)} mm/s^2 (NaN unless a rise, then a "
            "fall)"))
    for d in DESIGNS:
        for s0, s1 in ((lo, mid), (mid, hi)):
            checks.append(check(
                f"{d} carbody lateral acc RMS {s1}/{s0} km/h",
                acc_rms(d, s1, "lateral") / acc_rms(d, s0, "lateral"), "< 1 (falls with speed)",
                lambda r: r < 1.0))
    lat = {d: acc_rms(d, mid, "lateral") for d in DESIGNS}
    checks.append(_stands_out(f"{mid} km/h carbody lateral acc RMS", lat, "A", highest=True))
    lat = {d: acc_rms(d, hi, "lateral") for d in DESIGNS}
    checks.append(_stands_out(f"{hi} km/h carbody lateral acc RMS", lat, "A", highest=False))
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
                    slow: Mapping[str, SimResult] | None = None,
                    period: Mapping[str, SimResult] | None = None) -> list[ClaimVerdict]:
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
    period : mapping, optional
        ``design -> SimResult`` at PERIOD_SPEED_KMH, PERIOD_RECORD_S long, on which C6's
        period comparison is judged; ``None``: the PERIOD_SPEED_KMH runs of ``results``.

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
    if period is not None and any(d not in period for d in DESIGNS):
        raise ValueError(f"period: needs a {PERIOD_SPEED_KMH} km/h run for each design {DESIGNS}")
    if not (isinstance(spacing_m, int | float) and math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m: must be a positive finite length, got {spacing_m!r}")
    return [_c1(results, float(spacing_m)), _c2(results), _c3(results), _c4(results),
            _c5(results), _c6(results, slow, period), _c7(results), _c8(results)]
