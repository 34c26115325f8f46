"""The device path (``torchrl_esr/train/device.py``, ``docs/speed.md`` "Devices"), tested on the CPU where a CPU
can catch a GPU bug, and on CUDA (``-m cuda``, skipped without a GPU).

On the CPU: the learners' updates create no tensor on torch's default device (set to ``meta``, every such
tensor fails), a policy acting across the crossing collects what it collects in place, checkpoints and
``pretrained.pt`` hold CPU tensors only and a GPU checkpoint's RNG state loads without CUDA, ``device=auto``
resolves to the CPU here and a device that is not there is refused with its fix.
"""

import contextlib
import dataclasses

import pytest
import torch
import yaml
from recipe_config import settings
from tensordict import TensorDict
from test_baselines import ACT, NETWORK, OBS, batch

from torchrl_esr.config.checks import check_device
from torchrl_esr.errors import ConfigError
from torchrl_esr.runs.checkpoint import latest_checkpoint, load_checkpoint, save_checkpoint
from torchrl_esr.runs.pretrained import load_pretrained, save_pretrained
from torchrl_esr.runs.run_dir import RunDirectory
from torchrl_esr.runs.sealed import PortableRNGState
from torchrl_esr.train.agent import AgentSpec
from torchrl_esr.train.device import HOST, OnDevice, building_on, on_device, resolve_device, to_device
from torchrl_esr.train.registry import AGENTS
from torchrl_esr.train.run import resume_rules

NO_CUDA = not torch.cuda.is_available()
# agents whose batches are plain transitions (Cal-QL and WSRL also read the Monte-Carlo return), each method
# family and the ESR variants whose updates take other paths (sequential steps, the optimistic actor, PEX)
AGENT_ALGOS = ["esr", "esr_author", "esr_optimistic", "esr_pex", "iql", "cql", "calql", "awac", "td3bc", "sac"]
AGENT_ALGOS += ["rlpd", "wsrl", "pex", "proto"]
SMALL = {"rlpd": {"num_members": 3}, "wsrl": {"num_members": 3}, "esr_optimistic": {"optimism_updates": None}}


@contextlib.contextmanager
def default_device(device: str):
    """torch's default device set to ``device`` inside, restored after."""
    before = torch.get_default_device()
    torch.set_default_device(device)
    try:
        yield
    finally:
        torch.set_default_device(before)


def algo_settings(name: str):
    algo = settings(f"algo={name}").algo
    return dataclasses.replace(algo, **SMALL.get(name, {}))


def build(name: str, device: torch.device = HOST):
    """The learner of ``algo=name`` as :func:`~torchrl_esr.train.builders.make_agent` builds it, on ``device``."""
    algo = algo_settings(name)
    with building_on(device):
        return AGENTS[algo.agent or algo.name](algo, AgentSpec(NETWORK, OBS, ACT, device=device))


def transitions(n: int = 16, device: torch.device = HOST) -> TensorDict:
    return batch(n, mc_return=torch.zeros(n, 1)).to(device)


@pytest.mark.parametrize("name", AGENT_ALGOS)
def test_updates_create_no_tensor_on_torchs_default_device(name):
    """Built on the CPU with torch's default device ``meta``: a tensor an update (or the switch) makes without
    naming a device is a meta tensor, and the update fails on it. On a GPU such a tensor is a CPU tensor."""
    data = [transitions() for _ in range(3)]
    with default_device("meta"):
        agent = build(name)
        for diagnostics in (False, True):  # the hot path and a logging step
            metrics = agent.update(data[0], diagnostics=diagnostics)
        with building_on(HOST):  # as the pipeline makes the switch
            agent.start_finetuning()
        for diagnostics in (False, True):
            metrics = agent.update(data[1], diagnostics=diagnostics)
    assert all(value.device == HOST for value in metrics.values(True, True)), name
    assert all(p.device == HOST for p in agent.state_modules()["loss"].parameters())


def test_the_default_device_check_catches_a_tensor_made_without_a_device():
    """The control: the check above fails where an update makes a tensor on the default device."""
    agent = build("esr")
    original = agent.loss.terms

    def terms(batch, **kwargs):
        values = original(batch, **kwargs)
        return {**values, "loss_sr": values["loss_sr"] + torch.zeros(())}  # no device named

    agent.loss.terms = terms
    with default_device("meta"), pytest.raises((RuntimeError, NotImplementedError)):
        agent.update(transitions())


def test_a_policy_across_the_crossing_acts_as_in_place():
    """:class:`OnDevice` (what a CUDA run's envs call) gives the host tensordict the policy's own outputs."""
    agent = build("esr")
    observation = TensorDict({"observation": torch.randn(5, OBS), "step_count": torch.zeros(5, 1)}, [5], device=HOST)
    torch.manual_seed(1)
    in_place = agent.policy(observation.clone())
    torch.manual_seed(1)
    crossed = OnDevice(agent.policy, HOST)(observation.clone())
    assert set(crossed.keys()) == set(in_place.keys())
    assert all(torch.equal(crossed[key], in_place[key]) for key in in_place.keys())
    assert on_device(agent.policy, HOST) is agent.policy  # on the CPU nothing crosses
    assert to_device(observation, HOST) is observation


def _saved_tensors(folder):
    """Every tensor of every ``state.pt`` under ``folder``, read back where it was saved (no map_location)."""
    found = []

    def walk(value):
        if isinstance(value, torch.Tensor):
            found.append(value)
        elif isinstance(value, dict):
            for item in value.values():
                walk(item)
        elif isinstance(value, (list, tuple)):
            for item in value:
                walk(item)

    for file in folder.rglob("state.pt"):
        walk(torch.load(file, weights_only=True))
    return found


def _round_trip(agent, fresh, tmp_path) -> list[torch.Tensor]:
    """Checkpoint and ``pretrained.pt`` of ``agent`` (a few updates in) written to ``tmp_path`` and the
    checkpoint loaded into ``fresh``; the tensors the files hold."""
    for _ in range(2):
        agent.update(transitions(device=next(agent.loss.parameters()).device))
    state = {"modules": agent.state_modules(), "optimizers": agent.state_optimizers(), "progress": {"step": 2}}
    save_checkpoint(tmp_path, state)
    save_pretrained(tmp_path / "pretrained.pt", agent.state_modules(), identity={"x": 1}, **STATISTICS)
    load_checkpoint(
        latest_checkpoint(tmp_path), {"modules": fresh.state_modules(), "optimizers": fresh.state_optimizers()}
    )
    return _saved_tensors(tmp_path)


STATISTICS = {"dataset_id": "d", "obs_mean": torch.zeros(OBS), "obs_std": torch.ones(OBS)}


def _same_parameters(agent, fresh) -> bool:
    """``fresh`` holds ``agent``'s parameters, each on ``fresh``'s own device."""
    home = next(fresh.loss.parameters()).device
    pairs = list(zip(agent.loss.parameters(), fresh.loss.parameters(), strict=True))
    return all(torch.equal(mine.cpu(), theirs.cpu()) and theirs.device == home for mine, theirs in pairs)


def test_checkpoints_and_pretrained_hold_cpu_tensors_and_load_into_the_runs_objects(tmp_path):
    agent, fresh = build("esr"), build("esr")
    saved = _round_trip(agent, fresh, tmp_path)
    assert saved and all(tensor.device == HOST for tensor in saved)
    assert _same_parameters(agent, fresh)
    again = build("esr")
    assert not _same_parameters(agent, again)  # another initialisation: loading is what made them equal
    load_pretrained(tmp_path / "pretrained.pt", again.state_modules(), identity={"x": 1}, **STATISTICS)
    assert _same_parameters(agent, again)


def test_a_gpus_rng_state_loads_without_cuda():
    """A checkpoint written on a GPU holds its CUDA generators' state; resumed on a CPU, the rest is restored."""
    state = PortableRNGState().state_dict()
    expected = torch.random.get_rng_state()
    torch.rand(3)
    if NO_CUDA:
        PortableRNGState().load_state_dict({**state, "torch_cuda": [torch.zeros(16, dtype=torch.uint8)]})
    else:
        PortableRNGState().load_state_dict(state)
    assert torch.equal(torch.random.get_rng_state(), expected)


@pytest.mark.skipif(not NO_CUDA, reason="a machine without CUDA")
def test_auto_is_the_cpu_without_cuda_and_cuda_is_refused_with_its_fix():
    assert resolve_device("auto") == HOST and resolve_device("cpu") == HOST
    with pytest.raises(ConfigError, match=r"device=cuda: this machine or torch build has no CUDA.*Fix: device=cpu"):
        resolve_device("cuda")


@pytest.mark.parametrize("name", ["tpu", "gpu", "cuda:x", "mps"])
def test_a_device_the_recipe_does_not_train_on_is_refused_with_its_fix(name):
    with pytest.raises(
        ConfigError, match=rf"^device={name}: the recipe trains on the CPU or on CUDA\. Fix: device=cpu"
    ):
        check_device(settings(f"device={name}"))
    with pytest.raises(ConfigError, match="Fix: device=cpu"):
        resolve_device(name)


@pytest.mark.parametrize("name", ["cpu", "auto", "cuda", "cuda:1"])
def test_the_devices_the_recipe_trains_on_pass_the_start_up_check(name):
    check_device(settings(f"device={name}"))  # whether CUDA is there is asked later, once torch loads


# ---------------------------------------------------------------------------- on CUDA (-m cuda)
CUDA = torch.device("cuda")


@pytest.mark.cuda
@pytest.mark.parametrize("name", AGENT_ALGOS)
def test_every_learner_trains_on_cuda(name):
    agent = build(name, CUDA)
    for _ in range(2):
        metrics = agent.update(transitions(device=CUDA), diagnostics=True)
    with building_on(CUDA):
        agent.start_finetuning()
    metrics = agent.update(transitions(device=CUDA), diagnostics=True)
    assert all(value.is_cuda for value in metrics.values(True, True))
    assert all(p.is_cuda for p in agent.state_modules()["loss"].parameters())
    assert all(s.is_cuda for state in agent.state_optimizers()["optimizer"].state.values() for s in state.values())


@pytest.mark.cuda
def test_a_gpu_checkpoint_holds_cpu_tensors_and_resumes_on_a_cpu(tmp_path):
    agent, fresh = build("esr", CUDA), build("esr")
    saved = _round_trip(agent, fresh, tmp_path)
    assert saved and all(tensor.device == HOST for tensor in saved)
    assert _same_parameters(agent, fresh) and not next(fresh.loss.parameters()).is_cuda


@pytest.mark.cuda
@pytest.mark.parametrize("online", [False, True])
def test_the_cuda_graph_update_equals_the_eager_one_on_the_same_batches(online):
    """``compile=true`` on CUDA replays the loss's graphs as CUDA graphs (pytorch/rl#3002: a graph that reads
    a stale buffer drifts); its first updates match eager ones from the same weights and random draws."""
    torch.manual_seed(0)
    eager = build("esr", CUDA)
    algo = algo_settings("esr")
    with building_on(CUDA):
        graphed = AGENTS["esr"](algo, AgentSpec(NETWORK, OBS, ACT, compile=True, device=CUDA))
    graphed.loss.load_state_dict(eager.loss.state_dict())
    if online:
        eager.start_finetuning()
        graphed.start_finetuning()
    batches = [transitions(256, CUDA) for _ in range(6)]
    for step, data in enumerate(batches):
        torch.manual_seed(100 + step)
        expected = eager.update(data, diagnostics=True)
        torch.manual_seed(100 + step)
        found = graphed.update(data, diagnostics=True)
        for key in ("loss_qvalue", "loss_actor", "loss_alpha", "loss_sr"):
            torch.testing.assert_close(found[key], expected[key], rtol=1e-4, atol=1e-5, msg=f"{key}, update {step}")
    for mine, theirs in zip(eager.loss.parameters(), graphed.loss.parameters(), strict=True):
        torch.testing.assert_close(theirs, mine, rtol=1e-3, atol=1e-5)


def test_a_run_resumes_on_another_device(tmp_path):
    """``device`` is resumable: ``resume=true device=...`` goes on with the run's other settings."""
    stored = {"seed": 0, "device": "cuda", "run_dir": str(tmp_path), "resume": False}
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(stored))
    (tmp_path / "overrides.yaml").write_text(yaml.safe_dump(["device=cuda"]))
    asked = {**stored, "device": "cpu", "resume": True}
    given = [f"run_dir={tmp_path}", "resume=true", "device=cpu"]
    with RunDirectory.open(tmp_path, asked, resume=True, overrides=given, rules=resume_rules()) as run:
        assert run.resuming and run.config["device"] == "cpu" and run.config["seed"] == 0
