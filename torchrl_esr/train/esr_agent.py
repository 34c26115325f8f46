"""ESR-O2O's learner: :class:`ESRAgent`, the paper's Algorithms 1 and 2, and the variants the project screened.

The default path is the paper's: one gradient step on the summed losses (or its compiled twin) and the
switch of Algorithm 2. A variant is a subclass (the optimistic actor, the policy set, the authors' gradient
step) or a :class:`Switch` (what the switch keeps or resets), which :func:`esr_agent_class` picks from the
settings; :meth:`ESRAgent.from_settings` builds the learner an ``algo`` section names (``docs/method.md``
sections 2, 2b, 2.9-2.11).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from torchrl_esr.config.roles import Part, handed_to
from torchrl_esr.config.schema import ESRConfig
from torchrl_esr.modules import ESRNetworks, make_esr_networks, specs_from_dims
from torchrl_esr.objectives import ESRLoss, ESRVariant, OptimisticESRLoss
from torchrl_esr.objectives.esr_keys import esr_diagnostics
from torchrl_esr.objectives.esr_pex import ESRPEXPolicy, PolicyExpansionESRLoss
from torchrl_esr.train.agent import AgentSpec, LossAgent, adam, descend, total_loss, trainable_parameters


@dataclass(frozen=True)
class Switch:
    """Algorithm 2's switch as the paper has it: psi frozen, nothing reset, a fresh optimiser over what still learns."""

    def freeze(self, loss: ESRLoss) -> None:
        """Fix psi for fine-tuning (its targets set equal to it)."""
        loss.freeze_successor_features()

    def reset(self, loss: ESRLoss) -> list[nn.Parameter]:
        """Re-initialise what the method resets at the switch; returns the parameters reset (here: none)."""
        return []

    def optimizer(
        self, optimizer: torch.optim.Optimizer, loss: ESRLoss, lr: float, reset: list[nn.Parameter]
    ) -> torch.optim.Optimizer:
        """Fine-tuning's optimiser, from pre-training's ``optimizer``: a fresh Adam over the parameters that
        still take gradients (a frozen psi gets no state)."""
        return adam(trainable_parameters(loss), lr)


@dataclass(frozen=True)
class ExplorationSwitch(Switch):
    """The switch with the options the project screened (``docs/method.md`` sections 2.9 and 2.10); all off, it is
    :class:`Switch`. Its fields are the ``algo`` settings of the same names.

    Attributes:
        reinit_actor, reinit_qvalue: re-initialise the actor and/or the Q heads (and their targets) while psi
            keeps its pre-trained weights (``esr_plus``; ``esr_pex``'s fresh pi_1).
        reset_alpha: set alpha back to its initial value.
        carry_optimizer_state: keep pre-training's optimiser and its Adam moments (the authors' released code)
            instead of a fresh one; it forgets the state of whatever was reset, and leaves a frozen psi alone
            (no gradient).
        finetune_sr: keep training psi online, on the new experience, instead of freezing it. The paper fixes
            psi (Algorithm 2) and names training it online as future work (Sec. 7); here it is a diagnostic
            of what the frozen psi costs.
    """

    reinit_actor: bool = False
    reinit_qvalue: bool = False
    reset_alpha: bool = False
    carry_optimizer_state: bool = False
    finetune_sr: bool = False

    def freeze(self, loss: ESRLoss) -> None:
        if not self.finetune_sr:
            super().freeze(loss)

    def reset(self, loss: ESRLoss) -> list[nn.Parameter]:
        reset = loss.reinitialize(actor=self.reinit_actor, qvalue=self.reinit_qvalue)
        if self.reset_alpha:
            loss.reset_temperature()
            reset.append(loss.log_alpha)
        return reset

    def optimizer(
        self, optimizer: torch.optim.Optimizer, loss: ESRLoss, lr: float, reset: list[nn.Parameter]
    ) -> torch.optim.Optimizer:
        if not self.carry_optimizer_state:
            return super().optimizer(optimizer, loss, lr, reset)
        for parameter in reset:
            optimizer.state.pop(parameter, None)  # a carried optimiser forgets what was reset
        return optimizer


class ESRAgent(LossAgent):
    """ESR-O2O: :class:`~torchrl_esr.objectives.ESRLoss` on an ensemble of successor features.

    Algorithm 1 is :meth:`update`: one gradient step on the summed losses (or its compiled twin), then the
    targets. Algorithm 2 is :meth:`start_finetuning`: psi frozen, the optimiser rebuilt over the Q heads,
    actor and temperature only (psi gets neither gradients nor optimiser state), then the same
    :meth:`update`. The variants the project screened are picked from the settings by
    :func:`esr_agent_class`: subclasses through the hooks :meth:`on_switch` and :meth:`after_update` (the
    optimistic actor, :class:`OptimisticESRAgent`), around the switch (the policy set, :class:`ESRPEXAgent`)
    or of the gradient step (the authors' ordering, :class:`SequentialUpdates`), and the ``switch``, which
    says what the switch keeps or resets (:class:`ExplorationSwitch`).

    Args:
        networks: from :func:`~torchrl_esr.modules.make_esr_networks`.
        lr, tau, gamma: Adam's learning rate, the targets' Polyak rate, the discount.
        compile: ``torch.compile`` the loss terms and their backward in both phases (``docs/speed.md``;
            on CUDA as CUDA graphs). A compiled update draws the eager one's random numbers and equals
            it to rounding; each phase compiles once, on its first update.
        switch: what the switch freezes, resets and fine-tunes with (``None``: Algorithm 2's, :class:`Switch`).
        **loss_options: :class:`~torchrl_esr.objectives.ESRLoss` options; ``variant`` defaults to the paper's
            reading on these networks' structure (``ESRVariant(head_inputs=networks.head_inputs)``).
    """

    name = "esr"
    fusable = True
    """its update is its loss terms on noise drawn first: a pack of seeds fuses it (``train/packing.py``)"""

    def __init__(
        self,
        networks: ESRNetworks,
        *,
        lr: float,
        tau: float,
        gamma: float,
        compile: bool = False,
        switch: Switch | None = None,
        **loss_options,
    ):
        loss = self._make_loss(networks, {"variant": ESRVariant(head_inputs=networks.head_inputs), **loss_options})
        loss.make_value_estimator(gamma=gamma)
        self.switch = Switch() if switch is None else switch
        super().__init__(loss, networks.actor, lr=lr, tau=tau)
        self._terms = self._compiled_terms() if compile else self.loss_terms
        self.networks = networks

    @classmethod
    def from_settings(cls, algo: ESRConfig, spec: AgentSpec) -> ESRAgent:
        """The learner ``algo`` (``algo/esr*.yaml``) names, :func:`esr_agent_class`'s, with ``spec.network``'s
        widths, on ``spec.device``.

        Each ``algo`` setting whose field hands it to a part of the learner
        (:class:`~torchrl_esr.config.roles.Part`) reaches it under its own name: the networks'
        (``num_members``, ``ensemble``, ...), the loss's options, :class:`~torchrl_esr.objectives.ESRVariant`'s
        fields and :class:`ExplorationSwitch`'s; a new one needs no line here. Read here: ``algo.head_layers``
        (``null``: ``network.head_cells`` as given) gives the Q heads that many hidden layers, each as wide as
        ``network.head_cells[0]`` (``esr_author``: 2, the released code's two 256-wide layers at paper scale);
        ``algo.target_entropy: auto_half`` is ``-|A|/2`` (the paper's, after RLPD), ``auto`` TorchRL's ``-|A|``.
        """
        network = spec.network
        head_cells = network.head_cells if algo.head_layers is None else [network.head_cells[0]] * algo.head_layers
        networks = make_esr_networks(
            *specs_from_dims(spec.obs_dim, spec.action_dim, device=spec.device),
            sf_cells=network.sf_cells,
            head_cells=head_cells,
            actor_cells=network.actor_cells,
            device=spec.device,
            **handed_to(algo, Part.networks),
        )
        auto_half = algo.target_entropy == "auto_half"
        agent_class, own = esr_agent_class(algo)
        return agent_class(
            networks,
            lr=algo.lr,
            tau=algo.tau,
            gamma=algo.gamma,
            compile=spec.compile,
            variant=ESRVariant(head_inputs=networks.head_inputs, **handed_to(algo, Part.variant)),
            target_entropy="auto" if auto_half else algo.target_entropy,
            target_entropy_scale=0.5 if auto_half else 1.0,
            **handed_to(algo, Part.loss),
            **own,
        )

    loss_class: type[ESRLoss] = ESRLoss  # a variant's subclass of ESRLoss, in a subclass of this agent

    def _loss_options(self) -> dict:
        """Keyword arguments of :attr:`loss_class` beyond :class:`ESRLoss`'s (a variant's own)."""
        return {}

    def _make_loss(self, networks: ESRNetworks, options: dict) -> ESRLoss:
        """The loss on ``networks``: psi, its optimiser state and ``loss_sr`` stand apart (frozen at the switch),
        and L_alpha is -alpha (log pi + H), this project's learner's form (``docs/method.md`` section 2.12)."""
        return self.loss_class(
            networks.actor,
            networks.successor_features,
            networks.qvalue,
            feature=networks.feature,
            **{**options, "sr_in_critic": False, "alpha_loss_form": "alpha"},
            **self._loss_options(),
        )

    def _descend(self, value: torch.Tensor) -> None:
        descend(value, self.optimizer)  # parameters without a gradient are left alone by Adam

    def _compiled_terms(self):
        """:meth:`loss_terms` under ``torch.compile``; on CUDA its forward and backward graphs are
        replayed as CUDA graphs (``mode="reduce-overhead"``, ``docs/speed.md``)."""
        cuda = next(self.loss.parameters()).is_cuda
        return torch.compile(self.loss_terms, mode="reduce-overhead" if cuda else None)

    def loss_terms(self, batch: TensorDictBase, noise: torch.Tensor | None, diagnostics: bool) -> dict:
        """The loss's terms and their sum (``"total"``): the part of the update that ``compile`` compiles."""
        values = self.loss.terms(batch, noise=noise, diagnostics=diagnostics)
        return {**values, "total": total_loss(values)}

    def _gradient_step(
        self, batch: TensorDictBase, diagnostics: bool = True, noise: torch.Tensor | None = None
    ) -> TensorDictBase | None:
        if noise is None:
            noise = self.loss.action_noise(batch)  # drawn eagerly: a compiled step draws eager's numbers
        values = self._terms(batch, noise, diagnostics)
        self._descend(values.pop("total"))
        return TensorDict(values, batch_size=[]).detach() if diagnostics else None

    def update(
        self, batch: TensorDictBase, *, diagnostics: bool = True, noise: torch.Tensor | None = None
    ) -> TensorDictBase | None:
        """One gradient step on the sum of the losses and the target update.

        Returns the detached losses and diagnostics, or ``None`` without ``diagnostics`` (the hot
        path: the loss then computes no diagnostics, and nothing is read back). ``noise``: the action
        noise of the step (:meth:`~torchrl_esr.objectives.ESRLoss.action_noise`; ``None``: drawn here).
        """
        metrics = self._gradient_step(batch, diagnostics, noise)
        self.finish_update()
        return metrics

    def finish_update(self) -> None:
        """What follows the gradient step: the target update and a variant's :meth:`after_update`."""
        self.target_updater.step()
        self.after_update()

    def after_update(self) -> None:
        """Hook: a variant's step after every update and its target update (the paper's method has none)."""

    def on_switch(self) -> None:
        """Hook: a variant's part of the switch, after the ``switch``'s resets and before the optimiser."""

    def start_finetuning(self) -> None:
        """The switch: psi frozen, the behaviour-cloning term off (the paper adds BC to the AntMaze actor for
        pre-training on the dataset, and the authors' released code trains online without it), what the
        method resets, a variant's part (:meth:`on_switch`), then fine-tuning's optimiser; each as the
        ``switch`` says."""
        loss, switch = self.loss, self.switch
        switch.freeze(loss)
        loss.bc_coef = 0.0
        reset = switch.reset(loss)
        self.on_switch()
        self.optimizer = switch.optimizer(self.optimizer, loss, self.lr, reset)
        self.target_updater.refresh()  # a frozen psi's targets stay equal to it


class SequentialUpdates:
    """The gradient step of the authors' released code (``docs/method.md`` section 2b), for an :class:`ESRAgent`
    subclass: one step per network in the order psi, Q heads, actor and temperature, each loss computed after
    the previous step, instead of one step on the sum; eager only, and its metrics come with every update.
    :func:`esr_agent_class` puts it in front of the agent class the settings pick (``algo.sequential_updates``).
    Each loss draws its own action noise, so a pack of seeds makes these updates one by one.
    """

    fusable = False

    def _gradient_step(
        self, batch: TensorDictBase, diagnostics: bool = True, noise: torch.Tensor | None = None
    ) -> TensorDictBase:
        if noise is not None:
            raise ValueError("The authors' gradient step draws the action noise in each loss; pass no noise.")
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


@functools.cache
def sequential(agent_class: type[ESRAgent]) -> type[ESRAgent]:
    """``agent_class`` with the authors' gradient step (:class:`SequentialUpdates`)."""
    return type(f"Sequential{agent_class.__name__}", (SequentialUpdates, agent_class), {})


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
    is frozen as pi_0 and the loss's actor, trained by ESR's actor loss, is pi_1 (fresh with the switch's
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
    def fusable(self) -> bool:
        """Pre-training's update is ESR's; online the TD targets draw pi_0's actions and the choice themselves."""
        return not self.loss.expanded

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


def esr_agent_class(algo: ESRConfig) -> tuple[type[ESRAgent], dict]:
    """The :class:`ESRAgent` (sub)class ``algo`` names and that class's own arguments: the policy set with
    ``policy_expansion``, the optimistic actor with ``optimism_beta`` > 0, else the paper's method; the authors'
    gradient step in front with ``sequential_updates``; and the ``switch``, :class:`ExplorationSwitch` where
    one of its settings is on."""
    if algo.policy_expansion and algo.optimism_beta:
        raise ValueError(
            "algo.policy_expansion and algo.optimism_beta > 0 are two choices of the online actor; pick one."
        )
    agent_class, own = ESRAgent, {}
    if algo.policy_expansion:
        agent_class, own = ESRPEXAgent, {"inv_temperature": algo.expansion_inv_temperature}
    elif algo.optimism_beta:  # > 0: the screened optimistic actor (docs/method.md section 2.9)
        own = {"optimism_beta": algo.optimism_beta, "optimism_updates": algo.optimism_updates}
        agent_class = OptimisticESRAgent
    if algo.sequential_updates:
        agent_class = sequential(agent_class)
    switch = ExplorationSwitch(**handed_to(algo, Part.switch))
    return agent_class, {**own, "switch": switch if switch != ExplorationSwitch() else Switch()}


__all__ = [
    "ESRAgent",
    "ESRPEXAgent",
    "ExplorationSwitch",
    "OptimisticESRAgent",
    "SequentialUpdates",
    "Switch",
    "esr_agent_class",
    "sequential",
]
