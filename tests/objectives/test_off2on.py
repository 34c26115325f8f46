"""Off2On: ensemble SAC loss, moment-matched policy, density-ratio loss and balanced priorities."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import SoftUpdate

from torchrl_esr.objectives.off2on import DensityRatioLoss, Off2OnLoss, Off2OnPolicy, balanced_priorities

pytestmark = pytest.mark.filterwarnings("ignore:No target network updater")


@pytest.mark.parametrize("num_members", [1, 3])
def test_keys_shapes_and_grad_isolation(
    num_members, make_actor, make_qvalue, make_batch, grad_groups, assert_targets_have_no_grad
):
    loss = Off2OnLoss(make_actor(), make_qvalue(), num_members=num_members)
    SoftUpdate(loss, tau=0.005)
    assert loss.actor_network_params.batch_size == (num_members,)
    assert loss.qvalue_network_params.batch_size == (2 * num_members,)
    out = loss(make_batch())
    assert set(out.keys()) == {"loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy"}
    assert all(out[k].shape == () for k in out.keys())
    assert grad_groups(loss, out["loss_actor"]) == {"actor_network_params"}
    assert grad_groups(loss, out["loss_qvalue"]) == {"qvalue_network_params"}
    assert grad_groups(loss, out["loss_alpha"]) == {"log_alpha"}
    assert_targets_have_no_grad(loss)


def test_each_critic_pair_bootstraps_from_its_own_min(make_actor, make_batch):
    """Critic Q_ki = c_ki (constant): y_k = r + gamma (1 - term) (min_i c_ki - alpha log pi_k), so with alpha -> 0
    critic ki's loss is (c_ki - r - 0.99 (1 - term) min_i c_ki)^2."""
    constants = [1.0, 3.0, -2.0, 0.5]  # pair 0: min 1.0, pair 1: min -2.0

    def constant_critic(c):
        mlp = MLP(in_features=5, out_features=1, depth=0)
        with torch.no_grad():
            mlp[0].weight.zero_()
            mlp[0].bias.fill_(c)
        return ValueOperator(mlp, in_keys=["observation", "action"])

    loss = Off2OnLoss(
        [make_actor(), make_actor()],
        [constant_critic(c) for c in constants],
        num_members=2,
        alpha_init=1e-12,
        fixed_alpha=True,
        reduction="none",
    )
    data = make_batch(4)
    out = loss(data.clone())
    assert out.batch_size == (4,) and set(out.keys()) == set(loss.out_keys)  # SACLoss's convention
    assert out["loss_alpha"].shape == (4,)
    reward = data["next", "reward"].squeeze(-1)
    not_terminal = (~data["next", "terminated"]).float().squeeze(-1)
    expected = sum(
        (c - reward - 0.99 * not_terminal * pair_min) ** 2 for c, pair_min in zip(constants, [1.0, 1.0, -2.0, -2.0])
    )
    torch.testing.assert_close(out["loss_qvalue"], expected, rtol=1e-5, atol=1e-5)


def test_policy_moment_matches_members_in_pre_tanh_space(make_actor):
    loss = Off2OnLoss(
        [make_actor() for _ in range(3)],
        [
            ValueOperator(MLP(in_features=5, out_features=1, depth=0), in_keys=["observation", "action"])
            for _ in range(6)
        ],
        num_members=3,
    )
    policy = Off2OnPolicy.from_loss(loss)
    data = TensorDict({"observation": torch.randn(4, 3)}, [4])
    members = [make_actor() for _ in range(3)]
    for k, member in enumerate(members):
        loss.actor_network_params[k].to_module(member)
    locs = torch.stack([m(data.clone())["loc"] for m in members])  # [3, 4, 2]
    scales = torch.stack([m(data.clone())["scale"] for m in members])
    mean = locs.mean(0)
    std = ((scales**2 + locs**2).mean(0) - mean**2).sqrt()
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = policy(data.clone())
    torch.testing.assert_close(out["loc"], mean)
    torch.testing.assert_close(out["scale"], std)
    assert out["action"].shape == (4, 2) and out["action"].abs().max() <= 1
    torch.testing.assert_close(out["action"], policy.get_dist(data.clone()).deterministic_sample)


def test_moment_matching_by_hand():
    from torchrl_esr.objectives.baseline_utils import moment_match

    mean, std = moment_match(torch.tensor([-1.0, 1.0]), torch.tensor([1.0, 1.0]))
    assert mean.item() == 0.0 and std.item() == pytest.approx(math.sqrt(2.0))


def test_balanced_priorities_by_hand():
    w_online = torch.tensor([32.0, 1.0, 0.0, 1e20])
    w_offline = torch.tensor([1.0, 32.0])  # w^(1/5) = 1, 2: normaliser 1.5
    out = balanced_priorities(w_online, w_offline, temperature=5)
    torch.testing.assert_close(out, torch.tensor([2.0 / 1.5, 1.0 / 1.5, 1e-3, 1e3]))
    with pytest.raises(ValueError, match="temperature"):
        balanced_priorities(w_online, w_offline, temperature=0)


def _density_network():
    return ValueOperator(
        MLP(in_features=5, out_features=1, num_cells=[8], activation_class=nn.Softplus, activate_last_layer=True),
        in_keys=["observation", "action"],
        out_keys=["density_ratio"],
    )


def test_density_ratio_loss_by_hand(make_batch, grad_groups):
    net = _density_network()
    loss = DensityRatioLoss(net)
    data = make_batch(6)
    data["is_online"] = torch.tensor([True, True, False, False, False, True])
    out = loss(data)
    w = net(data.clone())["density_ratio"].squeeze(-1).detach()
    on, off = w[data["is_online"]], w[~data["is_online"]]
    expected = (-torch.log(2 / (off + 1))).mean() - torch.log(2 * on / (on + 1)).mean()
    torch.testing.assert_close(out["loss_density_ratio"], expected)
    torch.testing.assert_close(out["w_online"], on.mean())
    assert grad_groups(loss, out["loss_density_ratio"]) == {"density_network_params"}


def test_density_ratio_loss_learns_the_ratio():
    """On a 2-point space with d_on = (0.8, 0.2) and d_off = (0.5, 0.5), the optimum is w = (1.6, 0.4)."""
    torch.manual_seed(0)
    net = ValueOperator(nn.Sequential(nn.Linear(1, 1), nn.Softplus()), in_keys=["x"], out_keys=["density_ratio"])
    loss = DensityRatioLoss(net)
    optim = torch.optim.Adam(loss.parameters(), lr=0.05)
    x = torch.tensor([[0.0]] * 8 + [[1.0]] * 2 + [[0.0]] * 5 + [[1.0]] * 5)  # 10 online, 10 offline
    data = TensorDict({"x": x, "is_online": torch.arange(20) < 10}, [20])
    for _ in range(400):
        optim.zero_grad()
        loss(data)["loss_density_ratio"].backward()
        optim.step()
    w = net(TensorDict({"x": torch.tensor([[0.0], [1.0]])}, [2]))["density_ratio"].squeeze(-1)
    torch.testing.assert_close(w, torch.tensor([1.6, 0.4]), atol=0.05, rtol=0)


def test_density_ratio_loss_needs_the_source_flag(make_batch):
    with pytest.raises(KeyError, match="is_online"):
        DensityRatioLoss(_density_network())(make_batch())


def test_set_keys_remaps(make_actor, make_qvalue, make_batch):
    loss = Off2OnLoss(make_actor(), make_qvalue(action_key="act"), num_members=2)
    loss.set_keys(action="act", reward="rew")
    data = make_batch(4, action_key="act", reward_key="rew")
    out = loss(data)
    assert torch.isfinite(out["loss_qvalue"]) and torch.isfinite(out["loss_actor"])
    density = DensityRatioLoss(_density_network())
    density.set_keys(is_online="online")
    data = make_batch(4)
    data["online"] = torch.tensor([True, False, True, False])
    assert torch.isfinite(density(data)["loss_density_ratio"])


def test_loop_and_vmap_agree(make_actor, make_qvalue, make_batch):
    vmapped = Off2OnLoss(make_actor(), make_qvalue(), num_members=3)
    looped = Off2OnLoss(make_actor(), make_qvalue(), num_members=3, deactivate_vmap=True)
    looped.load_state_dict(vmapped.state_dict())
    data = make_batch()
    torch.manual_seed(0)
    expected = vmapped(data.clone())
    torch.manual_seed(0)
    out = looped(data.clone())
    for key in ("loss_actor", "loss_qvalue", "loss_alpha"):
        torch.testing.assert_close(out[key], expected[key])
