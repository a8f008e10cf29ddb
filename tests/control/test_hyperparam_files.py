"""Hyperparameter files are checked against what they feed before any work (issue 32,
item 9): the keys against the algorithm's SB3 constructor, the values against its
annotations; one line naming the file, the key and the allowed keys or values."""

from __future__ import annotations

import glob
import inspect
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("stable_baselines3")

from capsule_gym import ENV_ID  # noqa: E402
from capsule_gym.config import ConfigError, config_dir  # noqa: E402
from capsule_gym.control.hyperparams import check_hyperparams, load_hyperparams  # noqa: E402


@pytest.fixture
def no_envs(monkeypatch: pytest.MonkeyPatch) -> None:
    """train() fails loudly if it gets as far as building an env."""
    from capsule_gym.control import training

    def _built(*a: Any, **k: Any) -> Any:
        raise AssertionError("the envs were built before the file was checked")

    monkeypatch.setattr(training, "_make_envs", _built)


def _file(tmp: Path, body: str) -> Path:
    f = tmp / "agent.yml"
    f.write_text(f"{ENV_ID}:\n  policy: 'MlpPolicy'\n" + body)
    return f


@pytest.mark.parametrize("algo,body,match", [
    # YAML 1.1 reads 3e-4 (no dot) as the string '3e-4'; SB3 then asserts deep inside
    ("sac", "  learning_rate: 3e-4\n", r"learning_rate: '3e-4' is text, not a number .* write "
                                       r"3\.0e-4 or !!float 3e-4"),
    ("td3", "  action_l2: 1e-3\n", r"action_l2: '1e-3' is text"),
    ("ppo", "  n_steps: 1.5\n", r"n_steps: expected an integer, got 1\.5"),
    ("ppo", "  gamma: 1" + "0" * 400 + "\n", r"gamma: expected a finite number, got an "
                                            r"integer of about 401 digits"),
    ("ppo", "  n_timesteps: abc\n", r"n_timesteps: expected an integer from 1"),
    ("sac", "  train_freq: [1, 'x']\n", r"train_freq: expected an integer or \[integer, "
                                        r"'step' or 'episode'\]"),
    ("ppo", "  clip_range: lin_x\n", r"clip_range: expected a number or lin_<number>"),
    ("ppo", "  seed: 3\n", r"seed: set by capsule-gym train"),
    ("ppo", "  policy_kwargs: 'dict(foo=1)'\n", r"policy_kwargs\.foo: not an argument of "
                                                r"ActorCriticPolicy; allowed keys: net_arch"),
    ("ppo", "  policy_kwargs: 'dict(net_arch=[64, -1])'\n", r"policy_kwargs\.net_arch: "
                                                            r"expected a list of positive"),
    ("sac", "  policy: 'CnnPolicy'\n", r"policy: 'CnnPolicy' is not allowed; allowed values: "
                                       r"MlpPolicy"),
    ("ppo", "  frame_stack: 4\n", r"frame_stack: not an argument of ppo \(PPO\); allowed "
                                  r"keys: .*n_steps"),
])
def test_a_bad_hyperparameter_file_is_one_line_before_any_env(
        algo: str, body: str, match: str, tmp_path: Path, no_envs: None) -> None:
    from capsule_gym.control.training import train

    f = _file(tmp_path, body)
    with pytest.raises(ConfigError, match=match) as exc:
        train(algo, "A", tmp_path / "run", conf_file=f, progress_bar=False, select=False)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"conf_file: {f}: "), msg


def test_a_td3_file_for_sac_names_the_key_and_the_allowed_ones(tmp_path: Path,
                                                               no_envs: None) -> None:
    """--algo sac --conf-file td3.yml used to end in ``TypeError: action_l2``."""
    from capsule_gym.control.training import train

    f = config_dir() / "agents" / "td3.yml"
    with pytest.raises(ConfigError) as exc:
        train("sac", "A", tmp_path / "run", conf_file=f, progress_bar=False, select=False)
    msg = str(exc.value)
    assert msg.startswith(f"conf_file: {f}: action_l2: not an argument of sac"), msg
    allowed = msg.split("allowed keys: ")[1].split(", ")
    # SAC's own arguments (SB3's documented signature) and rl_zoo3's keys; not TD3's penalty
    import stable_baselines3 as sb3

    sac_args = set(inspect.signature(sb3.SAC.__init__).parameters) - {"self", "env", "seed",
                                                                       "device", "verbose",
                                                                       "tensorboard_log",
                                                                       "_init_setup_model",
                                                                       "action_noise"}
    assert sac_args <= set(allowed) and {"n_timesteps", "n_envs", "normalize"} <= set(allowed)
    assert "action_l2" not in allowed and "seed" not in allowed


@pytest.mark.parametrize("path", sorted(glob.glob(str(config_dir() / "agents" / "*.yml"))),
                         ids=lambda p: Path(p).name)
def test_the_shipped_agent_files_pass_their_check(path: str) -> None:
    from capsule_gym.control.algorithms import RECIPES

    if Path(path).stem in RECIPES:  # the adaptive recipes' files: their own keys
        from capsule_gym.control.adaptive_training import load_recipe

        load_recipe(Path(path).stem, path)
        return
    algo = "td3" if "td3" in Path(path).name else Path(path).stem
    hp = load_hyperparams(algo, path)
    assert check_hyperparams(algo, hp, path) == hp
