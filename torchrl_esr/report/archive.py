"""Keep a grid's finished runs where the next machine finds them, packed in one file.

Run folders hold checkpoints and a pre-trained agent (megabytes to gigabytes) and may not
outlive the machine that ran them. :func:`archive_finished_runs` packs the small files of each
finished run of a sweep folder (``config.yaml``, ``overrides.yaml``, ``summary.json``, the CSV
metrics under ``logs/`` and, where ``recipes/evaluate_run.py`` wrote them, ``final_evaluation.json``
and ``pretrained_evaluation.json``; the run's ``learning_curve.png`` is left out, as it is drawn again from
the CSVs) into ``runs.tar.xz`` of an archive folder, beside a copy of the sweep's
``multirun.yaml``, e.g. under ``benchmarks/results/`` to be committed. The report
(``recipes/report.py``) reads the archive as it reads the sweep. On a new machine,
:func:`restore_finished_runs` unpacks them into the sweep folder: the grid's ``resume=auto``
then finds each of those runs finished and trains nothing for it.

A run is finished when its ``summary.json`` exists (the recipe writes it last). Nothing is
overwritten: a run already in the pack keeps every file it has there (a kept file its folder has
gained since, an evaluation written after the run was packed, joins it), and a run
already in the sweep folder on restoring is left as it is.

The pack is a tar archive compressed with xz one run at a time (an xz stream per run, which
``tar -xJf`` and :mod:`tarfile` read as one): written deterministically (runs and files sorted,
fixed times, owners and modes), so packing the same runs gives the same bytes, and adding a run
leaves the other runs' bytes as they were (a small change for git to store). It is written to a
temporary file, synced and renamed, so a pack cut short never replaces a good one.

``only`` (overrides such as ``["algo=esr"]``) restores the runs whose ``overrides.yaml`` holds
all of them, e.g. to seed another grid with the points it shares with this one: the grid then
skips those runs when their settings equal its own (the grid's name may differ), and refuses
them with the differences named otherwise. A filtered restore leaves ``multirun.yaml`` out, as
the archive's grid is not the destination's.
"""

from __future__ import annotations

import lzma
import os
import shutil
import tarfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

import yaml

from torchrl_esr.runs.layout import CONFIG_FILE, EVALUATION_FILES, LOG_DIR, OVERRIDES_FILE, SUMMARY_FILE

__all__ = [
    "KEPT_FILES",
    "PACK_FILE",
    "Archived",
    "PackError",
    "archive_finished_runs",
    "finished_run_folders",
    "read_pack",
    "restore_finished_runs",
    "unpack_runs",
    "write_pack",
]

PACK_FILE = "runs.tar.xz"
KEPT_FILES = (CONFIG_FILE, OVERRIDES_FILE, SUMMARY_FILE, *EVALUATION_FILES.values())  # the last two where written
KEPT_LOGS = "**/*.csv"  # under the run's LOG_DIR
_SWEEP_FILE = "multirun.yaml"
_REPORT_DIR = "report"  # recipes/report.py's output in a sweep folder: no run under it
_XZ_PRESET = 9 | lzma.PRESET_EXTREME
_TAR_END = b"\0" * (2 * tarfile.BLOCKSIZE)

Runs = Mapping[str, Mapping[str, bytes]]  # run folder (relative, POSIX) -> {file in it (relative): bytes}


class PackError(ValueError):
    """A pack that cannot be read, with the file and how to get a good one back."""


# ------------------------------------------------------------------ the pack
def _member(name: str, data: bytes) -> bytes:
    """One tar member (header and padded data) with fixed times, owners and mode."""
    info = tarfile.TarInfo(name)
    info.size, info.mtime, info.mode = len(data), 0, 0o644
    padding = -len(data) % tarfile.BLOCKSIZE
    return info.tobuf(tarfile.PAX_FORMAT, "utf-8", "surrogateescape") + data + b"\0" * padding


def write_pack(pack: Path, runs: Runs) -> None:
    """Write ``runs`` to ``pack`` atomically (temporary file, fsync, rename), one xz stream per run."""
    partial = pack.with_name(f".{pack.name}.partial")
    with partial.open("wb") as out:
        for run in sorted(runs):
            members = b"".join(_member(f"{run}/{name}", runs[run][name]) for name in sorted(runs[run]))
            out.write(lzma.compress(members, preset=_XZ_PRESET))
        out.write(lzma.compress(_TAR_END, preset=_XZ_PRESET))
        out.flush()
        os.fsync(out.fileno())
    os.replace(partial, pack)


def _damaged(pack: Path, why: object) -> PackError:
    return PackError(
        f"{pack} is damaged ({why}): get the committed one back (git checkout -- {pack}), "
        f"or remove it and pack the sweep again (python recipes/archive_runs.py multirun/<grid> {pack.parent})."
    )


def read_pack(pack: Path) -> dict[str, dict[str, bytes]]:
    """Every run of ``pack`` with its files, in memory.

    Raises:
        FileNotFoundError: when there is no pack.
        PackError: when it cannot be read, or holds a name outside a run folder.
    """
    if not pack.is_file():
        raise FileNotFoundError(
            f"No {pack.name} at {pack}: pass a grid's archive, written by "
            f"python recipes/archive_runs.py multirun/<grid> {pack.parent}."
        )
    files: dict[PurePosixPath, bytes] = {}
    try:
        with tarfile.open(pack, "r:xz") as tar:
            for member in tar:
                name = PurePosixPath(member.name)
                if not member.isfile() or name.is_absolute() or ".." in name.parts:
                    raise _damaged(pack, f"{member.name!r} is not a run's file")
                files[name] = tar.extractfile(member).read()
    except (tarfile.TarError, lzma.LZMAError, EOFError, OSError) as err:
        raise _damaged(pack, err) from err
    roots = {name.parent for name in files if name.name == SUMMARY_FILE}
    runs: dict[str, dict[str, bytes]] = {}
    for name, data in files.items():
        root = next((parent for parent in name.parents if parent in roots), None)
        if root is None:
            raise _damaged(pack, f"{name} is in no run folder (one with a {SUMMARY_FILE})")
        runs.setdefault(root.as_posix(), {})[name.relative_to(root).as_posix()] = data
    return runs


def _holds(files: Mapping[str, bytes], only: Sequence[str]) -> bool:
    """Whether a packed run's ``overrides.yaml`` holds every override of ``only``."""
    return not only or (OVERRIDES_FILE in files and set(only) <= set(yaml.safe_load(files[OVERRIDES_FILE]) or ()))


def unpack_runs(pack: str | os.PathLike, destination: str | os.PathLike, only: Sequence[str] = ()) -> list[Path]:
    """Write the runs of ``pack`` (those holding the overrides ``only``) under ``destination``;
    returns the new folders. A run folder already there is kept as it is."""
    runs, destination = read_pack(Path(pack)), Path(destination)
    destination.mkdir(parents=True, exist_ok=True)
    unpacked = []
    for run, files in sorted(runs.items()):
        target = destination / run
        if not _holds(files, only) or target.exists():
            continue
        staging = target.with_name(f".{target.name}.partial")
        shutil.rmtree(staging, ignore_errors=True)
        for name, data in files.items():
            (staging / name).parent.mkdir(parents=True, exist_ok=True)
            (staging / name).write_bytes(data)
        os.replace(staging, target)  # an unpacking cut short never looks like a finished run
        unpacked.append(target)
    return unpacked


# ------------------------------------------------------------------ sweeps
def finished_run_folders(root: str | os.PathLike) -> list[Path]:
    """Folders under ``root`` holding a ``summary.json`` and a ``config.yaml`` (not searched further down)."""
    found = []
    for current, dirs, files in os.walk(root):
        if SUMMARY_FILE in files and CONFIG_FILE in files:
            found.append(Path(current))
            dirs[:] = []
        else:
            dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d != _REPORT_DIR)
    return sorted(found)


def _kept_files(run: Path) -> dict[str, bytes]:
    """The files of ``run`` that a pack keeps: :data:`KEPT_FILES` and the CSV metrics under ``logs/``."""
    kept = [run / name for name in KEPT_FILES if (run / name).is_file()]
    kept += sorted((run / LOG_DIR).glob(KEPT_LOGS))
    return {path.relative_to(run).as_posix(): path.read_bytes() for path in kept if path.is_file()}


def _copy_sweep_file(source: Path, destination: Path) -> None:
    if (source / _SWEEP_FILE).is_file() and not (destination / _SWEEP_FILE).exists():
        shutil.copy2(source / _SWEEP_FILE, destination / _SWEEP_FILE)


@dataclass(frozen=True)
class Archived:
    """What :func:`archive_finished_runs` changed in a pack: the runs added, and the packed runs that
    gained files (each with the files' names)."""

    added: list[str] = field(default_factory=list)
    completed: dict[str, list[str]] = field(default_factory=dict)


def archive_finished_runs(sweep_dir: str | os.PathLike, archive: str | os.PathLike) -> Archived:
    """Add every finished run under ``sweep_dir`` that ``archive``'s pack lacks to it, and to each packed
    run the kept files its folder has gained since (never replacing one), and copy the sweep's
    ``multirun.yaml``; runs are named by their folders relative to ``sweep_dir`` (a packed job's seeds, each a
    run folder in the job's folder, as ``algo=esr/seed=3``)."""
    sweep_dir, archive = Path(sweep_dir), Path(archive)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"No sweep folder at {sweep_dir}: pass the grid's hydra.sweep.dir (multirun/<name>).")
    archive.mkdir(parents=True, exist_ok=True)
    pack = archive / PACK_FILE
    runs = read_pack(pack) if pack.exists() else {}
    changed, archived = {}, Archived()
    for run in finished_run_folders(sweep_dir):
        name = run.relative_to(sweep_dir).as_posix()
        kept = _kept_files(run)
        gained = sorted(set(kept) - set(runs.get(name, kept)))
        if name not in runs:
            changed[name] = kept
            archived.added.append(name)
        elif gained:
            changed[name] = {**kept, **runs[name]}  # the packed files win: none is replaced
            archived.completed[name] = gained
    if changed:
        write_pack(pack, {**runs, **changed})
    _copy_sweep_file(sweep_dir, archive)
    return archived


def restore_finished_runs(
    archive: str | os.PathLike, sweep_dir: str | os.PathLike, only: Sequence[str] = ()
) -> list[Path]:
    """Unpack an archive's runs (those holding the overrides ``only``) into ``sweep_dir``, and its
    ``multirun.yaml`` unless ``only`` filters; returns the new folders.

    Runs already in ``sweep_dir`` are kept as they are.
    """
    archive, sweep_dir = Path(archive), Path(sweep_dir)
    if not (archive / PACK_FILE).is_file():
        raise FileNotFoundError(
            f"No archive at {archive} (no {PACK_FILE} there): pass the folder archive_finished_runs wrote."
        )
    restored = unpack_runs(archive / PACK_FILE, sweep_dir, only)
    if not only:
        _copy_sweep_file(archive, sweep_dir)
    return restored
