"""CalQLLoss and discounted_returns_to_go: hand-computed bound and returns, CQL equivalence, keys, gradients."""

from __future__ import annotations

import math

import pytest
import torch
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import CQLLoss, SoftUpdate

from torchrl_esr.objectives.calql import CalQLLoss, discounted_returns_to_go

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")


def test_returns_to_go_by_hand():
    reward = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unsqueeze(-1)
    done = torch.zeros(6, 1, dtype=torch.bool)
    done[2] = True  # episodes [0, 1, 2] and [3, 4, 5]; the last is closed by the end of the data
    out = discounted_returns_to_go(reward, done, gamma=0.5)
    expected = torch.tensor([1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3.0, 4 + 0.5 * 5 + 0.25 * 6, 5 + 0.5 * 6, 6.0])
    assert out.shape == (6, 1)
    torch.testing.assert_close(out.squeeze(-1), expected)
    torch.testing.assert_close(discounted_returns_to_go(reward.squeeze(-1), done.squeeze(-1), 0.0), reward.squeeze(-1))


def test_returns_to_go_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="same shape"):
        discounted_returns_to_go(torch.zeros(4, 1), torch.zeros(4, dtype=torch.bool), 0.9)


def _batch_with_mc(make_batch, batch=6, mc=None):
    data = make_batch(batch)
    data["mc_return"] = torch.randn(batch, 1) if mc is None else mc
    return data


def test_keys_shapes_and_grad_isolation(make_actor, make_qvalue, make_batch, grad_groups, assert_targets_have_no_grad):
    loss = CalQLLoss(make_actor(), make_qvalue())
    SoftUpdate(loss, tau=0.005)
    out = loss(_batch_with_mc(make_batch))
    assert {"loss_actor", "loss_actor_bc", "loss_qvalue", "loss_cql", "loss_alpha", "calql_bound_rate"} <= set(
        out.keys()
    )
    assert out["loss_cql"].shape == () and out["calql_bound_rate"].shape == ()
    assert 0.0 <= out["calql_bound_rate"] <= 1.0
    assert grad_groups(loss, out["loss_cql"]) == {"qvalue_network_params"}
    assert grad_groups(loss, out["loss_qvalue"]) == {"qvalue_network_params"}
    assert grad_groups(loss, out["loss_actor"]) == {"actor_network_params"}
    assert grad_groups(loss, out["loss_alpha"]) == {"log_alpha"}
    assert_targets_have_no_grad(loss)
    assert loss.min_q_weight == 5.0 and loss.num_random == 10  # CORL defaults


def test_minus_infinity_bound_is_plain_cql(make_actor, make_qvalue, make_batch):
    """With V_mu = -inf, the bound is inactive and Cal-QL equals TorchRL's CQL exactly."""
    actor, qvalue = make_actor(), make_qvalue()
    calql = CalQLLoss(actor, qvalue)
    cql = CQLLoss(actor, qvalue, min_q_weight=5.0, num_random=10)
    cql.qvalue_network_params.data.copy_(calql.qvalue_network_params.data)
    data = _batch_with_mc(make_batch, mc=torch.full((6, 1), -math.inf))
    torch.manual_seed(0)
    expected = cql(data.clone())
    torch.manual_seed(0)
    out = calql(data.clone())
    torch.testing.assert_close(out["loss_cql"], expected["loss_cql"])
    assert out["calql_bound_rate"] == 0.0


def _state_critic() -> ValueOperator:
    """Q(s, a) = s_0: independent of the action, so every sampled Q-value is known."""
    mlp = MLP(in_features=5, out_features=1, depth=0)
    with torch.no_grad():
        mlp[0].weight.copy_(torch.tensor([[1.0, 0.0, 0.0, 0.0, 0.0]]))
        mlp[0].bias.zero_()
    return ValueOperator(mlp, in_keys=["observation", "action"])


def test_calibrated_bound_by_hand(make_actor, make_batch):
    """push_down = log(n e^(q - log U) + 2n e^(max(q, V_mu) - c)) with log pi fixed to c."""
    n, c = 10, -1.5
    loss = CalQLLoss(make_actor(), [_state_critic(), _state_critic()], reduction="none", scalar_output_mode="exclude")
    sample = loss._get_policy_actions

    def fixed_log_prob(data, params, num_actions=10):
        actions, log_prob = sample(data, params, num_actions)
        return actions, torch.full_like(log_prob, c)

    loss._get_policy_actions = fixed_log_prob
    data = make_batch(3)
    data["observation"][:, 0] = torch.tensor([0.5, -1.0, 0.2])
    v_mu = torch.tensor([-math.inf, 0.0, 3.0])  # online with the bound off, online per docs/method.md, offline
    data["mc_return"] = v_mu.unsqueeze(-1)
    out = loss(data)

    q = data["observation"][:, 0]
    log_uniform = math.log(0.25)  # two action dims in [-1, 1]
    push_down = torch.log(n * torch.exp(q - log_uniform) + 2 * n * torch.exp(torch.maximum(q, v_mu) - c))
    expected = 2 * 5.0 * (push_down - q)  # two critics, min_q_weight 5
    torch.testing.assert_close(out["loss_cql"], expected)
    torch.testing.assert_close(out["calql_bound_rate"], torch.tensor([0.0, 1.0, 1.0]))


def test_missing_mc_return_names_the_fix(make_actor, make_qvalue, make_batch):
    with pytest.raises(KeyError, match="discounted_returns_to_go"):
        CalQLLoss(make_actor(), make_qvalue())(make_batch())


def test_set_keys_remaps_mc_return(make_actor, make_qvalue, make_batch):
    loss = CalQLLoss(make_actor(), make_qvalue())
    loss.set_keys(mc_return="rtg")
    data = make_batch()
    data["rtg"] = torch.full((6, 1), 1e3)  # far above every Q: every policy value is lifted
    out = loss(data)
    assert out["calql_bound_rate"] == 1.0
