"""Every example in examples/ runs, in a short form (a few hundred steps, short episodes).

Each example's ``main(argv)`` is the script's entry point (``python examples/X.py``); the
test loads the file as a module and calls it with the short arguments."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("stable_baselines3")

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

SHORT = {
    "sb3_native_vec_env.py": ["--timesteps", "256", "--num-envs", "2", "--duration-s", "0.5"],
    "cleanrl_make_vec.py": ["--total-timesteps", "128", "--num-envs", "2", "--num-steps", "32",
                            "--duration-s", "0.2"],
    "custom_reward_observation.py": ["--duration-s", "0.5"],
    "shipped_policy.py": ["--duration-s", "0.5", "--finetune-steps", "16"],
}


def _run(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(name[:-3], EXAMPLES / name)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main(SHORT[name])


def test_every_example_has_a_short_form() -> None:
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(SHORT)


@pytest.mark.parametrize("name", sorted(SHORT))
def test_example_runs(name: str) -> None:
    """Each example runs, without SB3's warning that evaluate_policy's env lacks a Monitor
    (the recipes wrap it in VecMonitor)."""
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = _run(name)
    assert out is not None
    assert not [str(w.message) for w in caught if "Monitor" in str(w.message)]


def test_custom_reward_reaches_the_env() -> None:
    """The custom config is the env's (its settings say so) and changes the reward of the
    same (zero-force) episode."""
    out = _run("custom_reward_observation.py")
    assert out["default_lateral_weight"] == 1.0 and out["custom_lateral_weight"] == 2.0
    assert abs(out["custom"] - out["default"]) > 1e-3 * abs(out["default"])
