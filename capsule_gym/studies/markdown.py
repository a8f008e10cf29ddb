"""Markdown tables of the study reports."""

from __future__ import annotations

import math
from collections.abc import Sequence


def cell(text: str) -> str:
    """``text`` safe inside a table cell (check names such as "peak |x|" hold bars)."""
    return text.replace("|", "\\|")


def md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """A Markdown table, one line per row, and a blank line."""
    lines = ["| " + " | ".join(map(cell, header)) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(map(cell, r)) + " |" for r in rows]
    return lines + [""]


def g(x: float, digits: int = 4) -> str:
    """``x`` to ``digits`` significant digits, "n/a" if not finite."""
    return "n/a" if not math.isfinite(x) else f"{x:.{digits}g}"
