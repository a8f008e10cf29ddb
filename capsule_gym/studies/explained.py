"""The reproduction report's explanations: passes over seeds, a reason for every miss, and
what our unpublished choices do to the modes and the claims.

A claim check judged on one guideway realisation says little where the realisation
decides; :func:`pass_counts` counts each check's passes over :data:`SEEDS`. Every check
that fails on some seed gets its class and computation from
:mod:`capsule_gym.studies.diagnosis`. :data:`VARIANTS` run the same claims with the
paper's reading of the two choices that matter (secondary heights, force law).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..physics.linear import Mode
from .diagnosis import CLASSES, Reason, family
from .markdown import g, md_table
from .readings import READINGS
from .verdicts import BASES, PREDICTION, ClaimVerdict

#: Seeds the claims table counts passes over (the committed results/reproduction/ used
#: these: ``capsule-gym reproduce`` runs all of them by default).
SEEDS: tuple[int, ...] = tuple(range(10))

PerSeed = Mapping[int, Sequence[ClaimVerdict]]


@dataclass(frozen=True)
class Variant:
    """A reading of the unpublished choices: a name, config overrides and what it does."""

    name: str
    config: dict[str, Any] | None
    what: str
    guideway: dict[str, Any] | None = None  # overrides of the irregularity preset

    def irregularity(self, preset: str) -> str | dict[str, Any]:
        """The run's irregularity ``preset`` with this variant's overrides."""
        return preset if self.guideway is None else {"preset": preset, **self.guideway}


_HEIGHTS_0 = {"secondary_height_carbody_m": 0.0, "secondary_height_bogie_m": 0.0}
#: Our configs and the paper's reading of the secondary heights and the force law.
VARIANTS: tuple[Variant, ...] = (
    Variant("ours", None, "shipped configs: secondary heights -1.0 m / +0.3 m, force law "
            "`force` (F = -k(z_abs) z_abs, the running height moves with speed)"),
    Variant("heights 0", {"vehicle": dict(_HEIGHTS_0)},
            "secondary attached at the body centres (Table 10 places no height)"),
    Variant("deviation", {"simulation": {"force_law": "deviation"}},
            "the paper's spring on the deviation from the fixed balance point (Tables 6, 9)"),
    Variant("paper reading", {"vehicle": dict(_HEIGHTS_0),
                              "simulation": {"force_law": "deviation"}},
            "both: heights 0 and the deviation force law"),
    Variant("heights 0, 1 km waves", {"vehicle": dict(_HEIGHTS_0)},
            "heights 0 on the same spectrum extended to 1000 m wavelengths (the standard "
            "band stops at 304.8 m: no input below v / 304.8 m, 0.27 Hz at 300 km/h, above "
            "the carbody's bounce and sway)", {"wavelength_max_m": 1000.0}),
)


def check_key(claim: str, name: str) -> str:
    """The key a check is counted under over seeds (its name is the same on every seed)."""
    return f"{claim}: {name}"


def pass_counts(per_seed: PerSeed) -> dict[str, int]:
    """Seeds on which each check passes, by :func:`check_key`."""
    out: dict[str, int] = {}
    for verdicts in per_seed.values():
        for v in verdicts:
            for c in v.checks:
                k = check_key(v.claim, c.name)
                out[k] = out.get(k, 0) + int(c.passed)
    return out


def value_ranges(per_seed: PerSeed) -> dict[str, tuple[float, float]]:
    """Smallest and largest finite value of each check over the seeds (NaN, NaN if none)."""
    vals: dict[str, list[float]] = {}
    for verdicts in per_seed.values():
        for v in verdicts:
            for c in v.checks:
                vals.setdefault(check_key(v.claim, c.name), []).append(c.value)
    out = {}
    for k, xs in vals.items():
        fin = [x for x in xs if math.isfinite(x)]
        out[k] = (min(fin), max(fin)) if fin else (math.nan, math.nan)
    return out


def seed_totals(per_seed: PerSeed) -> dict[int, int]:
    """Checks passed on each seed."""
    return {s: sum(c.passed for v in vs for c in v.checks) for s, vs in per_seed.items()}


def seeds_section(per_seed: PerSeed) -> list[str]:
    """Pass count of each claim's checks over the seeds, predictions apart."""
    n = len(per_seed)
    first = next(iter(per_seed.values()))
    counts = pass_counts(per_seed)
    totals = seed_totals(per_seed)
    out = [f"## Passes over {n} seeds", "",
           f"Seeds {', '.join(map(str, per_seed))}: each seed is one realisation of the "
           "guideway (the paper's Fig. 16 is one realisation, unpublished). A check's count "
           f"is the seeds (of {n}) on which it passes; the per-check tables below give it "
           "beside the seed-0 value.", ""]
    rows = []
    for v in first:
        row = [v.claim, str(len(v.checks))]
        for b in BASES:
            cs = [c for c in v.checks if c.basis == b]
            row.append(f"{sum(counts[check_key(v.claim, c.name)] for c in cs)}/{n * len(cs)}"
                       if cs else "-")
        held = sum(all(c.passed for c in vs[i].checks)
                   for vs in per_seed.values() for i in [first.index(v)])
        row.append(f"{held}/{n}")
        rows.append(row)
    out += md_table(["claim", "checks"] + [f"{b} (passes x seeds)" for b in BASES]
                    + ["claim holds (seeds)"], rows)
    out += ["Checks passed per seed: "
            + ", ".join(f"seed {s}: {t}" for s, t in totals.items())
            + f" (of {sum(len(v.checks) for v in first)}); predictions per seed: "
            + ", ".join(str(sum(c.passed for v in vs for c in v.checks
                                if c.basis == PREDICTION)) for vs in per_seed.values())
            + f" (of {sum(c.basis == PREDICTION for v in first for c in v.checks)}).", ""]
    return out


def _classify(claim: str, name: str, passes: int, n: int,
              reasons: Mapping[str, Reason]) -> tuple[str, str]:
    """(class, why) of a check that fails on some seed (see :func:`misses_section`)."""
    fam = family(claim, name)
    if fam is not None and fam in reasons and passes == 0:
        return reasons[fam].kind, f"see {fam}"
    if 0 < passes < n:
        why = f"the realisation decides ({passes} of {n} seeds pass)"
        return CLASSES[1], why + (f"; see {fam}" if fam is not None and fam in reasons else "")
    return "unclassed", "no reason computed"


def summary_section(per_seed: PerSeed, reasons: Mapping[str, Reason]) -> list[str]:
    """Claim by claim: does the model reproduce it, on how many seeds, and if not, why."""
    n = len(per_seed)
    first = next(iter(per_seed.values()))
    counts = pass_counts(per_seed)
    rows = []
    for i, v in enumerate(first):
        held = sum(all(c.passed for c in vs[i].checks) for vs in per_seed.values())
        preds = [c for c in v.checks if c.basis == PREDICTION]
        pp = sum(counts[check_key(v.claim, c.name)] for c in preds)
        misses: dict[str, int] = {}
        for c in v.checks:
            k = counts[check_key(v.claim, c.name)]
            if k < n:
                kind, why = _classify(v.claim, c.name, k, n, reasons)
                fam = why.split("see ")[-1] if "see " in why else "realisation"
                label = f"{kind} ({fam})"
                misses[label] = misses.get(label, 0) + 1
        why_text = "; ".join(f"{m} x {k}" for k, m in misses.items()) or "-"
        rows.append([v.claim, "holds" if v.holds else "does not hold", f"{held}/{n}",
                     f"{pp}/{len(preds) * n}" if preds else "-", why_text])
    out = ["## Summary: claim by claim", "",
           f"Seed {next(iter(per_seed))} verdict, the seeds (of {n}) on which the claim holds, "
           "its prediction checks passed summed over the seeds, and the classes of its "
           "misses (checks failing on some seed; families explained under *A reason for "
           "every miss*).", ""]
    out += md_table(["claim", f"verdict (seed {next(iter(per_seed))})", "holds on seeds",
                     "predictions passed",
                     "misses: class (family) x checks"], rows)
    return out


def readings_section() -> list[str]:
    """Every threshold beside the paper's words."""
    out = ["## Thresholds and the paper's words", "",
           "Each threshold of `capsule_gym/studies/readings.py` with the words of the paper's "
           "Section 6 it reads (quoted) and how it reads them.", ""]
    out += md_table(["constant", "value", "paper's words", "reading"],
                    [[r.constant, r.value, f"\"{r.words}\"", r.reading] for r in READINGS])
    return out


def misses_section(per_seed: PerSeed, reasons: Mapping[str, Reason]) -> list[str]:
    """Every check that fails on some seed, with its class and the computation."""
    n = len(per_seed)
    first = next(iter(per_seed.values()))
    counts = pass_counts(per_seed)
    ranges = value_ranges(per_seed)
    out = ["## A reason for every miss", "",
           "Classes: " + "; ".join(f"*{c}*" for c in CLASSES) + ". A check that passes on "
           "some seeds and fails on others is decided by the guideway realisation, which the "
           "paper does not publish.", ""]
    rows, used = [], []
    for v in first:
        for c in v.checks:
            k = counts[check_key(v.claim, c.name)]
            if k == n:
                continue
            kind, why = _classify(v.claim, c.name, k, n, reasons)
            fam = family(v.claim, c.name)
            if fam is not None and fam in reasons and "see " in why:
                used.append(fam)
            lo, hi = ranges[check_key(v.claim, c.name)]
            rows.append([v.claim, c.name, c.criterion, c.basis, f"{k}/{n}",
                         f"{g(lo, 3)} .. {g(hi, 3)}", kind, why])
    out += md_table(["claim", "check", "criterion", "basis", "passes", "value over seeds",
                     "class", "why"], rows)
    fails0 = [(v.claim, c) for v in first for c in v.checks if not c.passed]
    tab = []
    by_key = {(r[0], r[1]): r[6] for r in rows}
    for kind in (*CLASSES, "unclassed"):
        row = [kind]
        for basis in BASES:
            row.append(str(sum(by_key.get((cl, c.name)) == kind and c.basis == basis
                               for cl, c in fails0)))
        tab.append(row)
    out += [f"Misses on seed {next(iter(per_seed))} by class and basis (predictions apart "
            "from calibrated and by-construction checks):", ""]
    out += md_table(["class"] + list(BASES), tab)
    for fam in dict.fromkeys(used):
        out += [f"**{fam}** ({reasons[fam].kind}): {reasons[fam].text}", ""]
    return out


def _mode_row(name: str, ms: Sequence[Mode]) -> list[str]:
    def f(dofs: tuple[str, ...]) -> str:
        fs = [m.frequency_hz for m in ms if m.dominant_dof in dofs]
        return f"{min(fs):.3f}" if fs else ""
    return [name, f(("z_c",)), f(("y_c",)), f(("roll_c",)), f(("z_fb", "z_rb")),
            f(("y_fb", "y_rb"))]


def choices_section(mode_tabs: Mapping[str, Mapping[int, Sequence[Mode]]],
                    per_variant: Mapping[str, PerSeed]) -> list[str]:
    """Modes (design A) and claim passes of each :data:`VARIANTS` entry, side by side."""
    out = ["## Our choices against the paper's reading", "",
           "Two choices the paper does not publish change the modes: the secondary "
           "attachment heights (they couple carbody sway and roll) and the force law "
           "(`force` moves the running height with speed, so the guidance stiffness at the "
           "running height falls with speed; the paper's `deviation` reading keeps the fixed "
           "balance point, where Tables 6 and 9 make it rise). Every command uses the "
           "shipped configs (*ours*): they are the physics the environment trains on; the "
           "other rows are `capsule-gym reproduce --config` overrides and are shown here "
           "only.", ""]
    out += md_table(["variant", "what"], [[v.name, v.what] for v in VARIANTS
                                          if v.name in per_variant])
    out += ["Modes of design A (Hz; lowest of each kind):", ""]
    rows = []
    for v in VARIANTS:
        if v.name not in mode_tabs:
            continue
        for s, ms in mode_tabs[v.name].items():
            rows.append(_mode_row(f"{v.name}, {s} km/h", ms))
    out += md_table(["variant", "bounce z_c", "sway y_c", "roll roll_c", "bogie z",
                     "bogie y"], rows)
    names = [v.name for v in VARIANTS if v.name in per_variant]
    first = next(iter(per_variant[names[0]].values()))
    header = ["claim"] + [f"{nm} (passes x seeds)" for nm in names]
    rows = []
    for i, cv in enumerate(first):
        row = [cv.claim]
        for nm in names:
            ps = per_variant[nm]
            passed = sum(c.passed for vs in ps.values() for c in vs[i].checks)
            row.append(f"{passed}/{len(cv.checks) * len(ps)}")
        rows.append(row)
    row = ["all, seed 0"]
    for nm in names:
        v0 = per_variant[nm][min(per_variant[nm])]
        row.append(f"{sum(c.passed for cv in v0 for c in cv.checks)}/"
                   f"{sum(len(cv.checks) for cv in v0)}")
    rows.append(row)
    out += ["Claim checks passed, summed over the seeds:", ""]
    out += md_table(header, rows)
    counts = {nm: pass_counts(per_variant[nm]) for nm in names}
    diff_rows = []
    for cv in first:
        for c in cv.checks:
            k = check_key(cv.claim, c.name)
            passes = [counts[nm].get(k, 0) for nm in names]
            if len(set(passes)) > 1:
                diff_rows.append([cv.claim, c.name]
                                 + [f"{x}/{len(per_variant[nm])}"
                                    for x, nm in zip(passes, names, strict=True)])
    out += ["Checks whose pass count (seeds) differs between the variants:", ""]
    out += md_table(["claim", "check"] + names, diff_rows)
    period_rows = []
    for nm in names:
        for vs in list(per_variant[nm].values())[:1]:
            for c in vs[5].checks:
                if "dominant period" in c.name:
                    period_rows.append([nm, c.name, g(c.value), c.detail])
    out += ["C6's period comparison on seed 0:", ""]
    out += md_table(["variant", "check", "T_v / T_l", "detail"], period_rows)
    return out
