"""Methods that pre-train with IQL and fine-tune with another objective: PEX and PROTO.

- PEX: the offline IQL actor becomes the frozen pi_0; a new actor pi_1 is trained online
  with IQL's losses from the offline critics, and the agent acts with
  :class:`~torchrl_esr.objectives.pex.PEXPolicy` (a_0 = mode pi_0 or a_1 ~ pi_1, chosen by
  a softmax over Q).
- PROTO: the IQL actor and critics start SAC-style fine-tuning with a trust region to a
  slow EMA pi_bar of the actor (:class:`~torchrl_esr.objectives.proto.PROTOLoss`), whose
  weight ``tau_on`` is annealed linearly per online update.
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDictBase
from torch import nn

from torchrl_esr.config.schema import PEXConfig, PROTOConfig
from torchrl_esr.objectives.pex import PEXLoss, PEXPolicy
from torchrl_esr.objectives.proto import LinearAnneal, PROTOLoss
from torchrl_esr.train.agent import AgentSpec
from torchrl_esr.train.baselines.base import BaselineAgent, target_entropy
from torchrl_esr.train.baselines.networks import make_critics
from torchrl_esr.train.baselines.offline import make_iql_loss


def copy_params(target_loss, source_loss, names: tuple[str, ...]) -> None:
    """Copy the functional parameter groups ``names`` (e.g. ``qvalue_network_params``) between losses, in
    place (an optimizer or target updater already holding ``target_loss``'s tensors keeps them)."""
    for name in names:
        getattr(target_loss, name).data.update_(getattr(source_loss, name).data)


class IQLPretrainedAgent(BaselineAgent):
    """An agent that pre-trains with IQL and keeps its settings and sizes for the loss it builds at the switch."""

    def __init__(self, algo: PEXConfig | PROTOConfig, spec: AgentSpec):
        loss = make_iql_loss(algo, spec)
        super().__init__(loss, loss.actor_network, lr=algo.lr, tau=algo.tau, compile=spec.compile)
        self.algo, self.spec = algo, spec


class PEXAgent(IQLPretrainedAgent):
    """PEX: offline IQL, then the policy set {frozen pi_0, new pi_1} (docs/method.md section 5)."""

    name = "pex"

    def __init__(self, algo: PEXConfig, spec: AgentSpec):
        super().__init__(algo, spec)
        self.offline_actor: nn.Module | None = None

    def start_finetuning(self) -> None:
        """Freeze a copy of the IQL actor as pi_0; train a fresh pi_1 with the offline critics."""
        offline = self.loss
        self.offline_actor = copy.deepcopy(offline.actor_network).requires_grad_(False)
        online = make_iql_loss(self.algo, self.spec, loss_class=PEXLoss)
        policy = PEXPolicy.from_loss(online, self.offline_actor, inv_temperature=self.algo.inv_temperature)
        self.replace_loss(online, policy, tau=self.algo.tau)
        # after replace_loss, in place: TorchRL warns of a loss's targets read before an updater is attached
        copy_params(online, offline, ("qvalue_network_params", "target_qvalue_network_params", "value_network_params"))

    def state_modules(self) -> dict[str, nn.Module]:
        if self.offline_actor is None:
            return {"loss": self.loss}
        return {"loss": self.loss, "offline_actor": self.offline_actor}


class PROTOAgent(IQLPretrainedAgent):
    """PROTO: offline IQL, then :class:`PROTOLoss` from the IQL actor and critics, ``tau_on`` annealed.

    The online-update count that drives the schedule is a buffer of the online loss
    (``online_updates``), so a resumed run continues the schedule where it stopped.
    """

    name = "proto"

    def __init__(self, algo: PROTOConfig, spec: AgentSpec):
        super().__init__(algo, spec)
        self.schedule = LinearAnneal(algo.tau_on_start, algo.tau_on_end, algo.tau_on_steps)
        self.online = False

    def start_finetuning(self) -> None:
        """SAC-style fine-tuning of copies of the IQL actor (also pi_bar's start) and critics."""
        offline, spec = self.loss, self.spec
        online = PROTOLoss(
            copy.deepcopy(offline.actor_network),
            make_critics(spec, 2),
            num_qvalue_nets=2,
            loss_function="l2",
            tau_on=self.schedule(0),
            alpha_init=self.algo.alpha_init,
            target_entropy=target_entropy(self.algo.target_entropy, spec.action_dim),
        )
        online.make_value_estimator(gamma=self.algo.gamma)
        online.register_buffer("online_updates", torch.zeros((), dtype=torch.long, device=spec.device))
        self.replace_loss(online, online.actor_network, tau=self.algo.tau)
        copy_params(online, offline, ("qvalue_network_params", "target_qvalue_network_params"))  # as PEX's
        self.online = True

    def update(self, batch: TensorDictBase, *, diagnostics: bool = True) -> TensorDictBase:
        if self.online:
            self.loss.tau_on.fill_(self.schedule(int(self.loss.online_updates)))
            self.loss.online_updates += 1
        return super().update(batch, diagnostics=diagnostics)


__all__ = ["PEXAgent", "PROTOAgent", "copy_params"]
