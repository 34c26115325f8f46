"""Meta-World tasks of ESR-O2O as TorchRL envs.

Meta-World 3.x ships only ``-v3`` environments; the paper's ``-v2`` numbers come from
the v2 reward, so every env is built with ``reward_function_version="v2"``. The goal is
hidden (MT1's partially observed envs, 39-D observation) and the task (object and goal
placement) is fixed per seed: MT1's pseudo-random task selector picks one task at
construction and never resamples on reset. Success is never a termination; episodes
are truncated at 500 steps.
"""

import gymnasium as gym
import torch
from torchrl.data import Unbounded
from torchrl.envs import GymWrapper

from torchrl_esr.envs.success import SuccessReader

TASKS = ("drawer-close", "drawer-open", "window-open", "window-close")


def make_metaworld_env(task: str, seed: int, max_steps: int, device="cpu") -> GymWrapper:
    """Returns Meta-World ``<task>-v3`` (v2 reward) with a ``success`` flag, before transforms."""
    import metaworld  # noqa: F401  (registers the Meta-World/* gymnasium ids)

    env = gym.make(
        "Meta-World/MT1",
        env_name=f"{task}-v3",
        seed=seed,
        reward_function_version="v2",
        task_select="pseudorandom",
        max_episode_steps=max_steps,
        disable_env_checker=True,  # it warns on every step that obs leave the declared box
    )
    env.get_wrapper_attr("sample_tasks")()  # fix this seed's task once
    wrapped = GymWrapper(env, device=device)
    wrapped.set_info_dict_reader(SuccessReader(device=device))
    # Meta-World's declared observation box is narrower than what its envs emit (e.g. the
    # hand leaves it), so the observation is declared unbounded.
    observation_spec = wrapped.observation_spec.clone()
    observation_spec["observation"] = Unbounded(
        shape=observation_spec["observation"].shape, dtype=torch.float64, device=device
    )
    wrapped.observation_spec = observation_spec
    wrapped.set_seed(seed)
    return wrapped
