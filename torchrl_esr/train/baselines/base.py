"""What the baseline agents share: specs from dims and the loss swap at the switch to online."""
from __future__ import annotations

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.objectives import LossModule, SoftUpdate

from torchrl_esr.train.agent import LossAgent, trainable_parameters


class BaselineAgent(LossAgent):
    """A :class:`~torchrl_esr.train.agent.LossAgent` that may train a different loss online.

    ``replace_loss`` is the switch of methods whose online objective is not their offline
    one (PEX, PROTO, Off2On): the new loss gets its own target updater and a fresh Adam.
    """

    def replace_loss(self, loss: LossModule, policy: TensorDictModuleBase, *, tau: float) -> None:
        """Train ``loss`` from now on and act with ``policy``."""
        self.loss = loss
        self.policy = policy
        self.target_updater = SoftUpdate(loss, tau=tau)
        self.optimizer = torch.optim.Adam(trainable_parameters(loss), lr=self.lr)
