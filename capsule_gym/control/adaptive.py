"""The adaptive LQGs (``adaptive_lqg``, ``adaptive_preview_lqg``): a learned identifier of
the vehicle, on the sensors, that schedules the (preview) LQG designed on the vehicle it
identifies (docs/adaptive.md).

Why: an LQG designed on the vehicle's own parameters (the privileged ``known_lqg``) rides
several times better than ``robust_lqg``, the one design that survives every vehicle the
variation draws; the nominal LQG, designed for one vehicle, ends episodes on others. What
the vehicle lacks is its parameters. This controller learns them from what it measures,
in the way of RMA's adaptation module (Kumar et al., "RMA: Rapid Motor Adaptation for
Legged Robots", RSS 2021): a network trained, with the privileged draws as labels, to
predict the vehicle from a window of its sensor history; here the policy that uses the
estimate is the LQG designed on it (certainty equivalence), a learned supervisor that
schedules between LQG designs. Each identifier is trained on the windows of the closed
loop it is read in: the first window comes from the robust LQG's loop, the later ones from
the adapted loop, which a second identifier reads, trained on that loop's windows (DAgger,
Ross et al. 2011; ``tools/regenerate/train_adaptive.py``).

What it runs, per vehicle (nothing but its ``sensors`` / ``sensors_preview`` observation;
it is never told the vehicle):

1. from the episode start, the design family on the nominal vehicle, or a robust LQG (its
   weights recorded in the policy's ``meta.json``) while a second Kalman filter, of the
   design family on the nominal model, follows the same measurements and commands;
2. every window (the identifier's ``window_steps`` control steps): :class:`FeatureMap` of
   the window (second moments of the accelerometers, strokes, gaps, applied and commanded
   forces, and the actuators' lag fitted by least squares), the identifier's estimate of
   the vehicle's :data:`PARAMETERS`; the estimate is the mean of every window's so far;
3. at each step of ``design_steps``: the LQG of the family's weights designed on the
   estimated vehicle (:func:`~capsule_gym.control.lqg.vehicle_settings`), whose filter takes
   over the second filter's state; from the first such step on, its command is applied.

A policy folder (:func:`load_adaptive`) holds the identifiers and a ``meta.json`` with the
env it was trained on and the controller's settings (``adaptive``: the two weight sets, the
design steps, the preview flag, the identifiers in reading order), so that it runs as
trained whatever ``configs/controllers.yaml`` says later. The identifiers
(:mod:`.identifier`: the features, the learned map, its fit and file format) are stored as
JSON and safetensors (``identifier.json``, ``identifier.safetensors``;
``identifier_adapted.*``): reading them runs no code.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError
from ..envs.settings import EnvSettings
from .estimation import LQGWeights
from .identifier import (
    IDENTIFIER_FILE,
    IDENTIFIER_STEMS,
    PARAMETERS,
    FeatureMap,
    Identifier,
    with_parameters,
)
from .lqg import LQGController, LQGDesign, PreviewLQGController, vehicle_settings


class AdaptiveLQGController:
    """The adaptive LQG (module docstring): until the first design step the LQG of
    ``design_weights`` on the nominal vehicle (or a robust LQG), then that LQG designed on the
    identified vehicle.

    Parameters
    ----------
    settings : EnvSettings
        The env's settings (``sensors`` or ``sensors_preview`` observation), the nominal
        vehicle.
    identifier : Identifier or sequence of Identifier
        The learned map from a window to the vehicle; a sequence: the k-th window is read
        by the k-th (the last reads every later one), e.g. one trained on the
        identification phase's loop for the first window and one on the adapted loop.
    identify_weights : LQGWeights or None
        The weights of the robust LQG that runs until the first design step (``robust_lqg``'s
        or ``robust_preview_lqg``'s); None: the design family on the nominal vehicle runs
        until then (one filter).
    design_weights : LQGWeights
        The weights of the LQG family designed on the estimate.
    design_steps : sequence of int
        The control steps (from the episode start) at which the LQG is designed on the
        estimate so far; each a multiple of the identifier's window.
    preview : bool
        The preview LQGs (``robust_preview_lqg`` and the preview LQG designed on the
        estimate, ``sensors_preview``): ``adaptive_preview_lqg``.
    """

    name = "adaptive_lqg"
    preview = False
    privileged = False

    def __init__(self, settings: EnvSettings, identifier: Identifier | Sequence[Identifier],
                 identify_weights: LQGWeights | None, design_weights: LQGWeights,
                 design_steps: Sequence[int], preview: bool = False) -> None:
        self.identifiers = [identifier] if isinstance(identifier, Identifier) \
            else list(identifier)
        windows = {i.window_steps for i in self.identifiers}
        if len(windows) != 1:
            raise ConfigError(f"identifier: every identifier must read the same window, got "
                              f"{sorted(windows)} steps")
        identifier = self.identifiers[0]
        w = identifier.window_steps
        steps = sorted({int(s) for s in design_steps})
        if not steps or any(s <= 0 or s % w for s in steps):
            raise ConfigError(f"design_steps: expected positive multiples of the identifier's "
                              f"window ({w} steps), got {list(design_steps)}")
        self.settings, self.identifier = settings, identifier
        self.design_weights = design_weights
        self.preview = preview
        self.name = "adaptive_preview_lqg" if preview else "adaptive_lqg"
        self.design_steps = frozenset(steps)
        self.features = FeatureMap(settings)
        family = PreviewLQGController if preview else LQGController
        # the design family on the nominal vehicle, one design per grid speed: the second
        # filter's model until the first design (and the identification phase's controller
        # when there is no robust LQG)
        nominal = family(settings, design_weights)
        self.nominal_designs = nominal.designs
        self.speeds = nominal.speeds
        self.speed_index, self.speed_scale = nominal.speed_index, nominal.speed_scale
        self.force_max = nominal.force_max
        self.robust = None if identify_weights is None else family.robust(settings,
                                                                           identify_weights)
        self.nominal_draw = settings.nominal_vehicle
        #: per window read: (vehicle, step, features) when :attr:`record` is set (DAgger)
        self.record = False
        self.samples: list[tuple[int, int, np.ndarray]] = []
        #: designs made so far (one per vehicle and design step)
        self.designs_made = 0
        self._n = 0

    def reset(self, n: int, mask: np.ndarray | None = None) -> None:
        """Forget the vehicles (all, or those in ``mask``): their next observation starts a
        new episode, in the identification phase, with nothing identified."""
        d = int(self.settings.sensors.size)
        if mask is None or self._n != n:
            self._n = n
            rows = np.arange(n)
            self.step = np.zeros(n, dtype=np.int64)
            self.obs_hist = np.zeros((n, self.identifier.window_steps, d))
            self.act_hist = np.zeros((n, self.identifier.window_steps, self.force_max.size))
            self.estimates: list[list[np.ndarray]] = [[] for _ in range(n)]
            self.design: list[LQGDesign | None] = [None] * n
            self.prior_r: list[np.ndarray | None] = [None] * n
            self.prior_a: list[np.ndarray | None] = [None] * n
            self.which = np.zeros(n, dtype=np.int64)
            self.which_r = np.zeros(n, dtype=np.int64)
        else:
            rows = np.nonzero(mask)[0]
        for i in map(int, rows):
            self.step[i] = 0
            self.estimates[i] = []
            self.design[i] = None
            self.prior_r[i] = None
            self.prior_a[i] = None

    def estimate(self, i: int) -> np.ndarray | None:
        """Vehicle ``i``'s identified :data:`PARAMETERS` (SI), the mean over its windows so
        far; None before its first window."""
        e = self.estimates[i]
        return np.mean(e, axis=0) if e else None

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions (n, 6) in [-1, 1] (or (6,)) from the sensors observations (n, d)."""
        o = np.asarray(obs, dtype=np.float64)
        single = o.ndim == 1
        if single:
            o = o[None, :]
        n = o.shape[0]
        if self._n != n:
            self.reset(n)
        rob = self.robust
        speed = o[:, self.speed_index] * self.speed_scale
        u = np.empty((n, self.force_max.size))
        for i in range(n):
            if self.prior_a[i] is None:
                self.which[i] = int(np.abs(self.speeds - speed[i]).argmin())
                if rob is not None:
                    self.which_r[i] = int(np.abs(rob.speeds - speed[i]).argmin())
            da = self.design[i] or self.nominal_designs[int(self.which[i])]
            post_a = da.update(self.prior_a[i], o[i])
            if rob is None:
                ui = np.clip(-da.K @ post_a, -self.force_max, self.force_max)
            else:
                # the robust LQG's own filter runs beside it and commands until the first
                # design step
                dr = rob.designs[int(self.which_r[i])]
                post_r = dr.update(self.prior_r[i], o[i])
                d, post = (dr, post_r) if self.design[i] is None else (da, post_a)
                ui = np.clip(-d.K @ post, -self.force_max, self.force_max)
                self.prior_r[i] = dr.predict(post_r, ui)
            self.prior_a[i] = da.predict(post_a, ui)
            u[i] = ui
        a = u / self.force_max
        self._identify(o, a)
        out = a.astype(np.float32)
        return out[0] if single else out

    def _identify(self, o: np.ndarray, a: np.ndarray) -> None:
        w = self.identifier.window_steps
        k = self.step % w
        rows = np.arange(len(o))
        self.obs_hist[rows, k] = o
        self.act_hist[rows, k] = a
        self.step += 1
        due = np.nonzero(self.step % w == 0)[0]
        if not due.size:
            return
        feats = self.features(self.obs_hist[due], self.act_hist[due])
        stage = np.minimum(self.step[due] // w - 1, len(self.identifiers) - 1)
        theta = np.empty((len(due), len(PARAMETERS)))
        for k in np.unique(stage):
            theta[stage == k] = self.identifiers[int(k)].predict(feats[stage == k])
        for j, i in enumerate(map(int, due)):
            if self.record:
                self.samples.append((i, int(self.step[i]), feats[j]))
            self.estimates[i].append(theta[j])
            if int(self.step[i]) in self.design_steps:
                draw = with_parameters(self.nominal_draw, self.estimate(i))  # type: ignore[arg-type]
                plant = vehicle_settings(self.settings, draw)
                v = float(self.speeds[int(self.which[i])])
                self.design[i] = LQGDesign(plant, v, self.design_weights, self.preview)
                self.designs_made += 1


#: what marks a policy folder as an adaptive LQG's (the factory's dispatch)
def is_adaptive_folder(folder: str | Path) -> bool:
    """Whether ``folder`` holds an adaptive LQG (its ``identifier.json``)."""
    return (Path(folder) / IDENTIFIER_FILE).is_file()


def adaptive_record(identify_weights: LQGWeights | None, design_weights: LQGWeights,
                    design_steps: Sequence[int], preview: bool = False,
                    identifiers: Sequence[str] = ("identifier",)) -> dict[str, Any]:
    """The ``adaptive`` section of ``meta.json``: the controller's settings, and the
    identifiers (:data:`IDENTIFIER_STEMS`) in the order the windows read them."""
    from ..config import to_dict
    return {"identify_weights": None if identify_weights is None else to_dict(identify_weights),
            "design_weights": to_dict(design_weights),
            "design_steps": [int(s) for s in design_steps], "preview": bool(preview),
            "identifiers": list(identifiers)}


def load_adaptive(folder: str | Path, settings: EnvSettings) -> AdaptiveLQGController:
    """The adaptive LQG of a policy folder, for an env of ``settings`` (which must be the
    folder's design, observation and actuator: one line names the setting that differs)."""
    from ..config import from_dict
    from .policy_env import check_env_settings, read_meta

    folder = Path(folder)
    meta = read_meta(folder)  # checked (check_meta)
    check_env_settings(folder, meta, settings)
    rec = meta.get("adaptive")
    if not isinstance(rec, Mapping):
        raise ConfigError(f"policy: {folder}: meta.json: adaptive: expected the adaptive "
                          "LQG's settings (identify_weights, design_weights, design_steps)")
    for key in ("identify_weights", "design_weights"):
        if key == "identify_weights" and rec.get(key, False) is None:
            continue  # the design family on the nominal vehicle identifies
        if not isinstance(rec.get(key), Mapping):
            raise ConfigError(f"policy: {folder}: meta.json: adaptive.{key}: expected a JSON "
                              f"object of LQG weights, got {type(rec.get(key)).__name__}")
    identify = None if rec["identify_weights"] is None else from_dict(
        LQGWeights, rec["identify_weights"], "adaptive.identify_weights")
    design = from_dict(LQGWeights, rec["design_weights"], "adaptive.design_weights")
    steps = rec.get("design_steps")
    if not isinstance(steps, list) or not all(isinstance(x, int) for x in steps):
        raise ConfigError(f"policy: {folder}: meta.json: adaptive.design_steps: expected a "
                          f"list of integers, got {steps!r}")
    preview = rec.get("preview", False)
    if not isinstance(preview, bool):
        raise ConfigError(f"policy: {folder}: meta.json: adaptive.preview: expected true or "
                          f"false, got {preview!r}")
    stems = rec.get("identifiers", ["identifier"])
    if not isinstance(stems, list) or not stems or not all(x in IDENTIFIER_STEMS
                                                          for x in stems):
        raise ConfigError(f"policy: {folder}: meta.json: adaptive.identifiers: expected a "
                          f"list of {', '.join(IDENTIFIER_STEMS)}, got {stems!r}")
    identifiers = [Identifier.load(folder, stem)[0] for stem in stems]
    return AdaptiveLQGController(settings, identifiers, identify, design, steps, preview)
