"""Guideway irregularity: spectra, presets, synthesis and Hermite interpolation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from capsule_gym.config import ConfigError, load_yaml
from capsule_gym.physics.guideway import (
    PRESET_NAMES,
    IrregularitySpec,
    Profile,
    _interval_variance,
    band_variance,
    load_presets,
    psd,
    resolve_irregularity,
    synthesize,
)

REPO = Path(__file__).resolve().parents[2]


def _profile(name: str, length_m: float = 20_000.0, seed: int = 1, dx_m: float = 0.1) -> Profile:
    return synthesize(resolve_irregularity(name), 0.0, length_m, dx_m, np.random.default_rng(seed))


# --- presets and validation -------------------------------------------------------------


def test_preset_names_follow_the_yaml_and_paper_is_last() -> None:
    keys = tuple(load_yaml(REPO / "configs" / "irregularity.yaml"))
    assert PRESET_NAMES == keys
    expected = {"none", "german-low", "german-high", "paper"} | {f"fra{c}" for c in range(1, 7)}
    assert set(keys) == expected
    assert keys[-1] == "paper"
    presets = load_presets()
    for name, spec in presets.items():
        assert spec.source, name
    assert presets["fra3"].spectrum == "fra" and presets["fra3"].fra_class == 3
    assert presets["german-high"].german_level == "high"
    assert presets["none"].spectrum == "none"
    assert "calibrate_paper_irregularity.py" in presets["paper"].source


def test_resolve_forms() -> None:
    assert resolve_irregularity(None).spectrum == "none"
    spec = resolve_irregularity("fra5")
    assert resolve_irregularity(spec) is spec
    over = resolve_irregularity({"preset": "fra5", "vertical_scale": 0.5})
    assert over.fra_class == 5 and over.vertical_scale == 0.5 and over.lateral_scale == 1.0
    assert "vertical_scale=0.5" in over.source
    full = resolve_irregularity({"spectrum": "german", "german_level": "high"})
    assert full.german_level == "high" and full.wavelength_max_m == 304.8


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("foo", r"irregularity: 'foo' is not a preset; allowed: none, fra1, .*paper"),
        ({"preset": "foo"}, r"irregularity\.preset: 'foo' is not a preset"),
        ({"preset": "fra6", "colour": 1}, r"irregularity\.colour: unknown key"),
        ({"spectrum": "fra", "bogus": 1}, r"irregularity\.bogus: unknown key"),
        ({"spectrum": "pink"}, r"irregularity\.spectrum: 'pink' is not allowed"),
        ({"fra_class": 6}, r"irregularity\.spectrum: required key is missing"),
        ({"spectrum": "fra", "fra_class": 7}, r"irregularity\.fra_class: .*1\.\.6"),
        ({"spectrum": "fra", "fra_class": 0}, r"fra_class: .*1\.\.6"),
        ({"spectrum": "fra", "fra_class": 2.0}, r"fra_class: expected an integer"),
        ({"preset": "fra6", "vertical_scale": -1.0}, r"irregularity\.vertical_scale: .*negative"),
        ({"preset": "fra6", "lateral_scale": math.inf}, r"lateral_scale: .*finite"),
        (
            {"spectrum": "german", "wavelength_min_m": 400.0},
            r"irregularity\.wavelength_min_m: must be < wavelength_max_m",
        ),
        ({"spectrum": "german", "wavelength_min_m": 0.0}, r"wavelength_min_m: .*positive"),
        ({"spectrum": "german", "german_level": "mid"}, r"german_level: 'mid' is not allowed"),
        (3, r"irregularity: expected a preset name"),
    ],
)
def test_bad_input_raises_config_error_naming_the_field(value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        resolve_irregularity(value)  # type: ignore[arg-type]


def test_direct_construction_is_validated() -> None:
    with pytest.raises(ConfigError, match="fra_class"):
        IrregularitySpec("fra", fra_class=7)
    with pytest.raises(ConfigError, match="wavelength_min_m"):
        IrregularitySpec("fra", wavelength_min_m=10.0, wavelength_max_m=10.0)
    with pytest.raises(ConfigError, match="vertical_scale"):
        IrregularitySpec("german", vertical_scale=-0.1)
    with pytest.raises(ConfigError, match="spectrum"):
        IrregularitySpec("white")  # type: ignore[arg-type]


def test_bad_preset_file_names_file_and_entry(tmp_path: Path) -> None:
    f = tmp_path / "irregularity.yaml"
    f.write_text("ok:\n  spectrum: none\nbad:\n  spectrum: fra\n  fra_class: 9\n")
    with pytest.raises(ConfigError, match=r"irregularity\.yaml:bad\.fra_class"):
        load_presets(f)


# --- spectra ----------------------------------------------------------------------------


def test_psd_formulas_and_scale() -> None:
    om = np.array([0.05, 0.8245, 3.0])
    fra6 = resolve_irregularity("fra6")
    a = 0.0339e-4
    expected = 0.25 * a * 0.8245**2 / (om**2 * (om**2 + 0.8245**2))
    np.testing.assert_allclose(psd(fra6, om, "vertical"), expected, rtol=1e-12)
    ger = resolve_irregularity("german-high")
    expected = 6.125e-7 * 0.8246**2 / ((om**2 + 0.0206**2) * (om**2 + 0.8246**2))
    np.testing.assert_allclose(psd(ger, om, "lateral"), expected, rtol=1e-12)
    scaled = resolve_irregularity({"preset": "german-high", "lateral_scale": 3.0})
    np.testing.assert_allclose(psd(scaled, om, "lateral"), 9.0 * expected, rtol=1e-12)
    assert np.all(psd(resolve_irregularity("none"), om, "vertical") == 0.0)
    with pytest.raises(ValueError, match="omega"):
        psd(fra6, np.array([0.0, 1.0]), "vertical")
    with pytest.raises(ValueError, match="direction"):
        psd(fra6, om, "longitudinal")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("name", "rms_long_mm", "rms_short_mm"),
    [("german-low", 3.8, 2.1), ("german-high", 6.3, 3.4), ("fra6", 6.3, 3.1), ("fra5", 15.6, 7.6)],
)
def test_band_variance_matches_the_notes(
    name: str, rms_long_mm: float, rms_short_mm: float
) -> None:
    # Vertical RMS quoted in the notes for 1.524-304.8 m and 0.5-80 m wavelengths.
    spec = resolve_irregularity(name)
    short = resolve_irregularity(
        {"preset": name, "wavelength_min_m": 0.5, "wavelength_max_m": 80.0}
    )
    rms_long = math.sqrt(band_variance(spec, "vertical")) * 1e3
    rms_short = math.sqrt(band_variance(short, "vertical")) * 1e3
    assert rms_long == pytest.approx(rms_long_mm, rel=0.05)
    assert rms_short == pytest.approx(rms_short_mm, rel=0.05)


@pytest.mark.parametrize("name", ["fra1", "fra6", "german-low", "german-high"])
@pytest.mark.parametrize("direction", ["vertical", "lateral"])
def test_quad_agrees_with_closed_form(name: str, direction: str) -> None:
    spec = resolve_irregularity(name)
    lo, hi = spec.omega_band
    exact = _interval_variance(spec, direction, np.array([lo]), np.array([hi]))[0]  # type: ignore[arg-type]
    assert band_variance(spec, direction) == pytest.approx(exact, rel=1e-8)  # type: ignore[arg-type]


# --- synthesis --------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["fra6", "german-low", "german-high"])
def test_profile_rms_equals_band_integral(name: str) -> None:
    spec = resolve_irregularity(name)
    prof = _profile(name, length_m=20_000.0)
    for direction, samples in (("vertical", prof.z), ("lateral", prof.y)):
        target = math.sqrt(band_variance(spec, direction))  # type: ignore[arg-type]
        rms = float(np.sqrt(np.mean(samples**2)))
        assert rms == pytest.approx(target, rel=0.05), (name, direction)
        assert abs(float(np.mean(samples))) < 0.1 * target


def test_profile_layout() -> None:
    prof = _profile("fra6", length_m=1000.0, dx_m=0.1)
    n = math.ceil(1000.0 / 0.1) + 4
    arr = prof.as_array()
    assert arr.shape == (4, n) and arr.dtype == np.float64 and arr.flags.c_contiguous
    for row, name in zip(arr, ("z", "dz", "y", "dy"), strict=True):
        a = getattr(prof, name)
        assert a.dtype == np.float64 and a.flags.c_contiguous and not a.flags.writeable
        np.testing.assert_array_equal(row, a)
    assert prof.x_end_m >= 1000.0 + 3 * 0.1


def test_determinism_per_seed() -> None:
    a, b, c = (_profile("german-high", 2000.0, seed) for seed in (7, 7, 8))
    for name in ("z", "dz", "y", "dy"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert not np.allclose(getattr(a, name), getattr(c, name))
    # vertical and lateral use independent phases
    assert abs(np.corrcoef(a.z, a.y)[0, 1]) < 0.5


def test_zero_profiles_draw_the_same_random_numbers() -> None:
    rng_none, rng_fra = np.random.default_rng(3), np.random.default_rng(3)
    none = synthesize(resolve_irregularity("none"), 0.0, 500.0, 0.1, rng_none)
    synthesize(resolve_irregularity("fra6"), 0.0, 500.0, 0.1, rng_fra)
    assert rng_none.random() == rng_fra.random()
    for name in ("z", "dz", "y", "dy"):
        assert np.all(getattr(none, name) == 0.0)
    # a zero lateral scale leaves the vertical draw untouched
    flat = synthesize(
        resolve_irregularity({"preset": "fra6", "lateral_scale": 0.0}),
        0.0,
        500.0,
        0.1,
        np.random.default_rng(3),
    )
    ref = _profile("fra6", 500.0, seed=3)
    np.testing.assert_array_equal(flat.z, ref.z)
    assert np.all(flat.y == 0.0)


def test_vertical_scale_doubles_vertical_only() -> None:
    ref = _profile("fra6", 3000.0, seed=11)
    spec2 = resolve_irregularity({"preset": "fra6", "vertical_scale": 2.0})
    two = synthesize(spec2, 0.0, 3000.0, 0.1, np.random.default_rng(11))
    np.testing.assert_allclose(two.z, 2.0 * ref.z, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(two.dz, 2.0 * ref.dz, rtol=1e-12, atol=0.0)
    np.testing.assert_array_equal(two.y, ref.y)
    np.testing.assert_array_equal(two.dy, ref.dy)


def test_slope_is_the_derivative_of_the_profile() -> None:
    dx = 0.02  # fine grid: central differences good to (Omega dx)^2 / 6 < 0.2 %
    prof = _profile("german-high", 2000.0, seed=5, dx_m=dx)
    for f, df in ((prof.z, prof.dz), (prof.y, prof.dy)):
        fd = (f[2:] - f[:-2]) / (2 * dx)
        err = np.sqrt(np.mean((fd - df[1:-1]) ** 2)) / np.sqrt(np.mean(df**2))
        assert err < 2e-3


def test_evaluate_is_exact_at_grid_points_and_c1() -> None:
    prof = synthesize(resolve_irregularity("fra6"), 250.0, 800.0, 0.1, np.random.default_rng(2))
    z, dz, y, dy = prof.evaluate(prof.x)
    np.testing.assert_array_equal(z, prof.z)
    np.testing.assert_array_equal(dz, prof.dz)
    np.testing.assert_array_equal(y, prof.y)
    np.testing.assert_array_equal(dy, prof.dy)
    # the returned derivative is the derivative of the returned interpolant
    x = np.random.default_rng(0).uniform(prof.x0_m + 0.01, prof.x_end_m - 0.01, 2000)
    h = 1e-5
    zp, _, yp, _ = prof.evaluate(x + h)
    zm, _, ym, _ = prof.evaluate(x - h)
    z, dz, y, dy = prof.evaluate(x)
    for fp, fm, d, ref in ((zp, zm, dz, prof.dz), (yp, ym, dy, prof.dy)):
        fd = (fp - fm) / (2 * h)
        assert np.max(np.abs(fd - d)) < 1e-6 * np.max(np.abs(ref))
    zs, dzs, _, _ = prof.evaluate(float(prof.x[10]))
    assert np.ndim(zs) == 0 and zs == prof.z[10] and dzs == prof.dz[10]


def test_hermite_accuracy_on_a_known_function() -> None:
    dx, k = 0.1, 4.12  # k = 2 pi / 1.524 m, the shortest FRA wavelength
    xs = np.arange(0.0, 30.0 + dx / 2, dx)
    prof = Profile(0.0, dx, np.sin(k * xs), k * np.cos(k * xs), np.cos(k * xs), -k * np.sin(k * xs))
    x = np.random.default_rng(4).uniform(0.0, 30.0, 3000)
    z, dz, y, dy = prof.evaluate(x)
    assert np.max(np.abs(z - np.sin(k * x))) < 1e-4  # (k dx)^4 / 384
    assert np.max(np.abs(dz - k * np.cos(k * x))) < 3e-3 * k
    assert np.max(np.abs(y - np.cos(k * x))) < 1e-4
    assert np.max(np.abs(dy + k * np.sin(k * x))) < 3e-3 * k


def test_evaluate_outside_range_raises() -> None:
    prof = synthesize(resolve_irregularity("fra6"), 100.0, 50.0, 0.1, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"outside the sampled range \[100\.0, "):
        prof.evaluate(99.9)
    with pytest.raises(ValueError, match="outside the sampled range"):
        prof.evaluate(np.array([120.0, prof.x_end_m + 0.05]))
    prof.evaluate(np.array([prof.x0_m, prof.x_end_m]))  # both ends are valid


def test_synthesize_argument_checks() -> None:
    spec = resolve_irregularity("fra6")
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="dx_m"):
        synthesize(spec, 0.0, 100.0, 1.0, rng)  # 1.0 > 1.524 / 2: band not resolved
    with pytest.raises(ValueError, match="length_m"):
        synthesize(spec, 0.0, -1.0, 0.1, rng)
    synthesize(resolve_irregularity("none"), 0.0, 100.0, 5.0, rng)  # zero profile: any dx


def _max_acf(f: np.ndarray, dx_m: float, lag_min_m: float, lag_max_m: float) -> float:
    """Largest |normalised autocorrelation| of ``f`` over lags in (lag_min_m, lag_max_m)."""
    n = f.size
    f = f - f.mean()
    spec = np.fft.rfft(f, n=2 * n)
    acf = np.fft.irfft(np.abs(spec) ** 2)[:n]
    acf /= (n - np.arange(n)) * np.mean(f**2)  # unbiased estimate, normalised by variance
    lags = np.arange(n) * dx_m
    return float(np.max(np.abs(acf[(lags > lag_min_m) & (lags < lag_max_m)])))


def test_record_does_not_repeat() -> None:
    length = 7500.0
    prof = _profile("german-low", length, seed=9)
    assert prof.period_m >= length
    # lags up to half the record (beyond, the estimate rests on too little overlap)
    for f in (prof.z, prof.y):
        assert _max_acf(f, prof.dx_m, 1000.0, length / 2) < 0.5
    # the check is sensitive: a record repeating every 1.5 km returns to ~1
    tiled = np.tile(prof.z[:15_000], 5)
    assert _max_acf(tiled, prof.dx_m, 1000.0, length / 2) > 0.95
