"""TensorDict modules of ESR-O2O: successor-feature and Q-head ensembles, basic features, actor."""

from torchrl_esr._lazy import lazy_package

_EXPORTS = {
    "ENSEMBLE_KINDS": "torchrl_esr.modules.factory",
    "FEATURE_KINDS": "torchrl_esr.modules.features",
    "BasicFeature": "torchrl_esr.modules.features",
    "ESRNetworks": "torchrl_esr.modules.factory",
    "EnsembleLayerNorm": "torchrl_esr.modules.ensemble",
    "FloatMaskReLU": "torchrl_esr.modules.activations",
    "EnsembleLinear": "torchrl_esr.modules.ensemble",
    "EnsembleMLP": "torchrl_esr.modules.ensemble",
    "QHeadEnsemble": "torchrl_esr.modules.successor",
    "SuccessorFeatureEnsemble": "torchrl_esr.modules.successor",
    "TanhNormalDeterministicAction": "torchrl_esr.modules.actor",
    "deterministic_policy": "torchrl_esr.modules.actor",
    "make_actor": "torchrl_esr.modules.actor",
    "make_esr_networks": "torchrl_esr.modules.factory",
    "specs_from_dims": "torchrl_esr.modules.factory",
    "tanh_normal_network": "torchrl_esr.modules.actor",
    "tanh_normal_rsample": "torchrl_esr.modules.actor",
}
__all__ = sorted(_EXPORTS)
lazy_package(__name__, _EXPORTS)
