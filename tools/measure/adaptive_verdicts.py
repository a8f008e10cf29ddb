"""Issue 31's targets for the adaptive LQGs, read off the benchmark's own files: each
adaptive row against every classical row of its information class or less (the rival
rows the benchmark ran on the same sealed draws), and its nominal cells against the LQG.

``python tools/measure/adaptive_verdicts.py [--robust results/benchmark_robust,
results/benchmark_robust_mpc] [--nominal results/benchmark]
[--out results/adaptive/verdicts.md]``

Reads ``benchmark.csv`` only (no episode is run). Per scenario of the robust files and
design: every rival row found in any of the files (MPC rows come from the opt-in run);
the paired ratios (mean and tail, vertical and lateral) over the draws both ran to the
end, with the benchmark's bootstrap (:func:`capsule_gym.studies.benchmark_stats.
paired_ratio`) and its rule "beats" (:func:`~capsule_gym.studies.benchmark_stats.beats`:
ends no draw the rival finished, every interval below 1). The learned rows are each
row's first training run (as the benchmark's verdicts); the other runs' endings are
counted beside. Nominal: the ratio of each training run's mean to ``lqg``'s
(``preview_lqg``'s) in every `paper` cell, and the first run's to skyhook's.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
#: the rows judged; their rivals: every classical row (the CSV's ``learned`` column) of
#: the same information class or less (``INFORMATION_CLASSES``' order), passive aside
ROWS = ("adaptive_lqg", "adaptive_preview_lqg")


def _read(folder: Path) -> list[dict[str, str]]:
    with open(folder / "benchmark.csv", newline="") as f:
        return list(csv.DictReader(f))


def _ended(r: dict[str, str]) -> bool:
    return r["terminated"].lower() in ("true", "1")


def main(argv: list[str] | None = None) -> int:
    from capsule_gym.envs.sensors import INFORMATION_CLASSES
    from capsule_gym.studies.benchmark_stats import beats, paired_ratio

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robust", default="results/benchmark_robust,results/benchmark_robust_mpc")
    ap.add_argument("--nominal", default="results/benchmark")
    ap.add_argument("--out", default="results/adaptive/verdicts.md")
    args = ap.parse_args(argv)
    cells: dict[tuple[str, str, str, str], dict[int, dict[str, str]]] = defaultdict(dict)
    classes: dict[str, str] = {}
    learned: set[str] = set()
    for folder in args.robust.split(","):
        for r in _read(ROOT / folder):
            key = (r["scenario"], r["controller"], r["design"], r["policy_run"])
            # a row in two files ran the same seeds: one episode per seed
            cells[key][int(r["seed"])] = r
            classes[r["controller"]] = r["information_class"]
            if r["learned"].lower() in ("true", "1"):
                learned.add(r["controller"])
    out = ["# The adaptive LQGs against their classical rivals (issue 31)", "",
           "Written by `python tools/measure/adaptive_verdicts.py " + " ".join(argv or
                                                                              sys.argv[1:])
           + "` from the benchmark files " + ", ".join(f"`{f}/benchmark.csv`" for f in
                                                     args.robust.split(",") + [args.nominal])
           + ". Paired ratios over the draws both rows ran to the end, 95 % bootstrap "
           "interval; tail: the mean of the worst 20 %. Beats: ends no draw the rival "
           "finished and every interval (mean and tail, vertical and lateral) below 1.", ""]
    for scen in sorted({k[0] for k in cells}):
        out += [f"## `{scen}`", "", "| row | design | ended (runs 1 / 2 / 3) | rival | "
                "ended | vertical mean; tail | lateral mean; tail | beats |",
                "|---|---|---|---|---|---|---|---|"]
        for row in ROWS:
            if row not in classes:
                continue
            allowed = INFORMATION_CLASSES[:INFORMATION_CLASSES.index(classes[row]) + 1]
            for d in "ABC":
                mine = cells.get((scen, row, d, ""))
                if not mine:
                    continue
                others = sorted(k[3] for k in cells if k[:3] == (scen, row, d) and k[3])
                ends = [sum(_ended(r) for r in cells[(scen, row, d, run)].values())
                        for run in ["", *others]]
                rivals = sorted({k[1] for k in cells if k[0] == scen and k[2] == d
                                 and k[1] not in learned and classes[k[1]] in allowed
                                 and k[1] != "passive"})
                for rival in rivals:
                    theirs = cells[(scen, rival, d, "")]
                    both = sorted(s for s in mine if s in theirs and not _ended(mine[s])
                                  and not _ended(theirs[s]))
                    ratios = []
                    text = []
                    for axis in ("rms_vertical_mm_s2", "rms_lateral_mm_s2"):
                        a = np.array([float(mine[s][axis]) for s in both])
                        b = np.array([float(theirs[s][axis]) for s in both])
                        pair = [paired_ratio(a, b, stat) for stat in ("mean", "tail")]
                        ratios += pair
                        text.append("; ".join(
                            f"{p['ratio']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]"
                            if p["ci"] else "-" for p in pair))
                    a_end = {s for s, r in mine.items() if _ended(r)}
                    b_end = {s for s, r in theirs.items() if _ended(r)}
                    won = beats(a_end, b_end, ratios)
                    out.append(f"| {row} | {d} | {' / '.join(map(str, ends))} of "
                               f"{len(mine)} | {rival} | {len(b_end)} | {text[0]} | "
                               f"{text[1]} | {'yes' if won else 'no'} |")
        out.append("")
    nominal = _read(ROOT / args.nominal)
    # per (controller, design, speed, training run: "" the first, else its folder)
    m: dict[tuple[str, str, str, str], list[tuple[float, float]]] = defaultdict(list)
    ended: dict[tuple[str, str, str, str], int] = defaultdict(int)
    for r in nominal:
        if r["scenario"] != "paper":
            continue
        cell = (r["controller"], r["design"], r["speed_kmh"], r["policy_run"])
        if _ended(r):
            ended[cell] += 1
            continue
        m[cell].append((float(r["rms_vertical_mm_s2"]), float(r["rms_lateral_mm_s2"])))
    out += ["## Nominal vehicle, `paper`: mean RMS over the LQG's and skyhook's", "",
            "Each training run's row (runs 1 / 2 / 3: the shipped folder, `_seed1`, `_seed2`) "
            "against the reference's mean in the same cell; skyhook: the first run.", "",
            "| row | reference | design | km/h | vertical vs reference, runs 1 / 2 / 3 | "
            "lateral | vs skyhook, vertical / lateral | ended |",
            "|---|---|---|---|---|---|---|---|"]
    for row, ref in (("adaptive_lqg", "lqg"), ("adaptive_preview_lqg", "preview_lqg")):
        for cell in sorted(c for c in m if c[0] == row and not c[3]):
            _, d, v, _ = cell
            runs = [cell] + sorted(c for c in m if c[:3] == cell[:3] and c[3])
            per_run = [np.mean(m[c], axis=0) for c in runs]
            lq = np.mean(m[(ref, d, v, "")], axis=0)
            sk = np.mean(m[("skyhook", d, v, "")], axis=0)
            out.append(f"| {row} | {ref} | {d} | {float(v):g} | "
                       + " / ".join(f"{x[0] / lq[0]:.2f}" for x in per_run) + " | "
                       + " / ".join(f"{x[1] / lq[1]:.2f}" for x in per_run) + " | "
                       f"{per_run[0][0] / sk[0]:.2f} / {per_run[0][1] / sk[1]:.2f} | "
                       + " / ".join(str(ended[c]) for c in runs) + " |")
    report = "\n".join(out) + "\n"
    from capsule_gym.io import write_atomic
    path = ROOT / args.out
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, report)
    print(report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
