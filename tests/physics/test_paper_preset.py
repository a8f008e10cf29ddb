"""The shipped `paper` irregularity meets the paper's words (C2, C6 are upper bounds) and is
a standard spectrum over its standard band.

The preset is written by tools/regenerate/calibrate_paper_irregularity.py; this re-measures it, so a
change of the model that moves the baseline out of the envelopes (or far below them) fails
here until the calibration is re-run.
"""

from __future__ import annotations

from capsule_gym.physics.guideway import resolve_irregularity
from capsule_gym.studies.simulate import RunSpec, simulate_many

SPEEDS = (300, 600, 900)
#: the standard bands: FRA 1.524-304.8 m; German 0.5-80 m or the FRA band
BANDS = {"fra": {(1.524, 304.8)}, "german": {(0.5, 80.0), (1.524, 304.8)}}


def test_paper_preset_is_a_standard_spectrum() -> None:
    spec = resolve_irregularity("paper")
    assert (spec.wavelength_min_m, spec.wavelength_max_m) in BANDS[spec.spectrum]
    assert spec.lateral_wavelength_max_m in (None, spec.wavelength_max_m)  # no cut
    # the published vertical-to-lateral ratio: one amplitude factor for both directions
    assert spec.vertical_scale == spec.lateral_scale > 0


def test_paper_preset_fills_the_upper_bounds() -> None:
    runs = [RunSpec(d, v, 30.0, 0, "paper") for d in "ABC" for v in SPEEDS]
    res = {(r.design, int(r.speed_kmh)): out for r, out in zip(runs, simulate_many(runs),
                                                               strict=True)}
    usage = {"C2": max(max(res[d, 300].summary["peak"]["bogie_front_vertical_mm"],
                           res[d, 300].summary["peak"]["bogie_rear_vertical_mm"])
                       for d in "ABC") / 10.0}
    for v in SPEEDS:
        for ch in ("carbody_vertical_acc_mm_s2", "carbody_lateral_acc_mm_s2"):
            usage[f"C6 {ch} {v}"] = max(res[d, v].summary["peak"][ch] for d in "ABC") / 20.0
    assert max(usage.values()) <= 1.0, usage          # within the paper's bounds
    assert max(usage.values()) >= 0.9, usage          # as large as they allow
