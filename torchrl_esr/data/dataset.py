"""``OfflineDataset`` and ``load_dataset``: one entry point for every accepted layout."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
import torch
from tensordict import TensorDict

from torchrl_esr.data.errors import ACCEPTED_LAYOUTS, COLLECT_COMMAND, DatasetError
from torchrl_esr.data.importers import find_utds_episodes, import_d4rl_hdf5, import_utds
from torchrl_esr.data.minari_io import (
    is_minari_dir,
    minari_dataset_dir,
    minari_root,
    open_hdf5,
    read_minari,
)
from torchrl_esr.data.names import NO_DATASET
from torchrl_esr.data.ted import make_transitions
from torchrl_esr.data.validation import validate_transitions

__all__ = ["NO_DATASET", "OBS_STD_FLOOR", "OfflineDataset", "load_dataset"]

# Observation dimensions that (almost) never change get this std, so normalising them
# does not blow up tiny numerical noise.
OBS_STD_FLOOR = 1e-3


@dataclass
class OfflineDataset:
    """Offline transitions with the observation statistics used to normalise them.

    Attributes:
        data: TED transitions (:mod:`torchrl_esr.data.ted`), batch ``[N]``.
        obs_mean, obs_std: per-dimension mean and std of ``data["observation"]``,
            ``[obs_dim]`` float32; ``obs_std`` is floored at :data:`OBS_STD_FLOOR`.
        dataset_id: the Minari id, or the file/folder name for imported data.
        source: where the data were read from (a path).
        metadata: facts stored with the dataset (level, mean return, family, task, ...).
    """

    data: TensorDict
    obs_mean: torch.Tensor
    obs_std: torch.Tensor
    dataset_id: str
    source: str
    metadata: dict = field(default_factory=dict)

    @classmethod
    def from_transitions(
        cls, data: TensorDict, *, dataset_id: str, source: str = "", metadata: dict | None = None
    ) -> OfflineDataset:
        """Wrap TED transitions, computing the observation statistics from them."""
        obs = data["observation"].double()  # [N, d]
        mean = obs.mean(0)
        std = obs.std(0, correction=0).clamp_min(OBS_STD_FLOOR)
        return cls(data, mean.float(), std.float(), dataset_id, source or dataset_id, dict(metadata or {}))

    @classmethod
    def empty(cls, obs_dim: int, action_dim: int) -> OfflineDataset:
        """No transitions and the identity normalisation (mean 0, std 1): the data of a run that
        learns from scratch (``dataset=none``)."""
        data = make_transitions(
            observation=np.zeros((0, obs_dim)),
            action=np.zeros((0, action_dim)),
            reward=np.zeros(0),
            next_observation=np.zeros((0, obs_dim)),
            terminated=np.zeros(0, dtype=bool),
            truncated=np.zeros(0, dtype=bool),
            episode=np.zeros(0),
        )
        return cls(data, torch.zeros(obs_dim), torch.ones(obs_dim), NO_DATASET, NO_DATASET)

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        """``(obs - obs_mean) / obs_std`` on ``obs``'s device, for any leading shape."""
        return (obs - self.obs_mean.to(obs.device)) / self.obs_std.to(obs.device)

    @property
    def obs_dim(self) -> int:
        """Size of an observation."""
        return self.data["observation"].shape[-1]

    @property
    def action_dim(self) -> int:
        """Size of an action."""
        return self.data["action"].shape[-1]

    def __len__(self) -> int:
        return self.data.batch_size[0]


def _is_d4rl_file(path: Path) -> bool:
    """Whether an hdf5 file has D4RL's flat ``observations`` array at its top level."""
    with open_hdf5(path) as file:
        try:
            return isinstance(file.get("observations"), h5py.Dataset)
        except (KeyError, OSError, RuntimeError, TypeError, ValueError) as err:
            raise DatasetError(
                f"cannot read {path}: the hdf5 file is corrupt ({type(err).__name__}: {err}). Fix: copy it again."
            ) from err


def _read_source(path: Path, require_checksums: bool) -> tuple[TensorDict, dict, str]:
    """Read an existing path in whichever accepted layout it has."""
    if path.is_dir():
        if is_minari_dir(path):
            data, meta = read_minari(path, require_checksums=require_checksums)
            return data, meta, meta.get("dataset_id", path.name)
        if find_utds_episodes(path):
            return import_utds(path), {"format": "utds"}, path.name
        if (path / "data").is_dir():
            raise DatasetError(
                f"{path} looks like an incomplete Minari dataset (no data/main_data.hdf5). "
                f"Fix: delete it and collect it again with {COLLECT_COMMAND}."
            )
    elif path.suffix in (".hdf5", ".h5"):
        if path.name == "main_data.hdf5" and is_minari_dir(path.parent.parent):
            return _read_source(path.parent.parent, require_checksums)
        if _is_d4rl_file(path):
            return import_d4rl_hdf5(path), {"format": "d4rl"}, path.stem
    raise DatasetError(
        f"{path} is not in an accepted dataset layout. Accepted layouts:\n{ACCEPTED_LAYOUTS}\n"
        f"Fix: point at one of those, or collect a dataset with {COLLECT_COMMAND}."
    )


def load_dataset(
    source: str | os.PathLike,
    *,
    root: str | os.PathLike | None = None,
    expected_obs_dim: int | None = None,
    expected_action_dim: int | None = None,
    drop_invalid: bool = False,
    require_checksums: bool = False,
) -> OfflineDataset:
    """Load and validate an offline dataset from any accepted layout.

    Args:
        source: a Minari id (looked up under ``root`` or ``$MINARI_DATASETS_PATH``), a
            Minari dataset folder, a UTDS/ExORL episode folder, or a D4RL ``.hdf5`` file.
        root: Minari datasets folder for ids.
        expected_obs_dim, expected_action_dim: the target environment's sizes; a
            mismatch raises.
        drop_invalid: drop transitions with NaN/Inf (with a warning) instead of raising.
        require_checksums: the source must be a Minari dataset with recorded checksums
            (this project's own ids: a dataset without them was never finished).

    Raises:
        DatasetError: missing source, unknown layout, corrupt/truncated/empty files (or
            files that differ from their checksums), size mismatch or non-finite values.
    """
    path = Path(source)
    if not path.exists():
        candidate = minari_dataset_dir(str(source), root)
        if not candidate.exists():
            raise DatasetError(
                f"no dataset {str(source)!r}: it is neither an existing path nor a Minari id "
                f"under {minari_root(root)}. Accepted layouts:\n{ACCEPTED_LAYOUTS}\n"
                f"Fix: collect it with {COLLECT_COMMAND} (or set root / "
                "$MINARI_DATASETS_PATH to the folder that holds it)."
            )
        path = candidate
    if require_checksums and not is_minari_dir(path):
        raise DatasetError(
            f"{path} is not a complete Minari dataset (no data/main_data.hdf5). Fix: delete it and "
            f"collect it again with {COLLECT_COMMAND}."
        )
    data, metadata, dataset_id = _read_source(path, require_checksums)
    data = validate_transitions(
        data,
        source=str(source),
        expected_obs_dim=expected_obs_dim,
        expected_action_dim=expected_action_dim,
        drop_invalid=drop_invalid,
    )
    return OfflineDataset.from_transitions(data, dataset_id=dataset_id, source=str(path), metadata=metadata)
