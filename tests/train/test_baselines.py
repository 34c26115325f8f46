"""Agent-level tests of the baselines: each builder trains the right parameters, and each
method's switch to online does what docs/method.md section 5 says."""

import dataclasses
import warnings

import pytest
import torch
from recipe_config import settings
from tensordict import TensorDict

from torchrl_esr.config.choices import FinetuneMode
from torchrl_esr.config.schema import AlgoConfig, NetworkConfig
from torchrl_esr.data import (
    OfflineDataset,
    make_finetune_buffer,
    make_offline_buffer,
    make_online_buffer,
    make_transitions,
)
from torchrl_esr.objectives.pex import PEXPolicy
from torchrl_esr.objectives.proto import LinearAnneal
from torchrl_esr.train.agent import AgentSpec
from torchrl_esr.train.baselines import BUILDERS, BalancedReplay, CalQLFinetuneBuffer
from torchrl_esr.train.registry import AGENTS

OBS, ACT = 4, 2
NETWORK = NetworkConfig(num_members=2, sf_cells=[8], head_cells=[8], actor_cells=[8], critic_cells=[8])
SPEC = AgentSpec(NETWORK, OBS, ACT)


def algo_config(name: str, **overrides) -> AlgoConfig:
    """``recipes/config/algo/<name>.yaml`` as the recipe resolves it (env = reacher), typed."""
    return dataclasses.replace(settings(f"algo={name}").algo, **overrides)


def make_agent(name: str, **overrides):
    small = {"rlpd": {"num_members": 3}, "off2on": {"num_members": 2}, "wsrl": {"num_members": 3}}.get(name, {})
    return AGENTS[name](algo_config(name, **small, **overrides), SPEC)


def batch(n: int = 16, **extra) -> TensorDict:
    done = torch.zeros(n, 1, dtype=torch.bool)
    return TensorDict(
        {
            "observation": torch.randn(n, OBS),
            "action": torch.rand(n, ACT) * 2 - 1,
            "next": {
                "observation": torch.randn(n, OBS),
                "reward": torch.rand(n, 1),
                "done": done,
                "terminated": done.clone(),
                "truncated": done.clone(),
            },
            **extra,
        },
        [n],
    )


def dataset(rewards, episode_ends) -> OfflineDataset:
    """A TED dataset with the given rewards; an episode ends (truncated) after each index in ``episode_ends``."""
    n = len(rewards)
    truncated = torch.zeros(n, dtype=torch.bool)
    truncated[list(episode_ends)] = True
    episode = torch.cat([torch.zeros(1, dtype=torch.long), truncated[:-1].long()]).cumsum(0)
    data = make_transitions(
        observation=torch.randn(n, OBS),
        action=torch.rand(n, ACT) * 2 - 1,
        reward=torch.tensor(rewards),
        next_observation=torch.randn(n, OBS),
        terminated=torch.zeros(n, dtype=torch.bool),
        truncated=truncated,
        episode=episode,
    )
    return OfflineDataset(data, torch.zeros(OBS), torch.ones(OBS), "test", "test", {})


def flat_params(module) -> dict[str, torch.Tensor]:
    return {name: p.detach().clone() for name, p in module.named_parameters()}


def changed(before: dict, after: dict) -> set[str]:
    """Top-level parameter groups (first name component) with any changed value."""
    return {name.split(".")[0] for name in before if not torch.equal(before[name], after[name])}


# ---------------------------------------------------------------------------- every builder
TRAINED_OFFLINE = {
    "iql": {"actor_network_params", "qvalue_network_params", "value_network_params"},
    "pex": {"actor_network_params", "qvalue_network_params", "value_network_params"},
    "proto": {"actor_network_params", "qvalue_network_params", "value_network_params"},
    "cql": {"actor_network_params", "qvalue_network_params", "log_alpha"},
    "calql": {"actor_network_params", "qvalue_network_params", "log_alpha"},
    "awac": {"actor_network_params", "qvalue_network_params"},
    "td3bc": {"actor_network_params", "qvalue_network_params"},
    "sac": {"actor_network_params", "qvalue_network_params", "log_alpha"},
    "rlpd": {"actor_network_params", "qvalue_network_params", "log_alpha"},
    "wsrl": {"actor_network_params", "qvalue_network_params", "log_alpha"},
}


@pytest.mark.parametrize("name", sorted(TRAINED_OFFLINE))
def test_update_trains_exactly_the_method_networks_and_returns_finite_losses(name):
    agent = make_agent(name)
    before = flat_params(agent.loss)
    targets = {k: v.clone() for k, v in agent.loss.state_dict().items() if k.startswith("target_")}
    metrics = agent.update(batch(mc_return=torch.zeros(16, 1)))
    losses = {k: v for k, v in metrics.items() if k.startswith("loss_")}
    assert losses and all(torch.isfinite(v).all() for v in losses.values())
    assert changed(before, flat_params(agent.loss)) == TRAINED_OFFLINE[name]
    # targets move by Polyak averaging after the step (TD3+BC: on its actor steps, the first included)
    after = agent.loss.state_dict()
    assert any(not torch.equal(v, after[k]) for k, v in targets.items() if k.startswith("target_qvalue"))


def test_every_baseline_is_registered_with_its_config():
    assert set(BUILDERS) == {"iql", "cql", "td3bc", "awac", "calql", "pex", "proto", "off2on", "rlpd", "sac", "wsrl"}
    for name in BUILDERS:
        assert AGENTS[name] is BUILDERS[name] and algo_config(name).name == name


# ---------------------------------------------------------------------------- no pre-training
def test_sac_and_rlpd_skip_pretraining_and_rlpd_has_layer_norm_critics_and_symmetric_data():
    sac, rlpd = make_agent("sac"), AGENTS["rlpd"](algo_config("rlpd"), SPEC)
    assert sac.pretrains is False and rlpd.pretrains is False
    assert algo_config("sac").finetune_data is FinetuneMode.online and algo_config("sac").random_frames == 5000
    assert algo_config("rlpd").finetune_data is FinetuneMode.symmetric
    assert rlpd.loss.num_qvalue_nets == 10 and rlpd.loss.sub_sample_len == 2
    assert rlpd.loss.qvalue_network_params.batch_size == (10,)  # ten stacked critics
    assert any(isinstance(m, torch.nn.LayerNorm) for m in rlpd.loss.qvalue_network.modules())
    assert rlpd.loss.target_entropy.item() == -ACT / 2


# ---------------------------------------------------------------------------- TD3+BC
def test_td3bc_updates_the_actor_every_second_step_only():
    agent = make_agent("td3bc")
    actor = lambda: flat_params(agent.loss.actor_network_params)  # noqa: E731
    first = actor()
    agent.update(batch())
    second = actor()
    agent.update(batch())
    third = actor()
    agent.update(batch())
    assert first.keys() and changed(first, second) and not changed(second, third) and changed(third, actor())


# ---------------------------------------------------------------------------- PEX
@pytest.fixture
def rl_warnings_on(monkeypatch):
    """TorchRL's own warnings, which tests/conftest.py turns off, on for this test."""
    monkeypatch.setattr("torchrl.objectives.common.rl_warnings", lambda: True)


def test_pex_freezes_pi0_trains_a_new_pi1_from_the_offline_critics(rl_warnings_on):
    agent = make_agent("pex")
    agent.update(batch())
    offline_actor = {k: v.clone() for k, v in agent.loss.actor_network_params.flatten_keys(".").items()}
    offline_q = agent.loss.qvalue_network_params.data.clone()
    offline_v = agent.loss.value_network_params.data.clone()
    offline_target_q = agent.loss.target_qvalue_network_params.data.clone()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # TorchRL's "no target network updater" among them
        agent.start_finetuning()

    assert isinstance(agent.policy, PEXPolicy)
    pi0 = dict(agent.offline_actor.named_parameters())
    assert all(not p.requires_grad for p in pi0.values())
    assert set(agent.state_modules()) == {"loss", "offline_actor"}
    # pi_0 is the offline actor; pi_1 is a fresh one; critics carried over exactly
    assert [torch.equal(p, offline_actor[k]) for k, p in zip(offline_actor, pi0.values())] == [True] * len(pi0)
    assert not torch.equal(
        next(iter(agent.loss.actor_network_params.flatten_keys(".").values())), next(iter(offline_actor.values()))
    )
    assert (agent.loss.qvalue_network_params.data == offline_q).all() and (
        agent.loss.value_network_params.data == offline_v
    ).all()
    assert (agent.loss.target_qvalue_network_params.data == offline_target_q).all()
    assert not any(
        p.data_ptr() in {q.data_ptr() for q in agent.optimizer.param_groups[0]["params"]} for p in pi0.values()
    )

    pi1_before = flat_params(agent.loss.actor_network_params)
    for _ in range(3):
        agent.update(batch())
    assert all(torch.equal(p, offline_actor[k]) for k, p in zip(offline_actor, agent.offline_actor.parameters()))
    assert changed(pi1_before, flat_params(agent.loss.actor_network_params))
    target_q = agent.loss.target_qvalue_network_params.data
    assert not (target_q == offline_target_q).all()  # the carried-over targets follow the critics online
    acted = agent.policy(batch(5).select("observation"))
    assert acted["action"].shape == (5, ACT) and torch.allclose(acted["pex_probs"].sum(-1), torch.ones(5))


# ---------------------------------------------------------------------------- PROTO
def test_proto_starts_from_the_iql_networks_and_anneals_tau_on_per_update(rl_warnings_on):
    agent = make_agent("proto", tau_on_start=1.0, tau_on_end=0.2, tau_on_steps=4)
    agent.update(batch())
    actor = agent.loss.actor_network_params.data.clone()
    q = agent.loss.qvalue_network_params.data.clone()
    target_q = agent.loss.target_qvalue_network_params.data.clone()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        agent.start_finetuning()
    assert (agent.loss.actor_network_params.data == actor).all()
    assert (agent.loss.target_qvalue_network_params.data == target_q).all()
    assert (agent.loss.target_actor_network_params.data == actor).all()  # pi_bar starts at pi_0
    assert (agent.loss.qvalue_network_params.data == q).all()
    schedule = LinearAnneal(1.0, 0.2, 4)
    seen = [float(agent.update(batch())["tau_on"]) for _ in range(6)]
    assert seen == pytest.approx([schedule(k) for k in range(6)])
    assert seen == pytest.approx([1.0, 0.8, 0.6, 0.4, 0.2, 0.2])
    assert int(agent.loss.online_updates) == 6  # in the state dict: a resumed run continues the schedule
    assert "online_updates" in agent.state_modules()["loss"].state_dict()


# ---------------------------------------------------------------------------- Cal-QL
def test_calql_batches_carry_hand_computed_mc_returns_offline_and_zero_online():
    agent = make_agent("calql", gamma=0.5)
    data = dataset([1.0, 1.0, 1.0, 2.0, 2.0], episode_ends=[2, 4])
    expected = torch.tensor([1.75, 1.5, 1.0, 3.0, 2.0])  # G_t = r_t + 0.5 G_{t+1}, restarting per episode
    online = make_online_buffer(100, 8)
    finetune = make_finetune_buffer("symmetric", online, data, batch_size=8)
    offline_sampler, finetune_sampler = agent.prepare_buffers(data, make_offline_buffer(data, 64), finetune)

    sampled = offline_sampler.sample()
    torch.testing.assert_close(sampled["mc_return"].squeeze(-1), expected[sampled["index"]])
    assert isinstance(finetune_sampler, CalQLFinetuneBuffer)
    assert finetune_sampler.sample()["mc_return"].shape == (8, 1)  # all offline while no online data

    online.extend(batch(10))
    mixed = finetune_sampler.sample()
    assert mixed.shape == (8,) and len(finetune_sampler) == 15
    offline_rows, online_rows = mixed[:4], mixed[4:]
    assert set(offline_rows["mc_return"].squeeze(-1).tolist()) <= set(expected.tolist())
    assert (online_rows["mc_return"] == 0).all()
    assert torch.isfinite(agent.update(mixed)["calql_bound_rate"])


def test_calql_refuses_relabeled_offline_rewards():
    agent = make_agent("calql")
    data = dataset([1.0, 1.0], episode_ends=[1])
    finetune = make_finetune_buffer("symmetric", make_online_buffer(10, 4), data, batch_size=4)
    finetune.mode = "relabeled"
    with pytest.raises(ValueError, match="finetune.data=symmetric"):
        agent.prepare_buffers(data, make_offline_buffer(data, 4), finetune)


# ---------------------------------------------------------------------------- Off2On
def test_off2on_switch_carries_every_pretrained_pair_and_acts_with_the_ensemble():
    agent = make_agent("off2on")
    agent.update(batch())
    pairs = [member.qvalue_network_params.data.clone() for member in agent.members]  # N x [2, ...]
    actors = [member.actor_network_params.data.clone() for member in agent.members]
    assert set(agent.state_modules()) == {"members"}
    agent.start_finetuning()
    for k, (pair, actor) in enumerate(zip(pairs, actors)):
        assert (agent.loss.qvalue_network_params.data[2 * k : 2 * k + 2] == pair).all()
        assert (agent.loss.actor_network_params.data[k] == actor).all()
    assert set(agent.state_modules()) == {"loss", "density_ratio"}
    assert "loss_cql" not in agent.update(batch(is_online=torch.zeros(16, dtype=torch.bool))).keys()


def test_balanced_replay_samples_by_priority_and_new_online_rows_get_the_max():
    offline = batch(6)
    online = make_online_buffer(20, 4)
    replay = BalancedReplay(offline, online, batch_size=32)
    replay.update_priority(torch.arange(6), torch.tensor([0.0, 0.0, 0.0, 4.0, 0.0, 0.0]))
    drawn = replay.sample()
    assert (drawn["replay_index"] == 3).all() and not drawn["is_online"].any()
    torch.testing.assert_close(drawn["observation"], offline["observation"][[3] * 32])
    replay.extend(batch(2))
    assert replay.online_priority[:2].tolist() == [4.0, 4.0] and len(replay) == 8
    drawn = replay.sample(4000)
    online_share = drawn["is_online"].float().mean().item()
    assert abs(online_share - 8 / 12) < 0.05  # priorities 4 (offline row 3), 4, 4 (online rows)
    assert set(drawn["replay_index"].tolist()) == {3, 6, 7}


def test_off2on_updates_priorities_of_the_sampled_rows():
    agent = make_agent("off2on")
    data = dataset([0.5] * 10, episode_ends=[9])
    online = make_online_buffer(50, 8)
    _, replay = agent.prepare_buffers(
        data, make_offline_buffer(data, 8), make_finetune_buffer("online", online, batch_size=8)
    )
    agent.start_finetuning()
    replay.extend(batch(10))
    drawn = replay.sample()
    metrics = agent.update(drawn)
    assert torch.isfinite(metrics["loss_density_ratio"])
    priorities = torch.cat([replay.offline_priority, replay.online_priority[:10]])
    assert not torch.equal(priorities[drawn["replay_index"]], torch.ones(8))
    untouched = torch.ones(20, dtype=torch.bool)
    untouched[drawn["replay_index"]] = False
    assert (priorities[untouched] == 1).all()


@pytest.mark.parametrize(
    "algo, key, locomotion, antmaze",
    [
        ("iql", "expectile", 0.7, 0.9),
        ("iql", "temperature", 3.0, 10.0),
        ("proto", "expectile", 0.7, 0.9),
        ("pex", "expectile", 0.7, 0.9),
        ("pex", "temperature", 10.0, 10.0),
        ("awac", "awac_lambda", 0.3333, 0.1),
    ],
)
def test_baseline_settings_follow_the_env_family(algo, key, locomotion, antmaze):
    for env in ("reacher", "walker_run_jump", "metaworld_drawer"):
        assert getattr(settings(f"algo={algo}", f"env={env}").algo, key) == locomotion
    assert getattr(settings(f"algo={algo}", "env=antmaze_umaze").algo, key) == antmaze


@pytest.mark.parametrize(
    "algo, steps",
    [("esr", 1_000_000), ("esr_n4", 1_000_000), ("iql", 1_000_000), ("cql", 1_000_000), ("td3bc", 1_000_000)]
    + [(algo, 500_000) for algo in ("awac", "pex", "proto", "off2on")],
)
def test_paper_scale_pretrains_each_algorithm_for_its_source_budget(algo, steps):
    run = settings(f"algo={algo}", "scale=paper")
    assert run.pretrain.steps == steps
    assert (run.pretrain.eval_every, run.finetune.eval_every) == (50_000, 10_000)
    assert (run.finetune.frames, run.eval.episodes) == (250_000, 10)


def test_paper_scale_gives_esr_author_the_authors_code_budget():
    run = settings("algo=esr", "algo.name=esr_author", "scale=paper")
    assert (run.pretrain.steps, run.pretrain.eval_every) == (500_000, 5_000)
    assert (run.finetune.eval_every, run.eval.episodes) == (5_000, 10)


@pytest.mark.parametrize("scale, steps, eval_every", [("demo", 3000, 1500), ("small", 4000, 2000)])
@pytest.mark.parametrize("algo", ["esr", "pex", "awac"])
def test_demo_and_small_budgets_do_not_depend_on_the_algorithm(scale, steps, eval_every, algo):
    run = settings(f"algo={algo}", f"scale={scale}")
    assert (run.pretrain.steps, run.pretrain.eval_every) == (steps, eval_every)
    assert run.paper_budget is None


def test_esr_behaviour_cloning_is_off_in_fine_tuning():
    from torchrl_esr.envs import get_task_pair
    from torchrl_esr.train.builders import make_agent as make_recipe_agent

    agent = make_recipe_agent(settings("algo=esr", "env=antmaze_umaze").algo, NETWORK, get_task_pair("antmaze_umaze"))
    assert agent.loss.bc_coef == 2.5  # the paper's AntMaze BC, pre-training
    agent.start_finetuning()
    assert agent.loss.bc_coef == 0.0


# ---------------------------------------------------------------------------- WSRL
def test_wsrl_keeps_no_offline_data_online_and_samples_critic_updates_batches_at_a_time():
    agent = make_agent("wsrl", gamma=0.5)
    data = dataset([1.0, 1.0, 1.0, 2.0, 2.0], episode_ends=[2, 4])
    online = make_online_buffer(100, 8)
    finetune = make_finetune_buffer("online", online, data, batch_size=8)
    offline_sampler, finetune_sampler = agent.prepare_buffers(data, make_offline_buffer(data, 64), finetune)
    sampled = offline_sampler.sample()  # pre-training: Cal-QL's Monte-Carlo returns
    expected = torch.tensor([1.75, 1.5, 1.0, 3.0, 2.0])
    torch.testing.assert_close(sampled["mc_return"].squeeze(-1), expected[sampled["index"]])
    agent.start_finetuning()
    assert not agent.loss.conservative
    marked = batch(10)
    marked["observation"] = torch.full((10, OBS), 7.0)  # every online row is one of these
    finetune_sampler.extend(marked)
    assert len(finetune_sampler) == 10  # the online transitions only
    rows = finetune_sampler.sample()
    assert rows.shape == (4 * 8,) and (rows["observation"] == 7.0).all()  # critic_updates x batch_size
    before = flat_params(agent.loss)
    metrics = agent.update(rows)
    assert float(metrics["loss_cql"]) == 0.0 and torch.isfinite(metrics["loss_qvalue"])
    assert changed(before, flat_params(agent.loss)) == {"actor_network_params", "qvalue_network_params", "log_alpha"}


def test_wsrl_refuses_to_retain_offline_data():
    agent = make_agent("wsrl")
    data = dataset([1.0, 1.0], episode_ends=[1])
    finetune = make_finetune_buffer("symmetric", make_online_buffer(10, 4), data, batch_size=4)
    with pytest.raises(ValueError, match="retains no offline data"):
        agent.prepare_buffers(data, make_offline_buffer(data, 4), finetune)


def test_wsrl_makes_critic_updates_critic_steps_and_one_actor_step_per_online_update(monkeypatch):
    agent = make_agent("wsrl")
    agent.start_finetuning()
    seen, steps = [], []
    forward = type(agent.loss).forward
    monkeypatch.setattr(type(agent.loss), "forward", lambda self, td: (seen.append(td.shape[0]), forward(self, td))[1])
    monkeypatch.setattr(agent.target_updater, "step", lambda: steps.append(len(seen)))
    agent.update(batch(32))
    assert seen == [8, 8, 8, 8, 32] and steps == [1, 2, 3, 4]  # each critic step followed by the targets'
    settings_ = algo_config("wsrl")
    assert (settings_.num_members, settings_.subsample, settings_.critic_updates) == (10, 2, 4)
    assert settings_.finetune_data is FinetuneMode.online
