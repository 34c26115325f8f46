"""The baselines of docs/method.md section 5 as agents of the recipe pipeline, listed in ``BUILDERS``
(the recipe looks them up through :mod:`torchrl_esr.train.registry`).

``algo=iql|cql|td3bc|awac|calql|pex|proto|off2on|rlpd|sac|wsrl`` (configs in
``recipes/config/algo/``).
"""

from torchrl_esr.train.baselines.base import BaselineAgent
from torchrl_esr.train.baselines.calql import CalQLAgent, CalQLFinetuneBuffer, WithMCReturn, _calql_agent
from torchrl_esr.train.baselines.off2on import BalancedReplay, Off2OnAgent
from torchrl_esr.train.baselines.offline import CQLAgent, TD3BCAgent, _awac_agent, _cql_agent, _iql_agent, _td3bc_agent
from torchrl_esr.train.baselines.online import FromScratchAgent, _rlpd_agent, _sac_agent
from torchrl_esr.train.baselines.switching import PEXAgent, PROTOAgent
from torchrl_esr.train.baselines.wsrl import WSRLAgent, _wsrl_agent

BUILDERS = {
    "iql": _iql_agent,
    "cql": _cql_agent,
    "td3bc": _td3bc_agent,
    "awac": _awac_agent,
    "calql": _calql_agent,
    "pex": PEXAgent,
    "proto": PROTOAgent,
    "off2on": Off2OnAgent,
    "rlpd": _rlpd_agent,
    "sac": _sac_agent,
    "wsrl": _wsrl_agent,
}

__all__ = [
    "BUILDERS",
    "BalancedReplay",
    "BaselineAgent",
    "CQLAgent",
    "CalQLAgent",
    "CalQLFinetuneBuffer",
    "FromScratchAgent",
    "Off2OnAgent",
    "PEXAgent",
    "PROTOAgent",
    "TD3BCAgent",
    "WSRLAgent",
    "WithMCReturn",
]
