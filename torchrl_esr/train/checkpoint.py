"""Atomic, resumable training checkpoints, built on :mod:`torchrl.checkpoint`.

A run directory holds its checkpoints in ``<run_dir>/checkpoints/checkpoint-<index>``,
one folder per save, ``index`` counting up from 0. A save goes through three steps, so
that a process killed at any moment (or a failing write) never leaves a half checkpoint
under a ``checkpoint-<index>`` name and never loses the previous one:

1. :class:`torchrl.checkpoint.Checkpoint` writes everything into the hidden folder
   ``.checkpoint-<index>.unsealed``;
2. the size of every file goes to ``file_sizes.json`` and the folder is flushed to
   disk (fsync);
3. one ``os.replace`` renames it to ``checkpoint-<index>``; only then are older
   checkpoints pruned, keeping the newest ``keep_last`` (the new one and the previous
   one by default). Hidden leftovers of killed saves are removed by the next save.

Loading checks the file sizes first, because tensordict silently zero-fills a
truncated tensor file instead of failing.

A checkpoint holds:

- ``modules`` and ``optimizers``: their ``state_dict`` (tensordict memmap files);
- ``buffers``: torchrl replay buffers through their own ``dumps``/``loads``
  (storage, writer cursor, sampler state, buffer RNG);
- the process-global RNGs (Python ``random``, NumPy, torch CPU, CUDA when initialised)
  through :class:`torchrl.checkpoint.GlobalRNGState`, captured at save and restored
  last at load;
- ``progress``: a plain JSON-able dict (phase, step, frames, logger step, evals, ...),
  readable in ``manifest.json`` under ``metadata.progress``.

Departures from the brief: the RNGs are not a caller-supplied ``state["rng"]`` entry
captured by hand-written helpers; torchrl's ``GlobalRNGState`` captures them on every
save. ``save_checkpoint`` takes the run directory and names the checkpoint itself,
instead of taking the checkpoint's own path.

Work-around for torchrl 0.15: a lazy storage that was never written cannot be dumped
(``RuntimeError: Cannot save a non-initialized storage``), which is the online buffer
at the end of offline pre-training. Empty buffers are therefore not dumped; their names
are listed in the manifest metadata and they are emptied on load.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from torchrl.checkpoint import (
    Checkpoint,
    CheckpointError,
    CheckpointRotation,
    DumpLoadCheckpointAdapter,
    GlobalRNGState,
    StateDictCheckpointAdapter,
)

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
_FILE_SIZES = "file_sizes.json"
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
    """
    directory = Path(run_dir) / CHECKPOINT_DIR
    _remove_interrupted_saves(directory)
    rotation = CheckpointRotation(directory, keep_last=keep_last, prefix=_PREFIX)
    previous = rotation.latest()
    index = 0 if previous is None else int(previous.name.rsplit("-", 1)[1]) + 1
    path = directory / f"{_PREFIX}-{index:012d}"

    buffers = state.get("buffers", {})
    empty = sorted(name for name, buffer in buffers.items() if len(buffer) == 0)
    metadata = {"progress": dict(state.get("progress", {})), "empty_buffers": empty}
    unsealed = _bind(state, skip_buffers=empty).save(directory / f".{path.name}.unsealed", metadata=metadata)
    sizes = {
        file.relative_to(unsealed).as_posix(): file.stat().st_size
        for file in sorted(unsealed.rglob("*"))
        if file.is_file()
    }
    (unsealed / _FILE_SIZES).write_text(json.dumps(sizes, indent=1))
    _fsync_tree(unsealed)
    os.replace(unsealed, path)
    _fsync(directory)
    rotation.prune()
    return path


def load_checkpoint(path: str | Path, state_like: Mapping[str, Any], *, restore_rng: bool = True) -> dict:
    """Restore the objects of ``state_like`` in place from the checkpoint at ``path``.

    ``state_like`` has the layout of :func:`save_checkpoint`'s ``state`` (its
    ``progress`` is ignored), filled with freshly built objects of the same shapes.
    Components of the checkpoint that ``state_like`` does not name are left unread,
    so e.g. ``{"modules": {"actor": actor}}`` with ``restore_rng=False`` loads only a
    pre-trained actor. With ``restore_rng`` (for resuming) the global RNGs are
    restored last, after everything else.

    Returns:
        The ``progress`` dict saved with the checkpoint.

    Raises:
        CheckpointError: when the checkpoint is missing, damaged, lacks a requested
            object or holds tensors of other shapes; the message names the folder or
            file, the component and what to do.
    """
    path = Path(path)
    metadata = _read_metadata(path)
    _check_file_sizes(path)
    components = _bind(state_like, skip_buffers=metadata["empty_buffers"])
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
    for name, buffer in state_like.get("buffers", {}).items():
        if name in metadata["empty_buffers"]:
            buffer.empty()
    return metadata["progress"]


def read_progress(path: str | Path) -> dict:
    """The ``progress`` dict of the checkpoint at ``path``, without loading anything else.

    Lets a resuming loop learn the phase (and so which objects to build) first.
    """
    return _read_metadata(Path(path))["progress"]


def latest_checkpoint(run_dir: str | Path) -> Path | None:
    """The newest complete checkpoint under ``<run_dir>/checkpoints``, or ``None``."""
    directory = Path(run_dir) / CHECKPOINT_DIR
    return CheckpointRotation(directory, keep_last=1, prefix=_PREFIX).latest()


def _bind(state: Mapping[str, Any], *, skip_buffers: list[str]) -> Checkpoint:
    """A torchrl ``Checkpoint`` with one component per object of ``state`` plus the RNGs."""
    unknown = sorted(set(state) - set(_STATE_KEYS))
    if unknown:
        raise ValueError(
            f"Checkpoint state has unknown entries {unknown}; the accepted entries are "
            f"{list(_STATE_KEYS)} (check the spelling: 'optimizers', not 'optimisers')."
        )
    checkpoint = Checkpoint()
    by_state_dict = StateDictCheckpointAdapter()
    for name, module in state.get("modules", {}).items():
        checkpoint.register(f"module-{name}", module, adapter=by_state_dict)
    for name, optimizer in state.get("optimizers", {}).items():
        checkpoint.register(f"optimizer-{name}", optimizer, adapter=by_state_dict)
    for name, buffer in state.get("buffers", {}).items():
        if name not in skip_buffers:
            checkpoint.register(f"buffer-{name}", buffer, adapter=DumpLoadCheckpointAdapter())
    checkpoint.register("rng", GlobalRNGState(), adapter=by_state_dict)
    return checkpoint


def _read_metadata(path: Path) -> dict:
    try:
        metadata = Checkpoint.manifest(path)["metadata"]
    except (CheckpointError, FileNotFoundError) as error:
        raise CheckpointError(f"No readable checkpoint at {path} ({error}). {_RESUME_FIX}") from error
    if not {"progress", "empty_buffers"} <= set(metadata):
        raise CheckpointError(
            f"{path / 'manifest.json'} was not written by torchrl_esr.train.checkpoint "
            f"(its metadata lacks 'progress' and 'empty_buffers'). {_RESUME_FIX}"
        )
    return metadata


def _check_file_sizes(path: Path) -> None:
    """Raise if a file of the checkpoint is missing or has another size than when saved."""
    try:
        sizes = json.loads((path / _FILE_SIZES).read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise CheckpointError(f"{path / _FILE_SIZES} is missing or unreadable ({error}). {_RESUME_FIX}") from error
    for name, size in sizes.items():
        file = path / name
        found = file.stat().st_size if file.is_file() else None
        if found != size:
            raise CheckpointError(
                f"Checkpoint {path} is damaged: {file} has {found} bytes, {size} were "
                f"saved. Delete {path} to resume from the checkpoint before it. "
                f"{_RESUME_FIX}"
            )


def _remove_interrupted_saves(directory: Path) -> None:
    """Delete the hidden folders that a killed save or prune leaves in ``directory``.

    Those are this module's ``.checkpoint-<index>.unsealed``, torchrl's staging folders
    (``.<name>.stage-<uuid>``) and its pruning tombstones (``.<name>.delete-<uuid>``);
    nothing else in the checkpoints folder starts with a dot.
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
