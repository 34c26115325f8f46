"""Where a run's tensors live, and the one crossing between the envs (CPU) and the learner's device.

A run has one device (``device=cpu|cuda|cuda:N|auto``, :func:`resolve_device`). The learner lives
there: networks, losses, optimiser state, targets, the replay buffers (the offline dataset in device
memory, online transitions written there) and the collection and evaluation policies, so a batch is
sampled, and an update made, with no host round trip. The envs stay on the CPU (their simulators
are): every env step crosses once each way, the observations to the device and the actions back
(:class:`OnDevice`), through :func:`to_device`, the one place that uses pinned memory. On the CPU
both crossings are the identity, and nothing of this module runs on the hot path
(``docs/speed.md``, "Devices").
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import TypeVar

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from torchrl_esr.errors import ConfigError

__all__ = ["HOST", "OnDevice", "building_on", "built_on", "on_device", "resolve_device", "to_device", "to_host"]

HOST = torch.device("cpu")  # where the envs and their simulators live
ModuleT = TypeVar("ModuleT", bound=nn.Module)


def resolve_device(name: str) -> torch.device:
    """The device ``device=name`` asks for: ``cpu``, ``cuda`` (or ``cuda:N``), or ``auto`` (CUDA where
    this torch build and machine have it, else the CPU). A device that is not there is a
    :class:`~torchrl_esr.errors.ConfigError` naming the fix (the spelling is checked before torch
    loads: :func:`torchrl_esr.config.checks.check_device`)."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError as error:
        raise ConfigError(f"device={name}: not a torch device ({error}). Fix: device=cpu, cuda or auto.") from error
    if device.type == "cpu":
        return device
    if device.type != "cuda":
        raise ConfigError(f"device={name}: the recipe trains on the CPU or on CUDA. Fix: device=cpu, cuda or auto.")
    if not torch.cuda.is_available():
        raise ConfigError(
            f"device={name}: this machine or torch build has no CUDA (torch {torch.__version__}, "
            "torch.cuda.is_available() is False). Fix: device=cpu or device=auto, or install a CUDA build "
            "of torch (README, 'On a GPU')."
        )
    if device.index is not None and device.index >= torch.cuda.device_count():
        raise ConfigError(
            f"device={name}: this machine has {torch.cuda.device_count()} CUDA device(s). "
            f"Fix: device=cuda:0 .. cuda:{torch.cuda.device_count() - 1}."
        )
    return device


def built_on(device: torch.device, build: Callable[[], ModuleT]) -> ModuleT:
    """``build()``'s module, initialised on the CPU and moved to ``device``: a seed gives the same
    weights on every device, whatever torch's default device is."""
    with torch.device(HOST):
        module = build()
    return module.to(device)


@contextlib.contextmanager
def building_on(device: torch.device) -> Iterator[None]:
    """Build an agent (or make its switch) here: what a third-party constructor creates without naming a
    device (TorchRL's value estimators' ``gamma``, say) lands on ``device``. This project's own modules
    name their device (:func:`built_on`, the losses' tensors on their networks' device); the updates run
    outside this context and create nothing on torch's default device (``tests/train/test_device.py``)."""
    with torch.device(device):
        yield


def to_device(tensordict: TensorDictBase, device: torch.device) -> TensorDictBase:
    """``tensordict`` (on the host) on ``device``; the one place that pins memory.

    To CUDA: through pinned memory, asynchronously (the copy is ordered before any kernel that
    reads it on the current stream). To the CPU: ``tensordict`` itself.
    """
    if device.type == "cuda":
        return tensordict.pin_memory().to(device, non_blocking=True)
    return tensordict.to(device)


def to_host(tensordict: TensorDictBase) -> TensorDictBase:
    """``tensordict`` on the CPU (a blocking copy: the env reads the action at once); itself if there."""
    return tensordict.to(HOST)


class OnDevice(TensorDictModuleBase):
    """``policy`` (on ``device``) acting on host tensordicts: the env's entries cross to the device once,
    the policy's outputs come back once, written into the host tensordict as ``policy`` writes its own.

    Args:
        policy: a TensorDict module on ``device`` (its ``in_keys`` are what crosses).
        device: the learner's device.
    """

    def __init__(self, policy: TensorDictModuleBase, device: torch.device):
        super().__init__()
        self.policy, self.device = policy, device
        self.in_keys, self.out_keys = policy.in_keys, policy.out_keys

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        inputs = to_device(tensordict.select(*self.in_keys, strict=False), self.device)
        outputs = self.policy(inputs).exclude(*self.in_keys)
        return tensordict.update(to_host(outputs))


def on_device(policy: TensorDictModuleBase, device: torch.device) -> TensorDictModuleBase:
    """``policy`` as the envs call it: itself on the CPU, else :class:`OnDevice`."""
    return policy if device == HOST else OnDevice(policy, device)
