"""Builders the recipes call: data, envs, agents, buffers, evaluation, logger.

Each takes plain values or a typed config section (:mod:`torchrl_esr.config.schema`) and
returns one thing; the recipe reads top to bottom as the experiment.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path

import torch
from torchrl.envs import EnvBase, ObservationNorm, RewardScaling, RewardSum
from torchrl.record.loggers import get_logger

from torchrl_esr.config.choices import ExtraLogger, FinetuneMode
from torchrl_esr.config.schema import AlgoConfig, DatasetConfig, NetworkConfig, RunConfig
from torchrl_esr.data import (
    OfflineDataset,
    make_finetune_buffer,
    make_offline_buffer,
    make_online_buffer,
)
from torchrl_esr.data.project import read_offline_dataset
from torchrl_esr.envs import TaskPair, env_dims, make_env
from torchrl_esr.runs.layout import RunLayout
from torchrl_esr.train.agent import Agent, AgentSpec
from torchrl_esr.train.device import HOST, building_on
from torchrl_esr.train.evaluate import BatchedEvaluator, FreshEnvEvaluator
from torchrl_esr.train.pipeline import Buffers, TaskEnvs
from torchrl_esr.train.registry import agent_builder
from torchrl_esr.train.task_checks import resolve_finetune_data


# ---------------------------------------------------------------------------- data
def offline_dataset(settings: DatasetConfig, pair: TaskPair, *, progress: bool = True) -> OfflineDataset:
    """M_i's dataset as the ``dataset`` section asks for it (:func:`~torchrl_esr.data.project.read_offline_dataset`,
    collected first when missing and ``collect_if_missing`` is set)."""
    return read_offline_dataset(pair, **{**dataclasses.asdict(settings), "kind": settings.kind.name}, progress=progress)


def normalized(dataset: OfflineDataset, reward_shift: float = 0.0) -> OfflineDataset:
    """A copy whose observations are standardised by the dataset's own statistics.

    ``reward_shift`` is added to every reward (AntMaze learners use r - 1).
    """
    data = dataset.data.clone(False)
    data["observation"] = dataset.normalize(dataset.data["observation"])
    data["next", "observation"] = dataset.normalize(dataset.data["next", "observation"])
    if reward_shift:
        data["next", "reward"] = dataset.data["next", "reward"] + reward_shift
    return dataclasses.replace(dataset, data=data)


# ---------------------------------------------------------------------------- envs
def env_factory(
    pair: TaskPair, task: str, dataset: OfflineDataset, *, reward_shift: float = 0.0
) -> Callable[[int], EnvBase]:
    """``seed -> env`` of ``task`` whose observations are normalised like the dataset's; on the CPU, where
    its simulator is, whatever the learner's device (``torchrl_esr/train/device.py``)."""

    def make(seed: int) -> EnvBase:
        env = make_env(pair.family, task, seed=seed, device=HOST)  # a TransformedEnv: extend it
        env.append_transform(
            ObservationNorm(loc=dataset.obs_mean, scale=dataset.obs_std, in_keys=["observation"], standard_normal=True)
        )
        if reward_shift:
            env.append_transform(RewardScaling(loc=reward_shift, scale=1.0, in_keys=["reward"]))
        env.append_transform(RewardSum())
        return env

    return make


def evaluator(
    make_eval_env: Callable[[int], EnvBase],
    *,
    episodes: int,
    max_steps: int,
    seed: int,
    reseedable: bool = True,
    device: torch.device = HOST,
) -> BatchedEvaluator | FreshEnvEvaluator:
    """``(agent, step) -> metrics`` on the episodes of a fresh eval env seeded ``seed + step``.

    Seeding from the step (not from a call count) gives a resumed run the same
    evaluation episodes as an uninterrupted one. With ``reseedable`` (envs that draw their
    randomness at reset only: DMC, AntMaze) the episodes are stepped together in envs built
    once (:class:`~torchrl_esr.train.evaluate.BatchedEvaluator`); otherwise (Meta-World, whose
    task is drawn at construction) a fresh env runs them one after the other
    (:class:`~torchrl_esr.train.evaluate.FreshEnvEvaluator`). Either gives each episode's return too
    (``per_episode(agent, step)``). The agent's policy acts on ``device``, the envs on the CPU.
    """
    kind = BatchedEvaluator if reseedable else FreshEnvEvaluator
    return kind(make_eval_env, episodes=episodes, max_steps=max_steps, seed=seed, device=device)


def task_evaluator(
    pair: TaskPair, task: str, dataset: OfflineDataset, *, episodes: int, seed: int, device: torch.device = HOST
) -> BatchedEvaluator | FreshEnvEvaluator:
    """The :func:`evaluator` of ``pair``'s ``task`` (observations normalised like the dataset, rewards
    as the task gives them), seeded ``seed + step``, the policy acting on ``device``."""
    return evaluator(
        env_factory(pair, task, dataset),
        episodes=episodes,
        max_steps=pair.episode_length,
        seed=seed,
        reseedable=pair.family != "metaworld",  # Meta-World draws its task when an env is built
        device=device,
    )


def make_task_envs(
    pair: TaskPair,
    dataset: OfflineDataset,
    *,
    episodes: int,
    seed: int,
    reward_shift: float,
    device: torch.device = HOST,
) -> TaskEnvs:
    """Collection and evaluation envs of ``pair`` (on the CPU; the evaluated policy on ``device``);
    evaluations are seeded apart from the run seed."""
    return TaskEnvs(
        make_online_env=env_factory(pair, pair.online_task, dataset, reward_shift=reward_shift),
        evaluate_offline=task_evaluator(
            pair, pair.offline_task, dataset, episodes=episodes, seed=seed + 10_000, device=device
        ),
        evaluate_online=task_evaluator(
            pair, pair.online_task, dataset, episodes=episodes, seed=seed + 20_000, device=device
        ),
    )


# ---------------------------------------------------------------------------- agents
def make_agent(
    algo: AlgoConfig, network: NetworkConfig, pair: TaskPair, *, compile: bool = False, device: torch.device = HOST
) -> Agent:
    """Build the learner ``algo.agent`` (``null``: ``algo.name``) with sizes from the pair's env specs, on
    ``device`` (networks, losses, targets; the optimiser's state follows its parameters).

    Variants of one method (the ESR ablations) share its ``agent`` and differ in settings. The builder takes
    ``algo`` and an :class:`~torchrl_esr.train.agent.AgentSpec` of the rest, and runs under
    ``torch.device(device)`` (:func:`~torchrl_esr.train.device.building_on`).
    """
    builder = agent_builder(algo.agent or algo.name)
    obs_dim, action_dim = env_dims(pair.family)
    spec = AgentSpec(network, obs_dim, action_dim, compile=compile, device=device)
    with building_on(device):
        return builder(algo, spec)


def make_buffers(
    agent: Agent, train_data: OfflineDataset, pair: TaskPair, settings: RunConfig, *, device: torch.device = HOST
) -> Buffers:
    """The offline, online and fine-tuning buffers of ``agent``, their storage on ``device`` (the
    offline dataset in device memory, online transitions written there, batches sampled there).

    The fine-tuning buffer follows ``finetune.data`` (see :func:`resolve_finetune_data`);
    an agent whose batches need more than stored transitions (Cal-QL's Monte-Carlo
    returns, Off2On's balanced replay) wraps them in its ``prepare_buffers``.
    """
    finetune = settings.finetune
    offline = make_offline_buffer(train_data, settings.pretrain.batch_size, device=device)
    online = make_online_buffer(finetune.buffer_size, finetune.batch_size, device=device)
    mode = resolve_finetune_data(finetune.data, pair, settings.algo.finetune_data)
    mixed = make_finetune_buffer(
        mode.value,
        online,
        train_data,
        batch_size=finetune.batch_size,
        relabel=(pair.family, pair.online_task) if mode is FinetuneMode.relabeled else None,
    )
    offline, mixed = agent.prepare_buffers(train_data, offline, mixed)
    return Buffers(offline=offline, online=online, finetune=mixed)


class FanOutLogger:
    """Sends every scalar to several TorchRL loggers (CSV plus TensorBoard or W&B)."""

    def __init__(self, loggers: list):
        self.loggers = loggers

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        for logger in self.loggers:
            logger.log_scalar(name, value, step=step)


def run_name(settings: RunConfig) -> str:
    """The run's name in loggers: its grid point (env, algo, data level, seed)."""
    level = settings.dataset.level
    parts = [settings.env.name, settings.algo.name, *([level] if level else []), f"seed{settings.seed}"]
    return "-".join(parts)


def make_logger(settings: RunConfig, run_dir: Path, *, config: Mapping | None = None):
    """TorchRL's CSV logger under ``run_dir/logs`` (plots and summaries read it), plus
    ``logger.extra`` (``tensorboard`` or ``wandb``) when asked.

    The extra logger's experiment is named after the run's grid point (:func:`run_name`);
    W&B also gets ``logger.project``, ``logger.group`` (default: the env pair) and ``config``,
    the resolved config in its plain form.
    """
    log_dir = str(RunLayout(run_dir).log_dir)
    csv = get_logger("csv", logger_name=log_dir, experiment_name="metrics")
    logger = settings.logger
    if logger.extra is None:
        return csv
    kwargs = dict(logger.kwargs)
    name = run_name(settings)
    if logger.extra is ExtraLogger.wandb:
        kwargs.setdefault("project", logger.project or "torchrl_esr")
        kwargs.setdefault("group", logger.group or settings.env.name)
        kwargs.setdefault("config", dict(config) if config is not None else None)
        kwargs.setdefault("id", name)  # the same W&B run on every resume or requeue
        kwargs.setdefault("resume", "allow")
    extra = get_logger(logger.extra.value, logger_name=log_dir, experiment_name=name, **kwargs)
    return FanOutLogger([csv, extra])
