"""The tuning draws of the vehicle variation, as ``tune_classical.py`` (skyhook) and
``tune_lqg.py`` (the bias step) run and score them.

A candidate runs on the sensors observation, on the draws ``variation_seeds("tuning")`` of a
variation preset (role ``tune`` of configs/seeds.yaml), on each of some guideways,
beside the passive vehicle on the same draws. Its comfort is compared through the worst draw
that ran to the end, over the passive vehicle's worst; a guideway on which every passive
episode ends gives no reference and is left out of the comparison (and a candidate that
ends every episode of a guideway where the passive vehicle runs scores inf).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from capsule_gym.control.evaluate import EpisodeMetrics, run_episodes
from capsule_gym.envs.settings import EnvSettings, make_settings
from capsule_gym.envs.variation import variation_seeds

Runs = dict[str, list[EpisodeMetrics]]


def draw_runs(design: str, guideways: Iterable[str], variation: str, speed_kmh: float,
              controller: Callable[[EnvSettings], Any] | None) -> Runs:
    """The tuning draws' episodes on each guideway.

    Parameters
    ----------
    design : str
        The design (A, B, C).
    guideways : iterable of str
        Irregularity presets, one list of episodes each.
    variation : str
        The variation preset whose tuning draws run.
    speed_kmh : float
        The speed (km/h).
    controller : callable or None
        Builds the controller from the nominal settings (sensors observation, no
        variation); None: the passive vehicle (zero actions).

    Returns
    -------
    dict
        Guideway to its episodes, one per tuning draw.
    """
    out: Runs = {}
    for irr in guideways:
        kw = {"design": design, "speed_kmh": speed_kmh, "irregularity": irr,
              "observation": "sensors"}
        vkw = {**kw, "variation": variation}
        if controller is None:
            def act(o: np.ndarray) -> np.ndarray:
                return np.zeros((o.shape[0], 6), dtype=np.float32)
            out[irr] = run_episodes(act, variation_seeds("tuning"), vkw)
        else:
            ctl = controller(make_settings(**kw))
            out[irr] = run_episodes(ctl.act, variation_seeds("tuning"), vkw, reset=ctl.reset)
    return out


def worst_draw(ms: list[EpisodeMetrics], value: Callable[[EpisodeMetrics], float]) -> float:
    """The largest ``value`` over the episodes that ran to the end; inf if none did."""
    return max((value(m) for m in ms if not m.terminated), default=float("inf"))


def extra_ended(runs: Runs, ref: Runs) -> int:
    """Episodes of ``runs`` that ended on a draw the passive vehicle (``ref``) runs to the
    end."""
    n = 0
    for irr, ms in runs.items():
        ended = {m.seed for m in ref[irr] if m.terminated}
        n += sum(m.terminated and m.seed not in ended for m in ms)
    return n


def worst_ratio(runs: Runs, ref: Runs, value: Callable[[EpisodeMetrics], float]) -> float:
    """The worst draw's ``value`` over the passive vehicle's, the mean over the guideways on
    which a passive episode ran to the end (inf where none of the candidate's did; 1 if no
    guideway has a passive reference: no comparison, as passive)."""
    ratios = []
    for irr, ms in runs.items():
        base = worst_draw(ref[irr], value)
        if not np.isfinite(base):
            continue  # every passive episode ended: no reference
        ratios.append(worst_draw(ms, value) / base)
    return float(np.mean(ratios)) if ratios else 1.0


def draw_summary(runs: Runs) -> str:
    """One line: per guideway the episodes ended and the mean and worst RMS (mm/s^2,
    vertical / lateral) of those that ran."""
    parts = []
    for irr, ms in runs.items():
        ran = [m for m in ms if not m.terminated]
        if not ran:
            parts.append(f"{irr}: all {len(ms)} ended")
            continue
        v = [m.rms_acc_vertical * 1e3 for m in ran]
        lat = [m.rms_acc_lateral * 1e3 for m in ran]
        parts.append(f"{irr}: ended {len(ms) - len(ran)}, mean {np.mean(v):.2f} / "
                     f"{np.mean(lat):.2f}, worst {max(v):.2f} / {max(lat):.2f}")
    return "; ".join(parts)
