"""torchrl_esr: ESR-O2O (ensemble successor representations for offline-to-online RL) for TorchRL."""

from torchrl_esr.modules import (
    BasicFeature,
    ESRNetworks,
    QHeadEnsemble,
    SuccessorFeatureEnsemble,
    make_actor,
    make_esr_networks,
    specs_from_dims,
)
from torchrl_esr.objectives import ESRLoss

__version__ = "0.1.0"

__all__ = [
    "BasicFeature",
    "ESRLoss",
    "ESRNetworks",
    "QHeadEnsemble",
    "SuccessorFeatureEnsemble",
    "make_actor",
    "make_esr_networks",
    "specs_from_dims",
]
