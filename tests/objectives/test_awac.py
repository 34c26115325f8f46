"""AWACLoss: keys, shapes, gradient isolation, hand-computed weights and targets, key remapping."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, NormalParamExtractor, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SoftUpdate

from torchrl_esr.objectives.awac import AWACLoss

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")


def _saturated_actor() -> ProbabilisticActor:
    """pi(.|s) = TanhNormal(loc=20, scale=0.01): every sample is (1, 1) to float precision."""
    linear = nn.Linear(3, 4)
    nn.init.zeros_(linear.weight)
    with torch.no_grad():
        linear.bias.copy_(torch.tensor([20.0, 20.0, -30.0, -30.0]))
    return ProbabilisticActor(
        TensorDictModule(nn.Sequential(linear, NormalParamExtractor()), ["observation"], ["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=Bounded(-torch.ones(2), torch.ones(2), (2,)),
        distribution_class=TanhNormal,
    )


def _action_linear_critic() -> ValueOperator:
    """Q(s, a) = a_0 - 0.5 a_1 (ignores s)."""
    mlp = MLP(in_features=5, out_features=1, depth=0)
    linear = mlp[0]
    with torch.no_grad():
        linear.weight.copy_(torch.tensor([[0.0, 0.0, 0.0, 1.0, -0.5]]))
        linear.bias.zero_()
    return ValueOperator(mlp, in_keys=["observation", "action"])


@pytest.mark.parametrize("num_qvalue_nets", [1, 2, 3])
def test_keys_shapes_and_grad_isolation(
    num_qvalue_nets, make_actor, make_qvalue, make_batch, grad_groups, assert_targets_have_no_grad
):
    loss = AWACLoss(make_actor(), make_qvalue(), num_qvalue_nets=num_qvalue_nets)
    SoftUpdate(loss, tau=0.005)
    out = loss(make_batch())
    assert set(out.keys()) == {"loss_actor", "loss_qvalue", "awr_weight", "advantage"}
    assert all(out[k].shape == () for k in out.keys())
    assert not out["awr_weight"].requires_grad and not out["advantage"].requires_grad
    assert grad_groups(loss, out["loss_actor"]) == {"actor_network_params"}
    assert grad_groups(loss, out["loss_qvalue"]) == {"qvalue_network_params"}
    assert_targets_have_no_grad(loss)
    assert loss.qvalue_network_params.batch_size == (num_qvalue_nets,)


def test_reduction_none_is_per_sample(make_actor, make_qvalue, make_batch):
    loss = AWACLoss(make_actor(), make_qvalue(), reduction="none")
    out = loss(make_batch(5))
    assert out["loss_actor"].shape == (5,) and out["loss_qvalue"].shape == (5,)
    assert out.batch_size == (5,) and set(out.keys()) == set(loss.out_keys)  # SACLoss's convention


def test_hand_computed_weights_and_target(make_batch):
    """a_pi = (1, 1) so V = Q(s, a_pi) = 0.5 and A = a_0 - 0.5 a_1 - 0.5; w = min(exp(A / 0.1), 100)."""
    actor = _saturated_actor()
    loss = AWACLoss(actor, [_action_linear_critic(), _action_linear_critic()], reduction="none")
    batch = make_batch(3)
    batch["action"] = torch.tensor([[0.6, 0.2], [0.9, -0.9], [0.3, 0.2]])
    out = loss(batch.clone())

    advantage = torch.tensor([0.0, 0.85, -0.3])
    weight = torch.tensor([1.0, 100.0, math.exp(-3.0)])  # 0.85 / 0.1 = 8.5 > log(100): clamped
    log_prob = actor.get_dist(batch).log_prob(batch["action"])
    torch.testing.assert_close(out["loss_actor"], -weight * log_prob, rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(out["advantage"], advantage, rtol=0, atol=1e-5)  # per sample with reduction="none"

    q = batch["action"] @ torch.tensor([1.0, -0.5])  # Q_k(s, a), both critics equal
    not_terminal = (~batch["next", "terminated"]).float().squeeze(-1)
    target = batch["next", "reward"].squeeze(-1) + 0.99 * not_terminal * 0.5  # min_k Qbar(s', (1, 1)) = 0.5
    torch.testing.assert_close(out["loss_qvalue"], 2 * (q - target) ** 2, rtol=1e-4, atol=1e-5)


def test_set_keys_remaps_inputs(make_actor, make_qvalue, make_batch):
    """The same networks on renamed data give exactly the losses of the default names."""
    actor, qvalue = make_actor(), make_qvalue()
    default = AWACLoss(actor, qvalue)
    remapped = AWACLoss(actor, make_qvalue(action_key="act"))
    remapped.qvalue_network_params.data.copy_(default.qvalue_network_params.data)
    remapped.target_qvalue_network_params.data.copy_(default.target_qvalue_network_params.data)
    remapped.set_keys(action="act", reward="rew")
    batch = make_batch(4)
    renamed = batch.clone().rename_key_("action", "act").rename_key_(("next", "reward"), ("next", "rew"))
    torch.manual_seed(0)
    expected = default(batch)
    torch.manual_seed(0)
    out = remapped(renamed)
    for key in ("loss_actor", "loss_qvalue"):
        torch.testing.assert_close(out[key], expected[key])


def test_gamma_zero_makes_target_the_reward(make_batch):
    loss = AWACLoss(_saturated_actor(), [_action_linear_critic(), _action_linear_critic()], reduction="none")
    loss.make_value_estimator(gamma=0.0)
    batch = make_batch(4)
    out = loss(batch.clone())
    q = batch["action"] @ torch.tensor([1.0, -0.5])
    torch.testing.assert_close(out["loss_qvalue"], 2 * (q - batch["next", "reward"].squeeze(-1)) ** 2)


def test_bad_lambda_is_rejected(make_actor, make_qvalue):
    with pytest.raises(ValueError, match="awac_lambda"):
        AWACLoss(make_actor(), make_qvalue(), awac_lambda=0.0)
