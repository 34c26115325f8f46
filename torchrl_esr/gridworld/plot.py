"""Drawing the four-room map, a value table and a greedy policy on matplotlib axes."""

from __future__ import annotations

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.image import AxesImage
from matplotlib.patches import Rectangle

from torchrl_esr.gridworld.agents import greedy_probabilities
from torchrl_esr.gridworld.four_rooms import ACTION_DELTAS, FourRooms

_WALL_COLOUR = "#3a3a3a"


def value_grid(env: FourRooms, values: np.ndarray) -> np.ndarray:
    """State values laid out on the map, NaN on walls: ``[rows, cols]``."""
    if values.shape != (env.n_states,):
        raise ValueError(f"values must have shape {(env.n_states,)}, got {values.shape}.")
    grid = np.full(env.free.shape, np.nan)
    rows, cols = np.nonzero(env.free)  # row-major, the state order
    grid[rows, cols] = values
    return grid


def _mark(ax: Axes, env: FourRooms, state: int, colour: str, label: str) -> None:
    r, c = env.cell_of(state)
    ax.add_patch(Rectangle((c - 0.5, r - 0.5), 1, 1, fill=False, edgecolor=colour, linewidth=2.5))
    ax.text(c, r, label, ha="center", va="center", color=colour, fontsize=8, fontweight="bold")


def _frame(ax: Axes, env: FourRooms, title: str, old_goal: int | None) -> None:
    _mark(ax, env, env.start_state, "tab:blue", "S")
    _mark(ax, env, env.goal_state, "tab:green", "G")
    if old_goal is not None:
        _mark(ax, env, old_goal, "tab:red", "old")
    ax.set_title(title, fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])


def draw_map(ax: Axes, env: FourRooms, title: str, old_goal: int | None = None) -> None:
    """The maze: free cells white, walls dark, start (blue S), goal (green G), old goal (red)."""
    ax.imshow(~env.free, cmap=ListedColormap(["white", _WALL_COLOUR]), vmin=0, vmax=1)
    _frame(ax, env, title, old_goal)


def draw_values(ax: Axes, env: FourRooms, q: np.ndarray, title: str, old_goal: int | None = None) -> AxesImage:
    """Heat map of max_a q(s, a) on the map; returns the image (for a colour bar).

    The colour scale leaves out the goal: it is terminal, so its row of ``q`` is never a
    target and only keeps whatever it held before (it is drawn clipped to the scale).
    """
    cmap = matplotlib.colormaps["viridis"].copy()
    cmap.set_bad(_WALL_COLOUR)
    values = q.max(axis=1)  # [n_states]
    others = np.delete(values, env.goal_state)
    image = ax.imshow(value_grid(env, values), cmap=cmap, vmin=min(others.min(), 0.0), vmax=others.max())
    _frame(ax, env, title, old_goal)
    return image


def draw_policy(ax: Axes, env: FourRooms, q: np.ndarray, title: str, old_goal: int | None = None) -> None:
    """Arrows of the greedy actions of ``q``: one long arrow, or a fork of short ones for ties.

    States where every action ties (no preference, e.g. untrained) get no arrow.
    """
    draw_map(ax, env, title, old_goal)
    probs = greedy_probabilities(q)  # [n_states, n_actions]
    for s in range(env.n_states):
        if s == env.goal_state or (probs[s] == probs[s, 0]).all():
            continue
        r, c = env.cell_of(s)
        tied = np.flatnonzero(probs[s])
        for a in tied:
            dr, dc = ACTION_DELTAS[a] * (0.7 if len(tied) == 1 else 0.4)
            r0, c0 = (r - dr / 2, c - dc / 2) if len(tied) == 1 else (r, c)
            ax.arrow(
                c0,
                r0,
                dc,
                dr,
                head_width=0.18,
                head_length=0.14,
                length_includes_head=True,
                color="black",
                linewidth=0.8,
            )
