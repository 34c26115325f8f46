"""Gymnasium ids of the project's tasks: registered, and the same envs as make_env's."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from torchrl_esr.envs import FAMILIES, make_env
from torchrl_esr.envs.gym_ids import GYM_FAMILIES, env_spec, gym_id, requirements


def test_every_dmc_and_metaworld_task_is_registered():
    for family in GYM_FAMILIES:
        for task in FAMILIES[family]:
            spec = gym.spec(gym_id(family, task))
            assert spec.kwargs["task"] == task and spec.max_episode_steps in (250, 500, 1000)
    with pytest.raises(ValueError, match="families with ids"):
        gym_id("antmaze", "umaze")
    with pytest.raises(ValueError, match="Unknown task"):
        gym_id("walker", "fly")


@pytest.mark.parametrize(("family", "task"), [("reacher", "top_left"), ("jaco", "reach_top_left")])
def test_gym_env_matches_make_env(family, task):
    env = gym.make(env_spec(family, task, seed=3))
    obs, _ = env.reset(seed=3)
    torchrl_env = make_env(family, task, seed=3)
    td = torchrl_env.reset()
    np.testing.assert_array_equal(obs, td["observation"].numpy())
    rng = np.random.default_rng(0)
    for _ in range(5):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, _ = env.step(action)
        td["action"] = torch.as_tensor(action)
        td = torchrl_env.step(td)["next"]
        np.testing.assert_array_equal(obs, td["observation"].numpy())
        np.testing.assert_allclose(reward, td["reward"].item(), rtol=1e-6, atol=1e-30)
        assert not (terminated or truncated)


def test_spec_round_trips_through_json_with_its_seed():
    spec = env_spec("walker", "flip", seed=5)
    back = gym.envs.registration.EnvSpec.from_json(spec.to_json())
    assert back.id == "torchrl_esr/walker-flip-v0" and back.kwargs == {"family": "walker", "task": "flip", "seed": 5}
    assert "seed" not in gym.spec(gym_id("walker", "flip")).kwargs  # the registered spec is untouched


def test_metaworld_id_builds_the_seeded_task():
    pytest.importorskip("metaworld")
    env = gym.make(env_spec("metaworld", "drawer-close", seed=0))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (39,) and env.action_space.shape == (4,)
    assert any(r.startswith("metaworld==") for r in requirements("metaworld"))
