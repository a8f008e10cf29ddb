"""The benchmark's verdicts from its episodes: per scenario, design and speed each row's
information class, mean and tail RMS with intervals, paired ratios against its rivals, the
share of the known-vehicle gap it closes, and the targets.

Statistics and the rule for ended episodes: :mod:`.benchmark_stats`.

Targets (:func:`targets`), for every learned row L of information class K
(:data:`capsule_gym.envs.sensors.INFORMATION_CLASSES`) in every cell it ran in:

* **L ends no episode**;
* **L beats every rival of class K or less**: every other row of the cell but passive whose
  class holds no more information than K, on the mean RMS (and, on vehicle draws, the tail:
  the mean of the worst 20 % of draws), vertical and lateral, by the rule
  :func:`~.benchmark_stats.beats` (the upper bound of each paired ratio's interval below 1).

A row's class and whether it is learned come from the registry's observation and its
``privileged`` flag, or a policy's ``meta.json`` (:func:`~.benchmark_spec.row_class`), so a
new registry row or ``--policy`` row enters the tables and targets as it is.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..envs.sensors import INFORMATION_CLASSES
from . import benchmark_stats as bs
from .benchmark_spec import (
    CONTROLLERS,
    Row,
    is_learned,
    row_class,
)

#: the rows whose gap the `robust` report measures: from ``robust_lqg`` (the sensor LQG
#: tuned against the variation) to ``known_lqg`` (the LQG designed on each draw's true
#: model: what knowing the vehicle is worth)
GAP_START, GAP_REFERENCE = "robust_lqg", "known_lqg"
AXES: tuple[str, ...] = ("vertical", "lateral")

Cell = tuple[str, str, float]  # controller, design, speed
VStats = dict[Cell, dict[str, Any]]


def rank(cls: str) -> int:
    """The order of an information class (0: the least information)."""
    return INFORMATION_CLASSES.index(cls)


def verdict_stats(rows: Sequence[Row]) -> VStats:
    """Per (controller, design, speed) of one scenario: ``class``, ``learned``, ``n``,
    ``ended``, ``seeds_ended``, per axis the :func:`~.benchmark_stats.summary` over the
    episodes run to the end, and ``_values``: axis -> seed -> RMS (m/s^2) of those
    episodes (for the paired statistics; not written out)."""
    groups: dict[Cell, list[Row]] = {}
    for r in rows:
        groups.setdefault((r.controller, r.design, r.speed_kmh), []).append(r)
    out: VStats = {}
    for key, rs in groups.items():
        first = rs[0]
        ran = [r.m for r in rs if not r.m.terminated]
        e: dict[str, Any] = {
            "class": first.information_class or row_class(first.controller),
            "learned": is_learned(first.controller) if first.learned is None
            else first.learned,
            "n": len(rs), "ended": len(rs) - len(ran),
            "seeds_ended": sorted(r.m.seed for r in rs if r.m.terminated),
            "_values": {ax: {m.seed: float(getattr(m, f"rms_acc_{ax}")) for m in ran}
                        for ax in AXES}}
        for ax in AXES:
            e[ax] = bs.summary(list(e["_values"][ax].values()))
        out[key] = e
    return out


def ratio(vs: VStats, a: str, b: str, d: str, v: float, ax: str, stat: str = "mean"
          ) -> dict[str, Any]:
    """The paired ratio ``stat`` of a over ``stat`` of b (:func:`~.benchmark_stats.
    paired_ratio`) over the seeds both ran to the end."""
    va, vb = vs[(a, d, v)]["_values"][ax], vs[(b, d, v)]["_values"][ax]
    common = sorted(set(va) & set(vb))
    return bs.paired_ratio([va[s] for s in common], [vb[s] for s in common], stat)


def rivals(vs: VStats, c: str, d: str, v: float) -> list[str]:
    """The rows of the cell ``c`` is compared with: every other row but passive whose
    class holds no more information than ``c``'s."""
    k = rank(vs[(c, d, v)]["class"])
    order = {n: i for i, n in enumerate(CONTROLLERS)}
    return sorted((o for (o, dd, vv), e in vs.items()
                   if dd == d and vv == v and o not in (c, "passive") and rank(e["class"]) <= k),
                  key=lambda o: (order.get(o, len(order)), o))


def strongest(vs: VStats, c: str, d: str, v: float, ax: str) -> str | None:
    """The rival (:func:`rivals`) with the lowest mean RMS on ``ax`` (None if none ran an
    episode to the end)."""
    cands = [(vs[(o, d, v)][ax]["mean"], o) for o in rivals(vs, c, d, v)
             if vs[(o, d, v)][ax]["mean"] is not None]
    return min(cands)[1] if cands else None


def gap(vs: VStats, c: str, d: str, v: float, ax: str) -> dict[str, Any] | None:
    """The share of the gap from :data:`GAP_START` to :data:`GAP_REFERENCE` that ``c``
    closes on ``ax`` (:func:`~.benchmark_stats.gap_closed`, over the seeds all three ran to
    the end); None when either row was not run."""
    if (GAP_START, d, v) not in vs or (GAP_REFERENCE, d, v) not in vs:
        return None
    vals = [vs[(n, d, v)]["_values"][ax] for n in (c, GAP_START, GAP_REFERENCE)]
    common = sorted(set(vals[0]) & set(vals[1]) & set(vals[2]))
    x, start, ref = ([val[s] for s in common] for val in vals)
    return bs.gap_closed(x, start, ref)


def mm(x: float | None) -> str:
    """An RMS in m/s^2 as mm/s^2 to 3 decimals (``-``: none)."""
    return "-" if x is None else f"{x * 1e3:.3f}"


def with_ci(x: float | None, ci: tuple[float, float] | None, scale: float = 1e3,
            digits: int = 3) -> str:
    """``x [lo, hi]`` scaled (``-`` when there is no value)."""
    if x is None:
        return "-"
    s = f"{x * scale:.{digits}f}"
    return s if ci is None else s + f" [{ci[0] * scale:.{digits}f}, {ci[1] * scale:.{digits}f}]"


def fmt_ratio(r: Mapping[str, Any]) -> str:
    """A paired ratio with its interval, e.g. ``0.95 [0.90, 1.01]``."""
    if r["ratio"] is None:
        return "no common seed"
    return with_ci(r["ratio"], r["ci"], 1.0, 2)


def targets(by_scenario: Mapping[str, VStats], tails: Mapping[str, bool] | None = None
            ) -> list[tuple[str, bool, str]]:
    """The targets (module docstring) of each scenario's learned rows: (name, met, the
    numbers). ``tails``: scenario -> whether the tail statistic is judged too (the
    vehicle-draw scenarios; default none)."""
    out: list[tuple[str, bool, str]] = []
    for sc, vs in by_scenario.items():
        stats_judged = ("mean", "tail") if (tails or {}).get(sc) else ("mean",)
        passive = {(d, v): e for (c, d, v), e in vs.items() if c == "passive"}
        cells = sorted(vs, key=lambda k: (k[1], k[2], CONTROLLERS.index(k[0])
                                          if k[0] in CONTROLLERS else 99, k[0]))
        for c, d, v in cells:
            e = vs[(c, d, v)]
            if not e["learned"]:
                continue
            cls = e["class"]
            p = passive.get((d, v))
            out.append((f"{sc} {d} {v:g} km/h: {c} ({cls}) ends no episode", e["ended"] == 0,
                        f"{e['ended']} of {e['n']} ended" + (
                            "" if p is None else f" (passive: {p['ended']} of {p['n']})")))
            rv = rivals(vs, c, d, v)
            if not rv:
                continue
            ok, missed, parts = True, [], []
            for o in rv:
                ratios = {(st, ax): ratio(vs, c, o, d, v, ax, st)
                          for st in stats_judged for ax in AXES}
                won = bs.beats(set(e["seeds_ended"]), set(vs[(o, d, v)]["seeds_ended"]),
                               list(ratios.values()))
                ok = ok and won
                if not won:
                    missed.append(o)
            for ax in AXES:
                s = strongest(vs, c, d, v, ax)
                if s is not None:
                    parts.append(f"{ax}: strongest {s}, " + ", ".join(
                        f"{st} ratio {fmt_ratio(ratio(vs, c, s, d, v, ax, st))}"
                        for st in stats_judged))
            what = " and ".join(stats_judged)
            out.append((f"{sc} {d} {v:g} km/h: {c} ({cls}) beats every rival of class {cls} "
                        f"or less ({what}, vertical and lateral)", ok,
                        f"rivals: {', '.join(rv)}; " + "; ".join(parts)
                        + ("" if ok else f"; not beaten: {', '.join(missed)}")
                        + f"; ended {e['ended']}/{e['n']}"))
    return out


def verdict_lines(vs: VStats, tail: bool) -> list[str]:
    """The scenario's verdict table: per cell and row its class, learned or not, episodes
    ended, mean (and tail, worst) RMS with intervals, and the ratio against the strongest
    rival of its class or less (and, when the gap's rows ran, the share of the gap
    :data:`GAP_START` -> :data:`GAP_REFERENCE` it closes)."""
    has_gap = any(c == GAP_REFERENCE for c, _, _ in vs)
    head = ["controller", "class", "learned", "design", "km/h", "ended"]
    for short in ("vert", "lat"):
        head += [f"RMS {short} mean [95 % CI]",
                 f"{short} tail [95 % CI]" if tail else f"{short} tail (worst 20 %)",
                 f"{short} worst"]
    head += ["vs strongest rival of its class or less: mean ratio (vert; lat)"]
    if has_gap:
        head += [f"gap {GAP_START} -> {GAP_REFERENCE} closed (vert; lat)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    order = {c: i for i, c in enumerate(CONTROLLERS)}
    for (c, d, v), e in sorted(vs.items(), key=lambda kv: (kv[0][1], kv[0][2],
                                                           order.get(kv[0][0], 99), kv[0][0])):
        cols = [c, e["class"], "yes" if e["learned"] else "no", d, f"{v:g}",
                f"{e['ended']}/{e['n']}"]
        for ax in AXES:
            s = e[ax]
            cols += [with_ci(s["mean"], s["mean_ci"]),
                     with_ci(s["tail"], s["tail_ci"]) if tail else with_ci(s["tail"], None),
                     mm(s["worst"])]
        vsr = []
        for ax in AXES:
            o = strongest(vs, c, d, v, ax) if c != "passive" else None
            vsr.append("-" if o is None else f"{o} {fmt_ratio(ratio(vs, c, o, d, v, ax))}")
        cols.append("; ".join(vsr))
        if has_gap:
            g = [gap(vs, c, d, v, ax) for ax in AXES]
            cols.append("; ".join("-" if x is None or x["share"] is None
                                  else with_ci(x["share"], x["ci"], 1.0, 2) for x in g))
        lines.append("| " + " | ".join(cols) + " |")
    return lines


def verdicts_json(vs: VStats) -> list[dict[str, Any]]:
    """The verdict statistics as JSON-ready entries (mm/s^2; intervals as [lo, hi])."""
    def scaled(x: Any) -> Any:
        if x is None:
            return None
        if isinstance(x, tuple):
            return [c * 1e3 for c in x]
        return x * 1e3

    out = []
    for (c, d, v), e in vs.items():
        entry: dict[str, Any] = {"controller": c, "design": d, "speed_kmh": v,
                                 "information_class": e["class"], "learned": e["learned"],
                                 "n": e["n"], "ended": e["ended"],
                                 "seeds_ended": e["seeds_ended"]}
        for ax in AXES:
            entry[f"rms_{ax}_mm_s2"] = {k: scaled(val) for k, val in e[ax].items()}
            if c != "passive" and (o := strongest(vs, c, d, v, ax)) is not None:
                r = ratio(vs, c, o, d, v, ax)
                entry[f"rms_{ax}_vs_strongest_rival"] = {
                    "rival": o, "ratio": r["ratio"],
                    "ci": None if r["ci"] is None else list(r["ci"]), "n": r["n"]}
            g = gap(vs, c, d, v, ax)
            if g is not None:
                entry[f"rms_{ax}_gap_closed"] = {
                    "share": g["share"], "ci": None if g["ci"] is None else list(g["ci"]),
                    "n": g["n"]}
        out.append(entry)
    return out
