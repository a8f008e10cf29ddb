"""SB3 training end to end: train, save, load, evaluate, resume, and bad inputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from capsule_gym import ENV_ID  # noqa: E402
from capsule_gym.config import ConfigError  # noqa: E402
from capsule_gym.control.evaluate import run_episodes  # noqa: E402
from capsule_gym.control.hyperparams import load_hyperparams  # noqa: E402
from capsule_gym.control.policy import PolicyController  # noqa: E402
from capsule_gym.control.training import train  # noqa: E402
from capsule_gym.envs.settings import make_settings  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sac") / "run"
    train("sac", "B", out, timesteps=2500, eval_freq=1000, checkpoint_freq=1000,
          progress_bar=False, select=False)
    return out


def test_sac_train_save_load_evaluate(sac_run: Path) -> None:
    for f in ("policy.json", "policy.safetensors", "model.zip", "vecnormalize.pkl",
              "meta.json", "config.yml"):
        assert (sac_run / f).is_file(), f
    meta = json.loads((sac_run / "meta.json").read_text())
    assert meta["algo"] == "sac" and meta["design"] == "B"
    # the settings the policy depends on, resolved (configs/agents/sac.yml trains on the
    # default env, so the actuator limits are configs/env.yaml's)
    es = meta["env_settings"]
    assert es["design"] == "B" and es["control_hz"] == 100.0 and es["observation"] == "full"
    act = yaml.safe_load((ROOT / "configs" / "env.yaml").read_text())["actuator"]
    assert es["env.actuator.vertical_force_max_kN"] == act["vertical_force_max_kN"]
    assert meta["env_params"]["actuator"]["lateral_force_max_kN"] == act["lateral_force_max_kN"]
    assert "/tmp" not in meta["command"] and "/tmp" not in meta["hyperparams_file"]
    assert meta["trained_timesteps"] >= 2500
    assert (sac_run / "eval" / "evaluations.npz").is_file()
    assert list((sac_run / "checkpoints").glob("model_*_steps.zip"))
    assert list((sac_run / "tb").iterdir())  # TensorBoard logs
    kw = {**meta["env_kwargs"], "duration_s": 1.0}
    pol = PolicyController(sac_run, make_settings(**kw))
    ms = run_episodes(pol.act, [3, 4], kw)
    assert all(np.isfinite(m.rms_acc_vertical) for m in ms)


def test_ppo_train_save_load_evaluate(tmp_path: Path) -> None:
    out = tmp_path / "ppo"
    train("ppo", "A", out, timesteps=4096, eval_freq=4096, progress_bar=False, select=False)
    meta = json.loads((out / "meta.json").read_text())
    pol = PolicyController(out, make_settings(**{**meta["env_kwargs"], "duration_s": 1.0}))
    a = pol.act(np.zeros(42, dtype=np.float32))
    assert a.shape == (6,)


def test_sac_resume_keeps_the_replay_buffer(sac_run: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    """Resume (in process) from the newest checkpoint with its replay buffer and
    statistics; interruption and corrupt checkpoints: tests/control/test_training_faults.py."""
    import shutil

    run = tmp_path / "run"
    shutil.copytree(sac_run, run)
    newest = max(int(p.name.split("_")[1]) for p in (run / "checkpoints").glob("model_*_steps.zip"))
    train("sac", "B", run, timesteps=newest + 600, eval_freq=1000, checkpoint_freq=1000,
          progress_bar=False, select=False)
    err = capsys.readouterr().err
    assert f"resuming from model_{newest}_steps.zip ({newest} steps, replay buffer of " in err
    n = int(err.split("replay buffer of ")[1].split()[0])
    n_envs = yaml.safe_load((run / "config.yml").read_text())[ENV_ID]["n_envs"]
    # every transition before the checkpoint's step (SB3 stores a step's transitions after
    # the callbacks, so the checkpointing step's own are not in it)
    assert n == newest - n_envs
    assert json.loads((run / "meta.json").read_text())["trained_timesteps"] >= newest + 600


def test_command_is_recorded_with_portable_paths(tmp_path: Path) -> None:
    from capsule_gym.control.training import portable_command

    run = tmp_path / "runs" / "x"
    cmd = portable_command(["capsule-gym", "train", "--out", str(run), "--conf-file",
                            str(run / "c.yml"), "--design", "A"], run)
    assert cmd == "capsule-gym train --out <run> --conf-file <run>/c.yml --design A"
    cmd = portable_command(["capsule-gym", "train", "--conf-file", "/opt/secret/ppo.yml",
                            "--out", str(ROOT / "runs" / "y")], run)
    assert cmd == "capsule-gym train --conf-file <outside>/ppo.yml --out runs/y"


def test_unknown_algo() -> None:
    with pytest.raises(ConfigError, match="algo: 'dqn' is not known; allowed values: sac, ppo"):
        load_hyperparams("dqn")


def test_cli_unknown_algo_one_line() -> None:
    r = subprocess.run([sys.executable, "-m", "capsule_gym", "train", "--algo", "a2c"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "'a2c'" in r.stderr and "sac" in r.stderr


def test_missing_model(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="has no policy.json, policy.safetensors and "
                                          "meta.json"):
        PolicyController(tmp_path)


def test_corrupt_model(sac_run: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "meta.json").write_text((sac_run / "meta.json").read_text())
    (bad / "policy.json").write_text((sac_run / "policy.json").read_text())
    (bad / "policy.safetensors").write_bytes(b"not a safetensors file at all")
    with pytest.raises(ConfigError, match="policy.safetensors is corrupt"):
        PolicyController(bad)
    (bad / "policy.json").unlink()
    (bad / "model.zip").write_bytes(b"not a zip file at all")
    with pytest.raises(ConfigError, match="corrupt or not an SB3 sac model"):
        PolicyController(bad, allow_pickle=True)


def test_policy_for_another_design_or_observation(sac_run: Path) -> None:
    meta = json.loads((sac_run / "meta.json").read_text())
    kw = {**meta["env_kwargs"], "duration_s": 1.0}
    with pytest.raises(ConfigError, match="trained for design='B', the environment has "
                                          "design='C'"):
        PolicyController(sac_run, make_settings(**{**kw, "design": "C"}))
    with pytest.raises(ConfigError, match="observation='full'.*observation='sensors'"):
        PolicyController(sac_run, make_settings(**{**kw, "observation": "sensors"}))


def test_rl_zoo3_reads_the_config(tmp_path: Path) -> None:
    pytest.importorskip("rl_zoo3")
    r = subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID,
         "--gym-packages", "capsule_gym", "--conf-file", str(ROOT / "configs/agents/ppo.yml"),
         "-n", "1024", "--log-folder", str(tmp_path), "--seed", "0"],
        capture_output=True, text=True, timeout=600, env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr[-2000:]
    assert list(tmp_path.glob(f"ppo/{ENV_ID}_*/{ENV_ID}.zip"))


def test_select_best_picks_the_highest_validation_reward(sac_run: Path) -> None:
    from capsule_gym.control.selection import select_best

    best = select_best(sac_run, top=2, episodes=2, duration_s=1.0)
    meta = json.loads((best / "meta.json").read_text())
    sel = meta["selected"]
    assert sel["validation_mean_episode_reward"] == max(sel["candidates"].values())
    assert "final" in sel["candidates"] and len(sel["candidates"]) >= 2
    assert (best / "policy.json").is_file() and (best / "policy.safetensors").is_file()
    assert not (best / "model.zip").exists() and not (best / "vecnormalize.pkl").exists()
    PolicyController(best)  # loadable as shipped, without pickles


def test_a_short_run_evaluates_at_the_end_and_logs_when_not_on_a_terminal(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """A run shorter than its eval_freq still evaluates once, at its last step, and says
    what best/ is; with stdout not a terminal (captured here) it prints a line per
    evaluation, with the carbody RMS, and a line every LOG_EVERY steps with the steps per
    second."""
    import capsule_gym.control.training as training

    assert not sys.stdout.isatty()
    monkeypatch.setattr(training, "LOG_EVERY", 32)
    run = train("ppo", "A", tmp_path / "run", timesteps=64, progress_bar=False, select=False,
                overrides={"n_envs": 2, "n_steps": 32, "batch_size": 32},
                env_overrides={"duration_s": 0.3}, n_eval_episodes=1, eval_freq=10**9,
                checkpoint_freq=10**9)
    cap = capsys.readouterr()
    with np.load(run / "eval" / "evaluations.npz") as ev:
        assert [int(t) for t in ev["timesteps"]] == [64]  # one evaluation, at the end
    assert "64 steps, one evaluation, at the end" in cap.err
    lines = cap.out.splitlines()
    ev_line = [x for x in lines if x.startswith("train: evaluation at 64 steps")]
    assert len(ev_line) == 1 and "carbody RMS vertical / lateral" in ev_line[0], lines
    v, lat = (float(x) for x in ev_line[0].split("lateral ")[1].split(" mm/s^2")[0]
              .split(" / "))
    assert v > 0 and lat > 0
    steps = [x for x in lines if "steps/s" in x]
    assert [x.split(" steps,")[0] for x in steps] == ["train: 32", "train: 64"], lines


def test_train_refusals_leave_no_folder_and_come_before_torch(tmp_path: Path) -> None:
    """A bad --variation leaves no run folder; a missing --init-policy or evaluate --policy
    fails in one line before torch is imported (checked in a fresh interpreter)."""
    code = ("import sys; from capsule_gym.cli import main; "
            f"a = main(['train', '--variation', 'bogus', '--out', {str(tmp_path / 'r1')!r}]); "
            f"b = main(['train', '--init-policy', 'nope', '--out', {str(tmp_path / 'r2')!r}]); "
            "c = main(['evaluate', '--policy', 'nope']); "
            "print(a, b, c, 'torch' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, cwd=tmp_path)
    assert r.stdout.split() == ["2", "2", "2", "False"], (r.stdout, r.stderr)
    assert not (tmp_path / "r1").exists() and not (tmp_path / "r2").exists()
    err = r.stderr.splitlines()
    assert len(err) == 3 and "variation: 'bogus'" in err[0], err
    assert "init-policy: 'nope'" in err[1] and "policy: 'nope'" in err[2], err
