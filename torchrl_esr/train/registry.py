"""The table of learners: which builder makes each ``algo.agent`` name.

A builder is ``(algo, spec) -> Agent``: ``algo`` the method's :class:`~torchrl_esr.config.schema.AlgoConfig`
subclass, ``spec`` the :class:`~torchrl_esr.train.agent.AgentSpec` every builder shares (the ``network``
section, the env's sizes, ``compile`` and the device the agent is built on: :mod:`torchrl_esr.train.device`).
The table is written out here, not filled by import side effects, so nothing imports back into the
modules that define the learners.
"""

from __future__ import annotations

from collections.abc import Callable

from torchrl_esr.config.schema import AlgoConfig
from torchrl_esr.errors import ConfigError
from torchrl_esr.train.agent import Agent, AgentSpec
from torchrl_esr.train.baselines import BUILDERS
from torchrl_esr.train.esr_agent import ESRAgent

AgentBuilder = Callable[[AlgoConfig, AgentSpec], Agent]

AGENTS: dict[str, AgentBuilder] = {"esr": ESRAgent.from_settings, **BUILDERS}


def agent_builder(name: str) -> AgentBuilder:
    """The builder registered as ``name``; an unknown name is a :class:`ConfigError` listing the known ones."""
    builder = AGENTS.get(name)
    if builder is None:
        raise ConfigError(f"Unknown algorithm {name!r}; available: {sorted(AGENTS)}. Fix: algo=<one of those>.")
    return builder


__all__ = ["AGENTS", "AgentBuilder", "agent_builder"]
