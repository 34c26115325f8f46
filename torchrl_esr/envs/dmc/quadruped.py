"""Quadruped tasks of ESR-O2O on the UTDS variant: ``walk``, ``run``, ``roll``, ``roll_fast``, ``jump``.

Written the way ``dm_control/suite/quadruped.py`` is. The UTDS variant is the stock
walk model (``make_model(floor_size=10)``: floor 10x10 half-extent, no walls, ball,
target or terrain) with the stock random initial orientation raised until nothing
touches (``quadruped.Move.initialize_episode``). ``walk`` is the stock reward; ``run`` is
URLB's (the stock forward-speed reward at 5 m/s); ``roll``, ``roll_fast`` and ``jump`` are URLB's.
Every task uses the same model, so all share one dynamics: URLB builds ``run`` on a 100 m
floor, but a MuJoCo plane collides as an infinite plane, so the floor size only changes
what is drawn.
"""

import numpy as np
from dm_control.rl import control
from dm_control.suite import common, quadruped
from dm_control.utils import containers, rewards

_CONTROL_TIMESTEP = quadruped._CONTROL_TIMESTEP  # 0.02 s
_FLOOR_SIZE = 10
_WALK_SPEED = quadruped._WALK_SPEED  # 0.5 m/s
_RUN_SPEED = quadruped._RUN_SPEED  # 5 m/s
_ROLL_SPEED = 0.5
_ROLL_FAST_SPEED = 5
_JUMP_HEIGHT = 1.0

SUITE = containers.TaggedTasks()


class Physics(quadruped.Physics):
    """Quadruped physics with the centre-of-mass height."""

    def com_height(self):
        """Returns the height of the centre of mass of the torso subtree (the whole body)."""
        return self.named.data.subtree_com["torso", "z"]


def _environment(task, time_limit):
    xml_string = quadruped.make_model(floor_size=_FLOOR_SIZE)
    physics = Physics.from_xml_string(xml_string, common.ASSETS)
    return control.Environment(physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP)


@SUITE.add()
def walk(time_limit=float("inf"), random=None):
    """Returns the stock Walk task (speed 0.5) on the UTDS model."""
    return _environment(quadruped.Move(desired_speed=_WALK_SPEED, random=random), time_limit)


@SUITE.add()
def run(time_limit=float("inf"), random=None):
    """Returns the Run task: the stock forward-speed reward at 5 m/s (URLB's run) on the UTDS model."""
    return _environment(quadruped.Move(desired_speed=_RUN_SPEED, random=random), time_limit)


@SUITE.add()
def roll(time_limit=float("inf"), random=None):
    """Returns the Roll task: move the torso at 0.5 m/s in any direction, upright."""
    return _environment(Roll(desired_speed=_ROLL_SPEED, random=random), time_limit)


@SUITE.add()
def roll_fast(time_limit=float("inf"), random=None):
    """Returns the Roll Fast task: as Roll, at 5 m/s."""
    return _environment(Roll(desired_speed=_ROLL_FAST_SPEED, random=random), time_limit)


@SUITE.add()
def jump(time_limit=float("inf"), random=None):
    """Returns the Jump task: lift the centre of mass to 1 m, upright."""
    return _environment(Jump(random=random), time_limit)


def _upright(physics):
    """1 when the torso z axis points up, 0 upside down, linear in between."""
    return rewards.tolerance(
        physics.torso_upright(), bounds=(1, float("inf")), margin=2, value_at_margin=0, sigmoid="linear"
    )


class Roll(quadruped.Move):
    """Upright times a reward on the torso's speed (3-D norm of the velocimeter)."""

    def get_reward(self, physics):
        """Returns upright * tolerance(|v_torso|, (speed, inf), speed, 0.5, linear)."""
        move = rewards.tolerance(
            np.linalg.norm(physics.torso_velocity()),
            bounds=(self._desired_speed, float("inf")),
            margin=self._desired_speed,
            value_at_margin=0.5,
            sigmoid="linear",
        )
        return _upright(physics) * move


class Jump(quadruped.Move):
    """Upright times a reward on the centre-of-mass height."""

    def __init__(self, random=None):
        super().__init__(desired_speed=0, random=random)

    def get_reward(self, physics):
        """Returns upright * tolerance(com_height, (1, inf), 1, 0.5, linear)."""
        high = rewards.tolerance(
            physics.com_height(),
            bounds=(_JUMP_HEIGHT, float("inf")),
            margin=_JUMP_HEIGHT,
            value_at_margin=0.5,
            sigmoid="linear",
        )
        return _upright(physics) * high
