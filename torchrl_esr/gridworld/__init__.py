"""The tabular four-room example of the paper's Sec. 4: map, dataset logger, IQL and SR agents."""

from torchrl_esr.gridworld.agents import TabularIQL, TabularSR, epsilon_greedy, greedy_probabilities
from torchrl_esr.gridworld.experiment import FinetuneResult, OnlineBuffer, finetune, pretrain
from torchrl_esr.gridworld.four_rooms import (
    GOAL_A,
    GOAL_B,
    START,
    FourRooms,
    Transitions,
    collect_dataset,
    greedy_policy_is_optimal,
    shortest_path_actions,
)

__all__ = [
    "GOAL_A",
    "GOAL_B",
    "START",
    "FinetuneResult",
    "FourRooms",
    "OnlineBuffer",
    "TabularIQL",
    "TabularSR",
    "Transitions",
    "collect_dataset",
    "epsilon_greedy",
    "finetune",
    "greedy_policy_is_optimal",
    "greedy_probabilities",
    "pretrain",
    "shortest_path_actions",
]
