"""Training survives faults: atomic checkpoints, resume past corrupt ones, evaluation history
kept across restarts, statistics required, SIGTERM / SIGINT saved with the usual status."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from capsule_gym import ENV_ID  # noqa: E402
from capsule_gym.config import ConfigError  # noqa: E402
from capsule_gym.control.checkpoints import save_checkpoint  # noqa: E402
from capsule_gym.control.training import train  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
#: a tiny PPO: 2 envs x 64 steps per rollout, 0.5 s episodes, normalisation on
TINY = {ENV_ID: {
    "n_timesteps": 1_000_000, "policy": "MlpPolicy", "n_envs": 2, "normalize": True,
    "n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[16, 16])",
    "env_kwargs": {"design": "A", "speed_kmh": 600.0, "duration_s": 0.5, "coil_ripple": False},
}}


@pytest.fixture(scope="module")
def conf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    f = tmp_path_factory.mktemp("conf") / "tiny_ppo.yml"
    f.write_text(yaml.safe_dump(TINY))
    return f


def _train(out: Path, conf: Path, steps: int) -> Path:
    return train("ppo", "A", out, timesteps=steps, conf_file=conf, eval_freq=256,
                 checkpoint_freq=256, n_eval_episodes=2, progress_bar=False, select=False)


@pytest.fixture(scope="module")
def base_run(conf: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """512 steps: checkpoints and evaluations at 256 and 512."""
    return _train(tmp_path_factory.mktemp("base") / "run", conf, 512)


def _copy(run: Path, tmp: Path) -> Path:
    dst = tmp / "run"
    shutil.copytree(run, dst)
    return dst


def _evals(run: Path) -> tuple[list[int], np.ndarray]:
    with np.load(run / "eval" / "evaluations.npz") as d:
        return [int(t) for t in d["timesteps"]], np.array(d["results"])


def test_checkpoint_files_are_written_atomically(base_run: Path, tmp_path: Path) -> None:
    """A save that dies half-way leaves no model file (and no temporary); the model file is
    written last, so a crash while saving the statistics leaves no model file either."""
    import pickle

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from capsule_gym.envs.sb3 import make_sb3_vec_env

    model = PPO.load(str(base_run / "checkpoints" / "model_512_steps.zip"), device="cpu")
    vecnorm = VecNormalize.load(
        str(base_run / "checkpoints" / "model_vecnormalize_512_steps.pkl"),
        make_sb3_vec_env(num_envs=2, **TINY[ENV_ID]["env_kwargs"]))
    folder = tmp_path / "ck"

    def dies_half_way(f, *a, **k):  # type: ignore[no-untyped-def]
        f.write(b"PK\x03\x04 half a zip")
        raise OSError("disk full")

    real_save = model.save
    model.save = dies_half_way  # type: ignore[method-assign]
    with pytest.raises(OSError, match="disk full"):
        save_checkpoint(model, folder, vecnorm)
    assert not (folder / "model_512_steps.zip").exists()
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]
    model.save = real_save  # type: ignore[method-assign]
    with pytest.raises((pickle.PicklingError, AttributeError, TypeError)):
        save_checkpoint(model, folder, lambda: None)  # statistics that cannot be saved
    assert not (folder / "model_512_steps.zip").exists()
    path = save_checkpoint(model, folder, vecnorm)
    with zipfile.ZipFile(path) as zf:
        assert zf.testzip() is None and "data" in zf.namelist()


def test_resume_skips_corrupt_checkpoints(base_run: Path, conf: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """A 0-byte and a truncated checkpoint (what kill -9 during SB3's own writes left) are
    named and skipped; resume takes the newest complete one and a rerun is not wedged."""
    run = _copy(base_run, tmp_path)
    ck = run / "checkpoints"
    (ck / "model_768_steps.zip").write_bytes(b"")
    shutil.copy(ck / "model_vecnormalize_512_steps.pkl",
                ck / "model_vecnormalize_768_steps.pkl")
    data = (ck / "model_512_steps.zip").read_bytes()
    (ck / "model_512_steps.zip").write_bytes(data[: len(data) // 2])
    _train(run, conf, 768)
    err = capsys.readouterr().err
    assert ("skipped corrupt checkpoints: model_768_steps.zip (empty), model_512_steps.zip "
            "(truncated or not a") in err
    assert "resuming from model_256_steps.zip (256 steps)" in err
    assert json.loads((run / "meta.json").read_text())["trained_timesteps"] >= 768
    steps, _ = _evals(run)
    assert steps == sorted(set(steps)) and steps[0] == 256 and steps[-1] >= 768
    _train(run, conf, 1024)  # the same command again: the rewritten 768 is complete now
    err = capsys.readouterr().err
    assert "resuming from model_768_steps.zip" in err and "skipped" not in err


def test_evaluation_history_survives_restart(base_run: Path, conf: Path,
                                             tmp_path: Path) -> None:
    run = _copy(base_run, tmp_path)
    old_steps, old_res = _evals(run)
    assert old_steps == [256, 512]
    _train(run, conf, 1024)
    steps, res = _evals(run)
    assert steps == [256, 512, 768, 1024]
    np.testing.assert_array_equal(res[:2], old_res)  # the evaluations before the restart


def test_resume_without_statistics_is_refused(base_run: Path, conf: Path,
                                              tmp_path: Path) -> None:
    run = _copy(base_run, tmp_path)
    (run / "checkpoints" / "model_vecnormalize_512_steps.pkl").unlink()
    with pytest.raises(ConfigError, match="model_512_steps.zip has no normalisation "
                                          "statistics") as exc:
        _train(run, conf, 768)
    assert "\n" not in str(exc.value)
    r = subprocess.run([sys.executable, "-m", "capsule_gym", "train", "--algo", "ppo",
                        "--conf-file", str(conf), "--out", str(run), "--timesteps", "768",
                        "--no-progress", "--no-select"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    assert r.stderr.strip().count("\n") == 0 and "normalisation statistics" in r.stderr


@pytest.mark.parametrize("sig,status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_saves_a_checkpoint_and_exits(conf: Path, tmp_path: Path,
                                             sig: signal.Signals, status: int) -> None:
    """SIGTERM / SIGINT mid-run: a complete checkpoint, one line, status 128 + signal, no
    traceback; the same command then resumes from that checkpoint."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "capsule_gym", "train", "--algo", "ppo", "--design",
           "A", "--conf-file", str(conf), "--timesteps", "1000000", "--out", str(out),
           "--no-progress", "--no-select", "--eval-freq", "100000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while time.time() - t0 < 240 and not (out / "tb").exists():  # learn() has started
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        time.sleep(0.2)
    time.sleep(2.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == status, err[-2000:]
    assert "Traceback" not in err
    # beside the note on whole rollouts (train: ... steps asked, ... run), one line
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("train: ")]
    assert len(lines) == 1, err
    name = sig.name
    assert f"capsule-gym train: interrupted by {name} at " in lines[0]
    steps = int(lines[0].split(" at ")[1].split()[0])
    ckpt = out / "checkpoints" / f"model_{steps}_steps.zip"
    assert 0 < steps < 1_000_000 and f"saved checkpoints/{ckpt.name}" in lines[0]
    with zipfile.ZipFile(ckpt) as zf:
        assert zf.testzip() is None
    assert (out / "checkpoints" / f"model_vecnormalize_{steps}_steps.pkl").is_file()
    cmd[cmd.index("1000000")] = str(steps + 128)
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"resuming from {ckpt.name} ({steps} steps)" in r.stderr


def test_a_second_training_on_a_held_folder_is_refused(conf: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    """Two ``capsule-gym train --out R`` at once both ran, into the same checkpoints. Now,
    while a training runs (here: from its first step, through a callback), a second
    ``capsule-gym train`` on its folder refuses before any work, in one line naming the
    folder and the holder (pid, host, start time); the first then finishes."""
    from stable_baselines3.common.callbacks import BaseCallback

    from capsule_gym.cli import main

    run = tmp_path / "run"
    second: dict[str, object] = {}

    class SecondCommand(BaseCallback):
        def _on_step(self) -> bool:
            capsys.readouterr()
            second["status"] = main(["train", "--algo", "ppo", "--conf-file", str(conf),
                                     "--out", str(run), "--timesteps", "128",
                                     "--no-progress", "--no-select"])
            second["err"] = capsys.readouterr().err.strip()
            second["files"] = sorted(p.name for p in (run / "checkpoints").glob("*"))
            return False  # the first run ends here

    train("ppo", "A", run, timesteps=128, conf_file=conf, eval_freq=10_000,
          checkpoint_freq=10_000, n_eval_episodes=2, progress_bar=False, select=False,
          extra_callbacks=[SecondCommand()])
    err = str(second["err"])
    assert second["status"] == 2 and err.count("\n") == 0, err
    assert err.startswith(f"capsule-gym train: error: out: {run} is in use by "
                          f"capsule-gym train (pid {os.getpid()} on host "), err
    assert ", started 20" in err and err.endswith("UTC); wait for it to end, or choose "
                                                  "another folder")
    assert second["files"] == []  # the second wrote nothing
    assert json.loads((run / "meta.json").read_text())["algo"] == "ppo"  # the first ended


def test_a_killed_holder_leaves_no_stale_lock(tmp_path: Path) -> None:
    """The folder lock is the OS's (flock): a holder killed with -9 releases it, and its
    lock file is no checkpoint."""
    from capsule_gym.control.checkpoints import find_resume_checkpoint
    from capsule_gym.io import FolderLocked, lock_folder

    run = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from capsule_gym.io import lock_folder\n"
         "with lock_folder(sys.argv[1], 'capsule-gym train'):\n"
         "    print('ready', flush=True); sys.stdin.readline()\n", str(run)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "ready"
        with pytest.raises(FolderLocked, match=f"pid {holder.pid} on host"), \
                lock_folder(run, "test"):
            pass
    finally:
        holder.kill()
        holder.communicate(timeout=60)
    with lock_folder(run, "test"):
        assert find_resume_checkpoint(run, normalize=False) is None


def test_a_finished_run_without_checkpoints_is_not_retrained_silently(
        base_run: Path, conf: Path, tmp_path: Path) -> None:
    """Resuming a run whose checkpoints are all gone but whose policy exists retrained from
    0 and overwrote it. Now it is refused in one line offering ``--restart``; with
    ``restart`` the run starts from 0, and the old run's checkpoints and evaluation history,
    which a later resume and the selection would have taken as this run's, are removed."""
    run = _copy(base_run, tmp_path)
    ckpts = sorted(p.name for p in (run / "checkpoints").iterdir())
    shutil.rmtree(run / "checkpoints")
    before = {f: (run / f).read_bytes() for f in ("policy.safetensors", "meta.json")}
    with pytest.raises(ConfigError, match="no checkpoint to resume from.*--restart") as exc:
        _train(run, conf, 768)
    assert "\n" not in str(exc.value)
    assert {f: (run / f).read_bytes() for f in before} == before
    shutil.copytree(base_run / "checkpoints", run / "checkpoints")
    assert "model_512_steps.zip" in ckpts
    train("ppo", "A", run, timesteps=128, conf_file=conf, eval_freq=10_000,
          checkpoint_freq=10_000, n_eval_episodes=2, progress_bar=False, select=False,
          restart=True)
    assert json.loads((run / "meta.json").read_text())["trained_timesteps"] == 128
    # only this run's: its one evaluation and checkpoint, at its end (128 < eval_freq)
    assert {p.name for p in (run / "checkpoints").glob("model_*_steps.*")} == \
        {"model_128_steps.zip", "model_vecnormalize_128_steps.pkl"}
    with np.load(run / "eval" / "evaluations.npz") as ev:  # not the old run's history
        assert [int(t) for t in ev["timesteps"]] == [128]


def test_a_second_signal_says_the_steps_since_the_checkpoint_are_lost(tmp_path: Path
                                                                      ) -> None:
    """A second SIGTERM stops training at once (no checkpoint) and used to exit with a bare
    "interrupted"; now its one line says how many steps since the last checkpoint are lost,
    and the status is 128 + SIGTERM."""
    from capsule_gym.control.training import TrainingInterrupted, _learn

    class Model:  # what _learn needs of an SB3 model: learn() and num_timesteps
        num_timesteps = 0

        def learn(self, steps: int, **kw: object) -> None:
            self.num_timesteps = 300  # 44 steps past the checkpoint at 256
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the second signal's handler raises before this ends
            raise AssertionError("not stopped by the second signal")

    stop = {"signum": None, "saved": 256}
    try:
        _learn(Model(), 1000, None, stop, tmp_path, None, False, False, "ppo")
    except BaseException as caught:  # a bare KeyboardInterrupt before: caught here too
        exc = caught
    assert isinstance(exc, TrainingInterrupted), repr(exc)
    assert exc.exit_code == 143
    assert str(exc) == (
        "stopped at once by a second SIGTERM at 300 steps: the 44 steps since the last "
        "checkpoint (checkpoints/model_256_steps.zip) are lost; run the same command again "
        "to resume from it")
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler is restored
