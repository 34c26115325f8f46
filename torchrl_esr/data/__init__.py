"""Offline datasets for ESR-O2O: Minari storage, UTDS/D4RL import, collection, replay buffers.

Every loader returns the TED transition layout described in :mod:`torchrl_esr.data.ted`.
"""

from torchrl_esr.data.buffers import (
    FINETUNE_MODES,
    FinetuneReplayBuffer,
    make_finetune_buffer,
    make_offline_buffer,
    make_online_buffer,
    relabel_dataset,
)
from torchrl_esr.data.collect import LEVELS, TD3Settings, collect_levels, dataset_id
from torchrl_esr.data.dataset import OfflineDataset, load_dataset
from torchrl_esr.data.errors import DatasetError
from torchrl_esr.data.importers import import_d4rl_hdf5, import_utds
from torchrl_esr.data.minari_io import read_minari, write_dataset, write_datasets
from torchrl_esr.data.ted import TRANSITION_KEYS, make_transitions

__all__ = [
    "FINETUNE_MODES",
    "LEVELS",
    "TRANSITION_KEYS",
    "DatasetError",
    "FinetuneReplayBuffer",
    "OfflineDataset",
    "TD3Settings",
    "collect_levels",
    "dataset_id",
    "import_d4rl_hdf5",
    "import_utds",
    "load_dataset",
    "make_finetune_buffer",
    "make_offline_buffer",
    "make_online_buffer",
    "make_transitions",
    "read_minari",
    "relabel_dataset",
    "write_dataset",
    "write_datasets",
]
