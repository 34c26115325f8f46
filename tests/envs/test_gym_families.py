"""Meta-World and AntMaze through make_env."""

import tempfile

import numpy as np
import pytest
import torch

from torchrl_esr.envs import FAMILIES, env_dims, episode_length, make_env


def _rollout(family, task, seed, steps):
    env = make_env(family, task, seed=seed)
    env.set_seed(seed)
    generator = torch.Generator().manual_seed(0)
    actions = 2 * torch.rand((steps, *env.action_spec.shape), generator=generator) - 1
    td = env.reset()
    observations, rewards = [td["observation"]], []
    for action in actions:
        td = env.step(td.set("action", action))
        observations.append(td["next", "observation"])
        rewards.append(td["next", "reward"])
        td = td["next"]
    return torch.stack(observations), torch.cat(rewards)


def _check_specs_and_step(family, task):
    env = make_env(family, task, seed=0)
    obs_dim, action_dim = env_dims(family)
    assert env.transform[-1].max_steps == episode_length(family, task)
    assert env.action_spec.shape == (action_dim,) and env.action_spec.dtype == torch.float32
    assert torch.all(env.action_spec.space.low == -1) and torch.all(env.action_spec.space.high == 1)
    rollout = env.rollout(5)
    assert rollout["observation"].shape == (5, obs_dim) and rollout["observation"].dtype == torch.float32
    assert rollout["next", "reward"].dtype == torch.float32
    assert rollout["next", "success"].dtype == torch.bool and rollout["next", "success"].shape == (5, 1)
    assert torch.isfinite(rollout["next", "reward"]).all()
    return rollout


@pytest.mark.parametrize("task", FAMILIES["metaworld"])
def test_metaworld_task_builds_and_steps(task):
    pytest.importorskip("metaworld")
    rollout = _check_specs_and_step("metaworld", task)
    assert (rollout["next", "reward"] >= 0).all()  # v2 rewards are in [0, 10]


@pytest.mark.parametrize("task", FAMILIES["antmaze"])
def test_antmaze_task_builds_and_steps(task):
    pytest.importorskip("gymnasium_robotics")
    rollout = _check_specs_and_step("antmaze", task)
    reward = rollout["next", "reward"]
    assert torch.all((reward == 0) | (reward == 1))
    assert torch.equal(reward.bool(), rollout["next", "success"])


@pytest.mark.parametrize("family, task", [("metaworld", "drawer-open"), ("antmaze", "medium-play")])
def test_same_seed_same_rollout(family, task):
    pytest.importorskip("metaworld" if family == "metaworld" else "gymnasium_robotics")
    first = _rollout(family, task, seed=3, steps=10)
    second = _rollout(family, task, seed=3, steps=10)
    other = _rollout(family, task, seed=4, steps=10)
    torch.testing.assert_close(first, second, rtol=0, atol=0)
    assert not torch.equal(first[0], other[0])


def test_antmaze_observation_is_d4rl_layout_and_goal_gives_success():
    pytest.importorskip("gymnasium_robotics")
    env = make_env("antmaze", "umaze", seed=0)
    td = env.reset()
    maze = env.base_env._env.unwrapped
    qpos = maze.data.qpos.copy()  # [15]
    # Observation = qpos (xy first) then qvel: the D4RL layout.
    np.testing.assert_allclose(td["observation"][:15].numpy(), qpos, atol=1e-6)
    # The ant starts in the bottom-left (reset) cell, far from the goal.
    assert np.linalg.norm(qpos[:2] - maze.goal) > 5
    # Put the ant on the goal: the next step is rewarded 1 and successful, not terminal.
    qpos[:2] = maze.goal
    maze.ant_env.set_state(qpos, np.zeros_like(maze.data.qvel))
    td = env.step(td.set("action", torch.zeros(8)))
    assert td["next", "reward"].item() == 1.0
    assert td["next", "success"].item()
    assert not td["next", "done"].item()


@pytest.mark.slow
@pytest.mark.parametrize("family, task", [("metaworld", "window-close"), ("antmaze", "umaze")])
def test_gym_episode_is_truncated_at_its_length(family, task):
    pytest.importorskip("metaworld" if family == "metaworld" else "gymnasium_robotics")
    rollout = make_env(family, task, seed=0).rollout(5000)
    assert rollout.shape == (episode_length(family, task),)
    assert rollout["next", "truncated"][-1] and not rollout["next", "terminated"].any()


def test_metaworld_scripted_policy_succeeds_and_sets_success():
    pytest.importorskip("metaworld")
    from metaworld.policies import SawyerDrawerOpenV3Policy

    env = make_env("metaworld", "drawer-open", seed=0)
    policy = SawyerDrawerOpenV3Policy()
    td = env.reset()
    successes = []
    for _ in range(150):
        action = policy.get_action(td["observation"].numpy().astype(np.float64))
        td = env.step(td.set("action", torch.as_tensor(action, dtype=torch.float32).clamp(-1, 1)))
        successes.append(td["next", "success"].item())
        td = td["next"]
    assert not successes[0] and any(successes)


def test_antmaze_leaves_no_model_file_in_the_temp_folder(tmp_path, monkeypatch):
    pytest.importorskip("gymnasium_robotics")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # gymnasium-robotics writes next to its temp folder
    env = make_env("antmaze", "umaze", seed=0)
    env.rollout(3)  # the env works without the file
    assert not list(tmp_path.glob("ant_maze*.xml"))
