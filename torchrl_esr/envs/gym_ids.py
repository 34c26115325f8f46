"""Gymnasium ids of the project's tasks, so Minari datasets can name the envs that made them.

``torchrl_esr/<family>-<task>-v0`` is registered for every task of the DMC-suite-based
families (walker, quadruped, jaco, reacher) and of Meta-World; AntMaze keeps the ids of
gymnasium-robotics. The envs are the ones :func:`torchrl_esr.envs.make_env` wraps for
TorchRL, seen through the gymnasium API: the same flat float32 observation, actions in
[-1, 1], the same rewards and episode length. ``gym.make(env_spec(family, task, seed))``
needs no registration (the entry point is a module path), which is how
``MinariDataset.recover_environment()`` rebuilds them.
"""

from __future__ import annotations

import importlib.metadata

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import EnvSpec

from torchrl_esr.envs import dmc
from torchrl_esr.envs.metaworld import TASKS as METAWORLD_TASKS
from torchrl_esr.envs.registry import DMC_FAMILIES, episode_length

__all__ = ["GYM_FAMILIES", "DMCGymEnv", "env_spec", "gym_id", "make_metaworld", "register_envs", "requirements"]

GYM_NAMESPACE = "torchrl_esr"
GYM_FAMILIES = (*DMC_FAMILIES, "metaworld")
_DMC_ENTRY_POINT = "torchrl_esr.envs.gym_ids:DMCGymEnv"
_METAWORLD_ENTRY_POINT = "torchrl_esr.envs.gym_ids:make_metaworld"
# The packages that build each family's envs, recorded as a dataset's ``requirements``.
_PACKAGES = {
    **{family: ("torchrl_esr", "gymnasium", "mujoco", "dm-control") for family in DMC_FAMILIES},
    "metaworld": ("torchrl_esr", "gymnasium", "mujoco", "metaworld"),
}


def _tasks(family: str) -> tuple[str, ...]:
    if family not in GYM_FAMILIES:
        raise ValueError(f"No gymnasium id for family {family!r}; families with ids: {GYM_FAMILIES}.")
    return METAWORLD_TASKS if family == "metaworld" else dmc.tasks(family)


def gym_id(family: str, task: str) -> str:
    """The gymnasium id of ``family``/``task``, e.g. ``torchrl_esr/reacher-top_left-v0``."""
    if task not in _tasks(family):
        raise ValueError(f"Unknown task {task!r} for family {family!r}; valid tasks: {list(_tasks(family))}.")
    return f"{GYM_NAMESPACE}/{family}-{task}-v0"


def _spec(family: str, task: str) -> EnvSpec:
    entry_point = _METAWORLD_ENTRY_POINT if family == "metaworld" else _DMC_ENTRY_POINT
    kwargs = {"task": task} if family == "metaworld" else {"family": family, "task": task}
    return EnvSpec(
        id=gym_id(family, task),
        entry_point=entry_point,
        max_episode_steps=episode_length(family, task),
        kwargs=kwargs,
        disable_env_checker=True,  # Meta-World's observations leave their declared box
    )


def env_spec(family: str, task: str, seed: int | None = None) -> EnvSpec:
    """The spec of ``family``/``task``; ``seed`` (when given) is part of its kwargs.

    A Meta-World env fixes its object and goal placement from the seed it is built with,
    so a dataset's spec records the collection seed to rebuild the same task.
    """
    spec = _spec(family, task)
    if seed is not None:
        spec.kwargs["seed"] = seed
    return spec


def register_envs() -> None:
    """Register every id of :data:`GYM_FAMILIES` with gymnasium (again is a no-op)."""
    for family in GYM_FAMILIES:
        for task in _tasks(family):
            spec = _spec(family, task)
            if spec.id not in gym.registry:
                gym.register(
                    spec.id,
                    entry_point=spec.entry_point,
                    max_episode_steps=spec.max_episode_steps,
                    disable_env_checker=spec.disable_env_checker,
                    kwargs=spec.kwargs,
                )


def requirements(family: str) -> list[str]:
    """The installed versions of the packages that build ``family``'s envs, pip style."""
    return [f"{name}=={importlib.metadata.version(name)}" for name in _PACKAGES[family]]


def _random_state(env) -> np.random.RandomState:
    """The RandomState a suite (``task.random``) or composer (``random_state``) env draws from."""
    while hasattr(env, "_env"):  # unwrap action wrappers
        env = env._env
    return env.random_state if hasattr(env, "random_state") else env.task.random


class DMCGymEnv(gym.Env):
    """A DMC-suite-based task of this project (``dmc.load``) as a gymnasium env.

    Observations are the dm_env observation dict flattened in its own key order (as in
    :class:`~torchrl_esr.envs.dmc_wrapper.PhysicsDMEnvWrapper`); an episode ends when the
    task terminates (registered ids add the episode length as a ``TimeLimit``).
    ``reset(seed=s)`` re-seeds the task's RandomState, so it starts where
    ``make_env(family, task, seed=s)`` starts.

    Args:
        family: one of the DMC families.
        task: one of its tasks.
        seed: seed of the task's RandomState until ``reset`` gets one.
    """

    metadata = {"render_modes": []}

    def __init__(self, family: str, task: str, seed: int | None = 0):
        self._env = dmc.load(family, task, seed)
        obs_dim = sum(int(np.prod(spec.shape)) for spec in self._env.observation_spec().values())
        act_dim = self._env.action_spec().shape[0]
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32)

    @staticmethod
    def _flat(observation: dict) -> np.ndarray:
        return np.concatenate([np.asarray(v, dtype=np.float32).reshape(-1) for v in observation.values()])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            _random_state(self._env).seed(seed)
        return self._flat(self._env.reset().observation), {}

    def step(self, action):
        timestep = self._env.step(np.asarray(action, dtype=np.float64))
        return self._flat(timestep.observation), float(timestep.reward or 0.0), timestep.last(), False, {}


def make_metaworld(task: str, seed: int | None = 0) -> gym.Env:
    """Meta-World ``<task>-v3`` with the v2 reward, its task fixed by ``seed``, as in
    :func:`torchrl_esr.envs.metaworld.make_metaworld_env`."""
    import metaworld  # noqa: F401  (registers the Meta-World/* gymnasium ids)

    env = gym.make(
        "Meta-World/MT1",
        env_name=f"{task}-v3",
        seed=seed,
        reward_function_version="v2",
        task_select="pseudorandom",
        disable_env_checker=True,
    )
    env.get_wrapper_attr("sample_tasks")()  # fix this seed's task once
    return env


register_envs()
