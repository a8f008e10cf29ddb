"""What the benchmark runs: its held-out seeds, the controllers and their labels, the
scenarios, the metrics and the CSV's columns (:mod:`.benchmark` runs them,
:mod:`.benchmark_report` reports them)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..config import ConfigError, seed_role
from ..control.evaluate import EpisodeMetrics
from ..control.registry import BY_NAME as _REG
from ..control.registry import CONTROLLERS as REGISTRY
from ..control.registry import NAMES
from ..envs.sensors import information_class

#: the first validation guideway seed (``configs/seeds.yaml``, role ``validate``): the
#: nominal benchmark's first seed until issue 30, now the held-out guideways of every tool,
#: study, sweep and ``evaluate`` (seed k of a run is ``HELD_OUT_SEED0 + k``); the benchmark
#: itself runs on the sealed test seeds (:func:`sealed_seeds`)
HELD_OUT_SEED0: int = seed_role("validate", "guideway")[0]


#: the seed roles a benchmark run may take (``configs/seeds.yaml``): ``test``, the sealed
#: seeds of ``capsule-gym benchmark``; ``validate``, for any other run of the benchmark's
#: machinery (a tool's, a study's, a check's)
BENCHMARK_ROLES: tuple[str, ...] = ("test", "validate")


def sealed_seeds(kind: str, role: str = "test") -> list[int]:
    """The benchmark's seeds of ``kind``: ``guideway`` for the nominal scenarios (a run takes
    the first ``--seeds`` of them), ``vehicles`` for the draws of the ``robust`` scenario.
    ``role`` ``test`` (the default): the sealed test seeds, which no code but the benchmark
    reads (tests/repo/test_seed_roles.py fails if any other names them); ``validate``: the
    validation seeds, for runs that are not the benchmark's verdict."""
    if role not in BENCHMARK_ROLES:
        raise ConfigError(f"seeds_role: {role!r} is not allowed; allowed values: "
                          + ", ".join(BENCHMARK_ROLES))
    return seed_role(role, kind)


#: the controllers compared (:data:`capsule_gym.control.registry.CONTROLLERS`)
CONTROLLERS: tuple[str, ...] = NAMES
#: the classical controllers whose weights were tuned against vehicle variation
#: (``configs/controllers.yaml``): their question is the varied vehicles', which the
#: ``robust`` scenario asks
VARIATION_TUNED: tuple[str, ...] = ("robust_lqr", "robust_lqg", "robust_preview_lqg")
#: the privileged references (the registry's ``privileged``: told each vehicle's draw,
#: the known-vehicle LQG): their question is the varied vehicles' too, and on the nominal
#: vehicle they are the nominal design (``known_lqg`` is ``lqg``)
PRIVILEGED: tuple[str, ...] = tuple(c.name for c in REGISTRY if c.privileged)
#: the slow rows, opt-in (named with ``--controllers``, or ``--controllers all``): the MPC
#: solves a QP per vehicle per step, and a cell of it takes 4-22 times its LQG's CPU
#: (docs/experiments.md, "MPC under the limits"): the four would take a default run past
#: its 3 minutes
OPT_IN: tuple[str, ...] = ("mpc", "robust_mpc", "preview_mpc", "robust_preview_mpc")
#: what a run of the nominal-vehicle scenarios runs by default: every controller but
#: :data:`VARIATION_TUNED`, :data:`PRIVILEGED` and :data:`OPT_IN`, so that the full-state
#: rows stand beside the sensor-based ones that a vehicle could run
#: (:func:`default_controllers`; the CLI's ``--full`` runs all but :data:`OPT_IN`)
DEFAULT_CONTROLLERS: tuple[str, ...] = tuple(c for c in CONTROLLERS
                                             if c not in VARIATION_TUNED + PRIVILEGED + OPT_IN)


def row_class(name: str, observation: str | None = None) -> str:
    """The information class of the benchmark row ``name``: passive reads nothing
    (``sensors``, the least); a registry row flagged ``privileged`` is privileged; else the
    class of ``observation`` (what the row runs on, e.g. a policy's ``meta.json``), by
    default the registry's observation. A row whose observation is not known (a learned
    row before its policy is read) is ``privileged``, the conservative guess."""
    spec = _REG.get(name)
    if spec is not None and spec.control == "passive":
        return "sensors"
    if spec is not None and spec.privileged:
        return "privileged"
    obs = observation if observation is not None else (spec.observation if spec else None)
    return "privileged" if obs is None else information_class(obs)


def is_learned(name: str) -> bool:
    """Whether the row ``name`` is a trained policy (a registry row without a class, or a
    user's ``--policy`` row, which is always one)."""
    spec = _REG.get(name)
    return True if spec is None else spec.learned


#: registry rows that read what no vehicle has (:func:`row_class` ``privileged``; the
#: shipped learned rows without a fixed observation, ``policy`` and ``policy_preview``,
#: read ``full`` / ``full_preview``, policies/*/meta.json)
ORACLE: frozenset[str] = frozenset(c.name for c in REGISTRY if row_class(c.name) == "privileged")


def controller_label(name: str, cls: str | None = None) -> str:
    """The row's name in the benchmark's tables and plots, `` (privileged)`` appended when
    its class (``cls``, default :func:`row_class`) is privileged."""
    return f"{name} (privileged)" if (cls or row_class(name)) == "privileged" else name


@dataclass(frozen=True)
class Scenario:
    """A benchmark scenario: guideway preset and the speeds it runs at."""

    name: str
    irregularity: str
    speeds_kmh: tuple[float, ...] | None  # None: the benchmark's ``speeds``
    about: str
    variation: str = "none"  # the vehicle variation preset (configs/variation.yaml)
    seeds: str | None = None  # its sealed vehicle draws (:func:`sealed_seeds`); None: guideways
    parts: tuple[str, ...] = ()  # a group of scenarios (:data:`SCENARIO_PARTS`), run as them


#: ``rough``: German low interference over its full band, the roughest standard spectrum a
#: passive capsule survives (German high interference and FRA 4 / 5 end passive runs: the
#: magnet gaps pass their limit), where the skyhook's and the LQR's forces pass the
#: actuators' limit (measured: docs/experiments.md, "the rough benchmark scenario").
SCENARIOS: dict[str, Scenario] = {
    "paper": Scenario("paper", "paper", None, "the guideway calibrated to the paper"),
    "rough": Scenario("rough", "german-low", (600.0,),
                      "German high-speed spectrum, low interference, full band 1.5-305 m"),
    "robust": Scenario("robust", "paper", (600.0,), "sealed realistic vehicle draws on "
                       "`paper` and `rough`", "realistic", "vehicles",
                       ("robust_paper", "robust_rough")),
}
#: the parts of a scenario group (``robust``): each a guideway with the group's vehicles
SCENARIO_PARTS: dict[str, Scenario] = {
    "robust_paper": Scenario("robust_paper", "paper", (600.0,), "sealed realistic "
                             "vehicle draws, the paper's guideway", "realistic",
                             "vehicles"),
    "robust_rough": Scenario("robust_rough", "german-low", (600.0,), "sealed realistic "
                             "vehicle draws, German low interference", "realistic",
                             "vehicles"),
}
#: the scenarios of a default run (``robust`` is opt-in)
DEFAULT_SCENARIOS: tuple[str, ...] = ("paper", "rough")


def default_controllers(scenarios: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """The controllers run when none are named: every one but :data:`OPT_IN` when a
    scenario of ``scenarios`` varies the vehicle (``robust``), else
    :data:`DEFAULT_CONTROLLERS`."""
    varied = any(scenario(sc).variation != "none" or scenario(sc).parts for sc in scenarios)
    return (tuple(c for c in CONTROLLERS if c not in OPT_IN) if varied
            else DEFAULT_CONTROLLERS)


def scenario(name: str) -> Scenario:
    """The scenario (or scenario part) ``name``."""
    return SCENARIOS[name] if name in SCENARIOS else SCENARIO_PARTS[name]


def cell_env_kwargs(design: str, speed_kmh: float, irregularity: str = "paper",
                    variation: str = "none", duration_s: float | None = None,
                    coil_ripple: bool = True, config: Mapping[str, Any] | None = None
                    ) -> dict[str, Any]:
    """The env arguments of a benchmark cell, on which every controller of the cell runs
    (a policy with its own observation and actuator settings on top): the design, speed
    (km/h), guideway preset, vehicle variation preset (``none``: the nominal vehicle),
    episode length in s (None: the env's, ``configs/env.yaml``), coil ripple and config
    overrides. ``capsule-gym evaluate`` runs on the same arguments, so its numbers are the
    benchmark row's for the same seeds."""
    from ..envs.settings import env_default

    return {"design": design, "speed_kmh": float(speed_kmh),
            "duration_s": float(env_default("duration_s")) if duration_s is None
            else duration_s, "coil_ripple": coil_ripple, "irregularity": irregularity,
            "variation": variation, **({} if config is None else {"config": dict(config)})}
METRICS: tuple[str, ...] = (
    "rms_acc_vertical", "rms_acc_lateral", "iso_acc_vertical", "iso_acc_lateral",
    "sperling_vertical", "sperling_lateral", "peak_force_kN", "stroke_use",
)
#: CSV column (unit in the name) and the factor from the metric's SI value, per metric
CSV_UNITS: dict[str, tuple[str, float]] = {
    "rms_acc_vertical": ("rms_vertical_mm_s2", 1e3),
    "rms_acc_lateral": ("rms_lateral_mm_s2", 1e3),
    "iso_acc_vertical": ("iso_wk_vertical_mm_s2", 1e3),
    "iso_acc_lateral": ("iso_wd_lateral_mm_s2", 1e3),
    "sperling_vertical": ("sperling_wz_vertical", 1.0),
    "sperling_lateral": ("sperling_wz_lateral", 1.0),
    "peak_force_kN": ("peak_force_kN", 1.0),
    "stroke_use": ("stroke_use_of_limit", 1.0),
}
CSV_COLUMNS: tuple[str, ...] = ("scenario", "controller", "information_class", "learned",
                                "policy_run", "design", "speed_kmh", "seed",
                                *(CSV_UNITS[m][0] for m in METRICS), "terminated",
                                "termination_reason", "episode_reward", "steps")


@dataclass(frozen=True)
class Row:
    """One benchmark episode: the controller, design, speed and scenario it ran in, and
    its metrics.

    Attributes
    ----------
    controller : str
        The controller's name (:data:`CONTROLLERS`).
    design : str
        The design (A, B, C).
    speed_kmh : float
        The speed (km/h).
    m : EpisodeMetrics
        The episode's metrics (SI).
    scenario : str
        The benchmark scenario's name.
    information_class : str or None
        The row's information class (:data:`INFORMATION_CLASSES`); None: the registry's
        (:func:`row_class`).
    learned : bool or None
        Whether the row is a trained policy; None: the registry's (:func:`is_learned`).
    policy_run : str
        A learned row's training run beyond its first (a further ``--policy`` folder, or a
        shipped ``<folder>_seed<k>``); empty for the row itself.
    """

    controller: str
    design: str
    speed_kmh: float
    m: EpisodeMetrics
    scenario: str = "paper"
    information_class: str | None = None
    learned: bool | None = None
    policy_run: str = ""

    def as_csv(self) -> dict[str, Any]:
        """The episode as one row of the benchmark's CSV.

        Returns
        -------
        dict
            Column (:data:`CSV_COLUMNS`) to value, the metrics in the CSV's units
            (:data:`CSV_UNITS`: mm/s^2 for the accelerations).
        """
        d = self.m.as_dict()
        return {"scenario": self.scenario, "controller": self.controller,
                "information_class": self.information_class or row_class(self.controller),
                "learned": is_learned(self.controller) if self.learned is None
                else self.learned, "policy_run": self.policy_run, "design": self.design,
                "speed_kmh": self.speed_kmh, "seed": d["seed"],
                **{CSV_UNITS[k][0]: d[k] * CSV_UNITS[k][1] for k in METRICS},
                **{k: d[k] for k in ("terminated", "termination_reason", "episode_reward",
                                     "steps")}}
