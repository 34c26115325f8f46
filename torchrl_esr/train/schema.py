"""The recipe's config, typed: one dataclass per section, a docstring under every field.

The yaml files under ``recipes/config/`` stay the override surface; these classes are the
schema they are merged onto (registered in Hydra's ConfigStore as ``esr_o2o_schema`` when
this module is imported), so a
misspelt key or a value of the wrong type stops the run at start-up with Hydra's message
naming the key. Values live in the yaml files only: every field here is ``MISSING`` or
``None``, so nothing is defaulted in code. Algorithm settings differ per method and stay an
open mapping (``recipes/config/algo/*.yaml``, documented in ``docs/settings.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

__all__ = ["RunConfig", "register_configs"]


@dataclass
class EnvConfig:
    """A task pair (``recipes/config/env/<pair>.yaml``)."""

    name: str = MISSING
    """the pair's key in ``torchrl_esr.envs.TASK_PAIRS``"""
    backup_entropy: bool = MISSING
    """whether the TD targets carry the entropy term (off on AntMaze, as in RLPD)"""
    bc_coef: float = MISSING
    """behaviour-cloning weight of ESR's offline actor loss (AntMaze: 2.5)"""
    reward_shift: float = MISSING
    """added to every training reward (AntMaze learners use r - 1); evaluation reports the env's reward"""
    hparams: str = MISSING
    """which published settings the baselines use: ``locomotion`` or ``antmaze``"""


@dataclass
class NetworkConfig:
    """Network sizes (set by the scale)."""

    num_members: int = MISSING
    """ensemble size n of the ensemble methods (psi members and Q heads)"""
    sf_cells: list[int] = MISSING
    """hidden widths of each successor-feature member psi_k"""
    head_cells: list[int] = MISSING
    """hidden widths of each Q head on psi"""
    actor_cells: list[int] = MISSING
    """hidden widths of the actor"""
    critic_cells: list[int] = MISSING
    """hidden widths of the baselines' Q and value networks"""


@dataclass
class DatasetConfig:
    """The offline dataset of M_i (``recipes/config/dataset/``)."""

    kind: str = MISSING
    """``project`` (collected by this project), ``utds``, ``d4rl`` or ``minari``"""
    namespace: str = MISSING
    """Minari namespace of project datasets (one per scale, so budgets never mix)"""
    level: str = MISSING
    """data level: ``medium``, ``medium-replay``, ``expert``, ``replay`` (DMC) or ``scripted`` (Meta-World)"""
    source: str | None = None
    """a Minari id, a UTDS folder or a D4RL ``.hdf5`` file; ``null``: the project dataset's id"""
    root: str | None = None
    """Minari datasets folder; ``null``: ``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``"""
    collect_if_missing: bool = MISSING
    """collect a missing project dataset (one job of a grid collects, the others wait)"""
    collect_frames: int = MISSING
    """TD3 frames of a collection run"""
    collect_seed: int = MISSING
    """seed of the collection run, independent of the run seed"""
    drop_invalid: bool = MISSING
    """drop NaN/Inf transitions with a warning instead of stopping"""
    collect: dict[str, Any] = field(default_factory=dict)
    """extra arguments of ``torchrl_esr.data.collect.collect_levels`` (``td3``: TD3 settings)"""


@dataclass
class PretrainConfig:
    """Offline pre-training on M_i."""

    steps: int = MISSING
    """gradient steps"""
    batch_size: int = MISSING
    """transitions per gradient step"""
    eval_every: int = MISSING
    """gradient steps between evaluations on M_i"""
    log_every: int = MISSING
    """gradient steps between loss logs"""
    checkpoint_every: int = MISSING
    """gradient steps between checkpoints"""


@dataclass
class FinetuneConfig:
    """Online fine-tuning on M_j."""

    data: str = MISSING
    """what fine-tuning samples: ``auto``, ``online``, ``relabeled`` or ``symmetric`` (50/50 offline/online)"""
    frames: int = MISSING
    """online budget in env steps"""
    frames_per_batch: int = MISSING
    """env steps collected between update rounds"""
    segment_episodes: int = MISSING
    """episodes per collector segment; checkpoints fall at segment ends"""
    utd_ratio: float = MISSING
    """gradient updates per collected env step (update-to-data ratio)"""
    random_frames: int = MISSING
    """uniformly random actions for the first env steps (an algorithm's ``random_frames`` wins)"""
    batch_size: int = MISSING
    """transitions per gradient step, also the online transitions needed before the first update"""
    buffer_size: int = MISSING
    """capacity of the online replay buffer"""
    eval_every: int = MISSING
    """env steps between evaluations on M_j"""


@dataclass
class EvalConfig:
    """Evaluation episodes (deterministic policy, fresh seeded env)."""

    episodes: int = MISSING
    """episodes per evaluation"""


@dataclass
class LoggerConfig:
    """Loggers besides the CSV metrics every run writes."""

    extra: str | None = None
    """also log to ``tensorboard`` or ``wandb``"""
    project: str = MISSING
    """W&B project"""
    group: str | None = None
    """W&B group; ``null``: the env pair"""
    kwargs: dict[str, Any] = field(default_factory=dict)
    """passed to that logger"""


@dataclass
class RunConfig:
    """``python recipes/esr_o2o.py``: one offline -> online run, or a grid of them with ``-m``."""

    env: EnvConfig = field(default_factory=EnvConfig)
    """the task pair"""
    algo: dict[str, Any] = field(default_factory=dict)
    """the method's settings (``recipes/config/algo/<name>.yaml``)"""
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    """the offline data of M_i"""
    network: NetworkConfig = field(default_factory=NetworkConfig)
    """network sizes"""
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    """offline phase"""
    finetune: FinetuneConfig = field(default_factory=FinetuneConfig)
    """online phase"""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """evaluations"""
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    """extra loggers"""
    scale_name: str = MISSING
    """the budget preset: ``demo``, ``small`` or ``paper``"""
    paper_budget: dict[str, Any] | None = None
    """paper scale only: offline budgets per algorithm (``scale/paper.yaml``)"""
    seed: int = MISSING
    """the run seed (networks, sampling, collection of online data)"""
    device: str = MISSING
    """torch device of networks and buffers"""
    threads: int | None = None
    """intra-op threads; ``null``: the launcher's CPUs per task, else PyTorch's default"""
    compile: bool = MISSING
    """``torch.compile`` the gradient step"""
    progress: bool = MISSING
    """tqdm progress bars"""
    run_dir: str = MISSING
    """the run folder of a single run (a grid uses its sweep folder)"""
    resume: Any = None
    """``false``, ``true`` or ``auto``; ``null``: ``auto`` in a grid, ``false`` otherwise"""
    pretrained: str | None = None
    """a ``pretrained.pt`` to fine-tune from instead of pre-training"""
    pretrained_normalization: str = MISSING
    """``dataset``: the pre-training must come from this dataset; ``saved``: use its saved statistics"""
    experiment_name: str = MISSING
    """a grid's folder under ``multirun/``"""


def register_configs() -> None:
    """Store the schema in Hydra's ConfigStore as ``esr_o2o_schema`` (the recipe's first default).

    Done when :mod:`torchrl_esr.train` is imported, so composing the recipe's config with
    Hydra's compose API works as soon as the package is.
    """
    ConfigStore.instance().store(name="esr_o2o_schema", node=RunConfig)


register_configs()
