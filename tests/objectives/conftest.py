"""Tiny actors, critics and batches shared by the baseline-loss tests (obs 3, action 2, hidden 8)."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, NormalParamExtractor, ProbabilisticActor, TanhNormal, ValueOperator

OBS_DIM, ACT_DIM, HIDDEN = 3, 2, 8


def _actor(obs_key: str = "observation", action_key: str = "action") -> ProbabilisticActor:
    net = nn.Sequential(MLP(in_features=OBS_DIM, out_features=2 * ACT_DIM, num_cells=[HIDDEN]), NormalParamExtractor())
    return ProbabilisticActor(
        TensorDictModule(net, in_keys=[obs_key], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        out_keys=[action_key],
        spec=Bounded(-torch.ones(ACT_DIM), torch.ones(ACT_DIM), (ACT_DIM,)),
        distribution_class=TanhNormal,
        return_log_prob=True,
    )


def _qvalue(obs_key: str = "observation", action_key: str = "action", out_key: str = "state_action_value"):
    return ValueOperator(
        MLP(in_features=OBS_DIM + ACT_DIM, out_features=1, num_cells=[HIDDEN]),
        in_keys=[obs_key, action_key],
        out_keys=[out_key],
    )


def _value(obs_key: str = "observation"):
    return ValueOperator(MLP(in_features=OBS_DIM, out_features=1, num_cells=[HIDDEN]), in_keys=[obs_key])


def _batch(batch: int = 6, obs_key: str = "observation", action_key: str = "action", reward_key: str = "reward"):
    terminated = torch.zeros(batch, 1, dtype=torch.bool)
    terminated[0] = True
    return TensorDict(
        {
            obs_key: torch.randn(batch, OBS_DIM),
            action_key: torch.rand(batch, ACT_DIM) * 1.8 - 0.9,
            "next": {
                obs_key: torch.randn(batch, OBS_DIM),
                reward_key: torch.randn(batch, 1),
                "done": terminated.clone(),
                "terminated": terminated,
            },
        },
        [batch],
    )


@pytest.fixture
def make_actor():
    """Factory of tiny TanhNormal ProbabilisticActors."""
    return _actor


@pytest.fixture
def make_qvalue():
    """Factory of tiny Q(s, a) ValueOperators over concat(observation, action)."""
    return _qvalue


@pytest.fixture
def make_value():
    """Factory of tiny V(s) ValueOperators."""
    return _value


@pytest.fixture
def make_batch():
    """Factory of random TED transition batches; transition 0 is terminal."""
    return _batch


def _grad_groups(loss_module, value: torch.Tensor) -> set[str]:
    """Top-level parameter groups of ``loss_module`` that ``value.backward()`` gives a nonzero gradient."""
    loss_module.zero_grad(set_to_none=True)
    value.backward(retain_graph=True)
    return {
        name.split(".")[0]
        for name, param in loss_module.named_parameters()
        if param.grad is not None and param.grad.abs().sum() > 0
    }


def _assert_targets_have_no_grad(loss_module) -> None:
    """Target parameters are buffers: never trainable, never given a gradient."""
    for name, module in loss_module.named_children():
        if name.startswith("target_"):
            for key, tensor in module.items(True, True):
                assert not tensor.requires_grad, (name, key)
                assert tensor.grad is None, (name, key)


@pytest.fixture
def grad_groups():
    """``grad_groups(loss_module, value)``: parameter groups that receive a gradient from ``value``."""
    return _grad_groups


@pytest.fixture
def assert_targets_have_no_grad():
    """``assert_targets_have_no_grad(loss_module)``: no target parameter is trainable or has a gradient."""
    return _assert_targets_have_no_grad
