"""The environments of ESR-O2O: DMC custom tasks, Meta-World, AntMaze, task pairs, relabelling."""

from torchrl_esr.envs.registry import (
    FAMILIES,
    TASK_PAIRS,
    TaskPair,
    env_dims,
    episode_length,
    get_task_pair,
    make_env,
)
from torchrl_esr.envs.relabel import relabel_rewards

__all__ = [
    "FAMILIES",
    "TASK_PAIRS",
    "TaskPair",
    "env_dims",
    "episode_length",
    "get_task_pair",
    "make_env",
    "relabel_rewards",
]
