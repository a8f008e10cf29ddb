"""The adaptive LQGs' training recipe (capsule_gym.control.adaptive_training) as a user runs
it: ``capsule-gym train --algo adaptive_lqg`` with an rl_zoo3-format file, its refusals,
and resuming after an interruption.

The runs here are tiny (6 episodes of 1 s, one validation draw of 1 s); the LQG designs they
make are memoised for the module (:func:`_memoised_designs`: a design is a pure function of
its arguments, so the results are the same, only the second identical design is not
recomputed), which keeps the three runs within a few seconds each.
"""

from __future__ import annotations

import json
import pickle
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control import adaptive_training as at
from capsule_gym.control import identifier as identifier_mod

#: a recipe small enough for a test; every other key takes the shipped file's value
TINY = """CapsuleEDS-v1:
  episodes: 6
  phase_duration_s: 1.0
  window_steps: 50
  refine_episodes: 2
  duration_s: 1.5
  speed_range_kmh: [599.0, 601.0]
  batch_episodes: 3
  mlp_hidden: [8]
  epochs: 2
  refined_windows: [1, 2]
  validation_draws: 1
  validation_duration_s: 1.0
"""
#: the files of the policy folder whose bytes must match between runs
WEIGHTS = ("identifier.safetensors", "identifier_adapted.safetensors")


@pytest.fixture(scope="module", autouse=True)
def _memoised_designs() -> Iterator[None]:
    """LQG designs memoised by their arguments (pickled): the same design is not made
    twice in this module. Results are unchanged: a design is a pure function of them."""
    from capsule_gym.control import adaptive, lqg

    made: dict[bytes, Any] = {}
    real = lqg.LQGDesign

    def design(settings: Any, speed_kmh: float, weights: Any, preview: bool) -> Any:
        key = pickle.dumps((settings, float(speed_kmh), weights, bool(preview)))
        if key not in made:
            made[key] = real(settings, speed_kmh, weights, preview)
        return made[key]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(lqg, "LQGDesign", design)
        mp.setattr(adaptive, "LQGDesign", design)
        yield


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("recipe") / "tiny.yml"
    path.write_text(TINY)
    return path


def _cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``capsule-gym argv`` in process: (exit status, stdout, stderr)."""
    from capsule_gym.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err.strip()


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory, tiny: Path) -> Path:
    """An uninterrupted tiny run of ``capsule-gym train --algo adaptive_lqg`` (seed 1)."""
    from capsule_gym.cli import main

    run = tmp_path_factory.mktemp("ref") / "run"
    assert main(["train", "--algo", "adaptive_lqg", "--design", "A", "--seed", "1",
                 "--conf-file", str(tiny), "--out", str(run)]) == 0
    return run


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "recipe.yml"
    path.write_text(text)
    return path


# ------------------------------------------------------------------ the recipe file

def test_shipped_files_hold_the_recipe_of_the_shipped_policies() -> None:
    """The values train_adaptive.py had as constants and CLI defaults (and the shipped
    folders were trained with), written out here, not read from the code."""
    for algo in ("adaptive_lqg", "adaptive_preview_lqg"):
        r = at.load_recipe(algo)
        assert (r.episodes, r.phase_duration_s, r.window_steps, r.refine_episodes,
                r.duration_s, r.identify, r.guideways, r.force_weight, r.stroke_weight) == (
            4000, 6.0, 200, 600, 15.0, "nominal", ("paper", "german-low"), 0.03, 1.0)
        assert (r.speed_kmh, r.speed_range_kmh, r.batch_episodes, r.mlp_hidden, r.epochs,
                r.refined_windows, r.validation_draws, r.validation_duration_s) == (
            600.0, (300.0, 900.0), 50, (256, 256), 60, (1, 2, 4, 8), 20, 30.0)
        # every setting with its one-line comment (reason and source)
        lines = at.recipe_file(algo).read_text().splitlines()
        keys = [line for line in lines if line.startswith("  ") and ":" in line
                and not line.strip().startswith("#")]
        assert len(keys) == len(at.AdaptiveRecipe().record())
        assert all(" # " in line and line.split(" # ", 1)[1].strip() for line in keys)


@pytest.mark.parametrize(("text", "key", "allowed"), [
    ("  episodez: 5\n", "episodez", "allowed keys: episodes, phase_duration_s"),
    ("  window_steps: '200'\n", "window_steps", "an integer from 8 to 100,000"),
    ("  window_steps: 4\n", "window_steps", "an integer from 8 to 100,000"),
    ("  identify: learned\n", "identify", "one of nominal, robust"),
    ("  episodes: 99999999\n", "episodes", "(the train role's seeds"),
    ("  episodes: 30\n  refine_episodes: 25\n", "refine_episodes", "from 0 to 20"),
    ("  guideways: [paper, nowhere]\n", "guideways", "irregularity preset"),
    ("  guideways: paper\n", "guideways", "a list of 1 to 16"),
    ("  force_weight: -1\n", "force_weight", "a finite number > 0"),
    ("  force_weight: .nan\n", "force_weight", "a finite number > 0"),
    ("  phase_duration_s: 1.005\n", "phase_duration_s", "whole number of intervals"),
    ("  duration_s: 2.0\n", "duration_s", "at least 4 s (two windows"),
    ("  refined_windows: [2, 4]\n", "refined_windows", "starting at 1"),
    ("  speed_range_kmh: [900.0, 300.0]\n", "speed_range_kmh", "low < high"),
    ("  validation_draws: 21\n", "validation_draws", "from 1 to 20"),
    ("  mlp_hidden: [0]\n", "mlp_hidden", "layer widths"),
])
def test_recipe_file_refuses_bad_values_in_one_line(tmp_path: Path, text: str, key: str,
                                                    allowed: str) -> None:
    path = _write(tmp_path, "CapsuleEDS-v1:\n" + text)
    with pytest.raises(ConfigError) as e:
        at.load_recipe("adaptive_lqg", path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"conf_file: {path}: {key}"), msg
    assert allowed in msg, msg


def test_recipe_file_executes_no_code_and_takes_the_current_id_only(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    path = _write(tmp_path, "CapsuleEDS-v1:\n  episodes: !!python/object/apply:os.system "
                            f"['touch {marker}']\n")
    with pytest.raises(ConfigError, match="is not allowed") as e:
        at.load_recipe("adaptive_lqg", path)
    assert "\n" not in str(e.value) and not marker.exists()
    path = _write(tmp_path, "CapsuleEDS-v0:\n  episodes: 6\n")
    with pytest.raises(ConfigError, match="allowed top-level key: CapsuleEDS-v1"):
        at.load_recipe("adaptive_lqg", path)


# ------------------------------------------------------------------ the command line

@pytest.mark.parametrize("extra", [["--timesteps", "100"], ["--eval-freq", "10"],
                                   ["--eval-episodes", "1"], ["--no-select"],
                                   ["--init-policy", "policies/A"],
                                   ["--variation", "realistic"], ["--config", "x.yaml"]])
def test_cli_refuses_the_sb3_options_in_one_line_before_any_work(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str]) -> None:
    out = tmp_path / "run"
    code, _, err = _cli(["train", "--algo", "adaptive_lqg", "--design", "A",
                         "--out", str(out), *extra], capsys)
    assert code == 2 and "\n" not in err, err
    assert f"error: {extra[0]}: not an option of the adaptive_lqg recipe" in err, err
    assert not out.exists()


def test_cli_refuses_a_bad_recipe_file_before_any_work(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    path = _write(tmp_path, "CapsuleEDS-v1:\n  epochs: many\n")
    code, _, err = _cli(["train", "--algo", "adaptive_preview_lqg", "--design", "B",
                         "--conf-file", str(path), "--out", str(out)], capsys)
    assert code == 2 and "\n" not in err and "epochs: expected an integer" in err, err
    assert not out.exists()


def test_hpo_does_not_offer_the_recipes(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _cli(["hpo", "--algo", "adaptive_lqg"], capsys)
    assert code == 2 and "invalid choice" in err, err


def test_cli_trains_a_policy_folder_that_loads_and_runs(reference: Path) -> None:
    from capsule_gym.control.factory import load_policy
    from capsule_gym.control.policy_env import policy_env_kwargs
    from capsule_gym.envs.settings import make_settings
    from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

    kw = policy_env_kwargs(reference, duration_s=1.0)
    assert kw["observation"] == "sensors" and kw["design"] == "A"
    ctl = load_policy(reference, make_settings(**kw))
    venv = CapsuleEDSVectorEnv(num_envs=1, **kw)
    obs, _ = venv.reset(seed=[5])
    ctl.reset(1)
    for _ in range(60):  # past the first window (50 steps): the identified design runs
        act = ctl.act(obs)
        assert act.shape == (1, venv.single_action_space.shape[0]) and np.isfinite(act).all()
        obs, *_ = venv.step(act)
    assert ctl.designs_made == 1
    meta = json.loads((reference / "meta.json").read_text())
    assert meta["command"].startswith("capsule-gym train --algo adaptive_lqg")
    assert meta["recipe"]["episodes"] == 6 and meta["controller"] == "adaptive_lqg"
    assert meta["seed"] == 1 and set(meta["validation"]) >= {"ridge", "mlp_8"}


# ------------------------------------------------------------------ resume

def _bytes(run: Path) -> dict[str, bytes]:
    return {f: (run / f).read_bytes() for f in WEIGHTS if (run / f).is_file()}


@pytest.mark.parametrize("killed_in", ["fit", "dagger"])
def test_an_interrupted_run_resumes_to_the_same_identifier(
        tmp_path: Path, tiny: Path, reference: Path, monkeypatch: pytest.MonkeyPatch,
        killed_in: str) -> None:
    """Killed in the first fit (after the data stage) or in the DAgger round's data (after
    both candidates' fits and validations): the rerun redoes no completed stage (the calls
    of the data collection and of the fit are counted) and ends with the uninterrupted run's
    weights and validation, byte for byte."""
    run = tmp_path / "run"
    real_fit, real_collect = identifier_mod.fit_identifier, at.collect
    calls: list[str] = []

    def fit(*a: Any, **k: Any) -> Any:
        calls.append("fit")
        if killed_in == "fit" and not resumed:
            raise KeyboardInterrupt("killed in the fit")
        return real_fit(*a, **k)

    def collect(*a: Any, **k: Any) -> Any:
        dagger = len(a) > 5 and a[5] is not None or k.get("identifiers") is not None
        calls.append("dagger" if dagger else "data")
        if killed_in == "dagger" and dagger and not resumed:
            raise KeyboardInterrupt("killed in the DAgger round")
        return real_collect(*a, **k)

    monkeypatch.setattr(identifier_mod, "fit_identifier", fit)
    monkeypatch.setattr(at, "collect", collect)
    resumed = False
    with pytest.raises(KeyboardInterrupt):
        at.train_adaptive("adaptive_lqg", "A", run, seed=1, conf_file=tiny, log=lambda s: None)
    assert (run / "stages" / "windows.npz").is_file() and not (run / "meta.json").exists()
    first = list(calls)
    calls.clear()
    resumed = True
    at.train_adaptive("adaptive_lqg", "A", run, seed=1, conf_file=tiny, log=lambda s: None)
    if killed_in == "fit":
        assert first == ["data", "fit"] and calls == ["fit", "fit", "dagger", "fit"], calls
    else:  # the two candidates are read back, not fitted again
        assert first == ["data", "fit", "fit", "dagger"] and calls == ["dagger", "fit"], calls
    assert _bytes(reference) and _bytes(run) == _bytes(reference)
    old, new = (json.loads((r / "meta.json").read_text()) for r in (reference, run))
    assert new["validation"] == old["validation"] and new["identifier"] == old["identifier"]
    assert new["validation_rough"] == old["validation_rough"]


def test_a_finished_run_is_not_redone_and_other_settings_are_refused(
        reference: Path, tiny: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []
    monkeypatch.setattr(at, "collect", lambda *a, **k: calls.append("collect"))
    monkeypatch.setattr(identifier_mod, "fit_identifier", lambda *a, **k: calls.append("fit"))
    def files() -> dict[str, bytes]:  # the run's files, not the lock's record of its holder
        return {str(p.relative_to(reference)): p.read_bytes() for p in reference.rglob("*")
                if p.is_file() and p.name != ".capsule-gym.lock"}

    before = files()
    lines: list[str] = []
    at.train_adaptive("adaptive_lqg", "A", reference, seed=1, conf_file=tiny, log=lines.append)
    assert calls == [] and len(lines) == 1 and "nothing to do" in lines[0], lines
    assert files() == before
    other = _write(tmp_path, TINY.replace("epochs: 2", "epochs: 3"))
    with pytest.raises(ConfigError) as e:
        at.train_adaptive("adaptive_lqg", "A", reference, seed=1, conf_file=other)
    msg = str(e.value)
    assert "\n" not in msg and "other settings" in msg and "epochs 2 there, 3 now" in msg, msg
    with pytest.raises(ConfigError, match="other settings .*seed 1 there, 2 now"):
        at.train_adaptive("adaptive_lqg", "A", reference, seed=2, conf_file=tiny)
    assert calls == []


def test_the_shipping_tool_takes_the_recipe_file_with_its_options() -> None:
    """tools/regenerate/train_adaptive.py: its options replace the shipped file's values,
    the others stay; a bad one is one line naming the key."""
    import importlib.util

    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location(
        "train_adaptive_tool", root / "tools" / "regenerate" / "train_adaptive.py")
    assert spec is not None and spec.loader is not None
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    import argparse

    none = dict.fromkeys(tool._OPTIONS)
    args = argparse.Namespace(**{**none, "force_weight": 0.05, "guideways": "paper"})
    r = tool.recipe_for("adaptive_preview_lqg", args)
    assert (r.force_weight, r.guideways, r.episodes, r.window_steps) == (
        0.05, ("paper",), 4000, 200)
    with pytest.raises(SystemExit) as e:
        tool.recipe_for("adaptive_lqg", argparse.Namespace(**{**none, "episodes": 0}))
    assert str(e.value).startswith("train_adaptive.py: episodes: expected an integer")
    assert "\n" not in str(e.value)


def test_the_cli_says_a_finished_run_is_done_in_one_line(
        reference: Path, tiny: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _cli(["train", "--algo", "adaptive_lqg", "--design", "A", "--seed", "1",
                           "--conf-file", str(tiny), "--out", str(reference)], capsys)
    assert code == 0 and err == "", err
    assert out.strip().count("\n") == 0 and "nothing to do" in out, out


def test_restart_trains_a_folder_of_other_settings_again(
        reference: Path, tiny: Path, tmp_path: Path) -> None:
    import shutil

    run = tmp_path / "run"
    shutil.copytree(reference, run)
    other = _write(tmp_path, TINY.replace("epochs: 2", "epochs: 3"))
    at.train_adaptive("adaptive_lqg", "A", run, seed=1, conf_file=other, restart=True,
                      log=lambda s: None)
    meta = json.loads((run / "meta.json").read_text())
    assert meta["recipe"]["epochs"] == 3
    assert json.loads((run / "stages" / at.RUN_RECORD).read_text())["recipe"]["epochs"] == 3


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_run_naming_the_stage_lost_and_those_kept(
        tmp_path: Path, tiny: Path, monkeypatch: pytest.MonkeyPatch, signame: str) -> None:
    import os
    import signal

    from capsule_gym.control.training import TrainingInterrupted

    real_collect = at.collect

    def collect(*a: Any, **k: Any) -> Any:
        if len(a) > 5 and a[5] is not None:  # the DAgger round: after the fits
            os.kill(os.getpid(), getattr(signal, signame))
        return real_collect(*a, **k)

    monkeypatch.setattr(at, "collect", collect)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with pytest.raises(TrainingInterrupted) as e:
        at.train_adaptive("adaptive_lqg", "A", tmp_path / "run", seed=1, conf_file=tiny,
                          log=lambda s: None)
    msg = str(e.value)
    assert e.value.exit_code == 128 + int(getattr(signal, signame)), e.value.exit_code
    assert "\n" not in msg and f"interrupted by {signame} in stage dagger_windows_" in msg
    assert "(windows, ridge, validation_ridge, mlp_8, validation_mlp_8)" in msg, msg
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_blas_runs_on_one_thread_during_a_run_and_is_restored_after() -> None:
    """Without it a tiny run's identifier had another SHA-256 on 2 BLAS threads than on 1
    (docs/experiments.md); here: each loaded OpenBLAS reports 1 thread inside, its own
    count after."""
    import ctypes

    maps = Path("/proc/self/maps")
    libs = sorted({line.split()[-1] for line in maps.read_text().splitlines()
                   if "openblas" in line.lower() and ".so" in line}) if maps.is_file() else []
    getters = [getattr(ctypes.CDLL(lib), name) for lib in libs
               for name in ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads")
               if hasattr(ctypes.CDLL(lib), name)]
    if not getters:
        pytest.skip("no OpenBLAS with a thread-count getter loaded")
    before = [int(g()) for g in getters]
    with at.one_blas_thread() as n:
        assert n >= len(getters) and all(int(g()) == 1 for g in getters)
    assert [int(g()) for g in getters] == before


def test_the_shipping_tools_way_trains_over_an_unrecorded_folder_then_resumes(
        reference: Path, tiny: Path, tmp_path: Path) -> None:
    """Stages kept apart (train_adaptive.py --cache, --resume): a policy folder whose
    meta.json records no recipe (shipped before it was recorded) is trained over, not
    refused; the run's own stages then make a rerun do nothing."""
    folder, stages = tmp_path / "A_adaptive", tmp_path / "cache" / "stages" / "A_adaptive"
    folder.mkdir()
    meta = json.loads((reference / "meta.json").read_text())
    del meta["recipe"]
    (folder / "meta.json").write_text(json.dumps(meta))
    at.train_adaptive("adaptive_lqg", "A", folder, seed=1, conf_file=tiny, stages_dir=stages,
                      log=lambda s: None)
    assert _bytes(folder) == _bytes(reference) and (stages / "windows.npz").is_file()
    assert not (folder / "stages").exists() and not (folder / ".capsule-gym.lock").exists()
    lines: list[str] = []
    at.train_adaptive("adaptive_lqg", "A", folder, seed=1, conf_file=tiny, stages_dir=stages,
                      log=lines.append)
    assert len(lines) == 1 and "nothing to do" in lines[0], lines
