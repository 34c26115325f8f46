"""Jaco reach with a fixed target site: ``reach_top_left`` ... ``reach_bottom_right``.

The UTDS variant of dm_control's composer task ``manipulation.reach_site_features``:
standard arena, Jaco arm and hand, PERFECT_FEATURES observations, control step 0.04 s,
the tool centre point initialised uniformly in [-0.2, 0.2]^2 x [0.02, 0.4] pointing
down, and the target site fixed at one of four corners on the table (docs/method.md
section 3). Reward: tolerance(|tcp - target|, (0, 0.05), margin 0.05), gaussian. The
target position is not observed, so the four tasks share one observation space.
"""

import numpy as np
from dm_control import composer
from dm_control.manipulation import reach
from dm_control.manipulation.shared import arenas, constants, observations, robots
from dm_control.utils import containers, rewards

_CONTROL_TIMESTEP = constants.CONTROL_TIMESTEP  # 0.04 s
_TARGET_RADIUS = reach._TARGET_RADIUS  # 0.05 m
_WORKSPACE = reach._SITE_WORKSPACE  # tcp in [-0.2, 0.2]^2 x [0.02, 0.4]
_TARGETS = {
    "reach_top_left": (-0.09, 0.09, 0.001),
    "reach_top_right": (0.09, 0.09, 0.001),
    "reach_bottom_left": (-0.09, -0.09, 0.001),
    "reach_bottom_right": (0.09, -0.09, 0.001),
}

SUITE = containers.TaggedTasks()


def _environment(target, time_limit, random):
    task = FixedTargetReach(
        arena=arenas.Standard(),
        arm=robots.make_arm(obs_settings=observations.PERFECT_FEATURES),
        hand=robots.make_hand(obs_settings=observations.PERFECT_FEATURES),
        target=target,
    )
    return composer.Environment(task, time_limit=time_limit, random_state=random, strip_singleton_obs_buffer_dim=True)


@SUITE.add()
def reach_top_left(time_limit=float("inf"), random=None):
    """Returns Jaco reach with the target at the top left corner."""
    return _environment(_TARGETS["reach_top_left"], time_limit, random)


@SUITE.add()
def reach_top_right(time_limit=float("inf"), random=None):
    """Returns Jaco reach with the target at the top right corner."""
    return _environment(_TARGETS["reach_top_right"], time_limit, random)


@SUITE.add()
def reach_bottom_left(time_limit=float("inf"), random=None):
    """Returns Jaco reach with the target at the bottom left corner."""
    return _environment(_TARGETS["reach_bottom_left"], time_limit, random)


@SUITE.add()
def reach_bottom_right(time_limit=float("inf"), random=None):
    """Returns Jaco reach with the target at the bottom right corner."""
    return _environment(_TARGETS["reach_bottom_right"], time_limit, random)


class FixedTargetReach(reach.Reach):
    """dm_control's site reach with the target fixed and left out of the observation."""

    def __init__(self, arena, arm, hand, target):
        super().__init__(
            arena=arena,
            arm=arm,
            hand=hand,
            prop=None,
            obs_settings=observations.PERFECT_FEATURES,
            workspace=_WORKSPACE,
            control_timestep=_CONTROL_TIMESTEP,
        )
        self._target_position = np.asarray(target, dtype=np.float64)  # [3]
        self._target.pos = self._target_position
        del self._task_observables["target_position"]

    def initialize_episode(self, physics, random_state):
        """Opens/closes the hand at random and places the tool centre point; the target stays."""
        self._hand.set_grasp(physics, close_factors=random_state.uniform())
        self._tcp_initializer(physics, random_state)

    def get_reward(self, physics):
        """Returns tolerance(|tcp - target|, (0, 0.05), margin 0.05)."""
        tcp = physics.bind(self._hand.tool_center_point).xpos  # [3]
        distance = np.linalg.norm(tcp - self._target_position)
        return rewards.tolerance(distance, bounds=(0, _TARGET_RADIUS), margin=_TARGET_RADIUS)
