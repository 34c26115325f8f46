"""The tabular four-room maze of the paper's motivating example (Sec. 4, Figures 1-2).

The paper's figures are not in its source, so the map, the start cell and the two goals are
fixed here. The grid is 9 x 9: four rooms of 4 x 4 cells separated by a one-cell wall cross,
with one doorway cell in each arm of the cross (68 free cells)::

        0 1 2 3 4 5 6 7 8
    0   S . . . # . . . .      S  start (0, 0), top-left room
    1   . . . . D . . . .      A  goal of the offline task M_i, (2, 7), top-right room
    2   . . . . # . . A .      B  goal of the online task M_j, (7, 1), bottom-left room
    3   . . . . # . . . .      D  doorways (1, 4), (4, 2), (4, 6), (6, 4)
    4   # # D # # # D # #      #  wall
    5   . . . . # . . . .
    6   . . . . D . . . .
    7   . B . . # . . . .
    8   . . . . # . . . .

Shortest paths from S: 9 steps to A (through the doorway (1, 4)) and 10 steps to B (through
(4, 2)), so the two optimal routes leave the start room by different doorways.

Dynamics are deterministic with 4 actions (up, right, down, left); a move into a wall or off
the grid leaves the agent where it is. Entering the goal gives reward 1 and terminates the
episode; every other transition gives reward 0. Episodes are truncated after
``max_episode_steps`` (default 100) steps. The two tasks share these dynamics and differ only
in the goal cell, as M_i and M_j do in the paper.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

LAYOUT = (
    "....#....",
    ".........",
    "....#....",
    "....#....",
    "##.###.##",
    "....#....",
    ".........",
    "....#....",
    "....#....",
)
START = (0, 0)
GOAL_A = (2, 7)
GOAL_B = (7, 1)
DOORWAYS = ((1, 4), (4, 2), (4, 6), (6, 4))
ACTIONS = ("up", "right", "down", "left")
ACTION_DELTAS = np.array([[-1, 0], [0, 1], [1, 0], [0, -1]])  # [n_actions, (d_row, d_col)]


class FourRooms(gym.Env):
    """Deterministic four-room gridworld with one goal cell (see the module docstring for the map).

    States are the indices of the free cells in row-major order; ``cell_of`` and ``state_of``
    convert between a state index and its ``(row, col)`` cell.

    Args:
        goal: the goal cell ``(row, col)``; entering it gives reward 1 and terminates.
        start: the cell every episode starts from unless ``reset(options={"start": cell})``.
        max_episode_steps: episodes are truncated after this many steps.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        goal: tuple[int, int] = GOAL_A,
        start: tuple[int, int] = START,
        max_episode_steps: int = 100,
    ) -> None:
        self.free = np.array([[c == "." for c in row] for row in LAYOUT])  # [rows, cols]
        cells = [tuple(int(i) for i in rc) for rc in np.argwhere(self.free)]
        self._cells = cells
        self._index = {cell: s for s, cell in enumerate(cells)}
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}.")
        self.goal_state = self.state_of(goal)
        self.start_state = self.state_of(start)
        if self.goal_state == self.start_state:
            raise ValueError(f"start and goal are the same cell {start}; pick two different cells.")
        self.max_episode_steps = max_episode_steps
        self.n_states = len(cells)
        self.n_actions = len(ACTIONS)
        self.observation_space = gym.spaces.Discrete(self.n_states)
        self.action_space = gym.spaces.Discrete(self.n_actions)
        self.next_states = self._next_state_table()  # [n_states, n_actions]
        self._state = self.start_state
        self._steps = 0

    def state_of(self, cell: tuple[int, int]) -> int:
        """State index of a free ``(row, col)`` cell."""
        cell = (int(cell[0]), int(cell[1]))
        if cell not in self._index:
            raise ValueError(
                f"cell {cell} is a wall or outside the 9x9 grid; choose a free cell ('.' in four_rooms.LAYOUT)."
            )
        return self._index[cell]

    def cell_of(self, state: int) -> tuple[int, int]:
        """``(row, col)`` cell of a state index."""
        return self._cells[state]

    def _next_state_table(self) -> np.ndarray:
        rows, cols = self.free.shape
        table = np.empty((len(self._cells), len(ACTIONS)), dtype=np.int64)
        for s, (r, c) in enumerate(self._cells):
            for a, (dr, dc) in enumerate(ACTION_DELTAS):
                nr, nc = r + dr, c + dc
                inside = 0 <= nr < rows and 0 <= nc < cols
                table[s, a] = self._index[(nr, nc)] if inside and self.free[nr, nc] else s
        return table

    def transition_matrix(self) -> np.ndarray:
        """``P[s, a, s']``: probability of moving to ``s'`` after action ``a`` in ``s``.

        Returns:
            A ``[n_states, n_actions, n_states]`` array of zeros and ones (deterministic).
        """
        p = np.zeros((self.n_states, self.n_actions, self.n_states))
        s, a = np.meshgrid(np.arange(self.n_states), np.arange(self.n_actions), indexing="ij")
        p[s, a, self.next_states] = 1.0
        return p

    def distances_to_goal(self) -> np.ndarray:
        """Shortest-path length (in steps) from every state to the goal, by breadth-first search."""
        dist = np.full(self.n_states, -1, dtype=np.int64)
        dist[self.goal_state] = 0
        frontier = deque([self.goal_state])
        while frontier:
            s2 = frontier.popleft()
            for s in np.flatnonzero((self.next_states == s2).any(axis=1)):
                if dist[s] < 0:
                    dist[s] = dist[s2] + 1
                    frontier.append(int(s))
        return dist

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict[str, Any]]:
        """Start an episode at the start cell, or at ``options["start"]`` (a free cell)."""
        super().reset(seed=seed)
        start = (options or {}).get("start")
        self._state = self.start_state if start is None else self.state_of(start)
        self._steps = 0
        return self._state, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        """Move one cell; reward 1 and termination on entering the goal, truncation at the limit."""
        if not 0 <= action < self.n_actions:
            raise ValueError(f"action must be in 0..{self.n_actions - 1} {ACTIONS}, got {action}.")
        self._state = int(self.next_states[self._state, action])
        self._steps += 1
        terminated = self._state == self.goal_state
        truncated = not terminated and self._steps >= self.max_episode_steps
        return self._state, float(terminated), terminated, truncated, {}


@dataclass
class Transitions:
    """A flat batch of transitions, one entry per step (all arrays share their length ``[n]``)."""

    state: np.ndarray  # [n] int
    action: np.ndarray  # [n] int
    reward: np.ndarray  # [n] float
    next_state: np.ndarray  # [n] int
    terminated: np.ndarray  # [n] bool
    truncated: np.ndarray  # [n] bool

    def __len__(self) -> int:
        return len(self.state)


def shortest_path_actions(env: FourRooms) -> np.ndarray:
    """Mask of the actions that lie on a shortest path to ``env``'s goal.

    Returns:
        A ``[n_states, n_actions]`` boolean array; the goal's row is all False.
    """
    dist = env.distances_to_goal()
    return dist[env.next_states] == dist[:, None] - 1  # [n_states, n_actions]


def collect_dataset(
    env: FourRooms,
    n_episodes: int,
    epsilon: float,
    rng: np.random.Generator,
    start_probability: float = 0.5,
) -> Transitions:
    """Log an offline dataset in ``env`` with an epsilon-noisy shortest-path behaviour policy.

    Each episode starts at ``env``'s start cell with probability ``start_probability`` and
    otherwise at a free non-goal cell drawn uniformly (so the data covers every room), and runs
    until the goal or the step limit. At each step the behaviour takes a
    uniformly random action with probability ``epsilon`` and otherwise a shortest-path action
    toward the goal (ties drawn uniformly): a "medium-replay"-like mixture of good and random
    moves.

    Args:
        env: the task to log (its goal defines the rewards).
        n_episodes: number of episodes.
        epsilon: probability of a uniformly random action, in [0, 1].
        rng: source of randomness.
        start_probability: probability that an episode starts at the start cell, in [0, 1].
    """
    for name, value in (("epsilon", epsilon), ("start_probability", start_probability)):
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"{name} must be in [0, 1], got {value}.")
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}.")
    good = shortest_path_actions(env)  # [n_states, n_actions]
    starts = np.setdiff1d(np.arange(env.n_states), [env.goal_state])
    rows: list[tuple[int, int, float, int, bool, bool]] = []
    for _ in range(n_episodes):
        start = env.start_state if rng.random() < start_probability else int(rng.choice(starts))
        state, _ = env.reset(options={"start": env.cell_of(start)})
        done = False
        while not done:
            if rng.random() < epsilon:
                action = int(rng.integers(env.n_actions))
            else:
                action = int(rng.choice(np.flatnonzero(good[state])))
            next_state, reward, terminated, truncated, _ = env.step(action)
            rows.append((state, action, reward, next_state, terminated, truncated))
            state, done = next_state, terminated or truncated
    s, a, r, s2, term, trunc = (np.array(col) for col in zip(*rows))
    return Transitions(s, a, r.astype(float), s2, term.astype(bool), trunc.astype(bool))


def greedy_policy_is_optimal(env: FourRooms, q: np.ndarray) -> bool:
    """Whether acting greedily on ``q`` from the start reaches the goal by a shortest path.

    Ties count against the policy: every action that attains the maximum of ``q[s]`` at a state
    reachable from the start under the greedy policy must move one step closer to the goal.
    So an all-equal row (e.g. an untrained table) is never optimal.

    Args:
        env: the task (its start, goal and shortest-path distances).
        q: action values, ``[n_states, n_actions]``.
    """
    if q.shape != (env.n_states, env.n_actions):
        raise ValueError(f"q must have shape {(env.n_states, env.n_actions)}, got {q.shape}.")
    dist = env.distances_to_goal()
    stack, seen = [env.start_state], {env.start_state}
    while stack:
        s = stack.pop()
        if s == env.goal_state:
            continue
        for s2 in env.next_states[s, q[s] == q[s].max()]:
            if dist[s2] != dist[s] - 1:
                return False
            if s2 not in seen:
                seen.add(int(s2))
                stack.append(int(s2))
    return True
