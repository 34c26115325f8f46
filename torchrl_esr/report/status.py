"""How far a grid has got and about how long the rest will take, read from its folders.

    python recipes/report.py SWEEP_DIR --status [--jobs N]

The estimate is each method's median ``process_seconds`` over its finished runs (the recipe's own
process time, summed over resumes, ``summary.json``) times the method's grid points still to run
(running, stopped, failed and missing), divided by the number of jobs running at once. Where a
grid's runs ran on machines of several kinds, the median is taken over the runs whose CPU
capability (``summary.json``'s ``machine.cpu_capability``, e.g. AVX2 or AVX512: PyTorch's kernels
differ about twofold between them) is this machine's, when the method has any. It is an upper
bound in one way (a running point counts as a whole run) and blind in another (a method with no
finished run yet has no time, and is named as such); it assumes the remaining runs run at the
same load as the finished ones. Times are printed in minutes, or in hours from one hour on.
"""

from __future__ import annotations

import statistics
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from torchrl_esr.report.grid import STATUSES, UNFINISHED, Sweep

__all__ = ["MethodProgress", "format_progress", "grid_progress", "launcher_jobs"]


@dataclass(frozen=True)
class MethodProgress:
    """One method's grid points by status, and the median process time of its finished runs."""

    method: str
    counts: Mapping[str, int]  # every status of STATUSES
    run_seconds: float | None  # median over finished runs with a process time; None without any
    timed_on: str | None = None  # the CPU capability of the runs the median is over; None: all of them

    @property
    def left(self) -> int:
        return sum(self.counts[status] for status in UNFINISHED)

    @property
    def seconds_left(self) -> float | None:
        """Process seconds still to run, or None when no finished run gives a time (and some are left)."""
        if not self.left:
            return 0.0
        return None if self.run_seconds is None else self.left * self.run_seconds


def grid_progress(sweep: Sweep, cpu_capability: str | None = None) -> list[MethodProgress]:
    """Per method (in the order of the sweep's records), its points by status and its run time.

    With ``cpu_capability`` (this machine's, ``torch.backends.cpu.get_cpu_capability()``), a
    method's run time is the median over its finished runs of that capability where it has any.
    """
    counts: dict[str, Counter] = {}
    seconds: dict[str, list[tuple[float, str | None]]] = {}
    for record in sweep.records:
        method = record.point.method
        counts.setdefault(method, Counter())[record.status] += 1
        summary = record.summary or {}
        if record.status == "finished" and summary.get("process_seconds") is not None:
            capability = (summary.get("machine") or {}).get("cpu_capability")
            seconds.setdefault(method, []).append((float(summary["process_seconds"]), capability))
    progress = []
    for method, tally in counts.items():
        runs = seconds.get(method, [])
        here = [t for t, capability in runs if capability is not None and capability == cpu_capability]
        kinds = {capability for _, capability in runs}
        timed_on = cpu_capability if here and len(kinds) > 1 else None  # named only where it chose
        times = here or [t for t, _ in runs]
        progress.append(
            MethodProgress(
                method,
                {status: tally[status] for status in STATUSES},
                statistics.median(times) if times else None,
                timed_on,
            )
        )
    return progress


def launcher_jobs(multirun: Mapping | None) -> int:
    """Jobs at once under the sweep's launcher: joblib's ``n_jobs``, SLURM's ``array_parallelism``, else 1."""
    launcher = ((multirun or {}).get("hydra") or {}).get("launcher") or {}
    for key in ("n_jobs", "array_parallelism"):
        value = launcher.get(key)
        if isinstance(value, int) and value > 0:
            return value
    return 1


def _hours(seconds: float) -> str:
    """``seconds`` as ``"12 min"``, or ``"1.5 h"`` from an hour on."""
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.0f} min"


def format_progress(progress: Sequence[MethodProgress], jobs: int) -> str:
    """A Markdown table of the methods' progress and a line with the whole grid's estimate."""
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1; got {jobs}")
    lines = [
        "| method | " + " | ".join(STATUSES) + " | median run (process time) | left (process time) |",
        "|---|" + "---|" * len(STATUSES) + "---|---|",
    ]
    for row in progress:
        run = "—" if row.run_seconds is None else _hours(row.run_seconds)
        if row.timed_on is not None:
            run += f" (its {row.timed_on} runs)"
        left = "unknown (no finished run)" if row.seconds_left is None else _hours(row.seconds_left)
        lines.append(f"| {row.method} | " + " | ".join(str(row.counts[s]) for s in STATUSES) + f" | {run} | {left} |")
    total = sum(sum(row.counts.values()) for row in progress)
    finished = sum(row.counts["finished"] for row in progress)
    known = sum(row.seconds_left for row in progress if row.seconds_left is not None)
    unknown = [row.method for row in progress if row.seconds_left is None]
    at_once = f"{jobs} job" + ("s" if jobs != 1 else "")
    estimate = f"about {_hours(known)} of process time left, {_hours(known / jobs)} at {at_once} at once"
    if unknown and len(unknown) == len(progress):
        estimate = "no estimate yet: no method has a finished run to time"
    elif unknown:
        estimate += f", not counting {', '.join(unknown)} (no finished run to time)"
    return "\n".join([*lines, "", f"{finished} of {total} grid points finished; {estimate}."])
