"""Reads a gymnasium ``info["success"]`` into a TorchRL ``"success"`` entry, bool ``[1]``.

torchrl's ``default_info_dict_reader`` sets the raw value (Meta-World gives a float 0/1,
gymnasium-robotics a Python bool that the reader cannot handle), so the entry would not
match a bool spec; this reader casts it.
"""

import torch
from torchrl.data import Categorical, Composite
from torchrl.envs.gym_like import BaseInfoDictReader


class SuccessReader(BaseInfoDictReader):
    """Writes ``bool(info["success"])`` as ``"success"`` (bool ``[1]``); False where absent (reset)."""

    def __init__(self, device="cpu"):
        self._info_spec = Composite(success=Categorical(2, shape=(1,), dtype=torch.bool, device=device), shape=[])

    def __call__(self, info_dict, tensordict):
        """Sets ``tensordict["success"]`` from ``info_dict`` and returns ``tensordict``."""
        success = bool(info_dict.get("success", False))
        tensordict.set("success", torch.tensor([success], device=tensordict.device))
        return tensordict

    @property
    def info_spec(self):
        """The spec of the entry written: ``success`` bool ``[1]``."""
        return self._info_spec
