"""Learners: a loss module, its optimiser and its target updates, behind one ``update`` call.

Every algorithm the recipes run is an ``Agent``: ``update(batch)`` does one gradient step
and returns detached metrics, ``policy`` acts in the env, ``start_finetuning()`` is the
switch from the offline to the online phase, and ``state_modules``/``state_optimizers``
name what a checkpoint must hold.
"""

from __future__ import annotations

from typing import Protocol

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.objectives import LossModule
from torchrl.objectives.utils import TargetNetUpdater

from torchrl_esr.config.schema import AlgoConfig, ESRConfig, NetworkConfig
from torchrl_esr.modules import ESRNetworks, make_esr_networks, specs_from_dims
from torchrl_esr.objectives import ESRLoss, ESRVariant, OptimisticESRLoss
from torchrl_esr.objectives.esr_keys import esr_diagnostics
from torchrl_esr.objectives.esr_pex import ESRPEXPolicy, PolicyExpansionESRLoss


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


class ESRAgent(LossAgent):
    """ESR-O2O: :class:`~torchrl_esr.objectives.ESRLoss` on an ensemble of successor features.

    Algorithm 1 is :meth:`update` (one gradient step on the summed losses, or its compiled twin, then the
    targets); Algorithm 2 is :meth:`start_finetuning` (psi frozen, the optimiser rebuilt over the Q heads,
    actor and temperature only, so psi gets neither gradients nor optimiser state), then the same
    :meth:`update`. Variants the project screened are subclasses that :func:`esr_agent_class` picks
    from the settings, through the hooks :meth:`on_switch` and :meth:`after_update` (the optimistic actor,
    :class:`OptimisticESRAgent`) or around the switch (the policy set, :class:`ESRPEXAgent`).

    Args:
        networks: from :func:`~torchrl_esr.modules.make_esr_networks` (its structure sets the
            loss's ``variant.head_inputs``).
        lr, tau, gamma: Adam's learning rate, the targets' Polyak rate, the discount.
        compile: ``torch.compile`` the loss terms and their backward in both phases (``docs/speed.md``;
            on CUDA as CUDA graphs). A compiled update draws the eager one's random numbers and equals
            it to rounding; each phase compiles once, on its first update.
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
        **loss_kwargs: :class:`~torchrl_esr.objectives.ESRLoss` options, and the fields of its
            :class:`~torchrl_esr.objectives.ESRVariant` (``target``, ``next_features_for_q``,
            ``term_reduction``) given flat.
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
        readings = {
            key: loss_kwargs.pop(key)
            for key in ("target", "next_features_for_q", "term_reduction")
            if key in loss_kwargs
        }
        loss_kwargs["variant"] = ESRVariant(head_inputs=networks.head_inputs, **readings)
        # psi, its optimiser state and loss_sr stand apart (frozen at the switch), and L_alpha is
        # -alpha (log pi + H), this project's learner's form (docs/method.md section 2.12)
        loss_kwargs.update(sr_in_critic=False, alpha_loss_form="alpha")
        loss = self._make_loss(networks, loss_kwargs)
        loss.make_value_estimator(gamma=gamma)
        self.sequential_updates = sequential_updates
        self.carry_optimizer_state = carry_optimizer_state
        self.reset_alpha = reset_alpha
        self.reinit_actor, self.reinit_qvalue = reinit_actor, reinit_qvalue
        self.finetune_sr = finetune_sr
        super().__init__(loss, networks.actor, lr=lr, tau=tau)
        self._terms = self._compiled_terms() if compile else self._loss_terms
        self.networks = networks

    loss_class: type[ESRLoss] = ESRLoss  # a variant's subclass of ESRLoss, in a subclass of this agent

    def _loss_options(self) -> dict:
        """Keyword arguments of :attr:`loss_class` beyond :class:`ESRLoss`'s (a variant's own)."""
        return {}

    def _make_loss(self, networks: ESRNetworks, loss_kwargs: dict) -> ESRLoss:
        """The loss on ``networks``."""
        return self.loss_class(
            networks.actor,
            networks.successor_features,
            networks.qvalue,
            feature=networks.feature,
            **loss_kwargs,
            **self._loss_options(),
        )

    def _descend(self, value: torch.Tensor) -> None:
        descend(value, self.optimizer)  # parameters without a gradient are left alone by Adam

    def _compiled_terms(self):
        """:meth:`_loss_terms` under ``torch.compile``; on CUDA its forward and backward graphs are
        replayed as CUDA graphs (``mode="reduce-overhead"``, ``docs/speed.md``)."""
        cuda = next(self.loss.parameters()).is_cuda
        return torch.compile(self._loss_terms, mode="reduce-overhead" if cuda else None)

    def _loss_terms(self, batch: TensorDictBase, noise: torch.Tensor | None, diagnostics: bool) -> dict:
        """The loss's terms and their sum (``"total"``): the part of the update that ``compile`` compiles."""
        values = self.loss.terms(batch, noise=noise, diagnostics=diagnostics)
        return {**values, "total": total_loss(values)}

    def _gradient_step(self, batch: TensorDictBase, diagnostics: bool = True) -> TensorDictBase | None:
        if self.sequential_updates:
            return self._sequential_step(batch)
        noise = self.loss.action_noise(batch)  # drawn eagerly: a compiled step draws eager's numbers
        values = self._terms(batch, noise, diagnostics)
        self._descend(values.pop("total"))
        return TensorDict(values, batch_size=[]).detach() if diagnostics else None

    def _sequential_step(self, batch: TensorDictBase) -> TensorDictBase:
        loss = self.loss
        loss_sr = sr_error = torch.zeros((), device=loss.log_alpha.device)
        if not loss.sr_frozen:
            loss_sr, sr_meta = loss.sr_loss(batch)
            self._descend(loss_sr)
            sr_error = sr_meta["sr_error"]
        loss_qvalue, q_meta = loss.qvalue_loss(batch)
        self._descend(loss_qvalue)
        alpha = loss.alpha
        loss_actor, actor_meta = loss.actor_loss(batch)
        loss_alpha = loss.alpha_loss(actor_meta["log_prob"]).mean()
        self._descend(loss_actor + loss_alpha)
        metrics = {
            "loss_sr": loss_sr.detach(),
            "loss_qvalue": loss_qvalue.detach(),
            "loss_actor": loss_actor.detach(),
            "loss_alpha": loss_alpha.detach(),
            **esr_diagnostics(alpha, actor_meta["log_prob"], q_meta["q"], q_meta["target_q"], sr_error),
        }
        return TensorDict(metrics, batch_size=[])

    def update(self, batch: TensorDictBase, *, diagnostics: bool = True) -> TensorDictBase | None:
        """One gradient step (the sum of the losses, or psi, Q, actor in turn) and the target update.

        Returns the detached losses and diagnostics, or ``None`` without ``diagnostics`` (the hot
        path: the loss then computes no diagnostics, and nothing is read back).
        """
        metrics = self._gradient_step(batch, diagnostics)
        self.target_updater.step()
        self.after_update()
        return metrics

    def after_update(self) -> None:
        """Hook: a variant's step after every update and its target update (the paper's method has none)."""

    def on_switch(self) -> None:
        """Hook: a variant's part of the switch, after psi is frozen and before the optimiser is rebuilt."""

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
        self.on_switch()
        if not self.carry_optimizer_state:
            super().start_finetuning()
        self.target_updater.refresh()  # a frozen psi's targets stay equal to it
        for parameter in reset:
            self.optimizer.state.pop(parameter, None)  # a carried optimiser forgets what was reset


class OptimisticESRAgent(ESRAgent):
    """ESR-O2O whose actor turns optimistic at the switch (:class:`~torchrl_esr.objectives.OptimisticESRLoss`,
    ``docs/method.md`` section 2.9), every online update advancing beta's schedule.

    Args:
        optimism_beta: ``beta_0`` (> 0).
        optimism_updates: online updates over which beta anneals to 0 (``None``: constant).
        **kwargs: :class:`ESRAgent`'s.
    """

    def __init__(self, networks: ESRNetworks, *, optimism_beta: float, optimism_updates: int | None = None, **kwargs):
        self.optimism = {"optimism_beta": optimism_beta, "optimism_updates": optimism_updates}
        super().__init__(networks, **kwargs)

    loss_class = OptimisticESRLoss

    def _loss_options(self) -> dict:
        return self.optimism

    def on_switch(self) -> None:
        self.loss.start_optimism()

    def after_update(self) -> None:
        if self.loss.optimistic:
            self.loss.advance()  # t of beta_t, saved with the loss's state dict


class ESRPEXAgent(ESRAgent):
    """ESR-O2O with policy expansion (``docs/method.md`` section 2.11): at the switch the pre-trained actor
    is frozen as pi_0 and the loss's actor, trained by ESR's actor loss, is pi_1 (fresh with
    ``reinit_actor``, else a copy of pi_0); the agent acts, and the TD targets draw a', with the policy set
    {pi_0, pi_1} (:class:`~torchrl_esr.objectives.esr_pex.ESRPEXPolicy`). psi is frozen and the Q heads
    kept (or re-initialised with ``reinit_qvalue``) as in :class:`ESRAgent`; a warm-up collects with pi_0.

    Args:
        inv_temperature: PEX's softmax inverse temperature of the choice.
        **kwargs: :class:`ESRAgent`'s.
    """

    name = "esr_pex"

    def __init__(self, networks: ESRNetworks, *, inv_temperature: float, **kwargs):
        self.inv_temperature = inv_temperature
        super().__init__(networks, **kwargs)

    loss_class = PolicyExpansionESRLoss

    def _loss_options(self) -> dict:
        return {"inv_temperature": self.inv_temperature}

    @property
    def warmup_policy(self) -> TensorDictModuleBase:
        """pi_0, the frozen pre-trained actor (before the switch: the actor)."""
        return self.loss.offline_actor if self.loss.expanded else self.policy

    def start_finetuning(self) -> None:
        """Freeze the actor as pi_0, then ESR's switch (which may re-initialise the actor, now pi_1), then act
        with the policy set."""
        self.loss.expand()
        super().start_finetuning()
        self.policy = ESRPEXPolicy(self.loss)


def build_esr_agent(
    algo: ESRConfig,
    network: NetworkConfig,
    obs_dim: int,
    action_dim: int,
    *,
    compile: bool,
    device: torch.device | str = "cpu",
) -> ESRAgent:
    """The ESR-O2O learner of ``algo`` (``algo/esr*.yaml``) with ``network``'s widths.

    ``algo.head_layers`` (``null``: ``network.head_cells`` as given) gives the Q heads that many
    hidden layers, each as wide as ``network.head_cells[0]`` (``esr_author``: 2, the released
    code's two 256-wide layers at paper scale). ``algo.target_entropy: auto_half`` is ``-|A|/2``
    (the paper's, after RLPD), ``auto`` TorchRL's ``-|A|``. The exploration options of
    ``docs/method.md`` section 2.9 (``reset_alpha``, ``reinit_actor``, ``reinit_qvalue``,
    ``optimism_beta``, ``optimism_updates``) are off in ``algo/esr.yaml`` and on in the variants
    that set them. The networks are built on ``device`` (initialised on the CPU: a seed gives the same
    weights anywhere), and the loss and optimiser with them.
    """
    head_cells = network.head_cells
    if algo.head_layers is not None:
        head_cells = [head_cells[0]] * algo.head_layers
    networks = make_esr_networks(
        *specs_from_dims(obs_dim, action_dim, device=device),
        num_members=algo.num_members,
        ensemble=algo.ensemble.value,
        head=algo.head.value,
        feature=algo.feature.value,
        sf_cells=network.sf_cells,
        head_cells=head_cells,
        actor_cells=network.actor_cells,
        sf_layer_norm=algo.sf_layer_norm,
        device=device,
    )
    auto_half = algo.target_entropy == "auto_half"
    agent_class, variant = esr_agent_class(algo)
    return agent_class(
        networks,
        **variant,
        lr=algo.lr,
        tau=algo.tau,
        gamma=algo.gamma,
        compile=compile,
        sequential_updates=algo.sequential_updates,
        carry_optimizer_state=algo.carry_optimizer_state,
        target=algo.target.value,
        next_features_for_q=algo.next_features_for_q.value,
        term_reduction=algo.term_reduction.value,
        backup_entropy=algo.backup_entropy,
        sr_grad_from_q=algo.sr_grad_from_q,
        bc_coef=algo.bc_coef,
        alpha_init=algo.alpha_init,
        fixed_alpha=algo.fixed_alpha,
        target_entropy="auto" if auto_half else algo.target_entropy,
        target_entropy_scale=0.5 if auto_half else 1.0,
        reset_alpha=algo.reset_alpha,
        reinit_actor=algo.reinit_actor,
        reinit_qvalue=algo.reinit_qvalue,
        finetune_sr=algo.finetune_sr,
    )


def esr_agent_class(algo: ESRConfig) -> tuple[type[ESRAgent], dict]:
    """The :class:`ESRAgent` (sub)class ``algo`` names and that class's own arguments: the policy set with
    ``policy_expansion``, the optimistic actor with ``optimism_beta`` > 0, else the paper's method."""
    if algo.policy_expansion and algo.optimism_beta:
        raise ValueError(
            "algo.policy_expansion and algo.optimism_beta > 0 are two choices of the online actor; pick one."
        )
    if algo.policy_expansion:
        return ESRPEXAgent, {"inv_temperature": algo.expansion_inv_temperature}
    if algo.optimism_beta:  # > 0: the screened optimistic actor (docs/method.md section 2.9)
        return OptimisticESRAgent, {"optimism_beta": algo.optimism_beta, "optimism_updates": algo.optimism_updates}
    return ESRAgent, {}


def as_metrics(values: TensorDictBase) -> dict[str, float]:
    """Scalar entries of a loss output as plain floats (for loggers and progress bars)."""
    return {key: float(value) for key, value in values.items() if value.numel() == 1}


__all__ = [
    "Agent",
    "ESRAgent",
    "ESRPEXAgent",
    "LossAgent",
    "OptimisticESRAgent",
    "as_metrics",
    "build_esr_agent",
    "esr_agent_class",
    "trainable_parameters",
]
