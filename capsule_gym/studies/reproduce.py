"""Reproduce the paper's Section 6 (Figs. 18-25) and judge its claims C1-C8.

:func:`run_reproduction` runs the nine passive cases (designs A, B, C at 300, 600 and
900 km/h) in one batched core call, draws the model's versions of Figs. 18-25, and writes
``summary.json`` and ``report.md``: the settings, the force tables against the paper's
Tables 2 and 3, the modal table, the RMS/peak table and the verdict of every claim with
its measured numbers (:mod:`capsule_gym.studies.claims`). The claims are also judged on
seeds 0-9 (each check's pass count), every miss gets its class and computation
(:mod:`capsule_gym.studies.diagnosis`), and the paper's reading of the secondary heights
and the force law runs beside ours (:mod:`capsule_gym.studies.explained`).

The figures are drawn by :mod:`capsule_gym.studies.figures`.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..envs.settings import env_default
from ..io import jsonable, write_atomic
from ..physics.guideway import resolve_irregularity
from ..physics.linear import Mode, modes
from ..physics.model import equilibrium, liftoff_speed_kmh
from ..physics.params import ModelConfig, load_model_config
from .claims import evaluate_claims
from .diagnosis import reasons
from .explained import (
    SEEDS,
    VARIANTS,
    Variant,
    check_key,
    choices_section,
    misses_section,
    pass_counts,
    readings_section,
    seed_totals,
    seeds_section,
    summary_section,
)
from .figures import draw_figures, rms_tables
from .markdown import g, md_table
from .readings import (
    DESIGNS,
    PERIOD_RECORD_S,
    PERIOD_SPEED_KMH,
    SLOW_RECORD_S,
    SLOW_SPEED_KMH,
    SPEEDS_KMH,
)
from .reference import Row, compare_forces
from .simulate import SUMMARY_KEYS, RunSpec, SimResult, simulate_many
from .verdicts import BASES, REPEAT, ClaimVerdict, tally

#: Speed at which the modal table is reported (the middle of the paper's range).
MODES_SPEED_KMH = 600
Progress = Callable[[str], object] | None


# ---- report -------------------------------------------------------------------------------


def _force_section(rows: Sequence[Row]) -> list[str]:
    def line(r: Row, label: str) -> list[str]:
        mark = " (†)" if r.note else ""
        return [r.design, label + mark, f"{r.paper:.4g}", f"{r.model:.4g}",
                f"{100 * r.rel_error:+.1f} %", r.note]

    head = ["design", "quantity", "paper", "model", "rel. error", "note"]
    t2 = [line(r, r.quantity.replace("levitation_force_kN@", "F_z (kN) at "))
          for r in rows if r.quantity.startswith("levitation_force_kN@")]
    t3 = [line(r, r.quantity) for r in rows
          if r.quantity.startswith(("levitation_mean", "levitation_ripple", "guidance_"))]
    eq3 = [line(r, r.quantity) for r in rows if r.quantity == "ripple_period_ms"]
    out = ["## Forces: paper Tables 2 and 3 against the model", "",
           "Traveling body at 500 km/h (Table 2: y = 0; Table 3: balance height, y = 0 for "
           "levitation and y = 0.02 m for guidance). (†) marks a known inconsistency of the "
           "source; see its note.", "", "### Table 2: levitation force", ""]
    out += md_table(head, t2)
    out += ["### Table 3: mean and 0-peak ripple (kN)", ""]
    out += md_table(head, t3)
    out += ["### Eq. (3): ripple period tau_l / v at 500 km/h", ""]
    out += md_table(head, eq3)
    return out


def _modes_section(mode_tab: Mapping[str, Sequence[Mode]],
                   heights: Mapping[str, Mapping[int, float]],
                   liftoff: Mapping[str, float]) -> list[str]:
    out = [f"## Modes at {MODES_SPEED_KMH} km/h, running height and lift-off speed", "",
           "Linearised about the ripple-averaged equilibrium (`capsule_gym.physics.linear.modes`); "
           "frequency is |lambda| / 2 pi, damping ratio -Re(lambda) / |lambda|, dominant DOF "
           "by kinetic energy.", ""]
    n = max(len(m) for m in mode_tab.values())
    head = ["#"] + [f"{d}: {c}" for d in DESIGNS for c in ("f (Hz)", "zeta", "DOF")]
    rows = []
    for k in range(n):
        row = [str(k + 1)]
        for d in DESIGNS:
            ms = mode_tab[d]
            row += ([f"{ms[k].frequency_hz:.3f}", f"{ms[k].damping_ratio:.3f}",
                     ms[k].dominant_dof] if k < len(ms) else ["", "", ""])
        rows.append(row)
    out += md_table(head, rows)
    head = ["design", "lift-off speed (km/h)"] + [f"z_abs at {s} km/h (mm)" for s in SPEEDS_KMH]
    rows = [[d, g(liftoff[d], 4)] + [f"{heights[d][s]:.2f}" for s in SPEEDS_KMH]
            for d in DESIGNS]
    out += ["Equilibrium running height (magnet below the coil null-flux centre) and lift-off "
            "speed (no levitated equilibrium below it):", ""]
    out += md_table(head, rows)
    return out


_SHORT = {
    "bogie_front_vertical_mm": "front z (mm)", "bogie_rear_vertical_mm": "rear z (mm)",
    "bogie_front_lateral_mm": "front y (mm)", "bogie_rear_lateral_mm": "rear y (mm)",
    "carbody_vertical_acc_mm_s2": "body z acc (mm/s^2)",
    "carbody_lateral_acc_mm_s2": "body y acc (mm/s^2)",
}


def _runs_section(cases: Mapping[tuple[str, int], SimResult]) -> list[str]:
    keys = list(SUMMARY_KEYS)
    out = ["## RMS and peak of the nine runs", "",
           "Bogie displacement from the running height; carbody acceleration at its centre. "
           "Peak is max |x| over the record.", ""]
    for stat in ("rms", "peak"):
        head = ["design", "speed (km/h)"] + [_SHORT.get(k, k) for k in keys]
        rows = [[d, str(s)] + [f"{cases[(d, s)].summary[stat][k]:.3f}" for k in keys]
                for d in DESIGNS for s in SPEEDS_KMH]
        out += [f"### {stat.upper()}", ""] + md_table(head, rows)
    return out


_BASIS_WORDS = {
    "prediction": "predicted by the model",
    "calibrated": "calibrated, not predicted (the guideway amplitude was fitted to it)",
    "construction": "holds by construction (the bogie spacing was derived from it)",
    "repeat": "repeats another claim's check (counted once, under that claim)",
}


def _claims_section(verdicts: Sequence[ClaimVerdict], counts_over_seeds: Mapping[str, int],
                    n_seeds: int) -> list[str]:
    def frac(cs: Sequence[Any]) -> str:
        return f"{sum(c.passed for c in cs)}/{len(cs)}"

    out = ["## The paper's claims (seed 0 in detail)", "",
           "Tolerances and how they read the paper's words: `capsule_gym/studies/readings.py` "
           "(module constants; the table of thresholds above). Each check has a basis: only "
           f"predictions test the model. *Seeds passed* counts the {n_seeds} seeds.", ""]
    rows = []
    for v in verdicts:
        row = [v.claim, v.verdict, frac(v.checks)]
        row += [frac([c for c in v.checks if c.basis == b]) for b in BASES]
        rows.append(row)
    counts = tally(verdicts)
    rows.append(["all", f"{counts['claims'][0]}/{counts['claims'][1]} hold",
                 "/".join(map(str, counts["all"]))]
                + ["/".join(map(str, counts[b])) for b in BASES])
    out += md_table(["claim", "verdict", "checks passed"] + list(BASES), rows)
    uniq = counts["unique"]
    out += [f"Checks passed: {counts['all'][0]} of {counts['all'][1]} as listed; "
            f"{uniq[0]} of {uniq[1]} counting each measured comparison once (C8's "
            f"{counts[REPEAT][1]} checks repeat C5's and C7's); predictions "
            f"{counts['prediction'][0]} of {counts['prediction'][1]}, calibrated "
            f"{counts['calibrated'][0]} of {counts['calibrated'][1]}, by construction "
            f"{counts['construction'][0]} of {counts['construction'][1]}.", "",
            "Bases: " + "; ".join(f"*{k}*: {w}" for k, w in _BASIS_WORDS.items()) + ".", ""]
    for v in verdicts:
        out += [f"### {v.claim}: {v.verdict}", "", f"*Paper:* {v.statement}", "",
                f"*Verdict:* **{v.verdict}**. {v.explanation}", ""]
        out += md_table(["check", "measured", "criterion", "basis", "result", "seeds passed",
                         "detail"],
                        [[c.name, g(c.value), c.criterion, c.basis,
                          "pass" if c.passed else "FAIL",
                          f"{counts_over_seeds[check_key(v.claim, c.name)]}/{n_seeds}",
                          c.detail] for c in v.checks])
    return out


def _report(settings: Mapping[str, Any], rows: Sequence[Row],
            mode_tab: Mapping[str, Sequence[Mode]], heights: Mapping[str, Mapping[int, float]],
            liftoff: Mapping[str, float], cases: Mapping[tuple[str, int], SimResult],
            verdicts: Sequence[ClaimVerdict], figures: Mapping[str, Path],
            explanations: Sequence[str], counts_over_seeds: Mapping[str, int],
            n_seeds: int) -> str:
    irr = settings["irregularity_spec"]
    lines = ["# capsule-gym: reproduction of the paper's Section 6 (Figs. 18-25)", "",
             "## Settings", "",
             f"- duration: {settings['duration_s']:g} s per run (recorded at "
             f"{settings['output_hz']:g} Hz)",
             f"- seed: {settings['seed']}",
             f"- irregularity: `{settings['irregularity']}` -> "
             + ", ".join(f"{k}={v}" for k, v in irr.items() if k != "source"),
             f"  (source: {irr.get('source', '')})",
             f"- force law: `{settings['force_law']}`; coil ripple: {settings['coil_ripple']}",
             "- integrator steps (s): "
             + ", ".join(f"{d}@{s}: {dt:.3g}" for (d, s), dt in settings["integrator_dt_s"]),
             f"- bogie spacing: {settings['bogie_spacing_m']:g} m",
             f"- roll gravity (pendulum term): {settings['roll_gravity']}",
             f"- C6 slow-oscillation check: {SLOW_SPEED_KMH} km/h records of "
             f"{settings['slow_duration_s']:g} s; C6 period check: {PERIOD_SPEED_KMH} km/h "
             f"records of {settings['period_duration_s']:g} s (6 more runs, same seed and "
             "guideway)",
             f"- seeds of the pass counts: {', '.join(map(str, settings['seeds']))} "
             f"({settings['seeds_s']:.1f} s for the other seeds and "
             f"{settings['variants_s']:.1f} s for the variants)",
             f"- config overrides: `{json.dumps(settings['config'], default=str)}`",
             f"- simulation wall time of the figures' seed: {settings['simulate_s']:.2f} s "
             "(15 runs, one batched call)", ""]
    lines += _force_section(rows)
    lines += _modes_section(mode_tab, heights, liftoff)
    lines += _runs_section(cases)
    lines += ["## Figures", ""]
    captions = {
        "fig18": "bogie displacement, 300 km/h", "fig19": "bogie displacement, 600 km/h",
        "fig20": "bogie displacement, 900 km/h", "fig21": "RMS bogie displacement vs speed",
        "fig22": "carbody acceleration, 300 km/h", "fig23": "carbody acceleration, 600 km/h",
        "fig24": "carbody acceleration, 900 km/h", "fig25": "RMS carbody acceleration vs speed",
    }
    for k, p in figures.items():
        lines += [f"![Fig. {k[3:]}: {captions[k]}]({p.name})", ""]
    lines += list(explanations)
    lines += _claims_section(verdicts, counts_over_seeds, n_seeds)
    return "\n".join(lines) + "\n"


# ---- entry point --------------------------------------------------------------------------


@dataclass(frozen=True)
class Runs:
    """The runs the claims are judged on: the nine Section 6 cases and the long records.

    ``cases``: ``(design, speed_kmh) -> SimResult`` (the figures' runs); ``slow``:
    ``design -> SimResult`` at SLOW_SPEED_KMH, SLOW_RECORD_S long (C6's slow oscillation);
    ``period``: ``design -> SimResult`` at PERIOD_SPEED_KMH, PERIOD_RECORD_S long (C6's
    period comparison). All on one seed and guideway.
    """

    cases: dict[tuple[str, int], SimResult]
    slow: dict[str, SimResult]
    period: dict[str, SimResult]


def run_cases(duration_s: float | None = None, seed: int = 0,
              irregularity: str | Mapping[str, Any] = "paper",
              config: Mapping[str, Any] | None = None,
              slow_duration_s: float = SLOW_RECORD_S,
              period_duration_s: float = PERIOD_RECORD_S) -> Runs:
    """The nine Section 6 runs and the six long records, in one batched core call."""
    if duration_s is None:  # the env's run length (configs/env.yaml, arguments)
        duration_s = float(env_default("duration_s"))
    specs = [RunSpec(d, float(s), duration_s, seed, irregularity, config)
             for d in DESIGNS for s in SPEEDS_KMH]
    specs += [RunSpec(d, float(SLOW_SPEED_KMH), slow_duration_s, seed, irregularity, config)
              for d in DESIGNS]
    specs += [RunSpec(d, float(PERIOD_SPEED_KMH), period_duration_s, seed, irregularity,
                      config) for d in DESIGNS]
    results = simulate_many(specs)
    n, m = len(DESIGNS) * len(SPEEDS_KMH), len(DESIGNS)
    cases = {(r.design, int(r.speed_kmh)): res
             for r, res in zip(specs[:n], results[:n], strict=True)}
    slow = {r.design: res for r, res in zip(specs[n:n + m], results[n:n + m], strict=True)}
    period = {r.design: res for r, res in zip(specs[n + m:], results[n + m:], strict=True)}
    return Runs(cases, slow, period)


def judge(duration_s: float | None = None, seed: int = 0,
          irregularity: str | Mapping[str, Any] = "paper",
          config: Mapping[str, Any] | None = None,
          slow_duration_s: float = SLOW_RECORD_S,
          period_duration_s: float = PERIOD_RECORD_S) -> list[ClaimVerdict]:
    """The claims' verdicts of one guideway realisation (no files, no figures)."""
    runs = run_cases(duration_s, seed, irregularity, config, slow_duration_s,
                     period_duration_s)
    spacing = load_model_config(DESIGNS[0], config).vehicle.bogie_spacing_m
    return evaluate_claims(runs.cases, spacing, runs.slow, runs.period)


def run_reproduction(out: Path, duration_s: float | None = None, seed: int = 0,
                     irregularity: str | Mapping[str, Any] = "paper",
                     config: Mapping[str, Any] | None = None,
                     progress: Progress = print,
                     slow_duration_s: float = SLOW_RECORD_S,
                     period_duration_s: float = PERIOD_RECORD_S,
                     seeds: Sequence[int] = SEEDS, variants: bool = True) -> dict[str, Any]:
    """Run the nine Section 6 cases, draw Figs. 18-25, write ``summary.json`` and ``report.md``.

    The defaults (seeds 0-9 and the variants) are what ``results/reproduction/`` was made
    with; ``seeds=(seed,)`` and ``variants=False`` give the one-seed report in a fraction of
    the time.

    Parameters
    ----------
    out : Path
        Output folder (created). Every file is written atomically.
    duration_s : float
        Simulated time per run (s). The paper's figures span about 30 s; C6's slow
        oscillation is judged after 10 s, so shorter runs can only fail that check.
    seed : int
        Seed of the guideway realisation (the same seed for all nine runs).
    irregularity : str or mapping
        Irregularity preset or spec (:func:`capsule_gym.physics.guideway.resolve_irregularity`).
    config : mapping, optional
        Model config overrides, applied to all three designs.
    progress : callable, optional
        Called with one-line status messages; ``None`` for silence.
    slow_duration_s : float
        Length of the three extra 900 km/h runs C6's slow-oscillation check is judged on
        (:data:`~capsule_gym.studies.readings.SLOW_RECORD_S`).
    period_duration_s : float
        Length of the three extra 300 km/h runs C6's period check is judged on
        (:data:`~capsule_gym.studies.readings.PERIOD_RECORD_S`).
    seeds : sequence of int
        Seeds whose claim verdicts are counted (each check's passes over them); ``seed``
        is judged in any case and is the one drawn and detailed.
    variants : bool
        Also judge the claims over ``seeds`` with the paper's reading of the secondary
        heights and the force law (:data:`~capsule_gym.studies.explained.VARIANTS`);
        only without ``config`` overrides.

    Returns
    -------
    dict
        ``out``, ``report``, ``summary`` (paths), ``figures`` (name -> path),
        ``claims`` (list of :class:`~capsule_gym.studies.verdicts.ClaimVerdict`), ``verdicts``
        (claim -> "holds" / "does not hold"), ``holds`` (claim -> bool) and
        ``wall_time_s``.
    """
    t_start = time.perf_counter()

    def say(msg: str) -> None:
        if progress is not None:
            progress(msg)

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    spec = resolve_irregularity(irregularity)  # fail on a bad preset before simulating
    cfgs: dict[str, ModelConfig] = {d: load_model_config(d, config) for d in DESIGNS}
    if duration_s is None:
        duration_s = float(env_default("duration_s"))
    say(f"reproduce: simulating 9 runs of {duration_s:g} s, 3 of {slow_duration_s:g} s at "
        f"{SLOW_SPEED_KMH} km/h and 3 of {period_duration_s:g} s at {PERIOD_SPEED_KMH} km/h "
        f"(irregularity {irregularity!r}, seed {seed})")
    if any(not isinstance(x, int) or isinstance(x, bool) or x < 0 for x in seeds):
        raise ValueError(f"seeds: must be non-negative integers, got {list(seeds)!r}")
    t0 = time.perf_counter()
    runs = run_cases(duration_s, seed, irregularity, config, slow_duration_s,
                     period_duration_s)
    cases = runs.cases
    t_sim = time.perf_counter() - t0
    results = list(cases.values())
    say(f"reproduce: simulated in {t_sim:.2f} s; judging claims")

    spacing = cfgs[DESIGNS[0]].vehicle.bogie_spacing_m
    verdicts = evaluate_claims(cases, spacing, runs.slow, runs.period)

    def over_seeds(var: Variant) -> dict[int, list[ClaimVerdict]]:
        irr = var.irregularity(irregularity) if isinstance(irregularity, str) else irregularity
        return {s: judge(duration_s, s, irr, var.config, slow_duration_s, period_duration_s)
                for s in seeds}

    t0 = time.perf_counter()
    say(f"reproduce: judging seeds {list(seeds)}")
    per_seed: dict[int, list[ClaimVerdict]] = {seed: verdicts}
    per_seed.update({s: judge(duration_s, s, irregularity, config, slow_duration_s,
                              period_duration_s) for s in seeds if s != seed})
    t_seeds = time.perf_counter() - t0
    t0 = time.perf_counter()
    per_variant: dict[str, dict[int, list[ClaimVerdict]]] = {}
    variant_modes: dict[str, dict[int, list[Mode]]] = {}
    for var in VARIANTS:
        if var.config is not None and (not variants or config is not None
                                       or (var.guideway and not isinstance(irregularity, str))):
            continue
        say(f"reproduce: variant {var.name!r}")
        per_variant[var.name] = (
            {s: per_seed[s] for s in seeds} if var.config is None else over_seeds(var))
        cfg_a = load_model_config("A", var.config if var.config is not None else config)
        variant_modes[var.name] = {s: modes(cfg_a, s) for s in (300, 900)}
    t_var = time.perf_counter() - t0
    all_modes = {(d, s): modes(cfgs[d], s) for d in DESIGNS for s in SPEEDS_KMH}
    heights0 = load_model_config("A", VARIANTS[1].config)
    why = reasons(spec, cfgs, all_modes, {s: modes(heights0, s) for s in (300, 900)})
    counted = {s: per_seed[s] for s in seeds} if seeds else {seed: verdicts}
    explanations = (summary_section(counted, why) + readings_section() + seeds_section(counted)
                    + misses_section(counted, why))
    if per_variant and any(v.config is not None for v in VARIANTS if v.name in per_variant):
        explanations += choices_section(variant_modes, per_variant)

    say("reproduce: drawing figures")
    t0 = time.perf_counter()
    figures = draw_figures(cases, out)
    t_fig = time.perf_counter() - t0

    rows = compare_forces()
    mode_tab = {d: modes(cfgs[d], MODES_SPEED_KMH) for d in DESIGNS}
    heights = {d: {s: 1e3 * equilibrium(cfgs[d], s).z_abs_m for s in SPEEDS_KMH}
               for d in DESIGNS}
    liftoff = {d: liftoff_speed_kmh(cfgs[d]) for d in DESIGNS}

    first = results[0].summary
    laws = sorted({str(r.summary["force_law"]) for r in results})
    ripples = sorted({bool(r.summary["coil_ripple"]) for r in results})
    settings: dict[str, Any] = {
        "duration_s": float(first["duration_s"]), "seed": int(seed),
        "irregularity": irregularity if isinstance(irregularity, str) else dict(irregularity),
        "irregularity_spec": dataclasses.asdict(spec),
        "force_law": ", ".join(laws), "coil_ripple": ", ".join(map(str, ripples)),
        "output_hz": float(cfgs[DESIGNS[0]].simulation.output_hz),
        "integrator_dt_s": [((d, s), float(cases[(d, s)].summary["integrator_dt_s"]))
                            for d in DESIGNS for s in SPEEDS_KMH],
        "bogie_spacing_m": float(spacing),
        "roll_gravity": bool(cfgs[DESIGNS[0]].simulation.roll_gravity),
        "slow_duration_s": float(slow_duration_s),
        "period_duration_s": float(period_duration_s),
        "seeds": [int(x) for x in counted], "seeds_s": t_seeds, "variants_s": t_var,
        "config": (None if config is None else
                   jsonable(config) if isinstance(config, Mapping) else str(config)),
        "simulate_s": t_sim, "figures_s": t_fig,
    }

    report_path = out / "report.md"
    summary_path = out / "summary.json"
    counts_over_seeds = pass_counts(counted)
    write_atomic(report_path, _report(settings, rows, mode_tab, heights, liftoff, cases,
                                      verdicts, figures, explanations, counts_over_seeds,
                                      len(counted)))
    bogie_rms, body_rms = rms_tables(cases)
    wall = time.perf_counter() - t_start
    data = {
        "settings": {**settings,
                     "integrator_dt_s": [{"design": d, "speed_kmh": s, "dt_s": dt}
                                         for (d, s), dt in settings["integrator_dt_s"]]},
        "cases": [{"design": d, "speed_kmh": s, "summary": cases[(d, s)].summary}
                  for d in DESIGNS for s in SPEEDS_KMH],
        "bogie_rms_front_and_rear_mm": bogie_rms,
        "carbody_acc_rms_mm_s2": body_rms,
        "claims": [v.as_dict() for v in verdicts],
        "check_passes_over_seeds": {"seeds": [int(x) for x in counted],
                                    "passes": counts_over_seeds},
        "checks_passed_per_seed": {str(k): t for k, t in seed_totals(counted).items()},
        "variants": {nm: {"checks_passed_per_seed": {str(k): t for k, t in
                                                     seed_totals(ps).items()},
                          "config": next(v.config for v in VARIANTS if v.name == nm),
                          "guideway": next(v.guideway for v in VARIANTS if v.name == nm)}
                     for nm, ps in per_variant.items()},
        "miss_reasons": {k: {"class": r.kind, "text": r.text} for k, r in why.items()},
        "check_counts": {k: {"passed": p, "total": n} for k, (p, n) in tally(verdicts).items()},
        "forces": [r.as_dict() for r in rows],
        f"modes_{MODES_SPEED_KMH}kmh": {d: [m.as_dict() for m in mode_tab[d]]
                                        for d in DESIGNS},
        "equilibrium": {d: {"liftoff_speed_kmh": liftoff[d],
                            "running_height_mm": {str(s): heights[d][s] for s in SPEEDS_KMH}}
                        for d in DESIGNS},
        "figures": {k: p.name for k, p in figures.items()},
        "wall_time_s": wall,
    }
    write_atomic(summary_path, json.dumps(jsonable(data), indent=2) + "\n")
    held = [v.claim for v in verdicts if v.holds]
    counts = tally(verdicts)
    say(f"reproduce: wrote {report_path} in {wall:.1f} s; claims holding: "
        f"{', '.join(held) if held else 'none'}; checks passed {counts['all'][0]}/"
        f"{counts['all'][1]} (predictions {counts['prediction'][0]}/"
        f"{counts['prediction'][1]})")
    return {
        "out": out, "report": report_path, "summary": summary_path, "figures": figures,
        "claims": verdicts, "verdicts": {v.claim: v.verdict for v in verdicts},
        "holds": {v.claim: v.holds for v in verdicts}, "wall_time_s": wall,
    }
