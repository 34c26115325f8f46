"""The typed settings of a run (:mod:`~torchrl_esr.config.schema`), the valid values of its choices
(:mod:`~torchrl_esr.config.choices`) and the few checks types cannot express
(:mod:`~torchrl_esr.config.checks`; those that need the task pair are
:mod:`torchrl_esr.train.task_checks`).

Importing it registers the recipe's schema with Hydra's ConfigStore; neither module loads torch.
"""

from torchrl_esr._lazy import lazy_package
from torchrl_esr.config import schema  # noqa: F401  (registers the config schema with Hydra)

_EXPORTS = {
    "AlgoConfig": "torchrl_esr.config.schema",
    "RunConfig": "torchrl_esr.config.schema",
    "check_config": "torchrl_esr.config.checks",
    "check_pretrained_file": "torchrl_esr.config.checks",
    "check_seeds": "torchrl_esr.config.checks",
    "plain_config": "torchrl_esr.config.schema",
    "run_settings": "torchrl_esr.config.schema",
}
__all__ = sorted(_EXPORTS)
lazy_package(__name__, _EXPORTS)
