"""Policies as SB3 users expect them (issue 24): predict() for evaluate_policy and user loops,
``capsule-gym evaluate``, benchmark ``--policy NAME=PATH``, SB3 zips, fine-tuning."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import capsule_gym  # noqa: E402,F401
from capsule_gym import ENV_ID  # noqa: E402
from capsule_gym.config import ConfigError  # noqa: E402
from capsule_gym.control.policy import PolicyController  # noqa: E402
from capsule_gym.control.policy_env import policy_env_kwargs  # noqa: E402
from capsule_gym.control.policy_format import shipped_policy_dir  # noqa: E402

SHIPPED = shipped_policy_dir() / "A"


def _loop(policy: PolicyController, kw: dict[str, object], seed: int
          ) -> tuple[float, np.ndarray]:
    """One episode of ``policy`` in the single env, through ``predict``: its reward and
    the carbody centre accelerations (vertical, lateral) of every step."""
    env = gym.make(ENV_ID, **kw)
    obs, info = env.reset(seed=seed)
    total, done, acc = 0.0, False, []
    while not done:
        a, state = policy.predict(obs)
        assert state is None and a.shape == env.action_space.shape
        obs, r, te, tr, info = env.step(a)
        acc.append(np.asarray(info["carbody_acc_m_s2"], dtype=float))
        total += float(r)
        done = te or tr
    env.close()
    return total, np.array(acc)


def test_evaluate_policy_runs_a_shipped_policy() -> None:
    """SB3's evaluate_policy on the SB3 vector env gives the episode rewards of a plain
    single-env loop on the same seeds (two code paths: batched adapter vs gym.make)."""
    import warnings

    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecMonitor

    from capsule_gym.envs.sb3 import make_sb3_vec_env

    kw = policy_env_kwargs(SHIPPED, speed_kmh=600.0, duration_s=1.0)
    policy = PolicyController(SHIPPED)
    venv = VecMonitor(make_sb3_vec_env(num_envs=2, **kw))  # docs/policies.md's recipe
    venv.seed(123)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rewards, _ = evaluate_policy(policy, venv, n_eval_episodes=2,
                                     return_episode_rewards=True)
    assert not [w for w in caught if "Monitor" in str(w.message)]  # SB3's Monitor warning
    venv.close()
    loop = sorted(_loop(PolicyController(SHIPPED), kw, s)[0] for s in (123, 124))
    assert sorted(rewards) == pytest.approx(loop, rel=1e-5)


def test_predict_batches_and_refuses_stochastic() -> None:
    policy = PolicyController(SHIPPED)
    obs = np.zeros((3, 42), dtype=np.float32)
    a, _ = policy.predict(obs, episode_start=np.ones(3, dtype=bool))
    assert a.shape == (3, 6) and np.all(np.abs(a) <= 1.0)
    one, _ = policy.predict(obs[0])
    assert one.shape == (6,)
    with pytest.raises(ValueError, match="deterministic"):
        policy.predict(obs, deterministic=False)


def test_evaluate_command_matches_a_single_env_loop(tmp_path: Path) -> None:
    """``capsule-gym evaluate`` (batched vector env, run_episodes) against the RMS of the
    accelerations a plain single-env loop sees, same seed."""
    r = subprocess.run([sys.executable, "-m", "capsule_gym", "evaluate", "--policy",
                        str(SHIPPED), "--episodes", "1", "--seed", "77", "--duration-s", "1",
                        "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    kw = policy_env_kwargs(SHIPPED, speed_kmh=600.0, duration_s=1.0, irregularity="paper",
                           coil_ripple=True)
    _, acc = _loop(PolicyController(SHIPPED), kw, 77)
    rms = 1e3 * np.sqrt(np.mean(acc ** 2, axis=0))
    ep = out["episodes"][0]
    assert ep["rms_vertical_mm_s2"] == pytest.approx(rms[0], rel=1e-6)
    assert ep["rms_lateral_mm_s2"] == pytest.approx(rms[1], rel=1e-6)
    assert out["summary"]["rms_vertical_mm_s2"]["ci95"] is None  # one episode
    text = subprocess.run([sys.executable, "-m", "capsule_gym", "evaluate", "--policy",
                           str(SHIPPED), "--episodes", "2", "--duration-s", "0.5"],
                          capture_output=True, text=True, timeout=300)
    assert text.returncode == 0 and "rms_vertical_mm_s2" in text.stdout


def test_evaluate_one_step_episodes(capsys: pytest.CaptureFixture[str]) -> None:
    """``capsule-gym evaluate --policy policies/A --episodes 2 --duration-s 0.01`` (one
    control step) crashed in Sperling's Wz; now it prints every metric, the Wz as NaN (null
    in the JSON, which stays valid JSON) and says why."""
    from capsule_gym.cli import main

    args = ["evaluate", "--policy", str(SHIPPED), "--episodes", "2", "--duration-s", "0.01"]
    assert main([*args, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [e["steps"] for e in out["episodes"]] == [1, 1]
    assert out["summary"]["sperling_wz_vertical"]["mean"] is None
    assert out["summary"]["rms_vertical_mm_s2"]["mean"] > 0
    assert "needs at least 2 samples" in out["episodes"][0]["not_computed"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "not computed (2/2 episodes): sperling_vertical, sperling_lateral" in text


def test_evaluate_refuses_a_wrong_design_and_a_missing_path(tmp_path: Path) -> None:
    from capsule_gym.studies.policy_eval import evaluate

    with pytest.raises(ConfigError, match="trained for design 'A', not 'B'"):
        evaluate(SHIPPED, design="B", episodes=1, duration_s=0.1)
    with pytest.raises(ConfigError, match="neither a file or folder here nor a shipped"):
        evaluate(tmp_path / "nothing", episodes=1)


def test_a_shipped_policy_by_name_from_another_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """``--policy A_sensors`` from a folder without ``policies/`` runs the installed
    package's policy; a name that is neither a path nor shipped fails in one line that lists
    the shipped folders' names (read here from the package's folder listing) and does not
    offer the rejected value."""
    names = sorted(p.name for p in shipped_policy_dir().iterdir()
                   if (p / "meta.json").is_file())
    from capsule_gym.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "--policy", "A_sensors", "--episodes", "1", "--duration-s",
                 "0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert Path(out["path"]).resolve() == (shipped_policy_dir() / "A_sensors").resolve()
    assert out["observation"] == "sensors"
    assert main(["evaluate", "--policy", "policies/A"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    allowed = err.split("allowed:", 1)[1]
    assert "policies/A" not in allowed
    assert allowed.rstrip().endswith(", ".join(names))


def test_evaluate_records_a_video(tmp_path: Path) -> None:
    pytest.importorskip("moviepy")
    import warnings

    from capsule_gym.studies.policy_eval import evaluate

    (tmp_path / "video").mkdir()  # as the CLI's --video check leaves it: new and empty
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = evaluate(SHIPPED, episodes=1, duration_s=0.2, video=tmp_path / "video",
                       baseline=False)
    assert not [w for w in caught if "Overwriting" in str(w.message)]
    assert [p.suffix for p in (tmp_path / "video").iterdir()] == [".mp4"]
    assert res["video"] == str(tmp_path / "video")


@pytest.fixture(scope="module")
def named_benchmark(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """A short benchmark with three user rows (``--policy NAME=...``), run from a folder
    without ``policies/``: the shipped A by name (``full``), the shipped folder of
    ``<design>/`` policies, and A_sensors by name (``sensors``)."""
    from capsule_gym.studies.benchmark import run_benchmark

    out = tmp_path_factory.mktemp("named")
    cwd = os.getcwd()
    os.chdir(out)
    try:
        info = run_benchmark(out / "b", designs=["A", "B"], speeds=[600.0], n_seeds=2,
                             controllers=["passive"], duration_s=0.5, scenarios=["paper"],
                             policies={"mine": "A", "all": shipped_policy_dir(),
                                       "sens": "A_sensors"}, seeds_role="validate")
    finally:
        os.chdir(cwd)
    return out / "b", info


def test_benchmark_takes_named_policies_of_one_design(
        tmp_path: Path, named_benchmark: tuple[Path, dict[str, Any]]) -> None:
    """A single-design policy runs on its own design's cells only; a folder of <design>/
    policies on every design; both beside the built-in rows."""
    from capsule_gym.studies.benchmark import run_benchmark

    out, info = named_benchmark
    keys = set(info["tables"]["paper"])
    assert ("mine", "A", 600.0) in keys and ("mine", "B", 600.0) not in keys
    assert {("all", "A", 600.0), ("all", "B", 600.0)} <= keys
    # the named copy of the shipped A policy gives the rows of the built-in one
    ref = run_benchmark(tmp_path / "ref", designs=["A"], speeds=[600.0], n_seeds=2,
                        controllers=["passive", "policy"], duration_s=0.5, scenarios=["paper"],
                        seeds_role="validate")
    assert info["tables"]["paper"][("mine", "A", 600.0)]["rms_acc_vertical"] == \
        ref["tables"]["paper"][("policy", "A", 600.0)]["rms_acc_vertical"]
    js = json.loads((out / "benchmark.json").read_text())
    assert {e["controller"] for e in js["scenarios"]["paper"]} == \
        {"passive", "mine", "all", "sens"}
    with pytest.raises(ConfigError, match="cannot name a policy row"):
        run_benchmark(tmp_path, designs=["A"], policies={"lqr": SHIPPED})
    with pytest.raises(ConfigError, match="holds no policy for the designs run"):
        run_benchmark(tmp_path, designs=["B"], policies={"mine": SHIPPED})
    with pytest.raises(ConfigError, match="shipped policy's name: A, "):
        run_benchmark(tmp_path, designs=["A"], policies={"mine": "no_such_policy"})


def test_user_policies_are_classed_by_what_they_read(
        named_benchmark: tuple[Path, dict[str, Any]]) -> None:
    """A user's row is marked (privileged) exactly when the observation recorded in its
    meta.json holds the simulator's state (the ``q`` field of the full modes), as the
    built-in rows are: the shipped A (``full``) is, A_sensors (``sensors``) is not."""
    from capsule_gym.envs.sensors import information_class, observation_structure

    out, _ = named_benchmark
    md = (out / "benchmark.md").read_text()
    for name, folder in (("mine", "A"), ("all", "A"), ("sens", "A_sensors")):
        obs = json.loads((shipped_policy_dir() / folder / "meta.json").read_text())[
            "observation"]
        reads_state = "q" in observation_structure(obs)
        assert (f"| {name} (privileged) | A |" in md) is reads_state, (name, obs)
        assert (f"| {name} | A |" in md) is not reads_state, (name, obs)
        assert (information_class(obs) == "privileged") is reads_state


def test_information_classes_follow_what_the_mode_reads() -> None:
    """Every observation mode's class: privileged iff it holds the simulator's state
    (``q``, ``dq``), else sensors with or without the preview as the mode has it; a bad
    mode is one line naming ``observation``."""
    from capsule_gym.envs.sensors import (
        INFORMATION_CLASSES,
        OBSERVATION_MODES,
        information_class,
        observation_structure,
    )

    assert set(OBSERVATION_MODES) == {"full", "full_preview", "sensors", "sensors_preview",
                                      "privileged"}
    for mode in OBSERVATION_MODES:
        fields = observation_structure(mode)
        want = ("privileged" if "q" in fields or "dq" in fields
                else "sensors_preview" if "preview_vertical" in fields else "sensors")
        assert information_class(mode) == want and want in INFORMATION_CLASSES
    with pytest.raises(ValueError, match="observation: 'oracle'"):
        information_class("oracle")


def test_evaluate_defaults_give_the_benchmark_row(
        named_benchmark: tuple[Path, dict[str, Any]]) -> None:
    """``evaluate`` with its defaults (only the short duration given) gives the benchmark's
    row of the same policy on the same seeds (the validation seeds: the benchmark's own
    sealed test seeds are read by the benchmark alone), and passive's row as its baseline, although
    A_sensors was trained on varied vehicles (``variation: realistic``)."""
    from capsule_gym.studies.policy_eval import evaluate

    _, info = named_benchmark
    assert json.loads((shipped_policy_dir() / "A_sensors" / "meta.json").read_text())[
        "env_kwargs"]["variation"] == "realistic"
    res = evaluate("A_sensors", episodes=2, duration_s=0.5)
    table = info["tables"]["paper"]
    assert [e["seed"] for e in res["episodes"]] == [900_000, 900_001]
    assert res["env_kwargs"]["variation"] == "none"
    for ax in ("vertical", "lateral"):
        got = res["summary"][f"rms_{ax}_mm_s2"]["mean"]
        assert got == pytest.approx(1e3 * table[("sens", "A", 600.0)][f"rms_acc_{ax}"][0],
                                    rel=1e-9)
        base = res["passive"][f"rms_{ax}_mm_s2"]["mean"]
        assert base == pytest.approx(1e3 * table[("passive", "A", 600.0)][f"rms_acc_{ax}"][0],
                                     rel=1e-9)
        assert res["change_vs_passive"][f"rms_{ax}_mm_s2"] == pytest.approx(got / base - 1)


@pytest.mark.parametrize("bad", ["noequals", "=x", "a="])
def test_benchmark_policy_entries_need_name_and_path(bad: str, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    from capsule_gym.cli import main

    assert main(["benchmark", "--policy", bad, "--out", str(tmp_path)]) == 2
    assert "expected NAME=PATH" in capsys.readouterr().err


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny PPO training run (model.zip, vecnormalize.pkl, meta.json, safe format)."""
    from capsule_gym.control.training import train

    out = tmp_path_factory.mktemp("ppo")
    return train("ppo", "A", out, timesteps=64, progress_bar=False, select=False,
                 overrides={"n_envs": 2, "n_steps": 32, "batch_size": 32},
                 env_overrides={"duration_s": 0.5}, eval_freq=10**9, checkpoint_freq=10**9)


def test_training_rounds_to_whole_rollouts(ppo_run: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """SB3's PPO runs whole rollouts (n_steps x n_envs = 64): what it reports it ran is what
    whole_rollouts said it would."""
    from stable_baselines3 import PPO

    from capsule_gym.control.training import whole_rollouts
    from capsule_gym.envs.sb3 import make_sb3_vec_env

    model = PPO("MlpPolicy", make_sb3_vec_env(num_envs=2, duration_s=0.5), n_steps=32,
                batch_size=32, device="cpu")
    assert whole_rollouts(model, 100, "ppo") == 128
    assert "100 steps asked, 128 run" in capsys.readouterr().err
    model.learn(100)
    assert model.num_timesteps == 128
    assert whole_rollouts(model, 128) == 128
    meta = json.loads((ppo_run / "meta.json").read_text())
    assert meta["trained_timesteps"] == 64


def test_sb3_zip_runs_with_allow_pickle_only(ppo_run: Path) -> None:
    zipped = ppo_run / "model.zip"
    with pytest.raises(ConfigError, match="SB3 pickles"):
        PolicyController(zipped)
    a = PolicyController(zipped, allow_pickle=True)
    b = PolicyController(ppo_run)  # the same model in the safe format
    obs = np.random.default_rng(0).normal(size=(4, 42)).astype(np.float32)
    assert np.allclose(a.predict(obs)[0], b.predict(obs)[0], atol=1e-5)


def test_finetune_starts_from_the_shipped_actor(tmp_path: Path) -> None:
    """Fine-tuning for fewer steps than learning_starts updates nothing: the exported
    actor is the shipped one, tensor for tensor (read back from both files)."""
    from safetensors.numpy import load_file

    from capsule_gym.control.training import train

    run = train("td3", "A", tmp_path / "ft", conf_file=SHIPPED / "config.yml",
                init_policy=SHIPPED, timesteps=16, progress_bar=False, select=False,
                env_overrides={"duration_s": 0.5}, eval_freq=10**9, checkpoint_freq=10**9)
    mine, theirs = load_file(str(run / "policy.safetensors")), \
        load_file(str(SHIPPED / "policy.safetensors"))
    assert set(mine) == set(theirs)
    for k in theirs:
        assert np.array_equal(mine[k], theirs[k]), k
    meta = json.loads((run / "meta.json").read_text())
    assert meta["init_policy"]
    import hashlib  # the run records its weights' digest (a mixed-up meta.json is refused)

    assert meta["weights_sha256"] == hashlib.sha256(
        (run / "policy.safetensors").read_bytes()).hexdigest()


def test_finetune_refuses_another_architecture(tmp_path: Path) -> None:
    from capsule_gym.control.training import train

    with pytest.raises(ConfigError, match="init_policy: .* has hidden layers"):
        train("td3", "A", tmp_path / "ft", init_policy=SHIPPED, timesteps=16,
              conf_file=SHIPPED / "config.yml", progress_bar=False, select=False,
              overrides={"policy_kwargs": "dict(net_arch=[8])"},
              env_overrides={"duration_s": 0.5}, eval_freq=10**9, checkpoint_freq=10**9)
