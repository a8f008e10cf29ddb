"""The adaptive LQGs' training recipe (``capsule-gym train --algo adaptive_lqg`` and
``adaptive_preview_lqg``): the identifier of :mod:`.adaptive`, fitted from the training
draws into a policy folder, in stages that an interrupted run resumes from.

The recipe's settings (:class:`AdaptiveRecipe`) come from an rl_zoo3-format file,
``configs/agents/<algo>.yml`` (top-level key the env id), read with the safe loader of
:mod:`.hyperparams` and checked key by key before any work (:func:`load_recipe`). The
procedure (:func:`train_adaptive`), for one design and training seed k:

* **data** (stage ``windows``): the identification-phase controller (the design family on
  the nominal vehicle, or the robust LQG) drives ``episodes`` episodes of the training role
  (``configs/seeds.yaml`` ``train``: its ``episodes``, then its ``eval`` seeds) of the
  ``realistic`` variation, ``phase_duration_s`` long, in batches of ``batch_episodes`` on
  the ``guideways`` in turn; the first half at ``speed_kmh``, the rest over
  ``speed_range_kmh``; every window of ``window_steps`` control steps gives one feature
  vector (:class:`~.identifier.FeatureMap`) and its label, the episode's drawn vehicle
  (privileged, training only);
* **fit** (stages ``ridge``, ``mlp_...``): the windows of a random two-thirds of the
  episodes (``numpy`` generator seeded by k), two candidates, ridge regression and an ELU
  network (``mlp_hidden``; torch seeded by k), each validated with one design, after the
  first window;
* **DAgger round** (``refine_episodes`` > 0; Ross et al. 2011; stages ``dagger_windows``,
  ``adapted``): the better candidate drives that many of the seed's episodes,
  ``duration_s`` long, designing once; the windows after its design, labelled with the
  vehicle, train a second identifier (ridge); the refined controller designs again after
  ``refined_windows`` windows on the mean estimate;
* **selection** on the validation draws (``validate.vehicles``, 600 km/h, `paper`, as the
  benchmark's `robust` scenario runs them): the candidate that ends no draw with the lower
  vertical + lateral mean RMS; never the sealed test draws. The chosen one is written as a
  policy folder (``identifier[_adapted].json`` / ``.safetensors``, ``meta.json`` with the
  settings, the command, every candidate's validation and the chosen one's on `rough`).

Stages are written atomically (:mod:`capsule_gym.io`) under ``<run>/stages/`` as they
complete (identifiers in float64, so a resumed run continues bit for bit); a rerun of the
same command resumes from them, a finished run is not redone, a folder trained with other
settings is refused (``restart`` starts over). SIGINT and SIGTERM stop the run at once: the
stage in progress is lost, the completed ones are kept (a stage is seconds to a minute;
waiting for it would save nothing that a rerun cannot redo). The run holds numpy's and
scipy's OpenBLAS to one thread (:func:`one_blas_thread`) and torch to one: the same seed
and settings give the same identifier, bit for bit, whatever the machine's cores.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from .. import ENV_ID
from ..config import ConfigError, show
from ..io import LOCK_NAME as LOCK_FILE
from .algorithms import RECIPES

#: per recipe: its kind, the robust LQG (``identify: robust``), the design family; its
#: observation and shipped folder are its row's in the registry (:func:`shipped_folder`)
KINDS: dict[str, dict[str, Any]] = {
    "adaptive_lqg": {"kind": "sensors", "identify": "robust_lqg", "design": "lqg",
                     "preview": False},
    "adaptive_preview_lqg": {"kind": "preview", "identify": "robust_preview_lqg",
                             "design": "preview_lqg", "preview": True},
}
#: the tool's kind names (tools/regenerate/train_adaptive.py --kinds) -> recipe
RECIPE_OF_KIND: dict[str, str] = {v["kind"]: k for k, v in KINDS.items()}
#: the name of a refined candidate: the first identifier, then the DAgger round's
ADAPTED = "+adapted_ridge"


@dataclass(frozen=True)
class AdaptiveRecipe:
    """The settings of the adaptive LQGs' training recipe (``configs/agents/<algo>.yml``;
    their reasons and sources are that file's comments). Durations in s, speeds in km/h."""

    episodes: int = 4000
    phase_duration_s: float = 6.0
    window_steps: int = 200
    refine_episodes: int = 600
    duration_s: float = 15.0
    identify: str = "nominal"
    guideways: tuple[str, ...] = ("paper", "german-low")
    force_weight: float = 0.03
    stroke_weight: float = 1.0
    speed_kmh: float = 600.0
    speed_range_kmh: tuple[float, float] = (300.0, 900.0)
    batch_episodes: int = 50
    mlp_hidden: tuple[int, ...] = (256, 256)
    epochs: int = 60
    refined_windows: tuple[int, ...] = (1, 2, 4, 8)
    validation_draws: int = 20
    validation_duration_s: float = 30.0
    rough_guideway: str = "german-low"

    def record(self) -> dict[str, Any]:
        """The settings as plain JSON / YAML values (lists for tuples)."""
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}


# ------------------------------------------------------------------ the recipe file

def train_role() -> list[int]:
    """The training episodes' seeds, in order: the ``train`` role's ``episodes``, then its
    ``eval`` seeds (``configs/seeds.yaml``)."""
    from ..config import seed_role

    return list(seed_role("train", "episodes")) + list(seed_role("train", "eval"))


def _int(lo: int, hi: int) -> Callable[[Any], Any]:
    def check(v: Any) -> Any:
        if isinstance(v, float) and math.isfinite(v) and v.is_integer():
            v = int(v)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise ValueError(f"an integer from {lo} to {hi:,}")
        return v
    return check


def _num(lo: float, hi: float = math.inf, lo_open: bool = True) -> Callable[[Any], Any]:
    def check(v: Any) -> Any:
        ok = (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
              and (lo < v if lo_open else lo <= v) and v <= hi)
        if not ok:
            raise ValueError(f"a finite number {'>' if lo_open else '>='} {lo:g}"
                             + (f" and <= {hi:g}" if math.isfinite(hi) else ""))
        return float(v)
    return check


def _choice(*allowed: str) -> Callable[[Any], Any]:
    def check(v: Any) -> Any:
        if v not in allowed:
            raise ValueError("one of " + ", ".join(allowed))
        return v
    return check


def _guideway(v: Any) -> str:
    from ..physics.guideway import resolve_irregularity

    if not isinstance(v, str):
        raise ValueError("an irregularity preset name of configs/irregularity.yaml")
    try:
        resolve_irregularity(v)
    except ConfigError as exc:
        raise ValueError(f"an irregularity preset of configs/irregularity.yaml ({exc})"
                         ) from None
    return v


def _list(item: Callable[[Any], Any], what: str, lo: int = 1, hi: int = 16
          ) -> Callable[[Any], Any]:
    def check(v: Any) -> Any:
        if not isinstance(v, list | tuple) or not lo <= len(v) <= hi:
            raise ValueError(f"a list of {lo} to {hi} {what}")
        try:
            return tuple(item(x) for x in v)
        except ValueError as exc:
            raise ValueError(f"a list of {lo} to {hi} {what} ({exc})") from None
    return check


def _speed_range(v: Any) -> Any:
    r = _list(_num(0.0, 1500.0), "speeds, km/h", 2, 2)(v)
    if not r[0] < r[1]:
        raise ValueError("[low, high] with low < high, km/h, each > 0 and <= 1500")
    return r


def _refined(v: Any) -> Any:
    r = _list(_int(1, 1000), "window counts", 1, 16)(v)
    if r[0] != 1 or any(b <= a for a, b in zip(r, r[1:], strict=False)):
        raise ValueError("increasing window counts starting at 1, such as [1, 2, 4, 8]")
    return r


#: each key of a recipe file -> its check (the value to use, or ValueError naming what is
#: allowed)
_CHECKS: dict[str, Callable[[Any], Any]] = {
    "episodes": _int(1, 10 ** 9),  # bounded by the train role below
    "phase_duration_s": _num(0.0, 3600.0),
    "window_steps": _int(8, 100_000),  # the identifier format's range (identifier.py)
    "refine_episodes": _int(0, 10 ** 9),  # bounded by the fitted episodes below
    "duration_s": _num(0.0, 3600.0),
    "identify": _choice("nominal", "robust"),
    "guideways": _list(_guideway, "irregularity preset names"),
    "force_weight": _num(0.0, 1e6),
    "stroke_weight": _num(0.0, 1e6),
    "speed_kmh": _num(0.0, 1500.0),
    "speed_range_kmh": _speed_range,
    "batch_episodes": _int(1, 4096),
    "mlp_hidden": _list(_int(1, 4096), "layer widths"),
    "epochs": _int(1, 10_000),
    "refined_windows": _refined,
    "validation_draws": _int(1, 10 ** 6),  # bounded by validate.vehicles below
    "validation_duration_s": _num(0.0, 3600.0),
    "rough_guideway": _guideway,
}


def observation(algo: str) -> str:
    """The observation ``algo``'s recipe trains on: its registry row's
    (:func:`~.registry.controller_spec`)."""
    from .registry import controller_spec

    obs = controller_spec(algo).observation
    assert obs is not None  # the adaptive rows name theirs
    return obs


def shipped_folder(algo: str, design: str, seed: int = 0) -> str:
    """The shipped policy folder (below ``policies/``) of ``algo``'s recipe for ``design``
    and training ``seed``: the registry row's ``policy_folder``, ``_seed<k>`` for k > 0 (as
    :func:`capsule_gym.studies.benchmark.shipped_runs` finds the further runs)."""
    from .registry import controller_spec

    base = controller_spec(algo).policy_folder
    assert base is not None  # the adaptive rows name theirs
    return base.format(design=design) + (f"_seed{seed}" if seed else "")


def recipe_file(algo: str) -> Path:
    """The shipped file of ``algo``'s recipe: ``configs/agents/<algo>.yml``."""
    from ..config import config_dir

    return config_dir() / "agents" / f"{algo}.yml"


def check_algo(algo: str) -> None:
    """One line unless ``algo`` is an adaptive recipe (:data:`~.algorithms.RECIPES`)."""
    if algo not in RECIPES:
        raise ConfigError(f"algo: {show(algo)} is not an adaptive recipe; allowed values: "
                          + ", ".join(RECIPES))


def load_recipe(algo: str, conf_file: str | Path | None = None) -> AdaptiveRecipe:
    """The settings of ``algo``'s recipe from an rl_zoo3-format file (default
    ``configs/agents/<algo>.yml``): one top-level key, the env id (:data:`capsule_gym.ENV_ID`),
    holding keys of :class:`AdaptiveRecipe`; a key left out takes its default. Read with the
    safe loader of :mod:`.hyperparams` (no tag that builds an object).

    Raises
    ------
    ConfigError
        One line naming the file and the key: an unknown key (with the allowed ones), a
        value of the wrong type or out of range (with the allowed values), a missing or
        malformed file, another env id.
    """
    from .hyperparams import read_agent_file

    check_algo(algo)
    path = Path(conf_file) if conf_file else recipe_file(algo)
    env_id, entry = read_agent_file(path)
    where = f"conf_file: {path}"
    if env_id != ENV_ID:
        raise ConfigError(f"{where}: the adaptive recipe trains on {ENV_ID} only (the current "
                          f"env's defaults), not {env_id}; allowed top-level key: {ENV_ID}")
    return make_recipe(algo, entry, where)


def make_recipe(algo: str, entry: Mapping[str, Any], where: str) -> AdaptiveRecipe:
    """The :class:`AdaptiveRecipe` of the settings ``entry`` (keys of the recipe; a key left
    out takes its default), each checked; ``where`` begins each one-line error."""
    values: dict[str, Any] = {}
    for key, value in entry.items():
        if key not in _CHECKS:
            raise ConfigError(f"{where}: {key}: not a setting of the {algo} recipe; allowed "
                              "keys: " + ", ".join(_CHECKS))
        try:
            values[key] = _CHECKS[key](value)
        except ValueError as exc:
            raise ConfigError(f"{where}: {key}: expected {exc}, got {show(value)}") from None
    recipe = AdaptiveRecipe(**values)
    n_role = len(train_role())
    if recipe.episodes > n_role:
        raise ConfigError(f"{where}: episodes: expected an integer from 1 to {n_role} (the "
                          f"train role's seeds, configs/seeds.yaml), got {recipe.episodes}")
    fitted = 2 * recipe.episodes // 3
    if recipe.refine_episodes > fitted:
        raise ConfigError(f"{where}: refine_episodes: expected an integer from 0 to {fitted} "
                          f"(the two-thirds of episodes a seed fits on), got "
                          f"{recipe.refine_episodes}")
    if fitted < 1:
        raise ConfigError(f"{where}: episodes: expected at least 2 (a seed fits on two-thirds "
                          f"of them), got {recipe.episodes}")
    from ..envs.variation import variation_seeds

    n_val = len(variation_seeds("validation"))
    if recipe.validation_draws > n_val:
        raise ConfigError(f"{where}: validation_draws: expected an integer from 1 to {n_val} "
                          f"(validate.vehicles, configs/seeds.yaml), got "
                          f"{recipe.validation_draws}")
    from ..envs.settings import episode_steps

    rate = _control_rate_hz()
    for key, dur in (("phase_duration_s", recipe.phase_duration_s),
                     ("duration_s", recipe.duration_s),
                     ("validation_duration_s", recipe.validation_duration_s)):
        try:
            episode_steps(dur, rate)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {key}: {str(exc).split(': ', 1)[-1]}") from None
        need = (1 if key == "phase_duration_s" else 2) * recipe.window_steps / rate
        if dur < need:
            raise ConfigError(f"{where}: {key}: expected at least {need:g} s ("
                              f"{'one window' if key == 'phase_duration_s' else 'two windows'}"
                              f" of window_steps {recipe.window_steps} at {rate:g} Hz), got "
                              f"{dur:g}")
    return recipe


def _control_rate_hz() -> float:
    from ..envs.settings import make_settings

    return float(make_settings().control_hz)


# ------------------------------------------------------------------ the procedure's parts

def env_kwargs(design: str, algo: str, speed: Any, duration_s: float | None = None,
               irregularity: str = "paper") -> dict[str, Any]:
    """The env arguments of the recipe's episodes: ``design``, the recipe's observation,
    the ``realistic`` variation."""
    kw: dict[str, Any] = {"design": design, "speed_kmh": speed,
                          "observation": observation(algo),
                          "irregularity": irregularity, "variation": "realistic"}
    if duration_s is not None:
        kw["duration_s"] = duration_s
    return kw


def weights(design: str, algo: str, recipe: AdaptiveRecipe) -> tuple[Any, Any]:
    """(identification weights or None, design weights) of ``design`` and ``algo``: the
    design family's with the recipe's stroke and force weights."""
    from .controllers import load_gains

    g = load_gains(design)
    k = KINDS[algo]
    ident = getattr(g, k["identify"]) if recipe.identify == "robust" else None
    return ident, dataclasses.replace(getattr(g, k["design"]),
                                      stroke_weight=recipe.stroke_weight,
                                      force_weight=recipe.force_weight)


def zero_identifier(settings: Any, window_steps: int) -> Any:
    """An identifier that always says "nominal" (the first data collection's: it is never
    used for a design)."""
    from .identifier import PARAMETERS, FeatureMap, Identifier, draw_vector

    f, p = FeatureMap.size, len(PARAMETERS)
    t = {"x_mean": np.zeros(f), "x_scale": np.ones(f), "y_mean": np.zeros(p),
         "y_scale": np.ones(p), "lo": np.zeros(p), "hi": np.zeros(p),
         "w0": np.zeros((p, f)), "b0": np.zeros(p)}
    return Identifier(t, ["linear"], draw_vector(settings.nominal_vehicle), window_steps)


def controller(design: str, algo: str, recipe: AdaptiveRecipe, settings: Any,
               identifiers: Any, steps: Any) -> Any:
    """The adaptive LQG of the recipe with ``identifiers`` designing at ``steps``."""
    from .adaptive import AdaptiveLQGController

    ident_w, design_w = weights(design, algo, recipe)
    return AdaptiveLQGController(settings, identifiers, ident_w, design_w, steps,
                                 KINDS[algo]["preview"])


def collect(design: str, algo: str, recipe: AdaptiveRecipe, episodes: list[int],
            duration_s: float, identifiers: Any = None,
            log: Callable[[str], None] = print) -> dict[str, np.ndarray]:
    """Windows (features, labels, episode seed) of the training ``episodes``: the first half
    at ``speed_kmh``, the rest over ``speed_range_kmh``, in batches on the ``guideways`` in
    turn. ``identifiers`` None: the identification phase's loop (no design is made; every
    window); else the adaptive LQG designed once, on the first window's estimate, and the
    windows after it (the adapted loop: DAgger's data). A vehicle's windows after its
    episode ended are not its episode's and are dropped."""
    from ..envs.settings import make_settings
    from ..envs.vector_env import CapsuleEDSVectorEnv
    from .identifier import draw_vector
    from .privileged import vehicle_draws

    w = recipe.window_steps
    n = recipe.batch_episodes
    X, Y, S = [], [], []
    half = len(episodes) // 2
    batches: list[tuple[list[int], Any]] = [(episodes[i:min(i + n, half)], recipe.speed_kmh)
                                            for i in range(0, half, n)]
    batches += [(episodes[i:min(i + n, len(episodes))], tuple(recipe.speed_range_kmh))
                for i in range(half, len(episodes), n)]
    t0 = time.perf_counter()
    for b, (seeds, speed) in enumerate(batches):
        guideway = recipe.guideways[b % len(recipe.guideways)]
        kw = env_kwargs(design, algo, speed, duration_s, guideway)
        settings = make_settings(**kw)
        if identifiers is None:
            ctl = controller(design, algo, recipe, settings, zero_identifier(settings, w),
                             [10 ** 9 * w])
        else:
            ctl = controller(design, algo, recipe, settings, identifiers, [w])
        ctl.record = True
        venv = CapsuleEDSVectorEnv(num_envs=len(seeds), **kw)
        obs, info = venv.reset(seed=list(seeds))
        ctl.reset(len(seeds))
        theta = np.array([draw_vector(d) for d in vehicle_draws(info["variation"])])
        steps = venv.batch.steps_per_episode
        last = np.full(len(seeds), steps)  # each vehicle's episode's last step
        for k in range(steps):
            obs, _, term, trunc, _ = venv.step(ctl.act(obs))
            last = np.where((term | trunc) & (last == steps), k + 1, last)
        for i, step, feat in ctl.samples:
            if step > last[i]:
                continue  # an ended vehicle's later windows are the next episode's
            if identifiers is None or step > w:
                X.append(feat)
                Y.append(theta[i])
                S.append(seeds[i])
        log(f"  {design} {KINDS[algo]['kind']}: {len(seeds)} episodes from {seeds[0]} at "
            f"{speed if isinstance(speed, float) else tuple(speed)} km/h, {guideway}, "
            f"{'adapted' if identifiers else 'identification'} loop "
            f"({time.perf_counter() - t0:.0f} s)")
    return {"features": np.array(X), "theta": np.array(Y), "seed": np.array(S)}


def validate(design: str, algo: str, recipe: AdaptiveRecipe, identifiers: Any, steps: Any,
             irregularity: str = "paper") -> dict[str, Any]:
    """The adaptive LQG on the first ``validation_draws`` validation draws
    (``validate.vehicles``), ``validation_duration_s`` long at ``speed_kmh``, on
    ``irregularity``; vertical and lateral mean RMS (mm/s^2) over the draws it does not
    end."""
    from ..envs.settings import make_settings
    from ..envs.variation import variation_seeds
    from .evaluate import run_episodes

    kw = env_kwargs(design, algo, recipe.speed_kmh, recipe.validation_duration_s,
                    irregularity)
    ctl = controller(design, algo, recipe, make_settings(**kw), identifiers, steps)
    seeds = variation_seeds("validation")[:recipe.validation_draws]
    ms = run_episodes(ctl.act, seeds, kw, reset=ctl.reset)
    ran = [m for m in ms if not m.terminated]
    return {"draws": len(ms), "ended": len(ms) - len(ran), "seeds": [int(s) for s in seeds],
            "design_steps": list(steps),
            "mean_vertical_mm_s2": float(np.mean([m.rms_acc_vertical for m in ran]) * 1e3)
            if ran else None,
            "mean_lateral_mm_s2": float(np.mean([m.rms_acc_lateral for m in ran]) * 1e3)
            if ran else None}


def _score(result: Mapping[str, Any]) -> float:
    """Vertical plus lateral mean RMS (mm/s^2) over the draws run to the end."""
    v, lat = result["mean_vertical_mm_s2"], result["mean_lateral_mm_s2"]
    return math.inf if v is None else float(v + lat)


def best_candidate(cands: Mapping[str, Mapping[str, Any]]) -> str:
    """The candidate that ends no draw with the lowest vertical + lateral mean RMS (else
    the lowest of all)."""
    ok = {k: v for k, v in cands.items() if v["ended"] == 0}
    pool = ok or cands
    return min(pool, key=lambda k: _score(pool[k]))


def candidates(recipe: AdaptiveRecipe) -> list[tuple[str, tuple[int, ...]]]:
    """(name, hidden widths) of the first identifier's candidates: ridge, the ELU network."""
    return [("ridge", ()), ("mlp_" + "_".join(str(h) for h in recipe.mlp_hidden),
                            tuple(recipe.mlp_hidden))]


# ------------------------------------------------------------------ stages on disk

def _npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    plain: dict[str, Any] = dict(arrays)
    np.savez(buf, **plain)
    return buf.getvalue()


def save_windows(path: Path, data: Mapping[str, np.ndarray]) -> None:
    """Windows (features, theta, seed) to ``path`` (``.npz``, atomically)."""
    from ..io import write_bytes

    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes(path, _npz_bytes(data))


def load_windows(path: Path) -> dict[str, np.ndarray] | None:
    """The windows of ``path``, or None when it is missing or not a complete windows file
    (read without unpickling)."""
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as d:
            out = {k: d[k] for k in d.files}
    except (OSError, ValueError, EOFError):
        return None
    return out if {"features", "theta", "seed"} <= set(out) else None


def save_stage_identifier(folder: Path, ident: Any) -> None:
    """An identifier as a stage: its tensors in float64 (the policy folder's are float32,
    so a resumed run continues with the very weights an uninterrupted one has) and its
    layers, nominal vehicle and window, atomically; the JSON last (it marks the stage
    complete)."""
    from safetensors.numpy import save

    from ..io import write_bytes, write_json

    folder.mkdir(parents=True, exist_ok=True)
    blob = save({k: np.ascontiguousarray(v, dtype=np.float64) for k, v in ident.t.items()})
    write_bytes(folder / "stage.safetensors", blob)
    import hashlib

    # the tensors held in column-major order (ridge's solution, a transpose): read back so,
    # since a matrix product's rounding may depend on its operands' layout
    fortran = sorted(k for k, v in ident.t.items()
                     if v.ndim == 2 and v.flags.f_contiguous and not v.flags.c_contiguous)
    write_json(folder / "stage.json",
               {"layers": ident.layers, "nominal": [float(x) for x in ident.nominal],
                "window_steps": ident.window_steps, "fortran_order": fortran,
                "weights_sha256": hashlib.sha256(blob).hexdigest()})


def load_stage_identifier(folder: Path) -> Any:
    """The identifier a stage holds, or None when the stage is missing or incomplete."""
    import hashlib

    from safetensors.numpy import load

    from .identifier import Identifier

    spec_path, w_path = folder / "stage.json", folder / "stage.safetensors"
    if not (spec_path.is_file() and w_path.is_file()):
        return None
    try:
        spec = json.loads(spec_path.read_text())
        blob = w_path.read_bytes()
        if hashlib.sha256(blob).hexdigest() != spec["weights_sha256"]:
            return None
        tensors = load(blob)
        for k in spec["fortran_order"]:
            tensors[k] = np.asfortranarray(tensors[k])
        ident = Identifier(tensors, spec["layers"], np.asarray(spec["nominal"], float),
                           int(spec["window_steps"]))
        for k in spec["fortran_order"]:  # Identifier's float64 conversion keeps the order
            ident.t[k] = np.asfortranarray(ident.t[k])
        return ident
    except (ValueError, KeyError, TypeError, OSError):
        return None


def _load_json(path: Path) -> Any:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (ValueError, OSError):
        return None


def _save_json(path: Path, obj: Any) -> None:
    from ..io import write_json

    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, obj)


class _Stages:
    """The stages of one run under ``folder`` (each complete or absent); ``done`` names
    those completed so far, for the line an interruption ends with."""

    def __init__(self, folder: Path, log: Callable[[str], None]) -> None:
        self.folder = folder
        self.log = log
        self.done: list[str] = []
        self.current = "setup"

    def _stage(self, name: str, where: Path, load: Callable[[Path], Any],
               save: Callable[[Path, Any], None], compute: Callable[[], Any]) -> Any:
        """Stage ``name``: read back from ``where`` if complete, else computed and saved."""
        self.current = name
        value = load(where)
        if value is None:
            value = compute()
            save(where, value)
        else:
            self.log(f"  resumed stage {name} from {where}")
        self.done.append(name)
        return value

    def identifier(self, name: str, fit: Callable[[], Any]) -> Any:
        return self._stage(name, self.folder / name, load_stage_identifier,
                           save_stage_identifier, fit)

    def json(self, name: str, compute: Callable[[], Any]) -> Any:
        return self._stage(name, self.folder / f"{name}.json", _load_json, _save_json,
                           compute)

    def windows(self, name: str, path: Path, compute: Callable[[], dict[str, np.ndarray]]
                ) -> dict[str, np.ndarray]:
        data: dict[str, np.ndarray] = self._stage(name, path, load_windows, save_windows,
                                                  compute)
        return data


def windows_cache_name(design: str, algo: str, recipe: AdaptiveRecipe) -> str:
    """The file name of a design's identification-phase windows in a cache shared by seeds
    (tools/regenerate/train_adaptive.py --cache): a new feature map, guideway set, design
    family or window reads new windows."""
    from .identifier import FeatureMap

    tag = (f"_w{recipe.window_steps}_f{FeatureMap.size}_{'+'.join(recipe.guideways)}"
           f"_fw{recipe.force_weight:g}")
    extra = "" if recipe.stroke_weight == 1.0 and recipe.speed_kmh == 600.0 \
        and tuple(recipe.speed_range_kmh) == (300.0, 900.0) and recipe.batch_episodes == 50 \
        else (f"_sw{recipe.stroke_weight:g}_v{recipe.speed_kmh:g}_"
              f"{recipe.speed_range_kmh[0]:g}-{recipe.speed_range_kmh[1]:g}"
              f"_b{recipe.batch_episodes}")
    return (f"{design}_{KINDS[algo]['kind']}_{recipe.identify}_windows_{recipe.episodes}_"
            f"{recipe.phase_duration_s:g}s{tag}{extra}.npz")


# ------------------------------------------------------------------ signals

class _Interrupt:
    """SIGINT / SIGTERM stop the run at once (:class:`~.training.TrainingInterrupted`,
    status 128 + the signal), naming the stage lost and the ones kept. Only the main thread
    may set handlers."""

    def __init__(self, stages: _Stages, run: Path) -> None:
        self.stages, self.run = stages, run

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        from .training import TrainingInterrupted

        name = signal.Signals(signum).name
        kept = ", ".join(self.stages.done) or "none"
        raise TrainingInterrupted(
            f"interrupted by {name} in stage {self.stages.current}, which is lost; the "
            f"completed stages ({kept}) are kept in {self.run}; run the same "
            "command again to resume from them", 128 + int(signum))

    @contextmanager
    def installed(self) -> Iterator[None]:
        main = threading.current_thread() is threading.main_thread()
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)} \
            if main else {}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)


# ------------------------------------------------------------------ one BLAS thread

#: (get, set) of the thread count of an OpenBLAS build: numpy's and scipy's wheels
#: (``scipy_openblas``, 64-bit and 32-bit interfaces) and a plain OpenBLAS
_BLAS_THREADS = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                 ("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
                 ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
                 ("openblas_get_num_threads", "openblas_set_num_threads"))


@contextmanager
def one_blas_thread() -> Iterator[int]:
    """Every loaded OpenBLAS on one thread while the block runs (as ``OPENBLAS_NUM_THREADS=1``
    at the start would), then back: a matrix product's rounding depends on how its work is
    split, so without it the recipe's identifiers would change in the last bits with the
    machine's cores (a tiny run: other SHA-256 on 2 threads than on 1). Yields how many
    libraries it set; Linux only (``/proc/self/maps``), elsewhere none."""
    import ctypes

    import scipy.linalg  # noqa: F401 (loads scipy's BLAS, as numpy's is)

    maps = Path("/proc/self/maps")
    libs = sorted({line.split()[-1] for line in maps.read_text().splitlines()
                   if "openblas" in line.lower() and ".so" in line}) if maps.is_file() else []
    restore: list[tuple[Any, int]] = []
    for lib in libs:
        try:
            handle = ctypes.CDLL(lib)
        except OSError:
            continue
        for get_name, set_name in _BLAS_THREADS:
            get, put = getattr(handle, get_name, None), getattr(handle, set_name, None)
            if get is not None and put is not None:
                get.restype, put.argtypes, put.restype = ctypes.c_int, [ctypes.c_int], None
                restore.append((put, int(get())))
                put(1)
                break
    try:
        yield len(restore)
    finally:
        for put, n in restore:
            put(n)


# ------------------------------------------------------------------ the run

#: the file of a run's stages that records its settings (checked on resume)
RUN_RECORD = "recipe.json"
#: files of an SB3 run: a folder holding them is not an adaptive run's
_SB3_FILES = ("policy.safetensors", "model.zip")
#: the files of a finished adaptive run's policy folder
_POLICY_FILES = ("meta.json", *(f"identifier{s}.{e}" for s in ("", "_adapted")
                                for e in ("json", "safetensors")))


def _run_record(algo: str, design: str, seed: int, recipe: AdaptiveRecipe) -> dict[str, Any]:
    """What a run's stages depend on: the recipe, design, seed, env id, feature map."""
    from .identifier import FeatureMap

    return {"controller": algo, "design": design, "seed": int(seed), "env_id": ENV_ID,
            "features": FeatureMap.size, "recipe": recipe.record()}


def _finished_record(run: Path) -> dict[str, Any] | None:
    """The record (as :func:`_run_record`) of the finished run in ``run``, or None."""
    meta = _load_json(run / "meta.json")
    if not (isinstance(meta, dict) and (run / "identifier.json").is_file()
            and "recipe" in meta):
        return None
    spec = _load_json(run / "identifier.json") or {}
    return {"controller": meta.get("controller"), "design": meta.get("design"),
            "seed": meta.get("seed"), "env_id": meta.get("env_id", ENV_ID),
            "features": spec.get("features"), "recipe": meta.get("recipe")}


def _check_resumable(run: Path, stages: Path, record: Mapping[str, Any],
                     own_stages: bool = True) -> bool:
    """Whether ``run`` holds a finished run of ``record``'s settings; one line when it
    holds another run (an SB3 one, or one of other settings). ``own_stages`` False: the
    stages live elsewhere (the shipping tool's cache), and a policy folder that records no
    settings (trained before the recipe was recorded) is trained over."""
    sb3 = [f for f in _SB3_FILES if (run / f).is_file()]
    if sb3:
        raise ConfigError(f"resume: {run} holds an SB3 run ({sb3[0]}), not an adaptive "
                          "recipe's; add --restart to train over it, or choose another --out")
    for old, what in ((_finished_record(run), "meta.json"),
                      (_load_json(stages / RUN_RECORD), f"stages/{RUN_RECORD}")):
        if old is not None and old != record:
            diff = _first_difference(old, dict(record))
            raise ConfigError(f"resume: {run} was trained with other settings ({what}: "
                              f"{diff}); add --restart to train over it, or choose another "
                              "--out")
    if _finished_record(run) is not None:
        return True
    if _load_json(stages / RUN_RECORD) is None and (
            (own_stages and (run / "meta.json").is_file())
            or any(p.name != LOCK_FILE for p in stages.glob("*"))):
        raise ConfigError(f"resume: {run} holds files of a run whose settings it does not "
                          f"record (stages/{RUN_RECORD}); add --restart to train over it, or "
                          "choose another --out")
    return False


def _first_difference(old: Any, new: Any, where: str = "") -> str:
    if isinstance(old, dict) and isinstance(new, dict):
        for k in [*old, *(k for k in new if k not in old)]:
            if old.get(k) != new.get(k):
                return _first_difference(old.get(k), new.get(k), f"{where}{k}.")
    return f"{where.rstrip('.')} {show(old)} there, {show(new)} now"


def is_finished(run: str | Path) -> bool:
    """Whether ``run`` holds a finished adaptive run (its ``meta.json``, with the recipe's
    settings, and identifier)."""
    return _finished_record(Path(run)) is not None


def train_adaptive(algo: str, design: str, out: str | Path, *, seed: int = 0,
                   conf_file: str | Path | None = None,
                   recipe: AdaptiveRecipe | None = None, restart: bool = False,
                   command: str | None = None, windows_path: str | Path | None = None,
                   stages_dir: str | Path | None = None, resume: bool = True,
                   log: Callable[[str], None] | None = None) -> Path:
    """Train one seed of ``algo``'s recipe (``adaptive_lqg`` or ``adaptive_preview_lqg``)
    for ``design`` into the policy folder ``out`` (module docstring); returns ``out``.

    Parameters
    ----------
    recipe : AdaptiveRecipe, optional
        The settings; default those of ``conf_file`` (:func:`load_recipe`; default
        ``configs/agents/<algo>.yml``).
    restart : bool
        Train from the start, deleting what an earlier run left in ``out``.
    command : str, optional
        The command recorded in ``meta.json`` (default: this process's, portable paths).
    windows_path : path, optional
        Where the identification-phase windows are kept (a cache shared by seeds); default
        ``<stages>/windows.npz``.
    stages_dir : path, optional
        Where the stages are kept (default ``out/stages``); the folder held while the run
        runs is this one when given (the shipping tool keeps ``policies/`` free of them),
        else ``out``.
    resume : bool
        False: the stages are recomputed (a windows file is still read) and a finished run
        is trained again over the old one's files (the shipping tool's way: its code may
        have changed since).

    A rerun resumes from the completed stages; a finished run is not redone (a line says
    so); a folder of other settings, or of an SB3 run, is refused (:class:`ConfigError`)
    unless ``restart``. Raises :class:`~.training.TrainingInterrupted` on SIGINT / SIGTERM.
    """
    from ..io import lock_folder, remove_stale_temporaries
    from ..physics.params import check_design

    say = log or (lambda s: print(s, flush=True))
    check_algo(algo)
    check_design(design)
    if recipe is None:
        recipe = load_recipe(algo, conf_file)
    run = Path(out)
    stages_path = Path(stages_dir) if stages_dir else run / "stages"
    record = _run_record(algo, design, seed, recipe)
    run.mkdir(parents=True, exist_ok=True)
    with lock_folder(stages_path if stages_dir else run, "capsule-gym train"):
        for folder in (run, stages_path):
            remove_stale_temporaries(folder)
        if restart:
            shutil.rmtree(stages_path, ignore_errors=True)
            for name in (*_POLICY_FILES, *_SB3_FILES, "policy.json", "config.yml"):
                (run / name).unlink(missing_ok=True)
        elif not resume:
            for p in stages_path.iterdir() if stages_path.is_dir() else ():
                if p.name != LOCK_FILE:
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
        elif _check_resumable(run, stages_path, record, own_stages=not stages_dir):
            say(f"train: {run} holds a finished {algo} run of these settings (meta.json); "
                "nothing to do (--restart trains it again)")
            return run
        _save_json(stages_path / RUN_RECORD, record)
        import torch

        torch.set_num_threads(1)  # small networks: one thread, reproducible
        stages = _Stages(stages_path, say)
        if command is None:
            from .training import portable_command

            command = portable_command(sys.argv, run)
        with _Interrupt(stages, stages_path).installed(), one_blas_thread():
            _train_stages(algo, design, seed, recipe, run, stages, command, conf_file,
                          Path(windows_path) if windows_path else
                          stages_path / "windows.npz", say)
    return run


def _train_stages(algo: str, design: str, seed: int, recipe: AdaptiveRecipe, run: Path,
                  stages: _Stages, command: str, conf_file: str | Path | None,
                  windows_path: Path, say: Callable[[str], None]) -> None:
    """:func:`train_adaptive`'s work, stage by stage."""
    from ..envs.settings import make_settings
    from ..io import write_atomic
    from .adaptive import adaptive_record
    from .identifier import draw_vector, fit_identifier
    from .policy_env import policy_meta

    w = recipe.window_steps
    data = stages.windows("windows", windows_path, lambda: collect(
        design, algo, recipe, train_role()[:recipe.episodes], recipe.phase_duration_s,
        log=say))
    kw = env_kwargs(design, algo, recipe.speed_kmh)
    settings = make_settings(**kw)
    nominal = draw_vector(settings.nominal_vehicle)
    episodes = np.unique(data["seed"])
    rng = np.random.default_rng(seed)
    chosen = np.sort(rng.choice(episodes, size=2 * len(episodes) // 3, replace=False))
    rows = np.isin(data["seed"], chosen)
    x, y = data["features"][rows], data["theta"][rows]
    idents: dict[str, Any] = {}
    results: dict[str, Any] = {}
    for name, hidden in candidates(recipe):
        idents[name] = stages.identifier(name, partial(
            fit_identifier, x, y, nominal, w, hidden=hidden, seed=seed, epochs=recipe.epochs))
        results[name] = stages.json(f"validation_{name}", partial(
            validate, design, algo, recipe, idents[name], [w]))
        say(f"  {design} {KINDS[algo]['kind']} seed {seed} {name}: {results[name]}")
    first = best_candidate(results)
    stems = ["identifier"]
    ident_list = [idents[first]]
    steps: list[int] = [w]
    if recipe.refine_episodes:
        # DAgger (Ross et al. 2011): the adapted loop's windows, labelled with the vehicle
        refine_eps = [int(e) for e in chosen[:recipe.refine_episodes]]
        dag = stages.windows(f"dagger_windows_{first}",
                             stages.folder / f"dagger_windows_{first}.npz",
                             lambda: collect(design, algo, recipe, refine_eps,
                                             recipe.duration_s, idents[first], log=say))
        adapted = stages.identifier(f"adapted_{first}", lambda: fit_identifier(
            dag["features"], dag["theta"], nominal, w, seed=seed))
        name = first + ADAPTED
        refined = [k * w for k in recipe.refined_windows]
        results[name] = stages.json(f"validation_{name}", lambda: validate(
            design, algo, recipe, [idents[first], adapted], refined))
        say(f"  {design} {KINDS[algo]['kind']} seed {seed} {name}: {results[name]}")
        if best_candidate({first: results[first], name: results[name]}) == name:
            stems, ident_list, steps = (["identifier", "identifier_adapted"],
                                        [idents[first], adapted], refined)
    best = first if len(stems) == 1 else first + ADAPTED
    rough = stages.json(f"validation_rough_{best}", lambda: validate(
        design, algo, recipe, ident_list, steps, recipe.rough_guideway))
    stages.current = "policy folder"
    ident_w, design_w = weights(design, algo, recipe)
    for stem, ident in zip(stems, ident_list, strict=True):
        ident.save(run, {"kind": best, "seed": seed}, stem)
    for stale in ("identifier_adapted.json", "identifier_adapted.safetensors"):
        if stale not in {f"{s}.{e}" for s in stems for e in ("json", "safetensors")}:
            (run / stale).unlink(missing_ok=True)
    from .training import portable_command

    meta = {**policy_meta(settings, kw),
            "controller": algo, "design": design, "seed": seed,
            "adaptive": adaptive_record(ident_w, design_w, steps, KINDS[algo]["preview"],
                                        stems),
            "identifier": best,
            "training": {"episodes": [int(e) for e in chosen], "windows": int(rows.sum()),
                         "refine_episodes": recipe.refine_episodes,
                         "duration_s": recipe.duration_s,
                         "labels": "each episode's drawn vehicle (privileged, training only)"},
            "validation": results,
            "validation_rough": rough,
            "recipe": recipe.record(),
            "hyperparams_file": (portable_command([str(conf_file)], run) if conf_file
                                 else f"configs/agents/{algo}.yml"),
            "command": command}
    write_atomic(run / "meta.json", json.dumps(meta, indent=1) + "\n")
    stages.done.append("policy folder")
