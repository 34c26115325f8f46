"""A recipe's run under Hydra: which folder it owns, whether it resumes, how many threads.

:func:`open_run` is the one place that reads Hydra's runtime: in a single run the folder
is ``run_dir``; in a grid (``-m``) it is the grid point's own folder, ``hydra.sweep.dir``
plus a subfolder named from the point's overrides, the same on every requeue, and
``resume`` defaults to ``auto``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import OmegaConf

from torchrl_esr.data import OfflineDataset
from torchrl_esr.train.agent import Agent
from torchrl_esr.train.pretrained import check_pretrained, load_pretrained, read_pretrained, save_pretrained
from torchrl_esr.train.run_dir import RunDirectory
from torchrl_esr.train.seeding import job_threads
from torchrl_esr.train.shared_pretraining import pretraining_algo_settings, pretraining_env_settings

__all__ = ["PretrainedIO", "open_run", "pretrained_io", "run_dataset"]

IDENTITY_IGNORES = ("lr",)  # beyond the online-only settings, what a fine-tuning may change without pre-training again


def open_run(config: dict) -> RunDirectory:
    """Claim this job's run folder (see :class:`~torchrl_esr.train.run_dir.RunDirectory`).

    ``config["run_dir"]`` is set to the folder actually used, and the returned run's
    ``threads`` to :func:`~torchrl_esr.train.seeding.job_threads` of the launcher.
    """
    hydra = HydraConfig.get() if HydraConfig.initialized() else None
    in_grid = hydra is not None and hydra.mode == RunMode.MULTIRUN
    if in_grid:
        config["run_dir"] = hydra.runtime.output_dir
    launcher = OmegaConf.to_container(hydra.launcher, resolve=True) if in_grid else None
    return RunDirectory.open(
        config["run_dir"],
        config,
        resume=config.get("resume"),
        in_grid=in_grid,
        threads=job_threads(config.get("threads"), launcher),
        overrides=list(hydra.overrides.task) if hydra is not None else None,
    )


def run_dataset(dataset: OfflineDataset, config: Mapping) -> OfflineDataset:
    """``dataset`` with the normalisation this run uses: its own statistics, or, with
    ``pretrained=PATH pretrained_normalization=saved``, those the pre-trained agent was trained with."""
    if config.get("pretrained") and config.get("pretrained_normalization") == "saved":
        saved = read_pretrained(config["pretrained"])
        return dataclasses.replace(dataset, obs_mean=saved.obs_mean, obs_std=saved.obs_std)
    return dataset


@dataclasses.dataclass(frozen=True)
class PretrainedIO:
    """A run's ``pretrained.pt`` operations, each tagged with what the agent is trained on.

    Attributes:
        save: write the agent's pre-trained modules to a path (not over an existing file).
        load: load a path into the agent, after ``check``.
        check: refuse a path that does not fit this run (missing, damaged, other settings or
            dataset), loading nothing: the recipe calls it before the run folder is written.
    """

    save: Callable[[Path], None]
    load: Callable[[Path], None]
    check: Callable[[Path], None]


def pretrained_io(agent: Agent, dataset: OfflineDataset, config: Mapping) -> PretrainedIO:
    """The :class:`PretrainedIO` of ``agent`` trained on ``dataset`` with ``config``."""
    algo = {k: v for k, v in pretraining_algo_settings(config["algo"]).items() if k not in IDENTITY_IGNORES}
    env = pretraining_env_settings(config["env"])  # any pair with the same M_i may fine-tune it
    identity = {"env": env, "algo": algo, "network": config["network"]}
    statistics = {"dataset_id": dataset.dataset_id, "obs_mean": dataset.obs_mean, "obs_std": dataset.obs_std}
    saved_normalization = config.get("pretrained_normalization") == "saved"

    def save(path: Path) -> None:
        if not path.exists():  # a resumed run has written it already
            save_pretrained(path, agent.state_modules(), identity=identity, **statistics)

    def load(path: Path) -> None:
        load_pretrained(
            path, agent.state_modules(), identity=identity, **statistics, use_saved_normalization=saved_normalization
        )

    def check(path: Path) -> None:
        check_pretrained(
            path, agent.state_modules(), identity=identity, **statistics, use_saved_normalization=saved_normalization
        )

    return PretrainedIO(save, load, check)
