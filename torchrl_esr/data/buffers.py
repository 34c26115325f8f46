"""Replay buffers for the two phases: offline pre-training and online fine-tuning.

Fine-tuning data modes (`docs/method.md` section 2.5, ``finetune.data``):

- ``online``: only transitions collected in M_j;
- ``relabeled``: the offline transitions with their rewards recomputed for M_j from the
  stored physics states, mixed 50/50 with online transitions;
- ``symmetric``: offline and online transitions 50/50 (RLPD), for AntMaze where the
  reward does not change.

The 50/50 split is torchrl's :class:`~torchrl.data.OfflineToOnlineReplayBuffer`: every
batch holds exactly ``round(offline_fraction * batch_size)`` offline rows.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import (
    ImmutableDatasetWriter,
    LazyTensorStorage,
    OfflineToOnlineReplayBuffer,
    ReplayBuffer,
    TensorDictReplayBuffer,
    TensorStorage,
)
from torchrl.envs.transforms import ExcludeTransform, Transform

from torchrl_esr.data.dataset import OfflineDataset
from torchrl_esr.data.errors import DatasetError
from torchrl_esr.data.names import FINETUNE_MODES
from torchrl_esr.data.ted import TRANSITION_KEYS

__all__ = [
    "FINETUNE_MODES",
    "FinetuneReplayBuffer",
    "KeepKeysOnWrite",
    "make_finetune_buffer",
    "make_offline_buffer",
    "make_online_buffer",
    "relabel_dataset",
]

Relabel = tuple[str, str] | Callable[[np.ndarray, np.ndarray], np.ndarray]


class KeepKeysOnWrite(Transform):
    """Replay-buffer transform that stores only ``keys`` of what is written.

    A replay buffer applies ``transform.inv`` on ``extend``/``add`` and ``transform`` on
    ``sample``; this one selects on write and leaves reads untouched, so collector
    extras (``("collector", "traj_ids")``, root flags, ...) never reach the storage.
    """

    def __init__(self, keys: Sequence):
        super().__init__()
        self.keys = list(keys)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        missing = [k for k in self.keys if k not in tensordict.keys(include_nested=True)]
        if missing:
            raise KeyError(
                f"online data lack the keys {missing}; the buffer stores {self.keys}. Fix: "
                "extend it with TED transitions (what a torchrl Collector yields)."
            )
        return tensordict.select(*self.keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict


def make_offline_buffer(
    dataset: OfflineDataset, batch_size: int, *, device: torch.device | str = "cpu"
) -> TensorDictReplayBuffer:
    """An immutable buffer sampling ``batch_size`` random transitions of ``dataset``.

    Samples carry every key of ``dataset.data`` plus the sampler's ``index``;
    ``extend`` raises (the writer is torchrl's ``ImmutableDatasetWriter``).
    Observations are not normalised here: use ``dataset.normalize``.
    """
    return TensorDictReplayBuffer(
        storage=TensorStorage(dataset.data.to(device)),
        writer=ImmutableDatasetWriter(),
        batch_size=batch_size,
    )


def make_online_buffer(
    capacity: int,
    batch_size: int,
    *,
    device: torch.device | str = "cpu",
    keys: Sequence | None = TRANSITION_KEYS,
) -> TensorDictReplayBuffer:
    """A growing buffer (``LazyTensorStorage`` of ``capacity`` rows) for online transitions.

    Args:
        capacity: the most transitions kept (oldest overwritten after that).
        batch_size: default ``sample()`` size.
        device: where the storage lives.
        keys: the keys stored from what is written (default: the TED transition keys
            the losses read, which :func:`make_finetune_buffer` needs); ``None`` keeps all.
    """
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(capacity, device=device),
        batch_size=batch_size,
        transform=KeepKeysOnWrite(keys) if keys is not None else None,
    )


def relabel_dataset(dataset: OfflineDataset, relabel: Relabel) -> OfflineDataset:
    """A copy of ``dataset`` whose ``("next", "reward")`` is recomputed for another task.

    Args:
        dataset: transitions with ``("next", "physics")`` (DMC data of this project or
            UTDS folders).
        relabel: ``(family, task)`` for :func:`torchrl_esr.envs.relabel_rewards`, or a
            callable ``(next_physics [N, P], action [N, A]) -> rewards [N]``. The reward
            of a transition is that of the state it leads to.
    """
    if ("next", "physics") not in dataset.data.keys(include_nested=True):
        raise DatasetError(
            f"dataset {dataset.dataset_id} stores no physics state, so its rewards cannot be "
            "recomputed. Fix: use finetune data 'online' or 'symmetric', or a DMC dataset "
            "collected by recipes/collect_dataset.py (which keeps physics)."
        )
    if callable(relabel):
        reward_fn = relabel
    else:
        from torchrl_esr.envs import relabel_rewards

        family, task = relabel
        reward_fn = lambda physics, action: relabel_rewards(family, task, physics, action)  # noqa: E731
    data = dataset.data
    rewards = reward_fn(data["next", "physics"].cpu().numpy(), data["action"].cpu().numpy())  # [N]
    rewards = torch.as_tensor(np.asarray(rewards, dtype=np.float32)).reshape(-1, 1)  # [N, 1]
    if rewards.shape[0] != len(dataset):
        raise DatasetError(
            f"the relabelling function returned {rewards.shape[0]} rewards for {len(dataset)} "
            "transitions. Fix: return one reward per physics row."
        )
    relabeled = data.clone(recurse=False)
    relabeled["next"] = data["next"].clone(recurse=False)
    relabeled["next", "reward"] = rewards.to(data.device)
    label = relabel if not callable(relabel) else getattr(relabel, "__name__", "callable")
    return OfflineDataset(
        relabeled,
        dataset.obs_mean,
        dataset.obs_std,
        dataset.dataset_id,
        dataset.source,
        {**dataset.metadata, "relabeled_for": list(label) if isinstance(label, tuple) else label},
    )


def _index_dropper() -> ExcludeTransform:
    """The transform that removes the ``index`` key from every fine-tuning batch.

    This is the one place that handles torchrl's ``index`` key. A
    ``TensorDictReplayBuffer`` writes ``index`` into sampled batches and also into its
    storage (torchrl 0.15), while ``OfflineToOnlineReplayBuffer`` reads its online side
    through a plain ``ReplayBuffer`` over that storage and joins both sides with
    ``torch.cat``, which needs identical keys. So both sides keep ``index`` (the offline
    side is a ``TensorDictReplayBuffer`` too) and this transform, applied to the joined
    batch, drops it: a batch holds exactly the stored transition keys.
    """
    return ExcludeTransform("index")


class FinetuneReplayBuffer:
    """The buffer fine-tuning samples from, for one of :data:`FINETUNE_MODES`.

    ``sample()`` returns ``batch_size`` rows with exactly the keys the online buffer
    stores (default :data:`~torchrl_esr.data.ted.TRANSITION_KEYS`); in the mixed modes
    the first ``round(offline_fraction * batch_size)`` rows are offline, the rest online
    (all offline while the online buffer is still empty). ``extend`` writes to the
    online buffer, as does extending that buffer directly.
    """

    def __init__(
        self,
        mode: str,
        online_buffer: TensorDictReplayBuffer,
        offline_data: TensorDictBase | None,
        *,
        batch_size: int,
        offline_fraction: float,
    ):
        self.mode = mode
        self.online_buffer = online_buffer
        self.batch_size = batch_size
        self._mixer = None
        if mode == "online":
            self._online_reader = ReplayBuffer(
                storage=online_buffer.storage, batch_size=batch_size, transform=_index_dropper()
            )
        else:
            offline = TensorDictReplayBuffer(storage=TensorStorage(offline_data), writer=ImmutableDatasetWriter())
            self._mixer = OfflineToOnlineReplayBuffer(
                offline,
                online_storage=online_buffer.storage,
                offline_fraction=offline_fraction,
                batch_size=batch_size,
                transform=_index_dropper(),
            )

    @property
    def offline_fraction(self) -> float:
        """Share of each batch drawn from offline data (0 in ``online`` mode)."""
        return self._mixer.offline_fraction if self._mixer is not None else 0.0

    def extend(self, data: TensorDictBase) -> torch.Tensor:
        """Add online transitions (to the online buffer)."""
        return self.online_buffer.extend(data)

    def sample(self, batch_size: int | None = None) -> TensorDictBase:
        """A batch of ``batch_size`` (default: the constructor's) transitions."""
        batch_size = batch_size or self.batch_size
        if self._mixer is None:
            return self._online_reader.sample(batch_size)
        return self._mixer.sample(batch_size)

    def __len__(self) -> int:
        return len(self._mixer) if self._mixer is not None else len(self.online_buffer)


def make_finetune_buffer(
    mode: str,
    online_buffer: TensorDictReplayBuffer,
    offline_dataset: OfflineDataset | None = None,
    *,
    batch_size: int,
    relabel: Relabel | None = None,
    offline_fraction: float = 0.5,
) -> FinetuneReplayBuffer:
    """The fine-tuning buffer of ``mode`` (``online``, ``relabeled`` or ``symmetric``).

    Args:
        mode: one of :data:`FINETUNE_MODES`.
        online_buffer: from :func:`make_online_buffer` (its stored keys are the keys of
            every batch; offline rows are cut to the same keys).
        offline_dataset: required by ``relabeled`` and ``symmetric``.
        batch_size: default ``sample()`` size.
        relabel: for ``relabeled``, ``(family, task)`` of M_j or a callable (see
            :func:`relabel_dataset`).
        offline_fraction: offline share of a mixed batch (`docs/method.md` section 2.5: 0.5).

    Raises:
        ValueError: unknown mode, or missing offline dataset / relabel target.
        DatasetError: the offline data lack a key the online buffer stores, or physics
            for ``relabeled``.
    """
    if mode not in FINETUNE_MODES:
        raise ValueError(f"unknown fine-tuning data mode {mode!r}. Fix: use one of {FINETUNE_MODES}.")
    if mode == "online":
        return FinetuneReplayBuffer(mode, online_buffer, None, batch_size=batch_size, offline_fraction=0.0)
    if offline_dataset is None:
        raise ValueError(f"fine-tuning mode {mode!r} mixes offline data. Fix: pass offline_dataset.")
    if mode == "relabeled":
        if relabel is None:
            raise ValueError("mode 'relabeled' needs relabel=(family, task) of M_j or a callable.")
        offline_dataset = relabel_dataset(offline_dataset, relabel)
    keys = _stored_keys(online_buffer)
    missing = [k for k in keys if k not in offline_dataset.data.keys(include_nested=True)]
    if missing:
        raise DatasetError(
            f"offline dataset {offline_dataset.dataset_id} lacks the keys {missing} that the "
            "online buffer stores. Fix: build the online buffer with keys the dataset has "
            "(make_online_buffer(..., keys=...))."
        )
    offline_data = offline_dataset.data.select(*keys).to(online_buffer.storage.device)
    return FinetuneReplayBuffer(
        mode, online_buffer, offline_data, batch_size=batch_size, offline_fraction=offline_fraction
    )


def _stored_keys(online_buffer: TensorDictReplayBuffer) -> list:
    """The keys ``online_buffer`` keeps (its :class:`KeepKeysOnWrite`), else the TED ones."""
    transform = online_buffer.transform
    for t in [transform, *getattr(transform, "transforms", [])]:
        if isinstance(t, KeepKeysOnWrite):
            return t.keys
    return list(TRANSITION_KEYS)
