"""Guideway irregularity: vertical profile and lateral alignment.

Spectra (one-sided PSDs in m^2/(rad/m), spatial frequency Omega in rad/m) are the two
standard families of railway and maglev ride studies:

* the US Federal Railroad Administration track classes 1-6 (``spectrum: fra``),
* the German high-speed track spectra, low and high interference (``spectrum: german``),
* ``none``: a perfectly smooth guideway.

Named presets live in ``configs/irregularity.yaml``; :func:`resolve_irregularity` turns a
preset name, a mapping or a spec into an :class:`IrregularitySpec`. :func:`synthesize`
draws a random profile by the spectral representation method (inverse real FFT) and
returns a :class:`Profile` holding values and exact slopes on a uniform grid, which is
interpolated by cubic Hermite polynomials (:meth:`Profile.evaluate`, the reference for the
compiled core's interpolation)::

    spec = resolve_irregularity("fra6")
    prof = synthesize(spec, x0_m=0.0, length_m=10_000.0, dx_m=0.1,
                      rng=np.random.default_rng(0))
    z, dz, y, dy = prof.evaluate(1234.5)

Above ~500 lines as one idea, the guideway input from its standard spectra to the sampled
profile the core reads: the spectra, their presets and the synthesis share the spec's
validation and its units.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from scipy import fft as sp_fft
from scipy import integrate

from ..config import (
    ConfigError,
    check_nonnegative,
    config_dir,
    content_digest,
    from_dict,
    load_yaml,
    merge,
    to_dict,
)

Spectrum = Literal["none", "fra", "german"]
GermanLevel = Literal["low", "high"]
Direction = Literal["vertical", "lateral"]
FloatArray = npt.NDArray[np.float64]

SPECTRA: tuple[str, ...] = ("none", "fra", "german")
GERMAN_LEVELS: tuple[str, ...] = ("low", "high")
DIRECTIONS: tuple[str, ...] = ("vertical", "lateral")

# US FRA track spectrum: S = k A Oc^2 / (Omega^2 (Omega^2 + Oc^2)),
# k = 0.25, Oc = 0.8245 rad/m, A in cm^2 rad/m (times 1e-4 for m^2 rad/m).
FRA_K = 0.25
FRA_OMEGA_C = 0.8245  # rad/m
FRA_A_CM2 = 1e-4  # cm^2 -> m^2
# Class 1..6: (A_v vertical profile, A_a alignment), cm^2 rad/m (notes' table).
FRA_A: dict[int, tuple[float, float]] = {
    1: (1.2107, 3.3634),
    2: (1.0181, 1.2107),
    3: (0.6816, 0.4128),
    4: (0.5376, 0.3027),
    5: (0.2095, 0.0762),
    6: (0.0339, 0.0339),
}

# German high-speed track spectrum:
# S = A Oc^2 / ((Omega^2 + Or^2)(Omega^2 + Oc^2)), Oc = 0.8246, Or = 0.0206 rad/m, A in m rad.
GERMAN_OMEGA_C = 0.8246  # rad/m
GERMAN_OMEGA_R = 0.0206  # rad/m
# Level: (A_v vertical profile, A_a alignment), m rad.
GERMAN_A: dict[str, tuple[float, float]] = {
    "low": (4.032e-7, 2.119e-7),
    "high": (1.080e-6, 6.125e-7),
}

# The synthesised record (one period of the trigonometric sum) is at least this many
# longest wavelengths long, so even short profiles resolve the whole band with >= 8 bins
# per unit of 2 pi / lambda_max (and the DC bin never carries band content).
MIN_RECORD_WAVELENGTHS = 8.0
# Extra samples kept past the requested length, so interpolation near the end is valid.
TAIL_SAMPLES = 4
# Positions within this fraction of dx of a grid point are snapped onto it in evaluate().
_SNAP = 1e-9


def _allowed(values: tuple[Any, ...]) -> str:
    return ", ".join(repr(v) for v in values)


@dataclass(frozen=True)
class IrregularitySpec:
    """Which irregularity spectrum to draw the guideway from, and how to scale it.

    Attributes
    ----------
    spectrum
        ``"none"`` (zero profile), ``"fra"`` (US FRA class ``fra_class``) or ``"german"``
        (German high-speed, ``german_level`` interference).
    fra_class
        FRA track class 1..6 (used when ``spectrum == "fra"``); 6 is the smoothest.
    german_level
        ``"low"`` or ``"high"`` interference (used when ``spectrum == "german"``).
    wavelength_min_m, wavelength_max_m
        Wavelength band synthesised and integrated, ``0 < min < max`` (m).
    lateral_wavelength_max_m
        Longest wavelength of the lateral alignment when it differs from the vertical
        profile's (``None``: ``wavelength_max_m``); must exceed ``wavelength_min_m``.
    vertical_scale, lateral_scale
        Amplitude (not PSD) factors on the vertical profile and the lateral alignment,
        finite and >= 0; the PSD scales with their squares.
    source
        One-line provenance (free text).
    """

    spectrum: Spectrum
    fra_class: int = 6
    german_level: GermanLevel = "low"
    wavelength_min_m: float = 1.524
    wavelength_max_m: float = 304.8
    vertical_scale: float = 1.0
    lateral_scale: float = 1.0
    lateral_wavelength_max_m: float | None = None
    source: str = ""

    def __post_init__(self) -> None:
        if self.spectrum not in SPECTRA:
            raise ConfigError(
                f"spectrum: {self.spectrum!r} is not allowed; allowed values: {_allowed(SPECTRA)}"
            )
        if self.german_level not in GERMAN_LEVELS:
            raise ConfigError(
                f"german_level: {self.german_level!r} is not allowed; allowed values: "
                + _allowed(GERMAN_LEVELS)
            )
        if (
            isinstance(self.fra_class, bool)
            or not isinstance(self.fra_class, int)
            or self.fra_class not in FRA_A
        ):
            raise ConfigError(f"fra_class: must be an integer in 1..6, got {self.fra_class!r}")
        for name in ("wavelength_min_m", "wavelength_max_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (0.0 < v < math.inf):
                raise ConfigError(f"{name}: must be a positive finite number (m), got {v!r}")
        if not self.wavelength_min_m < self.wavelength_max_m:
            raise ConfigError(
                f"wavelength_min_m: must be < wavelength_max_m, got {self.wavelength_min_m!r}"
                f" >= {self.wavelength_max_m!r}"
            )
        check_nonnegative(self, "vertical_scale", "lateral_scale")
        lw = self.lateral_wavelength_max_m
        if lw is not None and (isinstance(lw, bool) or not isinstance(lw, int | float)
                               or not self.wavelength_min_m < lw < math.inf):
            raise ConfigError(
                f"lateral_wavelength_max_m: must be a finite number > wavelength_min_m "
                f"({self.wavelength_min_m!r}) or null, got {lw!r}"
            )
        if not isinstance(self.source, str):
            raise ConfigError(f"source: expected a string, got {self.source!r}")

    @property
    def omega_band(self) -> tuple[float, float]:
        """``(2 pi / wavelength_max_m, 2 pi / wavelength_min_m)`` in rad/m (vertical)."""
        return (2.0 * math.pi / self.wavelength_max_m, 2.0 * math.pi / self.wavelength_min_m)

    def longest_wavelength_m(self, direction: Direction) -> float:
        """Longest synthesised wavelength of ``direction`` (m)."""
        _check_direction(direction)
        if direction == "lateral" and self.lateral_wavelength_max_m is not None:
            return float(self.lateral_wavelength_max_m)
        return float(self.wavelength_max_m)

    def band(self, direction: Direction) -> tuple[float, float]:
        """Spatial-frequency band ``(2 pi / longest, 2 pi / wavelength_min_m)`` in rad/m."""
        return (2.0 * math.pi / self.longest_wavelength_m(direction),
                2.0 * math.pi / self.wavelength_min_m)

    def scale(self, direction: Direction) -> float:
        """Amplitude factor of ``direction`` (``vertical_scale`` or ``lateral_scale``)."""
        _check_direction(direction)
        return self.vertical_scale if direction == "vertical" else self.lateral_scale

    def is_zero(self, direction: Direction) -> bool:
        """True when ``direction`` has an identically zero profile."""
        return self.spectrum == "none" or self.scale(direction) == 0.0


def _check_direction(direction: str) -> None:
    if direction not in DIRECTIONS:
        raise ValueError(
            f"direction: {direction!r} is not allowed; allowed values: {_allowed(DIRECTIONS)}"
        )


# ---------------------------------------------------------------------------------------
# Presets
# ---------------------------------------------------------------------------------------

_DEFAULT_PRESET_NAMES: tuple[str, ...] = (
    "none",
    "fra1",
    "fra2",
    "fra3",
    "fra4",
    "fra5",
    "fra6",
    "german-low",
    "german-high",
    "paper",
)
#: the last presets file read, by the digest of its bytes (one entry)
_PRESET_CACHE: dict[bytes, dict[str, IrregularitySpec]] = {}


def _presets_path(path: str | os.PathLike[str] | None) -> Path:
    return Path(path) if path is not None else config_dir() / "irregularity.yaml"


def load_presets(path: str | os.PathLike[str] | None = None) -> dict[str, IrregularitySpec]:
    """Read the named irregularity presets.

    Parameters
    ----------
    path
        YAML file mapping preset names to :class:`IrregularitySpec` fields; defaults to
        ``config_dir() / "irregularity.yaml"``.

    Returns
    -------
    dict
        Preset name -> validated spec, in file order. The file is parsed again when its
        bytes change (the calibration script rewrites the ``paper`` entry).

    Raises
    ------
    ConfigError
        Missing or malformed file, or an invalid entry (message names file, preset, field).
    """
    p = _presets_path(path)
    try:
        key: bytes | None = content_digest(p.read_bytes())
    except OSError:
        key = None
    if key is not None and key in _PRESET_CACHE:
        return dict(_PRESET_CACHE[key])
    data = load_yaml(p)
    presets: dict[str, IrregularitySpec] = {}
    for name, entry in data.items():
        where = f"{p.name}:{name}"
        if not isinstance(entry, Mapping):
            raise ConfigError(f"{where}: expected a mapping of IrregularitySpec fields")
        presets[str(name)] = from_dict(IrregularitySpec, entry, where)
    if key is not None:
        _PRESET_CACHE.clear()
        _PRESET_CACHE[key] = presets
    return dict(presets)


def _preset_names() -> tuple[str, ...]:
    try:
        return tuple(load_presets())
    except ConfigError:  # config dir overridden without this file: load_presets will say so
        return _DEFAULT_PRESET_NAMES


PRESET_NAMES: tuple[str, ...] = _preset_names()


def _lookup_preset(name: str, where: str) -> IrregularitySpec:
    presets = load_presets()
    if name not in presets:
        raise ConfigError(f"{where}: {name!r} is not a preset; allowed: " + ", ".join(presets))
    return presets[name]


def resolve_irregularity(
    value: str | Mapping[str, Any] | IrregularitySpec | None,
    where: str = "irregularity",
) -> IrregularitySpec:
    """Turn a user-facing irregularity setting into a validated spec.

    Parameters
    ----------
    value
        * ``None``: the ``"none"`` preset (smooth guideway);
        * a preset name from ``configs/irregularity.yaml`` (``"fra6"``, ``"german-low"``...);
        * a mapping ``{"preset": name, **overrides}``: the preset with some fields replaced
          (the provenance ``source`` gets the overrides appended unless it is overridden);
        * a mapping of all :class:`IrregularitySpec` fields (``spectrum`` required);
        * an :class:`IrregularitySpec`, returned unchanged.
    where
        The argument's name in error messages (``irregularity[1]`` for a list entry).

    Raises
    ------
    ConfigError
        Unknown preset, unknown key, wrong type or out-of-range value; the message starts
        with ``irregularity`` and names the field.
    """
    if value is None:
        return _lookup_preset("none", where)
    if isinstance(value, IrregularitySpec):
        return value
    if isinstance(value, str):
        return _lookup_preset(value, where)
    if isinstance(value, Mapping):
        if "preset" not in value:
            return from_dict(IrregularitySpec, value, where)
        name = value["preset"]
        if not isinstance(name, str):
            raise ConfigError(f"{where}.preset: expected a preset name, got {name!r}")
        base = _lookup_preset(name, f"{where}.preset")
        overrides = {k: v for k, v in value.items() if k != "preset"}
        if not overrides:
            return base
        data = merge(to_dict(base), overrides)
        if "source" not in overrides:
            changed = ", ".join(f"{k}={v!r}" for k, v in overrides.items())
            data["source"] = f"{base.source} [preset {name} with {changed}]".strip()
        return from_dict(IrregularitySpec, data, where)
    raise ConfigError(
        f"{where}: expected a preset name, a mapping or an IrregularitySpec, got "
        f"{type(value).__name__}"
    )


# ---------------------------------------------------------------------------------------
# Spectra
# ---------------------------------------------------------------------------------------


def _coefficient(spec: IrregularitySpec, direction: Direction) -> float:
    """A (in SI: m^2 rad/m for FRA, m rad for German) times the amplitude scale squared."""
    idx = 0 if direction == "vertical" else 1
    scale2 = spec.scale(direction) ** 2
    if spec.spectrum == "fra":
        return FRA_A[spec.fra_class][idx] * FRA_A_CM2 * scale2
    if spec.spectrum == "german":
        return GERMAN_A[spec.german_level][idx] * scale2
    return 0.0


def psd(spec: IrregularitySpec, omega: npt.ArrayLike, direction: Direction) -> FloatArray:
    """One-sided PSD of the irregularity, m^2/(rad/m), including ``scale**2``.

    The formula is not band-limited: the wavelength band only applies to
    :func:`band_variance` and :func:`synthesize`.

    Parameters
    ----------
    spec
        Irregularity spec.
    omega
        Spatial angular frequencies, rad/m, finite and > 0.
    direction
        ``"vertical"`` (profile, A_v) or ``"lateral"`` (alignment, A_a).

    Returns
    -------
    numpy.ndarray
        S(omega), same shape as ``omega``, float64.
    """
    _check_direction(direction)
    om = np.asarray(omega, dtype=np.float64)
    if not np.all(np.isfinite(om)) or np.any(om <= 0.0):
        raise ValueError("omega: must be finite and > 0 rad/m")
    coef = _coefficient(spec, direction)
    if coef == 0.0:
        return np.zeros_like(om)
    om2 = om * om
    if spec.spectrum == "fra":
        # US FRA track spectrum: S = k A Oc^2 / (Omega^2 (Omega^2 + Oc^2))
        oc2 = FRA_OMEGA_C**2
        out = FRA_K * coef * oc2 / (om2 * (om2 + oc2))
    else:
        # German high-speed track spectrum:
        # S = A Oc^2 / ((Omega^2 + Or^2)(Omega^2 + Oc^2))
        oc2 = GERMAN_OMEGA_C**2
        or2 = GERMAN_OMEGA_R**2
        out = coef * oc2 / ((om2 + or2) * (om2 + oc2))
    return np.asarray(out, dtype=np.float64)


def band_variance(spec: IrregularitySpec, direction: Direction) -> float:
    """Variance (m^2) of the irregularity over the spec's wavelength band.

    ``integral of psd(Omega) dOmega`` over ``[2 pi / wavelength_max_m, 2 pi / wavelength_min_m]``
    by :func:`scipy.integrate.quad` in ``u = ln Omega`` (the PSDs fall as Omega^-2..-4, so
    the integrand ``S(e^u) e^u`` is smooth), split at the spectra's corner frequencies.
    """
    _check_direction(direction)
    if spec.is_zero(direction):
        return 0.0
    lo, hi = spec.band(direction)
    u_lo, u_hi = math.log(lo), math.log(hi)
    corners = [math.log(c) for c in (FRA_OMEGA_C, GERMAN_OMEGA_C, GERMAN_OMEGA_R)]
    points = sorted({c for c in corners if u_lo < c < u_hi})

    def integrand(u: float) -> float:
        om = math.exp(u)
        return float(psd(spec, np.array([om]), direction)[0]) * om

    val, _err = integrate.quad(
        integrand, u_lo, u_hi, points=points or None, epsabs=0.0, epsrel=1e-10, limit=200
    )
    return float(val)


def _interval_variance(
    spec: IrregularitySpec, direction: Direction, lo: FloatArray, hi: FloatArray
) -> FloatArray:
    """Exact integral of the PSD over ``[lo, hi]`` (elementwise, 0 < lo <= hi), m^2.

    Closed forms by partial fractions, written with differences (``1/a - 1/b = (b-a)/(ab)``,
    ``atan(a/c) - atan(b/c) = atan(c (a-b) / (c^2 + ab))``) to avoid cancellation on the
    narrow frequency bins of long records.
    """
    coef = _coefficient(spec, direction)
    if coef == 0.0:
        return np.zeros_like(lo)
    width = hi - lo
    prod = lo * hi
    if spec.spectrum == "fra":
        # US FRA track spectrum: Oc^2/(W^2 (W^2+Oc^2)) = 1/W^2 - 1/(W^2+Oc^2),
        # antiderivative -1/W - atan(W/Oc)/Oc.
        oc = FRA_OMEGA_C
        val = width / prod - np.arctan(oc * width / (oc * oc + prod)) / oc
        out = FRA_K * coef * val
    else:
        # German high-speed track spectrum: Oc^2/((W^2+Or^2)(W^2+Oc^2))
        # = Oc^2/(Oc^2-Or^2) (1/(W^2+Or^2) - 1/(W^2+Oc^2)),
        # antiderivative Oc^2/(Oc^2-Or^2) (atan(W/Or)/Or - atan(W/Oc)/Oc).
        oc, orr = GERMAN_OMEGA_C, GERMAN_OMEGA_R
        val = (
            np.arctan(orr * width / (orr * orr + prod)) / orr
            - np.arctan(oc * width / (oc * oc + prod)) / oc
        )
        out = coef * oc * oc / (oc * oc - orr * orr) * val
    return np.maximum(np.asarray(out, dtype=np.float64), 0.0)


# ---------------------------------------------------------------------------------------
# Sampled profile
# ---------------------------------------------------------------------------------------


def _as_samples(name: str, a: npt.ArrayLike) -> FloatArray:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: samples must be finite")
    if arr is a:
        arr = arr.copy()
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True, eq=False)
class Profile:
    """Irregularity sampled on the uniform grid ``x_j = x0_m + j dx_m``, with exact slopes.

    Attributes
    ----------
    x0_m
        Track position of sample 0 (m).
    dx_m
        Sample spacing (m).
    z, dz
        Vertical profile (m) and its exact derivative dz/dx (1) at the samples.
    y, dy
        Lateral alignment (m) and dy/dx (1).
    period_m
        The synthesised signal repeats with this period (>= the requested length;
        ``inf`` when unknown, e.g. for a hand-built profile).

    The arrays are float64, C-contiguous and read-only.
    """

    x0_m: float
    dx_m: float
    z: FloatArray
    dz: FloatArray
    y: FloatArray
    dy: FloatArray
    period_m: float = math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.x0_m)):
            raise ValueError(f"x0_m: must be finite, got {self.x0_m!r}")
        if not (0.0 < self.dx_m < math.inf):
            raise ValueError(f"dx_m: must be a positive finite number, got {self.dx_m!r}")
        n = None
        for name in ("z", "dz", "y", "dy"):
            arr = _as_samples(name, getattr(self, name))
            if n is None:
                n = arr.size
            elif arr.size != n:
                raise ValueError(f"{name}: has {arr.size} samples, z has {n}")
            object.__setattr__(self, name, arr)
        if n is None or n < 2:
            raise ValueError("z: a profile needs at least 2 samples")

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.z.size)

    @property
    def x_end_m(self) -> float:
        """Track position of the last sample (m)."""
        return self.x0_m + (self.n - 1) * self.dx_m

    @property
    def x(self) -> FloatArray:
        """Sample positions ``x0_m + j dx_m`` (m)."""
        return self.x0_m + np.arange(self.n, dtype=np.float64) * self.dx_m

    def as_array(self) -> FloatArray:
        """Samples as one ``(4, n)`` C-contiguous float64 array, rows ``z, dz, y, dy``.

        This is what the compiled core consumes (with ``x0_m`` and ``dx_m``).
        """
        return np.ascontiguousarray(np.stack((self.z, self.dz, self.y, self.dy)))

    def evaluate(self, x: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Cubic Hermite interpolation of values and slopes at track positions ``x``.

        On ``[x_j, x_j + dx]`` with ``s = (x - x_j) / dx``::

            p(s)  = h00 f_j + h10 dx f'_j + h01 f_{j+1} + h11 dx f'_{j+1}
            h00 = 2s^3 - 3s^2 + 1, h10 = s^3 - 2s^2 + s, h01 = -2s^3 + 3s^2, h11 = s^3 - s^2
            dp/dx = (h00' f_j + h10' dx f'_j + h01' f_{j+1} + h11' dx f'_{j+1}) / dx

        The interpolant is C1; at grid points (within 1e-9 dx) it returns the samples
        exactly. This is the reference for the compiled core's interpolation.

        Parameters
        ----------
        x
            Track positions (m), scalar or array, within ``[x0_m, x_end_m]``.

        Returns
        -------
        tuple
            ``(z, dz/dx, y, dy/dx)``, each with the shape of ``x`` (numpy scalars for a
            scalar ``x``).

        Raises
        ------
        ValueError
            If any position lies outside the sampled range.
        """
        xa = np.asarray(x, dtype=np.float64)
        t = (xa - self.x0_m) / self.dx_m
        tr = np.rint(t)
        t = np.where(np.abs(t - tr) <= _SNAP, tr, t)
        last = self.n - 1
        if xa.size and (not np.all(np.isfinite(t)) or t.min() < 0.0 or t.max() > last):
            raise ValueError(f"x: outside the sampled range [{self.x0_m!r}, {self.x_end_m!r}] m")
        j = np.minimum(np.floor(t).astype(np.intp), last - 1)
        s = t - j
        s2 = s * s
        s3 = s2 * s
        h00 = 2.0 * s3 - 3.0 * s2 + 1.0
        h10 = s3 - 2.0 * s2 + s
        h01 = -2.0 * s3 + 3.0 * s2
        h11 = s3 - s2
        d00 = 6.0 * s2 - 6.0 * s
        d10 = 3.0 * s2 - 4.0 * s + 1.0
        d11 = 3.0 * s2 - 2.0 * s
        h = self.dx_m
        out: list[FloatArray] = []
        for f, df in ((self.z, self.dz), (self.y, self.dy)):
            f0, f1 = f[j], f[j + 1]
            g0, g1 = df[j], df[j + 1]
            val = h00 * f0 + h10 * (h * g0) + h01 * f1 + h11 * (h * g1)
            # h01' = -h00'; the slopes enter unscaled so grid points return them exactly
            der = d00 * ((f0 - f1) / h) + d10 * g0 + d11 * g1
            out.append(val[()])
            out.append(der[()])
        return out[0], out[1], out[2], out[3]


def _grid_sizes(spec: IrregularitySpec, length_m: float, dx_m: float) -> tuple[int, int]:
    """(samples kept, FFT size): ``ceil(length/dx) + 4`` and a fast size covering both it
    and ``MIN_RECORD_WAVELENGTHS * wavelength_max_m``."""
    n_keep = math.ceil(length_m / dx_m - 1e-9) + TAIL_SAMPLES
    longest = max(spec.longest_wavelength_m(d) for d in ("vertical", "lateral"))
    n_min = max(n_keep, math.ceil(MIN_RECORD_WAVELENGTHS * longest / dx_m))
    return n_keep, int(sp_fft.next_fast_len(n_min, real=True))


def synthesize(
    spec: IrregularitySpec,
    x0_m: float,
    length_m: float,
    dx_m: float,
    rng: np.random.Generator,
) -> Profile:
    """Draw a random vertical profile and lateral alignment from ``spec``.

    Spectral representation (Shinozuka and Deodatis' method, as an inverse real FFT)::

        z(x_n) = sum_k a_k cos(Omega_k (x_n - x0) + phi_k),   Omega_k = 2 pi k / L

    on the uniform frequency grid of a record of ``N`` samples, ``L = N dx >= length_m``
    (``N`` is a fast FFT size, and ``L >= 8 wavelength_max_m``), so the profile does not
    repeat within the requested length. Bin ``k`` stands for
    ``[(k - 1/2) dOmega, (k + 1/2) dOmega]`` clipped to the wavelength band, and
    ``a_k = sqrt(2 sigma_k^2)`` with ``sigma_k^2`` the exact integral of the PSD over that
    interval (for interior bins this is ``2 S(Omega_k) dOmega`` to O(dOmega^3)); hence the
    record's mean square equals :func:`band_variance` for every seed. Phases ``phi_k`` are
    uniform on ``[0, 2 pi)``. The sum is evaluated by ``numpy.fft.irfft`` of
    ``X_k = (N/2) a_k exp(i phi_k)``, and the slope by the irfft of ``i Omega_k X_k``
    (the exact derivative of the trigonometric sum at the grid points).

    Parameters
    ----------
    spec
        Irregularity spec.
    x0_m
        Track position of the first sample (m).
    length_m
        Track length to cover (m, > 0); ``ceil(length_m / dx_m) + 4`` samples are kept.
    dx_m
        Sample spacing (m); must resolve the band: ``dx_m <= wavelength_min_m / 2``
        (not checked for a zero profile).
    rng
        Random generator. Exactly ``2 (N // 2 + 1)`` uniforms are drawn, vertical phases
        first, then lateral, whether or not a direction is zero, so a seed gives the
        same profile in one direction whatever the other's scale or spectrum.

    Returns
    -------
    Profile
        Values and slopes on the grid.
    """
    for name, v in (("x0_m", x0_m), ("length_m", length_m), ("dx_m", dx_m)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{name}: must be a finite number, got {v!r}")
    if length_m <= 0.0:
        raise ValueError(f"length_m: must be > 0, got {length_m!r}")
    if dx_m <= 0.0:
        raise ValueError(f"dx_m: must be > 0, got {dx_m!r}")
    zero = spec.is_zero("vertical") and spec.is_zero("lateral")
    if not zero and dx_m > spec.wavelength_min_m / 2.0:
        raise ValueError(
            f"dx_m: {dx_m!r} m does not resolve the band; must be <= wavelength_min_m / 2 = "
            f"{spec.wavelength_min_m / 2.0!r} m"
        )
    n_keep, n_fft = _grid_sizes(spec, float(length_m), float(dx_m))
    n_bins = n_fft // 2 + 1
    period = n_fft * dx_m
    d_omega = 2.0 * math.pi / period
    # Fixed draw order: vertical phases, then lateral phases, always.
    phases = {d: rng.random(n_bins) * (2.0 * math.pi) for d in DIRECTIONS}

    # Bin k covers [(k - 1/2) dOmega, (k + 1/2) dOmega]; only the bins overlapping the band
    # get an amplitude. DC (k = 0) never does (L >= 8 wavelength_max_m), nor does the
    # Nyquist bin of an even N (its coefficient is real-only and cannot carry a phase).
    k_top = n_bins - 2 if n_fft % 2 == 0 else n_bins - 1

    rows: dict[str, tuple[FloatArray, FloatArray]] = {}
    directions: tuple[Direction, ...] = ("vertical", "lateral")
    for d in directions:
        band_lo, band_hi = spec.band(d)
        k_a = max(1, math.floor(band_lo / d_omega - 0.5))
        k_b = min(k_top, math.ceil(band_hi / d_omega + 0.5))
        omega = np.arange(k_a, k_b + 1, dtype=np.float64) * d_omega
        lo = np.clip(omega - 0.5 * d_omega, band_lo, band_hi)
        hi = np.clip(omega + 0.5 * d_omega, band_lo, band_hi)
        if spec.is_zero(d) or k_b < k_a:
            zeros = np.zeros(n_keep)
            rows[d] = (zeros, zeros)
            continue
        var = np.zeros(omega.size)
        inside = hi > lo
        var[inside] = _interval_variance(spec, d, lo[inside], hi[inside])
        amp = np.sqrt(2.0 * var)
        # irfft: x_n = (1/N) [X_0 + 2 Re sum_{0<k<N/2} X_k e^{2 pi i k n / N} (+ Nyquist)],
        # so X_k = (N/2) a_k e^{i phi_k} gives sum_k a_k cos(Omega_k (x_n - x0) + phi_k),
        # and i Omega_k X_k gives its exact x-derivative at the grid points.
        coeff = np.zeros(n_bins, dtype=np.complex128)
        coeff[k_a : k_b + 1] = (0.5 * n_fft) * amp * np.exp(1j * phases[d][k_a : k_b + 1])
        val = np.fft.irfft(coeff, n=n_fft)[:n_keep]
        coeff[k_a : k_b + 1] *= 1j * omega
        der = np.fft.irfft(coeff, n=n_fft)[:n_keep]
        rows[d] = (val, der)

    return Profile(
        x0_m=float(x0_m),
        dx_m=float(dx_m),
        z=rows["vertical"][0],
        dz=rows["vertical"][1],
        y=rows["lateral"][0],
        dy=rows["lateral"][1],
        period_m=float(period),
    )


__all__ = [
    "DIRECTIONS",
    "PRESET_NAMES",
    "IrregularitySpec",
    "Profile",
    "band_variance",
    "load_presets",
    "psd",
    "resolve_irregularity",
    "synthesize",
]
