"""Loss modules: ESRLoss and the baselines TorchRL lacks."""

from torchrl_esr.objectives.esr import ESRLoss

__all__ = ["ESRLoss"]
