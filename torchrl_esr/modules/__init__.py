"""TensorDict modules of ESR-O2O: successor-feature and Q-head ensembles, basic features, actor."""

from torchrl_esr.modules.actor import TanhNormalDeterministicAction, deterministic_policy, make_actor
from torchrl_esr.modules.ensemble import EnsembleLayerNorm, EnsembleLinear, EnsembleMLP
from torchrl_esr.modules.factory import ENSEMBLE_KINDS, ESRNetworks, make_esr_networks, specs_from_dims
from torchrl_esr.modules.features import FEATURE_KINDS, BasicFeature
from torchrl_esr.modules.successor import QHeadEnsemble, SuccessorFeatureEnsemble

__all__ = [
    "ENSEMBLE_KINDS",
    "FEATURE_KINDS",
    "BasicFeature",
    "ESRNetworks",
    "EnsembleLayerNorm",
    "EnsembleLinear",
    "EnsembleMLP",
    "QHeadEnsemble",
    "SuccessorFeatureEnsemble",
    "TanhNormalDeterministicAction",
    "deterministic_policy",
    "make_actor",
    "make_esr_networks",
    "specs_from_dims",
]
