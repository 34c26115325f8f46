"""The offline -> online pipeline, its learners, checkpoints and run folders.

Importing it registers the recipe's config schema with Hydra (:mod:`torchrl_esr.config`, light);
the names below load on first use (:mod:`torchrl_esr._lazy`).
"""

import torchrl_esr.config  # noqa: F401  (registers the config schema with Hydra)
from torchrl_esr._lazy import lazy_package

_EXPORTS = {
    "Agent": "torchrl_esr.train.agent",
    "Buffers": "torchrl_esr.train.pipeline",
    "ConfigError": "torchrl_esr.errors",
    "ESRAgent": "torchrl_esr.train.esr_agent",
    "GracefulStop": "torchrl_esr.train.stop",
    "LossAgent": "torchrl_esr.train.agent",
    "OfflineToOnline": "torchrl_esr.train.pipeline",
    "Progress": "torchrl_esr.train.loop",
    "online_random_frames": "torchrl_esr.train.pipeline",
    "evaluate": "torchrl_esr.train.evaluate",
    "finetune": "torchrl_esr.train.loop",
    "open_run": "torchrl_esr.train.run",
    "pretrain": "torchrl_esr.train.loop",
    "pretrained_io": "torchrl_esr.train.run",
    "run_dataset": "torchrl_esr.train.run",
}
__all__ = sorted(_EXPORTS)
lazy_package(__name__, _EXPORTS)
