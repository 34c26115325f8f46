"""PROTOLoss and LinearAnneal: hand-checked schedule, closed-form trust-region term, SAC equivalence, gradients."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import NormalParamExtractor, ProbabilisticActor, TanhNormal
from torchrl.objectives import SACLoss, SoftUpdate

from torchrl_esr.objectives.proto import LinearAnneal, PROTOLoss

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")


def test_linear_anneal_by_hand():
    schedule = LinearAnneal(1.0, 0.1, 100)
    assert schedule(0) == 1.0
    assert schedule(50) == pytest.approx(0.55)
    assert schedule(100) == pytest.approx(0.1)
    assert schedule(10_000) == pytest.approx(0.1)  # stays at the floor
    assert LinearAnneal(2.0, 0.5, 0)(0) == 0.5
    with pytest.raises(ValueError, match="step"):
        schedule(-1)


def test_keys_shapes_and_grad_isolation(make_actor, make_qvalue, make_batch, grad_groups, assert_targets_have_no_grad):
    loss = PROTOLoss(make_actor(), make_qvalue(), tau_on=0.5)
    SoftUpdate(loss, tau=0.005)
    out = loss(make_batch())
    assert {"loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy", "tau_on", "policy_log_ratio"} == set(
        out.keys()
    )
    assert grad_groups(loss, out["loss_actor"]) == {"actor_network_params"}
    assert grad_groups(loss, out["loss_qvalue"]) == {"qvalue_network_params"}
    assert grad_groups(loss, out["loss_alpha"]) == {"log_alpha"}
    assert_targets_have_no_grad(loss)
    assert "target_actor_network_params" in dict(loss.named_children())  # pi_bar exists


def test_tau_on_is_schedulable(make_actor, make_qvalue):
    loss = PROTOLoss(make_actor(), make_qvalue(), tau_on=1.0)
    schedule = LinearAnneal(1.0, 0.1, 10)
    loss.tau_on = schedule(5)
    assert isinstance(loss.tau_on, torch.Tensor) and loss.tau_on.item() == pytest.approx(0.55)


def test_equals_sac_while_pi_bar_equals_pi(make_actor, make_qvalue, make_batch):
    """At initialisation pi_bar = pi, so the trust-region term vanishes and PROTO is SAC."""
    actor, qvalue = make_actor(), make_qvalue()
    proto = PROTOLoss(actor, qvalue, tau_on=3.0)
    sac = SACLoss(actor, qvalue)
    sac.qvalue_network_params.data.copy_(proto.qvalue_network_params.data)
    sac.target_qvalue_network_params.data.copy_(proto.target_qvalue_network_params.data)
    data = make_batch()
    torch.manual_seed(0)
    expected = sac(data.clone())
    torch.manual_seed(0)
    out = proto(data.clone())
    for key in ("loss_actor", "loss_qvalue", "loss_alpha"):
        torch.testing.assert_close(out[key], expected[key])
    torch.testing.assert_close(out["policy_log_ratio"], torch.tensor(0.0))


def _state_free_actor(scale_bias: float) -> ProbabilisticActor:
    """pi(.|s) = TanhNormal(0, sigma) for every s."""
    linear = nn.Linear(3, 4)
    nn.init.zeros_(linear.weight)
    with torch.no_grad():
        linear.bias.copy_(torch.tensor([0.0, 0.0, scale_bias, scale_bias]))
    return ProbabilisticActor(
        TensorDictModule(nn.Sequential(linear, NormalParamExtractor()), ["observation"], ["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=Bounded(-torch.ones(2), torch.ones(2), (2,)),
        distribution_class=TanhNormal,
    )


def test_trust_region_term_matches_closed_form_kl(make_qvalue, make_batch):
    """pi = tanh N(0, s1), pi_bar = tanh N(0, s2): E[log pi - log pi_bar] = sum_dims KL(N(0,s1) || N(0,s2))."""
    actor = _state_free_actor(scale_bias=-1.0)
    loss = PROTOLoss(actor, make_qvalue(), tau_on=2.0, reduction="none", scalar_output_mode="exclude")
    pi_bar = _state_free_actor(scale_bias=1.0)
    loss.target_actor_network_params.data.copy_(TensorDict.from_module(pi_bar).data)
    data = make_batch(20_000)
    s1 = actor.get_dist(data[:1]).scale[0, 0].item()
    s2 = pi_bar.get_dist(data[:1]).scale[0, 0].item()
    kl = 2 * (math.log(s2 / s1) + s1**2 / (2 * s2**2) - 0.5)  # two action dims
    torch.manual_seed(0)
    out = loss(data.clone())
    assert out["policy_log_ratio"].mean().item() == pytest.approx(kl, abs=0.03)  # MC std ~ 0.005

    loss.tau_on = 0.0
    torch.manual_seed(0)
    no_region = loss(data.clone())
    torch.testing.assert_close(out["loss_actor"] - no_region["loss_actor"], 2.0 * out["policy_log_ratio"])


def test_value_network_is_rejected(make_actor, make_qvalue, make_value):
    with pytest.raises(ValueError, match="value network"):
        PROTOLoss(make_actor(), make_qvalue(), value_network=make_value())
