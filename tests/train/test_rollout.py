"""Lean stepping against TorchRL's: ``EnvStepper`` against ``env.step``, ``LeanCollector`` against ``Collector``."""

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs import GymEnv, ObservationNorm, RewardSum, TransformedEnv

from torchrl_esr.data.ted import TRANSITION_KEYS
from torchrl_esr.envs import make_env
from torchrl_esr.modules import make_actor
from torchrl_esr.train.rollout import EnvStepper, LeanCollector, check_lean


def reacher(seed):
    env = make_env("reacher", "top_left", seed=seed)
    env.append_transform(ObservationNorm(loc=0.1, scale=2.0, in_keys=["observation"], standard_normal=True))
    env.append_transform(RewardSum())
    return env


def pendulum(seed):  # 200-step episodes: batches cross episode ends
    env = TransformedEnv(GymEnv("Pendulum-v1"), RewardSum())
    env.set_seed(seed)
    return env


def test_a_batch_of_envs_steps_as_each_env_steps_alone():
    lean, alone = [reacher(seed) for seed in range(3)], [reacher(seed) for seed in range(3)]
    step = EnvStepper(lean[0])
    batch = torch.stack([env.reset() for env in lean])  # [3]
    singles = [env.reset() for env in alone]
    for _ in range(5):
        batch["action"] = 2 * torch.rand(3, 2) - 1  # [3, A]
        next_batch = step(lean, batch)
        for k, (env, td) in enumerate(zip(alone, singles)):
            td["action"] = batch["action"][k]
            expected = env.step(td)["next"]
            assert set(next_batch.keys(True, True)) == set(expected.keys(True, True))
            for key in expected.keys(True, True):
                assert torch.equal(next_batch[k][key], expected[key]), key
            singles[k] = expected
        batch = next_batch
    assert batch["step_count"].eq(5).all() and batch["episode_reward"].ne(0).any()


@pytest.mark.parametrize("make, frames_per_batch", [(reacher, 300), (pendulum, 150)], ids=["reacher", "pendulum"])
def test_lean_collection_gives_the_transitions_of_torchrls_collector(make, frames_per_batch):
    env = make(0)
    actor = make_actor(env.observation_spec["observation"].shape[-1], env.action_spec, (32, 32))
    batches, random_frames = 4, frames_per_batch  # a batch of random actions, then the actor's samples
    torch.manual_seed(1)
    collector = Collector(
        make(3), actor, frames_per_batch=frames_per_batch, total_frames=batches * frames_per_batch,
        init_random_frames=random_frames, auto_register_policy_transforms=False,
    )  # fmt: skip
    expected = list(collector)
    after_expected = torch.rand(3)
    torch.manual_seed(1)
    lean = LeanCollector(make(3), actor, frames_per_batch)
    got = [lean.next_batch(random=i * frames_per_batch < random_frames) for i in range(batches)]
    assert torch.equal(torch.rand(3), after_expected)  # the same random numbers drawn
    keys = [*TRANSITION_KEYS, ("next", "episode_reward"), *(["step_count"] if make is reacher else [])]
    for want, have in zip(expected, got):
        assert have.batch_size == want.batch_size
        for key in keys:
            assert torch.equal(have[key], want[key]), key
    assert sum(batch["next", "done"].sum() for batch in got) >= 1  # an episode ends inside a batch


def test_envs_that_lean_stepping_cannot_step_are_refused():
    with pytest.raises(TypeError, match="TransformedEnv over a GymLikeEnv"):
        check_lean(GymEnv("Pendulum-v1"))
    with pytest.raises(ValueError, match="frame skip 1"):
        check_lean(TransformedEnv(GymEnv("Pendulum-v1", frame_skip=2)))
