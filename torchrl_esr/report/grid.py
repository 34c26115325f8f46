"""A sweep's grid and its runs: the points a Hydra multirun asks for, and the status of each.

A sweep folder (``hydra.sweep.dir``) holds one run folder per grid point (named by its swept values,
:mod:`torchrl_esr.grid_launch`, or by all its overrides in grids run before), each with the files of
:mod:`torchrl_esr.runs.layout` (the recipe's resolved ``config.yaml``, ``overrides.yaml``, and
``summary.json`` once the run has finished) and Hydra's ``.hydra/``; Hydra also writes
``multirun.yaml`` in the sweep folder. An archive of a grid (:mod:`torchrl_esr.report.archive`)
holds its finished runs packed, and is read as the sweep folder it was packed from.

A grid point is ``(env, algo, level, seed)`` plus the values of any other swept key (e.g.
``network.num_members``), which join the algorithm's name as ``esr[network.num_members=4]``.
Every point has a status:

- ``finished``: ``summary.json`` exists and holds an online evaluation (its record also carries the
  run's final and pre-trained agents evaluated again on many episodes, ``final_evaluation.json``
  and ``pretrained_evaluation.json``, where ``recipes/evaluate_run.py`` wrote them);
- ``running``: no ``summary.json`` and a ``.lock`` held by a live process
  (:func:`torchrl_esr.files.lock_is_held`). Locks are seen from this host only;
- ``stopped``: a begun run (``config.yaml``) with no ``summary.json``, no live lock and no
  ``error.txt``: it was interrupted or killed (a session or job that ended, Ctrl-C) and recorded
  no error; the same grid command resumes it (the note says whether from a checkpoint);
- ``failed``: an unusable ``summary.json``; or, with no summary and no live lock, an
  ``error.txt`` (the recipe's traceback of an exception) or no ``config.yaml`` (the job was
  refused at start-up, which the grid's log says);
- ``missing``: an expected point without a folder. The expected points are the jobs Hydra's
  basic sweeper makes of ``multirun.yaml`` (``hydra.sweeper.params``, then ``hydra.overrides.task``,
  which wins for the same key; a key not swept takes its single override or the sweep's base
  config). Without ``multirun.yaml`` they are inferred from the folders found: per env, the
  product of the algorithms, levels, seeds and variants seen for it.

A packed job (``seeds=[3,4,5]``: the recipe trains those seeds in one process) writes one ordinary run
folder per seed, ``<its folder>/seed=<s>``, and nothing else in its own folder: its grid points are one
per listed seed, each with its own status (a seed without a folder is missing), as if each seed were a
separate point. A job's ``seeds`` (its override, else the sweep's config) stand for its seeds whatever
``seed`` it has, so a sweep of ``seed`` beside ``seeds`` expects the seeds listed (the recipe refuses
that combination, docs/grids.md); a sweep over lists of seeds (``seeds=[0,1],[2,3]``) expects each
job's, and ``seeds`` is never a variant of the method. A packed job's folder that no run began in (left
empty: the job was refused at start-up) is a failed point for each of its seeds.

Group overrides name their option, and the option's ``name`` field is assumed to equal it
(``env=reacher`` is ``env.name: reacher``, ``algo=esr`` is ``algo.name: esr``), as in
``recipes/config``.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import tempfile
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

from torchrl_esr.files import lock_is_held
from torchrl_esr.report.archive import PACK_FILE, unpack_runs
from torchrl_esr.runs.layout import (
    CONFIG_FILE,
    ERROR_FILE,
    EVALUATION_FILES,
    HYDRA_DIR,
    OVERRIDES_FILE,
    SUMMARY_FILE,
    RunLayout,
)

__all__ = [
    "MULTIRUN_FILE",
    "STATUSES",
    "UNFINISHED",
    "GridPoint",
    "RunRecord",
    "Sweep",
    "expected_points",
    "read_run",
    "scan_sweep",
]

STATUSES = ("finished", "running", "stopped", "failed", "missing")
UNFINISHED = ("running", "stopped", "failed", "missing")  # what the same grid command still runs
MULTIRUN_FILE = "multirun.yaml"  # Hydra's record of the sweep, in the sweep folder
NO_DATASET = "none"  # dataset.kind of a run without offline data (torchrl_esr.data); its level is reported as this
SEEDS_KEY = "seeds"  # a packed job's seeds (a list, or null): one run folder per seed, <job folder>/seed=<s>
NAME_ITEM_SEP = re.compile(r",(?![^\[]*\])")  # the commas between a folder name's items, not those in [0,1]
# Grid keys -> where they live in the resolved config; override keys that set them.
GRID_KEYS = {"env": ("env", "name"), "algo": ("algo", "name"), "level": ("dataset", "level"), "seed": ("seed",)}
OVERRIDE_KEYS = {
    "env": "env",
    "env.name": "env",
    "algo": "algo",
    "algo.name": "algo",
    "dataset.level": "level",
    "seed": "seed",
}


@dataclass(frozen=True, order=True)
class GridPoint:
    """One point of a sweep: env pair, algorithm, dataset level, seed and other swept values."""

    env: str
    algo: str
    level: str
    seed: int
    variant: tuple[tuple[str, str], ...] = ()

    @property
    def method(self) -> str:
        """The algorithm with the other swept values, e.g. ``esr[network.num_members=4]``."""
        if not self.variant:
            return self.algo
        return f"{self.algo}[{','.join(f'{k}={v}' for k, v in self.variant)}]"

    @property
    def cell(self) -> str:
        """The table row of the point: env pair and data level."""
        return f"{self.env} · {self.level}"

    @property
    def label(self) -> str:
        return f"env={self.env} algo={self.method} level={self.level} seed={self.seed}"

    def as_dict(self) -> dict:
        return {"env": self.env, "algo": self.algo, "level": self.level, "seed": self.seed, **dict(self.variant)}


@dataclass
class RunRecord:
    """A grid point and what its folder holds (``path`` is None for a missing point; ``config`` is the
    run's resolved ``config.yaml``, empty where it has none; ``evaluations`` its agents evaluated again,
    by phase: ``{"online": final_evaluation.json, "offline": pretrained_evaluation.json}``, those it has)."""

    point: GridPoint
    status: str
    path: Path | None = None
    summary: dict | None = None
    note: str | None = None
    config: dict = field(default_factory=dict)
    evaluations: dict[str, dict] = field(default_factory=dict)


@dataclass
class Sweep:
    """Every grid point of a sweep with its status, plus folders that could not be placed."""

    path: Path
    records: list[RunRecord]
    expected_from: str  # "multirun.yaml" or "folders"
    duplicates: list[RunRecord] = field(default_factory=list)  # extra folders of a point already placed
    unexpected: list[RunRecord] = field(default_factory=list)  # points not in multirun.yaml's grid
    unreadable: list[tuple[Path, str]] = field(default_factory=list)

    def by_status(self, status: str) -> list[RunRecord]:
        return [record for record in self.records if record.status == status]


# ------------------------------------------------------------------ the grid
def _parse_overrides(lines: Iterable[str]) -> list:
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create().parse_overrides(list(lines))


def _lookup(config: Mapping, path: Sequence[str]):
    node = config
    for key in path:
        if not isinstance(node, Mapping) or key not in node:
            return None
        node = node[key]
    return node


def _grid_key(key: str) -> str:
    """``env``/``algo``/``level``/``seed`` for an override key that sets one, else the key itself."""
    return OVERRIDE_KEYS.get(key, key)


def _level_or(config: Mapping, level):
    """``level``, or ``none`` for a config without offline data (``dataset=none``: its level is unused)."""
    return NO_DATASET if _lookup(config, ("dataset", "kind")) == NO_DATASET else level


def _seeds(value) -> list[int]:
    """A ``seeds`` value as its seeds: a list, or its override's text (``[3,4,5]``); none for null or empty."""
    seeds = yaml.safe_load(value) if isinstance(value, str) else value
    return [int(seed) for seed in seeds or ()]


def _sweep_jobs(multirun: Mapping) -> tuple[list[dict[str, str]], set[str]]:
    """The jobs Hydra's basic sweeper launches for ``multirun`` (``{grid key: value}`` each), and
    the grid keys it sweeps: its ``split_arguments`` of the parsed ``hydra.sweeper.params`` and
    ``hydra.overrides.task`` (the later override of a key wins, as in the sweeper)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

    hydra_cfg = multirun.get("hydra") or {}
    params = (hydra_cfg.get("sweeper") or {}).get("params") or {}
    lines = [f"{key}={value}" for key, value in params.items()]
    lines += list((hydra_cfg.get("overrides") or {}).get("task") or [])
    overrides = [override for override in _parse_overrides(lines) if not override.is_delete()]
    last = {override.get_key_element(): override for override in overrides}
    grid_key = {element: _grid_key(override.key_or_group) for element, override in last.items()}
    swept = {grid_key[element] for element, override in last.items() if override.is_sweep_override()}
    (jobs,) = BasicSweeper.split_arguments(overrides, max_batch_size=None)  # one batch: [[f"{key}={value}", ...]]
    return [dict((grid_key[k], v) for k, v in (item.split("=", 1) for item in job)) for job in jobs], swept


def expected_points(multirun_file: str | os.PathLike) -> tuple[list[GridPoint], list[str]]:
    """The grid a ``multirun.yaml`` asks for, and its variant keys (swept keys beyond the four).

    Sweeps in ``hydra.overrides.task`` win over ``hydra.sweeper.params`` for the same key.
    """
    multirun = yaml.safe_load(Path(multirun_file).read_text()) or {}
    jobs, swept = _sweep_jobs(multirun)
    base = {SEEDS_KEY: _lookup(multirun, (SEEDS_KEY,))}
    for key, path in GRID_KEYS.items():
        value = _level_or(multirun, _lookup(multirun, path)) if key == "level" else _lookup(multirun, path)
        if value is None and any(key not in job for job in jobs):
            raise ValueError(f"{multirun_file} sets no {'.'.join(path)} and no override of it sweeps or sets it")
        base[key] = str(value)
    variant_keys = sorted(swept - set(GRID_KEYS) - {SEEDS_KEY})
    points = set()
    for job in jobs:
        values = {**base, **job}
        variant = tuple((key, values[key]) for key in variant_keys)
        for seed in _seeds(values[SEEDS_KEY]) or [int(values["seed"])]:  # a packed job: one point per seed
            points.add(GridPoint(values["env"], values["algo"], values["level"], seed, variant))
    return sorted(points), variant_keys


def _inferred_points(points: Iterable[GridPoint]) -> list[GridPoint]:
    """Per env, the product of the algorithms (with variants), levels and seeds seen for it."""
    by_env: dict[str, list[GridPoint]] = {}
    for point in points:
        by_env.setdefault(point.env, []).append(point)
    out = set()
    for env, found in by_env.items():
        methods = {(p.algo, p.variant) for p in found}
        levels = {p.level for p in found}
        seeds = {p.seed for p in found}
        out.update(
            GridPoint(env, algo, level, seed, variant)
            for (algo, variant), level, seed in itertools.product(methods, levels, seeds)
        )
    return sorted(out)


# ------------------------------------------------------------------ run folders
def _overrides_of(run: Path) -> dict[str, str]:
    """The run's own ``overrides.yaml`` (the recipe's), else Hydra's, else its folder name (``k=v,k=v``,
    a grid point's name, where ``k=[0,1]`` is one item; a hashed name's ``sha256-...`` item says nothing)."""
    layout = RunLayout(run)
    files = [file for file in (layout.overrides_file, layout.hydra_dir / OVERRIDES_FILE) if file.is_file()]
    if files:
        lines = yaml.safe_load(files[0].read_text()) or []
    else:
        lines = [item for item in NAME_ITEM_SEP.split(run.name) if "=" in item]
    return {
        _grid_key(o.key_or_group): o.get_value_element_as_str()
        for o in _parse_overrides(lines)
        if not o.is_delete() and not o.is_sweep_override()
    }


def _read_config(layout: RunLayout) -> dict:
    """The recipe's ``config.yaml``, else Hydra's (a job that stopped before the recipe wrote its own)."""
    for file in (layout.config_file, layout.hydra_dir / CONFIG_FILE):
        if file.is_file():
            return yaml.safe_load(file.read_text()) or {}
    return {}


def _point_of(run: Path, config: Mapping, variant_keys: Sequence[str], defaults: Mapping | None) -> GridPoint:
    """The grid point of a run folder: its config, else its overrides, else the sweep's ``defaults``."""
    overrides = _overrides_of(run)
    fields = {}
    for key, path in GRID_KEYS.items():
        value = _lookup(config, path)
        if value is None or (isinstance(value, str) and "${" in value):
            value = overrides.get(key)
        if value is None and defaults is not None:
            value = _lookup(defaults, path)
        if key == "level":
            value = _level_or(config or defaults or {}, value)
        if value is None:
            raise ValueError(f"{run}: neither {CONFIG_FILE} nor {HYDRA_DIR}/{OVERRIDES_FILE} gives {'.'.join(path)}")
        fields[key] = str(value)
    variant = []
    for key in variant_keys:
        value = overrides.get(key, _lookup(config, key.lstrip("+~").split(".")))
        variant.append((key, "?" if value is None else str(value)))
    return GridPoint(fields["env"], fields["algo"], fields["level"], int(fields["seed"]), tuple(variant))


def _summary_record(point: GridPoint, layout: RunLayout) -> RunRecord:
    """A run with a ``summary.json``: finished if it holds an online evaluation, else failed."""
    try:
        summary = json.loads(layout.summary_file.read_text())
    except json.JSONDecodeError as err:
        return RunRecord(point, "failed", layout.path, note=f"{SUMMARY_FILE} unreadable ({err})")
    if not (summary.get("online") or {}).get("score"):
        return RunRecord(point, "failed", layout.path, summary, note=f"{SUMMARY_FILE} holds no online evaluation")
    return RunRecord(point, "finished", layout.path, summary, evaluations=_evaluations(layout))


def _evaluations(layout: RunLayout) -> dict[str, dict]:
    """The run's agents evaluated again, by phase (those it has); a file that is not one of
    ``recipes/evaluate_run.py``'s for its phase is left out with a warning (the run stays finished: its
    own evaluations are intact)."""
    found = {}
    for phase in EVALUATION_FILES:
        file = layout.evaluation_file(phase)
        if not file.is_file():
            continue
        try:
            evaluation = json.loads(file.read_text())
        except json.JSONDecodeError as err:
            evaluation = err
        readable = isinstance(evaluation, dict) and {"episodes", "return"} <= set(evaluation)
        if readable and evaluation.get("phase") == phase:
            found[phase] = evaluation
            continue
        warnings.warn(
            f"{file}: not an evaluation of the {phase} agent written by recipes/evaluate_run.py "
            f"({evaluation!r:.80}); left out of the report. Remove it and evaluate again: "
            f"python recipes/evaluate_run.py {layout.path} --phase {phase} --episodes 50",
            stacklevel=2,
        )
    return found


def _unfinished_record(point: GridPoint, layout: RunLayout, config: Mapping) -> RunRecord:
    """A run without a summary: running (a live lock), failed (an error or no start) or stopped."""
    if lock_is_held(layout.lock_file):
        return RunRecord(point, "running", layout.path)
    elsewhere = None
    if not layout.config_file.is_file():  # the recipe stopped at start-up, or wrote its run elsewhere
        elsewhere = f"no {CONFIG_FILE}: the job stopped before its run began" + (
            f" or wrote it to run_dir={config['run_dir']!r}" if config.get("run_dir") else ""
        )
    logs = sorted(layout.path.glob("*.log"))
    note = f"no {SUMMARY_FILE} and no live lock" + (f"; log: {logs[0].name}" if logs else "")
    if layout.error_file.is_file():
        status = "failed"
        note += f"; {ERROR_FILE}: {_last_error(layout.error_file)}"
    elif elsewhere is not None:  # refused at start-up (the refusal is in the grid's log), or run elsewhere
        status = "failed"
    else:
        status = "stopped"
        checkpoints = layout.checkpoint_dir
        has_checkpoint = checkpoints.is_dir() and any(checkpoints.iterdir())
        note += "; no error recorded: the same grid command resumes it " + (
            "from its last checkpoint" if has_checkpoint else "from the start (no checkpoint yet)"
        )
    if elsewhere is not None:
        note += f"; {elsewhere}"
    return RunRecord(point, status, layout.path, note=note)


def read_run(run: str | os.PathLike, variant_keys: Sequence[str] = (), defaults: Mapping | None = None) -> RunRecord:
    """The grid point and status of one run folder.

    The point comes from the recipe's ``config.yaml``, else Hydra's ``.hydra/config.yaml``
    (a job that stopped before the recipe wrote its own), with ``overrides.yaml`` (the
    recipe's, else Hydra's, else the folder name ``key=value,...``: the swept keys of
    :func:`torchrl_esr.grid_launch.point_dirname`, or every override in a grid named by
    Hydra's ``hydra.job.override_dirname`` before it) for what neither holds and for
    ``variant_keys``, and last ``defaults`` (the sweep's ``multirun.yaml``) for keys the grid
    does not sweep. Folders are placed by what they hold, whatever their names.

    Raises:
        ValueError: when the folder says neither env, algo, level nor seed.
    """
    layout = RunLayout(run)
    config = _read_config(layout)
    point = _point_of(layout.path, config, variant_keys, defaults)
    if layout.summary_file.is_file():
        record = _summary_record(point, layout)
    else:
        record = _unfinished_record(point, layout, config)
    record.config = config
    return record


def _last_error(path: Path) -> str:
    """The last exception line of a run's ``error.txt`` (the recipe appends one traceback per failure)."""
    lines = [line for line in path.read_text().splitlines() if line.strip() and not line.startswith(" ")]
    return lines[-1] if lines else "empty"


def _run_folders(root: Path, skip: Path | None) -> list[Path]:
    """Folders under ``root`` holding ``config.yaml``, ``overrides.yaml`` or ``.hydra/`` (not searched further down)."""
    found = []
    for current, dirs, files in os.walk(root):
        here = Path(current)
        if skip is not None and here.resolve() == skip:
            dirs[:] = []
            continue
        if here != root and (CONFIG_FILE in files or OVERRIDES_FILE in files or HYDRA_DIR in dirs):
            found.append(here)
            dirs[:] = []
            continue
        if here.parent == root and not files and not dirs:  # an empty grid folder: its job stopped at once
            found.append(here)
            continue
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))  # .hydra, .submitit, ...
    return found


def _records_of(folder: Path, variant_keys: Sequence[str], defaults: Mapping | None) -> list[RunRecord]:
    """:func:`read_run` of ``folder``; for an empty packed job's folder (no run began: the job was refused at
    start-up) one record of its status per seed of the job's ``seeds`` (its name's, else the sweep's)."""
    record = read_run(folder, variant_keys, defaults)
    if record.config or any(folder.iterdir()):
        return [record]
    seeds = _seeds(_overrides_of(folder).get(SEEDS_KEY, _lookup(defaults or {}, (SEEDS_KEY,))))
    return [replace(record, point=replace(record.point, seed=seed)) for seed in seeds] or [record]


def _read_folders(
    root: Path, skip: Path | None, variant_keys: Sequence[str], defaults: Mapping | None
) -> tuple[list[RunRecord], list[tuple[Path, str]]]:
    """Every run folder under ``root`` read, and the folders that could not be read with why."""
    found, unreadable = [], []
    for folder in _run_folders(root, skip):
        try:
            found.extend(_records_of(folder, variant_keys, defaults))
        except (ValueError, yaml.YAMLError) as err:
            unreadable.append((folder, str(err)))
    return found, unreadable


def _read_pack(
    sweep_dir: Path, variant_keys: Sequence[str], defaults: Mapping | None
) -> tuple[list[RunRecord], list[tuple[Path, str]]]:
    """The runs of the sweep's pack (:mod:`torchrl_esr.report.archive`), placed at ``SWEEP/runs.tar.xz/<run>``."""
    pack = sweep_dir / PACK_FILE
    if not pack.is_file():
        return [], []
    with tempfile.TemporaryDirectory() as folder:
        unpack_runs(pack, folder)
        found, unreadable = _read_folders(Path(folder), None, variant_keys, defaults)
    for record in found:
        record.path = pack / record.path.relative_to(folder)
    return found, [(pack / path.relative_to(folder), why) for path, why in unreadable]


_RANK = {"finished": 0, "running": 1, "stopped": 2, "failed": 3}


def scan_sweep(sweep_dir: str | os.PathLike, *, skip: str | os.PathLike | None = None) -> Sweep:
    """Read every run folder of a sweep, or of an archive's pack, and give every expected grid point a status.

    Args:
        sweep_dir: the sweep folder (``hydra.sweep.dir``), or a grid's archive.
        skip: a folder under it not to search (the report's own output).
    """
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"sweep folder {sweep_dir} does not exist")
    multirun = sweep_dir / MULTIRUN_FILE
    expected, variant_keys = expected_points(multirun) if multirun.is_file() else (None, [])
    defaults = yaml.safe_load(multirun.read_text()) if multirun.is_file() else None
    skip_path = Path(skip).resolve() if skip is not None else None
    found, unreadable = _read_folders(sweep_dir, skip_path, variant_keys, defaults)
    packed, unreadable_packed = _read_pack(sweep_dir, variant_keys, defaults)
    found, unreadable = found + packed, unreadable + unreadable_packed
    placed: dict[GridPoint, RunRecord] = {}
    duplicates = []
    for record in sorted(found, key=lambda r: (_RANK[r.status], str(r.path))):
        if record.point in placed:
            duplicates.append(record)
        else:
            placed[record.point] = record
    if expected is None:
        expected_from, expected = "folders", _inferred_points(placed)
    else:
        expected_from = MULTIRUN_FILE
    records = [placed.get(point, RunRecord(point, "missing")) for point in expected]
    unexpected = [record for point, record in sorted(placed.items()) if point not in set(expected)]
    return Sweep(sweep_dir, records, expected_from, duplicates, unexpected, unreadable)
