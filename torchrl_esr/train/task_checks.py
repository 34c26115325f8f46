"""The start-up checks that need the task pair: its data levels, its physics, what the learner needs.

The checks of the settings alone are :mod:`torchrl_esr.config.checks`; these read the task pairs
(:mod:`torchrl_esr.envs.pairs`, names only: no torch, no simulator, so they answer in well under a
second), so they sit above config, data and envs. Every failure is a
:class:`~torchrl_esr.errors.ConfigError` naming the setting and the fix, raised before the run writes
anything.
"""

from __future__ import annotations

from torchrl_esr.config.checks import check_config
from torchrl_esr.config.choices import DatasetKind, FinetuneData, FinetuneMode
from torchrl_esr.config.schema import RunConfig
from torchrl_esr.data.names import project_level
from torchrl_esr.envs.pairs import DMC_FAMILIES, TaskPair, get_task_pair
from torchrl_esr.errors import ConfigError

__all__ = ["check_learner", "check_run", "check_task", "resolve_finetune_data"]


def check_run(settings: RunConfig) -> TaskPair:
    """Every start-up check of the settings: those of the settings alone (:func:`check_config`), then
    those that need the task pair (:func:`check_task`). Returns the pair."""
    check_config(settings)
    return check_task(settings)


def check_task(settings: RunConfig) -> TaskPair:
    """What needs the task pair (and so the envs' modules): the data level exists for its family,
    relabeled fine-tuning data has DMC physics states to relabel, and the learner gets the data and
    the pre-training it needs (:func:`check_learner`). Returns the pair."""
    pair = get_task_pair(settings.env.name)
    dataset = settings.dataset
    if dataset.kind is DatasetKind.project and not dataset.source:
        project_level(pair.family, dataset.level)  # a typo is refused before any collection
    mode = resolve_finetune_data(settings.finetune.data, pair, settings.algo.finetune_data)
    if mode is FinetuneMode.relabeled and pair.family not in DMC_FAMILIES:
        raise ConfigError(
            f"finetune.data=relabeled needs DMC physics states; {pair.family} has none. Use online or symmetric."
        )
    check_learner(settings, pair)
    return pair


def check_learner(settings: RunConfig, pair: TaskPair) -> None:
    """What the learner needs: a method that pre-trains (its schema's
    :attr:`~torchrl_esr.config.schema.AlgoConfig.pretrains`, which its agent reads too: nothing is built
    here) needs pre-training steps or a ``pretrained=`` agent, and offline data (as does one that mixes
    them into fine-tuning)."""
    algo = settings.algo.name
    pretrains = settings.algo.pretrains
    if pretrains and settings.pretrain.steps == 0 and not settings.pretrained:
        raise ConfigError(
            f"pretrain.steps=0 skips pre-training, but algo={algo} learns offline first. "
            "Fix: set pretrain.steps > 0, or pass pretrained=<path to a pretrained.pt> to fine-tune a "
            "pre-trained agent."
        )
    if settings.dataset.kind is DatasetKind.none:
        finetune_data = resolve_finetune_data(settings.finetune.data, pair, settings.algo.finetune_data)
        if pretrains or finetune_data is not FinetuneMode.online:
            use = "pre-trains on M_i's data" if pretrains else f"fine-tunes on finetune.data={finetune_data.name}"
            raise ConfigError(
                f"dataset=none gives no offline data, but algo={algo} {use}. Fix: choose a dataset "
                "(dataset=project, the default, or dataset=minari|d4rl|utds dataset.source=...); "
                "dataset=none is for methods that learn from scratch (algo=sac)."
            )


def resolve_finetune_data(data: FinetuneData, pair: TaskPair, algo_default: FinetuneMode | None = None) -> FinetuneMode:
    """``auto``: the algorithm's own choice (``algo.finetune_data``) if it has one, else
    ``online`` when the reward changes and ``symmetric`` when it does not (AntMaze)."""
    if data is not FinetuneData.auto:
        return FinetuneMode[data.name]
    if algo_default is not None:
        return algo_default
    return FinetuneMode.online if pair.reward_changes else FinetuneMode.symmetric
