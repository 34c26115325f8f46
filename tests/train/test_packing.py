"""A pack of seeds (train/packing.py): the fused update equals the seeds' separate updates (losses, gradients,
parameters, in both phases), and the lockstep gives every seed its own random numbers."""

import random

import numpy as np
import pytest
import torch
from train_fakes import random_batch

from torchrl_esr.modules import make_esr_networks, specs_from_dims
from torchrl_esr.train.esr_agent import ESRAgent, ExplorationSwitch, SequentialUpdates, sequential
from torchrl_esr.train.packing import Lockstep, PackMember, UpdateRequest, make_updates

OBS, ACT, SEEDS = 5, 3, (0, 1, 2)


def make_agent(seed: int, agent_class: type[ESRAgent] = ESRAgent, **kwargs) -> ESRAgent:
    torch.manual_seed(seed)
    nets = make_esr_networks(
        *specs_from_dims(OBS, ACT), num_members=3, sf_cells=(16, 16), head_cells=(16,), actor_cells=(16, 16)
    )
    return agent_class(nets, lr=1e-2, tau=0.05, gamma=0.9, target_entropy="auto", target_entropy_scale=0.5, **kwargs)


def gradients(agent: ESRAgent) -> dict[str, torch.Tensor]:
    return {name: p.grad.clone() for name, p in agent.loss.named_parameters() if p.grad is not None}


SWITCHES = {
    "esr": None,
    "esr_plus": ExplorationSwitch(reinit_actor=True, reinit_qvalue=True),
    "carried_adam": ExplorationSwitch(reinit_actor=True, carry_optimizer_state=True),  # one optimiser, part reset
}


@pytest.mark.parametrize("switch", SWITCHES.values(), ids=SWITCHES.keys())
def test_a_fused_update_equals_each_seeds_own_update_in_both_phases(switch):
    alone = [make_agent(seed, switch=switch) for seed in SEEDS]
    packed = [make_agent(seed, switch=switch) for seed in SEEDS]
    for step in range(6):
        if step == 3:  # the switch: psi frozen, what the switch resets drawn from each seed's generator
            for agents in (alone, packed):
                for seed, agent in zip(SEEDS, agents):
                    torch.manual_seed(100 + seed)
                    agent.start_finetuning()
        expected, requests = [], []
        for seed in SEEDS:
            batch = random_batch(16, OBS, ACT, seed=10 * step + seed, terminal=0.25)
            torch.manual_seed(step * 7 + seed)
            expected.append(alone[seed].update(batch.clone()))
            torch.manual_seed(step * 7 + seed)
            requests.append(UpdateRequest(packed[seed], batch.clone(), packed[seed].loss.action_noise(batch), True))
        fused = make_updates(requests)
        for seed in SEEDS:
            assert set(fused[seed].keys()) == set(expected[seed].keys())
            for name, value in expected[seed].items():
                torch.testing.assert_close(fused[seed][name], value, rtol=1e-5, atol=1e-5, msg=name)
            want, got = gradients(alone[seed]), gradients(packed[seed])
            assert set(got) == set(want) and got  # psi's gradients only before the switch
            for name in want:
                torch.testing.assert_close(got[name], want[name], rtol=1e-4, atol=1e-6, msg=name)
            for (name, want), got in zip(
                alone[seed].loss.state_dict().items(), packed[seed].loss.state_dict().values()
            ):
                torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6, msg=name)
            # one Adam over all seeds steps each seed's own optimiser state, which its checkpoint saves
            want_state, got_state = (a[seed].optimizer.state_dict()["state"] for a in (alone, packed))
            assert want_state.keys() == got_state.keys() and want_state
            for index, state in want_state.items():
                for key in ("step", "exp_avg", "exp_avg_sq"):
                    torch.testing.assert_close(got_state[index][key], state[key], rtol=1e-4, atol=1e-6)
    trainable = [name for name, p in packed[0].loss.named_parameters() if p.requires_grad]
    assert not any(name.startswith("sf_network_params") for name in trainable)  # psi frozen online, in the pack too


def test_updates_of_different_phases_or_steps_are_not_fused_together_but_each_is_made():
    offline, online = make_agent(0), make_agent(1)
    online.start_finetuning()
    requests = []
    for agent in (offline, online):
        batch = random_batch(16, OBS, ACT, seed=3)
        requests.append(UpdateRequest(agent, batch, agent.loss.action_noise(batch), True))
    assert requests[0].group() != requests[1].group()
    before = [p.detach().clone() for p in online.loss.qvalue_network_params.values(True, True)]
    results = make_updates(requests)
    assert all(r is not None and torch.isfinite(r["loss_qvalue"]) for r in results)
    after = list(online.loss.qvalue_network_params.values(True, True))
    assert any(not torch.equal(a, b) for a, b in zip(before, after))


def test_the_authors_step_draws_its_own_noise_so_it_is_not_fused():
    agent = make_agent(0, sequential(ESRAgent))
    assert isinstance(agent, SequentialUpdates) and not agent.fusable
    with pytest.raises(ValueError, match="pass no noise"):
        agent.update(random_batch(8, OBS, ACT), noise=torch.zeros(16, ACT))


def draws(rounds: int, update) -> list:
    """A body's random draws from torch, NumPy and Python around ``rounds`` updates."""
    out = []
    for step in range(rounds):
        out += [torch.rand(2).tolist(), np.random.rand(2).tolist(), random.random()]
        out.append(update(step))
        out.append(torch.randn(3).tolist())
    return out


def test_in_lockstep_each_body_draws_what_it_draws_alone_and_updates_are_made_together():
    def body(seed: int, update):
        def run():
            torch.manual_seed(seed), np.random.seed(seed), random.seed(seed)
            return draws(3 + seed, update)  # the bodies end at different rounds

        return run

    expected = [body(seed, lambda step: step)() for seed in SEEDS]
    rounds = []

    def make(requests):
        rounds.append(len(requests))
        torch.rand(5)  # the pack's own draws must not reach any body
        return [request for request in requests]

    lockstep = Lockstep(make)
    assert lockstep.run([body(seed, lambda step: lockstep.update(step)) for seed in SEEDS]) == expected
    assert rounds == [3, 3, 3, 2, 1]  # every waiting body in one call, until the bodies end


def test_an_exception_in_one_body_reaches_the_caller_after_the_others_end():
    def failing():
        raise RuntimeError("seed 1 failed")

    lockstep = Lockstep(lambda requests: requests)
    with pytest.raises(RuntimeError, match="seed 1 failed"):
        lockstep.run([lambda: lockstep.update(0), failing, lambda: lockstep.update(1)])


def test_a_pack_member_is_the_agent_but_for_its_update():
    agent = make_agent(0)
    lockstep = Lockstep(make_updates)
    member = PackMember(agent, lockstep)
    assert member.policy is agent.policy and member.loss is agent.loss
    member.lr = 0.5  # an attribute set on the member is the agent's
    assert agent.lr == 0.5
    [result] = lockstep.run([lambda: member.update(random_batch(8, OBS, ACT))])
    assert torch.isfinite(result["loss_actor"])
