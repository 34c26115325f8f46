"""Offline pre-training on goal A, then online fine-tuning with the goal moved to B.

Protocol (the same for both agents):

- Pre-training: ``iterations`` full-batch updates on the offline dataset of goal A.
- Fine-tuning: the agent acts epsilon-greedily on its own Q in the task of goal B (episodes
  from the fixed start, truncated at the step limit). Every online step appends the transition
  to an online buffer and makes one update on a batch of ``batch_size`` transitions: the newest
  one plus ``batch_size - 1`` drawn uniformly from the buffer. Only online data is used, since
  the offline rewards belong to goal A (docs/method.md ``finetune.data: online``).
- The score is the number of online steps until the greedy policy is optimal for B from the
  start (:func:`~torchrl_esr.gridworld.four_rooms.greedy_policy_is_optimal`), checked after
  every update; ``None`` when the budget runs out first.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from torchrl_esr.gridworld.agents import epsilon_greedy
from torchrl_esr.gridworld.four_rooms import FourRooms, Transitions, greedy_policy_is_optimal


class TabularAgent(Protocol):
    """What the loops need from an agent: a Q table and a batch update."""

    def q_values(self) -> np.ndarray: ...

    def update(self, batch: Transitions) -> None: ...


def pretrain(agent: TabularAgent, dataset: Transitions, iterations: int) -> None:
    """``iterations`` full-batch updates of ``agent`` on ``dataset``."""
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}.")
    for _ in range(iterations):
        agent.update(dataset)


class OnlineBuffer:
    """Append-only store of online transitions with fixed capacity."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._data = Transitions(
            state=np.zeros(capacity, dtype=np.int64),
            action=np.zeros(capacity, dtype=np.int64),
            reward=np.zeros(capacity),
            next_state=np.zeros(capacity, dtype=np.int64),
            terminated=np.zeros(capacity, dtype=bool),
            truncated=np.zeros(capacity, dtype=bool),
        )
        self.size = 0

    def add(self, state: int, action: int, reward: float, next_state: int, terminated: bool, truncated: bool) -> None:
        """Store one transition."""
        if self.size == self.capacity:
            raise ValueError(f"the online buffer is full ({self.capacity}); raise its capacity.")
        i = self.size
        d = self._data
        d.state[i], d.action[i], d.reward[i] = state, action, reward
        d.next_state[i], d.terminated[i], d.truncated[i] = next_state, terminated, truncated
        self.size += 1

    def sample_with_newest(self, batch_size: int, rng: np.random.Generator) -> Transitions:
        """The newest transition plus ``batch_size - 1`` drawn uniformly (with replacement)."""
        index = np.append(rng.integers(self.size, size=batch_size - 1), self.size - 1)  # [b]
        d = self._data
        return Transitions(
            d.state[index],
            d.action[index],
            d.reward[index],
            d.next_state[index],
            d.terminated[index],
            d.truncated[index],
        )


@dataclass
class FinetuneResult:
    """Outcome of one fine-tuning run."""

    steps_to_optimal: int | None  # first online step after which the greedy policy is optimal
    steps_run: int
    episodes: int


def finetune(
    agent: TabularAgent,
    env: FourRooms,
    rng: np.random.Generator,
    max_steps: int,
    epsilon: float = 0.1,
    batch_size: int = 32,
    stop_when_optimal: bool = True,
) -> FinetuneResult:
    """Fine-tune ``agent`` online in ``env`` (see the module docstring for the protocol).

    Args:
        agent: a pre-trained agent, updated in place.
        env: the online task.
        rng: source of randomness for actions and batches.
        max_steps: online step budget.
        epsilon: probability of a uniformly random action.
        batch_size: transitions per update (the newest one included).
        stop_when_optimal: stop at the first step where the greedy policy is optimal; False runs
            the whole budget (for figures).
    """
    if max_steps < 1 or batch_size < 1:
        raise ValueError(f"max_steps and batch_size must be >= 1, got {max_steps}, {batch_size}.")
    buffer = OnlineBuffer(max_steps)
    state, _ = env.reset()
    q = agent.q_values()
    steps_to_optimal, episodes = None, 0
    for step in range(1, max_steps + 1):
        action = epsilon_greedy(q[state], epsilon, rng)
        next_state, reward, terminated, truncated, _ = env.step(action)
        buffer.add(state, action, reward, next_state, terminated, truncated)
        agent.update(buffer.sample_with_newest(batch_size, rng))
        q = agent.q_values()
        if steps_to_optimal is None and greedy_policy_is_optimal(env, q):
            steps_to_optimal = step
            if stop_when_optimal:
                return FinetuneResult(steps_to_optimal, step, episodes)
        state = next_state
        if terminated or truncated:
            episodes += 1
            state, _ = env.reset()
    return FinetuneResult(steps_to_optimal, max_steps, episodes)
