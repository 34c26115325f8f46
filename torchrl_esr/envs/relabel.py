"""Reward relabelling for the DMC families: the reward another task would have given.

A dataset step stores ``physics.get_state()`` after the step (UTDS/ExORL layout). To
relabel it for ``task``, set that state on a physics of the same domain, run
``mj_forward`` (every reward here reads position/velocity quantities, which it
recomputes exactly as the live step left them), write the step's action into
``data.ctrl`` when given (so a reward with a control cost would see it), and call the
task's ``get_reward``.
"""

import functools

import numpy as np

from torchrl_esr.envs import dmc


@functools.cache
def _reward_env(family: str, task: str):
    """One dm_env per task, used only as a physics + task to evaluate rewards on."""
    return dmc.load(family, task, seed=0)


def _set_control(physics, action: np.ndarray) -> None:
    """Writes an action in [-1, 1] into ``data.ctrl`` (mapped onto the actuators' ctrlrange)."""
    low, high = physics.model.actuator_ctrlrange.T  # [A], [A]
    physics.data.ctrl[:] = low + (np.asarray(action) + 1.0) * (high - low) / 2.0


def relabel_rewards(family: str, task: str, physics: np.ndarray, action: np.ndarray | None = None) -> np.ndarray:
    """Returns the reward ``task`` gives after a step ending in each physics state.

    Args:
        family: a DMC family (``walker``, ``quadruped``, ``jaco``, ``reacher``).
        task: a task of that family.
        physics: ``[T, P]`` states from ``physics.get_state()`` (``make_env(...,
            with_physics=True)``'s ``("next", "physics")``).
        action: optional ``[T, A]`` actions in [-1, 1] taken before each state.

    Returns:
        ``[T]`` float32 rewards, equal to the live rewards of ``task`` for those states.
    """
    if family not in dmc.DOMAINS:
        raise ValueError(
            f"Reward relabelling needs physics states: family must be one of {list(dmc.DOMAINS)}, got {family!r}."
        )
    if task not in dmc.DOMAINS[family]:
        raise ValueError(f"Unknown task {task!r} for family {family!r}; valid tasks: {dmc.tasks(family)}.")
    env = _reward_env(family, task)
    states = np.asarray(physics, dtype=np.float64)  # [T, P]
    state_dim = env.physics.get_state().shape[0]
    if states.ndim != 2 or states.shape[1] != state_dim:
        raise ValueError(f"physics must have shape [T, {state_dim}] for {family}, got {states.shape}.")
    if action is not None:
        action = np.asarray(action, dtype=np.float64)  # [T, A]
        action_dim = env.action_spec().shape[0]
        if action.shape != (states.shape[0], action_dim):
            raise ValueError(
                f"action must have shape [{states.shape[0]}, {action_dim}] to match physics, got {action.shape}."
            )
    rewards = np.empty(states.shape[0], dtype=np.float32)  # [T]
    for t, state in enumerate(states):
        env.physics.set_state(state)
        if action is not None:
            _set_control(env.physics, action[t])
        env.physics.forward()
        rewards[t] = env.task.get_reward(env.physics)
    return rewards
