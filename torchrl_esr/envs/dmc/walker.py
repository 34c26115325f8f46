"""Walker tasks of ESR-O2O: stock ``walk``/``run`` plus ``flip`` and ``jump``.

Written the way ``dm_control/suite/walker.py`` is: module constants, one factory per
task on ``SUITE``, a ``base.Task`` whose ``get_reward`` is a few ``rewards.tolerance``
lines. ``flip`` is URLB/UTDS's. ``jump`` has no public definition; this project defines
it (docs/method.md section 3) as

    upright * tolerance(torso_height, (1.6, inf), margin 0.8, value_at_margin 0.5, linear)

with ``upright = (1 + torso_zz) / 2``: the reward is 1 when the upright torso is at least
1.6 m high (0.4 m above the stand height of 1.2), 0.5 at 0.8 m, and falls linearly to 0.
"""

from dm_control.rl import control
from dm_control.suite import walker
from dm_control.utils import containers, rewards

_CONTROL_TIMESTEP = walker._CONTROL_TIMESTEP  # 0.025 s
_STAND_HEIGHT = walker._STAND_HEIGHT  # 1.2 m
_WALK_SPEED = walker._WALK_SPEED  # 1 m/s
_RUN_SPEED = walker._RUN_SPEED  # 8 m/s
_SPIN_SPEED = 5  # angular momentum about y above which the flip move reward is 1
_JUMP_HEIGHT = 1.6  # torso height above which the jump reward is 1
_JUMP_MARGIN = 0.8

SUITE = containers.TaggedTasks()


class Physics(walker.Physics):
    """Walker physics with the torso's angular momentum."""

    def torso_angular_momentum(self):
        """Returns the angular momentum of the torso subtree about the world y axis."""
        return self.named.data.subtree_angmom["torso"][1]


def _environment(task, time_limit):
    physics = Physics.from_xml_string(*walker.get_model_and_assets())
    return control.Environment(physics, task, time_limit=time_limit, control_timestep=_CONTROL_TIMESTEP)


@SUITE.add()
def walk(time_limit=float("inf"), random=None):
    """Returns the stock Walk task (speed 1)."""
    return _environment(walker.PlanarWalker(move_speed=_WALK_SPEED, random=random), time_limit)


@SUITE.add()
def run(time_limit=float("inf"), random=None):
    """Returns the stock Run task (speed 8)."""
    return _environment(walker.PlanarWalker(move_speed=_RUN_SPEED, random=random), time_limit)


@SUITE.add()
def flip(time_limit=float("inf"), random=None):
    """Returns the Flip task (URLB): stand while spinning forward about y."""
    return _environment(Flip(random=random), time_limit)


@SUITE.add()
def jump(time_limit=float("inf"), random=None):
    """Returns the Jump task defined by this project (see the module docstring)."""
    return _environment(Jump(random=random), time_limit)


def _upright(physics):
    return (1 + physics.torso_upright()) / 2


class Flip(walker.PlanarWalker):
    """Stand reward times a forward-spin reward, as URLB's walker flip."""

    def __init__(self, random=None):
        super().__init__(move_speed=0, random=random)

    def get_reward(self, physics):
        """Returns stand * (5 * move + 1) / 6."""
        standing = rewards.tolerance(
            physics.torso_height(), bounds=(_STAND_HEIGHT, float("inf")), margin=_STAND_HEIGHT / 2
        )
        stand_reward = (3 * standing + _upright(physics)) / 4
        move_reward = rewards.tolerance(
            physics.torso_angular_momentum(),
            bounds=(_SPIN_SPEED, float("inf")),
            margin=_SPIN_SPEED,
            value_at_margin=0,
            sigmoid="linear",
        )
        return stand_reward * (5 * move_reward + 1) / 6


class Jump(walker.PlanarWalker):
    """Upright times a torso-height reward that saturates at 1.6 m."""

    def __init__(self, random=None):
        super().__init__(move_speed=0, random=random)

    def get_reward(self, physics):
        """Returns upright * tolerance(torso_height, (1.6, inf), 0.8, 0.5, linear)."""
        high = rewards.tolerance(
            physics.torso_height(),
            bounds=(_JUMP_HEIGHT, float("inf")),
            margin=_JUMP_MARGIN,
            value_at_margin=0.5,
            sigmoid="linear",
        )
        return _upright(physics) * high
