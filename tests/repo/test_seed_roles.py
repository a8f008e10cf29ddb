"""The seed roles of configs/seeds.yaml: disjoint, enough sealed test draws, and the sealed
test seeds named by no code but the benchmark.

The scan reads every tracked .py / .yml / .yaml file as text: a test seed written out (plain
or with underscores), a lookup of the role ``test`` by name, or a call of the benchmark's
``sealed_seeds`` outside the benchmark fails it.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
DECLARATION = "configs/seeds.yaml"
#: the benchmark: the only code that may read the role ``test``
BENCHMARK = {"capsule_gym/studies/benchmark_spec.py"}
#: callers of the benchmark's ``sealed_seeds``: the benchmark itself, and its own tests
#: (which check that its rows ran on them)
SEALED_CALLERS = re.compile(r"^(capsule_gym/studies/benchmark[a-z_]*\.py|"
                            r"tests/studies/test_benchmark[a-z_]*\.py)$")
#: a lookup of the role ``test`` by name: ``seed_role("test"``, ``roles["test"]``,
#: ``.get("test"`` beside a seeds file, ``sealed_seeds(..., "test")``
ROLE_LOOKUP = re.compile(r"""seed_role\(\s*["']test["']|\[\s*["']test["']\s*\]|"""
                         r"""sealed_seeds\([^)]*["']test["']|role\s*=\s*["']test["']""")


def _roles() -> dict[str, dict[str, list[int]]]:
    data = yaml.safe_load((ROOT / DECLARATION).read_text())
    return data["roles"]


def _files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "*.py", "*.yml", "*.yaml"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout.split()
    return [f for f in out if (ROOT / f).is_file()]


def _number_pattern(seeds: list[int]) -> re.Pattern[str]:
    """A seed written out, plain or with underscores, not inside a longer number."""
    forms = set()
    for s in seeds:
        forms.add(str(s))
        forms.add(f"{s:_}")
    alt = "|".join(sorted(map(re.escape, forms), key=len, reverse=True))
    return re.compile(rf"(?<![\d_.])(?:{alt})(?![\d_])")


def _violations(path: str, text: str, numbers: re.Pattern[str]) -> list[str]:
    found = []
    if path != DECLARATION and (m := numbers.search(text)):
        found.append(f"{path}: names the test seed {m.group(0)}")
    if path not in BENCHMARK and path != Path(__file__).relative_to(ROOT).as_posix() and (
            m := ROLE_LOOKUP.search(text)):
        found.append(f"{path}: looks the role test up ({m.group(0)!r})")
    if not SEALED_CALLERS.match(path) and "sealed_seeds(" in text and \
            path != Path(__file__).relative_to(ROOT).as_posix():
        found.append(f"{path}: calls the benchmark's sealed_seeds")
    return found


def test_the_roles_are_disjoint_and_the_test_split_is_large_enough() -> None:
    roles = _roles()
    assert set(roles) == {"tune", "train", "validate", "test"}
    spans = [(role, kind, first, first + count) for role, entries in roles.items()
             for kind, (first, count) in entries.items()]
    apart = {frozenset(p) for p in (("test", "tune"), ("test", "train"), ("test", "validate"),
                                    ("validate", "tune"), ("validate", "train"))}
    for i, (r1, k1, a1, b1) in enumerate(spans):
        assert b1 > a1, (r1, k1)
        for r2, k2, a2, b2 in spans[i + 1:]:
            if frozenset((r1, r2)) in apart:
                assert b1 <= a2 or b2 <= a1, f"{r1}.{k1} overlaps {r2}.{k2}"
    assert roles["test"]["vehicles"][1] >= 30  # issue 30: at least 30 test draws per design
    assert roles["test"]["guideway"][1] >= 5  # the default run's 5 seeds


def test_no_code_but_the_benchmark_names_the_test_seeds() -> None:
    test = _roles()["test"]
    seeds = [first + k for first, count in test.values() for k in range(count)]
    numbers = _number_pattern(seeds)
    bad = [v for f in _files() for v in _violations(f, (ROOT / f).read_text(errors="replace"),
                                                    numbers)]
    assert not bad, "\n".join(bad)


def test_the_scan_finds_what_it_looks_for() -> None:
    """The scan fails on each way of naming the test seeds (so the test above can fail)."""
    first = _roles()["test"]["vehicles"][0]
    numbers = _number_pattern([first, first + 1])
    quote = '"'
    for text in (f"SEEDS = [{first}]", f"x = {first + 1:_}", f"seed_role({quote}test{quote}, 'g')",
                 f"roles[{quote}test{quote}]", "sealed_seeds('vehicles')"):
        assert _violations("tools/measure/x.py", text, numbers), text
    for text in (f"y = {first}1", f"z = 0.{first}", "seed_role('validate', 'guideway')"):
        assert not _violations("tools/measure/x.py", text, numbers), text
    assert not _violations("capsule_gym/studies/benchmark_spec.py",
                           f"seed_role({quote}test{quote}, kind)", numbers)


def test_seed_role_reads_the_declaration() -> None:
    """The loader gives each entry's range as written in the file (read here with PyYAML)."""
    from capsule_gym.config import ConfigError, seed_role

    for role, entries in _roles().items():
        if role == "test":
            continue  # read by the benchmark alone (its tests check its rows' seeds)
        for kind, (first, count) in entries.items():
            assert seed_role(role, kind) == list(range(first, first + count))
    import pytest

    with pytest.raises(ConfigError, match="seed role: 'holdout' is not known; allowed"):
        seed_role("holdout", "guideway")
