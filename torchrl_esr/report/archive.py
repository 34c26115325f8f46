"""Keep a grid's finished runs where the next machine finds them.

Run folders hold checkpoints and a pre-trained agent (megabytes to gigabytes) and may not
outlive the machine that ran them. :func:`archive_finished_runs` copies the small files of
each finished run of a sweep folder (``config.yaml``, ``overrides.yaml``, ``summary.json``,
``learning_curve.png``, the CSV metrics under ``logs/``) and the sweep's ``multirun.yaml``
into an archive folder, e.g. under ``benchmarks/results/`` to be committed; the report
(``recipes/report.py``) reads the archive as it reads the sweep. On a new machine,
:func:`restore_finished_runs` copies them back into the sweep folder: the grid's
``resume=auto`` then finds each of those runs finished and trains nothing for it.

A run is finished when its ``summary.json`` exists (the recipe writes it last). Nothing is
overwritten: a run already in the destination is left as it is.

``only`` (overrides such as ``["algo=esr"]``) restores the runs whose ``overrides.yaml`` holds
all of them, e.g. to seed another grid with the points it shares with this one: the grid then
skips those runs when their settings equal its own (the grid's name may differ), and refuses
them with the differences named otherwise. A filtered restore leaves ``multirun.yaml`` out, as
the archive's grid is not the destination's.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from pathlib import Path

import yaml

__all__ = ["KEPT_FILES", "archive_finished_runs", "restore_finished_runs"]

KEPT_FILES = ("config.yaml", "overrides.yaml", "summary.json", "learning_curve.png")
KEPT_FOLDERS = ("logs",)
_SWEEP_FILE = "multirun.yaml"


def _finished_runs(root: Path) -> list[Path]:
    """Folders under ``root`` holding a ``summary.json`` and a ``config.yaml`` (not searched further down)."""
    found = []
    for current, dirs, files in os.walk(root):
        if "summary.json" in files and "config.yaml" in files:
            found.append(Path(current))
            dirs[:] = []
        else:
            dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d != "report")
    return sorted(found)


def _copy_run(run: Path, destination: Path) -> bool:
    """Copy ``run``'s kept files to ``destination``; ``False`` (nothing copied) when it exists already."""
    if destination.exists():
        return False
    staging = destination.with_name(f".{destination.name}.partial")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    for name in KEPT_FILES:
        if (run / name).is_file():
            shutil.copy2(run / name, staging / name)
    for name in KEPT_FOLDERS:
        if (run / name).is_dir():
            shutil.copytree(run / name, staging / name)
    os.replace(staging, destination)  # a copy cut short never looks like a finished run
    return True


def _holds(run: Path, only: Sequence[str]) -> bool:
    """Whether ``run``'s ``overrides.yaml`` holds every override of ``only``."""
    path = run / "overrides.yaml"
    return not only or (path.is_file() and set(only) <= set(yaml.safe_load(path.read_text()) or ()))


def _copy_tree(source: Path, destination: Path, only: Sequence[str] = ()) -> list[Path]:
    copied = [
        destination / run.relative_to(source)
        for run in _finished_runs(source)
        if _holds(run, only) and _copy_run(run, destination / run.relative_to(source))
    ]
    if not only and (source / _SWEEP_FILE).is_file() and not (destination / _SWEEP_FILE).exists():
        shutil.copy2(source / _SWEEP_FILE, destination / _SWEEP_FILE)
    return copied


def archive_finished_runs(sweep_dir: str | os.PathLike, archive: str | os.PathLike) -> list[Path]:
    """Copy the small files of every finished run under ``sweep_dir`` to ``archive``; returns the new folders."""
    sweep_dir, archive = Path(sweep_dir), Path(archive)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"No sweep folder at {sweep_dir}: pass the grid's hydra.sweep.dir (multirun/<name>).")
    archive.mkdir(parents=True, exist_ok=True)
    return _copy_tree(sweep_dir, archive)


def restore_finished_runs(
    archive: str | os.PathLike, sweep_dir: str | os.PathLike, only: Sequence[str] = ()
) -> list[Path]:
    """Copy an archive's runs (those holding the overrides ``only``) into ``sweep_dir``; returns the new folders.

    Runs already in ``sweep_dir`` are kept as they are.
    """
    archive, sweep_dir = Path(archive), Path(sweep_dir)
    if not archive.is_dir():
        raise FileNotFoundError(f"No archive at {archive}: pass the folder archive_finished_runs wrote.")
    sweep_dir.mkdir(parents=True, exist_ok=True)
    return _copy_tree(archive, sweep_dir, only)
