"""The TED (TorchRL Episode Data) transition layout every loader in this package returns.

One row per transition ``(s_t, a_t, r_t, s_{t+1})``:

==============================  ==============  =======================================
key                             shape / dtype   meaning
==============================  ==============  =======================================
``observation``                 [N, d] float32  s_t
``action``                      [N, a] float32  a_t
``episode``                     [N] int64       episode number (rows of one episode are
                                                contiguous and in time order)
``("next", "observation")``     [N, d] float32  s_{t+1}
``("next", "reward")``          [N, 1] float32  reward of the transition
``("next", "terminated")``      [N, 1] bool     s_{t+1} is terminal (no bootstrap)
``("next", "truncated")``       [N, 1] bool     the episode was cut after this step
``("next", "done")``            [N, 1] bool     terminated | truncated
``physics`` (DMC only)          [N, P] float64  simulator state at s_t
``("next", "physics")``         [N, P] float64  simulator state at s_{t+1}; the reward of
                                                a transition is a function of it
==============================  ==============  =======================================

Only the ``next`` flags are kept (the root ``done``/``terminated``/``truncated`` a collector
also writes describe the previous step and no loss reads them).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

__all__ = [
    "TRANSITION_KEYS",
    "episode_starts",
    "make_transitions",
]

# The keys every loss reads; the mixed fine-tuning buffer keeps exactly these.
TRANSITION_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
    ("next", "truncated"),
)


def _column(x) -> torch.Tensor:
    """A flag or reward as a ``[N, 1]`` tensor."""
    t = torch.as_tensor(np.asarray(x))
    return t.reshape(-1, 1)


def make_transitions(
    *,
    observation,
    action,
    reward,
    next_observation,
    terminated,
    truncated,
    episode,
    physics=None,
    next_physics=None,
) -> TensorDict:
    """Assemble numpy arrays (or tensors) into a TED ``TensorDict`` with batch ``[N]``.

    Observations and actions become float32, rewards float32 ``[N, 1]``, flags bool
    ``[N, 1]``, physics float64 and ``episode`` int64; ``("next", "done")`` is
    ``terminated | truncated``.
    """
    obs = torch.as_tensor(np.asarray(observation, dtype=np.float32))  # [N, d]
    n = obs.shape[0]
    terminated = _column(np.asarray(terminated, dtype=bool))  # [N, 1]
    truncated = _column(np.asarray(truncated, dtype=bool))  # [N, 1]
    nxt = {
        "observation": torch.as_tensor(np.asarray(next_observation, dtype=np.float32)),
        "reward": _column(np.asarray(reward, dtype=np.float32)),
        "terminated": terminated,
        "truncated": truncated,
        "done": terminated | truncated,
    }
    root = {
        "observation": obs,
        "action": torch.as_tensor(np.asarray(action, dtype=np.float32)),
        "episode": torch.as_tensor(np.asarray(episode, dtype=np.int64)).reshape(n),
    }
    if physics is not None:
        root["physics"] = torch.as_tensor(np.asarray(physics, dtype=np.float64))
        nxt["physics"] = torch.as_tensor(np.asarray(next_physics, dtype=np.float64))
    return TensorDict({**root, "next": nxt}, batch_size=[n])


def episode_starts(data: TensorDict) -> np.ndarray:
    """Row indices where an episode begins, from ``episode`` (or ``("next", "done")``).

    A new episode starts at row 0, wherever ``episode`` changes, and after every row whose
    ``("next", "done")`` is set.
    """
    n = data.batch_size[0]
    cut = np.zeros(n, dtype=bool)
    if n:
        cut[0] = True
    done = data.get(("next", "done"), None)
    if done is not None:
        cut[1:] |= done.reshape(-1).numpy()[:-1]
    episode = data.get("episode", None)
    if episode is not None:
        ep = episode.reshape(-1).numpy()
        cut[1:] |= ep[1:] != ep[:-1]
    return np.flatnonzero(cut)
