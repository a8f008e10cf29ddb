"""Residual policies on the LQR (capsule_gym.control.residual): the training env sends
``clip(a_LQR + scale * a_agent, -1, 1)``, a trained policy runs that same sum with the LQR it
recorded, a fresh one is its LQR exactly, and bad settings are one-line errors.

The references are written here: the LQR is :class:`LQRController` built separately, the
sum is the formula above, and the network's own action is the same folder loaded without
its ``residual`` record."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from capsule_gym.config import ConfigError
from capsule_gym.control.controllers import LQRController, LQRWeights, load_gains
from capsule_gym.control.policy import PolicyController
from capsule_gym.control.residual import ResidualBase, ResidualSpec, compose, parse_residual
from capsule_gym.envs.settings import make_settings
from capsule_gym.envs.vector_env import CapsuleEDSVectorEnv

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[2]
CONF = ROOT / "configs" / "agents" / "td3_residual.yml"
SCALE = 0.3  # td3_residual.yml's
EPISODE = {"design": "A", "speed_kmh": 600.0, "duration_s": 2.0}


def _train(out: Path, learning_starts: int) -> Path:
    from capsule_gym.control.training import train

    return train("td3", "A", out, timesteps=800, conf_file=CONF, progress_bar=False,
                 resume=False, eval_freq=10_000, checkpoint_freq=10_000, n_eval_episodes=1,
                 overrides={"learning_starts": learning_starts}, select=False)


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A residual run that never took a gradient step (800 steps, learning from 10k)."""
    return _train(tmp_path_factory.mktemp("fresh"), 10_000)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A residual run with 600 gradient steps."""
    return _train(tmp_path_factory.mktemp("trained"), 200)


def _lqr_episode(weights: LQRWeights | None = None, seed: int = 5) -> np.ndarray:
    """Observations of a 2 s LQR episode (the states both controllers are asked about)."""
    settings = make_settings(**EPISODE)
    lqr = LQRController(settings, weights or load_gains("A").lqr)
    env = CapsuleEDSVectorEnv(num_envs=1, **EPISODE)
    obs, _ = env.reset(seed=[seed])
    out = []
    for _ in range(150):
        out.append(obs[0].copy())
        obs, *_ = env.step(lqr.act(obs))
    return np.array(out)


def _lqr(obs: np.ndarray, weights: LQRWeights | None = None) -> np.ndarray:
    return LQRController(make_settings(**EPISODE), weights or load_gains("A").lqr).act(obs)


def _without_residual(run: Path, dst: Path) -> Path:
    """The same network without its base: what the agent itself commands."""
    shutil.copytree(run, dst, ignore=shutil.ignore_patterns("checkpoints", "tb", "eval"))
    meta = json.loads((dst / "meta.json").read_text())
    del meta["residual"]
    (dst / "meta.json").write_text(json.dumps(meta))
    return dst


def test_the_run_records_its_base_and_the_lqr_weights(fresh: Path) -> None:
    rec = json.loads((fresh / "meta.json").read_text())["residual"]
    file_w = load_gains("A").lqr
    assert rec["controller"] == "lqr" and rec["scale"] == SCALE
    assert rec["weights"]["force_weight"] == file_w.force_weight
    assert rec["weights"]["stroke_weight"] == file_w.stroke_weight


def test_a_fresh_residual_policy_is_its_lqr_exactly(fresh: Path) -> None:
    obs = _lqr_episode()
    pol = PolicyController(fresh, make_settings(**EPISODE))
    np.testing.assert_array_equal(pol.act(obs), _lqr(obs))
    np.testing.assert_array_equal(pol.act(obs[7]), _lqr(obs[7:8])[0])  # single obs too


def test_a_trained_residual_adds_its_scaled_network_to_the_lqr(trained: Path,
                                                               tmp_path: Path) -> None:
    obs = _lqr_episode()
    got = PolicyController(trained, make_settings(**EPISODE)).act(obs)
    agent = PolicyController(_without_residual(trained, tmp_path / "net"),
                             make_settings(**EPISODE)).act(obs)
    assert np.abs(agent).max() > 1e-3  # the network learned something non-zero
    want = np.clip(_lqr(obs).astype(np.float64) + SCALE * agent.astype(np.float64), -1, 1)
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert np.abs(got - _lqr(obs)).max() > 1e-4


def test_the_policy_runs_the_lqr_it_recorded_not_the_current_file(fresh: Path,
                                                                  tmp_path: Path) -> None:
    dst = tmp_path / "other_weights"
    shutil.copytree(fresh, dst, ignore=shutil.ignore_patterns("checkpoints", "tb", "eval"))
    meta = json.loads((dst / "meta.json").read_text())
    meta["residual"]["weights"]["force_weight"] *= 100.0
    (dst / "meta.json").write_text(json.dumps(meta))
    obs = _lqr_episode()
    other = LQRWeights(**{**meta["residual"]["weights"], "speeds_kmh": tuple(
        meta["residual"]["weights"]["speeds_kmh"]), "tuned_rms_mm_s2": None})
    got = PolicyController(dst, make_settings(**EPISODE)).act(obs)
    np.testing.assert_array_equal(got, _lqr(obs, other))
    assert np.abs(got - _lqr(obs)).max() > 1e-3  # and that differs from the file's LQR


def test_the_training_env_sends_the_composed_action() -> None:
    from capsule_gym.control.residual_sb3 import ResidualVecEnv, find_base
    from capsule_gym.envs.sb3 import make_sb3_vec_env

    kw = {**EPISODE, "duration_s": 0.5}  # 50 steps: the autoreset is crossed
    settings = make_settings(**kw)
    base = ResidualBase(ResidualSpec("lqr", SCALE), settings)
    wrapped = ResidualVecEnv(make_sb3_vec_env(num_envs=2, **kw), base)
    plain = make_sb3_vec_env(num_envs=2, **kw)
    assert find_base(wrapped) is base and find_base(plain) is None
    lqr = LQRController(settings, load_gains("A").lqr)
    wrapped.seed(3)
    plain.seed(3)
    ow, op = wrapped.reset(), plain.reset()
    rng = np.random.default_rng(0)
    for _ in range(70):
        agent = rng.uniform(-1, 1, (2, 6)).astype(np.float32)
        wrapped.step_async(agent)
        ow, rw, dw, _ = wrapped.step_wait()
        sent = np.clip(lqr.act(op).astype(np.float64) + SCALE * agent.astype(np.float64), -1, 1)
        plain.step_async(sent.astype(np.float32))
        op, rp, dp, _ = plain.step_wait()
        np.testing.assert_array_equal(ow, op)
        np.testing.assert_array_equal(rw, rp)
        np.testing.assert_array_equal(dw, dp)


def test_the_preview_base_is_the_preview_lqr_and_needs_the_preview() -> None:
    from capsule_gym.control.controllers import PreviewLQRController

    kw = {**EPISODE, "observation": "full_preview"}
    settings = make_settings(**kw)
    env = CapsuleEDSVectorEnv(num_envs=2, **kw)
    obs, _ = env.reset(seed=[1, 2])
    for _ in range(20):
        obs, *_ = env.step(np.zeros((2, 6), np.float32))
    base = ResidualBase(ResidualSpec("preview_lqr", SCALE), settings)
    plqr = PreviewLQRController(settings, load_gains("A").preview_lqr or load_gains("A").lqr)
    agent = np.full((2, 6), 0.5, np.float32)
    want = np.clip(plqr.act(obs).astype(np.float64) + SCALE * 0.5, -1, 1)
    np.testing.assert_allclose(base.act(obs, agent), want, atol=1e-7)
    with pytest.raises(ConfigError, match="needs observation='full_preview', got 'full'"):
        ResidualBase(ResidualSpec("preview_lqr", SCALE), make_settings(**EPISODE))
    with pytest.raises(ConfigError, match="needs observation='full', got 'full_preview'"):
        ResidualBase(ResidualSpec("lqr", SCALE), settings)


def test_compose_is_the_clipped_sum() -> None:
    base = np.array([0.9, -0.9, 0.0, 0.5], np.float32)
    agent = np.array([1.0, -1.0, -1.0, 0.5], np.float32)
    np.testing.assert_allclose(compose(base, agent, 0.3), [1.0, -1.0, -0.3, 0.65], atol=1e-7)
    assert compose(base, agent, 0.3).dtype == np.float32


@pytest.mark.parametrize(("value", "match"), [
    ({"controller": "lqg"}, r"^residual\.controller: 'lqg' is not allowed; allowed"
                            r" values: skyhook, lqr, preview_lqr, robust_lqg, robust_preview_lqg$"),
    ({"scale": 0.0}, r"^residual\.scale: must be in \(0, 1\], got 0\.0$"),
    ({"scale": 1.5}, r"^residual\.scale: must be in \(0, 1\], got 1\.5$"),
    ({"scale": True}, r"^residual\.scale"),
    ({"gain": 1.0}, r"^residual\.gain: unknown key"),
    ("lqr", r"^residual: expected a mapping"),
])
def test_bad_residual_settings_are_one_line_errors(value: Any, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_residual(value)


def test_a_residual_file_entry_is_parsed_and_checked_before_any_work(tmp_path: Path) -> None:
    from capsule_gym.control.hyperparams import split_hyperparams
    from capsule_gym.control.training import train

    parts = split_hyperparams({"residual": "dict(controller='lqr', scale=0.5)"})
    assert parts["residual"] == ResidualSpec("lqr", 0.5)
    assert "residual" not in parts["algo_kwargs"]  # never reaches SB3
    with pytest.raises(ConfigError, match=r"^residual\.scale: must be in"):
        split_hyperparams({"residual": "dict(scale=2)"})
    with pytest.raises(ConfigError, match="needs observation='full', got 'sensors'"):
        train("td3", "A", tmp_path / "run", conf_file=CONF,
              env_overrides={"observation": "sensors"})
    assert not (tmp_path / "run").exists()  # refused before the run folder is made


def test_a_corrupt_residual_record_is_refused(fresh: Path, tmp_path: Path) -> None:
    dst = tmp_path / "corrupt"
    shutil.copytree(fresh, dst, ignore=shutil.ignore_patterns("checkpoints", "tb", "eval"))
    meta = json.loads((dst / "meta.json").read_text())
    del meta["residual"]["weights"]
    (dst / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ConfigError, match=r"meta.json: residual: expected a JSON object with "
                       "controller, scale and weights"):
        PolicyController(dst, make_settings(**EPISODE))


@pytest.mark.parametrize("algo", ["td3", "sac", "ppo"])
def test_a_fresh_residual_network_outputs_zero_for_every_algorithm(algo: str) -> None:
    from capsule_gym.control.residual_sb3 import zero_output_layer
    from capsule_gym.control.sb3_export import algo_class
    from capsule_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=1, **EPISODE)
    kw = {"policy_kwargs": {"net_arch": [16, 16]}}
    model = algo_class(algo)("MlpPolicy", venv, seed=0, device="cpu", **kw)
    obs = np.random.default_rng(0).normal(size=(8, venv.observation_space.shape[0]))
    before, _ = model.predict(obs.astype(np.float32), deterministic=True)
    assert np.abs(before).max() > 1e-4  # SB3's own initialisation is not zero
    zero_output_layer(model)
    after, _ = model.predict(obs.astype(np.float32), deterministic=True)
    np.testing.assert_array_equal(after, np.zeros_like(after))


@pytest.mark.parametrize("name", ["skyhook", "robust_lqg", "robust_preview_lqg"])
def test_a_sensor_base_records_its_own_gains_and_rebuilds_them(name: str) -> None:
    """A residual on a sensor-based controller records that controller's gains (not an
    LQR's) and the recorded base, rebuilt as a loaded policy does, acts as the original one
    on the same observations, and its gains are the design's tuned ones."""
    import dataclasses

    from capsule_gym.control.registry import RESIDUAL_BASES, controller_spec
    from capsule_gym.control.residual import base_from_meta

    kw = {"design": "B", "duration_s": 1.0, "observation": RESIDUAL_BASES[name],
          "variation": "realistic"}
    settings = make_settings(**{**kw, "variation": "none"})
    base = ResidualBase(ResidualSpec(controller=name, scale=0.2), settings)
    tuned = controller_spec(name).gains_of(load_gains("B"))
    rec = json.loads(json.dumps(base.record()))  # what meta.json holds
    assert rec["controller"] == name
    assert rec["weights"] == json.loads(json.dumps(dataclasses.asdict(tuned)))
    again = base_from_meta({"residual": rec}, settings)
    assert again is not None and type(again.weights) is type(tuned)
    venv = CapsuleEDSVectorEnv(num_envs=2, **kw)
    obs, _ = venv.reset(seed=[5, 6])
    base.reset(2)
    again.reset(2)
    rng = np.random.default_rng(0)
    for _ in range(20):
        agent = rng.uniform(-1, 1, (2, 6))
        a, b = base.act(obs, agent), again.act(obs, agent)
        np.testing.assert_array_equal(a, b)
        obs, *_ = venv.step(a)
    with pytest.raises(ConfigError, match="residual.weights"):
        ResidualBase(ResidualSpec(controller=name), settings, weights=3.0)


@pytest.mark.parametrize("name", ["skyhook", "lqr", "robust_lqg"])
def test_recorded_weights_need_no_tuned_gains(name: str, monkeypatch: Any) -> None:
    """A base built from recorded weights (a loaded policy's ``meta.json``) does not read
    ``configs/controllers.yaml``: it loads with a gains file that cannot be read (it read
    the design's tuned gains every time, so such a file refused a policy that needs none of
    them); without weights the tuned gains are still read."""
    import dataclasses

    from capsule_gym.control import residual
    from capsule_gym.control.registry import RESIDUAL_BASES, controller_spec

    settings = make_settings(design="A", duration_s=1.0, observation=RESIDUAL_BASES[name])
    tuned = controller_spec(name).gains_of(load_gains("A"))
    rec = json.loads(json.dumps(dataclasses.asdict(tuned)))

    def unreadable(design: str) -> Any:
        raise ConfigError("controllers.yaml: unreadable")

    monkeypatch.setattr(residual, "load_gains", unreadable)
    for weights in (rec, tuned):
        base = ResidualBase(ResidualSpec(controller=name), settings, weights)
        assert base.weights == tuned
    with pytest.raises(ConfigError, match="unreadable"):
        ResidualBase(ResidualSpec(controller=name), settings)
