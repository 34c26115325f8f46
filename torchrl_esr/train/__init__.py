"""The offline -> online training loop, its learners, checkpoints and run folders."""

from torchrl_esr.errors import ConfigError
from torchrl_esr.train.agent import Agent, ESRAgent, LossAgent
from torchrl_esr.train.evaluate import evaluate
from torchrl_esr.train.loop import Progress, finetune, pretrain

__all__ = ["Agent", "ConfigError", "ESRAgent", "LossAgent", "Progress", "evaluate", "finetune", "pretrain"]
