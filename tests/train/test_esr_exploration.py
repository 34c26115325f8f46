"""The exploration options of ESR-O2O at the switch (docs/method.md section 2.9): each one's mechanism,
that the defaults leave the switch as it was, and that a checkpoint restores their state."""

import dataclasses
import math

import pytest
import torch
from train_fakes import random_batch

from torchrl_esr.modules import make_esr_networks, specs_from_dims
from torchrl_esr.objectives import ESRLoss, OptimisticESRLoss
from torchrl_esr.runs.checkpoint import latest_checkpoint, load_checkpoint, save_checkpoint
from torchrl_esr.train.esr_agent import ESRAgent, ExplorationSwitch, OptimisticESRAgent

OBS, ACT, HEADS = 3, 2, 3


def networks(seed=0, ensemble="full"):
    torch.manual_seed(seed)
    return make_esr_networks(
        *specs_from_dims(OBS, ACT),
        num_members=HEADS,
        ensemble=ensemble,
        sf_cells=(8,),
        head_cells=(8,),
        actor_cells=(8,),
    )


SWITCH = {field.name for field in dataclasses.fields(ExplorationSwitch)}


def make_agent(seed=0, **options):
    agent_class = OptimisticESRAgent if options.get("optimism_beta") else ESRAgent  # as esr_agent_class picks
    switch = ExplorationSwitch(**{key: options.pop(key) for key in SWITCH & options.keys()})
    return agent_class(
        networks(seed), lr=1e-2, tau=0.005, gamma=0.99, target_entropy_scale=0.5, switch=switch, **options
    )


def make_batch(batch=8, seed=None):
    return random_batch(batch, OBS, ACT, seed=seed)


def snapshot(params):
    return {key: value.detach().clone() for key, value in params.items(True, True)}


def pretrain(agent, steps=3):
    for step in range(steps):
        agent.update(make_batch(seed=step))


# ------------------------------------------------------------------ defaults
def test_default_options_switch_as_before():
    agent = make_agent()
    pretrain(agent)
    loss = agent.loss
    actor, qvalue = snapshot(loss.actor_network_params), snapshot(loss.qvalue_network_params)
    log_alpha = loss.log_alpha.detach().clone()
    agent.start_finetuning()
    assert not isinstance(loss, OptimisticESRLoss) and "optimism_step" not in loss.state_dict()
    assert torch.equal(loss.log_alpha, log_alpha)
    for before, params in ((actor, loss.actor_network_params), (qvalue, loss.qvalue_network_params)):
        assert all(torch.equal(before[key], value) for key, value in params.items(True, True))


# ------------------------------------------------------------------ (a) temperature reset
@pytest.mark.parametrize("reset_alpha", [True, False])
def test_alpha_after_the_switch_is_its_initial_value(reset_alpha):
    agent = make_agent(alpha_init=0.5, reset_alpha=reset_alpha)
    pretrain(agent)
    assert not math.isclose(agent.loss.alpha.item(), 0.5, rel_tol=1e-3)  # pre-training moved it
    agent.start_finetuning()
    assert torch.equal(agent.loss.log_alpha.detach(), torch.tensor(math.log(0.5))) == reset_alpha
    switched = agent.loss.log_alpha.item()
    agent.update(make_batch(seed=9))
    assert agent.loss.log_alpha.item() != switched  # still learned online


# ------------------------------------------------------------------ (b) optimism
Q = torch.tensor([[1.0, 2.0], [3.0, 6.0], [5.0, 4.0]])  # [heads, B]: mean [3, 4], sample std [2, 2]
LOG_PROB = torch.tensor([0.1, -0.2])  # [B]


def actor_terms_on(loss, q):
    """``L_actor`` per sample with the Q heads replaced by the fixed values ``q`` ``[heads, B]``."""
    loss._q = lambda psi, tensordict, params: q
    batch = make_batch(batch=q.shape[1], seed=0)
    return loss._actor_terms(batch, torch.zeros(q.shape[1], ACT), LOG_PROB)


@pytest.mark.parametrize(
    ("optimistic", "step", "expected_q"),
    [
        (False, 0, [1.0, 2.0]),  # min over heads
        (True, 0, [3.0 + 0.5 * 2.0, 4.0 + 0.5 * 2.0]),  # mean + beta_0 std
        (True, 2, [3.0 + 0.25 * 2.0, 4.0 + 0.25 * 2.0]),  # half-way: beta_0 / 2
        (True, 7, [3.0, 4.0]),  # annealed out: the mean
    ],
)
def test_optimistic_actor_loss_is_the_hand_computation(optimistic, step, expected_q):
    nets = networks()
    loss = OptimisticESRLoss(nets.actor, nets.successor_features, nets.qvalue, optimism_beta=0.5, optimism_updates=4)
    if optimistic:
        loss.start_optimism()
        loss.optimism_step.fill_(step)
    expected = 1.0 * LOG_PROB - torch.tensor(expected_q)  # alpha_init = 1
    torch.testing.assert_close(actor_terms_on(loss, Q), expected)


def test_optimism_beta_anneals_linearly_to_zero():
    nets = networks()
    loss = OptimisticESRLoss(nets.actor, nets.successor_features, nets.qvalue, optimism_beta=0.8, optimism_updates=4)
    loss.start_optimism()
    for step, beta in ((0, 0.8), (1, 0.6), (2, 0.4), (3, 0.2), (4, 0.0), (10, 0.0)):
        loss.optimism_step.fill_(step)
        torch.testing.assert_close(loss.optimism_coef, torch.tensor(beta))
    constant = OptimisticESRLoss(nets.actor, nets.successor_features, nets.qvalue, optimism_beta=0.8)
    constant.start_optimism()
    constant.optimism_step.fill_(1000)
    torch.testing.assert_close(constant.optimism_coef, torch.tensor(0.8))


def test_only_online_updates_advance_the_optimism_schedule():
    agent = make_agent(optimism_beta=1.0, optimism_updates=10)
    pretrain(agent)
    assert not agent.loss.optimistic and "optimism_step" not in agent.loss.state_dict()  # pre-training: ESR's
    agent.start_finetuning()
    assert agent.loss.optimistic and agent.loss.optimism_step.item() == 0
    pretrain(agent, steps=4)
    assert agent.loss.optimism_step.item() == 4
    torch.testing.assert_close(agent.loss.optimism_coef, torch.tensor(0.6))


def test_an_optimistic_fine_tuning_loads_a_pre_training_without_optimism_and_back():
    # the exploration screen's options fine-tune the pre-training of the paper's method (shared_pretraining)
    nets = networks()
    plain = ESRLoss(nets.actor, nets.successor_features, nets.qvalue)
    optimistic = OptimisticESRLoss(
        nets.actor, nets.successor_features, nets.qvalue, optimism_beta=0.5, optimism_updates=4
    )
    optimistic.load_state_dict(plain.state_dict())  # before the switch the two losses hold the same state
    plain.load_state_dict(optimistic.state_dict())
    optimistic.start_optimism()
    torch.testing.assert_close(optimistic.optimism_coef, torch.tensor(0.5))  # the schedule starts at the switch
    optimistic.optimism_step.fill_(2)
    with pytest.raises(RuntimeError, match='Unexpected key.*"optimism_step"'):
        plain.load_state_dict(optimistic.state_dict())  # mid-schedule: not a pre-training


def test_optimism_needs_two_heads_and_a_valid_schedule():
    nets = networks(ensemble="vanilla")
    with pytest.raises(ValueError, match="optimism_beta must be > 0"):
        OptimisticESRLoss(nets.actor, nets.successor_features, nets.qvalue, optimism_beta=-1.0)
    with pytest.raises(ValueError, match="optimism_updates"):
        OptimisticESRLoss(nets.actor, nets.successor_features, nets.qvalue, optimism_beta=1.0, optimism_updates=0)
    one = make_esr_networks(*specs_from_dims(OBS, ACT), num_members=1, sf_cells=(8,), head_cells=(8,))
    with pytest.raises(ValueError, match="at least two Q heads"):
        OptimisticESRLoss(one.actor, one.successor_features, one.qvalue, optimism_beta=1.0)


# ------------------------------------------------------------------ (c) re-initialisation
@pytest.mark.parametrize(("reinit_actor", "reinit_qvalue"), [(True, True), (True, False), (False, True)])
def test_reinit_redraws_actor_and_q_heads_and_keeps_psi_frozen(reinit_actor, reinit_qvalue):
    agent = make_agent(reinit_actor=reinit_actor, reinit_qvalue=reinit_qvalue)
    pretrain(agent)
    loss = agent.loss
    psi, actor, qvalue = (
        snapshot(loss.sf_network_params),
        snapshot(loss.actor_network_params),
        snapshot(loss.qvalue_network_params),
    )
    action_before = agent.policy(make_batch(seed=5).select("observation"))["loc"]
    agent.start_finetuning()
    for before, params, redrawn in (
        (actor, loss.actor_network_params, reinit_actor),
        (qvalue, loss.qvalue_network_params, reinit_qvalue),
    ):
        for key, value in params.items(True, True):
            assert torch.equal(before[key], value) != redrawn, key
    for key, value in loss.target_qvalue_network_params.items(True, True):
        assert torch.equal(value, loss.qvalue_network_params[key]) or not reinit_qvalue, key
    action_after = agent.policy(make_batch(seed=5).select("observation"))["loc"]
    assert torch.equal(action_before, action_after) != reinit_actor  # the acting policy is the re-drawn actor
    pretrain(agent, steps=3)  # online updates
    for key, value in loss.sf_network_params.items(True, True):
        assert torch.equal(psi[key], value) and not value.requires_grad, key


def test_reinit_draws_from_the_networks_own_initialisation():
    agent = make_agent(reinit_qvalue=True)
    pretrain(agent)
    agent.start_finetuning()
    norms = agent.loss.qvalue_network.net.norms[0]
    assert torch.equal(norms.weight, torch.ones_like(norms.weight))
    assert torch.equal(norms.bias, torch.zeros_like(norms.bias))
    weight = agent.loss.qvalue_network.net.hidden[0].weight  # [n, in, out]
    bound = 1 / math.sqrt(weight.shape[1])
    assert weight.abs().max() <= bound and not torch.equal(weight[0], weight[1])


def test_a_carried_optimiser_forgets_the_state_of_what_was_reset():
    agent = make_agent(reinit_actor=True, reset_alpha=True, carry_optimizer_state=True)
    pretrain(agent)
    optimizer = agent.optimizer
    agent.start_finetuning()
    assert agent.optimizer is optimizer
    reset = [*agent.loss.actor_network_params.values(True, True), agent.loss.log_alpha]
    assert all(p not in optimizer.state for p in reset)
    assert all(p in optimizer.state for p in agent.loss.qvalue_network_params.values(True, True))


# ------------------------------------------------------------------ psi trained online (section 2.10)
def test_finetune_sr_keeps_psi_learning_online_where_the_default_freezes_it():
    frozen, learning = make_agent(), make_agent(finetune_sr=True)
    for agent in (frozen, learning):
        pretrain(agent)
        agent.start_finetuning()
    psi_before = snapshot(learning.loss.sf_network_params)
    optimised = {id(p) for group in learning.optimizer.param_groups for p in group["params"]}
    assert all(id(p) in optimised for p in learning.loss.sf_network_params.values(True, True))
    assert not any(p.requires_grad for p in frozen.loss.sf_network_params.values(True, True))
    metrics = learning.update(make_batch(seed=11))
    assert metrics["loss_sr"] > 0 and frozen.update(make_batch(seed=11))["loss_sr"] == 0
    moved = [not torch.equal(psi_before[k], v) for k, v in learning.loss.sf_network_params.items(True, True)]
    assert all(moved)


# ------------------------------------------------------------------ checkpoint / resume
OPTIONS = {"reset_alpha": True, "reinit_actor": True, "reinit_qvalue": True, "optimism_beta": 1.0, "finetune_sr": True}


def test_a_checkpoint_restores_every_option_state(tmp_path):
    agent = make_agent(seed=0, optimism_updates=10, **OPTIONS)
    pretrain(agent)
    agent.start_finetuning()
    pretrain(agent, steps=4)
    save_checkpoint(tmp_path, {"modules": agent.state_modules(), "optimizers": agent.state_optimizers()})

    resumed = make_agent(seed=1, optimism_updates=10, **OPTIONS)
    resumed.start_finetuning()  # the pipeline redoes the switch, then loads (OfflineToOnline._restore)
    load_checkpoint(
        latest_checkpoint(tmp_path), {"modules": resumed.state_modules(), "optimizers": resumed.state_optimizers()}
    )
    assert resumed.loss.optimism_step.item() == 4
    saved, restored = agent.loss.state_dict(), resumed.loss.state_dict()
    assert saved.keys() == restored.keys()
    assert all(torch.equal(saved[key], restored[key]) for key in saved)
    torch.manual_seed(3)
    expected = agent.update(make_batch(seed=7))
    torch.manual_seed(3)
    got = resumed.update(make_batch(seed=7))
    assert all(torch.equal(expected[key], got[key]) for key in expected.keys())
    assert resumed.loss.optimism_step.item() == 5
