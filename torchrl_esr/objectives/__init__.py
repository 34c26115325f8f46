"""Loss modules: ESRLoss and the baselines TorchRL lacks."""

from torchrl_esr._lazy import lazy_package

_EXPORTS = {
    "ESRLoss": "torchrl_esr.objectives.esr",
    "ESRVariant": "torchrl_esr.objectives.esr_variant",
    "OptimisticESRLoss": "torchrl_esr.objectives.esr_optimistic",
}
__all__ = sorted(_EXPORTS)
lazy_package(__name__, _EXPORTS)
