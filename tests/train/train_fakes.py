"""Random transitions in the layout every loss here reads, for the agent tests."""

from __future__ import annotations

import torch
from tensordict import TensorDict


def random_batch(batch: int, obs: int, act: int, *, seed: int | None = None, terminal: float = 0.0) -> TensorDict:
    """``batch`` transitions with random observations, actions in [-1, 1] and rewards; a ``terminal``
    fraction of them (drawn) end their episode by termination, none by truncation alone."""
    generator = None if seed is None else torch.Generator().manual_seed(seed)
    terminated = torch.rand(batch, 1, generator=generator) < terminal
    return TensorDict(
        {
            "observation": torch.randn(batch, obs, generator=generator),
            "action": torch.rand(batch, act, generator=generator) * 2 - 1,
            "next": {
                "observation": torch.randn(batch, obs, generator=generator),
                "reward": torch.randn(batch, 1, generator=generator),
                "done": terminated.clone(),
                "terminated": terminated,
            },
        },
        [batch],
    )
