"""The equivalent EDS model against the paper's own numbers (Tables 2, 3, Eq. 3)."""

from __future__ import annotations

import math

import pytest

from capsule_gym.physics.eds import TravelingBody
from capsule_gym.physics.model import equilibrium, liftoff_speed_kmh
from capsule_gym.physics.params import KMH, load_design, load_model_config
from capsule_gym.studies.reference import KNOWN_INCONSISTENT, compare_forces

ROWS = compare_forces()


@pytest.mark.parametrize("row", [r for r in ROWS if r.quantity.startswith("levitation_force")],
                         ids=lambda r: f"{r.design}-{r.quantity}")
def test_table2_within_1p5_percent(row) -> None:
    assert abs(row.rel_error) < 0.015, row


@pytest.mark.parametrize(
    "row",
    [r for r in ROWS if r.quantity.endswith(("_mean_kN", "_ripple_kN"))
     and (r.design, r.quantity) not in KNOWN_INCONSISTENT],
    ids=lambda r: f"{r.design}-{r.quantity}",
)
def test_table3_within_4_percent(row) -> None:
    assert abs(row.rel_error) < 0.04, row


def test_design_b_guidance_ripple_is_the_table9_value_and_flagged() -> None:
    """Table 9 (used) gives 0.23 kN; Table 3 prints 0.083 kN. The row must say so and
    the model must really be Table 9's number, computed by hand here."""
    (row,) = [r for r in ROWS if (r.design, r.quantity) == ("B", "guidance_ripple_kN")]
    z, y = 0.04, 0.02
    by_hand = 1e3 * (0.084 + 73.44 * z**2) * (54.06 + 1e4 * y**2) * y / 1e3  # Table 9, B
    assert row.model == pytest.approx(by_hand, rel=1e-12)
    assert "inconsistency" in row.note
    assert abs(row.rel_error) > 1.0  # the disagreement with Table 3 is reported, not hidden


def test_design_a_ripple_factor_is_22_55_not_2255() -> None:
    """With the printed 2255 the ripple would be ~100x the mean (so it must be 22.55)."""
    (row,) = [r for r in ROWS if (r.design, r.quantity) == ("A", "levitation_ripple_kN")]
    assert row.model < 0.1 * 13.292


@pytest.mark.parametrize("design,period_ms", [("A", 1.944), ("B", 2.916), ("C", 3.888)])
def test_eq3_ripple_period(design: str, period_ms: float) -> None:
    des = load_design(design)
    assert des.pole_pitch_m / (500 * KMH) * 1e3 == pytest.approx(period_ms, abs=5e-4)
    (row,) = [r for r in ROWS if (r.design, r.quantity) == (design, "ripple_period_ms")]
    assert abs(row.rel_error) < 1e-3


def test_speed_factor_is_one_at_fit_speed_and_matches_eq8() -> None:
    """Table 5 c1 = 327.1e3 exp(-14.22/v) equals Eq. (8)'s 295.3e3 only for v in m/s."""
    assert 327.1e3 * math.exp(-14.22 / (500 * KMH)) == pytest.approx(295.3e3, rel=2e-3)
    tb = TravelingBody(load_design("A"))
    assert tb.factors(500.0) == pytest.approx((1.0, 1.0))
    assert tb.factors(300.0)[0] < 1.0 < tb.factors(900.0)[0]


@pytest.mark.parametrize("design,expected", [("A", 133.0), ("B", 60.0), ("C", 44.0)])
def test_liftoff_speed(design: str, expected: float) -> None:
    """Closed form against brute force: the largest force over z equals the load."""
    cfg = load_model_config(design)
    v = liftoff_speed_kmh(cfg)
    assert v == pytest.approx(expected, rel=0.02)
    tb = TravelingBody(cfg.design)
    load = cfg.vehicle.bogie_load_N / (2 * cfg.vehicle.force_factor_per_side)
    zs = [-k * 1e-4 for k in range(1, 2000)]
    fmax = max(tb.forces(v, z, 0.0)[0] for z in zs)
    assert fmax == pytest.approx(load, rel=1e-6)
    assert max(tb.forces(0.98 * v, z, 0.0)[0] for z in zs) < load


def test_a_vehicle_too_heavy_to_lift_off_says_so() -> None:
    """A carbody too heavy to lift off at any speed read "lift-off speed inf km/h; allowed:
    inf < speed_kmh". Now the line says it cannot lift off at any speed, with its masses and
    the most the magnets lift (checked against the force law itself at 10^9 km/h, by brute
    force over z), and the heaviest carbody that lifts off, which the closed-form lift-off
    speed confirms on either side."""
    import re

    from capsule_gym.physics.model import SpeedError, check_speed

    cfg = load_model_config("A", {"vehicle": {"carbody_mass_kg": 900_000.0}})
    with pytest.raises(SpeedError) as exc:
        check_speed(cfg, 600.0)
    msg = str(exc.value)
    assert "inf" not in msg and "\n" not in msg
    assert "design A cannot lift off at any speed" in msg and "carbody_mass_kg 900000" in msg
    m = re.search(r"the most its magnets lift, ([\d.]+) kN per bogie.*carbody_mass_kg < (\d+)",
                  msg)
    assert m is not None, msg
    lift_kN, carbody_max = float(m.group(1)), float(m.group(2))
    tb = TravelingBody(cfg.design)
    per_bogie = 2 * cfg.vehicle.force_factor_per_side
    peak = max(tb.forces(1e9, -k * 1e-4, 0.0)[0] for k in range(1, 2000)) * per_bogie
    assert lift_kN == pytest.approx(peak / 1e3, rel=1e-3)
    for mass, lifts in ((0.999 * carbody_max, True), (1.001 * carbody_max, False)):
        c = load_model_config("A", {"vehicle": {"carbody_mass_kg": mass}})
        assert math.isfinite(liftoff_speed_kmh(c)) == lifts, mass


def test_running_height_rises_with_speed(cfg_a) -> None:
    hs = [equilibrium(cfg_a, v).z_abs_m for v in (300, 500, 900)]
    assert hs[0] < hs[1] < hs[2] < 0
    # the running height of the nonlinear law (tangent and secant stiffness differ)
    assert [round(1e3 * h) for h in hs] == [-59, -54, -51]


def test_tangent_below_secant(cfg_a) -> None:
    eq = equilibrium(cfg_a, 500)
    assert eq.k_lev_tangent_N_m < eq.k_lev_secant_N_m
