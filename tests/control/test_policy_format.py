"""Nothing runs code while reading a config or a policy: safe YAML, and a policy format
(safetensors weights, JSON architecture and statistics) that gives SB3's actions."""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from capsule_gym import ENV_ID  # noqa: E402
from capsule_gym.config import ConfigError  # noqa: E402
from capsule_gym.control.hyperparams import load_hyperparams  # noqa: E402
from capsule_gym.control.policy import PolicyController  # noqa: E402
from capsule_gym.control.policy_env import policy_env_kwargs, policy_meta  # noqa: E402
from capsule_gym.control.policy_format import POLICY_FILE, WEIGHTS_FILE, shipped_policy_dir  # noqa: E402
from capsule_gym.control.sb3_export import convert_sb3_policy  # noqa: E402
from capsule_gym.envs.settings import make_settings  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TINY_ENV = {"design": "A", "speed_kmh": 600.0, "duration_s": 0.5, "coil_ripple": False}


class _Evil:
    """Unpickling this creates the file ``marker`` (what a hostile pickle could do)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):  # type: ignore[no-untyped-def]
        return (os.system, (f"touch {self.marker}",))


def _sb3_folder(tmp: Path, algo: str) -> Path:
    """A freshly trained tiny SB3 model with VecNormalize, saved with SB3's own files."""
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from capsule_gym.envs.sb3 import make_sb3_vec_env

    torch.set_num_threads(1)
    venv = VecNormalize(make_sb3_vec_env(num_envs=2, **TINY_ENV), norm_reward=False)
    venv.seed(0)
    if algo == "ppo":
        model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, seed=0,
                        device="cpu", policy_kwargs={"net_arch": [32, 32]})
    else:
        cls = {"sac": sb3.SAC, "td3": sb3.TD3}[algo]
        model = cls("MlpPolicy", venv, learning_starts=64, buffer_size=1000, batch_size=32,
                    seed=0, device="cpu", policy_kwargs={"net_arch": [32, 32]})
    model.learn(256)
    run = tmp / f"sb3_{algo}"
    run.mkdir()
    model.save(str(run / "model.zip"))
    venv.save(str(run / "vecnormalize.pkl"))
    st = make_settings(**TINY_ENV)
    meta = {"algo": algo, "design": "A", **policy_meta(st, TINY_ENV)}
    (run / "meta.json").write_text(json.dumps(meta))
    return run


@pytest.fixture(scope="module", params=["ppo", "sac", "td3"])
def sb3_run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _sb3_folder(tmp_path_factory.mktemp(request.param), request.param)


def _observations(n: int) -> np.ndarray:
    """On-distribution observations (a short passive rollout) and wide random ones."""
    from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

    venv = CapsuleEDSVectorEnv(num_envs=4, **{**TINY_ENV, "control": "active"})
    obs, _ = venv.reset(seed=[1, 2, 3, 4])
    seen = []
    for _ in range(40):
        seen.append(obs.copy())
        obs, *_ = venv.step(np.zeros((4, 6), dtype=np.float32))
    rng = np.random.default_rng(0)
    return np.concatenate([*seen, rng.normal(0.0, 3.0, (n, 42)).astype(np.float32)])


def test_converted_policy_gives_sb3_deterministic_actions(sb3_run: Path,
                                                         tmp_path: Path) -> None:
    """The safe loader against SB3 itself (predict(deterministic=True) after VecNormalize's
    own normalize_obs), on 2160 observations, batched and one at a time."""
    import stable_baselines3 as sb3
    from stable_baselines3.common.vec_env import VecNormalize

    from capsule_gym.envs.sb3 import make_sb3_vec_env

    algo = json.loads((sb3_run / "meta.json").read_text())["algo"]
    model = getattr(sb3, algo.upper()).load(str(sb3_run / "model.zip"), device="cpu")
    vn = VecNormalize.load(str(sb3_run / "vecnormalize.pkl"),
                           make_sb3_vec_env(num_envs=1, **TINY_ENV))
    assert np.any(vn.obs_rms.var != 1.0)  # the statistics are not the identity
    safe = convert_sb3_policy(sb3_run, tmp_path / "safe")
    assert not (safe / "model.zip").exists() and not (safe / "vecnormalize.pkl").exists()
    pol = PolicyController(safe, make_settings(**TINY_ENV))
    obs = _observations(2000)
    ref, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    got = pol.act(obs)
    assert got.shape == ref.shape == (len(obs), 6)
    assert np.max(np.abs(got - ref)) <= 1e-6
    assert np.ptp(ref, axis=0).min() > 1e-3  # actions vary: the comparison means something
    for i in range(0, len(obs), 150):
        one, _ = model.predict(vn.normalize_obs(obs[i]), deterministic=True)
        assert np.max(np.abs(pol.act(obs[i]) - one)) <= 1e-6


def test_safe_format_never_unpickles(sb3_run: Path, tmp_path: Path) -> None:
    """Hostile pickles beside a safe policy are not read."""
    safe = convert_sb3_policy(sb3_run, tmp_path / "safe")
    marker = tmp_path / "pwned"
    (safe / "vecnormalize.pkl").write_bytes(pickle.dumps(_Evil(marker)))
    (safe / "model.zip").write_bytes(pickle.dumps(_Evil(marker)))
    PolicyController(safe, make_settings(**TINY_ENV)).act(np.zeros(42, np.float32))
    assert not marker.exists()
    data = json.loads((safe / POLICY_FILE).read_text())  # plain data, one tensor per layer
    assert data["format"] == "capsule-gym-policy" and data["normalization"]["clip_obs"] > 0
    assert (safe / WEIGHTS_FILE).read_bytes()[8:9] == b"{"  # safetensors: JSON header


def test_sb3_pickles_need_allow_pickle(sb3_run: Path, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    bad = tmp_path / "bad"
    bad.mkdir()
    for f in ("meta.json", "model.zip"):
        (bad / f).write_bytes((sb3_run / f).read_bytes())
    (bad / "vecnormalize.pkl").write_bytes(pickle.dumps(_Evil(marker)))
    with pytest.raises(ConfigError, match="holds only SB3 pickles.*allow_pickle=True") as exc:
        PolicyController(bad, make_settings(**TINY_ENV))
    assert "\n" not in str(exc.value)
    assert not marker.exists()
    # the explicit option loads a trusted SB3 folder (and would run a hostile one)
    pol = PolicyController(sb3_run, make_settings(**TINY_ENV), allow_pickle=True)
    assert pol.act(np.zeros(42, np.float32)).shape == (6,)
    with pytest.raises(ConfigError, match="is not a VecNormalize"):
        PolicyController(bad, make_settings(**TINY_ENV), allow_pickle=True)
    assert marker.exists()


def test_benchmark_refuses_pickles_without_the_flag(sb3_run: Path, tmp_path: Path) -> None:
    pdir = tmp_path / "pols"
    (pdir / "A").mkdir(parents=True)
    for f in ("meta.json", "model.zip", "vecnormalize.pkl"):
        (pdir / "A" / f).write_bytes((sb3_run / f).read_bytes())
    cmd = [sys.executable, "-m", "capsule_gym", "benchmark", "--designs", "A", "--speeds-kmh",
           "600", "--episodes", "2", "--controllers", "passive,policy", "--duration-s", "0.5",
           "--policy-dir", str(pdir), "--out", str(tmp_path / "out")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0, r.stderr
    assert "--allow-pickle" in r.stderr and "runs any code" in r.stderr
    r = subprocess.run([*cmd, "--allow-pickle"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    h = subprocess.run([sys.executable, "-m", "capsule_gym", "benchmark", "--help"],
                       capture_output=True, text=True, timeout=60)
    assert "--allow-pickle" in h.stdout and "pickles" in h.stdout


@pytest.mark.parametrize("override,name", [
    ({"control_hz": 50.0}, "control_hz"),
    ({"observation": "sensors"}, "observation"),
    ({"control": "passive"}, "control"),
    ({"design": "B"}, "design"),
    ({"config": {"env": {"actuator": {"vertical_force_max_kN": 1.0}}}},
     "env.actuator.vertical_force_max_kN"),
    ({"config": {"env": {"observation": {"acc_scale_m_s2": 1.0}}}},
     "env.observation.acc_scale_m_s2"),
])
def test_policy_refuses_other_env_settings(sb3_run: Path, tmp_path: Path, override: dict,
                                           name: str) -> None:
    safe = convert_sb3_policy(sb3_run, tmp_path / "safe")
    with pytest.raises(ConfigError, match=f"trained for {name}=") as exc:
        PolicyController(safe, make_settings(**{**TINY_ENV, **override}))
    assert "\n" not in str(exc.value)


def test_reward_is_checked_on_request(sb3_run: Path, tmp_path: Path) -> None:
    """A reward that differs does not change what the policy does: accepted by default (a
    benchmark scores all controllers with one reward), refused with check_reward=True."""
    safe = convert_sb3_policy(sb3_run, tmp_path / "safe")
    key = next(k for k, v in json.loads((safe / "meta.json").read_text())["env_params"]
               ["reward"].items() if isinstance(v, float) and v > 0)
    st = make_settings(**{**TINY_ENV, "config": {"env": {"reward": {key: 0.123}}}})
    PolicyController(safe, st)
    with pytest.raises(ConfigError, match=f"trained for env.reward.{key}="):
        PolicyController(safe, st, check_reward=True)


def test_policy_env_kwargs_restore_the_training_params(sb3_run: Path, tmp_path: Path) -> None:
    """A policy trained with other actuator and observation parameters than
    configs/env.yaml now holds runs with its own (the benchmark's path), and is refused in
    the default env; the reward stays the env's own."""
    safe = convert_sb3_policy(sb3_run, tmp_path / "safe")
    meta = json.loads((safe / "meta.json").read_text())
    for rec in (meta["env_params"]["actuator"], meta["env_settings"]):
        rec["lateral_force_max_kN" if rec is not meta["env_settings"]
            else "env.actuator.lateral_force_max_kN"] = 0.123
    meta["env_params"]["reward"] = {k: 7.0 for k in meta["env_params"]["reward"]}
    meta["env_params"]["actuator"]["retired_key"] = 1.0  # a key the schema no longer has
    (safe / "meta.json").write_text(json.dumps(meta))
    st = make_settings(**policy_env_kwargs(safe, speed_kmh=900.0))
    assert st.env.actuator.lateral_force_max_kN == 0.123 and st.speed_kmh == (900.0, 900.0)
    assert st.env.reward == make_settings(**TINY_ENV).env.reward
    PolicyController(safe, st)
    with pytest.raises(ConfigError, match="env.actuator.lateral_force_max_kN=0.123"):
        PolicyController(safe, make_settings(**TINY_ENV))


def test_a_recorded_training_reward_is_not_the_scenarios(sb3_run: Path, tmp_path: Path
                                                         ) -> None:
    """A run of an older env id records that id's reward preset in ``env_kwargs.config``
    (and a --config may record limits and sensors): the policy runs on the scenario's
    reward, limits and sensors (they were passed on, so the benchmark scored such a row with
    the training's reward), its other recorded config stays, and ``as_trained`` (the
    training's validation) keeps the recorded ones."""
    safe = convert_sb3_policy(sb3_run, tmp_path / "safe")
    meta = json.loads((safe / "meta.json").read_text())
    trained = {"reward": {"comfort_form": "log", "acc_scale_m_s2": 2e-4, "force_weight": 0.5},
               "limits": {"stroke_vertical_m": 0.04},
               "sensors": {"gap_noise_m": 3e-4},
               "actuator": {"bandwidth_hz": 0.0}}
    meta["env_kwargs"] = {**meta.get("env_kwargs", {}), "config": {"env": trained}}
    meta["env_params"]["actuator"]["bandwidth_hz"] = 0.0
    meta["env_settings"]["env.actuator.bandwidth_hz"] = 0.0
    (safe / "meta.json").write_text(json.dumps(meta))
    default = make_settings(**TINY_ENV).env
    st = make_settings(**policy_env_kwargs(safe, **TINY_ENV))
    assert st.env.reward == default.reward
    assert st.env.reward.comfort_form == "mean_square"  # configs/env.yaml's, not the record's
    assert (st.env.limits, st.env.sensors) == (default.limits, default.sensors)
    assert st.env.actuator.bandwidth_hz == 0.0  # what the policy does: its own
    PolicyController(safe, st)
    own = make_settings(**policy_env_kwargs(safe, as_trained=True, **TINY_ENV)).env
    assert (own.reward.comfort_form, own.reward.comfort_knee_m_s2, own.reward.force_weight) == (
        "log", 2e-4, 0.5)
    assert own.limits.stroke_vertical_m == 0.04 and own.sensors.gap_noise_m == 3e-4
    # a scenario's config replaces the record: its reward is the one used
    sc = {**TINY_ENV, "config": {"env": {"reward": {"stroke_weight": 3.0}}}}
    assert make_settings(**policy_env_kwargs(safe, **sc)).env.reward.stroke_weight == 3.0


def test_corrupt_or_foreign_policy_files(sb3_run: Path, tmp_path: Path) -> None:
    safe = convert_sb3_policy(sb3_run, tmp_path / "safe")
    good = (safe / WEIGHTS_FILE).read_bytes()
    (safe / WEIGHTS_FILE).write_bytes(good[: len(good) // 2])
    with pytest.raises(ConfigError, match="policy.safetensors is corrupt"):
        PolicyController(safe)
    (safe / WEIGHTS_FILE).write_bytes(good)
    spec = json.loads((safe / POLICY_FILE).read_text())
    spec["layers"][0]["op"] = "Eval"
    (safe / POLICY_FILE).write_text(json.dumps(spec))
    with pytest.raises(ConfigError, match="unknown layer 'Eval'"):
        PolicyController(safe)


@pytest.mark.parametrize("suffix", ["", "_preview", "_sensors", "_sensors_preview"])
def test_shipped_policies_are_in_the_safe_format(suffix: str) -> None:
    for d in ("A", "B", "C"):
        run = shipped_policy_dir() / f"{d}{suffix}"
        assert (run / POLICY_FILE).is_file() and (run / WEIGHTS_FILE).is_file()
        assert not list(run.glob("*.pkl")) and not list(run.glob("*.zip"))
        meta = json.loads((run / "meta.json").read_text())
        assert "/tmp" not in meta["command"] and not meta["command"].split()[0].startswith("/")
        assert meta["env_settings"]["design"] == d
        PolicyController(run, make_settings(**policy_env_kwargs(run)))


@pytest.mark.parametrize("suffix,observation,base", [
    ("_sensors", "sensors", "skyhook"),
    ("_sensors_preview", "sensors_preview", "robust_preview_lqg")])
def test_the_sensor_policies_record_their_vehicle_task(suffix: str, observation: str,
                                                       base: str) -> None:
    """The policies a vehicle could run read the sensors, were trained on varied vehicles
    under CapsuleEDS-v1, record the base controller they need with its gains, and are
    refused by the full-state env (one line naming the setting)."""
    from capsule_gym.control.factory import controller_with_env

    for d in ("A", "B", "C"):
        run = shipped_policy_dir() / f"{d}{suffix}"
        meta = json.loads((run / "meta.json").read_text())
        assert meta["observation"] == observation and meta["env_id"] == "CapsuleEDS-v1"
        assert meta["env_kwargs"]["variation"] == "realistic"
        assert meta["residual"]["controller"] == base and meta["residual"]["weights"]
        name = "sensor_policy" + ("_preview" if "preview" in suffix else "")
        ctl, kw = controller_with_env(name, {"design": d}, shipped_policy_dir())
        assert kw["observation"] == observation
        with pytest.raises(ConfigError, match="observation") as exc:
            PolicyController(run, make_settings(design=d, observation="full"))
        assert "\n" not in str(exc.value)


# ------------------------------------------------------------------ safe YAML

def test_hyperparameter_yaml_refuses_python_tags(tmp_path: Path) -> None:
    marker = tmp_path / "X"
    f = tmp_path / "evil.yml"
    f.write_text(f'{ENV_ID}: !!python/object/apply:os.system ["touch {marker}"]\n')
    with pytest.raises(ConfigError, match=r"tag .*python/object/apply:os.system.* is not "
                                          "allowed") as exc:
        load_hyperparams("ppo", f)
    assert "\n" not in str(exc.value)
    assert not marker.exists()
    r = subprocess.run([sys.executable, "-m", "capsule_gym", "train", "--algo", "ppo",
                        "--conf-file", str(f), "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0, r.stderr
    assert not marker.exists()
    f.write_text(f"{ENV_ID}: {{policy: !!python/name:os.system }}\n")
    with pytest.raises(ConfigError, match="is not allowed"):
        load_hyperparams("ppo", f)


def test_hyperparameter_yaml_keeps_rl_zoo3_scalar_tags(tmp_path: Path) -> None:
    f = tmp_path / "zoo.yml"
    f.write_text(f"{ENV_ID}:\n  n_timesteps: !!float 2e5\n  n_envs: !!int 4\n"
                 "  train_freq: !!python/tuple [1, episode]\n  policy: !!str MlpPolicy\n")
    hp = load_hyperparams("sac", f)
    assert hp == {"n_timesteps": 200000.0, "n_envs": 4, "train_freq": (1, "episode"),
                  "policy": "MlpPolicy"}
    assert isinstance(hp["n_timesteps"], float)
    for algo in ("ppo", "sac", "td3"):  # the shipped files read with the safe loader
        assert load_hyperparams(algo, ROOT / "configs" / "agents" / f"{algo}.yml")


def test_a_shipped_record_of_the_knees_former_name_is_still_checked(tmp_path: Path) -> None:
    """The shipped ``meta.json`` files record the reward's knee as
    ``env.reward.acc_scale_m_s2`` (its name before ``comfort_knee_m_s2``): they load as
    they are, and ``check_reward`` still compares the knee under its new name (accepted in
    the env it was trained in, refused in one line with another knee); a record giving both
    names with different values is refused in one line."""
    ship = shipped_policy_dir() / "A_sensors"
    meta = json.loads((ship / "meta.json").read_text())
    knee = meta["env_settings"]["env.reward.acc_scale_m_s2"]  # the record's own, unedited
    assert "env.reward.comfort_knee_m_s2" not in meta["env_settings"]
    env = {**TINY_ENV, "observation": "sensors"}
    PolicyController(ship, make_settings(**env), check_reward=True)
    other = make_settings(**env, config={"env": {"reward": {"comfort_knee_m_s2": knee / 5}}})
    PolicyController(ship, other)  # the reward is not checked by default
    with pytest.raises(ConfigError, match=f"trained for env.reward.comfort_knee_m_s2={knee!r}"):
        PolicyController(ship, other, check_reward=True)
    bad = tmp_path / "both"
    shutil.copytree(ship, bad)
    meta["env_settings"]["env.reward.comfort_knee_m_s2"] = knee / 5
    (bad / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ConfigError, match="env_settings.env.reward.acc_scale_m_s2") as exc:
        PolicyController(bad, make_settings(**env))
    assert "\n" not in str(exc.value) and str(bad) in str(exc.value)
