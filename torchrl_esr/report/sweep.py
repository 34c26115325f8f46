"""One report for a Hydra multirun sweep of the recipe: tables, curves, probabilities of improvement.

A sweep folder (``hydra.sweep.dir``) holds one run folder per grid point (named by its swept values,
:mod:`torchrl_esr.grid_launch`, or by all its overrides in grids run before), each with the recipe's
``config.yaml`` (resolved config), ``summary.json`` once the run has finished (see
:func:`torchrl_esr.train.summary.run_summary`) and Hydra's ``.hydra/`` (``config.yaml``,
``overrides.yaml``); Hydra also writes ``multirun.yaml`` in the sweep folder.

A grid point is ``(env, algo, level, seed)`` plus the values of any other swept key (e.g.
``network.num_members``), which join the algorithm's name as ``esr[network.num_members=4]``.
Every point has a status:

- ``finished``: ``summary.json`` exists and holds an online evaluation;
- ``running``: no ``summary.json`` and a ``.lock`` file held by a live process (an ``fcntl``
  lock on it, as :class:`~torchrl_esr.runs.run_dir.RunDirectory` takes; a live pid written in
  it where the file system has no flock). Locks are seen from this host only;
- ``stopped``: a begun run (``config.yaml``) with no ``summary.json``, no live lock and no
  ``error.txt``: it was interrupted or killed (a session or job that ended, Ctrl-C) and recorded
  no error; the same grid command resumes it (the note says whether from a checkpoint);
- ``failed``: an unusable ``summary.json``; or, with no summary and no live lock, an
  ``error.txt`` (the recipe's traceback of an exception) or no ``config.yaml`` (the job was
  refused at start-up, which the grid's log says);
- ``missing``: an expected point without a folder. The expected points are the product of the
  swept values of ``multirun.yaml`` (``hydra.overrides.task`` and ``hydra.sweeper.params``; a
  key not swept takes its single override or the sweep's base config). Without
  ``multirun.yaml`` they are inferred from the folders found: per env, the product of the
  algorithms, levels, seeds and variants seen for it.

Group overrides name their option, and the option's ``name`` field is assumed to equal it
(``env=reacher`` is ``env.name: reacher``, ``algo=esr`` is ``algo.name: esr``), as in
``recipes/config``.

Scores: the evaluation's ``score`` where the env
family has one (success x 100), else ``return``; offline = last evaluation on M_i (none for
methods without pre-training), online = last evaluation on M_j, area = mean over the online
evaluations (the area under the learning curve divided by its length, for evenly spaced
evaluations). Aggregates are :mod:`torchrl_esr.report.aggregate`'s IQM with stratified-bootstrap
intervals over seeds; the probability of improvement is rliable's
(``metrics.probability_of_improvement``, Mann-Whitney U, computed by :func:`pairwise_improvement`)
with its stratified-bootstrap interval.
"""

from __future__ import annotations

import itertools
import json
import os
import re
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from torchrl_esr.report.aggregate import (
    DEFAULT_CONFIDENCE,
    DEFAULT_REPS,
    _rliable,
    _seeded_numpy_global_rng,
    aggregate_curves,
)
from torchrl_esr.report.aggregate_plot import plot_curve_aggregates
from torchrl_esr.report.table import format_score_table, score_summary
from torchrl_esr.runs.layout import ERROR_FILE, HYDRA_DIR, RunLayout
from torchrl_esr.runs.lock import lock_is_held

__all__ = [
    "ALL_SHARED",
    "GridPoint",
    "RunRecord",
    "Sweep",
    "expected_points",
    "is_esr",
    "pairwise_improvement",
    "probability_of_improvement",
    "read_run",
    "run_score",
    "scan_sweep",
    "write_sweep_report",
]

STATUSES = ("finished", "running", "stopped", "failed", "missing")
UNFINISHED = ("running", "stopped", "failed", "missing")  # what the same grid command still runs
METRICS = ("score", "return")  # the first one an evaluation has is the run's score
# run-folder files that torchrl_esr.runs.run_dir writes (named here, not imported: the report reads
# folders without the training stack; tests/report/test_sweep.py checks that the names agree)
MULTIRUN_FILE = "multirun.yaml"
NO_DATASET = "none"  # dataset.kind of a run without offline data (torchrl_esr.data); its level is reported as this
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
ESR_PREFIX = "esr"
ALL_SHARED = "all shared"  # the cell of a probability of improvement pooled over the pairs and levels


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
    """A grid point and what its folder holds (``path`` is None for a missing point)."""

    point: GridPoint
    status: str
    path: Path | None = None
    summary: dict | None = None
    note: str | None = None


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


def is_esr(method: str) -> bool:
    """Whether a table row is an ESR variant (its algorithm name starts with ``esr``)."""
    return method.startswith(ESR_PREFIX)


def run_score(metrics: Mapping) -> float:
    """The headline number of one evaluation: its first metric of :data:`METRICS`."""
    for name in METRICS:
        if name in metrics:
            return float(metrics[name])
    raise ValueError(f"an evaluation has none of {METRICS}: {sorted(metrics)}")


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


def expected_points(multirun_file: str | os.PathLike) -> tuple[list[GridPoint], list[str]]:
    """The grid a ``multirun.yaml`` asks for, and its variant keys (swept keys beyond the four).

    Sweeps in ``hydra.overrides.task`` win over ``hydra.sweeper.params`` for the same key.
    """
    multirun = yaml.safe_load(Path(multirun_file).read_text()) or {}
    hydra_cfg = multirun.get("hydra") or {}
    params = (hydra_cfg.get("sweeper") or {}).get("params") or {}
    lines = [f"{key}={value}" for key, value in params.items()]
    lines += list((hydra_cfg.get("overrides") or {}).get("task") or [])
    values: dict[str, list[str]] = {}
    swept: set[str] = set()
    for override in _parse_overrides(lines):
        if override.is_delete():
            continue
        key = _grid_key(override.key_or_group)
        if override.is_sweep_override():
            values[key] = list(override.sweep_string_iterator())
            swept.add(key)
        else:
            values[key] = [override.get_value_element_as_str()]
            swept.discard(key)
    for key, path in GRID_KEYS.items():
        if key not in values:
            value = _level_or(multirun, _lookup(multirun, path)) if key == "level" else _lookup(multirun, path)
            if value is None:
                raise ValueError(f"{multirun_file} sets no {'.'.join(path)} and no override of it sweeps or sets it")
            values[key] = [str(value)]
    variant_keys = sorted(swept - set(GRID_KEYS))
    axes = [values[key] for key in GRID_KEYS] + [values[key] for key in variant_keys]
    points = [
        GridPoint(env, algo, level, int(seed), tuple(zip(variant_keys, rest)))
        for env, algo, level, seed, *rest in itertools.product(*axes)
    ]
    return sorted(set(points)), variant_keys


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
    a grid point's name; a hashed name's ``sha256-...`` item says nothing)."""
    files = [file for file in (run / "overrides.yaml", run / HYDRA_DIR / "overrides.yaml") if file.is_file()]
    if files:
        lines = yaml.safe_load(files[0].read_text()) or []
    else:
        lines = [item for item in run.name.split(",") if "=" in item]
    return {
        _grid_key(o.key_or_group): o.get_value_element_as_str()
        for o in _parse_overrides(lines)
        if not o.is_delete() and not o.is_sweep_override()
    }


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
    run = Path(run)
    config: dict = {}
    for file in (run / "config.yaml", run / HYDRA_DIR / "config.yaml"):
        if file.is_file():
            config = yaml.safe_load(file.read_text()) or {}
            break
    elsewhere = None
    if not (run / "config.yaml").is_file():  # the recipe stopped at start-up, or wrote its run elsewhere
        elsewhere = "no config.yaml: the job stopped before its run began" + (
            f" or wrote it to run_dir={config['run_dir']!r}" if config.get("run_dir") else ""
        )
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
            raise ValueError(f"{run}: neither config.yaml nor .hydra/overrides.yaml gives {'.'.join(path)}")
        fields[key] = str(value)
    variant = []
    for key in variant_keys:
        value = overrides.get(key, _lookup(config, key.lstrip("+~").split(".")))
        variant.append((key, "?" if value is None else str(value)))
    point = GridPoint(fields["env"], fields["algo"], fields["level"], int(fields["seed"]), tuple(variant))

    summary_file = run / "summary.json"
    if summary_file.is_file():
        try:
            summary = json.loads(summary_file.read_text())
        except json.JSONDecodeError as err:
            return RunRecord(point, "failed", run, note=f"summary.json unreadable ({err})")
        if not (summary.get("online") or {}).get("score"):
            return RunRecord(point, "failed", run, summary, note="summary.json holds no online evaluation")
        return RunRecord(point, "finished", run, summary)
    if lock_is_held(RunLayout(run).lock_file):
        return RunRecord(point, "running", run)
    logs = sorted(run.glob("*.log"))
    note = "no summary.json and no live lock" + (f"; log: {logs[0].name}" if logs else "")
    if RunLayout(run).error_file.is_file():
        status = "failed"
        note += f"; {ERROR_FILE}: {_last_error(RunLayout(run).error_file)}"
    elif elsewhere is not None:  # refused at start-up (the refusal is in the grid's log), or run elsewhere
        status = "failed"
    else:
        status = "stopped"
        checkpoints = RunLayout(run).checkpoint_dir
        has_checkpoint = checkpoints.is_dir() and any(checkpoints.iterdir())
        note += "; no error recorded: the same grid command resumes it " + (
            "from its last checkpoint" if has_checkpoint else "from the start (no checkpoint yet)"
        )
    if elsewhere is not None:
        note += f"; {elsewhere}"
    return RunRecord(point, status, run, note=note)


def _last_error(path: Path) -> str:
    """The last exception line of a run's ``error.txt`` (the recipe appends one traceback per failure)."""
    lines = [line for line in path.read_text().splitlines() if line.strip() and not line.startswith(" ")]
    return lines[-1] if lines else "empty"


def _run_folders(root: Path, skip: Path | None) -> list[Path]:
    """Folders under ``root`` holding ``config.yaml`` or ``.hydra/`` (not searched further down)."""
    found = []
    for current, dirs, files in os.walk(root):
        here = Path(current)
        if skip is not None and here.resolve() == skip:
            dirs[:] = []
            continue
        if here != root and ("config.yaml" in files or "overrides.yaml" in files or HYDRA_DIR in dirs):
            found.append(here)
            dirs[:] = []
            continue
        if here.parent == root and not files and not dirs:  # an empty grid folder: its job stopped at once
            found.append(here)
            continue
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))  # .hydra, .submitit, ...
    return found


_RANK = {"finished": 0, "running": 1, "stopped": 2, "failed": 3}


def scan_sweep(sweep_dir: str | os.PathLike, *, skip: str | os.PathLike | None = None) -> Sweep:
    """Read every run folder of a sweep and give every expected grid point a status.

    Args:
        sweep_dir: the sweep folder (``hydra.sweep.dir``).
        skip: a folder under it not to search (the report's own output).
    """
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise FileNotFoundError(f"sweep folder {sweep_dir} does not exist")
    multirun = sweep_dir / MULTIRUN_FILE
    expected, variant_keys = expected_points(multirun) if multirun.is_file() else (None, [])
    defaults = yaml.safe_load(multirun.read_text()) if multirun.is_file() else None
    skip_path = Path(skip).resolve() if skip is not None else None
    found, unreadable = [], []
    for folder in _run_folders(sweep_dir, skip_path):
        try:
            found.append(read_run(folder, variant_keys, defaults))
        except (ValueError, yaml.YAMLError) as err:
            unreadable.append((folder, str(err)))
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


# ------------------------------------------------------------------ scores
def _row(record: RunRecord) -> dict:
    summary = record.summary
    offline, online = summary.get("offline") or {}, summary["online"]
    curve = [(int(step), run_score(metrics)) for step, metrics in online.get("evals") or []]
    if not curve:
        curve = [(int(online.get("frames") or 0), run_score(online["score"]))]
    values = [value for _, value in curve]
    return {
        **record.point.as_dict(),
        "method": record.point.method,
        "cell": record.point.cell,
        "path": str(record.path),
        "offline": None if not offline.get("score") else run_score(offline["score"]),
        "online": run_score(online["score"]),
        "area": float(np.mean(values)),
        "curve_steps": [step for step, _ in curve],
        "curve": values,
        "offline_seconds": offline.get("seconds"),
        "online_seconds": online.get("seconds"),
        "process_seconds": summary.get("process_seconds"),
        "pretrained_by": offline.get("pretrained_by"),
    }


def _results(rows: Sequence[dict], key: str) -> dict:
    """``{method: {cell: {"offline": [...] or None, "online": [...]}}}`` for :func:`score_summary`."""
    results: dict = {}
    for row in rows:
        cell = results.setdefault(row["method"], {}).setdefault(row["cell"], {"offline": [], "online": []})
        cell["online"].append(row[key])
        if row["offline"] is not None:
            cell["offline"].append(row["offline"])
    for per_cell in results.values():
        for cell in per_cell.values():
            cell["offline"] = cell["offline"] or None  # no pre-training (e.g. SAC from scratch)
    return results


def pairwise_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """rliable's ``metrics.probability_of_improvement`` as one numpy expression: per task the
    fraction of run pairs with x > y, ties counting a half (the Mann-Whitney U statistic over
    ``runs_x * runs_y``), averaged over tasks.

    Workaround: rliable calls ``scipy.stats.mannwhitneyu`` once per task and bootstrap replicate,
    which made the report of the 90-run exploration screen take over 20 minutes; this gives the
    same numbers (``tests/report/test_sweep.py``).
    """
    diff = scores_x[:, None, :] - scores_y[None, :, :]  # [runs_x, runs_y, tasks]
    return float(((diff > 0) + 0.5 * (diff == 0)).mean((0, 1)).mean())


def probability_of_improvement(
    scores_x: np.ndarray,
    scores_y: np.ndarray,
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
) -> dict:
    """rliable's P(X > Y) of ``[runs_x, tasks]`` and ``[runs_y, tasks]`` scores (:func:`pairwise_improvement`),
    with rliable's stratified-bootstrap CI.

    Returns ``{"probability", "ci": [low, high], "runs_x", "runs_y", "tasks"}``.
    """
    scores_x, scores_y = np.asarray(scores_x, dtype=np.float64), np.asarray(scores_y, dtype=np.float64)
    if scores_x.ndim != 2 or scores_y.ndim != 2 or scores_x.shape[1] != scores_y.shape[1]:
        raise ValueError(f"scores must be [runs, tasks] with the same tasks; got {scores_x.shape}, {scores_y.shape}")
    library, _ = _rliable()
    with _seeded_numpy_global_rng(seed):
        points, intervals = library.get_interval_estimates(
            {"pair": [scores_x, scores_y]},
            lambda x, y: np.array([pairwise_improvement(x, y)]),
            reps=reps,
            confidence_interval_size=confidence,
        )
    ci = intervals["pair"]  # [2 (low, high), 1]
    return {
        "probability": float(points["pair"][0]),
        "ci": [float(ci[0, 0]), float(ci[1, 0])],
        "runs_x": scores_x.shape[0],
        "runs_y": scores_y.shape[0],
        "tasks": scores_x.shape[1],
    }


def _improvements(rows: Sequence[dict], key: str = "online", **kwargs) -> list[dict]:
    """P(ESR row > other row) of ``row[key]`` (the final online score, or ``"area"``), per cell and
    over the cells both share."""
    scores: dict[str, dict[str, list[float]]] = {}
    for row in rows:
        scores.setdefault(row["method"], {}).setdefault(row["cell"], []).append(row[key])
    out = []
    for x, y in itertools.permutations(scores, 2):
        if not is_esr(x):
            continue
        shared = [cell for cell in scores[x] if cell in scores[y]]
        for cell in shared:
            result = probability_of_improvement(
                np.asarray(scores[x][cell])[:, None], np.asarray(scores[y][cell])[:, None], **kwargs
            )
            out.append({"x": x, "y": y, "cell": cell, **result})
        same_seeds = all(len({len(scores[m][c]) for c in shared}) == 1 for m in (x, y))
        if len(shared) > 1 and same_seeds:
            stack = [np.stack([scores[m][c] for c in shared], axis=1) for m in (x, y)]  # [seeds, cells]
            out.append({"x": x, "y": y, "cell": ALL_SHARED, **probability_of_improvement(*stack, **kwargs)})
    return out


def _curves(rows: Sequence[dict], cell: str) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
    """``(steps [k], {method: [seeds, 1, k]}, notes)`` on the evaluation steps all runs of ``cell`` share."""
    rows = [row for row in rows if row["cell"] == cell]
    common = sorted(set.intersection(*(set(row["curve_steps"]) for row in rows)))
    notes = []
    if any(row["curve_steps"] != common for row in rows):
        notes.append(f"{cell}: runs were evaluated at different steps; the curves keep the {len(common)} shared ones")
    curves: dict[str, list] = {}
    for row in rows:
        curves.setdefault(row["method"], []).append(_values_at(row, common))
    return np.asarray(common), {m: np.asarray(c)[:, None, :] for m, c in curves.items()}, notes


def _values_at(row: dict, steps: Sequence[int]) -> list[float]:
    """A run's evaluation scores at ``steps`` (a subset of its own evaluation steps)."""
    lookup = dict(zip(row["curve_steps"], row["curve"]))
    return [lookup[step] for step in steps]


def _pooled_curves(rows: Sequence[dict], cells: Sequence[str]) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
    """``(steps [k], {method: [seeds, cells, k]}, notes)``: every cell's curves side by side, for
    the methods that ran every cell with the same number of seeds, on the steps all their runs share."""
    runs = Counter((row["method"], row["cell"]) for row in rows)
    methods = list(dict.fromkeys(row["method"] for row in rows))
    kept = [m for m in methods if len({runs[m, cell] for cell in cells}) == 1 and runs[m, cells[0]] > 0]
    notes = [
        f"{ALL_SHARED}: {m} left out (it has not run every pair and level with the same number of seeds)"
        for m in methods
        if m not in kept
    ]
    rows = [row for row in rows if row["method"] in kept]
    if not rows:
        return np.asarray([]), {}, notes
    common = sorted(set.intersection(*(set(row["curve_steps"]) for row in rows)))
    curves = {}
    for method in kept:
        per_cell = []
        for cell in cells:
            mine = sorted((r for r in rows if r["method"] == method and r["cell"] == cell), key=lambda r: r["seed"])
            per_cell.append([_values_at(r, common) for r in mine])
        curves[method] = np.asarray(per_cell).transpose(1, 0, 2)  # [cells, seeds, k] -> [seeds, cells, k]
    return np.asarray(common), curves, notes


# ------------------------------------------------------------------ writing
def _curve_figure(
    curves: Mapping[str, np.ndarray], steps: np.ndarray, png: Path, out: Path, title: str, **kwargs
) -> dict:
    """Bootstrap the IQM curves once, plot them to ``png`` and return their ``report.json`` entry."""
    aggregates = aggregate_curves(curves, **kwargs)
    plot_curve_aggregates(
        aggregates, steps, png, title=title, ylabel="IQM evaluation score", confidence=kwargs["confidence"]
    )
    return {
        "png": png.relative_to(out).as_posix(),
        "steps": steps.tolist(),
        "methods": {
            m: {"iqm": agg.iqm.tolist(), "ci": agg.ci.tolist(), "seeds": agg.seeds, "tasks": agg.tasks}
            for m, agg in aggregates.items()
        },
    }


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def _status_lines(sweep: Sweep) -> list[str]:
    lines = []
    for status in ("missing", "running", "stopped", "failed"):
        records = sweep.by_status(status)
        lines.append(f"### {status.capitalize()} ({len(records)})")
        lines.append("")
        if not records:
            lines.append("none")
        for record in records:
            where = "" if record.path is None else f" — `{record.path}`"
            note = "" if record.note is None else f" ({record.note})"
            lines.append(f"- {record.point.label}{where}{note}")
        lines.append("")
    extra = [
        *(
            f"- duplicate of a placed point, not used: {r.point.label} — `{r.path}` ({r.status})"
            for r in sweep.duplicates
        ),
        *(f"- not in multirun.yaml's grid, used: {r.point.label} — `{r.path}` ({r.status})" for r in sweep.unexpected),
        *(f"- unreadable folder, not used: `{path}` ({why})" for path, why in sweep.unreadable),
    ]
    if extra:
        lines += ["### Other folders", "", *extra, ""]
    return lines


def _per_run_table(rows: Sequence[dict]) -> str:
    lines = [
        "| env | level | method | seed | offline | online | area | online curve | process s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        offline = "—" if r["offline"] is None else f"{r['offline']:.1f}"
        curve = ", ".join(f"{v:.1f}" for v in r["curve"])
        seconds = "—" if r["process_seconds"] is None else f"{r['process_seconds']:.0f}"
        if r["pretrained_by"]:
            seconds += " (shared pre-training)"
        lines.append(
            f"| {r['env']} | {r['level']} | {r['method']} | {r['seed']} | {offline} | {r['online']:.1f} | "
            f"{r['area']:.1f} | {curve} | {seconds} |"
        )
    return "\n".join(lines)


def _improvement_table(improvements: Sequence[dict]) -> str:
    if not improvements:
        return "No ESR row shares a pair and level with another method."
    lines = ["| ESR row X | other Y | pair · level | P(X > Y) [CI] | seeds X / Y |", "|---|---|---|---|---|"]
    for item in improvements:
        low, high = item["ci"]
        lines.append(
            f"| {item['x']} | {item['y']} | {item['cell']} | {item['probability']:.2f} [{low:.2f}, {high:.2f}] | "
            f"{item['runs_x']} / {item['runs_y']} |"
        )
    return "\n".join(lines)


def write_sweep_report(
    sweep: Sweep,
    out: str | os.PathLike,
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
    command: str | None = None,
) -> tuple[str, dict]:
    """Write ``report.md``, ``report.json`` and ``curves/<pair>__<level>.png`` under ``out``
    (removing the curves of cells an earlier report had and this one has not).

    Returns the Markdown text and the JSON dict that were written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kwargs = {"reps": reps, "confidence": confidence, "seed": seed}
    finished = sorted(
        sweep.by_status("finished") + [r for r in sweep.unexpected if r.status == "finished"], key=lambda r: r.point
    )
    rows = [_row(record) for record in finished]
    counts = {status: len(sweep.by_status(status)) for status in STATUSES}
    head = [
        f"# Sweep report: `{sweep.path}`",
        "",
        *([f"`{command}`", ""] if command else []),
        f"Grid points ({len(sweep.records)}, from {sweep.expected_from}): "
        + ", ".join(f"{counts[s]} {s}" for s in STATUSES)
        + ". Score = the evaluation's `score` where the env family has one (success x 100), else `return`.",
        "",
    ]
    data: dict = {
        "sweep": str(sweep.path),
        "expected_from": sweep.expected_from,
        "counts": counts,
        "points": [
            {
                **r.point.as_dict(),
                "method": r.point.method,
                "status": r.status,
                "path": None if r.path is None else str(r.path),
                "note": r.note,
            }
            for r in sweep.records
        ],
        "duplicates": [str(r.path) for r in sweep.duplicates],
        "unexpected": [str(r.path) for r in sweep.unexpected],
        "unreadable": [{"path": str(p), "reason": why} for p, why in sweep.unreadable],
        "final": None,
        "area_under_curve": None,
        "probability_of_improvement": [],
        "probability_of_improvement_area": [],
        "curves": {},
        "runs": rows,
    }
    body = []
    if rows:
        final = score_summary(_results(rows, "online"), **kwargs)
        area = score_summary(_results(rows, "area"), **kwargs)
        improvements = _improvements(rows, **kwargs)
        area_improvements = _improvements(rows, "area", **kwargs)
        figures, notes = [], []
        for cell in final["envs"]:
            steps, curves, cell_notes = _curves(rows, cell)
            notes += cell_notes
            if len(steps) == 0:
                notes.append(f"{cell}: the runs share no evaluation step; no curve")
                continue
            png = out / "curves" / f"{_slug(cell.replace(' · ', '__'))}.png"
            data["curves"][cell] = _curve_figure(
                curves, steps, png, out, f"{cell}: online fine-tuning on M_j", **kwargs
            )
            figures.append(data["curves"][cell]["png"])
        if len(final["envs"]) > 1:
            steps, curves, pooled_notes = _pooled_curves(rows, final["envs"])
            notes += pooled_notes
            if curves and len(steps):
                png = out / "curves" / f"{_slug(ALL_SHARED)}.png"
                title = "all pairs and levels: IQM over every (pair, seed) run"
                data["curves"][ALL_SHARED] = _curve_figure(curves, steps, png, out, title, **kwargs)
                figures.append(data["curves"][ALL_SHARED]["png"])
        for stale in sorted((out / "curves").glob("*.png")):  # a cell of an earlier report, gone from this one
            if stale.relative_to(out).as_posix() not in figures:
                stale.unlink()
        data.update(
            final=final,
            area_under_curve=area,
            probability_of_improvement=improvements,
            probability_of_improvement_area=area_improvements,
        )
        body = [
            "## Offline score on M_i → online score on M_j",
            "",
            format_score_table(final),
            "",
            "## Area under the online curve (online score averaged over the online evaluations)",
            "",
            format_score_table(area, online="area (online score on M_j averaged over the online evaluations)"),
            "",
            "## Probability of improvement of the ESR rows (final online score)",
            "",
            _improvement_table(improvements),
            "",
            f"rliable's P(X > Y) (Mann-Whitney U over seeds, averaged over tasks), {confidence:.0%} "
            f"stratified-bootstrap CI with {reps} replications; 'all shared' pools the pairs and levels both rows ran.",
            "",
            "## Probability of improvement of the ESR rows (area under the online curve)",
            "",
            _improvement_table(area_improvements),
            "",
            "## Online learning curves",
            "",
            *[f"![{name}]({name})" for name in figures],
            *(
                [
                    f"`{data['curves'][ALL_SHARED]['png']}` pools the pairs and levels: at each evaluation step, "
                    "the IQM over every (pair, seed) run of the methods that ran all of them with the same seeds."
                ]
                if ALL_SHARED in data["curves"]
                else []
            ),
            *[f"- {note}." for note in notes],
            "",
            "## Finished runs",
            "",
            _per_run_table(rows),
            "",
            "Process seconds: the run's processes, summed over resumes; a run marked (shared pre-training) "
            "fine-tuned from another run's pre-training (`shared_pretraining`) and counts only its own time.",
            "",
        ]
    else:
        body = ["No finished run yet: no table.", ""]
    text = "\n".join(head + body + ["## Runs not in the tables", "", *_status_lines(sweep)])
    (out / "report.md").write_text(text)
    (out / "report.json").write_text(json.dumps(data, indent=2))
    return text, data
