"""The project's own datasets as a stage of a grid: one job collects them, the others wait and read.

The levels of one offline task come from one collection run (:func:`collect_levels`), so
they share one lock, ``<root>/.locks/<namespace>/<family>-<task>-v<version>.lock``
(a ``filelock`` file lock, released by the OS if its holder dies). Whoever needs them
checks and collects while holding it; a job that finds it held waits, saying so, and
then finds the datasets written. The collection seed is a setting of its own
(``dataset.collect_seed``), never a run's seed, so every job of a grid asks for the same
data. The datasets are renamed into place complete, with checksums
(:func:`~torchrl_esr.data.minari_io.write_datasets`); a project id without them is
refused rather than read.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from filelock import FileLock, Timeout

from torchrl_esr.data.collect import TD3Settings, collect_levels, dataset_id, project_level
from torchrl_esr.data.dataset import NO_DATASET, OfflineDataset, load_dataset
from torchrl_esr.data.errors import DatasetError
from torchrl_esr.data.minari_io import minari_dataset_dir, minari_root

if TYPE_CHECKING:
    from torchrl_esr.envs import TaskPair

__all__ = ["collection_lock", "ensure_levels", "lock_path", "offline_dataset"]

logger = logging.getLogger(__name__)


def lock_path(family: str, task: str, *, version: int = 0, namespace: str = "esr", root=None) -> Path:
    """The lock file of the datasets ``<namespace>/<family>-<task>/*-v<version>``."""
    return minari_root(root) / ".locks" / namespace / f"{family}-{task}-v{version}.lock"


@contextlib.contextmanager
def collection_lock(family: str, task: str, *, version: int = 0, namespace: str = "esr", root=None):
    """Hold the lock of ``family``/``task``'s datasets for the block, waiting while another process holds it."""
    path = lock_path(family, task, version=version, namespace=namespace, root=root)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = FileLock(path)
    try:
        lock.acquire(timeout=0)
    except Timeout:
        logger.warning(
            "Another job is collecting the datasets %s/%s-%s (lock %s held); waiting for it to finish.",
            namespace,
            family,
            task,
            path,
        )
        lock.acquire()
    try:
        yield
    finally:
        lock.release()


def ensure_levels(
    family: str,
    task: str,
    levels: Iterable[str],
    frames: int,
    seed: int = 0,
    root: str | os.PathLike | None = None,
    *,
    version: int = 0,
    namespace: str = "esr",
    overwrite: bool = False,
    **kwargs,
) -> dict[str, Path]:
    """The folders of ``levels`` of ``family``/``task``, collected first if one is missing (or ``overwrite``).

    The check and the collection (every level of the task, one :func:`collect_levels`
    run with ``frames``, ``seed`` and ``kwargs``) happen under :func:`collection_lock`:
    of parallel callers, one collects and the others wait, then find the datasets.
    """
    with collection_lock(family, task, version=version, namespace=namespace, root=root):
        paths = {
            level: minari_dataset_dir(dataset_id(family, task, level, version, namespace), root) for level in levels
        }
        if overwrite or not all(path.exists() for path in paths.values()):
            collect_levels(
                family, task, frames, seed, root, version=version, namespace=namespace, overwrite=overwrite, **kwargs
            )
    return paths


def offline_dataset(dataset_cfg: Mapping, pair: TaskPair) -> OfflineDataset:
    """Load M_i's dataset, collecting it first when missing and ``collect_if_missing`` is set.

    ``kind: none`` (``dataset=none``) reads nothing: :meth:`OfflineDataset.empty`. A project
    dataset (``source`` unset) is read only once complete and checked against the config's
    collection settings; another job collecting it is waited for.
    """
    from torchrl_esr.envs import env_dims

    obs_dim, action_dim = env_dims(pair.family)
    if dataset_cfg.get("kind") == NO_DATASET:
        return OfflineDataset.empty(obs_dim, action_dim)
    namespace = dataset_cfg.get("namespace", "esr")
    root = dataset_cfg.get("root")
    is_project_id = not dataset_cfg.get("source")
    if is_project_id:
        level = project_level(pair.family, dataset_cfg["level"])
        source = dataset_id(pair.family, pair.offline_task, level, namespace=namespace)
        seed = dataset_cfg.get("collect_seed", 0)
        if dataset_cfg.get("collect_if_missing"):
            collect = dict(dataset_cfg.get("collect") or {})
            td3 = collect.pop("td3", None)
            if td3 is not None:
                collect["settings"] = TD3Settings(**td3)
            ensure_levels(
                pair.family,
                pair.offline_task,
                [level],
                dataset_cfg["collect_frames"],
                seed,
                root,
                namespace=namespace,
                **collect,
            )
        else:
            lock = lock_path(pair.family, pair.offline_task, namespace=namespace, root=root)
            if not minari_dataset_dir(source, root).exists() and lock.exists():
                with collection_lock(pair.family, pair.offline_task, namespace=namespace, root=root):
                    pass  # a collect stage may be writing it: wait for it to finish
            if not minari_dataset_dir(source, root).exists():
                raise DatasetError(
                    f"The offline dataset {source} does not exist under {minari_dataset_dir(source, root).parent}. "
                    f"Make it with\n    python recipes/collect_dataset.py env={pair.name} "
                    f"frames={dataset_cfg['collect_frames']} seed={seed} namespace={namespace}"
                    + (f" root={root}" if root else "")
                    + "\nor rerun with dataset.collect_if_missing=true, or point dataset.source at a UTDS folder, "
                    "a D4RL .hdf5 file or a Minari id."
                )
    else:
        source = dataset_cfg["source"]
    dataset = load_dataset(
        source,
        root=root,
        expected_obs_dim=obs_dim,
        expected_action_dim=action_dim,
        drop_invalid=dataset_cfg.get("drop_invalid", False),
        require_checksums=is_project_id,
    )
    if is_project_id:
        _check_collection_settings(dataset, dataset_cfg)
    return dataset


def _check_collection_settings(dataset: OfflineDataset, dataset_cfg: Mapping) -> None:
    """Refuse a project dataset collected with another seed, other frames or TD3 settings than asked for.

    The dataset id does not encode the collection seed or budget, so without this check a
    changed ``dataset.collect_seed``, ``dataset.collect_frames`` or ``dataset.collect.td3``
    would silently reuse the old data.
    """
    algorithm = dataset.metadata.get("algorithm")
    if algorithm not in ("td3", "scripted"):
        return
    wanted = {"seed": dataset_cfg.get("collect_seed", 0)}
    stored = {"seed": dataset.metadata.get("seed")}
    if algorithm == "td3":
        td3 = (dataset_cfg.get("collect") or {}).get("td3") or {}
        wanted |= {
            "frames": dataset_cfg["collect_frames"],
            **{f"td3.{k}": v for k, v in dataclasses.asdict(TD3Settings(**td3)).items()},
        }
        stored |= {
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
            f"({'; '.join(differences)}). Fix: to use this dataset, set dataset.collect_frames, "
            f"dataset.collect.td3 and dataset.collect_seed to its settings; to collect one with the new "
            f"settings, give them their own namespace (dataset.namespace=<name>)."
        )
