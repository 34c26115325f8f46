"""Learners: a loss module, its optimiser and its target updates, behind one ``update`` call.

Every algorithm the recipes run is an ``Agent``: ``update(batch)`` does one gradient step
and returns detached metrics, ``policy`` acts in the env, ``start_finetuning()`` is the
switch from the offline to the online phase, and ``state_modules``/``state_optimizers``
name what a checkpoint must hold. ESR-O2O's learner is :mod:`torchrl_esr.train.esr_agent`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.objectives import LossModule
from torchrl.objectives.utils import TargetNetUpdater

from torchrl_esr.config.schema import AlgoConfig, NetworkConfig
from torchrl_esr.train.device import HOST


class Agent(Protocol):
    """What the training loop needs from an algorithm."""

    name: str
    policy: TensorDictModuleBase
    pretrains: bool  # False: no offline phase (SAC from scratch)
    warmup_policy: TensorDictModuleBase  # collects a warm-up's frames: the policy as pre-training left it

    def update(self, batch: TensorDictBase, *, diagnostics: bool = True) -> TensorDictBase | None: ...

    def start_finetuning(self) -> None: ...

    def prepare_buffers(self, offline_data, offline_buffer, finetune_buffer) -> tuple: ...

    def state_modules(self) -> dict[str, nn.Module]: ...

    def state_optimizers(self) -> dict[str, torch.optim.Optimizer]: ...


@dataclass(frozen=True)
class AgentSpec:
    """What every agent builder takes besides its ``algo`` section: the networks' widths, the env's sizes, and
    how and where to build.

    :func:`~torchrl_esr.train.builders.make_agent` makes it once, from the settings and the task pair; a
    builder is ``(algo, spec) -> Agent`` (:mod:`torchrl_esr.train.registry`), so an argument that every
    builder needs is one field here.

    Attributes:
        network: the ``network`` section (the widths of the actor, critics, successor features and Q heads).
        obs_dim, action_dim: the sizes of the env's observation and action.
        compile: ``torch.compile`` the learner's gradient step (the ``compile`` setting).
        device: where the networks, losses and targets live (:mod:`torchrl_esr.train.device`).
    """

    network: NetworkConfig
    obs_dim: int
    action_dim: int
    compile: bool = False
    device: torch.device = HOST


def total_loss(metrics: TensorDictBase, *, ignore: tuple[str, ...] = ()) -> torch.Tensor:
    """The sum of a loss output's ``loss_*`` entries, but those in ``ignore``."""
    return sum(value for key, value in metrics.items() if key.startswith("loss_") and key not in ignore)


def descend(loss: torch.Tensor, *optimizers: torch.optim.Optimizer) -> None:
    """One gradient step: clear the optimisers' gradients, back-propagate ``loss``, step them."""
    for optimizer in optimizers:
        optimizer.zero_grad(set_to_none=True)
    loss.backward()
    for optimizer in optimizers:
        optimizer.step()


def trainable_parameters(module: nn.Module) -> list[nn.Parameter]:
    """The parameters that still take gradients (frozen ones get no optimiser state)."""
    return [p for p in module.parameters() if p.requires_grad]


def adam(parameters: list[nn.Parameter], lr: float) -> torch.optim.Adam:
    """Adam as every learner here uses it: one fused kernel over all parameters where the device has one.

    The fused step reads no step count on the host (single-tensor Adam makes a host sync per parameter)
    and is one call instead of a dozen per parameter; its numbers agree with the single-tensor Adam to
    rounding (tests/train/test_agent_update.py). On CUDA it is also ``capturable`` (its state on the
    device, safe inside a CUDA graph: ``docs/speed.md``, "Devices"); a CPU Adam cannot be.
    """
    capturable = bool(parameters) and parameters[0].is_cuda
    return torch.optim.Adam(parameters, lr=lr, fused=bool(parameters), capturable=capturable)


class PolyakTargets(TargetNetUpdater):
    """``target <- target + w (source - target)`` for a loss's ``target_*_params``, as one foreach lerp.

    A :class:`~torchrl.objectives.utils.TargetNetUpdater` with the numbers of
    ``torchrl.objectives.SoftUpdate(loss, tau=tau)`` (the same weight ``1 - (1 - tau)``, the same lerp),
    in one call instead of one per parameter. Its constructor tells the loss that its targets have an
    updater and finds the ``target_*_params``/``*_params`` pairs, as SoftUpdate's does; unlike
    SoftUpdate's, :meth:`init_` copies no source onto its target, so a loss built at the switch keeps
    the targets carried over into it (PEX, PROTO). Sources that take no gradient (ESR's frozen psi
    online) are left out: their targets already equal them. Call :meth:`refresh` after freezing or
    unfreezing parameters.
    """

    def __init__(self, loss: LossModule, tau: float):
        self.weight = 1 - (1 - tau)  # SoftUpdate's eps = 1 - tau, lerp weight 1 - eps
        super().__init__(loss)

    def init_(self) -> None:
        """Pair the targets with their sources (called by the constructor)."""
        self.refresh()
        self.initialized = True

    def refresh(self) -> None:
        """Re-read which targets follow a trainable source."""
        self.targets, self.sources = [], []
        for name, target_params in self.loss_module.named_children():
            if not (name.startswith("target_") and name.endswith("_params")):
                continue
            source_params = getattr(self.loss_module, name[len("target_") :])
            for key, source in source_params.items(True, True):
                if source.requires_grad:
                    self.sources.append(source.data)
                    self.targets.append(target_params.get(key).data)

    @torch.no_grad()
    def step(self) -> None:
        """Move every target towards its source."""
        if self.targets:
            torch._foreach_lerp_(self.targets, self.sources, self.weight)


class LossAgent:
    """One ``LossModule`` trained by one Adam over all its trainable parameters.

    The ``loss_*`` terms of TorchRL losses touch disjoint parameters, so one Adam on their
    sum is exactly one Adam per network. Targets follow by :class:`PolyakTargets` after each step.

    Args:
        loss: the loss module (its value estimator already made).
        policy: the module that acts in the env.
        lr: Adam learning rate.
        tau: Polyak rate of the targets (``None``: the loss has none).
        compile: wrap the gradient step in ``torch.compile``.
    """

    name = "loss"
    pretrains = AlgoConfig.pretrains  # the schema's, which the start-up checks read (a method pre-trains)

    def __init__(
        self, loss: LossModule, policy: TensorDictModuleBase, *, lr: float, tau: float | None, compile: bool = False
    ):
        self.loss = loss
        self.policy = policy
        self.lr = lr
        self.tau = tau
        self.target_updater = PolyakTargets(loss, tau) if tau is not None else None
        self.optimizer = adam(trainable_parameters(loss), lr)
        self._step = torch.compile(self._gradient_step) if compile else self._gradient_step

    ignored_losses: tuple[str, ...] = ()  # ``loss_*`` outputs reported but not trained

    def _gradient_step(self, batch: TensorDictBase) -> TensorDictBase:
        metrics = self.loss(batch)
        descend(total_loss(metrics, ignore=self.ignored_losses), self.optimizer)
        return metrics.detach()

    def update(self, batch: TensorDictBase, *, diagnostics: bool = True) -> TensorDictBase | None:
        """One gradient step and the target update; the detached loss output (this learner computes it anyway)."""
        metrics = self._step(batch)
        if self.target_updater is not None:
            self.target_updater.step()
        return metrics

    @property
    def warmup_policy(self) -> TensorDictModuleBase:
        """The policy that collects a warm-up's frames (``finetune.warmup_frames``): the one pre-training
        left, which is ``policy`` for a method that keeps acting with its actor."""
        return self.policy

    def start_finetuning(self) -> None:
        """Default switch: keep training everything with a fresh optimiser."""
        self.optimizer = adam(trainable_parameters(self.loss), self.lr)
        if self.target_updater is not None:
            self.target_updater.refresh()

    def prepare_buffers(self, offline_data, offline_buffer, finetune_buffer) -> tuple:
        """The (offline, fine-tuning) buffers this agent samples from; default: the recipe's, unchanged.

        A method whose batches need more than the stored transitions (Cal-QL's Monte-Carlo
        returns, Off2On's prioritised balanced replay) wraps them here; ``offline_data`` is
        the normalised :class:`~torchrl_esr.data.OfflineDataset` both were built from.
        """
        return offline_buffer, finetune_buffer

    def state_modules(self) -> dict[str, nn.Module]:
        return {"loss": self.loss}

    def state_optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"optimizer": self.optimizer}


def as_metrics(values: TensorDictBase) -> dict[str, float]:
    """Scalar entries of a loss output as plain floats (for loggers and progress bars)."""
    return {key: float(value) for key, value in values.items() if value.numel() == 1}


__all__ = [
    "Agent",
    "AgentSpec",
    "LossAgent",
    "PolyakTargets",
    "adam",
    "as_metrics",
    "descend",
    "total_loss",
    "trainable_parameters",
]
