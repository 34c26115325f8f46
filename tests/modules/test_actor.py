import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_esr.envs import make_env
from torchrl_esr.modules import deterministic_policy, make_actor
from torchrl_esr.train.evaluate import evaluate


@pytest.mark.parametrize(
    "low, high", [(-1.0, 1.0), (torch.tensor([-2.0, 0.0, -0.5]), torch.tensor([3.0, 1.0, 0.5]))], ids=["unit", "affine"]
)
def test_the_deterministic_policy_gives_torchrls_deterministic_action_bit_for_bit(low, high):
    spec = Bounded(low, high, shape=(3,))
    actor = make_actor(5, spec, (16, 16))
    observation = 3 * torch.randn(64, 5)  # large inputs reach the saturated part of the tanh
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        expected = actor(TensorDict({"observation": observation}, [64]))["action"]
    lean = deterministic_policy(actor)
    action = lean(TensorDict({"observation": observation}, [64]))["action"]
    assert torch.equal(action, expected)
    assert not torch.equal(action, torch.tanh(observation[:, :3]))  # a real network output, not a copy


def test_the_deterministic_policy_shares_the_actors_parameters():
    actor = make_actor(4, Bounded(-1.0, 1.0, shape=(2,)), (8,))
    lean = deterministic_policy(actor)
    td = TensorDict({"observation": torch.randn(10, 4)}, [10])
    before = lean(td.clone())["action"]
    with torch.no_grad():
        for parameter in actor.parameters():
            parameter.add_(0.5)  # a training step elsewhere
    assert not torch.equal(lean(td.clone())["action"], before)
    assert set(map(id, lean.parameters())) == set(map(id, actor.parameters()))


def test_a_policy_that_is_not_a_tanh_normal_actor_is_returned_as_it_is():
    policy = TensorDictModule(torch.nn.Linear(4, 2), in_keys=["observation"], out_keys=["action"])
    assert deterministic_policy(policy) is policy


def test_an_evaluation_returns_what_torchrls_rollout_of_the_actor_returns():
    first, second = (make_env("walker", "walk", seed=3) for _ in range(2))
    actor = make_actor(first.observation_spec["observation"].shape[-1], first.action_spec, (32, 32))
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        rewards = first.rollout(300, actor, break_when_any_done=True)["next", "reward"]  # TorchRL's own path
    result = evaluate(second, actor, episodes=1, max_steps=300)
    assert rewards.sum().item() > 1.0  # the walker earns its standing reward: the comparison has content
    assert result["return"] == rewards.sum().item()
