"""Learners: a loss module, its optimiser and its target updates, behind one ``update`` call.

Every algorithm the recipes run is an ``Agent``: ``update(batch)`` does one gradient step
and returns detached metrics, ``policy`` acts in the env, ``start_finetuning()`` is the
switch from the offline to the online phase, and ``state_modules``/``state_optimizers``
name what a checkpoint must hold.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.objectives import LossModule, SoftUpdate

from torchrl_esr.modules import ESRNetworks, make_esr_networks, specs_from_dims
from torchrl_esr.objectives import ESRLoss


class Agent(Protocol):
    """What the training loop needs from an algorithm."""

    name: str
    policy: TensorDictModuleBase
    pretrains: bool  # False: no offline phase (SAC from scratch)

    def update(self, batch: TensorDictBase) -> TensorDictBase: ...

    def start_finetuning(self) -> None: ...

    def prepare_buffers(self, offline_data, offline_buffer, finetune_buffer) -> tuple: ...

    def state_modules(self) -> dict[str, nn.Module]: ...

    def state_optimizers(self) -> dict[str, torch.optim.Optimizer]: ...


def trainable_parameters(module: nn.Module) -> list[nn.Parameter]:
    """The parameters that still take gradients (frozen ones get no optimiser state)."""
    return [p for p in module.parameters() if p.requires_grad]


class LossAgent:
    """One ``LossModule`` trained by one Adam over all its trainable parameters.

    The ``loss_*`` terms of TorchRL losses touch disjoint parameters, so one Adam on their
    sum is exactly one Adam per network. Targets follow by ``SoftUpdate`` after each step.

    Args:
        loss: the loss module (its value estimator already made).
        policy: the module that acts in the env.
        lr: Adam learning rate.
        tau: Polyak rate of the targets (``None``: the loss has none).
        compile: wrap the gradient step in ``torch.compile``.
    """

    name = "loss"
    pretrains = True

    def __init__(
        self, loss: LossModule, policy: TensorDictModuleBase, *, lr: float, tau: float | None, compile: bool = False
    ):
        self.loss = loss
        self.policy = policy
        self.lr = lr
        self.target_updater = SoftUpdate(loss, tau=tau) if tau is not None else None
        self.optimizer = torch.optim.Adam(trainable_parameters(loss), lr=lr)
        self._step = torch.compile(self._gradient_step) if compile else self._gradient_step

    def _gradient_step(self, batch: TensorDictBase) -> TensorDictBase:
        metrics = self.loss(batch)
        total = sum(value for key, value in metrics.items() if key.startswith("loss_"))
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        self.optimizer.step()
        return metrics.detach()

    def update(self, batch: TensorDictBase) -> TensorDictBase:
        metrics = self._step(batch)
        if self.target_updater is not None:
            self.target_updater.step()
        return metrics

    def start_finetuning(self) -> None:
        """Default switch: keep training everything with a fresh optimiser."""
        self.optimizer = torch.optim.Adam(trainable_parameters(self.loss), lr=self.lr)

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


class ESRAgent(LossAgent):
    """ESR-O2O: :class:`~torchrl_esr.objectives.ESRLoss` on an ensemble of successor features.

    At the switch (Algorithm 2) psi is frozen and the optimiser is rebuilt over the Q heads,
    actor and temperature only, so psi gets neither gradients nor optimiser state.
    """

    name = "esr"

    def __init__(
        self, networks: ESRNetworks, *, lr: float, tau: float, gamma: float, compile: bool = False, **loss_kwargs
    ):
        loss = ESRLoss(
            networks.actor, networks.successor_features, networks.qvalue, feature=networks.feature, **loss_kwargs
        )
        loss.make_value_estimator(gamma=gamma)
        super().__init__(loss, networks.actor, lr=lr, tau=tau, compile=compile)
        self.networks = networks

    def start_finetuning(self) -> None:
        self.loss.freeze_successor_features()
        super().start_finetuning()


def build_esr_agent(algo: Mapping, network: Mapping, obs_dim: int, action_dim: int, *, compile: bool) -> ESRAgent:
    """The ESR-O2O learner of ``algo`` (``algo/esr*.yaml``) with ``network``'s widths."""
    networks = make_esr_networks(
        *specs_from_dims(obs_dim, action_dim),
        num_members=algo["num_members"],
        ensemble=algo["ensemble"],
        head=algo["head"],
        feature=algo["feature"],
        sf_cells=network["sf_cells"],
        head_cells=network["head_cells"],
        actor_cells=network["actor_cells"],
    )
    return ESRAgent(
        networks,
        lr=algo["lr"],
        tau=algo["tau"],
        gamma=algo["gamma"],
        compile=compile,
        target=algo["target"],
        backup_entropy=algo["backup_entropy"],
        sr_grad_from_q=algo["sr_grad_from_q"],
        bc_coef=algo["bc_coef"],
        alpha_init=algo["alpha_init"],
        fixed_alpha=algo["fixed_alpha"],
        target_entropy=algo["target_entropy"],
    )


def as_metrics(values: TensorDictBase) -> dict[str, float]:
    """Scalar entries of a loss output as plain floats (for loggers and progress bars)."""
    return {key: float(value) for key, value in values.items() if value.numel() == 1}


__all__ = ["Agent", "ESRAgent", "LossAgent", "as_metrics", "build_esr_agent", "trainable_parameters"]
