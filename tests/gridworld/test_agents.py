"""Closed-form checks of tabular SR and tabular IQL."""

import numpy as np
import pytest

from torchrl_esr.gridworld.agents import TabularIQL, TabularSR, greedy_probabilities
from torchrl_esr.gridworld.experiment import pretrain
from torchrl_esr.gridworld.four_rooms import (
    GOAL_A,
    FourRooms,
    Transitions,
    collect_dataset,
    greedy_policy_is_optimal,
)


def _all_pairs(env: FourRooms) -> Transitions:
    """Every (s, a) once with its next state, no reward, no termination (continuing dynamics)."""
    s, a = np.meshgrid(np.arange(env.n_states), np.arange(env.n_actions), indexing="ij")
    s, a = s.ravel(), a.ravel()
    zeros = np.zeros(len(s), dtype=bool)
    return Transitions(s, a, np.zeros(len(s)), env.next_states[s, a], zeros, zeros)


@pytest.mark.parametrize("policy_name", ["uniform", "random"])
def test_td_sr_converges_to_closed_form(policy_name):
    env, gamma = FourRooms(GOAL_A), 0.9
    rng = np.random.default_rng(0)
    policy = np.full((68, 4), 0.25) if policy_name == "uniform" else rng.dirichlet(np.ones(4), size=68)  # [S, A]
    p = env.transition_matrix()  # [S, A, S]
    p_pi = np.einsum("sa,sak->sk", policy, p)  # [S, S]
    exact = np.linalg.inv(np.eye(68) - gamma * p_pi)  # [S, S]
    sr = TabularSR(68, 4, gamma=gamma, lr=0.5)
    pretrain_batch = _all_pairs(env)
    for _ in range(500):  # contraction 1 - lr (1 - gamma) = 0.95 per sweep: 0.95^500 ~ 1e-11
        sr.update(pretrain_batch, policy=policy)
    np.testing.assert_allclose(sr.state_sr(policy), exact, atol=1e-8)
    # action SR: M(s, a) = e_s + gamma P[s, a] M_pi
    np.testing.assert_allclose(sr.m, np.eye(68)[:, None, :] + gamma * p @ exact, atol=1e-8)


def test_sr_reward_weights_and_q_are_linear():
    env = FourRooms(GOAL_A)
    data = collect_dataset(env, 30, 0.5, np.random.default_rng(1))
    sr = TabularSR(68, 4)
    sr.update(data)
    expected_w = np.zeros(68)
    expected_w[env.goal_state] = 1.0  # reward 1 exactly on entering the goal
    np.testing.assert_array_equal(sr.w, expected_w * np.isin(np.arange(68), data.next_state))
    np.testing.assert_allclose(sr.q_values(), sr.m @ sr.w)


def test_sr_terminal_target_counts_goal_once():
    # one terminal transition 0 -> 1: M(0, a) = e_0 + gamma e_1 at convergence
    batch = Transitions(
        np.array([0]), np.array([1]), np.array([1.0]), np.array([1]), np.array([True]), np.array([False])
    )
    sr = TabularSR(2, 2, gamma=0.9, lr=1.0)
    sr.update(batch)
    np.testing.assert_allclose(sr.m[0, 1], [1.0, 0.9])
    np.testing.assert_allclose(sr.q_values()[0, 1], 0.9)


def _chain() -> Transitions:
    """States 0, 1, 2 (goal); actions 0 = left, 1 = right; 0-left stays in 0."""
    s = np.array([0, 0, 1, 1])
    a = np.array([0, 1, 0, 1])
    s2 = np.array([0, 1, 0, 2])
    r = np.array([0.0, 0.0, 0.0, 1.0])
    term = np.array([False, False, False, True])
    return Transitions(s, a, r, s2, term, np.zeros(4, dtype=bool))


def test_iql_chain_matches_hand_computed_values():
    g, t = 0.9, 0.9
    # Fixed point (each state has two equally frequent actions, the right one better):
    #   Q(1,R) = 1,  Q(1,L) = g V0,  Q(0,R) = g V1,  Q(0,L) = g V0,
    #   V = expectile_t of two equally weighted values x_hi > x_lo: t (x_hi - V) = (1-t)(V - x_lo),
    #   so V = t x_hi + (1 - t) x_lo:
    #   V1 = t + (1-t) g V0,  V0 = t g V1 + (1-t) g V0  =>  V0 = t g V1 / (1 - (1-t) g).
    k = t * g / (1 - (1 - t) * g)  # V0 = k V1
    v1 = t / (1 - (1 - t) * g * k)
    v0 = k * v1
    iql = TabularIQL(3, 2, gamma=g, expectile=t, lr=0.5)
    pretrain(iql, _chain(), 2000)
    np.testing.assert_allclose(iql.v[:2], [v0, v1], atol=1e-10)
    np.testing.assert_allclose(iql.q[:2], [[g * v0, g * v1], [g * v0, 1.0]], atol=1e-10)
    np.testing.assert_allclose(iql.v[2], 0.0)  # never a state in the data
    # hand-evaluated numbers, so a wrong formula above cannot pass silently
    np.testing.assert_allclose([v0, v1], [0.8709, 0.9784], atol=1e-4)


def test_iql_expectile_half_is_the_behaviour_mean():
    iql = TabularIQL(3, 2, gamma=0.9, expectile=0.5, lr=0.5)
    pretrain(iql, _chain(), 3000)
    # V = mean of the two actions: V1 = (1 + 0.9 V0) / 2, V0 = 0.9 (V1 + V0) / 2
    v0 = 0.45 * 0.5 / (0.55 - 0.45 * 0.45)
    v1 = 0.5 + 0.45 * v0
    np.testing.assert_allclose(iql.v[:2], [v0, v1], atol=1e-10)


@pytest.mark.parametrize("agent_cls", [TabularIQL, TabularSR])
def test_offline_pretraining_finds_the_optimal_policy_for_goal_a(agent_cls):
    env = FourRooms(GOAL_A)
    data = collect_dataset(env, 100, 0.5, np.random.default_rng(3))
    agent = agent_cls(env.n_states, env.n_actions)
    pretrain(agent, data, 150)
    assert greedy_policy_is_optimal(env, agent.q_values())


def test_greedy_probabilities_split_ties():
    probs = greedy_probabilities(np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 2.0, 1.0, 0.0]]))
    np.testing.assert_array_equal(probs, [[0.5, 0.5, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


def test_bad_hyperparameters_are_named():
    with pytest.raises(ValueError, match="expectile"):
        TabularIQL(3, 2, expectile=1.0)
    with pytest.raises(ValueError, match="gamma"):
        TabularSR(3, 2, gamma=1.0)
    with pytest.raises(ValueError, match="policy must have shape"):
        TabularSR(3, 2).update(_chain(), policy=np.ones((2, 2)))
