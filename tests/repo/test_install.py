"""Installed from a wheel, outside the checkout, capsule-gym finds its configs and policies.

The wheel is built from this checkout (no build isolation: the test environment's
setuptools) and installed with ``pip install --no-deps --target`` over the test
environment's packages; everything then runs with ``PYTHONPATH=<target>`` from another
folder, so that neither the checkout nor its editable install can be what is found.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from capsule_gym import ENV_ID

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"  # a copy of the sources: building writes build/ and egg-info in-tree
    skip = shutil.ignore_patterns("__pycache__", "*.pyc")
    for d in ("capsule_gym", "configs", "policies"):
        shutil.copytree(ROOT / d, src / d, ignore=skip)
    for f in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / f, src / f)
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp / "dist"), str(src)], capture_output=True, text=True, timeout=300,
        cwd=tmp)
    assert build.returncode == 0, build.stderr[-3000:]
    wheels = list((tmp / "dist").glob("capsule_gym-*.whl"))
    assert len(wheels) == 1
    site = tmp / "site"
    inst = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site),
         str(wheels[0])], capture_output=True, text=True, timeout=300, cwd=tmp)
    assert inst.returncode == 0, inst.stderr[-3000:]
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return {"wheel": wheels[0], "site": site, "cwd": elsewhere}


def _run(installed: dict[str, Path], *args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("CAPSULE_GYM_CONFIG_DIR", "PYTHONPATH")}
    env.update(PYTHONPATH=str(installed["site"]), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, *args], capture_output=True, text=True,
                          timeout=600, cwd=installed["cwd"], env=env)


def test_wheel_ships_configs_and_safe_policies(installed: dict[str, Path]) -> None:
    names = zipfile.ZipFile(installed["wheel"]).namelist()
    for d in ("A", "B", "C"):
        for f in ("meta.json", "policy.json", "policy.safetensors"):
            assert f"capsule_gym/_policies/{d}/{f}" in names
    for f in ("designs.yaml", "env.yaml", "vehicle.yaml", "simulation.yaml",
              "irregularity.yaml", "controllers.yaml", "paper_tables.yaml",
              "agents/ppo.yml", "sweeps/default.yml"):
        assert f"capsule_gym/_configs/{f}" in names
    assert not [n for n in names if n.endswith((".pkl", ".zip"))]


def test_gym_make_from_the_installed_wheel(installed: dict[str, Path]) -> None:
    r = _run(installed, "-c", (
        "import math, capsule_gym, gymnasium as gym\n"
        "from capsule_gym.config import config_dir\n"
        "from capsule_gym.control.policy_format import shipped_policy_dir\n"
        "print(capsule_gym.__file__); print(config_dir()); print(shipped_policy_dir())\n"
        f"env = gym.make({ENV_ID!r})\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(obs.shape, math.isfinite(env.step(env.action_space.sample())[1]))\n"))
    assert r.returncode == 0, r.stderr[-3000:]
    print(r.stdout)
    lines = r.stdout.splitlines()
    site = str(installed["site"].resolve())
    assert all(line.startswith(site) for line in lines[:3]), lines
    assert lines[3] == "(42,) True"


def test_benchmark_cell_from_the_installed_wheel(installed: dict[str, Path]) -> None:
    """One benchmark cell (design A, 600 km/h, 2 seeds, passive, the shipped policy and a
    shipped policy by name, found in the installed wheel from a folder without policies/)."""
    r = _run(installed, "-m", "capsule_gym", "benchmark", "--designs", "A", "--speeds-kmh",
             "600", "--episodes", "2", "--controllers", "passive,policy", "--policy",
             "sens=A_sensors", "--out", "bench")
    assert r.returncode == 0, r.stderr[-3000:]
    print(r.stdout.splitlines()[-2:])
    import csv

    with (installed["cwd"] / "bench" / "benchmark.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["controller"] for r in rows} == {"passive", "policy", "sens"}
    for c in ("passive", "policy", "sens"):  # both sealed test seeds of the cell
        assert len({r["seed"] for r in rows if r["controller"] == c}) == 2
    assert {r["design"] for r in rows} == {"A"} and {float(r["speed_kmh"]) for r in rows} == {600}
    md = (installed["cwd"] / "bench" / "benchmark.md").read_text()
    assert "| policy (privileged) | A | 600 |" in md


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    blocks = (ROOT / "README.md").read_text().split("```")[1::2]
    command = blocks[1].split("\n", 1)[1].strip()  # the second code block, after its tag
    assert "pytest" in command and "torch==" in command
    assert command in (ROOT / ".ci" / "run").read_text().splitlines()
