"""The paper's data-coverage readings checked point by point: ``recipes/report.py SWEEP --coverage``.

A data-coverage sweep (``experiment=data_coverage_medium``: one env pair, the data levels
:data:`LEVELS`, vanilla successor features ``esr_vanilla`` and ESR-O2O ``esr``) reproduces the
paper's Sec. 3 motivating figure and its Sec. 6 offline-performance figure. This module takes the
sweep report's numbers (:func:`~torchrl_esr.report.writing.write_sweep_report`'s ``report.json``:
per level and method the mean and its stratified-bootstrap interval over seeds of the offline
score on M_i, the final online score on M_j and the online area) and judges each reading of
:data:`READINGS` on them:

- ``holds``: the ordering holds on the means and the intervals separate, each from 2 seeds or more
  (one seed's interval is its point and measures no noise);
- ``holds on the means, within noise``: the ordering holds on the means, the intervals overlap;
- ``does not hold``: some ordering fails on the means;
- ``not judged``: a level or method the reading needs has no finished run.

The paper reads its fine-tuning claims off learning curves, so every reading stated on the final
online score is also judged on the online area (the mean over the online evaluations: the whole
curve, and as many times the evaluation episodes as there are evaluations); and where the runs'
agents were evaluated again on many episodes (``recipes/evaluate_run.py``: the final agent, and
the pre-trained one with ``--phase offline``), every reading is judged on those scores too.
:meth:`Reading.with_metrics` makes each, a verdict column each (:data:`MEASURES`). The readings
themselves, fixed before the runs, stay as stated.

A reading is data: a few :class:`Above` comparisons of quantities, a level's mean
(:class:`LevelMean`, the report's own aggregate), the range of a method's level means
(:class:`Range`) or the gap between two of them (:class:`Gap`); the intervals of the last two come
from the same bootstrap over seeds, resampled within each level. :func:`write_coverage` writes
``coverage.md`` and ``coverage.png`` (offline and online means per level, with their intervals).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from torchrl_esr.report.aggregate import DEFAULT_CONFIDENCE, DEFAULT_REPS
from torchrl_esr.report.grid import Sweep
from torchrl_esr.report.table import markdown_table

__all__ = [
    "LEVELS",
    "MEASURES",
    "READINGS",
    "Above",
    "CoverageScores",
    "Gap",
    "LevelMean",
    "Range",
    "Reading",
    "task_names",
    "write_coverage",
]

LEVELS = ("medium", "medium-replay", "expert", "replay")  # the paper's four data levels
VANILLA, ESR = "esr_vanilla", "esr"
# The numbers of a run's report row: the last offline and online evaluations, the online area, and the
# pre-trained and final agents evaluated again
OFFLINE, ONLINE, AREA, OFFLINE_AGAIN, AGAIN = "offline", "online", "area", "offline_reevaluated", "reevaluated"
HOLDS, WITHIN_NOISE, DOES_NOT_HOLD, NOT_JUDGED = (
    "holds",
    "holds on the means, within noise",
    "does not hold",
    "not judged",
)
_AGGREGATE_OF = {
    OFFLINE: ("final", "offline"),
    ONLINE: ("final", "online"),
    AREA: ("area_under_curve", "online"),
    OFFLINE_AGAIN: ("reevaluated", "offline"),
    AGAIN: ("reevaluated", "online"),
}
# The other measures a reading is judged on (its column heading -> the metrics swapped in)
MEASURES = {
    "on the online area": {ONLINE: AREA},
    "on the agents evaluated again": {OFFLINE: OFFLINE_AGAIN, ONLINE: AGAIN},
}


@dataclass(frozen=True)
class Estimate:
    """A quantity's value, its interval and the fewest seeds of a level it rests on."""

    value: float
    low: float
    high: float
    seeds: int

    def __str__(self) -> str:
        return f"{self.value:.1f} [{self.low:.1f}, {self.high:.1f}]"


class CoverageScores:
    """One env pair's numbers from a sweep report's ``report.json`` dict, per method, level and metric."""

    def __init__(
        self, data: Mapping, *, reps: int = DEFAULT_REPS, confidence: float = DEFAULT_CONFIDENCE, seed: int = 0
    ) -> None:
        """Raises ValueError when the report's runs are not of one env pair."""
        envs = sorted({row["env"] for row in data["runs"]})
        if len(envs) != 1:
            raise ValueError(
                f"--coverage reads the finished runs of one env pair; this sweep has {len(envs)}"
                + "".join(f", {env}" for env in envs)
            )
        self.env = envs[0]
        self.data, self.reps, self.confidence, self.seed = data, reps, confidence, seed

    def mean(self, method: str, level: str, metric: str) -> Estimate | None:
        """The report's mean and interval over seeds, or None without a finished run."""
        table, phase = _AGGREGATE_OF[metric]
        cells = (self.data.get(table) or {}).get("algos", {}).get(method, {}).get("envs", {})
        agg = (cells.get(f"{self.env} · {level}") or {}).get(phase)
        return None if agg is None else Estimate(agg["mean"], *agg["mean_ci"], agg["seeds"])

    def values(self, method: str, level: str, metric: str) -> np.ndarray:
        """``[seeds]`` scores of the finished runs (empty without one)."""
        rows = [r for r in self.data["runs"] if (r["method"], r["level"]) == (method, level)]
        return np.array([r[metric] for r in rows if r[metric] is not None], dtype=np.float64)

    def spread(
        self, method: str, levels: Sequence[str], metric: str, statistic: Callable[[np.ndarray], np.ndarray]
    ) -> Estimate | None:
        """``statistic`` of the ``[..., levels]`` level means, its interval from a bootstrap over seeds
        (resampled within each level); None where a level has no finished run."""
        values = [self.values(method, level, metric) for level in levels]
        if any(len(v) == 0 for v in values):
            return None
        rng = np.random.default_rng(self.seed)
        resampled = np.stack([rng.choice(v, size=(self.reps, len(v))).mean(axis=1) for v in values], axis=-1)
        draws = statistic(resampled)  # [reps]
        tail = (1 - self.confidence) / 2
        low, high = np.quantile(draws, [tail, 1 - tail])
        value = statistic(np.array([v.mean() for v in values]))
        return Estimate(float(value), float(low), float(high), min(len(v) for v in values))


@dataclass(frozen=True)
class LevelMean:
    """A method's mean score at one data level."""

    method: str
    level: str
    metric: str

    def label(self) -> str:
        return f"{self.method} {self.level}"

    def estimate(self, scores: CoverageScores) -> Estimate | None:
        return scores.mean(self.method, self.level, self.metric)


@dataclass(frozen=True)
class Range:
    """The range (max - min) of a method's level means over :data:`LEVELS`."""

    method: str
    metric: str

    def label(self) -> str:
        return f"{self.method} range over the levels"

    def estimate(self, scores: CoverageScores) -> Estimate | None:
        return scores.spread(self.method, LEVELS, self.metric, lambda means: means.max(-1) - means.min(-1))


@dataclass(frozen=True)
class Gap:
    """The distance between a method's means at two levels."""

    method: str
    metric: str
    levels: tuple[str, str]

    def label(self) -> str:
        return f"{self.method} |{self.levels[0]} - {self.levels[1]}|"

    def estimate(self, scores: CoverageScores) -> Estimate | None:
        return scores.spread(self.method, self.levels, self.metric, lambda means: abs(means[..., 0] - means[..., 1]))


Quantity = LevelMean | Range | Gap


@dataclass(frozen=True)
class Above:
    """``greater`` above ``smaller``."""

    greater: Quantity
    smaller: Quantity

    def judge(self, scores: CoverageScores) -> tuple[str, str]:
        """``(verdict, the numbers it rests on)``."""
        greater, smaller = self.greater.estimate(scores), self.smaller.estimate(scores)
        if greater is None or smaller is None:
            missing = [q.label() for q, e in ((self.greater, greater), (self.smaller, smaller)) if e is None]
            return NOT_JUDGED, f"no finished run for {' and '.join(missing)}"
        numbers = f"{self.greater.label()} {greater} > {self.smaller.label()} {smaller}"
        if greater.value <= smaller.value:
            return DOES_NOT_HOLD, numbers
        separate = greater.low > smaller.high and min(greater.seeds, smaller.seeds) > 1
        return (HOLDS if separate else WITHIN_NOISE), numbers


_ORDER = (HOLDS, WITHIN_NOISE, DOES_NOT_HOLD, NOT_JUDGED)  # a reading is as good as its worst comparison


@dataclass(frozen=True)
class Reading:
    """One reading of the paper: where it is, what it says, and the comparisons that must all hold."""

    key: str
    section: str
    claim: str
    comparisons: tuple[Above, ...]

    def judge(self, scores: CoverageScores) -> tuple[str, list[tuple[str, str]]]:
        """``(verdict, [(verdict, numbers) per comparison])``."""
        judged = [comparison.judge(scores) for comparison in self.comparisons]
        return max((verdict for verdict, _ in judged), key=_ORDER.index), judged

    def with_metrics(self, swaps: Mapping[str, str]) -> Reading | None:
        """This reading with each metric of ``swaps`` in place of its key (one of :data:`MEASURES`);
        None if it reads none of them."""
        if not any(q.metric in swaps for c in self.comparisons for q in (c.greater, c.smaller)):
            return None

        def swap(quantity: Quantity) -> Quantity:
            return replace(quantity, metric=swaps.get(quantity.metric, quantity.metric))

        return replace(self, comparisons=tuple(Above(swap(c.greater), swap(c.smaller)) for c in self.comparisons))


def _above_all(method: str, metric: str, higher: Sequence[str], lower: Sequence[str]) -> tuple[Above, ...]:
    """Each level of ``higher`` above each of ``lower``."""
    return tuple(Above(LevelMean(method, h, metric), LevelMean(method, low, metric)) for h in higher for low in lower)


READINGS = (
    Reading(
        "R1",
        "Sec. 3, pre-training",
        "for vanilla SR, `replay` data pre-trains better than `expert` (offline score)",
        _above_all(VANILLA, OFFLINE, ["replay"], ["expert"]),
    ),
    Reading(
        "R2",
        "Sec. 3, fine-tuning",
        "for vanilla SR, `replay` and `medium-replay` fine-tune better than `expert` and `medium` (final online score)",
        _above_all(VANILLA, ONLINE, ["replay", "medium-replay"], ["expert", "medium"]),
    ),
    Reading(
        "R3",
        "Sec. 6, offline performance",
        "ESR-O2O's offline scores differ less across the four levels than the baseline's (range of the level means)",
        (Above(Range(VANILLA, OFFLINE), Range(ESR, OFFLINE)),),
    ),
    Reading(
        "R4",
        "Sec. 6, fine-tuning",
        "ESR-O2O on `medium-replay` comes close to `replay` (closer than `expert` comes), and its `expert` "
        "fine-tuning is below its other levels (final online score)",
        (
            Above(Gap(ESR, ONLINE, ("replay", "expert")), Gap(ESR, ONLINE, ("replay", "medium-replay"))),
            *_above_all(ESR, ONLINE, ["medium", "medium-replay", "replay"], ["expert"]),
        ),
    ),
    Reading(
        "R5",
        "the paper's central coverage claim",
        "the ensemble narrows the coverage gap online: the range across levels of the final online means is "
        "smaller for ESR-O2O than for vanilla SR",
        (Above(Range(VANILLA, ONLINE), Range(ESR, ONLINE)),),
    ),
)


def task_names(sweep: Sweep) -> tuple[str, str]:
    """The offline and online tasks the sweep's finished runs name (``M_i``, ``M_j`` without one)."""
    for record in sweep.by_status("finished"):
        offline, online = record.summary.get("offline") or {}, record.summary.get("online") or {}
        if offline.get("task") and online.get("task"):
            return offline["task"], online["task"]
    return "M_i", "M_j"


def _levels(scores: CoverageScores) -> list[str]:
    """:data:`LEVELS`, then any other level the sweep ran."""
    found = {row["level"] for row in scores.data["runs"]}
    return [*LEVELS, *sorted(found - set(LEVELS))]


def _methods(scores: CoverageScores) -> list[str]:
    found = {row["method"] for row in scores.data["runs"]}
    return [*(m for m in (VANILLA, ESR) if m in found), *sorted(found - {VANILLA, ESR})]


def _score_table(scores: CoverageScores, labels: Mapping[str, str]) -> list[str]:
    rows = []
    for level in _levels(scores):
        for method in _methods(scores):
            estimates = [scores.mean(method, level, metric) for metric in labels]
            seeds = max((e.seeds for e in estimates if e is not None), default=0)
            rows.append([level, method, str(seeds), *("—" if e is None else str(e) for e in estimates)])
    return markdown_table(["level", "method", "seeds", *labels.values()], rows)


def _evaluated_again(scores: CoverageScores) -> bool:
    """Whether some run's final agent was evaluated again (``recipes/evaluate_run.py``)."""
    return scores.data.get("reevaluated") is not None


def _measures(scores: CoverageScores) -> dict[str, Mapping[str, str]]:
    """The :data:`MEASURES` the sweep has numbers for: the area, and the agents evaluated again where some
    run's final agent was."""
    return {h: swaps for h, swaps in MEASURES.items() if _evaluated_again(scores) or AGAIN not in swaps.values()}


def _reading_lines(scores: CoverageScores) -> list[str]:
    measures = _measures(scores)
    header = ["reading", "section", "claim", "verdict", *measures]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    details = []
    for reading in READINGS:
        verdict, judged = reading.judge(scores)
        cells = []
        details += [f"### {reading.key}: {verdict}", ""]
        details += [f"- {numbers}: {one}" for one, numbers in judged] + [""]
        for heading, swaps in measures.items():
            other = reading.with_metrics(swaps)
            if other is None:
                cells.append("—")
                continue
            other_verdict, other_judged = other.judge(scores)
            cells.append(f"**{other_verdict}**")
            details += [f"{heading.capitalize()}: {other_verdict}", ""]
            details += [f"- {numbers}: {one}" for one, numbers in other_judged] + [""]
        lines.append(
            f"| {reading.key} | {reading.section} | {reading.claim} | **{verdict}** | " + " | ".join(cells) + " |"
        )
    return [*lines, "", *details]


_OFFLINE_METRICS = (OFFLINE, OFFLINE_AGAIN)


def _plot(scores: CoverageScores, labels: Mapping[str, str], png: Path) -> None:
    """A panel per score of ``labels`` (offline, final online, online area, and the agents evaluated again
    where some run's were): bars per level and method, interval whiskers; the offline panels share their
    y axis, and so do the online ones."""
    levels, methods = _levels(scores), _methods(scores)
    fig = Figure(figsize=(4.2 * len(labels), 4.2), layout="constrained")
    axes, first_of_phase = [], {}
    for k, metric in enumerate(labels, start=1):
        phase = OFFLINE if metric in _OFFLINE_METRICS else ONLINE
        axes.append(fig.add_subplot(1, len(labels), k, sharey=first_of_phase.get(phase)))
        first_of_phase.setdefault(phase, axes[-1])
    width = 0.8 / len(methods)
    for ax, metric in zip(axes, labels):
        for i, method in enumerate(methods):
            estimates = [scores.mean(method, level, metric) for level in levels]
            x = np.arange(len(levels)) + (i - (len(methods) - 1) / 2) * width
            means = np.array([np.nan if e is None else e.value for e in estimates])
            whiskers = np.array([[0.0, 0.0] if e is None else [e.value - e.low, e.high - e.value] for e in estimates])
            ax.bar(x, means, width, yerr=whiskers.T, capsize=3, label=method, color=f"C{i}")
        ax.set_xticks(np.arange(len(levels)), [level.replace("-", "-\n") for level in levels])
        ax.set_xlim(-0.5, len(levels) - 0.5)  # a level without runs keeps its place
        ax.set_title(labels[metric], fontsize="medium")
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel(f"mean score, whiskers: {scores.confidence:.0%} CI over seeds")
    axes[0].legend(fontsize="small")
    fig.suptitle(f"{scores.env}: data coverage")
    fig.savefig(png, dpi=120)


def write_coverage(
    scores: CoverageScores, tasks: tuple[str, str], out: str | os.PathLike, command: str | None = None
) -> str:
    """Write ``coverage.md`` and ``coverage.png`` under ``out``; returns the Markdown text."""
    out = Path(out)
    offline, online = tasks
    again = _evaluated_again(scores)
    labels = {
        OFFLINE: f"offline on {offline}",
        **({OFFLINE_AGAIN: f"pre-trained agent on {offline}, evaluated again"} if again else {}),
        ONLINE: f"final online on {online}",
        **({AGAIN: f"final agent on {online}, evaluated again"} if again else {}),
        AREA: f"online area on {online}",
    }
    text = "\n".join(
        [
            f"# Data coverage: `{scores.env}`, pre-trained on {offline}, fine-tuned on {online}",
            "",
            *([f"`{command}`", ""] if command else []),
            f"Mean [{scores.confidence:.0%} CI] over seeds (stratified bootstrap, {scores.reps} replications, as in "
            "report.md): the offline score at the end of pre-training, the final online score, the online area "
            "(the online score averaged over the online evaluations)"
            + (
                ", and the pre-trained and final agents evaluated again on many fresh episodes "
                "(`recipes/evaluate_run.py`; report.md says how many, and of which runs)."
                if again
                else "."
            ),
            "",
            *_score_table(scores, labels),
            "",
            "![coverage](coverage.png)",
            "",
            "## The paper's readings",
            "",
            f"`{HOLDS}`: the ordering holds on the means and the {scores.confidence:.0%} CIs separate (each from 2 "
            f"seeds or more); `{WITHIN_NOISE}`: the CIs overlap; `{DOES_NOT_HOLD}`: an ordering fails on the means; "
            f"`{NOT_JUDGED}`: a level or method without finished runs. Ranges and gaps: of the level means, their "
            "CIs from a bootstrap over seeds within each level (torchrl_esr/report/coverage.py). The paper reads its "
            "fine-tuning claims off learning curves: a reading stated on the final online score is also judged on "
            "the online area"
            + (
                "; and every reading is judged on the agents evaluated again, the pre-trained one for an offline "
                "score and the final one for an online score"
                if again
                else ""
            )
            + " (the last columns), the readings themselves unchanged.",
            "",
            *_reading_lines(scores),
        ]
    )
    (out / "coverage.md").write_text(text)
    _plot(scores, labels, out / "coverage.png")
    return text
