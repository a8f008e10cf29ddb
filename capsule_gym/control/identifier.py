"""The vehicle identifier of the adaptive LQG (:mod:`.adaptive`): what it reads off a
window of the sensors (:class:`FeatureMap`), the learned map to the vehicle's parameters
(:class:`Identifier`), its fit (:func:`fit_identifier`) and its file format.

The identifier regresses the parameters the known-vehicle LQG is designed on
(:data:`PARAMETERS`) from the second moments of a window of the sensors, trained with the
privileged draws as labels (RMA's adaptation module, Kumar et al., RSS 2021). It is stored
as JSON and safetensors (``<stem>.json``, ``<stem>.safetensors``, :data:`IDENTIFIER_STEMS`):
reading one runs no code, and a file whose weights do not match its recorded SHA-256, whose
layers are not this version's or whose tensors have the wrong shape is refused in one line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..envs.settings import EnvSettings
from ..envs.variation import VehicleDraw
from .policy_format import read_json

#: the vehicle parameters the identifier estimates (a VehicleDraw field, and for a
#: per-bogie pair the bogie: 0 front, 1 rear): what the known-vehicle LQG is designed on
PARAMETERS: tuple[tuple[str, int | None], ...] = (
    ("carbody_mass_kg", None),
    ("secondary_vertical_stiffness_N_m", 0), ("secondary_vertical_stiffness_N_m", 1),
    ("secondary_lateral_stiffness_N_m", 0), ("secondary_lateral_stiffness_N_m", 1),
    ("secondary_vertical_damping_N_s_m", 0), ("secondary_vertical_damping_N_s_m", 1),
    ("secondary_lateral_damping_N_s_m", 0), ("secondary_lateral_damping_N_s_m", 1),
    ("primary_damping_ratio_vertical", None), ("primary_damping_ratio_lateral", None),
    ("actuator_bandwidth_hz", None),
)
#: the identifiers a folder may hold, by the loop whose windows they read: the robust
#: LQG's (the first window) and the adapted LQG's (every later window)
IDENTIFIER_STEMS: tuple[str, ...] = ("identifier", "identifier_adapted")
IDENTIFIER_FILE = "identifier.json"
IDENTIFIER_WEIGHTS = "identifier.safetensors"
IDENTIFIER_FORMAT = "capsule-gym-identifier"
IDENTIFIER_FORMAT_VERSION = 1
#: the largest identifier weights file read (1.2 MB for the (256, 256) network)
IDENTIFIER_MAX_BYTES = 64 * 2 ** 20


def parameter_names() -> list[str]:
    """One name per entry of :data:`PARAMETERS` (``secondary_vertical_stiffness_N_m_front``,
    ...)."""
    return [f if b is None else f"{f}_{('front', 'rear')[b]}" for f, b in PARAMETERS]


def draw_vector(draw: VehicleDraw) -> np.ndarray:
    """The :data:`PARAMETERS` of ``draw``, SI (shape (12,))."""
    out = []
    for field, bogie in PARAMETERS:
        v = getattr(draw, field)
        out.append(float(v if bogie is None else v[bogie]))
    return np.array(out)


def with_parameters(draw: VehicleDraw, theta: np.ndarray) -> VehicleDraw:
    """``draw`` with the :data:`PARAMETERS` ``theta`` (SI); the carbody inertias scale with
    its mass, as the variation's payload scales them (``configs/variation.yaml``)."""
    values: dict[str, Any] = {}
    for (field, bogie), x in zip(PARAMETERS, np.asarray(theta, dtype=float), strict=True):
        if bogie is None:
            values[field] = float(x)
        else:
            pair = list(values.get(field, getattr(draw, field)))
            pair[bogie] = float(x)
            values[field] = tuple(pair)
    r = values["carbody_mass_kg"] / draw.carbody_mass_kg
    for name in ("carbody_roll_inertia_kg_m2", "carbody_pitch_inertia_kg_m2",
                 "carbody_yaw_inertia_kg_m2"):
        values[name] = getattr(draw, name) * r
    return dataclasses.replace(draw, **values)


#: the identifier's channels in their order (name, count), as :meth:`FeatureMap.channels`
#: forms them
CHANNELS: tuple[tuple[str, int], ...] = (
    ("accelerometer", 6), ("stroke", 6), ("stroke_rate", 6), ("actuator_force", 6),
    ("command", 6), ("gap", 6), ("gap_rate", 6))


def _columns(channels: Sequence[tuple[str, int]]) -> dict[str, slice]:
    out, start = {}, 0
    for name, count in channels:
        out[name] = slice(start, start + count)
        start += count
    return out


#: each channel's columns in :meth:`FeatureMap.channels`
COLUMNS: dict[str, slice] = _columns(CHANNELS)


class FeatureMap:
    """What the identifier reads from a window of ``T`` control steps: for the channels
    accelerometers (6), strokes (6) and their rates (6), applied actuator forces (6),
    commanded actions (6), the mean vertical gap of each bogie side (4) and lateral gap of
    each bogie (2) and their rates (6): the log standard deviation of each channel over the
    window, the correlation of each pair, and the correlation of each command with its
    applied force one and three steps later (the actuator's lag). Rates: differences over
    four steps (the window loses two steps at each end); the actuators' lag fitted by least
    squares (:meth:`lag_fit`); and the speed (km/h / 1000, its mean over the window).
    Scale-free: the guideway's level changes the log-deviations, not the correlations."""

    #: channels (above)
    n_channels = sum(c for _, c in CHANNELS)
    #: length of a feature vector: log deviations, pair correlations, lag correlations
    #: (6 + 6), the lag fit (3), speed
    size = n_channels + n_channels * (n_channels - 1) // 2 + 16

    def __init__(self, settings: EnvSettings) -> None:
        f = settings.sensors.fields
        for name in ("accelerometer", "stroke", "actuator_force", "gap_vertical",
                     "gap_lateral"):
            if name not in f:
                raise ConfigError(f"observation {settings.sensors.mode!r}: the adaptive LQG "
                                  f"reads field {name!r}; allowed: sensors, sensors_preview")
        self.fields = f
        self.speed_scale = settings.sensors.speed_scale
        self.dt = 1.0 / settings.control_hz

    def lag_fit(self, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
        """The actuators' lag (n, 3) of windows: observations (n, T, d), actions (n, T, 6).

        The applied force f of a first-order lag of time constant tau behind a command u
        held over each step and delayed by d <= one step obeys, exactly,
        f[k+1] = alpha f[k] + b0 u[k] + b1 u[k-1], alpha = exp(-dt / tau) (the zero-order
        hold of the lag; d splits 1 - alpha between b0 and b1). Fitted by least squares
        over the window, the six actuators pooled (they share the bandwidth and delay):
        the bandwidth ``1 / (2 pi tau)`` (Hz, from alpha clipped to [1e-3, 0.999]), its
        log, and the delayed share ``b1 / (b0 + b1)``. The applied force is measured
        without noise, so the fit is the lag's own, not the learned map's guess."""
        f = np.asarray(obs, np.float64)[..., self.fields["actuator_force"]]
        u = np.asarray(act, np.float64)
        x = np.stack([f[:, 1:-1], u[:, 1:-1], u[:, :-2]], axis=-1)  # (n, T-2, 6, 3)
        y = f[:, 2:]
        g = np.einsum("ntci,ntcj->nij", x, x)
        h = np.einsum("ntci,ntc->ni", x, y)
        g += 1e-9 * (np.trace(g, axis1=1, axis2=2)[:, None, None] + 1e-12) * np.eye(3)
        coef = np.linalg.solve(g, h[..., None])[..., 0]
        alpha = np.clip(coef[:, 0], 1e-3, 0.999)
        bw = -np.log(alpha) / (2.0 * np.pi * self.dt)
        b0, b1 = coef[:, 1], coef[:, 2]
        share = np.clip(b1 / np.where(np.abs(b0 + b1) > 1e-9, b0 + b1, 1e-9), -1.0, 2.0)
        return np.stack([bw, np.log(bw), share], axis=1)

    def channels(self, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
        """The channels (n, T - 4, 42) of observations (n, T, d) and actions (n, T, 6), in
        the order of :data:`CHANNELS`."""
        f = self.fields
        n, t = obs.shape[:2]
        acc, st, force = obs[..., f["accelerometer"]], obs[..., f["stroke"]], \
            obs[..., f["actuator_force"]]
        gv = obs[..., f["gap_vertical"]].reshape(n, t, 4, 4).mean(-1)
        gl = obs[..., f["gap_lateral"]].reshape(n, t, 2, 4).mean(-1)
        gap = np.concatenate([gv, gl], axis=-1)

        def rate(x: np.ndarray) -> np.ndarray:
            return (x[:, 4:] - x[:, :-4]) / 4.0

        mid = slice(2, t - 2)
        return np.concatenate([acc[:, mid], st[:, mid], rate(st), force[:, mid], act[:, mid],
                               gap[:, mid], rate(gap)], axis=-1)

    def __call__(self, obs: np.ndarray, act: np.ndarray) -> np.ndarray:
        """Feature vectors (n, :attr:`size`) of windows: observations (n, T, d), the
        actions (n, T, 6) taken on them; T >= 8."""
        x = self.channels(np.asarray(obs, np.float64), np.asarray(act, np.float64))
        x = x - x.mean(axis=1, keepdims=True)
        sd = x.std(axis=1) + 1e-9
        z = x / sd[:, None, :]
        t = z.shape[1]
        corr = np.einsum("ntc,ntd->ncd", z, z) / t
        iu = np.triu_indices(self.n_channels, 1)
        cmd, force = z[..., COLUMNS["command"]], z[..., COLUMNS["actuator_force"]]
        lag1 = np.einsum("ntc,ntc->nc", cmd[:, :-1], force[:, 1:]) / (t - 1)
        lag3 = np.einsum("ntc,ntc->nc", cmd[:, :-3], force[:, 3:]) / (t - 3)
        speed = np.asarray(obs, np.float64)[..., self.fields["speed"]].mean(axis=(1, 2))
        return np.concatenate([np.log(sd), corr[:, iu[0], iu[1]], lag1, lag3,
                               self.lag_fit(obs, act),
                               (speed * self.speed_scale / 1000.0)[:, None]], axis=1)


def _elu(x: np.ndarray) -> np.ndarray:
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0.0)))


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


#: the activations an identifier may use (torch.nn class names)
_ACTS: dict[str, Callable[[np.ndarray], np.ndarray]] = {"ELU": _elu, "ReLU": _relu,
                                                         "Tanh": np.tanh}


class Identifier:
    """The learned map from a window's features to the vehicle's :data:`PARAMETERS`.

    ``predict(features)`` = ``nominal * (1 + clip(y_mean + y_scale * net(z), lo, hi))``,
    ``z = (features - x_mean) / x_scale``; ``net`` alternates ``linear`` layers (weight,
    bias) and activations (``ELU``, ``ReLU``, ``Tanh``); ``lo``, ``hi``: the relative
    deviations of the training draws, which it never leaves.
    """

    def __init__(self, tensors: Mapping[str, np.ndarray], layers: Sequence[str],
                 nominal: np.ndarray, window_steps: int) -> None:
        self.t = {k: np.asarray(v, dtype=np.float64) for k, v in tensors.items()}
        self.layers = list(layers)
        self.nominal = np.asarray(nominal, dtype=np.float64)
        self.window_steps = int(window_steps)

    def relative(self, features: np.ndarray) -> np.ndarray:
        """Relative deviations (n, 12) from the nominal vehicle."""
        t = self.t
        h = (np.asarray(features, np.float64) - t["x_mean"]) / t["x_scale"]
        k = 0
        for layer in self.layers:
            if layer == "linear":
                h = h @ t[f"w{k}"].T + t[f"b{k}"]
                k += 1
            else:
                h = _ACTS[layer](h)
        return np.clip(t["y_mean"] + t["y_scale"] * h, t["lo"], t["hi"])

    def predict(self, features: np.ndarray) -> np.ndarray:
        """The vehicle's :data:`PARAMETERS` (n, 12), SI."""
        return self.nominal * (1.0 + self.relative(features))

    def save(self, folder: str | Path, meta: Mapping[str, Any], stem: str = "identifier"
             ) -> None:
        """Write ``<stem>.json`` and ``<stem>.safetensors`` to ``folder`` (atomically);
        ``stem`` one of :data:`IDENTIFIER_STEMS`."""
        from safetensors.numpy import save

        from ..io import write_atomic, write_bytes
        folder = Path(folder)
        blob = save({k: np.ascontiguousarray(v, dtype=np.float32) for k, v in self.t.items()})
        write_bytes(folder / f"{stem}.safetensors", blob)
        spec = {"format": IDENTIFIER_FORMAT, "version": IDENTIFIER_FORMAT_VERSION,
                "layers": self.layers, "parameters": parameter_names(),
                "nominal": [float(x) for x in self.nominal],
                "window_steps": self.window_steps, "features": FeatureMap.size,
                "weights_sha256": hashlib.sha256(blob).hexdigest(), **dict(meta)}
        write_atomic(folder / f"{stem}.json", json.dumps(spec, indent=1) + "\n")

    @classmethod
    def load(cls, folder: str | Path, stem: str = "identifier"
             ) -> tuple[Identifier, dict[str, Any]]:
        """Read an identifier (and its JSON record) ``<stem>.json`` / ``.safetensors`` from
        ``folder``; a stem not in :data:`IDENTIFIER_STEMS`, a file of another format, a
        tampered weight file or a tensor of the wrong shape is refused in one line."""
        if stem not in IDENTIFIER_STEMS:
            raise ConfigError(f"policy {folder}: identifier {stem!r} is not known; allowed: "
                              + ", ".join(IDENTIFIER_STEMS))
        spec_name, w_name = f"{stem}.json", f"{stem}.safetensors"
        from safetensors import SafetensorError
        from safetensors.numpy import load

        folder = Path(folder)
        spec_path, w_path = folder / spec_name, folder / w_name
        for p in (spec_path, w_path):
            if not p.is_file():
                raise ConfigError(f"policy {folder}: {p.name} is missing (an adaptive_lqg "
                                  "policy folder holds identifier.json, identifier."
                                  "safetensors, meta.json)")
        if w_path.stat().st_size > IDENTIFIER_MAX_BYTES:
            raise ConfigError(f"policy {folder}: {w_name} is larger than "
                              f"{IDENTIFIER_MAX_BYTES} bytes; not an identifier")
        spec = read_json(spec_path)  # size-capped, one-line errors (the policy files' reader)
        if spec.get("format") != IDENTIFIER_FORMAT \
                or spec.get("version") != IDENTIFIER_FORMAT_VERSION:
            raise ConfigError(f"policy {folder}: {spec_name} is not a "
                              f"{IDENTIFIER_FORMAT} file of version {IDENTIFIER_FORMAT_VERSION}")
        if spec.get("features") != FeatureMap.size:
            raise ConfigError(f"policy {folder}: {spec_name}: written for {spec.get('features')!r} "
                              f"features; this version's FeatureMap has {FeatureMap.size} "
                              "(retrain it: tools/regenerate/train_adaptive.py)")
        blob = w_path.read_bytes()
        if hashlib.sha256(blob).hexdigest() != spec.get("weights_sha256"):
            raise ConfigError(f"policy {folder}: {w_name} does not match the "
                              f"SHA-256 that {spec_name} records (changed or corrupt)")
        try:
            tensors = load(blob)
        except SafetensorError as e:
            raise ConfigError(f"policy {folder}: {w_name} is not a safetensors "
                              f"file ({e})") from None
        layers = spec.get("layers")
        if spec.get("parameters") != parameter_names() or not isinstance(layers, list) \
                or any(x not in ("linear", *_ACTS) for x in layers):
            raise ConfigError(f"policy {folder}: {spec_name}: parameters or layers "
                              f"are not this version's (layers: linear, {', '.join(_ACTS)})")
        n_lin = layers.count("linear")
        need = ["x_mean", "x_scale", "y_mean", "y_scale", "lo", "hi",
                *(f"{p}{k}" for k in range(n_lin) for p in ("w", "b"))]
        missing = [k for k in need if k not in tensors]
        if missing:
            raise ConfigError(f"policy {folder}: {w_name} lacks tensor "
                              f"{missing[0]!r}")
        width = FeatureMap.size
        for k in range(n_lin):
            w = tensors[f"w{k}"]
            if w.ndim != 2 or w.shape[1] != width or tensors[f"b{k}"].shape != (w.shape[0],):
                raise ConfigError(f"policy {folder}: {w_name}: layer {k} has "
                                  f"shape {w.shape}; expected (units, {width})")
            width = w.shape[0]
        if width != len(PARAMETERS) or not all(np.isfinite(v).all() for v in tensors.values()):
            raise ConfigError(f"policy {folder}: {w_name}: the last layer must "
                              f"give {len(PARAMETERS)} values and every weight be finite")
        window = spec.get("window_steps")
        if not isinstance(window, int) or not 8 <= window <= 100_000:
            raise ConfigError(f"policy {folder}: {spec_name}: window_steps must be an "
                              f"integer in [8, 100000], got {window!r}")
        return cls(tensors, layers, np.asarray(spec["nominal"], float), window), spec


def fit_identifier(features: np.ndarray, theta: np.ndarray, nominal: np.ndarray,
                   window_steps: int, hidden: Sequence[int] = (), seed: int = 0,
                   ridge: float = 1.0, epochs: int = 60) -> Identifier:
    """Fit an :class:`Identifier` to windows' ``features`` (m, F) and their vehicles'
    ``theta`` (m, 12, SI): ridge regression (``hidden`` empty, penalty ``ridge`` on the
    standardised problem) or an ELU network of widths ``hidden`` (AdamW, ``epochs``
    passes, batches of 256, torch seeded by ``seed``), on standardised features and
    relative deviations."""
    x = np.asarray(features, np.float64)
    y = np.asarray(theta, np.float64) / nominal - 1.0
    x_mean, x_scale = x.mean(0), x.std(0) + 1e-9
    y_mean, y_scale = y.mean(0), y.std(0) + 1e-12
    z, yz = (x - x_mean) / x_scale, (y - y_mean) / y_scale
    t: dict[str, np.ndarray] = {"x_mean": x_mean, "x_scale": x_scale, "y_mean": y_mean,
                                "y_scale": y_scale, "lo": y.min(0), "hi": y.max(0)}
    if not hidden:
        a = z.T @ z + ridge * np.eye(z.shape[1])
        t["w0"] = np.linalg.solve(a, z.T @ yz).T
        t["b0"] = np.zeros(y.shape[1])
        return Identifier(t, ["linear"], nominal, window_steps)
    import torch

    torch.manual_seed(seed)
    widths = [z.shape[1], *hidden, y.shape[1]]
    mods: list[torch.nn.Module] = []
    for i in range(len(widths) - 1):
        mods.append(torch.nn.Linear(widths[i], widths[i + 1]))
        if i < len(widths) - 2:
            mods.append(torch.nn.ELU())
    net = torch.nn.Sequential(*mods)
    opt = torch.optim.AdamW(net.parameters(), 1e-3, weight_decay=1e-3)
    xt = torch.tensor(z, dtype=torch.float32)
    yt = torch.tensor(yz, dtype=torch.float32)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        perm = torch.randperm(len(xt), generator=gen)
        for i in range(0, len(xt), 256):
            b = perm[i:i + 256]
            loss = ((net(xt[b]) - yt[b]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    layers: list[str] = []
    k = 0
    for m in net:
        if isinstance(m, torch.nn.Linear):
            t[f"w{k}"] = m.weight.detach().double().numpy()
            t[f"b{k}"] = m.bias.detach().double().numpy()
            layers.append("linear")
            k += 1
        else:
            layers.append("ELU")
    return Identifier(t, layers, nominal, window_steps)
