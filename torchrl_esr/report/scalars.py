"""Read the scalars a run logged through torchrl's ``CSVLogger``.

``torchrl.record.loggers.CSVLogger(exp_name, log_dir)`` writes one file per scalar name at
``<log_dir>/<exp_name>/scalars/<name>.csv``, one ``step,value`` row per call and no header.
A ``/`` in the name is kept as a path separator, so ``offline/eval_return`` lands in
``scalars/offline/eval_return.csv``. The files are opened in append mode, so a resumed run
adds rows after those of the killed run, possibly repeating steps it logged again.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

__all__ = ["find_scalars_dir", "read_scalars"]

SCALARS_DIRNAME = "scalars"


def find_scalars_dir(run_dir: str | os.PathLike) -> Path:
    """Return the ``scalars/`` folder of a run.

    Args:
        run_dir: the experiment folder of a ``CSVLogger`` (the one holding ``scalars/``), or
            its ``log_dir`` when that holds exactly one experiment.

    Raises:
        FileNotFoundError: when ``run_dir`` does not exist or holds no ``scalars/`` folder.
        ValueError: when ``run_dir`` holds several experiments (pass one of them).
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"run directory {run_dir} does not exist")
    direct = run_dir / SCALARS_DIRNAME
    if direct.is_dir():
        return direct
    nested = sorted(p for p in run_dir.glob(f"*/{SCALARS_DIRNAME}") if p.is_dir())
    if len(nested) == 1:
        return nested[0]
    if not nested:
        raise FileNotFoundError(
            f"no '{SCALARS_DIRNAME}/' folder in {run_dir} or its sub-folders; torchrl's "
            f"CSVLogger(exp_name, log_dir) writes <log_dir>/<exp_name>/{SCALARS_DIRNAME}/: "
            "pass that experiment folder"
        )
    choices = ", ".join(str(p.parent) for p in nested)
    raise ValueError(f"{run_dir} holds several experiments ({choices}): pass one of them")


def _parse_row(line: str) -> tuple[float, float] | None:
    """``(step, value)`` from a ``step,value`` line, or None when the line is not one."""
    fields = line.split(",")
    if len(fields) != 2:
        return None
    try:
        return float(fields[0]), float(fields[1])
    except ValueError:
        return None


def _read_scalar_csv(path: Path) -> np.ndarray:
    """Parse one ``step,value`` file into a ``[k, 2]`` float64 array sorted by step.

    A step logged more than once (a resumed run logs again the steps after its last
    checkpoint) keeps its last value. A malformed last line (a run killed mid-write) is
    dropped with a warning; a malformed line anywhere else is an error.
    """
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    rows: list[tuple[float, float]] = []
    for lineno, line in enumerate(lines, start=1):
        row = _parse_row(line)
        if row is not None:
            rows.append(row)
        elif lineno == len(lines):
            warnings.warn(f"{path}: dropped a truncated last line {line!r}", stacklevel=3)
        else:
            raise ValueError(
                f"{path}, line {lineno}: {line!r} is not a 'step,value' row; "
                "the file is not one written by torchrl's CSVLogger"
            )
    if not rows:
        return np.zeros((0, 2))
    data = np.asarray(rows, dtype=np.float64)  # [rows, 2]
    # Keep the last occurrence of each step: np.unique returns the first index of each value,
    # so look the steps up in the reversed array.
    steps_reversed = data[::-1, 0]
    _, first_in_reversed = np.unique(steps_reversed, return_index=True)
    last = len(data) - 1 - first_in_reversed  # sorted by step, as np.unique sorts
    return data[last]  # [k, 2]


def read_scalars(run_dir: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read every scalar a run logged with torchrl's ``CSVLogger``.

    Args:
        run_dir: the experiment folder (holding ``scalars/``), or a ``log_dir`` holding one
            experiment; see :func:`find_scalars_dir`.

    Returns:
        ``{name: array [k, 2]}`` with columns ``(step, value)``, rows sorted by step, one row
        per step (the last value logged for it wins). Names use ``/`` whatever the OS, e.g.
        ``"offline/eval_return"``.
    """
    scalars_dir = find_scalars_dir(run_dir)
    scalars = {}
    for path in sorted(scalars_dir.rglob("*.csv")):
        name = path.relative_to(scalars_dir).with_suffix("").as_posix()
        scalars[name] = _read_scalar_csv(path)
    return scalars
