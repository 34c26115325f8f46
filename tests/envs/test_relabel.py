"""Reward relabelling reproduces live rewards, for the same task and for another task."""

import numpy as np
import pytest
import torch

from torchrl_esr.envs import get_task_pair, make_env, relabel_rewards

STEPS = 40
PAIRS = [
    "walker_run_jump",
    "walker_walk_flip",
    "quadruped",
    "quadruped_roll_walk",
    "quadruped_roll_fast_run",
    "jaco_tl_bl",
    "reacher",
    "reacher_tl_tr",
    "reacher_bl_br",
    "reacher_tr_tl",
    "reacher_br_tr",
]


def _replay(family, task, actions, seed=0):
    """Steps ``family``/``task`` from ``seed``'s start with ``actions``; returns rewards and physics."""
    env = make_env(family, task, seed=seed, with_physics=True)
    td = env.reset()
    rewards, physics = [], []
    for action in actions:
        td["action"] = action
        td = env.step(td)
        rewards.append(td["next", "reward"])
        physics.append(td["next", "physics"])
        td = td["next"]
    return torch.cat(rewards).numpy(), torch.stack(physics).numpy()  # [T], [T, P]


def _random_actions(family, task):
    env = make_env(family, task, seed=0)
    generator = torch.Generator().manual_seed(0)
    shape = (STEPS, *env.action_spec.shape)
    return 2 * torch.rand(shape, generator=generator) - 1  # [T, A]


@pytest.mark.parametrize("pair_name", PAIRS)
def test_relabel_round_trip_is_exact(pair_name):
    pair = get_task_pair(pair_name)
    actions = _random_actions(pair.family, pair.offline_task)
    live, physics = _replay(pair.family, pair.offline_task, actions)
    relabeled = relabel_rewards(pair.family, pair.offline_task, physics, actions.numpy())
    assert relabeled.dtype == np.float32 and relabeled.shape == (STEPS,)
    np.testing.assert_array_equal(relabeled, live)


@pytest.mark.parametrize("pair_name", PAIRS)
def test_relabel_to_other_task_equals_its_live_replay(pair_name):
    pair = get_task_pair(pair_name)
    actions = _random_actions(pair.family, pair.offline_task)
    offline_live, physics = _replay(pair.family, pair.offline_task, actions)
    online_live, online_physics = _replay(pair.family, pair.online_task, actions)
    np.testing.assert_array_equal(physics, online_physics)  # same dynamics, same start
    relabeled = relabel_rewards(pair.family, pair.online_task, physics)
    np.testing.assert_array_equal(relabeled, online_live)
    if pair.family != "jaco":  # random Jaco arms rarely come near either target
        assert not np.array_equal(relabeled, offline_live)


def test_relabel_rejects_bad_shapes_and_families():
    physics = np.zeros((3, 18))
    with pytest.raises(ValueError, match=r"shape \[T, 4\]"):
        relabel_rewards("reacher", "top_left", physics)
    with pytest.raises(ValueError, match=r"action must have shape \[3, 6\]"):
        relabel_rewards("walker", "walk", physics, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="family must be one of"):
        relabel_rewards("antmaze", "umaze", physics)
    with pytest.raises(ValueError, match="valid tasks"):
        relabel_rewards("walker", "stand", physics)


@pytest.mark.parametrize("family, task", [("walker", "flip"), ("quadruped", "jump"), ("jaco", "reach_top_left")])
def test_same_seed_same_rollout(family, task):
    actions = _random_actions(family, task)[:10]
    first = _replay(family, task, actions, seed=7)
    second = _replay(family, task, actions, seed=7)
    other = _replay(family, task, actions, seed=8)
    np.testing.assert_array_equal(first[1], second[1])
    np.testing.assert_array_equal(first[0], second[0])
    assert not np.array_equal(first[1], other[1])


def test_physics_at_reset_is_the_initial_state():
    env = make_env("walker", "walk", seed=0, with_physics=True)
    td = env.reset()
    state = env.base_env._env.physics.get_state()
    np.testing.assert_array_equal(td["physics"].numpy(), state)
    td = env.step(td.set("action", torch.zeros(6)))
    assert not torch.equal(td["next", "physics"], td["physics"])
    np.testing.assert_array_equal(td["next", "physics"].numpy(), env.base_env._env.physics.get_state())
