"""Tabular IQL and a tabular successor-representation (SR) agent for the four-room example.

Both agents learn from batches of :class:`~torchrl_esr.gridworld.four_rooms.Transitions` with
the same update rule for a table entry: every entry indexed in the batch moves by ``lr`` times
the mean of its TD errors in that batch (duplicates are averaged, so a large batch never
overshoots). Both expose ``q_values() -> [n_states, n_actions]`` and act greedily on it.
"""

from __future__ import annotations

import numpy as np

from torchrl_esr.gridworld.four_rooms import Transitions


def _mean_step(table: np.ndarray, index: np.ndarray, error: np.ndarray, lr: float) -> None:
    """In place: ``table[i] += lr * mean(error[index == i])`` for every ``i`` in ``index``.

    Args:
        table: ``[n, ...]`` array updated in place.
        index: ``[b]`` row indices into ``table``.
        error: ``[b, ...]`` errors (target - table[index]).
        lr: step size in (0, 1].
    """
    total = np.zeros_like(table)
    np.add.at(total, index, error)
    count = np.bincount(index, minlength=len(table)).astype(float)  # [n]
    hit = count > 0
    table[hit] += lr * total[hit] / count[hit].reshape((-1,) + (1,) * (table.ndim - 1))


def greedy_probabilities(q: np.ndarray) -> np.ndarray:
    """Greedy policy with ties split evenly: ``[n_states, n_actions]`` action probabilities."""
    best = q == q.max(axis=1, keepdims=True)  # [n_states, n_actions]
    return best / best.sum(axis=1, keepdims=True)


def epsilon_greedy(q_row: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """A uniformly random action with probability ``epsilon``, else a greedy one (ties at random)."""
    if rng.random() < epsilon:
        return int(rng.integers(len(q_row)))
    return int(rng.choice(np.flatnonzero(q_row == q_row.max())))


def _check_hyperparameters(gamma: float, lr: float) -> None:
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma}.")
    if not 0.0 < lr <= 1.0:
        raise ValueError(f"lr must be in (0, 1], got {lr}.")


class TabularIQL:
    """Implicit Q-learning (Kostrikov et al., 2022) with tables for Q and V.

    On a batch, with the tables as they were before the batch:

    - V(s) moves toward the ``expectile`` of Q(s, a) over the batch's actions at s
      (the gradient step of the asymmetric squared loss |tau - 1(u < 0)| u^2, u = Q - V);
    - Q(s, a) moves toward r + gamma * (1 - terminated) * V(s').

    Policy extraction: greedy on Q. This is the beta -> infinity limit of IQL's advantage-weighted
    regression restricted to the data's actions, because pairs never seen in the data keep
    Q = 0, the lowest possible value under this task's non-negative rewards. No target table
    (a tabular update has no moving function approximator to stabilise).

    Args:
        n_states, n_actions: table sizes.
        gamma: discount.
        expectile: tau in (0, 1); 0.5 gives the mean (SARSA-like), tau -> 1 the in-sample max.
        lr: step size of both tables.
    """

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        gamma: float = 0.99,
        expectile: float = 0.9,
        lr: float = 0.5,
    ) -> None:
        _check_hyperparameters(gamma, lr)
        if not 0.0 < expectile < 1.0:
            raise ValueError(f"expectile must be in (0, 1), got {expectile}.")
        self.gamma, self.expectile, self.lr = gamma, expectile, lr
        self.q = np.zeros((n_states, n_actions))
        self.v = np.zeros(n_states)

    def q_values(self) -> np.ndarray:
        """Action values ``[n_states, n_actions]``."""
        return self.q

    def update(self, batch: Transitions) -> None:
        """One IQL step (value and Q) on ``batch``."""
        n_actions = self.q.shape[1]
        q_sa = self.q[batch.state, batch.action]  # [b]
        u = q_sa - self.v[batch.state]  # [b]
        weight = np.where(u < 0, 1.0 - self.expectile, self.expectile)  # [b]
        target = batch.reward + self.gamma * (~batch.terminated) * self.v[batch.next_state]  # [b]
        _mean_step(self.v, batch.state, weight * u, self.lr)
        flat_q = self.q.reshape(-1)  # view, [n_states * n_actions]
        _mean_step(flat_q, batch.state * n_actions + batch.action, target - q_sa, self.lr)


class TabularSR:
    """Successor representation M(s, a, :) with linear reward weights w, Q = M w.

    M(s, a, k) is the expected discounted number of visits to state k when starting in s with
    action a and then following the policy; the reward is ``w[s']`` on entering ``s'``. On a
    batch, with the tables as they were before the batch:

    - M(s, a, :) moves toward e_s + gamma * M_pi(s', :), with M_pi(s', :) = sum_a' pi(a'|s')
      M(s', a', :) and pi the greedy policy on Q = M w (ties split evenly), or a fixed policy
      passed to ``update``. On a terminated transition the target is e_s + gamma * e_{s'}: the
      goal is counted once and nothing after it.
    - w(s') moves toward the observed reward r (least squares on one-hot next-state features,
      step ``reward_lr``; with ``reward_lr = 1`` one observation overwrites the estimate).

    With M counting the current state (phi(s, a) = e_s, the spec's phi = observation), Q(s, a)
    = w(s) + gamma * (value of what follows); w(s) is the same for every action, so the greedy
    policy is that of the usual "reward on entering" Q. For a fixed policy without termination
    the state SR is exactly (I - gamma P_pi)^-1.

    Args:
        n_states, n_actions: table sizes.
        gamma: discount.
        lr: step size of M.
        reward_lr: step size of w.
    """

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        gamma: float = 0.99,
        lr: float = 0.5,
        reward_lr: float = 1.0,
    ) -> None:
        _check_hyperparameters(gamma, lr)
        if not 0.0 < reward_lr <= 1.0:
            raise ValueError(f"reward_lr must be in (0, 1], got {reward_lr}.")
        self.gamma, self.lr, self.reward_lr = gamma, lr, reward_lr
        self.m = np.zeros((n_states, n_actions, n_states))
        self.w = np.zeros(n_states)

    def q_values(self) -> np.ndarray:
        """Action values ``M w``, ``[n_states, n_actions]``."""
        return self.m @ self.w

    def state_sr(self, policy: np.ndarray) -> np.ndarray:
        """State SR of a policy, ``M_pi[s, k] = sum_a policy[s, a] M[s, a, k]``, ``[n_states, n_states]``."""
        return np.einsum("sa,sak->sk", policy, self.m)

    def update(self, batch: Transitions, policy: np.ndarray | None = None) -> None:
        """One TD step of M and one regression step of w on ``batch``.

        Args:
            batch: transitions.
            policy: ``[n_states, n_actions]`` probabilities to evaluate; None (default) uses the
                greedy policy on the current Q = M w.
        """
        n_states, n_actions, _ = self.m.shape
        if policy is None:
            policy = greedy_probabilities(self.q_values())
        elif policy.shape != (n_states, n_actions):
            raise ValueError(f"policy must have shape {(n_states, n_actions)}, got {policy.shape}.")
        eye = np.eye(n_states)
        m_pi = self.state_sr(policy)  # [n_states, n_states]
        after = np.where(batch.terminated[:, None], eye[batch.next_state], m_pi[batch.next_state])
        target = eye[batch.state] + self.gamma * after  # [b, n_states]
        flat_m = self.m.reshape(n_states * n_actions, n_states)  # view
        index = batch.state * n_actions + batch.action  # [b]
        reward_error = batch.reward - self.w[batch.next_state]  # [b]
        _mean_step(flat_m, index, target - flat_m[index], self.lr)
        _mean_step(self.w, batch.next_state, reward_error, self.reward_lr)
