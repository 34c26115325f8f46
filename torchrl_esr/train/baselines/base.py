"""What the baseline agents share: specs from dims and the loss swap at the switch to online."""

from __future__ import annotations

from tensordict.nn import TensorDictModuleBase
from torchrl.objectives import LossModule

from torchrl_esr.train.agent import LossAgent, PolyakTargets, adam, trainable_parameters


def target_entropy(value, action_dim: int) -> float | str:
    """The config's ``target_entropy``: ``auto_half`` = -|A|/2 (RLPD, ESR), ``auto`` = TorchRL's -|A|, or a number."""
    return -action_dim / 2 if value == "auto_half" else value


class BaselineAgent(LossAgent):
    """A :class:`~torchrl_esr.train.agent.LossAgent` that may train a different loss online.

    ``replace_loss`` is the switch of methods whose online objective is not their offline
    one (PEX, PROTO, Off2On): the new loss gets its own target updater and a fresh Adam.
    ``ignored_losses`` names ``loss_*`` outputs that are reported but not trained (CQLLoss's
    ``loss_actor_bc``, TorchRL's optional behaviour-cloning warm-up).
    """

    def replace_loss(self, loss: LossModule, policy: TensorDictModuleBase, *, tau: float) -> None:
        """Train ``loss`` from now on and act with ``policy``."""
        self.loss = loss
        self.policy = policy
        self.target_updater = PolyakTargets(loss, tau)
        self.optimizer = adam(trainable_parameters(loss), self.lr)
