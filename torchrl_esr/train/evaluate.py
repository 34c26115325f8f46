"""Deterministic evaluation: N episodes, mean return, success rate and normalised score."""

from __future__ import annotations

import numpy as np
import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_esr.modules import deterministic_policy


@torch.no_grad()
def evaluate(env: EnvBase, policy: TensorDictModuleBase, episodes: int, max_steps: int) -> dict[str, float]:
    """Roll out ``policy``'s deterministic action (the tanh of the mean) for ``episodes`` episodes.

    Returns ``return`` (mean undiscounted return), ``return_std``, and, where the env
    reports ``success``, ``success`` (fraction of episodes that succeeded at any step) and
    ``score`` (success x 100, the AntMaze normalised score).
    """
    returns, successes = [], []
    policy = deterministic_policy(policy)  # the same actions, without building distributions
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes):
            rollout = env.rollout(max_steps, policy, break_when_any_done=True)
            returns.append(rollout["next", "reward"].sum().item())
            if ("next", "success") in rollout.keys(True):
                successes.append(bool(rollout["next", "success"].any()))
    result = {"return": float(np.mean(returns)), "return_std": float(np.std(returns))}
    if successes:
        result["success"] = float(np.mean(successes))
        result["score"] = 100.0 * result["success"]
    return result
