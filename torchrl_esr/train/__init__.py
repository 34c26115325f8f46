"""The offline -> online pipeline, its learners, checkpoints and run folders."""

from torchrl_esr.errors import ConfigError
from torchrl_esr.train.agent import Agent, ESRAgent, LossAgent
from torchrl_esr.train.evaluate import evaluate
from torchrl_esr.train.loop import Progress, finetune, pretrain
from torchrl_esr.train.pipeline import Buffers, OfflineToOnline, Schedule
from torchrl_esr.train.run import open_run, pretrained_io, run_dataset
from torchrl_esr.train.schema import RunConfig  # registers the config schema with Hydra
from torchrl_esr.train.stop import GracefulStop

__all__ = [
    "Agent",
    "Buffers",
    "ConfigError",
    "ESRAgent",
    "GracefulStop",
    "LossAgent",
    "OfflineToOnline",
    "Progress",
    "RunConfig",
    "Schedule",
    "evaluate",
    "finetune",
    "open_run",
    "pretrain",
    "pretrained_io",
    "run_dataset",
]
