"""torchrl_esr: ESR-O2O (ensemble successor representations for offline-to-online RL) for TorchRL."""

from torchrl_esr.third_party import filter_known_warnings

filter_known_warnings()  # before dm_control is imported

from torchrl_esr.modules import (  # noqa: E402
    BasicFeature,
    ESRNetworks,
    QHeadEnsemble,
    SuccessorFeatureEnsemble,
    make_actor,
    make_esr_networks,
    specs_from_dims,
)
from torchrl_esr.objectives import ESRLoss  # noqa: E402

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
