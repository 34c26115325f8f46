"""PEXLoss and PEXPolicy: hand-checked selection probabilities, sampling, gradient isolation, keys."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, NormalParamExtractor, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import IQLLoss, SoftUpdate

from torchrl_esr.objectives.pex import PEXLoss, PEXPolicy

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")


def _fixed_actor(loc) -> ProbabilisticActor:
    """pi(.|s) = TanhNormal(loc, 0.01) for every s."""
    linear = nn.Linear(3, 4)
    nn.init.zeros_(linear.weight)
    with torch.no_grad():
        linear.bias.copy_(torch.tensor([*loc, -30.0, -30.0]))
    return ProbabilisticActor(
        TensorDictModule(nn.Sequential(linear, NormalParamExtractor()), ["observation"], ["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=Bounded(-torch.ones(2), torch.ones(2), (2,)),
        distribution_class=TanhNormal,
    )


def _linear_critic(w) -> ValueOperator:
    """Q(s, a) = w . a."""
    mlp = MLP(in_features=5, out_features=1, depth=0)
    with torch.no_grad():
        mlp[0].weight.copy_(torch.tensor([[0.0, 0.0, 0.0, *w]]))
        mlp[0].bias.zero_()
    return ValueOperator(mlp, in_keys=["observation", "action"])


def test_loss_is_iql_with_pex_defaults(make_actor, make_qvalue, make_value, make_batch, grad_groups):
    loss = PEXLoss(make_actor(), make_qvalue(), make_value())
    SoftUpdate(loss, tau=0.005)
    assert isinstance(loss, IQLLoss) and loss.expectile == 0.9 and loss.temperature == 10.0
    out = loss(make_batch())
    assert {"loss_actor", "loss_qvalue", "loss_value"} <= set(out.keys())
    assert grad_groups(loss, out["loss_actor"]) == {"actor_network_params"}
    assert grad_groups(loss, out["loss_qvalue"]) == {"qvalue_network_params"}
    assert grad_groups(loss, out["loss_value"]) == {"value_network_params"}


def test_selection_probabilities_by_hand(make_batch):
    """p = softmax(10 [Q(s, a_0), Q(s, a_1)]), Q the min of the two critics."""
    offline, online = _fixed_actor([0.2, 0.0]), _fixed_actor([0.0, 0.1])
    critics = [_linear_critic([1.0, -0.5]), _linear_critic([0.5, 0.5])]
    loss = PEXLoss(online, critics, ValueOperator(MLP(in_features=3, out_features=1, depth=0), in_keys=["observation"]))
    policy = PEXPolicy.from_loss(loss, offline)
    data = make_batch(4).select("observation")
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = policy(data.clone())
        a0 = offline(data.clone())["action"]
        a1 = online(data.clone())["action"]

    def q(a):
        return torch.minimum(a @ torch.tensor([1.0, -0.5]), a @ torch.tensor([0.5, 0.5]))

    logits = 10 * torch.stack([q(a0), q(a1)], -1)
    expected = torch.exp(logits) / torch.exp(logits).sum(-1, keepdim=True)
    assert out["pex_probs"].shape == (4, 2)
    torch.testing.assert_close(out["pex_probs"], expected)
    # a_0 = tanh(0.2, 0): Q = min(0.197, 0.099) = 0.099; a_1 = tanh(0, 0.1): Q = min(-0.050, 0.050) = -0.050
    torch.testing.assert_close(
        out["pex_probs"][0, 0], torch.sigmoid(torch.tensor(10 * (0.0987 + 0.0498))), atol=1e-3, rtol=0
    )
    assert (out["pex_choice"] == 0).all()  # deterministic exploration takes the argmax
    torch.testing.assert_close(out["action"], a0)


def test_random_exploration_samples_by_the_probabilities():
    offline, online = _fixed_actor([0.2, 0.0]), _fixed_actor([0.0, 0.1])
    policy = PEXPolicy(offline, online, _linear_critic([1.0, -0.5]), inv_temperature=10.0)
    data = TensorDict({"observation": torch.zeros(4000, 3)}, [4000])
    torch.manual_seed(0)
    with set_exploration_type(ExplorationType.RANDOM):
        out = policy(data)
    p_online = out["pex_probs"][:, 1].mean().item()  # Q(a_0) = 0.197, Q(a_1) = -0.05: p_1 = sigmoid(-2.47) ~ 0.078
    assert p_online == pytest.approx(torch.sigmoid(torch.tensor(-10 * (0.1974 + 0.0498))).item(), abs=5e-3)
    assert (out["pex_choice"] == 1).float().mean().item() == pytest.approx(p_online, abs=0.02)
    chose_online = out["pex_choice"] == 1
    assert torch.allclose(
        out["action"][~chose_online], torch.tanh(torch.tensor([0.2, 0.0])).expand(4000, 2)[~chose_online]
    )


def test_offline_actor_is_frozen_and_loss_params_are_shared(make_actor, make_qvalue, make_value):
    offline = make_actor()
    loss = PEXLoss(make_actor(), make_qvalue(), make_value())
    policy = PEXPolicy.from_loss(loss, offline)
    assert all(not p.requires_grad for p in offline.parameters())
    assert policy.qvalue_params is loss.qvalue_network_params
    assert policy.online_actor is loss.actor_network


def test_policy_follows_loss_key_remapping(make_actor, make_value):
    online = make_actor(action_key="act")
    qvalue = ValueOperator(
        MLP(in_features=5, out_features=1, num_cells=[8]), in_keys=["observation", "act"], out_keys=["q"]
    )
    loss = PEXLoss(online, qvalue, make_value())
    loss.set_keys(action="act", state_action_value="q")
    offline = make_actor(action_key="act")
    policy = PEXPolicy.from_loss(loss, offline)
    out = policy(TensorDict({"observation": torch.randn(5, 3)}, [5]))
    assert out["act"].shape == (5, 2) and out["pex_probs"].shape == (5, 2)
