"""The four-room map and dynamics: walls block, doorways pass, distances, the dataset logger."""

import numpy as np
import pytest

from torchrl_esr.gridworld.four_rooms import (
    DOORWAYS,
    GOAL_A,
    GOAL_B,
    START,
    FourRooms,
    collect_dataset,
    greedy_policy_is_optimal,
    shortest_path_actions,
)

UP, RIGHT, DOWN, LEFT = range(4)


@pytest.fixture
def env():
    return FourRooms(GOAL_A)


def test_map_has_four_4x4_rooms_and_four_doorways(env):
    assert env.n_states == 4 * 16 + 4
    for r0 in (0, 5):
        for c0 in (0, 5):
            assert env.free[r0 : r0 + 4, c0 : c0 + 4].all()
    wall_cross = np.zeros((9, 9), dtype=bool)
    wall_cross[4, :] = wall_cross[:, 4] = True
    assert sorted(map(tuple, np.argwhere(wall_cross & env.free))) == sorted(DOORWAYS)


@pytest.mark.parametrize(
    "cell, action, expected",
    [
        ((0, 3), RIGHT, (0, 3)),  # wall at (0, 4) blocks
        ((3, 1), DOWN, (3, 1)),  # wall at (4, 1) blocks
        ((0, 0), UP, (0, 0)),  # grid edge blocks
        ((0, 0), LEFT, (0, 0)),
        ((1, 3), RIGHT, (1, 4)),  # into the top doorway
        ((1, 4), RIGHT, (1, 5)),  # and through it
        ((1, 4), UP, (1, 4)),  # a doorway's side walls block
        ((3, 2), DOWN, (4, 2)),  # left doorway
        ((4, 2), DOWN, (5, 2)),
        ((4, 6), UP, (3, 6)),  # right doorway
        ((6, 4), LEFT, (6, 3)),  # bottom doorway
        ((2, 2), UP, (1, 2)),  # open floor
    ],
)
def test_step_matches_map(env, cell, action, expected):
    env.reset(options={"start": cell})
    next_state, reward, terminated, truncated, _ = env.step(action)
    assert env.cell_of(next_state) == expected
    assert (reward, terminated, truncated) == (0.0, False, False)


def test_transition_matrix_is_deterministic_and_matches_step(env):
    p = env.transition_matrix()  # [S, A, S]
    assert p.shape == (68, 4, 68)
    np.testing.assert_array_equal(p.sum(axis=2), 1.0)
    for s in range(env.n_states):
        for a in range(4):
            env.reset(options={"start": env.cell_of(s)})
            if s == env.goal_state:
                continue
            assert p[s, a, env.step(a)[0]] == 1.0


def test_goal_rewards_terminates_and_limit_truncates():
    env = FourRooms(GOAL_A, max_episode_steps=3)
    env.reset(options={"start": (2, 6)})
    assert env.step(RIGHT)[1:4] == (1.0, True, False)
    env.reset()
    outcomes = [env.step(UP)[1:4] for _ in range(3)]
    assert outcomes == [(0.0, False, False), (0.0, False, False), (0.0, False, True)]


def test_hand_counted_shortest_paths():
    # S(0,0) -> (1,3) is 4 steps, doorway (1,4) 5, (1,5) 6, then (2,7) 3 more = 9.
    assert FourRooms(GOAL_A).distances_to_goal()[FourRooms(GOAL_A).start_state] == 9
    # S(0,0) -> (3,2) 5, doorway (4,2) 6, (5,2) 7, (7,2) 9, (7,1) 10.
    env_b = FourRooms(GOAL_B)
    assert env_b.distances_to_goal()[env_b.start_state] == 10
    assert env_b.cell_of(env_b.start_state) == START


def test_greedy_optimality_check():
    env = FourRooms(GOAL_B)
    good = shortest_path_actions(env)
    assert greedy_policy_is_optimal(env, good.astype(float))
    assert not greedy_policy_is_optimal(env, np.zeros((68, 4)))  # all ties
    detour = good.astype(float)
    detour[env.start_state] = [1.0, 0.0, 0.0, 0.0]  # up bumps into the edge: no progress
    assert not greedy_policy_is_optimal(env, detour)


def test_dataset_logger_is_consistent_with_the_dynamics(env):
    data = collect_dataset(env, n_episodes=20, epsilon=0.5, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(env.next_states[data.state, data.action], data.next_state)
    np.testing.assert_array_equal(data.terminated, data.next_state == env.goal_state)
    np.testing.assert_array_equal(data.reward, data.terminated.astype(float))
    assert data.terminated.sum() + data.truncated.sum() == 20  # one end per episode
    assert not (data.state == env.goal_state).any()


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="wall"):
        FourRooms(goal=(4, 4))
    with pytest.raises(ValueError, match="same cell"):
        FourRooms(goal=START)
    with pytest.raises(ValueError, match="epsilon"):
        collect_dataset(FourRooms(), 1, 1.5, np.random.default_rng(0))
