"""Known noise from third-party libraries, silenced in this one place.

A run's console should show its progress bars and results. What is filtered, and why:

- dm_control 1.0.28's quadruped calls ``np.in1d``, deprecated in NumPy 2: one
  ``DeprecationWarning`` per quadruped env (harmless until NumPy 2.4, which the pins exclude);
- GLFW warns that there is no display when ``MUJOCO_GL`` is unset: the project's envs never
  render, so ``MUJOCO_GL`` defaults to ``disable`` (a value set by the user is kept);
- torchrl logs ``Initialized LazyTensorStorage ...`` at INFO for every replay buffer (recipes only).

And one workaround of a leak:

- gymnasium-robotics 1.4's AntMaze (``maze_v4``) writes its generated model to
  ``<tmp>/ant_maze<time>.xml`` and never deletes it: one file per env. MuJoCo has read it
  once the env exists, so :func:`remove_antmaze_model_file` deletes it.
"""

from __future__ import annotations

import contextlib
import logging
import os
import warnings

__all__ = ["filter_known_warnings", "quiet_console", "remove_antmaze_model_file"]


def filter_known_warnings() -> None:
    """Filter the warnings above (called when ``torchrl_esr`` is imported)."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    warnings.filterwarnings("ignore", message=r"`in1d` is deprecated", category=DeprecationWarning)


def quiet_console() -> None:
    """Also keep torchrl's INFO logs off the console (called by the recipes)."""
    filter_known_warnings()
    logging.getLogger("torchrl").setLevel(logging.WARNING)


def remove_antmaze_model_file(env) -> None:
    """Delete the model file a gymnasium-robotics maze env wrote to the temp folder (see above)."""
    path = getattr(env.unwrapped, "tmp_xml_file_path", None)
    if path is not None and os.path.basename(path).startswith("ant_maze"):
        with contextlib.suppress(FileNotFoundError):
            os.remove(path)
