"""Families, tasks, task pairs and ``make_env``: the one entry point to every env of ESR-O2O.

``make_env(family, task, seed)`` returns a TorchRL env with a flat float32
``"observation"``, a float32 ``"reward"`` ``[1]``, actions in [-1, 1] (float32),
``done``/``terminated``/``truncated`` the TorchRL way (the episode length is a
truncation, from ``StepCounter``), ``"success"`` for Meta-World and AntMaze, and with
``with_physics=True`` on DMC families a float64 ``"physics"`` (``physics.get_state()``).
"""

from dataclasses import dataclass

from torchrl.envs import DoubleToFloat, EnvBase, StepCounter, TransformedEnv

from torchrl_esr.envs import antmaze, dmc, metaworld
from torchrl_esr.envs.dmc_wrapper import PhysicsDMEnvWrapper
from torchrl_esr.errors import ConfigError
from torchrl_esr.third_party import filter_known_warnings

filter_known_warnings()  # again: importing dm_control.composer and gymnasium put their own filters first

DMC_FAMILIES = ("walker", "quadruped", "jaco", "reacher")
FAMILIES: dict[str, tuple[str, ...]] = {
    **{family: dmc.tasks(family) for family in DMC_FAMILIES},
    "metaworld": metaworld.TASKS,
    "antmaze": antmaze.TASKS,
}
_EPISODE_LENGTH = {
    "walker": 1000,
    "quadruped": 1000,
    "jaco": 250,
    "reacher": 1000,
    "metaworld": 500,
    "antmaze": 1000,
}
_ANTMAZE_UMAZE_LENGTH = 700
# family -> (observation size, action size)
_DIMS = {
    "walker": (24, 6),
    "quadruped": (78, 12),
    "jaco": (42, 9),
    "reacher": (6, 2),
    "metaworld": (39, 4),
    "antmaze": (29, 8),
}


@dataclass(frozen=True)
class TaskPair:
    """An offline task M_i and the online task M_j it is fine-tuned on (same dynamics)."""

    name: str
    family: str
    offline_task: str
    online_task: str
    episode_length: int
    reward_changes: bool
    gap: str  # "none", "small" or "big"


def _pair(name, family, offline_task, online_task, gap):
    return TaskPair(
        name=name,
        family=family,
        offline_task=offline_task,
        online_task=online_task,
        episode_length=episode_length(family, online_task),
        reward_changes=offline_task != online_task,
        gap=gap,
    )


def _check(family: str, task: str | None = None) -> None:
    if family not in FAMILIES:
        raise ValueError(f"Unknown env family {family!r}; valid families: {sorted(FAMILIES)}.")
    if task is not None and task not in FAMILIES[family]:
        raise ValueError(f"Unknown task {task!r} for family {family!r}; valid tasks: {list(FAMILIES[family])}.")


def episode_length(family: str, task: str) -> int:
    """Returns the number of steps after which an episode of ``family``/``task`` is truncated."""
    _check(family, task)
    if family == "antmaze" and task.startswith("umaze"):
        return _ANTMAZE_UMAZE_LENGTH
    return _EPISODE_LENGTH[family]


def env_dims(family: str) -> tuple[int, int]:
    """Returns ``(observation size, action size)`` of a family without building an env."""
    _check(family)
    return _DIMS[family]


TASK_PAIRS: dict[str, TaskPair] = {
    pair.name: pair
    for pair in (
        _pair("quadruped", "quadruped", "walk", "roll", "small"),
        _pair("quadruped_roll_walk", "quadruped", "roll", "walk", "small"),  # the paper's Sec. 4 data-coverage study
        _pair("quadruped_roll_fast_run", "quadruped", "roll_fast", "run", "small"),  # the authors' run script
        _pair("walker_run_jump", "walker", "run", "jump", "small"),
        _pair("walker_walk_flip", "walker", "walk", "flip", "small"),
        _pair("jaco_tl_bl", "jaco", "reach_top_left", "reach_bottom_left", "big"),
        _pair("jaco_tr_br", "jaco", "reach_top_right", "reach_bottom_right", "big"),
        _pair("jaco_br_bl", "jaco", "reach_bottom_right", "reach_bottom_left", "big"),
        _pair("metaworld_drawer", "metaworld", "drawer-close", "drawer-open", "big"),
        _pair("metaworld_window", "metaworld", "window-open", "window-close", "big"),
        *(_pair(f"antmaze_{task.replace('-', '_')}", "antmaze", task, task, "none") for task in antmaze.TASKS),
        _pair("reacher", "reacher", "top_left", "bottom_left", "big"),
        _pair("reacher_tl_tr", "reacher", "top_left", "top_right", "big"),
        _pair("reacher_bl_br", "reacher", "bottom_left", "bottom_right", "big"),
        _pair("reacher_tr_tl", "reacher", "top_right", "top_left", "big"),
        _pair("reacher_br_tr", "reacher", "bottom_right", "top_right", "big"),
    )
}


def get_task_pair(name: str) -> TaskPair:
    """Returns the task pair called ``name`` (a key of ``TASK_PAIRS``)."""
    if name not in TASK_PAIRS:
        raise ConfigError(f"Unknown task pair {name!r}; valid names: {sorted(TASK_PAIRS)}.")
    return TASK_PAIRS[name]


def make_env(family: str, task: str, seed: int = 0, *, with_physics: bool = False, device="cpu") -> EnvBase:
    """Builds ``family``/``task`` as a seeded TorchRL env (see the module docstring).

    Args:
        family: one of ``FAMILIES``.
        task: one of ``FAMILIES[family]``.
        seed: the same seed gives the same initial states (and, with the same actions,
            the same rollout).
        with_physics: DMC families only: also output ``"physics"``, float64 ``[P]``.
        device: the device of the env's tensors.
    """
    _check(family, task)
    if with_physics and family not in DMC_FAMILIES:
        raise ValueError(f"with_physics=True needs a DMC family {DMC_FAMILIES}; {family!r} has no physics export.")
    max_steps = episode_length(family, task)
    if family in DMC_FAMILIES:
        base = PhysicsDMEnvWrapper(dmc.load(family, task, seed), with_physics=with_physics, device=device)
        to_float = DoubleToFloat(in_keys=["reward"], in_keys_inv=["action"])
    else:
        make = metaworld.make_metaworld_env if family == "metaworld" else antmaze.make_antmaze_env
        base = make(task, seed=seed, max_steps=max_steps, device=device)
        to_float = DoubleToFloat(in_keys=["observation"])
    env = base if isinstance(base, TransformedEnv) else TransformedEnv(base)
    env.append_transform(to_float)
    env.append_transform(StepCounter(max_steps))
    return env
