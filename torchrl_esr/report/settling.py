"""Has pre-training settled? Each run's temperature and offline score over the last 20% of its offline steps.

For every finished run with offline evaluations, the mean offline score over the last 20% of the
pre-training steps is compared with the mean over the 20% before them, and the temperature alpha at
the end with alpha at 80% of the steps (methods without a temperature, such as IQL and PEX, are
judged on the score alone). Over a method's seeds its pre-training counts as *settled* when the 95%
bootstrap interval of the score change holds 0 and alpha moved by less than a quarter in every run:
no trend the seeds can detect is left for more offline steps to follow. With one seed no interval
is given and nothing is judged.

    python recipes/report.py multirun/claim_settled --settling   # writes settling.md beside report.md

A run that fine-tunes another run's pre-training (``esr_plus`` sharing ``esr``'s) logs no offline phase
of its own and is not listed: its pre-training is the other run's.
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torchrl_esr.report.archive import PACK_FILE, unpack_runs
from torchrl_esr.report.grid import Sweep
from torchrl_esr.report.scalars import read_scalars
from torchrl_esr.runs.layout import RunLayout

__all__ = ["MethodSettling", "RunSettling", "format_settling", "method_settling", "read_settling", "run_settling"]

WINDOW = 0.2  # the last fifth of the offline steps, against the fifth before it
ALPHA_TOLERANCE = 1.25  # alpha at the end within [1/1.25, 1.25] x alpha at the window's start
SCORE, ALPHA, ENTROPY = "offline/eval_return", "offline/alpha", "offline/entropy"


@dataclass(frozen=True)
class RunSettling:
    """One run's offline phase at its end: scores and alpha over the last two windows of its steps."""

    method: str
    seed: int
    steps: int
    score_before: float
    """mean offline score over the steps in (60%, 80%]"""
    score_last: float
    """mean offline score over the steps in (80%, 100%]"""
    alpha_before: float | None
    alpha_last: float | None
    entropy_last: float | None

    @property
    def score_change(self) -> float:
        return self.score_last - self.score_before

    @property
    def alpha_ratio(self) -> float | None:
        """alpha at the end over alpha at 80% of the steps (None: the method has no temperature)."""
        if self.alpha_before is None or self.alpha_last is None:
            return None
        return self.alpha_last / self.alpha_before


def _value_at(series: np.ndarray | None, step: float) -> float | None:
    """The last value of a ``[k, 2]`` (step, value) series logged at or before ``step``."""
    if series is None or not len(series) or series[0, 0] > step:
        return None
    return float(series[series[:, 0] <= step][-1, 1])


def _window_mean(series: np.ndarray, start: float, end: float) -> float:
    """Mean of the values logged at steps in (start, end]; NaN when there are none."""
    inside = series[(series[:, 0] > start) & (series[:, 0] <= end), 1]
    return float(inside.mean()) if len(inside) else float("nan")


def run_settling(method: str, seed: int, scalars: dict[str, np.ndarray], steps: int) -> RunSettling | None:
    """The settling figures of one run from its logged scalars (:func:`read_scalars`), ``steps`` its
    offline budget; None for a run without offline evaluations (one that learns from scratch).

    Examples:
        >>> evals = np.array([[s, 10.0] for s in range(10, 101, 10)])
        >>> alpha = np.array([[0, 1.0], [80, 0.5], [100, 0.45]])
        >>> run = run_settling("esr", 0, {SCORE: evals, ALPHA: alpha}, 100)
        >>> run.score_change, round(run.alpha_ratio, 2)
        (0.0, 0.9)
    """
    evals = scalars.get(SCORE)
    if evals is None or not len(evals) or steps <= 0:
        return None
    cut = steps * (1 - WINDOW)
    alpha = scalars.get(ALPHA)
    return RunSettling(
        method=method,
        seed=seed,
        steps=steps,
        score_before=_window_mean(evals, steps * (1 - 2 * WINDOW), cut),
        score_last=_window_mean(evals, cut, steps),
        alpha_before=_value_at(alpha, cut),
        alpha_last=_value_at(alpha, steps),
        entropy_last=_value_at(scalars.get(ENTROPY), steps),
    )


@dataclass(frozen=True)
class MethodSettling:
    """A method's runs and the verdict over its seeds."""

    method: str
    runs: tuple[RunSettling, ...]
    change_interval: tuple[float, float] | None
    """95% bootstrap interval of the mean score change over seeds (None with one seed)"""

    @property
    def alpha_steady(self) -> bool | None:
        ratios = [run.alpha_ratio for run in self.runs if run.alpha_ratio is not None]
        return None if not ratios else all(1 / ALPHA_TOLERANCE <= r <= ALPHA_TOLERANCE for r in ratios)

    @property
    def settled(self) -> bool | None:
        """Both criteria met; None when there is one seed (nothing judged)."""
        if self.change_interval is None:
            return None
        low, high = self.change_interval
        return low <= 0 <= high and self.alpha_steady is not False


def _bootstrap_interval(values: np.ndarray, reps: int, confidence: float, seed: int) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` [seeds]."""
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(reps, len(values)), replace=True).mean(axis=1)  # [reps]
    tail = (1 - confidence) / 2
    return float(np.quantile(means, tail)), float(np.quantile(means, 1 - tail))


def method_settling(
    runs: Sequence[RunSettling], *, reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> list[MethodSettling]:
    """The runs grouped by method, with the bootstrap interval of each method's mean score change."""
    out = []
    for method in sorted({run.method for run in runs}):
        mine = tuple(sorted((run for run in runs if run.method == method), key=lambda run: run.seed))
        changes = np.array([run.score_change for run in mine if np.isfinite(run.score_change)])
        interval = _bootstrap_interval(changes, reps, confidence, seed) if len(changes) > 1 else None
        out.append(MethodSettling(method, mine, interval))
    return out


@contextlib.contextmanager
def _run_folders(sweep: Sweep) -> Iterator[list[tuple[object, Path]]]:
    """``(record, folder)`` of every finished run, a packed sweep's runs unpacked to a temporary folder."""
    finished = sweep.by_status("finished")
    with tempfile.TemporaryDirectory() as unpacked:
        if any(record.path.is_relative_to(sweep.path / PACK_FILE) for record in finished):
            unpack_runs(sweep.path / PACK_FILE, unpacked)
        pack = sweep.path / PACK_FILE
        yield [
            (
                record,
                Path(unpacked) / record.path.relative_to(pack) if record.path.is_relative_to(pack) else record.path,
            )
            for record in finished
        ]


def read_settling(sweep: Sweep) -> list[RunSettling]:
    """:func:`run_settling` of every finished run of ``sweep`` that pre-trained; in a sweep of several
    data levels a run's method is named with its level (``esr · expert``), each judged on its own."""
    runs = []
    levels = {record.point.level for record in sweep.by_status("finished")}
    with _run_folders(sweep) as folders:
        for record, folder in folders:
            steps = int((record.summary.get("offline") or {}).get("gradient_steps") or 0)
            logs = RunLayout(folder).log_dir
            method = record.point.method if len(levels) == 1 else f"{record.point.method} · {record.point.level}"
            if steps and logs.is_dir():
                run = run_settling(method, record.point.seed, read_scalars(logs), steps)
                runs.extend([run] if run is not None else [])
    return runs


def _number(value: float | None, digits: int = 1) -> str:
    return "-" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


def format_settling(methods: Sequence[MethodSettling]) -> str:
    """Markdown: per method its verdict, then every run's figures."""
    lines = [
        "## Has pre-training settled?",
        "",
        f"Offline score: mean over the last {WINDOW:.0%} of the offline steps against the {WINDOW:.0%} before; "
        f"alpha: at the end against at {1 - WINDOW:.0%} of the steps (torchrl_esr/report/settling.py). Settled: the "
        f"95% bootstrap interval of the mean score change over seeds holds 0 and alpha moved by less than "
        f"{ALPHA_TOLERANCE - 1:.0%} in every run.",
        "",
        "| method | seeds | score change (mean [95% CI]) | alpha end / at 80% | settled |",
        "|---|---|---|---|---|",
    ]
    for method in methods:
        changes = [run.score_change for run in method.runs]
        interval = method.change_interval
        ci = "" if interval is None else f" [{interval[0]:.1f}, {interval[1]:.1f}]"
        ratios = [run.alpha_ratio for run in method.runs if run.alpha_ratio is not None]
        alpha = f"{min(ratios):.2f}-{max(ratios):.2f}" if ratios else "no alpha"
        verdict = {True: "yes", False: "no", None: "one seed: not judged"}[method.settled]
        lines.append(f"| {method.method} | {len(method.runs)} | {np.mean(changes):.1f}{ci} | {alpha} | {verdict} |")
    lines += [
        "",
        "| method | seed | offline steps | score (60-80%) | score (80-100%) | alpha at 80% | alpha at end "
        "| entropy at end |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for method in methods:
        for run in method.runs:
            lines.append(
                f"| {run.method} | {run.seed} | {run.steps} | {_number(run.score_before)} | {_number(run.score_last)} "
                f"| {_number(run.alpha_before, 4)} | {_number(run.alpha_last, 4)} | {_number(run.entropy_last, 2)} |"
            )
    return "\n".join(lines) + "\n"
