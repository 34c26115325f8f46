"""Reacher with the target fixed at one of four corners: the cheap "Reach" family.

Built on ``dm_control/suite/reacher.py`` (stock model and control step). Each task
fixes the target at a corner of the arm's reach (docs/method.md section 3) and rewards

    tolerance(|finger_xy - target_xy|, (0, 0.05), margin 0.05)   (gaussian sigmoid)

The observation is the joint angles, joint velocities and the finger's xy position; it
has no ``to_target``, so it is the same for all four tasks and carries no task identity.
The reward reads the target from the task, not from the model, so it can be evaluated on
any reacher physics state (reward relabelling).
"""

import collections

import numpy as np
from dm_control.rl import control
from dm_control.suite import base, reacher
from dm_control.suite.utils import randomizers
from dm_control.utils import containers, rewards

_CONTROL_TIMESTEP = 0.02  # the stock reacher step (one physics step of 0.02 s)
_TARGET_RADIUS = 0.05
_TARGETS = {
    "top_left": (-0.12, 0.12),
    "top_right": (0.12, 0.12),
    "bottom_left": (-0.12, -0.12),
    "bottom_right": (0.12, -0.12),
}

SUITE = containers.TaggedTasks()


class Physics(reacher.Physics):
    """Reacher physics with the finger position."""

    def finger_position(self):
        """Returns the finger's xy position in the world frame."""
        return self.named.data.geom_xpos["finger", :2].copy()


def _environment(target, time_limit, random):
    physics = Physics.from_xml_string(*reacher.get_model_and_assets())
    task = FixedTargetReacher(target=target, random=random)
    return control.Environment(physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP)


@SUITE.add()
def top_left(time_limit=float("inf"), random=None):
    """Returns the reacher with its target at the top left corner."""
    return _environment(_TARGETS["top_left"], time_limit, random)


@SUITE.add()
def top_right(time_limit=float("inf"), random=None):
    """Returns the reacher with its target at the top right corner."""
    return _environment(_TARGETS["top_right"], time_limit, random)


@SUITE.add()
def bottom_left(time_limit=float("inf"), random=None):
    """Returns the reacher with its target at the bottom left corner."""
    return _environment(_TARGETS["bottom_left"], time_limit, random)


@SUITE.add()
def bottom_right(time_limit=float("inf"), random=None):
    """Returns the reacher with its target at the bottom right corner."""
    return _environment(_TARGETS["bottom_right"], time_limit, random)


class FixedTargetReacher(reacher.Reacher):
    """Reach a fixed xy target; the observation leaves the target out."""

    def __init__(self, target, random=None):
        super().__init__(target_size=_TARGET_RADIUS, random=random)
        self._target = np.asarray(target, dtype=np.float64)  # [2]

    def initialize_episode(self, physics):
        """Randomises the joints and draws the target at its fixed place."""
        physics.named.model.geom_size["target", 0] = self._target_size
        physics.named.model.geom_pos["target", ["x", "y"]] = self._target
        randomizers.randomize_limited_and_rotational_joints(physics, self.random)
        base.Task.initialize_episode(self, physics)

    def get_observation(self, physics):
        """Returns joint angles, joint velocities and the finger's xy position."""
        obs = collections.OrderedDict()
        obs["position"] = physics.position()
        obs["velocity"] = physics.velocity()
        obs["finger"] = physics.finger_position()
        return obs

    def get_reward(self, physics):
        """Returns tolerance(finger-to-target distance, (0, 0.05), margin 0.05)."""
        distance = np.linalg.norm(physics.finger_position() - self._target)
        return rewards.tolerance(distance, bounds=(0, _TARGET_RADIUS), margin=_TARGET_RADIUS)
