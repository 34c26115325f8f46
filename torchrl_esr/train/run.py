"""A recipe's run under Hydra: which folder it owns, whether it resumes, how many threads.

:func:`open_run` and :func:`run_threads` are the one place that reads Hydra's runtime: in a single run the folder
is ``run_dir``; in a grid (``-m``) it is the grid point's own folder, ``hydra.sweep.dir``
plus a subfolder named from the point's overrides, the same on every requeue, and
``resume`` defaults to ``auto``. A resumed run continues with the settings it was started
with, as :class:`~torchrl_esr.runs.run_dir.RunDirectory` decides on its stored files and the schema's
roles (:func:`resume_rules`); :func:`exit_on_user_error` makes a
setting or dataset to fix end the command with its message alone.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import OmegaConf

from torchrl_esr.config.choices import PretrainedNormalization
from torchrl_esr.config.paths import absolute_overrides, absolute_paths
from torchrl_esr.config.schema import added_settings, resumable_settings
from torchrl_esr.errors import ConfigError, DatasetError
from torchrl_esr.runs.run_dir import ResumeRules, RunDirectory
from torchrl_esr.train.seeding import job_threads

if TYPE_CHECKING:
    from torchrl_esr.config.schema import RunConfig
    from torchrl_esr.data import OfflineDataset
    from torchrl_esr.train.agent import Agent

__all__ = [
    "PackedRuns",
    "PretrainedIO",
    "exit_on_user_error",
    "open_run",
    "open_seed_runs",
    "pretrained_io",
    "run_dataset",
    "run_threads",
]

USER_ERROR_STATUS = 2  # the exit status of a command stopped by a setting or dataset to fix


def exit_on_user_error(task: Callable[..., object]) -> Callable[..., object]:
    """Decorate a recipe's task function (under ``@hydra.main``): a :class:`ConfigError` or
    :class:`DatasetError`, a setting or dataset for the user to fix (or torchrl's ``CheckpointError``:
    a run's checkpoints all damaged), prints its message alone on stderr and exits with status 2,
    where Hydra would print a traceback first.

    In a grid (``-m``) the error is raised as before: the launcher records it and goes on
    with the other points (the run folder's log names it).
    """

    @functools.wraps(task)
    def run(*args, **kwargs):
        try:
            return task(*args, **kwargs)
        except (ConfigError, DatasetError, *_checkpoint_error()) as error:
            if HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN:
                raise
            print(f"{type(error).__name__}: {error}", file=sys.stderr)
            sys.exit(USER_ERROR_STATUS)

    return run


def resume_rules() -> ResumeRules:
    """What the schema's roles say about resuming: the top-level settings a resumed run may change, and
    the value of each setting added since a run was stored."""
    return ResumeRules(may_change=resumable_settings(), absent=added_settings())


def _checkpoint_error() -> tuple[type[Exception], ...]:
    """torchrl's ``CheckpointError`` (every checkpoint of a resumed run damaged), if torchrl is loaded."""
    checkpoint = sys.modules.get("torchrl.checkpoint")
    return (checkpoint.CheckpointError,) if checkpoint is not None else ()


def _hydra():
    """Hydra's runtime config (``None`` outside a Hydra run) and whether this job is a grid's point."""
    hydra = HydraConfig.get() if HydraConfig.initialized() else None
    return hydra, hydra is not None and hydra.mode == RunMode.MULTIRUN


def run_threads(config: Mapping) -> int | None:
    """This job's intra-op threads (:func:`~torchrl_esr.train.seeding.job_threads`): the command line's
    ``threads`` if set (a resumed run may change it), else the CPUs its launcher gave it."""
    hydra, in_grid = _hydra()
    return job_threads(config.get("threads"), OmegaConf.to_container(hydra.launcher, resolve=True) if in_grid else None)


def open_run(config: dict) -> RunDirectory:
    """Claim this job's run folder (see :class:`~torchrl_esr.runs.run_dir.RunDirectory`).

    ``config["run_dir"]`` is set to the folder actually used. Its path settings are made absolute from the
    command's working directory (:mod:`torchrl_esr.config.paths`). In a single run, a run found there is
    resumed with its own settings (its ``config.yaml``): ``run.config`` is the config to go on with, and a
    command-line override that changes a setting is refused by name. A grid's point is resumed by the
    grid's command, whose config must equal the run's.
    """
    hydra, in_grid = _hydra()
    if in_grid:
        config["run_dir"] = hydra.runtime.output_dir
    base = hydra.runtime.cwd if hydra is not None else os.getcwd()  # where the user started the command
    config.update(absolute_paths(config, base))  # relative folders and files from there, once
    given = absolute_overrides(hydra.overrides.task, config, base) if hydra is not None else None
    return RunDirectory.open(
        config["run_dir"],
        config,
        resume=config.get("resume"),
        in_grid=in_grid,
        overrides=given,
        rules=resume_rules(),
    )


@dataclasses.dataclass(frozen=True)
class PackedRuns:
    """The runs of ``seeds=[...]``: one ordinary run per seed, ``path/seed=<s>``."""

    path: Path
    seeds: tuple[int, ...]
    runs: tuple[RunDirectory, ...]

    @property
    def begun(self) -> bool:
        """Some seed's run is recorded: a stop now leaves the pack to resume."""
        return any(run.begun for run in self.runs)


def open_seed_runs(config: dict) -> PackedRuns:
    """Claim the run folders of ``config["seeds"]``: ``<folder>/seed=<s>`` under the folder :func:`open_run`
    would claim (``run_dir``, or the grid point's), each opened as that seed's own run would be. Its
    ``config.yaml`` holds ``seed: s`` (and ``seeds: null``), its ``overrides.yaml`` the command line with
    ``seed=<s>`` for ``seeds=`` (and its own folder for a ``run_dir`` given), so it reads, resumes and reports as
    a separate run.
    A folder that cannot be claimed releases those claimed before it.
    """
    from torchrl_esr.grid_launch import swept_keys

    hydra, in_grid = _hydra()
    if in_grid and "seed" in (swept_keys(hydra) or ()):
        listed = ",".join(map(str, config["seeds"]))
        raise ConfigError(
            f"seeds=[{listed}] packs each grid point's seeds into one job, but this grid also sweeps seed (the "
            "command line or the experiment's hydra.sweeper.params), so every point would train all of them. Fix: "
            f"sweep one seed (hydra.sweeper.params.seed={config['seeds'][0]}), or drop seeds= to run them as points."
        )
    base = hydra.runtime.cwd if hydra is not None else os.getcwd()
    folder = Path(hydra.runtime.output_dir if in_grid else config["run_dir"])
    folder = folder if folder.is_absolute() else Path(base) / folder
    given = absolute_overrides(hydra.overrides.task, config, base) if hydra is not None else None
    seeds = tuple(config["seeds"])
    runs: list[RunDirectory] = []
    try:
        for seed in seeds:
            run_dir = folder / f"seed={seed}"
            seed_config = {**config, "seed": seed, "seeds": None, "run_dir": str(run_dir)}
            seed_config.update(absolute_paths(seed_config, base))
            overrides = None if given is None else _seed_overrides(given, seed, run_dir)
            runs.append(
                RunDirectory.open(
                    run_dir, seed_config, resume=config.get("resume"), in_grid=in_grid, overrides=overrides,
                    rules=resume_rules(),
                )
            )  # fmt: skip
    except BaseException:
        for run in runs:
            run.close()
        raise
    return PackedRuns(folder, seeds, tuple(runs))


def _seed_overrides(given: list[str], seed: int, run_dir: Path) -> list[str]:
    """A pack's command line as the seed's own run would have it: ``seed=<s>`` for ``seeds=``, and a ``run_dir``
    given named as the seed's folder (quoted: its ``seed=<s>`` holds an ``=``, which Hydra's grammar reads
    only in a quoted value; a grid's command names no ``run_dir``)."""
    kept = []
    for override in given:
        key = override.partition("=")[0].lstrip("+~")
        if key == "run_dir":
            kept.append(f"run_dir='{run_dir}'")
        elif key not in ("seeds", "seed"):
            kept.append(override)
    return [*kept, f"seed={seed}"]


def run_dataset(dataset: OfflineDataset, settings: RunConfig) -> OfflineDataset:
    """``dataset`` with the normalisation this run uses: its own statistics, or, with
    ``pretrained=PATH pretrained_normalization=saved``, those the pre-trained agent was trained with."""
    if settings.pretrained and settings.pretrained_normalization is PretrainedNormalization.saved:
        from torchrl_esr.runs.pretrained import read_pretrained

        saved = read_pretrained(settings.pretrained)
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
    """The :class:`PretrainedIO` of ``agent`` trained on ``dataset`` with ``config``, in its plain form
    (``config.yaml``'s), which the pre-training's identity is hashed from as stored."""
    from torchrl_esr.runs.pretrained import check_pretrained, load_pretrained, save_pretrained
    from torchrl_esr.train.pretraining_identity import pretrained_identity

    identity = pretrained_identity(config)
    statistics = {"dataset_id": dataset.dataset_id, "obs_mean": dataset.obs_mean, "obs_std": dataset.obs_std}
    normalization = PretrainedNormalization[config["pretrained_normalization"]]  # config.yaml holds a choice's name
    saved_normalization = normalization is PretrainedNormalization.saved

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
