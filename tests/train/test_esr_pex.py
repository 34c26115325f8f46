"""ESR-O2O with policy expansion (docs/method.md section 2.11): the policy set's choice, pi_0 frozen,
pi_1 fresh or a copy, Q heads kept or re-initialised, the TD target's a' from the policy set, and that
it pre-trains as esr (one pre-training for both)."""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type
from train_fakes import random_batch

from torchrl_esr.modules import make_esr_networks, specs_from_dims
from torchrl_esr.objectives.esr_pex import ESRPEXPolicy, PolicyExpansionESRLoss
from torchrl_esr.objectives.pex import expansion_choice
from torchrl_esr.train.esr_agent import ESRAgent, ESRPEXAgent, ExplorationSwitch, OptimisticESRAgent, esr_agent_class

OBS, ACT, HEADS = 3, 2, 3


def networks(seed=0):
    torch.manual_seed(seed)
    return make_esr_networks(
        *specs_from_dims(OBS, ACT), num_members=HEADS, sf_cells=(8,), head_cells=(8,), actor_cells=(8,)
    )


def make_agent(cls=ESRPEXAgent, seed=0, **options):
    extra = {"inv_temperature": options.pop("inv_temperature", 10.0)} if cls is ESRPEXAgent else {}
    switch = ExplorationSwitch(**options)  # the options these tests set are the switch's
    return cls(networks(seed), lr=1e-2, tau=0.005, gamma=0.99, target_entropy_scale=0.5, switch=switch, **extra)


def snapshot(module):
    return {name: value.detach().clone() for name, value in module.state_dict().items()}


def switched(**options):
    agent = make_agent(**options)
    for step in range(3):
        agent.update(random_batch(8, OBS, ACT, seed=step))
    return agent


def test_pre_training_is_esrs_update_for_update():
    esr, pex = make_agent(ESRAgent), make_agent()
    for step in range(3):
        batch = random_batch(8, OBS, ACT, seed=step)
        torch.manual_seed(step)
        a = esr.update(batch.clone())
        torch.manual_seed(step)
        b = pex.update(batch.clone())
        assert all(torch.equal(a[key], b[key]) for key in a.keys())
    assert esr.loss.state_dict().keys() == pex.loss.state_dict().keys()  # a pre-training loads into either


def test_the_choice_probabilities_are_the_softmax_of_the_heads_minimum():
    agent = switched(inv_temperature=3.0)
    agent.start_finetuning()
    loss = agent.loss
    batch = random_batch(5, OBS, ACT, seed=9)
    action_0, action_1 = torch.rand(5, ACT) * 2 - 1, torch.rand(5, ACT) * 2 - 1
    probs, choice = loss.choose(batch, action_0, action_1, sample=False)

    @torch.no_grad()
    def heads_min(action):  # Q_k(psi_k(s, a)) for each head k, by the networks themselves
        psi = loss.sf_network.features(batch["observation"], action, params=loss.sf_network_params)
        return loss.qvalue_network.values(psi, loss.qvalue_network_params).squeeze(-1).min(0).values  # [B]

    v0, v1 = heads_min(action_0), heads_min(action_1)
    for row in range(5):
        e0, e1 = math.exp(3.0 * float(v0[row])), math.exp(3.0 * float(v1[row]))
        assert float(probs[row, 0]) == pytest.approx(e0 / (e0 + e1), rel=1e-5)
        assert float(probs[row, 1]) == pytest.approx(e1 / (e0 + e1), rel=1e-5)
    assert torch.equal(choice, (v1 > v0).long())
    expected, _ = expansion_choice(torch.stack([v0, v1], -1), 3.0, sample=False)
    torch.testing.assert_close(probs, expected)


def test_the_agent_acts_with_the_policy_set_and_evaluates_its_modes():
    agent = switched()
    agent.start_finetuning()
    assert isinstance(agent.policy, ESRPEXPolicy)
    td = TensorDict({"observation": torch.randn(6, OBS)}, [6])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = agent.policy(td.clone())
    loss = agent.loss
    mode_0 = torch.tanh(loss.offline_actor(td.clone())["loc"])
    mode_1 = torch.tanh(loss.actor_network(td.clone())["loc"])
    probs, _ = loss.choose(td, mode_0, mode_1, sample=False)
    torch.testing.assert_close(out["pex_probs"], probs)
    torch.testing.assert_close(out["action"], torch.where((probs[:, :1] >= probs[:, 1:]), mode_0, mode_1))
    single = agent.policy(TensorDict({"observation": torch.randn(OBS)}, []))  # one env, as the collector
    assert single["action"].shape == (ACT,) and single["pex_choice"].shape == ()


def test_pi_0_is_frozen_and_unchanged_by_updates_while_pi_1_learns():
    agent = switched()
    pretrained = snapshot(agent.loss.actor_network)
    agent.start_finetuning()
    loss = agent.loss
    pi_0 = loss.offline_actor
    assert snapshot(pi_0).keys() == pretrained.keys()
    assert all(torch.equal(pretrained[k], v) for k, v in snapshot(pi_0).items())  # pi_0 = the pre-trained actor
    assert not any(p.requires_grad for p in pi_0.parameters())
    held = {id(p) for group in agent.optimizer.param_groups for p in group["params"]}
    assert not held & {id(p) for p in pi_0.parameters()}  # no optimiser state
    before_1 = snapshot(loss.actor_network)
    for step in range(4):
        agent.update(random_batch(8, OBS, ACT, seed=10 + step))
    assert all(torch.equal(pretrained[k], v) for k, v in snapshot(pi_0).items())
    assert all(p.grad is None for p in pi_0.parameters())
    assert any(not torch.equal(before_1[k], v) for k, v in snapshot(loss.actor_network).items())  # pi_1 learns
    assert agent.warmup_policy is pi_0


@pytest.mark.parametrize("copy", [True, False])
def test_pi_1_starts_as_a_copy_of_pi_0_or_fresh(copy):
    agent = switched(reinit_actor=not copy)
    agent.start_finetuning()
    pi_0, pi_1 = snapshot(agent.loss.offline_actor), snapshot(agent.loss.actor_network)
    same = all(torch.equal(pi_0[k], pi_1[k]) for k in pi_0)
    assert same == copy


@pytest.mark.parametrize("reinit", [True, False])
def test_the_q_heads_and_their_targets_are_kept_or_re_initialised(reinit):
    agent = switched(reinit_actor=True, reinit_qvalue=reinit)
    loss = agent.loss
    heads = {k: v.clone() for k, v in loss.qvalue_network_params.items(True, True)}
    targets = {k: v.clone() for k, v in loss.target_qvalue_network_params.items(True, True)}
    agent.start_finetuning()
    changed = [not torch.equal(heads[k], v) for k, v in loss.qvalue_network_params.items(True, True)]
    assert any(changed) == reinit
    new_targets = dict(loss.target_qvalue_network_params.items(True, True))
    assert any(not torch.equal(targets[k], v) for k, v in new_targets.items()) == reinit
    if reinit:  # the targets start as the new heads
        assert all(torch.equal(new_targets[k], v) for k, v in loss.qvalue_network_params.items(True, True))


def test_the_td_targets_next_action_comes_from_the_policy_set():
    agent = switched(inv_temperature=1e6)  # the choice is the argmax
    loss = agent.loss
    next_td = random_batch(16, OBS, ACT, seed=3)["next"]
    action_1, log_prob_1 = torch.rand(16, ACT) * 2 - 1, torch.randn(16)
    same = loss._next_actions(next_td, action_1, log_prob_1)
    assert same[0] is action_1 and same[1] is log_prob_1  # before the switch: the actor's sample
    agent.start_finetuning()
    torch.manual_seed(5)
    action, log_prob = loss._next_actions(next_td, action_1, log_prob_1)
    torch.manual_seed(5)
    action_0, log_prob_0 = loss.sample_offline(next_td)
    pick_0 = loss.expansion_value(next_td, action_0) > loss.expansion_value(next_td, action_1)
    assert pick_0.any() or (~pick_0).any()
    torch.testing.assert_close(action, torch.where(pick_0.unsqueeze(-1), action_0, action_1))
    torch.testing.assert_close(log_prob, torch.where(pick_0, log_prob_0, log_prob_1))


def test_a_checkpoint_of_the_online_phase_restores_pi_0():
    agent = switched()
    agent.start_finetuning()
    agent.update(random_batch(8, OBS, ACT, seed=20))
    saved = agent.loss.state_dict()
    fresh = make_agent(seed=1)
    fresh.start_finetuning()  # the pipeline's restore: the switch, then the checkpoint
    fresh.loss.load_state_dict(saved)
    assert all(
        torch.equal(v, fresh.loss.offline_actor.state_dict()[k])
        for k, v in agent.loss.offline_actor.state_dict().items()
    )


def test_policy_expansion_needs_a_tanh_normal_actor_and_a_non_negative_temperature():
    nets = networks()
    with pytest.raises(ValueError, match="inv_temperature"):
        PolicyExpansionESRLoss(nets.actor, nets.successor_features, nets.qvalue, inv_temperature=-1.0)


@pytest.mark.parametrize(
    "algo, agent_class",
    [
        ("esr", ESRAgent),
        ("esr_plus", ESRAgent),
        ("esr_optimistic", OptimisticESRAgent),
        ("esr_pex", ESRPEXAgent),
        ("esr_pex_copy", ESRPEXAgent),
        ("esr_pex_reinit", ESRPEXAgent),
        ("esr_pex_warmup", ESRPEXAgent),
    ],
)
def test_the_settings_pick_the_variant_and_the_paper_method_is_the_plain_agent(algo, agent_class):
    from recipe_config import settings

    chosen, _ = esr_agent_class(settings(f"algo={algo}").algo)
    assert chosen is agent_class
