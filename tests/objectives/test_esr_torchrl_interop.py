"""ESRLoss used the way a TorchRL user uses SACLoss: plain TensorDictModules, SAC's script, TorchRL's trainer."""

import copy

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictReplayBuffer
from torchrl.envs import GymEnv
from torchrl.modules import MLP
from torchrl.objectives import SoftUpdate
from torchrl.objectives.value import TD0Estimator

from torchrl_esr.modules import make_actor, make_esr_networks, specs_from_dims
from torchrl_esr.objectives import ESRLoss, ESRVariant

OBS, ACT, HIDDEN, N = 3, 2, 16, 3


def mlp_psi(in_keys=("observation", "action"), obs=OBS, act=ACT):
    net = MLP(
        in_features=obs + act,
        out_features=obs,
        num_cells=[HIDDEN],
        activation_class=nn.ReLU,
        norm_class=nn.LayerNorm,
        norm_kwargs={"normalized_shape": HIDDEN},
    )
    return TensorDictModule(net, in_keys=list(in_keys), out_keys=["successor_features"])


def mlp_q(feature_dim=OBS):
    net = MLP(
        in_features=feature_dim,
        out_features=1,
        num_cells=[HIDDEN],
        activation_class=nn.ReLU,
        norm_class=nn.LayerNorm,
        norm_kwargs={"normalized_shape": HIDDEN},
    )
    return TensorDictModule(net, in_keys=["successor_features"], out_keys=["state_action_value"])


def make_batch(batch=8, obs_key="observation", action_key="action"):
    terminated = torch.zeros(batch, 1, dtype=torch.bool)
    terminated[0] = True
    return TensorDict(
        {
            obs_key: torch.randn(batch, OBS),
            action_key: torch.rand(batch, ACT) * 2 - 1,
            "next": {
                obs_key: torch.randn(batch, OBS),
                "reward": torch.randn(batch, 1),
                "done": terminated.clone(),
                "terminated": terminated,
            },
        },
        [batch],
    )


def batched_to_plain(batched, plain):
    """Copy EnsembleMLP parameters ``[n, in, out]`` into expanded torchrl-MLP parameters ``[n, out, in]``."""
    hidden, norms, out = batched["net", "hidden"], batched["net", "norms"], batched["net", "out"]
    with torch.no_grad():
        layers = [(hidden["0"], "0"), (out, "3")]
        for source, index in layers:
            plain["module", index, "weight"].copy_(source["weight"].transpose(-1, -2))
            plain["module", index, "bias"].copy_(source["bias"][:, 0])
        plain["module", "1", "weight"].copy_(norms["0", "weight"][:, 0])
        plain["module", "1", "bias"].copy_(norms["0", "bias"][:, 0])


def plain_grads_as_batched(plain):
    """The gradients of the plain parameters, laid out like the batched ones."""
    g = {k: p.grad for k, p in plain.items(True, True)}
    return {
        ("hidden", "weight"): g[("module", "0", "weight")].transpose(-1, -2),
        ("hidden", "bias"): g[("module", "0", "bias")],
        ("norm", "weight"): g[("module", "1", "weight")],
        ("out", "weight"): g[("module", "3", "weight")].transpose(-1, -2),
        ("out", "bias"): g[("module", "3", "bias")],
    }


def batched_grads(batched):
    return {
        ("hidden", "weight"): batched["net", "hidden", "0", "weight"].grad,
        ("hidden", "bias"): batched["net", "hidden", "0", "bias"].grad[:, 0],
        ("norm", "weight"): batched["net", "norms", "0", "weight"].grad[:, 0],
        ("out", "weight"): batched["net", "out", "weight"].grad,
        ("out", "bias"): batched["net", "out", "bias"].grad[:, 0],
    }


@pytest.mark.parametrize(
    "ensemble, head_inputs, num_sf", [("full", "own", N), ("shared_sr", "own", 1), ("all_pairs", "all", N)]
)
def test_plain_tensordict_modules_give_the_batched_ensembles_numbers_and_gradients(ensemble, head_inputs, num_sf):
    nets = make_esr_networks(
        *specs_from_dims(OBS, ACT), num_members=N, ensemble=ensemble, sf_cells=(HIDDEN,), head_cells=(HIDDEN,)
    )
    variant = ESRVariant(head_inputs=head_inputs)
    fast = ESRLoss(nets.actor, nets.successor_features, nets.qvalue, variant=variant)
    plain = ESRLoss(
        copy.deepcopy(nets.actor), mlp_psi(), mlp_q(), num_sf_nets=num_sf, num_qvalue_nets=N, variant=variant
    )
    for name in (
        "sf_network_params",
        "target_sf_network_params",
        "qvalue_network_params",
        "target_qvalue_network_params",
    ):
        batched_to_plain(getattr(fast, name), getattr(plain, name))
    batch = make_batch()
    torch.manual_seed(0)
    out_fast = fast(batch.clone())
    torch.manual_seed(0)
    out_plain = plain(batch.clone())
    for key in fast.out_keys:
        torch.testing.assert_close(out_plain[key], out_fast[key], rtol=1e-5, atol=1e-6)
    for key in ("loss_sr", "loss_qvalue"):
        fast.zero_grad(set_to_none=True)
        plain.zero_grad(set_to_none=True)
        out_fast[key].backward(retain_graph=True)
        out_plain[key].backward(retain_graph=True)
        params = "sf_network_params" if key == "loss_sr" else "qvalue_network_params"
        expected, got = batched_grads(getattr(fast, params)), plain_grads_as_batched(getattr(plain, params))
        for name in expected:
            torch.testing.assert_close(got[name], expected[name], rtol=1e-4, atol=1e-6)
    fast.zero_grad(set_to_none=True)
    plain.zero_grad(set_to_none=True)
    out_fast["loss_actor"].backward()
    out_plain["loss_actor"].backward()
    for (key, p_fast), p_plain in zip(
        fast.actor_network_params.items(True, True), plain.actor_network_params.values(True, True)
    ):
        torch.testing.assert_close(p_plain.grad, p_fast.grad, rtol=1e-4, atol=1e-6, msg=str(key))


def test_a_psi_reads_its_own_in_keys_and_the_actor_all_of_its_in_keys():
    _, action_spec = specs_from_dims(OBS, ACT)
    actor = make_actor(OBS, action_spec, (HIDDEN,), observation_key="obs")
    loss = ESRLoss(actor, mlp_psi(in_keys=("obs", "act")), mlp_q(), num_qvalue_nets=2, scalar_output_mode="exclude")
    loss.set_keys(observation="obs", action="act")
    batch = make_batch(obs_key="obs", action_key="act")  # no "observation" or "action" anywhere
    out = loss(batch)
    assert torch.isfinite(out["loss_sr"]) and torch.isfinite(out["loss_qvalue"])
    assert {"obs", "act", ("next", "obs")} <= set(loss.in_keys)


def test_plain_tensors_in_give_every_out_key_out_also_with_psi_frozen():
    nets = make_esr_networks(*specs_from_dims(OBS, ACT), num_members=2, sf_cells=(HIDDEN,), head_cells=(HIDDEN,))
    loss = ESRLoss(nets.actor, nets.successor_features, nets.qvalue)
    batch = make_batch()
    kwargs = {"_".join(key) if isinstance(key, tuple) else key: batch.get(key) for key in loss.in_keys}
    assert len(loss(**kwargs)) == len(loss.out_keys)
    loss.freeze_successor_features()
    values = dict(zip(loss.out_keys, loss(**kwargs)))
    assert values["loss_sr"] == 0 and torch.isfinite(values["loss_qvalue"])


def test_value_estimator_instance_and_vmap_randomness_are_accepted():
    nets = make_esr_networks(*specs_from_dims(OBS, ACT), num_members=2, sf_cells=(HIDDEN,), head_cells=(HIDDEN,))
    by_gamma = ESRLoss(nets.actor, nets.successor_features, nets.qvalue).make_value_estimator(gamma=0.5)
    by_object = ESRLoss(nets.actor, nets.successor_features, nets.qvalue)
    by_object.load_state_dict(by_gamma.state_dict())
    by_object.make_value_estimator(TD0Estimator(gamma=0.5, value_network=None))
    by_object.set_vmap_randomness("different")
    batch = make_batch()
    torch.manual_seed(2)
    expected = by_gamma(batch.clone())
    torch.manual_seed(2)
    got = by_object(batch.clone())
    torch.testing.assert_close(got["q_target_mean"], expected["q_target_mean"])
    torch.testing.assert_close(got["loss_sr"], expected["loss_sr"])


def test_sac_style_options_alpha_bounds_undelayed_targets_and_l1_regression():
    nets = make_esr_networks(*specs_from_dims(OBS, ACT), num_members=2, sf_cells=(HIDDEN,), head_cells=(HIDDEN,))
    loss = ESRLoss(nets.actor, nets.successor_features, nets.qvalue, max_alpha=0.5, delay_qvalue=False)
    assert loss.alpha.item() == pytest.approx(0.5)  # alpha_init 1 clamped
    with torch.no_grad():
        loss.qvalue_network_params["net", "out", "bias"].add_(1.0)
    torch.testing.assert_close(
        loss.target_qvalue_network_params["net", "out", "bias"], loss.qvalue_network_params["net", "out", "bias"]
    )

    l1 = ESRLoss(nets.actor, nets.successor_features, nets.qvalue, loss_function="l1")
    batch = make_batch()
    value, meta = l1.qvalue_loss(batch)
    torch.testing.assert_close(value, (meta["q"] - meta["target_q"]).abs().sum(0).mean())


def test_a_torchrl_mlp_psi_learns_on_a_fixed_batch():
    torch.manual_seed(0)
    _, action_spec = specs_from_dims(OBS, ACT)
    loss = ESRLoss(make_actor(OBS, action_spec, (HIDDEN,)), mlp_psi(), mlp_q(), num_qvalue_nets=2)
    optimizer = torch.optim.Adam(loss.sf_network_params.values(True, True), lr=3e-3)
    batch = make_batch(batch=32)
    first = None
    for _ in range(60):
        torch.manual_seed(1)  # the same a' every step: a fixed regression problem
        value = loss(batch.clone())["loss_sr"]
        first = value.item() if first is None else first
        optimizer.zero_grad()
        value.backward()
        optimizer.step()
    assert value.item() < 0.5 * first


def pendulum():
    return GymEnv("Pendulum-v1")


def test_torchrls_sac_script_runs_with_esrloss_in_place_of_sacloss():
    """sota-implementations/sac/sac.py's structure: collector, buffer, loss, SoftUpdate, Adam per network."""
    torch.manual_seed(0)
    env = pendulum()
    env.set_seed(0)
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec
    # Create model
    actor = make_actor(obs_dim, action_spec, (HIDDEN,))
    psi = mlp_psi(obs=obs_dim, act=action_spec.shape[-1])
    qvalue = mlp_q(obs_dim)
    # Create loss (ESRLoss instead of SACLoss, SAC-style arguments)
    loss_module = ESRLoss(actor, psi, qvalue, num_qvalue_nets=2, loss_function="l2", delay_qvalue=True, alpha_init=1.0)
    loss_module.make_value_estimator(gamma=0.99)
    target_net_updater = SoftUpdate(loss_module, eps=0.995)
    # Create off-policy collector and replay buffer
    collector = Collector(env, actor, frames_per_batch=50, total_frames=200, init_random_frames=50)
    replay_buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(1000), batch_size=32)
    # Create optimizers
    optimizer_actor = torch.optim.Adam(list(loss_module.actor_network_params.flatten_keys().values()), lr=3e-4)
    optimizer_critic = torch.optim.Adam(list(loss_module.qvalue_network_params.flatten_keys().values()), lr=3e-4)
    optimizer_alpha = torch.optim.Adam([loss_module.log_alpha], lr=3e-4)
    target_before = loss_module.target_qvalue_network_params.clone()
    actor_before = loss_module.actor_network_params.clone()
    # Main loop
    for tensordict in collector:
        replay_buffer.extend(tensordict.reshape(-1))
        for _ in range(2):
            sampled_tensordict = replay_buffer.sample()
            loss_td = loss_module(sampled_tensordict)
            actor_loss, q_loss, alpha_loss = loss_td["loss_actor"], loss_td["loss_qvalue"], loss_td["loss_alpha"]
            (actor_loss + q_loss + alpha_loss).sum().backward()
            for optimizer in (optimizer_actor, optimizer_critic, optimizer_alpha):
                optimizer.step()
                optimizer.zero_grad(set_to_none=True)
            target_net_updater.step()
            assert torch.isfinite(q_loss) and torch.isfinite(actor_loss)
    collector.shutdown()
    assert len(replay_buffer) == 200
    for after, before in (
        (loss_module.target_qvalue_network_params, target_before),
        (loss_module.actor_network_params, actor_before),
    ):
        assert not all(torch.equal(after[key], before[key]) for key in before.keys(True, True))


def test_torchrls_offline_to_online_trainer_runs_esrloss():
    from torchrl.trainers.algorithms import OfflineToOnlineTrainer

    torch.manual_seed(0)
    env = pendulum()
    obs_dim, action_spec = env.observation_spec["observation"].shape[-1], env.action_spec
    nets = make_esr_networks(
        env.observation_spec,
        action_spec,
        num_members=2,
        sf_cells=(HIDDEN,),
        head_cells=(HIDDEN,),
        actor_cells=(HIDDEN,),
    )
    loss = ESRLoss(nets.actor, nets.successor_features, nets.qvalue)
    loss.make_value_estimator(gamma=0.99)
    offline = ReplayBuffer(storage=LazyTensorStorage(500), batch_size=32)
    offline.extend(env.rollout(200, break_when_any_done=False).reshape(-1).exclude("collector"))
    sf_before = loss.sf_network_params.clone()
    trainer = OfflineToOnlineTrainer(
        collector=lambda: Collector(env, nets.actor, frames_per_batch=50, total_frames=100),
        total_frames=100,
        loss_module=loss,
        replay_buffer=offline,
        offline_steps=5,
        batch_size=32,
        optimizer=torch.optim.Adam(loss.parameters(), lr=1e-3),
        target_net_updater=SoftUpdate(loss, tau=0.005),
        progress_bar=False,
        enable_logging=False,
        save_trainer_interval=0,
    )
    trainer.train()
    assert trainer.completed_steps >= 5 and trainer.collected_frames == 100
    assert not torch.equal(loss.sf_network_params["net", "out", "weight"], sf_before["net", "out", "weight"])
    assert obs_dim == nets.successor_features.feature_dim
