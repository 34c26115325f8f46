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
from tensordict import TensorDict, TensorDictBase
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

    ignored_losses: tuple[str, ...] = ()  # ``loss_*`` outputs reported but not trained

    def _gradient_step(self, batch: TensorDictBase) -> TensorDictBase:
        metrics = self.loss(batch)
        descend(total_loss(metrics, ignore=self.ignored_losses), self.optimizer)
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

    Args:
        networks: from :func:`~torchrl_esr.modules.make_esr_networks` (its structure sets the
            loss's ``head_inputs``).
        sequential_updates: one gradient step per network in the order psi, Q heads, actor and
            temperature, each loss computed after the previous step (the authors' released code,
            ``docs/method.md`` section 2b); ``False``: one step on the sum of the losses.
        carry_optimizer_state: keep the optimiser (and its Adam moments) at the switch instead of
            a fresh one; frozen psi has no gradient, so the optimiser leaves it alone.
        reset_alpha: at the switch, set alpha back to its initial value (``docs/method.md`` section 2.9).
        reinit_actor, reinit_qvalue: at the switch, re-initialise the actor and/or the Q heads (and
            their targets) while psi keeps its pre-trained weights (``docs/method.md`` section 2.9).
            A carried optimiser drops the state of whatever was reset.
        finetune_sr: keep training psi online, on the new experience, instead of freezing it at the
            switch. The paper fixes psi (Algorithm 2) and names training it online as future work
            (Sec. 7); here it is a diagnostic of what the frozen psi costs (``docs/method.md`` section 2.10).
        **loss_kwargs: :class:`~torchrl_esr.objectives.ESRLoss` options; with ``optimism_beta`` > 0 the
            actor turns optimistic at the switch, and every online update advances beta's schedule.
    """

    name = "esr"

    def __init__(
        self,
        networks: ESRNetworks,
        *,
        lr: float,
        tau: float,
        gamma: float,
        compile: bool = False,
        sequential_updates: bool = False,
        carry_optimizer_state: bool = False,
        reset_alpha: bool = False,
        reinit_actor: bool = False,
        reinit_qvalue: bool = False,
        finetune_sr: bool = False,
        **loss_kwargs,
    ):
        loss_kwargs.setdefault("head_inputs", networks.head_inputs)
        loss = ESRLoss(
            networks.actor, networks.successor_features, networks.qvalue, feature=networks.feature, **loss_kwargs
        )
        loss.make_value_estimator(gamma=gamma)
        self.sequential_updates = sequential_updates
        self.carry_optimizer_state = carry_optimizer_state
        self.reset_alpha = reset_alpha
        self.reinit_actor, self.reinit_qvalue = reinit_actor, reinit_qvalue
        self.finetune_sr = finetune_sr
        super().__init__(loss, networks.actor, lr=lr, tau=tau, compile=compile)
        self.networks = networks

    def _descend(self, value: torch.Tensor) -> None:
        descend(value, self.optimizer)  # parameters without a gradient are left alone by Adam

    def _gradient_step(self, batch: TensorDictBase) -> TensorDictBase:
        if not self.sequential_updates:
            return super()._gradient_step(batch)
        loss = self.loss
        metrics = {"loss_sr": torch.zeros(()), "sr_error": torch.zeros(())}
        if not loss.sr_frozen:
            loss_sr, sr_meta = loss.sr_loss(batch)
            self._descend(loss_sr)
            metrics.update(loss_sr=loss_sr.detach(), sr_error=sr_meta["sr_error"])
        loss_qvalue, q_meta = loss.qvalue_loss(batch)
        self._descend(loss_qvalue)
        alpha = loss.alpha
        loss_actor, actor_meta = loss.actor_loss(batch)
        loss_alpha = loss.alpha_loss(actor_meta["log_prob"]).mean()
        self._descend(loss_actor + loss_alpha)
        q = q_meta["q"]  # [n, (m,) B]
        metrics.update(
            loss_qvalue=loss_qvalue.detach(),
            loss_actor=loss_actor.detach(),
            loss_alpha=loss_alpha.detach(),
            alpha=alpha,
            entropy=-actor_meta["log_prob"].mean(),
            q_mean=q.mean(),
            q_std=q.std(0).mean() if q.shape[0] > 1 else torch.zeros(()),
            q_target_mean=q_meta["target_q"].mean(),
        )
        return TensorDict(metrics, batch_size=[])

    def update(self, batch: TensorDictBase) -> TensorDictBase:
        metrics = super().update(batch)
        if self.loss.optimistic:
            self.loss.optimism_step.add_(1)  # t of beta_t, saved with the loss's state dict
        return metrics

    def start_finetuning(self) -> None:
        """Freeze psi (unless ``finetune_sr``) and switch the behaviour-cloning term off: the paper adds
        BC to the AntMaze actor for pre-training on the dataset, and the authors' released code trains
        online without it. Then the exploration options of ``docs/method.md`` section 2.9, those that are on."""
        loss = self.loss
        if not self.finetune_sr:
            loss.freeze_successor_features()
        loss.bc_coef = 0.0
        reset = loss.reinitialize(actor=self.reinit_actor, qvalue=self.reinit_qvalue)
        if self.reset_alpha:
            loss.reset_temperature()
            reset.append(loss.log_alpha)
        loss.optimistic = bool(loss.optimism_beta)
        if not self.carry_optimizer_state:
            super().start_finetuning()
        for parameter in reset:
            self.optimizer.state.pop(parameter, None)  # a carried optimiser forgets what was reset


def build_esr_agent(algo: Mapping, network: Mapping, obs_dim: int, action_dim: int, *, compile: bool) -> ESRAgent:
    """The ESR-O2O learner of ``algo`` (``algo/esr*.yaml``) with ``network``'s widths.

    ``algo.head_layers`` (``null``: ``network.head_cells`` as given) gives the Q heads that many
    hidden layers, each as wide as ``network.head_cells[0]`` (``esr_author``: 2, the released
    code's two 256-wide layers at paper scale). ``algo.target_entropy: auto_half`` is ``-|A|/2``
    (the paper's, after RLPD), ``auto`` TorchRL's ``-|A|``. The exploration options of
    ``docs/method.md`` section 2.9 (``reset_alpha``, ``reinit_actor``, ``reinit_qvalue``,
    ``optimism_beta``, ``optimism_updates``) are off in ``algo/esr.yaml`` and on in the variants
    that set them.
    """
    head_cells = network["head_cells"]
    if algo["head_layers"] is not None:
        head_cells = [head_cells[0]] * algo["head_layers"]
    target_entropy = algo["target_entropy"]
    networks = make_esr_networks(
        *specs_from_dims(obs_dim, action_dim),
        num_members=algo["num_members"],
        ensemble=algo["ensemble"],
        head=algo["head"],
        feature=algo["feature"],
        sf_cells=network["sf_cells"],
        head_cells=head_cells,
        actor_cells=network["actor_cells"],
        sf_layer_norm=algo["sf_layer_norm"],
    )
    return ESRAgent(
        networks,
        lr=algo["lr"],
        tau=algo["tau"],
        gamma=algo["gamma"],
        compile=compile,
        sequential_updates=algo["sequential_updates"],
        carry_optimizer_state=algo["carry_optimizer_state"],
        target=algo["target"],
        next_features_for_q=algo["next_features_for_q"],
        term_reduction=algo["term_reduction"],
        backup_entropy=algo["backup_entropy"],
        sr_grad_from_q=algo["sr_grad_from_q"],
        bc_coef=algo["bc_coef"],
        alpha_init=algo["alpha_init"],
        fixed_alpha=algo["fixed_alpha"],
        target_entropy="auto" if target_entropy == "auto_half" else target_entropy,
        target_entropy_scale=0.5 if target_entropy == "auto_half" else 1.0,
        reset_alpha=algo["reset_alpha"],
        reinit_actor=algo["reinit_actor"],
        reinit_qvalue=algo["reinit_qvalue"],
        finetune_sr=algo["finetune_sr"],
        optimism_beta=algo["optimism_beta"],
        optimism_updates=algo["optimism_updates"],
    )


def as_metrics(values: TensorDictBase) -> dict[str, float]:
    """Scalar entries of a loss output as plain floats (for loggers and progress bars)."""
    return {key: float(value) for key, value in values.items() if value.numel() == 1}


__all__ = ["Agent", "ESRAgent", "LossAgent", "as_metrics", "build_esr_agent", "trainable_parameters"]
