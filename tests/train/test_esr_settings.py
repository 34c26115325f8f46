"""ESRAgent.from_settings: each algo setting reaches the part of the learner its schema field names, under its
own name, and the settings pick the variant (docs/architecture.md, "Adding an option")."""

import dataclasses
import inspect

import pytest
from recipe_config import settings

from torchrl_esr.config.roles import Part, setting
from torchrl_esr.config.schema import ESRConfig
from torchrl_esr.modules import make_esr_networks
from torchrl_esr.objectives import ESRLoss, ESRVariant
from torchrl_esr.train.agent import AgentSpec
from torchrl_esr.train.esr_agent import (
    ESRAgent,
    ESRPEXAgent,
    ExplorationSwitch,
    OptimisticESRAgent,
    SequentialUpdates,
    Switch,
    esr_agent_class,
)

TAKES = {
    Part.networks: set(inspect.signature(make_esr_networks).parameters),
    Part.loss: set(inspect.signature(ESRLoss.__init__).parameters),
    Part.variant: {field.name for field in dataclasses.fields(ESRVariant)},
    Part.switch: {field.name for field in dataclasses.fields(ExplorationSwitch)},
}


def tiny(algo: str, *overrides: str):
    return settings(
        f"algo={algo}", "network.num_members=2", "network.sf_cells=[8]", "network.head_cells=[8]",
        "network.actor_cells=[8]", *overrides,
    )  # fmt: skip


def test_every_field_that_names_a_part_is_a_keyword_of_that_part():
    named = {part: set() for part in Part}
    for field in dataclasses.fields(ESRConfig):
        if field.metadata.get("part") is not None:
            named[field.metadata["part"]].add(field.name)
    for part, names in named.items():
        assert names and names <= TAKES[part], (part, names - TAKES[part])
    assert named[Part.switch] == TAKES[Part.switch]  # every switch option is a setting


def test_a_new_loss_option_in_the_schema_reaches_the_loss_with_no_line_in_the_agent():
    @dataclasses.dataclass
    class WithOption(ESRConfig):
        loss_function: str = setting("smooth_l1", part=Part.loss)

    run = tiny("esr")
    algo = WithOption(**dataclasses.asdict(run.algo))
    agent = ESRAgent.from_settings(algo, AgentSpec(run.network, 3, 2))
    assert agent.loss.loss_function == "smooth_l1"
    assert ESRAgent.from_settings(run.algo, AgentSpec(run.network, 3, 2)).loss.loss_function == "l2"


def test_the_settings_reach_the_networks_the_loss_the_variant_and_the_switch():
    run = tiny(
        "esr_author", "algo.num_members=3", "algo.bc_coef=0.25", "algo.alpha_init=0.5", "algo.fixed_alpha=true",
        "algo.sr_grad_from_q=true", "algo.backup_entropy=false", "algo.reset_alpha=true",
    )  # fmt: skip
    agent = ESRAgent.from_settings(run.algo, AgentSpec(run.network, 3, 2))
    loss = agent.loss
    assert loss.qvalue_network.num_members == 3 and loss.sf_network.num_members == 3
    assert (loss.bc_coef, loss.sr_grad_from_q, loss.backup_entropy) == (0.25, True, False)
    assert float(loss.alpha) == pytest.approx(0.5) and loss.fixed_alpha
    assert loss.variant == ESRVariant.authors_code()
    assert agent.switch == ExplorationSwitch(reset_alpha=True, carry_optimizer_state=True)
    assert isinstance(agent, SequentialUpdates)


@pytest.mark.parametrize(
    ("algo", "agent_class", "switch"),
    [
        ("esr", ESRAgent, Switch()),
        ("esr_plus", ESRAgent, ExplorationSwitch(reinit_actor=True, reinit_qvalue=True)),
        ("esr_sr_online", ESRAgent, ExplorationSwitch(finetune_sr=True)),
        ("esr_alpha_reset", ESRAgent, ExplorationSwitch(reset_alpha=True)),
        ("esr_optimistic", OptimisticESRAgent, Switch()),
        ("esr_pex", ESRPEXAgent, ExplorationSwitch(reinit_actor=True)),
        ("esr_pex_copy", ESRPEXAgent, Switch()),
    ],
)
def test_the_settings_pick_the_class_and_the_switch(algo, agent_class, switch):
    chosen, own = esr_agent_class(tiny(algo).algo)
    assert chosen is agent_class and own["switch"] == switch


def test_the_authors_gradient_step_goes_in_front_of_the_class_the_settings_pick():
    chosen, _ = esr_agent_class(tiny("esr_optimistic", "algo.sequential_updates=true").algo)
    assert chosen.__mro__[1:3] == (SequentialUpdates, OptimisticESRAgent)
    assert esr_agent_class(tiny("esr_author").algo)[0].__mro__[1:3] == (SequentialUpdates, ESRAgent)
