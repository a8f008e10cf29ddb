"""The README's "which controller to start from" guide is the benchmark's committed results:
each row's class and episodes ended, read here from the JSON files directly (the generator's
up-to-dateness is test_docs_generated's)."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BEGIN = "<!-- begin generated: which controller (tools/regenerate/gen_docs.py) -->"


def _guide_rows() -> dict[str, list[str]]:
    text = (ROOT / "README.md").read_text()
    block = text.split(BEGIN, 1)[1].split("<!-- end generated -->", 1)[0]
    out = {}
    for line in block.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            out[cells[0].strip("`")] = cells
    return out


def test_the_guide_gives_each_rows_class_and_endings_from_the_results() -> None:
    rows = _guide_rows()
    for kind, rel, col in (("nominal", "results/benchmark/benchmark.json", 5),
                           ("varied", "results/benchmark_robust/benchmark.json", 6)):
        verdicts = json.loads((ROOT / rel).read_text()).get("verdicts", {})
        ended: dict[str, list[int]] = {}
        for entries in verdicts.values():
            for e in entries:
                tot = ended.setdefault(e["controller"], [0, 0])
                tot[0] += e["ended"]
                tot[1] += e["n"]
                assert rows[e["controller"]][1] == e["information_class"], e["controller"]
        assert ended, f"{rel} holds no verdicts: rerun the benchmark"
        for c, (a, n) in ended.items():
            assert rows[c][col] == f"{a}/{n}", (kind, c, rows[c][col])
