"""The DMC-style domains of ESR-O2O: walker, quadruped, jaco (composer) and reacher.

``load(domain, task, seed)`` returns a ``dm_env.Environment`` with actions rescaled to
[-1, 1] and no time limit (``make_env`` adds the episode length with ``StepCounter``).
"""

import numpy as np
from dm_control.suite.wrappers import action_scale

from torchrl_esr.envs.dmc import jaco, quadruped, reacher, walker

DOMAINS = {
    "walker": walker.SUITE,
    "quadruped": quadruped.SUITE,
    "jaco": jaco.SUITE,
    "reacher": reacher.SUITE,
}


def tasks(domain: str) -> tuple[str, ...]:
    """Returns the task names of a DMC domain."""
    return tuple(DOMAINS[domain].keys())


def load(domain: str, task: str, seed: int | None = 0):
    """Builds ``domain``/``task`` as a dm_env with actions in [-1, 1]."""
    env = DOMAINS[domain][task](random=np.random.RandomState(seed))
    return action_scale.Wrapper(env, minimum=-1.0, maximum=1.0)
