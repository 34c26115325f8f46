"""The DMC families: specs, episode length, reward ranges and rewards at constructed states."""

import numpy as np
import pytest
import scipy.optimize
import torch
from dm_control.manipulation.shared import workspaces

from torchrl_esr.envs import FAMILIES, dmc, env_dims, episode_length, make_env
from torchrl_esr.envs.dmc import jaco, reacher

DMC_TASKS = [(family, task) for family in dmc.DOMAINS for task in FAMILIES[family]]


@pytest.mark.parametrize("family, task", DMC_TASKS)
def test_task_builds_and_steps(family, task):
    env = make_env(family, task, seed=0, with_physics=True)
    obs_dim, action_dim = env_dims(family)
    assert env.action_spec.shape == (action_dim,) and env.action_spec.dtype == torch.float32
    assert torch.all(env.action_spec.space.low == -1) and torch.all(env.action_spec.space.high == 1)
    assert env.transform[-1].max_steps == episode_length(family, task)
    rollout = env.rollout(6)  # random actions
    assert rollout["observation"].shape == (6, obs_dim) and rollout["observation"].dtype == torch.float32
    assert rollout["physics"].dtype == torch.float64
    reward = rollout["next", "reward"]
    assert reward.shape == (6, 1) and reward.dtype == torch.float32
    assert torch.all((reward >= 0) & (reward <= 1))
    assert not rollout["next", "done"].any()


@pytest.mark.parametrize("family, task", [("reacher", "top_left"), ("jaco", "reach_top_left")])
def test_episode_is_truncated_at_its_length(family, task):
    env = make_env(family, task, seed=0)
    rollout = env.rollout(5000)
    length = episode_length(family, task)
    assert rollout.shape == (length,)
    assert "physics" not in rollout.keys()
    assert rollout["next", "truncated"][-1] and rollout["next", "done"][-1]
    assert not rollout["next", "terminated"].any()
    assert not rollout["next", "done"][:-1].any()


@pytest.mark.slow
@pytest.mark.parametrize("family, task", [("walker", "jump"), ("quadruped", "roll")])
def test_long_episode_is_truncated_at_1000(family, task):
    rollout = make_env(family, task, seed=0).rollout(5000)
    assert rollout.shape == (1000,) and rollout["next", "truncated"][-1]


def _physics_and_task(family, task):
    env = dmc.load(family, task, seed=0)
    return env.physics, env.task


def _walker_at(physics, torso_height, spin=0.0):
    """Upright walker with its torso at ``torso_height`` and root angular velocity ``spin``."""
    with physics.reset_context():
        physics.named.data.qpos[:] = 0
        physics.named.data.qvel[:] = 0
    physics.named.data.qpos["rootz"] = torso_height - physics.torso_height()
    physics.named.data.qvel["rooty"] = spin
    physics.forward()


@pytest.mark.parametrize("height, expected", [(1.7, 1.0), (1.6, 1.0), (0.8, 0.5), (0.0, 0.0)])
def test_walker_jump_reward_at_torso_height(height, expected):
    physics, task = _physics_and_task("walker", "jump")
    _walker_at(physics, height)
    assert physics.torso_height() == pytest.approx(height)
    assert task.get_reward(physics) == pytest.approx(expected)


def test_walker_jump_reward_scales_with_upright():
    physics, task = _physics_and_task("walker", "jump")
    _walker_at(physics, 1.7)
    physics.named.data.qpos["rooty"] = np.pi / 2  # torso horizontal: upright = 1/2
    physics.forward()
    assert task.get_reward(physics) == pytest.approx(0.5)


def test_walker_flip_reward():
    physics, task = _physics_and_task("walker", "flip")
    _walker_at(physics, 1.3, spin=30.0)  # standing and spinning forward
    assert physics.torso_angular_momentum() > 5
    assert task.get_reward(physics) == pytest.approx(1.0)
    _walker_at(physics, 1.3, spin=0.0)  # standing still: stand * 1/6
    assert task.get_reward(physics) == pytest.approx(1 / 6)


def _quadruped_at(physics, quaternion, velocity=(0.0, 0.0, 0.0), height=2.0):
    with physics.reset_context():
        physics.named.data.qpos["root"] = (0, 0, height, *quaternion)
        physics.named.data.qvel["root"] = (*velocity, 0, 0, 0)


@pytest.mark.parametrize("task", ["walk", "run", "roll", "roll_fast", "jump"])
def test_quadruped_upside_down_gets_zero(task):
    physics, quadruped_task = _physics_and_task("quadruped", task)
    _quadruped_at(physics, (0, 1, 0, 0), velocity=(6, 0, 0))  # rotated by pi about x
    assert physics.torso_upright() == pytest.approx(-1)
    assert quadruped_task.get_reward(physics) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(
    "task, speed, expected",
    [("roll", 1.0, 1.0), ("roll", 0.25, 0.75), ("roll_fast", 1.0, 0.6), ("roll_fast", 5.0, 1.0)],
)
def test_quadruped_roll_reward_on_speed_in_any_direction(task, speed, expected):
    physics, quadruped_task = _physics_and_task("quadruped", task)
    velocity = speed * np.array([0.0, -0.6, 0.8])  # not along the torso's x axis
    _quadruped_at(physics, (1, 0, 0, 0), velocity=velocity)
    assert np.linalg.norm(physics.torso_velocity()) == pytest.approx(speed)
    assert quadruped_task.get_reward(physics) == pytest.approx(expected)


@pytest.mark.parametrize(
    "velocity, expected",
    [((5.0, 0, 0), 1.0), ((2.5, 0, 0), 0.75), ((0, 5.0, 0), 0.5), ((-5.0, 0, 0), 0.0)],
)
def test_quadruped_run_reward_is_forward_speed_at_5(velocity, expected):
    physics, task = _physics_and_task("quadruped", "run")
    _quadruped_at(physics, (1, 0, 0, 0), velocity=velocity)
    assert task.get_reward(physics) == pytest.approx(expected)


def test_quadruped_run_reward_equals_the_stock_run_on_the_same_state():
    from dm_control import suite

    env = make_env("quadruped", "run", seed=3, with_physics=True)
    rollout = env.rollout(20)  # random actions
    stock = suite.load("quadruped", "run")
    for state in rollout["next", "physics"].numpy():
        stock.physics.set_state(state)
        stock.physics.forward()
        env.base_env._env.physics.set_state(state)
        env.base_env._env.physics.forward()
        assert env.base_env._env.task.get_reward(env.base_env._env.physics) == stock.task.get_reward(stock.physics)


def test_quadruped_jump_reward_on_com_height():
    physics, task = _physics_and_task("quadruped", "jump")
    _quadruped_at(physics, (1, 0, 0, 0), height=3.0)
    assert task.get_reward(physics) == pytest.approx(1.0)
    _quadruped_at(physics, (1, 0, 0, 0), height=0.0)
    _quadruped_at(physics, (1, 0, 0, 0), height=0.5 - physics.com_height())  # com at 0.5 m
    assert physics.com_height() == pytest.approx(0.5)
    assert task.get_reward(physics) == pytest.approx(0.75)


@pytest.mark.parametrize("task", FAMILIES["reacher"])
def test_reacher_finger_on_target_gets_one(task):
    physics, reacher_task = _physics_and_task("reacher", task)
    target = np.array(reacher._TARGETS[task])

    def distance(angles):
        physics.named.data.qpos[["shoulder", "wrist"]] = angles
        physics.forward()
        return np.linalg.norm(physics.finger_position() - target)

    best = scipy.optimize.minimize(distance, x0=np.array([0.5, 0.5]), method="Nelder-Mead")
    assert distance(best.x) < 1e-3
    assert reacher_task.get_reward(physics) == 1.0
    # The other corners are 0.24 away: far beyond the 0.05 margin.
    for other in FAMILIES["reacher"]:
        if other != task:
            assert _physics_and_task("reacher", other)[1].get_reward(physics) < 1e-6


def test_reacher_observation_has_no_target():
    first = make_env("reacher", "top_left", seed=3).reset()["observation"]
    second = make_env("reacher", "bottom_right", seed=3).reset()["observation"]
    assert torch.equal(first, second)


@pytest.mark.parametrize("task", ["reach_top_left", "reach_bottom_right"])
def test_jaco_tcp_on_target_gets_one(task):
    env = dmc.load("jaco", task, seed=0)
    physics, jaco_task = env.physics, env.task
    target = np.array(jaco._TARGETS[task])
    jaco_task.arm.set_site_to_xpos(
        physics,
        np.random.RandomState(0),
        site=jaco_task.hand.tool_center_point,
        target_pos=target + np.array([0, 0, 0.01]),  # just above the table
        target_quat=workspaces.DOWN_QUATERNION,
    )
    tcp = physics.bind(jaco_task.hand.tool_center_point).xpos
    assert np.linalg.norm(tcp - target) < 0.05
    assert jaco_task.get_reward(physics) == 1.0
    other = "reach_top_right" if task == "reach_bottom_right" else "reach_bottom_left"
    assert dmc.load("jaco", other, seed=0).task.get_reward(physics) < 0.01


def test_jaco_observation_has_no_target():
    first = make_env("jaco", "reach_top_left", seed=1).reset()["observation"]
    second = make_env("jaco", "reach_bottom_right", seed=1).reset()["observation"]
    assert torch.equal(first, second)
