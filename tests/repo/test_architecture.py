"""The structure the README promises: layers that import one way, published layouts, docs
that match the code.

Each check reads the code itself (imports via ``ast``, docstrings, the README), so moving a
module, adding an upward import or a field without its documentation fails here.
"""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest

from capsule_gym import ENV_ID

ROOT = Path(__file__).resolve().parents[2]
PKG = ROOT / "capsule_gym"

#: layer rank: a module may import only from its own rank or below; leaves from leaves
LAYERS = {"physics": 1, "envs": 2, "control": 3, "studies": 4}
LEAVES = {"config", "comfort", "ride_indices", "io"}
TOP = {"cli", "__main__", "__init__"}


def _modules() -> list[Path]:
    return sorted(p for p in PKG.rglob("*.py") if "__pycache__" not in p.parts)


def _dotted(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports_of(src: str, pkg: str) -> set[str]:
    """Absolute names of the capsule_gym modules that source ``src``, living in package
    ``pkg``, imports (lazy imports inside functions included)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("capsule_gym"):
                out.add(mod)
                out.update(f"{mod}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("capsule_gym"))
    return out


def _imports(path: Path) -> set[str]:
    pkg = _dotted(path) if path.name == "__init__.py" else _dotted(path).rpartition(".")[0]
    return _imports_of(path.read_text(), pkg)


def _rank(dotted: str) -> tuple[str, int] | None:
    parts = dotted.split(".")
    if len(parts) < 2:
        return None
    head = parts[1]
    if head in LAYERS:
        return head, LAYERS[head]
    if head in LEAVES:
        return head, 0
    if head in TOP:
        return head, 9
    return None


def _violations(me: tuple[str, int], imports: set[str]) -> list[str]:
    bad = []
    for imp in sorted(imports):
        them = _rank(imp)
        if them is None or them[0] == me[0]:
            continue
        if them[1] > me[1] or (me[1] == 0 and them[1] != 0):
            bad.append(imp)
    return bad


def test_imports_run_one_way() -> None:
    """studies -> control -> envs -> physics, with config, comfort, ride_indices and io as
    shared leaves."""
    bad = []
    for path in _modules():
        me = _rank(_dotted(path)) if path != PKG / "__init__.py" else ("__init__", 9)
        assert me is not None, f"{path}: module outside the known layers"
        bad += [f"{path.relative_to(ROOT)} imports {imp}"
                for imp in _violations(me, _imports(path))]
    assert not bad, "imports that run up the layers:\n" + "\n".join(bad)


@pytest.mark.parametrize("src,pkg,me", [
    ("from ..envs.env import CapsuleEDSEnv\n", "capsule_gym.physics", ("physics", 1)),
    ("def f():\n    from ..studies import benchmark\n", "capsule_gym.control", ("control", 3)),
    ("from .physics import core\n", "capsule_gym", ("io", 0)),
])
def test_the_checker_sees_an_upward_import(src: str, pkg: str, me: tuple[str, int]) -> None:
    """The import rule above can fail: upward and leaf-to-layer imports are flagged."""
    assert _violations(me, _imports_of(src, pkg))


def test_each_layer_says_what_it_owns_and_may_import() -> None:
    for layer in LAYERS:
        doc = ast.get_docstring(ast.parse((PKG / layer / "__init__.py").read_text())) or ""
        assert "May import" in doc, f"capsule_gym/{layer}/__init__.py: no import rule"
        for mod in (PKG / layer).glob("*.py"):
            if mod.name != "__init__.py":
                assert f":mod:`.{mod.stem}`" in doc, f"{layer} docstring misses {mod.stem}"


def _layout() -> str:
    """The package's layout as documented (``docs/layout.md``)."""
    return (ROOT / "docs" / "layout.md").read_text()


def test_layout_names_every_module_and_nothing_else() -> None:
    named_full: set[str] = set()
    folder = "capsule_gym/"
    for line in _layout().splitlines():
        m = re.match(r"^`(capsule_gym/(?:\w+/)?)`", line)
        if m:
            folder = m.group(1)
            continue
        if line.startswith("- "):
            head = line.split(":")[0]
            named_full.update(folder + n for n in re.findall(r"`(\w+\.py)`", head))
    actual = {str(p.relative_to(ROOT)) for p in _modules()
              if p.name not in ("__main__.py", "__init__.py")}
    missing = sorted(actual - named_full)
    stale = sorted(named_full - actual)
    assert not missing, f"docs/layout.md misses: {missing}"
    assert not stale, f"docs/layout.md names files that do not exist: {stale}"


def test_env_docstring_carries_the_published_observation_tables() -> None:
    from capsule_gym.envs.env import CapsuleEDSEnv
    from capsule_gym.envs.sensors import (
        OBSERVATION_MODES,
        observation_size,
        observation_table,
    )

    doc = CapsuleEDSEnv.__doc__ or ""
    for mode in OBSERVATION_MODES:
        assert observation_table(mode) in doc, f"env docstring: stale '{mode}' table"
        assert f'``"{mode}"`` ({observation_size(mode)})' in doc


def test_env_publishes_its_observation_structure_and_it_tiles_the_vector() -> None:
    import gymnasium as gym

    import capsule_gym  # noqa: F401

    for mode in ("full", "sensors"):
        env = gym.make(ENV_ID, observation=mode, duration_s=0.1)
        st = env.unwrapped.observation_structure  # type: ignore[attr-defined]
        covered = sorted(i for sl in st.values() for i in range(sl.start, sl.stop))
        assert covered == list(range(env.observation_space.shape[0]))
        env.close()


def test_env_signature_states_the_yaml_defaults() -> None:
    """The defaults live in configs/env.yaml; the env's signature shows the same ones, and its
    docstring's Arguments section documents every argument."""
    import inspect

    from capsule_gym.envs.env import CapsuleEDSEnv
    from capsule_gym.envs.settings import ENV_ARGUMENTS, env_defaults

    params = inspect.signature(CapsuleEDSEnv.__init__).parameters
    shown = {n: p.default for n, p in params.items() if p.kind is p.KEYWORD_ONLY}
    defaults = env_defaults()
    assert set(defaults) == set(ENV_ARGUMENTS)
    assert list(shown) == list(ENV_ARGUMENTS), "env signature: not the arguments of env.yaml"
    for name, value in defaults.items():
        assert shown[name] == value and type(shown[name]) is type(value), \
            f"env signature: {name}={shown[name]!r}, configs/env.yaml says {value!r}"
    doc = CapsuleEDSEnv.__doc__ or ""
    args = doc[doc.index("## Arguments"):]
    for name in ENV_ARGUMENTS:
        assert f"``{name}``" in args, f"env docstring: argument {name} undocumented"


def test_cli_docstring_names_every_command() -> None:
    from capsule_gym import cli

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    doc = cli.__doc__ or ""
    for name in sub.choices:  # type: ignore[attr-defined]
        assert name in doc, f"cli docstring misses command {name}"


@pytest.mark.parametrize("pattern", [r"/work/", r"/tmp/", r"/home/", r"/root/",
                                     r"\.\./shared"])
def test_no_machine_paths_in_the_repository(pattern: str) -> None:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    hits = []
    for f in files:
        p = ROOT / f
        if f == "tests/repo/test_architecture.py" or p.suffix not in {
                ".py", ".md", ".yaml", ".yml", ".json", ".toml", ".txt", ""}:
            continue
        if not p.is_file():
            continue
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
            if re.search(pattern, line):
                hits.append(f"{f}:{i}: {line.strip()[:80]}")
    assert not hits, "paths of a machine in the repository:\n" + "\n".join(hits[:20])
