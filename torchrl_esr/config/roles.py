"""What a setting is for, held on its schema field: :func:`setting` makes the field, with its default
and its roles as the field's metadata; :func:`roles` reads them back. The lists that sort settings
(which a resumed run may change, which are part of a pre-training's identity, the value a setting
added later takes in runs stored before it) are derived from these roles in
:mod:`~torchrl_esr.config.schema`, never kept by hand.

A field made without :func:`setting` has the default roles: read in both phases, part of a
pre-training's identity, fixed for a run's life, present in every stored run.

Beside its roles a field may name the :class:`Part` of a learner that takes it as a keyword argument of
its own name: :func:`handed_to` gathers them, so the learner's ``from_settings`` passes a new option on
without naming it.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Any

from omegaconf import MISSING

__all__ = ["Part", "Phase", "Roles", "handed_to", "roles", "setting"]


class Phase(enum.Enum):
    """Which phase of a run reads a setting."""

    offline = "offline"  # pre-training only
    online = "online"  # from the switch to fine-tuning on: never part of a pre-training's identity
    both = "both"  # either phase, or the run as a whole (the default)
    run = "run"  # neither: a label or the run's bookkeeping (folders, console, loggers, threads)


class Part(enum.Enum):
    """The part of ESR's learner that takes an ``algo`` setting under its own name
    (``torchrl_esr.train.esr_agent.ESRAgent.from_settings``)."""

    networks = "networks"  # a keyword argument of torchrl_esr.modules.make_esr_networks
    loss = "loss"  # an option of the loss, torchrl_esr.objectives.ESRLoss
    variant = "variant"  # a field of torchrl_esr.objectives.ESRVariant
    switch = "switch"  # a field of torchrl_esr.train.esr_agent.ExplorationSwitch


@dataclasses.dataclass(frozen=True)
class Roles:
    """A setting's roles (its field's metadata)."""

    phase: Phase = Phase.both
    """which phase reads it"""
    pretraining: bool = True
    """part of a pre-training's identity: runs differing in it never share a pre-training"""
    refit: bool = False
    """a fine-tuning from a ``pretrained.pt`` may change it (the pre-training's ``lr``, say)"""
    resumable: bool = False
    """a resumed run may change it (a top-level setting: folders, threads, console)"""
    added: bool = False
    """added after runs were stored: its default is the value that behaves as its absence did"""


def setting(
    default: Any = MISSING,
    *,
    phase: Phase = Phase.both,
    pretraining: bool | None = None,
    refit: bool = False,
    resumable: bool = False,
    added: bool = False,
    part: Part | None = None,
    default_factory: Any = None,
) -> Any:
    """A schema field with its ``default``, its :class:`Roles` and the :class:`Part` that takes it (``None``: a
    reader names it); ``pretraining`` defaults to whether ``phase`` is one pre-training reads (``offline`` or
    ``both``)."""
    if pretraining is None:
        pretraining = phase in (Phase.offline, Phase.both)
    metadata = {"roles": Roles(phase, pretraining, refit, resumable, added), "part": part}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def roles(field: dataclasses.Field) -> Roles:
    """A schema field's :class:`Roles` (the defaults where it was made without :func:`setting`)."""
    return field.metadata.get("roles", Roles())


def handed_to(section: Any, part: Part) -> dict[str, Any]:
    """The settings of ``section`` (a schema dataclass's instance) whose field names ``part``, as keyword
    arguments: each under its own name, a choice as its value (the string the modules take).

    Examples:
        >>> @dataclasses.dataclass
        ... class Section:
        ...     width: int = setting(8, part=Part.networks)
        ...     lr: float = 0.1
        >>> handed_to(Section(), Part.networks)
        {'width': 8}
    """
    return {
        field.name: _plain(getattr(section, field.name))
        for field in dataclasses.fields(section)
        if field.metadata.get("part") is part
    }


def _plain(value: Any) -> Any:
    return value.value if isinstance(value, enum.Enum) else value
