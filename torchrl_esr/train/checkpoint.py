"""Atomic, verified, resumable training checkpoints, built on :mod:`torchrl.checkpoint`.

A run directory holds its checkpoints in ``<run_dir>/checkpoints/checkpoint-<index>``,
one folder per save. A save goes through three steps, so that a process killed at any
moment (or a failing write) never leaves a half checkpoint under a ``checkpoint-<index>``
name and never loses the previous one:

1. :class:`torchrl.checkpoint.Checkpoint` writes everything into the hidden folder
   ``.checkpoint-<index>.unsealed``;
2. the size and sha256 of every file go to ``checksums.json`` and the folder is flushed
   to disk (fsync);
3. one ``os.replace`` renames it to ``checkpoint-<index>``; then older checkpoints are
   pruned: the new one and the newest valid ones before it are kept, ``keep_last`` in
   all, and every other ``checkpoint-<index>`` (damaged ones included) is deleted.
   Hidden leftovers of killed saves are removed by the next save.

``index`` is one more than the largest ``checkpoint-<index>`` in the folder, readable or
not, so a new save never collides with a damaged checkpoint.

Nothing is read from a checkpoint before all its files match ``checksums.json`` (size,
then sha256): a truncated or overwritten file is reported, naming the folder, instead of
being zero-filled or handed to the simulator. :func:`latest_checkpoint` returns the
newest valid checkpoint, warns about each newer damaged one, and raises naming the
folders to delete when none is valid.

Nothing is unpickled: every part is a :func:`torch.save` file of tensors and plain values,
read back with ``weights_only=True`` (and checked so at save); a file holding anything
else is refused. A checkpoint holds:

- ``modules`` and ``optimizers``: their ``state_dict``;
- ``buffers``: per torchrl replay buffer, the filled rows of its storage (the first
  ``len(buffer)`` rows, where every torchrl writer starts), not its capacity; its writer's
  and sampler's ``state_dict``; its own RNG state if it has one;
- the process-global RNGs (Python ``random``, NumPy, torch CPU, CUDA when initialised)
  through :class:`torchrl.checkpoint.GlobalRNGState`, captured at save and restored
  last at load;
- ``progress``: a plain JSON-able dict (phase, step, frames, logger step, evals, ...),
  readable in ``manifest.json`` under ``metadata.progress``.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import re
import shutil
import uuid
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.checkpoint import Checkpoint, CheckpointAdapter, CheckpointError, GlobalRNGState

__all__ = [
    "CHECKPOINT_DIR",
    "CheckpointError",
    "latest_checkpoint",
    "load_checkpoint",
    "read_progress",
    "save_checkpoint",
]

CHECKPOINT_DIR = "checkpoints"
_PREFIX = "checkpoint"
_NAME = re.compile(rf"{_PREFIX}-(\d+)")
_FORMAT = "torchrl_esr.checkpoint/2"
_CHECKSUMS = "checksums.json"
_MANIFEST = "manifest.json"
_STATE_FILE = "state.pt"
_STATE_KEYS = ("modules", "optimizers", "buffers", "progress")
_RESUME_FIX = "Point run_dir at the folder of the run you mean to resume, or start a fresh run without resume=true."


def save_checkpoint(run_dir: str | Path, state: Mapping[str, Any], *, keep_last: int = 2) -> Path:
    """Write a new checkpoint of ``state`` under ``<run_dir>/checkpoints`` atomically.

    Args:
        run_dir: the run directory.
        state: any of ``modules`` (name -> ``nn.Module``), ``optimizers``
            (name -> ``Optimizer``), ``buffers`` (name -> torchrl ``ReplayBuffer``) and
            ``progress`` (a JSON-able dict, given back by :func:`load_checkpoint`).
        keep_last: how many checkpoints to keep, newest first.

    Returns:
        The folder of the new checkpoint.

    Raises:
        CheckpointError: an object's state holds something other than tensors and plain
            values (nothing is written then).
    """
    if keep_last < 1:
        raise ValueError(f"keep_last={keep_last}: at least the new checkpoint must be kept.")
    directory = Path(run_dir) / CHECKPOINT_DIR
    _remove_interrupted_saves(directory)
    index = max(_checkpoints(directory), default=-1) + 1
    path = directory / f"{_PREFIX}-{index:012d}"

    metadata = {"format": _FORMAT, "progress": dict(state.get("progress", {}))}
    unsealed = _bind(state).save(directory / f".{path.name}.unsealed", metadata=metadata)
    checksums = {}
    for file in sorted(unsealed.rglob("*")):
        if file.is_file():
            checksums[file.relative_to(unsealed).as_posix()] = {"bytes": file.stat().st_size, "sha256": _sha256(file)}
    (unsealed / _CHECKSUMS).write_text(json.dumps(checksums, indent=1))
    _fsync_tree(unsealed)
    os.replace(unsealed, path)
    _fsync(directory)
    _prune(directory, keep_last, path)
    return path


def load_checkpoint(
    path: str | Path, state_like: Mapping[str, Any], *, restore_rng: bool = True, verify: bool = True
) -> dict:
    """Restore the objects of ``state_like`` in place from the checkpoint at ``path``.

    ``state_like`` has the layout of :func:`save_checkpoint`'s ``state`` (its
    ``progress`` is ignored), filled with freshly built objects of the same shapes.
    Components of the checkpoint that ``state_like`` does not name are left unread,
    so e.g. ``{"modules": {"actor": actor}}`` with ``restore_rng=False`` loads only a
    pre-trained actor. With ``restore_rng`` (for resuming) the global RNGs are
    restored last, after everything else. ``verify=False`` skips the checksums, for a
    ``path`` that :func:`latest_checkpoint` has just verified (each file is hashed once).

    Returns:
        The ``progress`` dict saved with the checkpoint.

    Raises:
        CheckpointError: when the checkpoint is missing, damaged (a file of another size
            or sha256 than saved), holds anything but tensors and plain values, lacks a
            requested object or holds tensors of other shapes; the message names the
            folder or file, the component and what to do.
    """
    path = Path(path)
    if not path.is_dir():
        raise CheckpointError(f"No checkpoint at {path}. {_RESUME_FIX}")
    problem = _problem(path) if verify else None
    if problem is not None:
        raise CheckpointError(
            f"Checkpoint {path} is damaged: {problem}. Delete {path} to resume from the checkpoint before it. "
            f"{_RESUME_FIX}"
        )
    components = _bind(state_like)
    try:
        components.load(path, components=set(components.components) - {"rng"})
        if restore_rng:
            components.load(path, components={"rng"})
    except CheckpointError as error:
        raise CheckpointError(
            f"Cannot restore the run from checkpoint {path}: {error}. Resume with the "
            f"config of the run that wrote it (a size mismatch means this config builds "
            f"other networks). {_RESUME_FIX}"
        ) from error
    return read_progress(path)


def read_progress(path: str | Path) -> dict:
    """The ``progress`` dict of the checkpoint at ``path``, without loading anything else.

    Lets a resuming loop learn the phase (and so which objects to build) first.
    """
    try:
        return _read_metadata(Path(path))["progress"]
    except CheckpointError as error:
        raise CheckpointError(f"No readable checkpoint at {path}: {error}. {_RESUME_FIX}") from error


def latest_checkpoint(run_dir: str | Path) -> Path | None:
    """The newest valid checkpoint under ``<run_dir>/checkpoints``, or ``None`` when there is none.

    Every file of the returned checkpoint has its saved size and sha256. Each newer,
    damaged checkpoint is named in a warning (the next save deletes it).

    Raises:
        CheckpointError: the folder holds checkpoints but none is valid; the message
            names the folders to delete.
    """
    directory = Path(run_dir) / CHECKPOINT_DIR
    damaged = []
    for _, path in sorted(_checkpoints(directory).items(), reverse=True):
        problem = _problem(path)
        if problem is None:
            for folder, why in damaged:
                warnings.warn(
                    f"Checkpoint {folder} is damaged ({why}); resuming from {path}, the checkpoint before it. "
                    f"The next save deletes {folder}.",
                    stacklevel=2,
                )
            return path
        damaged.append((path, problem))
    if damaged:
        raise CheckpointError(
            f"No valid checkpoint in {directory}: "
            + "; ".join(f"{folder} is damaged ({why})" for folder, why in damaged)
            + ". Delete "
            + " and ".join(str(folder) for folder, _ in damaged)
            + " to start this run over with resume=true, or start a new run_dir."
        )
    return None


class _StateDictAdapter(CheckpointAdapter):
    """``state_dict`` / ``load_state_dict`` through one tensor-only :func:`torch.save` file."""

    adapter_id = "torchrl_esr.state_dict"

    def save(self, component: Any, path: Path, *, args: tuple, kwargs: Mapping) -> None:
        _save_plain(component.state_dict(*args, **kwargs), path)

    def load(
        self,
        component: Any,
        path: Path,
        *,
        map_location: Any,
        tensor_load_kwargs: Mapping,
        args: tuple,
        kwargs: Mapping,
    ) -> None:
        component.load_state_dict(_load_plain(path / _STATE_FILE), *args, **kwargs)


class _ReplayBufferAdapter(CheckpointAdapter):
    """A replay buffer's filled rows, writer and sampler state and RNG in one tensor-only file."""

    adapter_id = "torchrl_esr.replay_buffer"

    def save(self, component: Any, path: Path, *, args: tuple, kwargs: Mapping) -> None:
        storage = component.storage
        filled = len(storage)
        rows = storage[:filled].clone() if filled else None  # a clone: a slice would save the whole capacity
        rng = getattr(component, "_rng", None)  # where torchrl keeps a buffer's own generator
        state = {
            "filled": filled,
            "rows": rows.to_dict() if isinstance(rows, TensorDictBase) else rows,
            "writer": component.writer.state_dict(),
            "sampler": component.sampler.state_dict(),
            "rng": None if rng is None else {"state": rng.get_state(), "device": str(rng.device)},
        }
        _save_plain(state, path)

    def load(
        self,
        component: Any,
        path: Path,
        *,
        map_location: Any,
        tensor_load_kwargs: Mapping,
        args: tuple,
        kwargs: Mapping,
    ) -> None:
        state = _load_plain(path / _STATE_FILE, mmap=True)
        filled, rows = state["filled"], state["rows"]
        capacity = component.storage.max_size
        if filled > capacity:
            raise CheckpointError(
                f"the checkpoint holds {filled} rows of this buffer, which has room for {capacity} "
                "(the buffer size differs from the run's)"
            )
        component.empty()
        if filled:
            rows = TensorDict(rows, batch_size=[filled]) if isinstance(rows, dict) else rows
            component.storage.set(slice(0, filled), rows)  # copies: the buffer does not map the checkpoint
        component.writer.load_state_dict(state["writer"])
        component.sampler.load_state_dict(state["sampler"])
        if state["rng"] is not None:
            generator = torch.Generator(device=state["rng"]["device"])
            generator.set_state(state["rng"]["state"])
            component.set_rng(generator)


def _save_plain(value: Any, folder: Path) -> None:
    """``torch.save`` ``value`` to ``folder/state.pt``; raises unless it reads back with ``weights_only``."""
    folder.mkdir(parents=True, exist_ok=True)
    torch.save(value, folder / _STATE_FILE)
    _load_plain(folder / _STATE_FILE, mmap=True)  # mmap: only the structure is read


def _load_plain(file: Path, *, mmap: bool = False) -> Any:
    try:
        return torch.load(file, map_location="cpu", weights_only=True, mmap=mmap)
    except pickle.UnpicklingError as error:
        raise CheckpointError(
            f"{file} holds objects other than tensors and plain values; it is refused, since loading it could run code"
        ) from error


def _bind(state: Mapping[str, Any]) -> Checkpoint:
    """A torchrl ``Checkpoint`` with one component per object of ``state`` plus the RNGs."""
    unknown = sorted(set(state) - set(_STATE_KEYS))
    if unknown:
        raise ValueError(
            f"Checkpoint state has unknown entries {unknown}; the accepted entries are "
            f"{list(_STATE_KEYS)} (check the spelling: 'optimizers', not 'optimisers')."
        )
    checkpoint = Checkpoint()
    by_state_dict = _StateDictAdapter()
    for name, module in state.get("modules", {}).items():
        checkpoint.register(f"module-{name}", module, adapter=by_state_dict)
    for name, optimizer in state.get("optimizers", {}).items():
        checkpoint.register(f"optimizer-{name}", optimizer, adapter=by_state_dict)
    for name, buffer in state.get("buffers", {}).items():
        checkpoint.register(f"buffer-{name}", buffer, adapter=_ReplayBufferAdapter())
    checkpoint.register("rng", GlobalRNGState(), adapter=by_state_dict)
    return checkpoint


def _checkpoints(directory: Path) -> dict[int, Path]:
    """Every ``checkpoint-<index>`` in ``directory`` by index, readable or not."""
    if not directory.is_dir():
        return {}
    return {
        int(match.group(1)): entry
        for entry in directory.iterdir()
        if (match := _NAME.fullmatch(entry.name)) is not None
    }


def _problem(path: Path) -> str | None:
    """Why the checkpoint at ``path`` cannot be loaded, or ``None``."""
    try:
        _read_metadata(path)
        _check_files(path)
    except CheckpointError as error:
        return str(error)
    return None


def _read_metadata(path: Path) -> dict:
    try:
        metadata = Checkpoint.manifest(path)["metadata"]
    except (CheckpointError, OSError) as error:
        raise CheckpointError(f"{path / _MANIFEST} is missing or unreadable ({error})") from error
    found = metadata.get("format")
    if found != _FORMAT:
        raise CheckpointError(
            f"{path / _MANIFEST} has format {found!r}, not {_FORMAT!r}: another program or an older "
            "torchrl_esr wrote it"
        )
    return metadata


def _check_files(path: Path) -> None:
    """Raise unless the files of ``path`` are exactly those of ``checksums.json``, with their sizes and sha256."""
    try:
        records = json.loads((path / _CHECKSUMS).read_text())
        saved = {name: (int(record["bytes"]), str(record["sha256"])) for name, record in records.items()}
    except (OSError, ValueError, TypeError, KeyError, AttributeError) as error:
        raise CheckpointError(f"{path / _CHECKSUMS} is missing or unreadable ({error!r})") from error
    present = {file.relative_to(path).as_posix() for file in path.rglob("*") if file.is_file()} - {_CHECKSUMS}
    for name in sorted(present ^ set(saved)):
        state = "is missing" if name in saved else "was not part of it when it was saved"
        raise CheckpointError(f"{path / name} {state}")
    for name, (size, _) in saved.items():
        found = (path / name).stat().st_size
        if found != size:
            raise CheckpointError(f"{path / name} has {found} bytes, {size} were saved")
    for name, (_, sha256) in saved.items():
        if _sha256(path / name) != sha256:
            raise CheckpointError(f"{path / name} differs from the saved file (sha256 mismatch)")


def _sha256(file: Path) -> str:
    digest = hashlib.sha256()
    with file.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _prune(directory: Path, keep_last: int, newest: Path) -> None:
    """Keep ``newest`` and the newest valid checkpoints before it, ``keep_last`` in all; delete all others.

    Validity is the full check, sha256 included: a same-size corruption of the checkpoint
    before must not be kept as the fallback while a good older one is deleted (it costs a
    re-hash of one checkpoint per save, ~10% of a save at paper scale).
    """
    kept = [newest]
    checkpoints = _checkpoints(directory)
    for index in sorted(checkpoints, reverse=True):
        path = checkpoints[index]
        if len(kept) < keep_last and path != newest and _problem(path) is None:
            kept.append(path)
    for path in checkpoints.values():
        if path not in kept:
            tombstone = path.with_name(f".{path.name}.delete-{uuid.uuid4().hex}")
            os.replace(path, tombstone)
            shutil.rmtree(tombstone)


def _remove_interrupted_saves(directory: Path) -> None:
    """Delete the hidden folders that a killed save or prune leaves in ``directory``.

    Those are this module's ``.checkpoint-<index>.unsealed`` and pruning tombstones
    (``.checkpoint-<index>.delete-<uuid>``) and torchrl's staging folders
    (``.<name>.stage-<uuid>``); nothing else in the checkpoints folder starts with a dot.
    """
    for leftover in directory.glob(".*"):
        shutil.rmtree(leftover)


def _fsync_tree(root: Path) -> None:
    """Flush every file and folder under ``root`` to disk."""
    for folder, _, files in os.walk(root):
        for name in files:
            _fsync(Path(folder) / name)
        _fsync(Path(folder))


def _fsync(path: Path) -> None:
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
