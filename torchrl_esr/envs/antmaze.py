"""AntMaze (gymnasium-robotics v4) as the D4RL antmaze evaluation envs.

The D4RL datasets (Minari ``D4RL/antmaze/*-v1``) were collected with
``continuing_task=True, reset_target=False``. Evaluation and fine-tuning use D4RL's
evaluation maps: the ant starts in the bottom-left cell and the goal is the fixed far
cell (D4RL ``maze_env.py``: ``U_MAZE_EVAL``, ``BIG_MAZE_EVAL``, ``HARDEST_MAZE_EVAL``);
"play" and "diverse" datasets of one maze share that env. This departs from docs/method.md's
``*_Diverse_GR-v4`` ids, which are the data-collection envs with random goals.

Observation: concat(achieved_goal (xy), observation (27)) = 29-D, the D4RL hdf5 layout
(qpos including xy, then qvel); the fixed goal is not observed. Reward: the env's sparse
1 within 0.45 of the goal (learners subtract 1 themselves). ``success`` = goal reached.
"""

import gymnasium as gym
from torchrl.envs import CatTensors, Compose, ExcludeTransform, GymWrapper, TransformedEnv

from torchrl_esr.envs.success import SuccessReader
from torchrl_esr.third_party import remove_antmaze_model_file

R, G = "r", "g"  # gymnasium_robotics.envs.maze.maps.RESET / GOAL cells
_U_MAZE_EVAL = [
    [1, 1, 1, 1, 1],
    [1, R, 0, 0, 1],
    [1, 1, 1, 0, 1],
    [1, G, 0, 0, 1],
    [1, 1, 1, 1, 1],
]
_MEDIUM_MAZE_EVAL = [
    [1, 1, 1, 1, 1, 1, 1, 1],
    [1, R, 0, 1, 1, 0, 0, 1],
    [1, 0, 0, 1, 0, 0, 0, 1],
    [1, 1, 0, 0, 0, 1, 1, 1],
    [1, 0, 0, 1, 0, 0, 0, 1],
    [1, 0, 1, 0, 0, 1, 0, 1],
    [1, 0, 0, 0, 1, 0, G, 1],
    [1, 1, 1, 1, 1, 1, 1, 1],
]
_LARGE_MAZE_EVAL = [
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
    [1, R, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1],
    [1, 0, 1, 1, 0, 1, 0, 1, 0, 1, 0, 1],
    [1, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1],
    [1, 0, 1, 1, 1, 1, 0, 1, 1, 1, 0, 1],
    [1, 0, 0, 1, 0, 1, 0, 0, 0, 0, 0, 1],
    [1, 1, 0, 1, 0, 1, 0, 1, 0, 1, 1, 1],
    [1, 0, 0, 1, 0, 0, 0, 1, 0, 0, G, 1],
    [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1],
]
# task (D4RL dataset name) -> (gymnasium id, evaluation map)
MAZES = {
    "umaze": ("AntMaze_UMaze-v4", _U_MAZE_EVAL),
    "umaze-diverse": ("AntMaze_UMaze-v4", _U_MAZE_EVAL),
    "medium-play": ("AntMaze_Medium-v4", _MEDIUM_MAZE_EVAL),
    "medium-diverse": ("AntMaze_Medium-v4", _MEDIUM_MAZE_EVAL),
    "large-play": ("AntMaze_Large-v4", _LARGE_MAZE_EVAL),
    "large-diverse": ("AntMaze_Large-v4", _LARGE_MAZE_EVAL),
}
TASKS = tuple(MAZES)


def make_antmaze_env(task: str, seed: int, max_steps: int, device="cpu") -> TransformedEnv:
    """Returns the D4RL evaluation AntMaze of ``task`` with a 29-D observation, before the common transforms."""
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    env_id, maze_map = MAZES[task]
    env = gym.make(
        env_id,
        maze_map=maze_map,
        continuing_task=True,
        reset_target=False,
        max_episode_steps=max_steps,
    )
    remove_antmaze_model_file(env)
    wrapped = GymWrapper(env, device=device)
    wrapped.set_info_dict_reader(SuccessReader(device=device))
    wrapped.set_seed(seed)
    return TransformedEnv(
        wrapped,
        Compose(
            ExcludeTransform("desired_goal"),
            CatTensors(["achieved_goal", "observation"], "observation", sort=False),
        ),
    )
