"""The authors' released-code variant of ESR-O2O (``algo=esr_author``): hand-computed losses and update order."""

import pytest
import torch
from tensordict import TensorDict

from torchrl_esr.modules import make_esr_networks, specs_from_dims
from torchrl_esr.objectives import ESRLoss, ESRVariant
from torchrl_esr.train.esr_agent import ESRAgent, ExplorationSwitch, sequential

OBS, ACT = 3, 2
AUTHOR = {"target": "min", "next_features_for_q": "online", "term_reduction": "mean"}


def make_nets(n=2, head="mlp", cells=(16,)):
    return make_esr_networks(
        *specs_from_dims(OBS, ACT),
        num_members=n,
        ensemble="all_pairs",
        head=head,
        sf_cells=cells,
        head_cells=cells,
        actor_cells=cells,
        sf_layer_norm=False,
    )


def make_loss(n=2, head="mlp", **kwargs):
    nets = make_nets(n, head)
    kwargs.setdefault("sr_in_critic", False)  # each term on its own, as ESRAgent trains them
    return ESRLoss(nets.actor, nets.successor_features, nets.qvalue, variant=ESRVariant.authors_code(), **kwargs)


def hand_batch():
    return TensorDict(
        {
            "observation": torch.tensor([[1.0, 2.0, 0.0], [3.0, 4.0, 0.0], [5.0, 6.0, 0.0]]),
            "action": torch.tensor([[1.0, 0.0], [0.0, 0.5], [0.0, 0.0]]),
            "next": {
                "observation": torch.zeros(3, 3),
                "reward": torch.tensor([[1.0], [0.0], [2.0]]),
                "terminated": torch.tensor([[False], [True], [False]]),
                "done": torch.tensor([[False], [True], [True]]),
            },
        },
        [3],
    )


def random_batch(batch=8):
    done = torch.zeros(batch, 1, dtype=torch.bool)
    return TensorDict(
        {
            "observation": torch.randn(batch, OBS),
            "action": torch.rand(batch, ACT) * 2 - 1,
            "next": {
                "observation": torch.randn(batch, OBS),
                "reward": torch.randn(batch, 1),
                "done": done,
                "terminated": done,
            },
        },
        [batch],
    )


def test_the_structure_has_no_psi_layernorm_and_q_of_shape_heads_members_batch():
    nets = make_nets(n=3)
    assert nets.successor_features.net.norms is None and nets.qvalue.net.norms is not None
    loss = ESRLoss(nets.actor, nets.successor_features, nets.qvalue, variant=ESRVariant.authors_code())
    _, meta = loss.qvalue_loss(random_batch(5))
    assert meta["q"].shape == (3, 3, 5) and meta["target_q"].shape == (3, 3, 5)


def test_losses_match_a_hand_computation_with_the_q_target_from_the_online_psi():
    loss = make_loss(head="linear", backup_entropy=False, bc_coef=1.0, alpha_init=0.5)
    loss.make_value_estimator(gamma=0.9)
    psi, target_psi = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], [[5.0, 5.0, 5.0], [7.0, 7.0, 7.0]]
    w, target_w = [[1.0, 1.0, 0.0], [2.0, 0.0, 0.0]], [[0.5, 0.5, 0.0], [1.0, 1.0, 0.0]]
    with torch.no_grad():  # zero weights: psi_i is its output bias, Q_j(psi) = psi . w_j
        for params, bias in ((loss.sf_network_params, psi), (loss.target_sf_network_params, target_psi)):
            params["net", "hidden", "0", "weight"].zero_()
            params["net", "out", "weight"].zero_()
            params["net", "out", "bias"].copy_(torch.tensor(bias).unsqueeze(1))
        loss.qvalue_network_params["net", "out", "weight"].copy_(torch.tensor(w).unsqueeze(-1))
        loss.target_qvalue_network_params["net", "out", "weight"].copy_(torch.tensor(target_w).unsqueeze(-1))
    log_prob_pi = [-1.0, -2.0, -3.0]

    def sample(sources, noise=None):  # a~ = 0 with fixed log-probabilities, a' the same
        batch = sum(source.shape[0] for source in sources)
        return torch.zeros(batch, ACT, requires_grad=True), torch.tensor((log_prob_pi * 2)[:batch], requires_grad=True)

    loss._sample_actions = sample
    out = loss(hand_batch())
    # Q[j, i] = psi_i . w_j: head 0 -> (1, 1), head 1 -> (2, 0). Target heads on the ONLINE psi:
    # Qbar[0, i] = 0.5, Qbar[1, i] = 1 for both members; min over heads = 0.5 (psi_bar would give 5 and 7).
    rewards, alive = [1.0, 0.0, 2.0], [1, 0, 1]
    y = [r + 0.9 * m * 0.5 for r, m in zip(rewards, alive)]
    q = [[1.0, 1.0], [2.0, 0.0]]
    expected_q = sum((q[j][i] - y[b]) ** 2 for j in range(2) for i in range(2) for b in range(3)) / 12
    assert out["loss_qvalue"].item() == pytest.approx(expected_q, rel=1e-6)
    # psi's own target reads psi_bar: y_psi_i = s + 0.9 (1 - terminated) psi_bar_i; mean over members and entries
    obs = hand_batch()["observation"].tolist()
    expected_sr = (
        sum(
            (psi[i][f] - (obs[b][f] + 0.9 * alive[b] * target_psi[i][f])) ** 2
            for i in range(2)
            for b in range(3)
            for f in range(3)
        )
        / 18
    )
    assert out["loss_sr"].item() == pytest.approx(expected_sr, rel=1e-6)
    # actor: alpha log pi - mean_i min_j Q[j, i] = 0.5 log pi - mean(1, 0), plus 1 * mean_A (a~ - a)^2
    bc = [0.5, 0.125, 0.0]
    expected_actor = sum(0.5 * lp - 0.5 + c for lp, c in zip(log_prob_pi, bc)) / 3
    assert out["loss_actor"].item() == pytest.approx(expected_actor, rel=1e-6)


@pytest.mark.parametrize("name, owner", [("loss_sr", "sf"), ("loss_qvalue", "qvalue"), ("loss_actor", "actor")])
def test_each_loss_puts_gradients_only_on_its_own_network(name, owner):
    loss = make_loss(n=3, bc_coef=1.0)
    loss(random_batch())[name].backward()
    for network in ("sf", "qvalue", "actor"):
        grads = [p.grad for p in getattr(loss, f"{network}_network_params").values(True, True)]
        assert any(g is not None and g.abs().sum() > 0 for g in grads) == (network == owner), network
    for target in ("target_sf_network_params", "target_qvalue_network_params"):
        assert all(p.grad is None for p in getattr(loss, target).values(True, True))


def test_the_q_target_ignores_psi_bar():
    loss = make_loss()
    batch = random_batch()
    torch.manual_seed(0)
    before = loss.qvalue_loss(batch.clone())[1]["target_q"]
    with torch.no_grad():
        for p in loss.target_sf_network_params.values(True, True):
            p.add_(1.0)
    torch.manual_seed(0)
    torch.testing.assert_close(loss.qvalue_loss(batch.clone())[1]["target_q"], before)


def agent(n=2):
    return sequential(ESRAgent)(
        make_nets(n),
        lr=1e-3,
        tau=0.005,
        gamma=0.99,
        switch=ExplorationSwitch(carry_optimizer_state=True),
        bc_coef=1.0,
        variant=ESRVariant(head_inputs="all", **AUTHOR),
    )


def test_the_authors_code_is_the_variant_of_its_settings_on_all_pairs_networks():
    assert agent().loss.variant == ESRVariant.authors_code() == ESRVariant(head_inputs="all", **AUTHOR)
    assert make_nets().head_inputs == "all"


def test_sequential_updates_step_psi_before_q_reads_it():
    learner = agent()
    batch = random_batch()
    psi_before = learner.loss.sf_network_params.clone()
    q_seen = []
    original = learner.loss.qvalue_loss

    def spy(td):  # psi as the Q loss sees it
        q_seen.append(learner.loss.sf_network_params.clone())
        return original(td)

    learner.loss.qvalue_loss = spy
    learner.update(batch)
    seen, key = q_seen[0], ("net", "out", "bias")
    assert not torch.equal(seen[key], psi_before[key])  # psi stepped first
    torch.testing.assert_close(seen[key], learner.loss.sf_network_params[key])  # and not again afterwards


def test_online_psi_gets_no_update_and_the_optimiser_state_carries_over():
    learner = agent()
    for _ in range(2):
        learner.update(random_batch())
    optimizer, state_steps = learner.optimizer, {id(p): s["step"].item() for p, s in learner.optimizer.state.items()}
    learner.start_finetuning()
    assert learner.optimizer is optimizer and learner.loss.bc_coef == 0.0
    psi_before = learner.loss.sf_network_params.clone()
    q_before = learner.loss.qvalue_network_params.clone()
    metrics = learner.update(random_batch())
    assert metrics["loss_sr"] == 0
    for key, value in learner.loss.sf_network_params.items(True, True):
        torch.testing.assert_close(value, psi_before[key], rtol=0, atol=0)
    assert not all(torch.equal(v, q_before[k]) for k, v in learner.loss.qvalue_network_params.items(True, True))
    for p in learner.loss.qvalue_network_params.values(True, True):
        assert learner.optimizer.state[p]["step"].item() == state_steps[id(p)] + 1  # Adam moments carried over
