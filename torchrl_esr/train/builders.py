"""Builders the recipes call: config checks, data, envs, agents, evaluation, logger.

Each takes plain values or a config section and returns one thing; the recipe reads top
to bottom as the experiment.
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import torch
from torchrl.envs import EnvBase, ObservationNorm, RewardScaling, RewardSum
from torchrl.record.loggers import get_logger

from torchrl_esr.data import OfflineDataset, load_dataset
from torchrl_esr.data.collect import TD3Settings, collect_levels, dataset_id, project_level
from torchrl_esr.data.minari_io import minari_dataset_dir
from torchrl_esr.envs import TaskPair, env_dims, get_task_pair, make_env
from torchrl_esr.errors import ConfigError, DatasetError
from torchrl_esr.train.agent import Agent
from torchrl_esr.train.evaluate import evaluate
from torchrl_esr.train.registry import agent_builder


def check_config(cfg: Mapping) -> TaskPair:
    """Stop at start-up on settings that cannot work; returns the task pair."""
    pair = get_task_pair(cfg["env"]["name"])
    algo = cfg["algo"]
    if algo.get("num_members", 1) < 1:
        raise ConfigError(f"algo.num_members must be >= 1, got {algo['num_members']}.")
    gamma = algo.get("gamma", 0.99)
    if not 0 < gamma <= 1:
        raise ConfigError(f"algo.gamma must be in (0, 1], got {gamma}.")
    for section, key in (("pretrain", "steps"), ("finetune", "frames")):
        if cfg[section][key] < 0:
            raise ConfigError(f"{section}.{key} must be >= 0, got {cfg[section][key]}.")
    segment = cfg["finetune"]["segment_episodes"] * pair.episode_length
    if segment % cfg["finetune"]["frames_per_batch"]:
        raise ConfigError(
            f"finetune.frames_per_batch ({cfg['finetune']['frames_per_batch']}) must divide the segment of "
            f"{cfg['finetune']['segment_episodes']} episodes x {pair.episode_length} steps."
        )
    if cfg["finetune"]["eval_every"] % cfg["finetune"]["frames_per_batch"]:
        raise ConfigError("finetune.eval_every must be a multiple of finetune.frames_per_batch.")
    data_mode = resolve_finetune_data(cfg["finetune"]["data"], pair, algo.get("finetune_data"))
    if data_mode == "relabeled" and pair.family not in ("walker", "quadruped", "jaco", "reacher"):
        raise ConfigError(
            f"finetune.data=relabeled needs DMC physics states; {pair.family} has none. Use online or symmetric."
        )
    return pair


def resolve_finetune_data(mode: str, pair: TaskPair, algo_default: str | None = None) -> str:
    """``auto``: the algorithm's own choice (``algo.finetune_data``) if it has one, else
    ``online`` when the reward changes and ``symmetric`` when it does not (AntMaze)."""
    if mode != "auto":
        return mode
    if algo_default:
        return algo_default
    return "online" if pair.reward_changes else "symmetric"


# ---------------------------------------------------------------------------- data
def offline_dataset(dataset_cfg: Mapping, pair: TaskPair, seed: int) -> OfflineDataset:
    """Load M_i's dataset, collecting it first when missing and ``collect_if_missing`` is set."""
    obs_dim, action_dim = env_dims(pair.family)
    namespace = dataset_cfg.get("namespace", "esr")
    level = project_level(pair.family, dataset_cfg["level"])
    source = dataset_cfg.get("source") or dataset_id(pair.family, pair.offline_task, level, namespace=namespace)
    root = dataset_cfg.get("root")
    is_project_id = not dataset_cfg.get("source")
    if is_project_id and not minari_dataset_dir(source, root).exists():
        if not dataset_cfg.get("collect_if_missing"):
            raise DatasetError(
                f"The offline dataset {source} does not exist under {minari_dataset_dir(source, root).parent}. "
                f"Make it with\n    python recipes/collect_dataset.py env={pair.name} "
                f"frames={dataset_cfg['collect_frames']} namespace={namespace}"
                + (f" root={root}" if root else "")
                + "\nor rerun with dataset.collect_if_missing=true, or point dataset.source at a UTDS folder, "
                "a D4RL .hdf5 file or a Minari id."
            )
        collect = dict(dataset_cfg.get("collect") or {})
        td3 = collect.pop("td3", None)
        if td3 is not None:
            collect["settings"] = TD3Settings(**td3)
        collect_levels(
            pair.family, pair.offline_task, dataset_cfg["collect_frames"], seed, root, namespace=namespace, **collect
        )
    dataset = load_dataset(
        source,
        root=root,
        expected_obs_dim=obs_dim,
        expected_action_dim=action_dim,
        drop_invalid=dataset_cfg.get("drop_invalid", False),
    )
    if is_project_id:
        _check_collection_settings(dataset, dataset_cfg)
    return dataset


def _check_collection_settings(dataset: OfflineDataset, dataset_cfg: Mapping) -> None:
    """Refuse a project TD3 dataset collected with other frames or TD3 settings than asked for.

    The dataset id does not encode the collection budget, so without this check a changed
    ``dataset.collect_frames`` or ``dataset.collect.td3`` would silently reuse the old data.
    """
    if dataset.metadata.get("algorithm") != "td3":
        return
    td3 = (dataset_cfg.get("collect") or {}).get("td3") or {}
    wanted = {
        "frames": dataset_cfg["collect_frames"],
        **{f"td3.{k}": v for k, v in dataclasses.asdict(TD3Settings(**td3)).items()},
    }
    stored = {
        "frames": dataset.metadata.get("frames"),
        **{f"td3.{k}": v for k, v in dataset.metadata.get("td3", {}).items()},
    }
    differences = [
        f"{key}: dataset {stored.get(key)!r}, config {value!r}"
        for key, value in wanted.items()
        if stored.get(key) != value
    ]
    if differences:
        raise DatasetError(
            f"The dataset {dataset.dataset_id} was collected with other settings than this config asks for "
            f"({'; '.join(differences)}). Fix: to use this dataset, set dataset.collect_frames and "
            f"dataset.collect.td3 to its settings; to collect one with the new settings, give them "
            f"their own namespace (dataset.namespace=<name>)."
        )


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
    pair: TaskPair, task: str, dataset: OfflineDataset, *, reward_shift: float = 0.0, device: str = "cpu"
) -> Callable[[int], EnvBase]:
    """``seed -> env`` of ``task`` whose observations are normalised like the dataset's."""

    def make(seed: int) -> EnvBase:
        env = make_env(pair.family, task, seed=seed, device=device)  # a TransformedEnv: extend it
        env.append_transform(
            ObservationNorm(loc=dataset.obs_mean, scale=dataset.obs_std, in_keys=["observation"], standard_normal=True)
        )
        if reward_shift:
            env.append_transform(RewardScaling(loc=reward_shift, scale=1.0, in_keys=["reward"]))
        env.append_transform(RewardSum())
        return env

    return make


def evaluator(make_eval_env: Callable[[int], EnvBase], *, episodes: int, max_steps: int, seed: int):
    """``(agent, step) -> metrics`` on a fresh eval env seeded ``seed + step``.

    Seeding from the step (not from a call count) gives a resumed run the same
    evaluation episodes as an uninterrupted one.
    """

    def run(agent: Agent, step: int) -> dict[str, float]:
        env = make_eval_env(seed + step)
        try:
            return evaluate(env, agent.policy, episodes, max_steps)
        finally:
            env.close()

    return run


# ---------------------------------------------------------------------------- agents
def make_agent(algo: Mapping, network: Mapping, pair: TaskPair, *, compile: bool = False) -> Agent:
    """Build the learner ``algo.agent`` (default ``algo.name``) with sizes from the pair's env specs.

    Variants of one method (the ESR ablations) share its ``agent`` and differ in settings.
    """
    builder = agent_builder(algo.get("agent", algo["name"]))
    obs_dim, action_dim = env_dims(pair.family)
    return builder(algo, network, obs_dim, action_dim, compile=compile)


class FanOutLogger:
    """Sends every scalar to several TorchRL loggers (CSV plus TensorBoard or W&B)."""

    def __init__(self, loggers: list):
        self.loggers = loggers

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        for logger in self.loggers:
            logger.log_scalar(name, value, step=step)


def make_logger(logger_cfg: Mapping, run_dir: Path):
    """TorchRL's CSV logger under ``run_dir/logs`` (plots and summaries read it), plus
    ``logger.extra`` (``tensorboard`` or ``wandb``) when asked."""
    log_dir = str(run_dir / "logs")
    csv = get_logger("csv", logger_name=log_dir, experiment_name="metrics")
    if not logger_cfg.get("extra"):
        return csv
    extra = get_logger(
        logger_cfg["extra"], logger_name=log_dir, experiment_name="metrics", **logger_cfg.get("kwargs", {})
    )
    return FanOutLogger([csv, extra])


def seed_everything(seed: int) -> None:
    """Seed Python's, NumPy's and torch's global generators."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def set_threads(threads: int | None) -> None:
    """Use ``threads`` intra-op threads (``None``: PyTorch's default)."""
    if threads:
        torch.set_num_threads(threads)
