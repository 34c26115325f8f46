"""The pre-train / fine-tune protocol, the online buffer and the value-grid layout."""

import numpy as np
import pytest

from torchrl_esr.gridworld.agents import TabularIQL, TabularSR
from torchrl_esr.gridworld.experiment import OnlineBuffer, finetune, pretrain
from torchrl_esr.gridworld.four_rooms import GOAL_A, GOAL_B, FourRooms, collect_dataset
from torchrl_esr.gridworld.plot import value_grid


@pytest.fixture(scope="module")
def dataset_a():
    return collect_dataset(FourRooms(GOAL_A), 100, 0.5, np.random.default_rng(3))


@pytest.mark.parametrize("agent_cls", [TabularIQL, TabularSR])
def test_finetune_on_the_same_goal_is_optimal_at_once(agent_cls, dataset_a):
    agent = agent_cls(68, 4)
    pretrain(agent, dataset_a, 150)
    result = finetune(agent, FourRooms(GOAL_A), np.random.default_rng(0), max_steps=50)
    assert (result.steps_to_optimal, result.steps_run) == (1, 1)


def test_finetune_reports_none_when_the_budget_runs_out(dataset_a):
    agent = TabularIQL(68, 4)
    pretrain(agent, dataset_a, 150)
    result = finetune(agent, FourRooms(GOAL_B), np.random.default_rng(0), max_steps=5)
    assert (result.steps_to_optimal, result.steps_run) == (None, 5)


def test_sr_unlearns_the_old_goal_from_one_observation(dataset_a):
    # the mechanism behind SR's faster switch: one reward-0 entry into A zeroes w[A]
    env_b = FourRooms(GOAL_B)
    sr = TabularSR(68, 4)
    pretrain(sr, dataset_a, 150)
    a = env_b.state_of(GOAL_A)
    buffer = OnlineBuffer(1)
    buffer.add(env_b.state_of((2, 6)), 1, 0.0, a, False, False)
    sr.update(buffer.sample_with_newest(1, np.random.default_rng(0)))
    assert sr.w[a] == 0.0
    np.testing.assert_array_equal(sr.q_values(), 0.0)


def test_buffer_batches_contain_the_newest_transition():
    buffer = OnlineBuffer(10)
    for i in range(10):
        buffer.add(i, 0, 0.0, i, False, False)
    batch = buffer.sample_with_newest(4, np.random.default_rng(0))
    assert len(batch) == 4 and batch.state[-1] == 9
    with pytest.raises(ValueError, match="full"):
        buffer.add(0, 0, 0.0, 0, False, False)


def test_value_grid_puts_each_state_on_its_cell():
    env = FourRooms()
    grid = value_grid(env, np.arange(68, dtype=float))
    for s in (0, 17, 67):
        assert grid[env.cell_of(s)] == s
    assert np.isnan(grid[4, 4]) and np.isnan(grid[0, 4])
    assert np.isfinite(grid).sum() == 68
