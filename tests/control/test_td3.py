"""RegularisedTD3: SB3's TD3 when the penalty is 0, the documented penalty otherwise."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

th = pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")

from capsule_gym.config import ConfigError  # noqa: E402
from capsule_gym.control.sb3_export import algo_class  # noqa: E402
from capsule_gym.control.td3 import RegularisedTD3  # noqa: E402


def _model(cls: type, **kw: object) -> object:
    th.set_num_threads(1)
    return cls("MlpPolicy", gym.make("Pendulum-v1"), learning_starts=64, batch_size=32,
               policy_kwargs={"net_arch": [16, 16]}, seed=3, device="cpu", verbose=0, **kw)


def test_td3_of_the_training_code_is_the_regularised_one() -> None:
    assert algo_class("td3") is RegularisedTD3


def test_without_the_penalty_it_is_sb3_td3_bit_for_bit() -> None:
    ref = _model(sb3.TD3)  # one after the other: both draw from torch's global generator
    ref.learn(300)
    ours = _model(RegularisedTD3, action_l2=0.0)
    ours.learn(300)
    for a, b in zip(ref.policy.parameters(), ours.policy.parameters(), strict=True):
        assert th.equal(a, b)


def _saturated(action_l2: float) -> tuple[object, th.Tensor, th.Tensor]:
    """A model whose actor sits on the upper tanh bound, observations, and the gradient of
    its actor loss with respect to the last layer's bias, with a critic that ignores the
    action (so only the penalty can move the actor)."""
    model = _model(RegularisedTD3, action_l2=action_l2)
    last = model.actor.mu[-2]
    with th.no_grad():
        last.bias.fill_(6.0)
    model.critic.q1_forward = lambda obs, act: 0.0 * act.sum(dim=1, keepdim=True)
    obs = th.as_tensor(np.random.default_rng(0).normal(size=(32, 3)), dtype=th.float32)
    model.actor.zero_grad()
    model._actor_loss(obs).backward()
    return model, obs, last.bias.grad.clone()


def test_the_penalty_has_the_documented_gradient_and_pulls_a_saturated_actor_back() -> None:
    model, obs, grad = _saturated(2.0)
    with th.no_grad():  # pre-activation u = W h + b, written out from the module's layers
        h = obs
        for layer in model.actor.mu[:-2]:
            h = layer(h)
        u = model.actor.mu[-2](h)
    # d/db of 2.0 * mean(u^2) over a batch of 32 and one action: 2 * 2.0 * mean(u)
    assert grad.item() == pytest.approx(4.0 * u.mean().item(), rel=1e-5)
    assert grad.item() > 10  # a descent step lowers the bias: back from the bound
    _, _, none = _saturated(0.0)
    assert none.item() == 0.0  # SB3's loss has nothing that acts on a saturated actor here


def test_the_weight_survives_save_and_load(tmp_path: Path) -> None:
    model = _model(RegularisedTD3, action_l2=0.7)
    model.save(tmp_path / "m.zip")
    assert RegularisedTD3.load(tmp_path / "m.zip", device="cpu").action_l2 == 0.7


@pytest.mark.parametrize("bad", [-1.0, float("nan"), "1", True])
def test_a_bad_weight_is_refused_with_its_name(bad: object) -> None:
    with pytest.raises(ConfigError, match="action_l2: must be a finite number >= 0"):
        _model(RegularisedTD3, action_l2=bad)
