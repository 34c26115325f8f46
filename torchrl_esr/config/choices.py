"""The valid values of the settings with a fixed set of choices, one :class:`~enum.Enum` each.

A member's name is its yaml value (OmegaConf validates an Enum field against the member names), so
a value outside them stops the run with Hydra's message naming the key and the valid values.
Settings whose values are not Python identifiers (``dataset.level``: ``medium-replay``;
``algo.target_entropy``: ``auto_half`` or a number) or name a yaml key (``env.hparams``) stay strings,
checked in :mod:`~torchrl_esr.config.checks`.
"""

from __future__ import annotations

import enum

__all__ = [
    "DatasetKind",
    "Ensemble",
    "ExtraLogger",
    "Feature",
    "FinetuneData",
    "FinetuneMode",
    "Head",
    "NextFeatures",
    "PretrainedNormalization",
    "Target",
    "TermReduction",
]


class FinetuneMode(enum.Enum):
    """What fine-tuning samples (``torchrl_esr.data.buffers``; docs/method.md section 2.5)."""

    online = "online"
    relabeled = "relabeled"
    symmetric = "symmetric"


class FinetuneData(enum.Enum):
    """``finetune.data``: a :class:`FinetuneMode`, or ``auto`` (the method's own choice)."""

    auto = "auto"
    online = "online"
    relabeled = "relabeled"
    symmetric = "symmetric"


class Ensemble(enum.Enum):
    """ESR's ensemble structure (``torchrl_esr.modules.make_esr_networks``)."""

    full = "full"
    shared_sr = "shared_sr"
    vanilla = "vanilla"
    all_pairs = "all_pairs"


class Head(enum.Enum):
    """ESR's Q head on psi."""

    mlp = "mlp"
    linear = "linear"


class Feature(enum.Enum):
    """ESR's basic feature phi."""

    observation = "observation"
    next_observation = "next_observation"
    observation_action = "observation_action"


class Target(enum.Enum):
    """Whose target a Q head bootstraps from."""

    independent = "independent"
    min = "min"


class NextFeatures(enum.Enum):
    """Which psi gives psi(s', a') in the Q target."""

    target = "target"
    online = "online"


class TermReduction(enum.Enum):
    """How a sample's loss reduces over members, heads and vector entries."""

    sum = "sum"
    mean = "mean"


class DatasetKind(enum.Enum):
    """Where M_i's dataset comes from (``recipes/config/dataset/``)."""

    project = "project"
    utds = "utds"
    d4rl = "d4rl"
    minari = "minari"
    none = "none"


class ExtraLogger(enum.Enum):
    """A logger besides the CSV metrics."""

    tensorboard = "tensorboard"
    wandb = "wandb"


class PretrainedNormalization(enum.Enum):
    """Which observation statistics a ``pretrained=`` run uses."""

    dataset = "dataset"
    saved = "saved"
