"""The mutation check's mutants still apply: each snippet occurs exactly once in its file.

``tools/check/mutation_check.py`` reports a mutant whose snippet is gone as "not applicable"
and fails, but only when someone runs it (11 minutes). This test catches a refactor that
leaves a mutant behind at once, so the check stays runnable.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _mutants() -> tuple:
    spec = importlib.util.spec_from_file_location(
        "mutation_check", ROOT / "tools" / "check" / "mutation_check.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("mutation_check", mod)
    spec.loader.exec_module(mod)
    return mod.MUTANTS


@pytest.mark.parametrize("mutant", _mutants(), ids=lambda m: m.id)
def test_snippet_occurs_once(mutant) -> None:
    src = (ROOT / mutant.file).read_text()
    assert src.count(mutant.old) == 1, (
        f"{mutant.id}: snippet found {src.count(mutant.old)} times in {mutant.file}; "
        "update tools/check/mutation_check.py")
    assert mutant.old != mutant.new
