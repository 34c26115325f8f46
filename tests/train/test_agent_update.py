"""The lean update path: plain-tensor sampling, ``terms``, fused Adam, foreach targets, the compiled step."""

from __future__ import annotations

import copy
import itertools
import os
import re
import statistics
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
import torch
import torchrl
from tensordict import TensorDict
from torch._inductor.utils import run_and_get_code
from torchrl.modules import TanhNormal
from torchrl.modules.distributions.utils import rsample_and_log_prob
from torchrl.objectives import SoftUpdate
from torchrl.objectives.utils import TargetNetUpdater
from train_fakes import random_batch

from torchrl_esr.modules import (
    FloatMaskReLU,
    make_esr_networks,
    specs_from_dims,
    tanh_normal_network,
    tanh_normal_rsample,
)
from torchrl_esr.objectives import ESRLoss
from torchrl_esr.train.agent import PolyakTargets, adam
from torchrl_esr.train.esr_agent import ESRAgent

OBS, ACT = 5, 3


def make_batch(batch: int = 16, seed: int = 0) -> TensorDict:
    return random_batch(batch, OBS, ACT, seed=seed, terminal=0.25)


def make_agent(seed: int = 0, **kwargs) -> ESRAgent:
    torch.manual_seed(seed)
    nets = make_esr_networks(
        *specs_from_dims(OBS, ACT), num_members=3, sf_cells=(16, 16), head_cells=(16,), actor_cells=(16, 16)
    )
    return ESRAgent(nets, lr=1e-2, tau=0.05, gamma=0.9, target_entropy="auto", target_entropy_scale=0.5, **kwargs)


def parameters(agent: ESRAgent) -> dict[str, torch.Tensor]:
    return {name: p.detach().clone() for name, p in agent.loss.state_dict().items()}


def test_plain_tensor_sampling_gives_torchrls_tanh_normal_bit_for_bit():
    loc, scale = torch.randn(64, ACT) * 3, torch.rand(64, ACT) + 1e-3
    torch.manual_seed(3)
    expected_action, expected_log_prob = rsample_and_log_prob(TanhNormal(loc, scale, low=-1.0, high=1.0))
    torch.manual_seed(3)
    action, log_prob = tanh_normal_rsample(loc, scale, torch.randn_like(loc))
    assert torch.equal(action, expected_action) and torch.equal(log_prob, expected_log_prob)


def test_the_actor_network_is_found_only_for_a_tanh_normal_on_unit_bounds():
    nets = make_esr_networks(
        *specs_from_dims(OBS, ACT), num_members=2, sf_cells=(8,), head_cells=(8,), actor_cells=(8,)
    )
    net, key = tanh_normal_network(nets.actor)
    assert key == "observation" and len(net(torch.randn(4, OBS))) == 2
    assert tanh_normal_network(nets.qvalue) is None


def test_terms_with_drawn_noise_equal_forward_from_the_same_seed():
    agent = make_agent()
    batch = make_batch()
    torch.manual_seed(5)
    expected = agent.loss(batch.clone())
    torch.manual_seed(5)
    values = agent.loss.terms(batch.clone(), noise=agent.loss.action_noise(batch))
    for key, value in expected.items():
        assert torch.equal(values[key], value), key


def in_lockstep(first: ESRAgent, second: ESRAgent, *, steps: int = 4, switch_at: int = 2, **second_kwargs):
    """Update two agents on the same batches with the same random draws; their outputs, step by step."""
    for step in range(steps):
        if step == switch_at:
            first.start_finetuning(), second.start_finetuning()
        torch.manual_seed(step)
        out_first = first.update(make_batch(seed=step))
        torch.manual_seed(step)
        yield out_first, second.update(make_batch(seed=step), **second_kwargs)


def test_an_update_without_diagnostics_trains_exactly_as_one_with_them():
    with_diagnostics, without = make_agent(), make_agent()
    for metrics, nothing in in_lockstep(with_diagnostics, without, diagnostics=False):
        assert nothing is None and {"loss_qvalue", "q_std", "entropy"} <= set(metrics.keys())
    after, expected = parameters(without), parameters(with_diagnostics)
    assert all(torch.equal(after[name], expected[name]) for name in expected)


def test_polyak_targets_give_soft_updates_numbers_and_skip_a_frozen_psi():
    agent = make_agent()
    reference = copy.deepcopy(agent.loss)
    soft = SoftUpdate(reference, tau=0.05)
    networks = ("sf_network_params", "qvalue_network_params")
    with torch.no_grad():  # move the online networks away from their targets
        for loss, name in itertools.product((agent.loss, reference), networks):
            for p in getattr(loss, name).values(True, True):
                p.add_(0.1)
    PolyakTargets(agent.loss, tau=0.05).step()
    soft.step()
    for name in networks:
        ours, theirs = getattr(agent.loss, f"target_{name}"), getattr(reference, f"target_{name}")
        assert all(torch.equal(a, b) for a, b in zip(ours.values(True, True), theirs.values(True, True))), name

    agent.loss.freeze_successor_features()
    targets = PolyakTargets(agent.loss, tau=0.05)
    psi_bar = agent.loss.target_sf_network_params.clone()
    targets.step()
    assert len(targets.targets) == len(list(agent.loss.target_qvalue_network_params.values(True, True)))
    assert (agent.loss.target_sf_network_params == psi_bar).all()


def test_polyak_targets_are_torchrls_target_updater_and_keep_the_targets_a_loss_was_given(monkeypatch):
    monkeypatch.setattr(torchrl._utils, "RL_WARNINGS", True)  # the tests' conftest silences TorchRL's warnings
    torch.manual_seed(0)
    nets = make_esr_networks(*specs_from_dims(OBS, ACT), num_members=2, sf_cells=(8,), head_cells=(8,))
    loss = ESRLoss(nets.actor, nets.successor_features, nets.qvalue).make_value_estimator(gamma=0.9)
    with pytest.warns(UserWarning, match="No target network updater"):
        loss(make_batch())
    with torch.no_grad():  # targets carried into a loss built at the switch (PEX, PROTO) differ from its sources
        for target in loss.target_qvalue_network_params.values(True, True):
            target.add_(1.0)
    carried = loss.target_qvalue_network_params.clone()
    targets = PolyakTargets(loss, tau=0.05)
    assert isinstance(targets, TargetNetUpdater) and targets.initialized
    assert (loss.target_qvalue_network_params == carried).all()  # SoftUpdate's init_ would copy the sources here
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loss(make_batch())
    assert not [w for w in caught if "No target network updater" in str(w.message)]


def test_fused_adam_agrees_with_single_tensor_adam_to_rounding():
    torch.manual_seed(0)
    fused_params = [torch.randn(7, 5, requires_grad=True), torch.randn(5, requires_grad=True)]
    plain_params = [p.detach().clone().requires_grad_() for p in fused_params]
    fused, plain = adam(fused_params, 1e-2), torch.optim.Adam(plain_params, lr=1e-2, foreach=False)
    for _ in range(20):
        grads = [torch.randn_like(p) for p in fused_params]
        for params, optimizer in ((fused_params, fused), (plain_params, plain)):
            for p, g in zip(params, grads):
                p.grad = g.clone()
            optimizer.step()
    for a, b in zip(fused_params, plain_params):
        torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-6)


def test_the_compiled_update_equals_the_eager_one_in_both_phases():
    torch._dynamo.reset()
    eager, compiled = make_agent(), make_agent(compile=True)
    for expected, got in in_lockstep(eager, compiled, steps=5):
        for key in ("loss_sr", "loss_qvalue", "loss_actor", "loss_alpha", "q_mean"):
            torch.testing.assert_close(got[key], expected[key], rtol=1e-4, atol=1e-5)
    after, expected_params = parameters(compiled), parameters(eager)
    for name, value in expected_params.items():
        torch.testing.assert_close(after[name], value, rtol=1e-4, atol=1e-5)


FAULTS_PER_UPDATE = """
import resource, sys, torch
from train_fakes import random_batch
from torchrl_esr.modules import FloatMaskReLU, make_esr_networks, specs_from_dims
from torchrl_esr.train.esr_agent import ESRAgent
from torchrl_esr.train.allocator import keep_freed_memory
torch.set_num_threads(1)
if sys.argv[1] == "kept":
    assert keep_freed_memory()  # this project's machines run glibc
torch.manual_seed(0)
cells = (128, 128)
nets = make_esr_networks(*specs_from_dims(6, 2), num_members=6, sf_cells=cells, head_cells=(128,), actor_cells=cells)
agent, batch = ESRAgent(nets, lr=3e-4, tau=0.005, gamma=0.99, target_entropy="auto"), random_batch(256, 6, 2)
for _ in range(10):  # warm-up: the allocator reaches its steady state (3 were too few on a loaded machine)
    agent.update(batch, diagnostics=False)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(30):
    agent.update(batch, diagnostics=False)
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 30)
"""


def test_with_freed_memory_kept_an_update_page_faults_a_fraction_as_often():
    def faults(mode: str) -> float:  # in a fresh process: the allocator's state is the process's own
        here = Path(__file__).parent
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(here), os.environ.get("PYTHONPATH", "")])}
        done = subprocess.run([sys.executable, "-c", FAULTS_PER_UPDATE, mode], capture_output=True, text=True, env=env)
        assert done.returncode == 0, done.stderr[-2000:]
        return float(done.stdout.split()[-1])

    # alternating fresh processes, the median of three each: a loaded machine moves single counts threefold
    pairs = [(faults("kept"), faults("default")) for _ in range(3)]
    kept, default = (statistics.median(counts) for counts in zip(*pairs))
    assert kept < default / 5, pairs  # about 20 against 1,400 an update at these sizes


def relu_mask_kernels_storing_a_bool(agent: ESRAgent) -> list[str]:
    """The compiled update's kernels that compute a ReLU mask (``threshold_backward``) and write a ``bool`` tensor."""
    _, sources = run_and_get_code(lambda: agent.update(make_batch(batch=64), diagnostics=False))
    signatures = (m for source in sources for m in re.finditer(r"^(cpp_fused\w*) = .*?\((\[.*?\])", source, re.M))
    return [name for name, args in (m.groups() for m in signatures) if "threshold_backward" in name and "bool*" in args]


def test_the_compiled_update_saves_no_bool_relu_mask():
    """The slow bool store of modules/activations.py: nn.ReLU's masks are written as bool, FloatMaskReLU's are not."""
    torch._dynamo.reset()
    assert not relu_mask_kernels_storing_a_bool(make_agent(compile=True))
    torch._dynamo.reset()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(FloatMaskReLU, "forward", lambda self, x: torch.relu(x))
        control = relu_mask_kernels_storing_a_bool(make_agent(compile=True))
    assert control, "nn.ReLU's masks are no longer stored as bool: FloatMaskReLU may not be needed any more"
