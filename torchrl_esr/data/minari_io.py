"""Write TED transitions as Minari datasets and read Minari datasets back, exactly.

A dataset ``<id>`` lives at ``<root>/<id>/data/main_data.hdf5`` (Minari's hdf5 format),
``root`` being the argument or ``$MINARI_DATASETS_PATH``. One Minari episode holds
``T + 1`` observations and ``T`` actions, rewards and flags; per-state extras such as the
DMC ``physics`` state go in the episode's ``infos`` with ``T + 1`` rows as well (Minari's
convention: row 0 is the reset info), so ``physics[t]`` and ``("next", "physics")[t]``
are rows ``t`` and ``t + 1``. Keys that exist only under ``next`` (for example
``("next", "success")``) are stored with a zero row 0. What this package adds to Minari's
own metadata sits under its ``"esr"`` key.

Reading uses h5py directly rather than torchrl's
``MinariExperienceReplay(..., load_from_local_minari=True)``: in torchrl 0.15 that path
returns all-zero tensors (it calls ``td_data.memmap_like(...)``, which allocates an empty
memmap, after filling ``td_data``), see ``tests/data/test_minari_io.py``.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import shutil
import uuid
import warnings
from pathlib import Path

import gymnasium as gym
import h5py
import numpy as np
import torch
from tensordict import TensorDict

from torchrl_esr.data.errors import COLLECT_COMMAND, DatasetError
from torchrl_esr.data.ted import episode_starts, make_transitions

__all__ = [
    "is_minari_dir",
    "minari_dataset_dir",
    "minari_root",
    "open_hdf5",
    "read_minari",
    "write_dataset",
]

_MAIN_FILE = Path("data") / "main_data.hdf5"
_META_FILE = Path("data") / "metadata.json"
_NAMESPACE_FILE = "namespace_metadata.json"
# Keys a TED transition has by construction; anything else found is stored as an info.
_CORE_ROOT = {"observation", "action", "episode"}
_CORE_NEXT = {"observation", "reward", "done", "terminated", "truncated"}
# Root flags a collector writes: they repeat the previous step's ``next`` flags.
_DERIVED_ROOT = {"done", "terminated", "truncated"}


def minari_root(root: str | os.PathLike | None = None) -> Path:
    """The Minari datasets folder: ``root``, else ``$MINARI_DATASETS_PATH``, else Minari's default."""
    if root is not None:
        return Path(root)
    env = os.environ.get("MINARI_DATASETS_PATH")
    if env:
        return Path(env)
    return Path.home() / ".minari" / "datasets"


def minari_dataset_dir(dataset_id: str, root: str | os.PathLike | None = None) -> Path:
    """Folder of dataset ``dataset_id`` under :func:`minari_root`."""
    return minari_root(root) / dataset_id


def is_minari_dir(path: Path) -> bool:
    """Whether ``path`` is a Minari dataset folder (holds ``data/main_data.hdf5``)."""
    return (path / _MAIN_FILE).is_file()


@contextlib.contextmanager
def _minari_datasets_path(path: Path):
    """Point Minari at ``path`` for the duration of the block (Minari reads the env var)."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield
    finally:
        if previous is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def _info_keys(data: TensorDict) -> tuple[list[str], list[str]]:
    """Split the extra keys of ``data`` into per-state pairs and ``next``-only keys."""
    root_keys = set(data.keys()) - {"next"}
    next_keys = set(data["next"].keys())
    unsupported = [k for k in sorted(root_keys - _CORE_ROOT - _DERIVED_ROOT) if k not in next_keys]
    nested = [
        k
        for k in sorted((root_keys | next_keys) - {"next"})
        if not isinstance(data.get(k, data["next"].get(k, None)), torch.Tensor)
    ]
    if unsupported or nested:
        raise DatasetError(
            f"cannot store keys {unsupported + nested} in a Minari dataset: only per-state "
            "tensors present both at the root and under 'next' (like 'physics'), or only "
            "under 'next' (like ('next', 'success')), can be stored. Fix: drop them first, "
            "e.g. data.exclude(...)."
        )
    pairs = sorted((root_keys & next_keys) - _CORE_ROOT - _DERIVED_ROOT)
    next_only = sorted(next_keys - root_keys - _CORE_NEXT)
    return pairs, next_only


def _per_state(now: np.ndarray, nxt: np.ndarray, start: int, stop: int, name: str):
    """Rows ``start..stop`` of a per-state key as ``T + 1`` states, checked for continuity."""
    differs = nxt[start : stop - 1] != now[start + 1 : stop]  # [T - 1, ...]
    if differs.any():
        bad = start + int(np.flatnonzero(differs.reshape(len(differs), -1).any(axis=1))[0])
        raise DatasetError(
            f"('next', '{name}') at row {bad} differs from '{name}' at row {bad + 1} inside "
            "one episode, so the episode cannot be stored as one state sequence. Fix: mark "
            "the episode boundary there (('next', 'done') or a new 'episode' number)."
        )
    return np.concatenate([now[start:stop], nxt[stop - 1 : stop]], axis=0)


def _episode_buffers(data: TensorDict, pairs: list[str], next_only: list[str]):
    """Cut TED rows into Minari ``EpisodeBuffer`` objects."""
    from minari.data_collector import EpisodeBuffer

    arrays = {k: v.numpy() for k, v in data.items(include_nested=True, leaves_only=True)}
    n = data.batch_size[0]
    starts = [*list(episode_starts(data)), n]
    buffers = []
    for ep, (start, stop) in enumerate(itertools.pairwise(starts)):
        infos = {k: _per_state(arrays[k], arrays[("next", k)], start, stop, k) for k in pairs}
        for k in next_only:
            x = arrays[("next", k)][start:stop]
            infos[k] = np.concatenate([np.zeros_like(x[:1]), x], axis=0)
        buffers.append(
            EpisodeBuffer(
                id=ep,
                observations=_per_state(
                    arrays["observation"], arrays[("next", "observation")], start, stop, "observation"
                ),
                actions=arrays["action"][start:stop],
                rewards=arrays[("next", "reward")][start:stop, 0],
                terminations=arrays[("next", "terminated")][start:stop, 0],
                truncations=arrays[("next", "truncated")][start:stop, 0],
                infos=infos or None,
            )
        )
    return buffers


def _jsonable(value):
    """``value`` with numpy scalars and arrays turned into plain Python."""
    return json.loads(json.dumps(value, default=lambda x: x.tolist() if hasattr(x, "tolist") else str(x)))


def write_dataset(
    dataset_id: str,
    data: TensorDict,
    *,
    root: str | os.PathLike | None = None,
    overwrite: bool = False,
    metadata: dict | None = None,
) -> Path:
    """Write TED transitions as the Minari dataset ``dataset_id`` and return its folder.

    The dataset is built in a temporary folder under ``root`` and moved into place with
    one rename, so a crash never leaves a half-written dataset under the real id.

    Args:
        dataset_id: a Minari id, e.g. ``"esr/reacher-top_left/expert-v0"``.
        data: TED transitions (see :mod:`torchrl_esr.data.ted`), batch ``[N]``; episodes are
            contiguous runs of ``episode`` (or end at ``("next", "done")``) and are
            renumbered ``0..E-1`` in order.
        root: datasets folder (default ``$MINARI_DATASETS_PATH``).
        overwrite: replace an existing dataset of the same id.
        metadata: JSON-serialisable facts stored with the dataset (level, returns, ...),
            returned by :func:`read_minari`.

    Raises:
        DatasetError: the id exists and ``overwrite`` is False, ``data`` is empty, or a
            key cannot be stored.
    """
    root = minari_root(root)
    final = root / dataset_id
    if final.exists() and not overwrite:
        raise DatasetError(
            f"dataset {dataset_id!r} already exists at {final}. Fix: pass overwrite=True "
            "to replace it, or choose another id (bump its -v<version>)."
        )
    if data.batch_size.numel() == 0 or data.ndim != 1:
        raise DatasetError(
            f"cannot write dataset {dataset_id!r}: expected a non-empty [N] batch of "
            f"transitions, got batch size {tuple(data.batch_size)}."
        )
    data = data.cpu()
    pairs, next_only = _info_keys(data)
    buffers = _episode_buffers(data, pairs, next_only)
    obs_dim, act_dim = data["observation"].shape[-1], data["action"].shape[-1]

    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f".tmp-{uuid.uuid4().hex}"
    try:
        with _minari_datasets_path(tmp), warnings.catch_warnings():
            # Minari warns about every missing optional field (author, env spec, ...).
            warnings.simplefilter("ignore", UserWarning)
            import minari

            dataset = minari.create_dataset_from_buffers(
                dataset_id,
                buffers,
                observation_space=gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32),
                action_space=gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32),
                algorithm_name=str((metadata or {}).get("algorithm", "torchrl_esr")),
                author={"torchrl_esr"},
                code_permalink="torchrl_esr/data/minari_io.py",
                description=f"torchrl_esr dataset {dataset_id}",
            )
            dataset.storage.update_metadata(
                {"esr": _jsonable({"pair_infos": pairs, "next_only_infos": next_only, **(metadata or {})})}
            )
        for ns_file in tmp.rglob(_NAMESPACE_FILE):
            target = root / ns_file.relative_to(tmp)
            if not target.exists():
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(ns_file, target)
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():
            final.rename(tmp / "replaced")
        (tmp / dataset_id).rename(final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final


def open_hdf5(path: Path) -> h5py.File:
    """Open an hdf5 file, turning a truncated or corrupt file into a :class:`DatasetError`."""
    try:
        return h5py.File(path, "r")
    except OSError as err:
        raise DatasetError(
            f"cannot read {path}: the hdf5 file is truncated or corrupt ({err}). Fix: "
            f"re-create it (for datasets of this project: {COLLECT_COMMAND}) or copy it again."
        ) from err


# Dictionary observations (Minari's D4RL AntMaze datasets) are flattened in this order,
# the layout of torchrl_esr.envs.antmaze (D4RL's 29-D qpos+qvel); the fixed goal is dropped.
DICT_OBS_ORDER = ("achieved_goal", "observation")


def _flat_observations(obs: h5py.Dataset | h5py.Group, where: str) -> np.ndarray:
    """Episode observations as ``[T + 1, d]``, concatenating dictionary observations."""
    if isinstance(obs, h5py.Dataset):
        return obs[()]
    if not set(DICT_OBS_ORDER) <= set(obs.keys()):
        raise DatasetError(
            f"{where}: dictionary observations {sorted(obs.keys())} lack {list(DICT_OBS_ORDER)}; "
            "only flat vectors or AntMaze-style dictionaries are supported. Fix: flatten "
            "the observations into one vector when writing the dataset."
        )
    return np.concatenate([obs[k][()].astype(np.float32) for k in DICT_OBS_ORDER], axis=-1)


def _read_episode(group: h5py.Group, pair_infos: list[str], next_only: list[str], where: str):
    """One Minari episode group as a dict of TED numpy arrays."""
    try:
        obs = _flat_observations(group["observations"], where)
        out = {
            "action": group["actions"][()],
            "reward": group["rewards"][()],
            "terminated": group["terminations"][()],
            "truncated": group["truncations"][()],
        }
        infos = {k: group["infos"][k][()] for k in pair_infos + next_only}
    except KeyError as err:
        raise DatasetError(
            f"{where} lacks an entry ({err}); the file is truncated or not a Minari dataset. "
            f"Fix: re-create it ({COLLECT_COMMAND})."
        ) from err
    steps = out["action"].shape[0]
    lengths = [len(obs) - 1] + [len(v) for v in out.values()] + [len(v) - 1 for v in infos.values()]
    if any(length != steps for length in lengths):
        raise DatasetError(
            f"{where} is truncated: {steps} actions but arrays of lengths {lengths} (observations "
            f"and infos need {steps + 1} rows, the others {steps}). Fix: re-create the dataset "
            f"({COLLECT_COMMAND})."
        )
    out["observation"], out["next_observation"] = obs[:-1], obs[1:]
    for k in pair_infos:
        out[k], out[("next", k)] = infos[k][:-1], infos[k][1:]
    for k in next_only:
        out[("next", k)] = infos[k][1:]
    return out


def read_minari(path: str | os.PathLike) -> tuple[TensorDict, dict]:
    """Read the Minari dataset folder ``path`` into TED transitions and its metadata.

    Returns:
        ``(data, metadata)``: ``data`` has batch ``[N]`` with ``episode`` equal to the
        Minari episode number; ``metadata`` is Minari's metadata with this package's
        entries (written by :func:`write_dataset`) merged in at the top level.

    Raises:
        DatasetError: the files are missing, truncated or corrupt.
    """
    path = Path(path)
    try:
        meta = json.loads((path / _META_FILE).read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise DatasetError(
            f"{path / _META_FILE} is missing or unreadable ({err}); {path} is not a complete "
            f"Minari dataset. Fix: re-create it ({COLLECT_COMMAND})."
        ) from err
    esr = meta.pop("esr", {})
    pair_infos, next_only = esr.get("pair_infos", []), esr.get("next_only_infos", [])
    with open_hdf5(path / _MAIN_FILE) as file:
        names = sorted(file.keys(), key=lambda k: int(k.rsplit("_", 1)[-1]))
        episodes = [_read_episode(file[name], pair_infos, next_only, f"{path} episode {name}") for name in names]
    if not episodes:
        raise DatasetError(f"Minari dataset {path} holds no episodes. Fix: re-create it ({COLLECT_COMMAND}).")
    cat = {k: np.concatenate([ep[k] for ep in episodes]) for k in episodes[0]}
    episode = np.concatenate([np.full(len(ep["action"]), i) for i, ep in enumerate(episodes)])
    data = make_transitions(
        observation=cat["observation"],
        action=cat["action"],
        reward=cat["reward"],
        next_observation=cat["next_observation"],
        terminated=cat["terminated"],
        truncated=cat["truncated"],
        episode=episode,
    )
    for k in pair_infos:
        data[k] = torch.as_tensor(cat[k])
    for k in pair_infos + next_only:
        data["next", k] = torch.as_tensor(cat[("next", k)])
    return data, {**meta, **esr}
