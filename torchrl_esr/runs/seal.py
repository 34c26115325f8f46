"""Writing run state so that a killed process never leaves a half file or folder under its real name.

- :func:`atomic_write`: a file's new content goes to a temporary file in the same folder, is
  flushed to disk (fsync), and replaces the file in one ``os.replace``; the folder is flushed
  too. A process killed before the rename leaves the old file as it was.
- :func:`seal`: a folder written under a hidden name gets ``checksums.json`` (the size and
  sha256 of each of its files), is flushed, and is renamed to its real name in one step
  (:func:`publish`, the same without the checksums).
- :func:`verify`: a sealed folder's files are exactly those of its ``checksums.json``, of the
  same sizes (checked first, cheaply) and sha256; otherwise :class:`SealError` names the folder
  and the file.
- :func:`sha256`: the one checksum of files and bytes in this project.

Checkpoints (:mod:`torchrl_esr.runs.checkpoint`), ``pretrained.pt``
(:mod:`torchrl_esr.runs.pretrained`), the run folder's config and summary
(:mod:`torchrl_esr.runs.run_dir`) and the datasets' checksums (:mod:`torchrl_esr.data.minari_io`)
are written through it.
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
from pathlib import Path

__all__ = ["CHECKSUMS_FILE", "SealError", "atomic_write", "publish", "seal", "sha256", "verify"]

CHECKSUMS_FILE = "checksums.json"
_BLOCK = 1 << 20


class SealError(Exception):
    """A sealed folder's files differ from its ``checksums.json`` (or it has none)."""


def sha256(source: str | os.PathLike | bytes) -> str:
    """The hex sha256 of the bytes ``source``, or of the file at that path (read in blocks)."""
    digest = hashlib.sha256()
    if isinstance(source, bytes):
        digest.update(source)
        return digest.hexdigest()
    with open(source, "rb") as handle:
        for block in iter(lambda: handle.read(_BLOCK), b""):
            digest.update(block)
    return digest.hexdigest()


def atomic_write(path: str | os.PathLike, content: str | bytes) -> None:
    """Replace the file ``path`` with ``content`` (text is UTF-8) in one step, flushed to disk."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{uuid.uuid4().hex}")
    try:
        with tmp.open("wb") as handle:
            handle.write(content.encode() if isinstance(content, str) else content)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    _fsync(path.parent)


def seal(folder: Path, destination: Path) -> Path:
    """Record the size and sha256 of every file of ``folder`` in its ``checksums.json``, then
    :func:`publish` it as ``destination``; returns ``destination``."""
    checksums = {
        file.relative_to(folder).as_posix(): {"bytes": file.stat().st_size, "sha256": sha256(file)}
        for file in sorted(folder.rglob("*"))
        if file.is_file()
    }
    (folder / CHECKSUMS_FILE).write_text(json.dumps(checksums, indent=1))
    return publish(folder, destination)


def publish(folder: Path, destination: Path) -> Path:
    """Flush every file and folder of ``folder`` to disk and rename it ``destination`` in one step.

    Raises:
        OSError: ``destination`` exists and is not an empty folder (nothing is replaced).
    """
    for parent, _, files in os.walk(folder):
        for name in files:
            _fsync(Path(parent) / name)
        _fsync(Path(parent))
    os.replace(folder, destination)
    _fsync(destination.parent)
    return destination


def verify(folder: Path) -> None:
    """Raise :class:`SealError`, naming the folder or file, unless the files of ``folder`` are
    exactly those of its ``checksums.json``, with their sizes and sha256."""
    try:
        records = json.loads((folder / CHECKSUMS_FILE).read_text())
        saved = {name: (int(record["bytes"]), str(record["sha256"])) for name, record in records.items()}
    except (OSError, ValueError, TypeError, KeyError, AttributeError) as error:
        raise SealError(f"{folder / CHECKSUMS_FILE} is missing or unreadable ({error!r})") from error
    present = {file.relative_to(folder).as_posix() for file in folder.rglob("*") if file.is_file()} - {CHECKSUMS_FILE}
    for name in sorted(present ^ set(saved)):
        state = "is missing" if name in saved else "was not part of it when it was saved"
        raise SealError(f"{folder / name} {state}")
    for name, (size, _) in saved.items():
        found = (folder / name).stat().st_size
        if found != size:
            raise SealError(f"{folder / name} has {found} bytes, {size} were saved")
    for name, (_, digest) in saved.items():
        if sha256(folder / name) != digest:
            raise SealError(f"{folder / name} differs from the saved file (sha256 mismatch)")


def _fsync(path: Path) -> None:
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
