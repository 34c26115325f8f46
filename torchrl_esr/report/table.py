"""Paper-style score tables: "offline score -> online score" per algorithm and environment.

The paper reports mean +- std over 5 seeds; these tables report the IQM and its 95%
stratified-bootstrap confidence interval over seeds (rliable's recommendation for few runs)
and state the number of seeds. That departure from the paper's format is deliberate.

``results`` layout, as a benchmark collects it::

    {algo: {env: {"offline": [score per seed] or None, "online": [score per seed]}}}

where "offline" is the score on M_i at the end of pre-training (None or absent for an
algorithm without pre-training, e.g. SAC from scratch) and "online" the score on M_j after
fine-tuning. Which evaluation counts as "the" score (last, mean of the last few) is the
caller's choice.

From runs' ``summary.json`` files, :func:`summary_results` builds that layout for one metric
and :func:`metric_tables` renders the return table next to the success table: the paper
reports returns on Meta-World (its Table "Average return on MetaWorld tasks") and
success-based scores on AntMaze, so a family with a success signal gets both.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from torchrl_esr.report.aggregate import DEFAULT_CONFIDENCE, DEFAULT_REPS, Aggregate, aggregate

__all__ = [
    "METRICS",
    "PHASES",
    "format_score_table",
    "markdown_table",
    "metric_tables",
    "score_summary",
    "score_table",
    "summary_results",
]

PHASES = ("offline", "online")
METRICS = {"return": "return", "success": "success rate"}  # summary.json key -> table label
OVERALL_ROW = "IQM over envs"
MISSING = "—"
_SUPERSCRIPTS = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    """The lines of a Markdown table: the header, its rule, one line per row of cells."""
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + [
        "| " + " | ".join(row) + " |" for row in rows
    ]


def _phase_scores(algo: str, env: str, cell: Mapping, phase: str) -> np.ndarray | None:
    """The ``[seeds]`` scores of one phase, or None when the phase was not run."""
    unknown = set(cell) - set(PHASES)
    if unknown:
        raise ValueError(f"results['{algo}']['{env}'] has keys {sorted(unknown)}; expected only {PHASES}")
    values = cell.get(phase)
    if values is None:
        return None
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 1 or array.size == 0:
        raise ValueError(
            f"results['{algo}']['{env}']['{phase}'] has shape {array.shape}; expected a "
            "non-empty list with one score per seed"
        )
    return array


def _env_order(results: Mapping[str, Mapping[str, Mapping]]) -> list[str]:
    """Environments in the order they first appear."""
    return list(dict.fromkeys(env for per_env in results.values() for env in per_env))


def _one(scores: np.ndarray, **kwargs) -> dict:
    """Aggregate of ``[seeds, tasks]`` scores as a JSON-serialisable dict."""
    result: Aggregate = aggregate({"scores": scores}, **kwargs)["scores"]
    return result.as_dict()


def _overall(algo: str, per_env: Mapping, envs: list[str], phase: str, **kwargs):
    """``(aggregate dict or None, note or None)`` of one phase over all envs, seeds stratified."""
    columns = [_phase_scores(algo, env, per_env[env], phase) if env in per_env else None for env in envs]
    if all(c is None for c in columns):
        return None, None
    if any(c is None for c in columns):
        return None, f"{algo} has no {phase} scores on some envs, so no {phase} score over envs"
    seed_counts = sorted({len(c) for c in columns})
    if len(seed_counts) > 1:
        return None, (
            f"{algo} has {seed_counts} {phase} seeds across envs; the IQM over envs needs the same seeds on every env"
        )
    return _one(np.stack(columns, axis=1), **kwargs), None  # [seeds, envs]


def score_summary(
    results: Mapping[str, Mapping[str, Mapping[str, Sequence[float] | None]]],
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
) -> dict:
    """Aggregate per-seed scores per algorithm, environment and phase (JSON-serialisable).

    Args:
        results: see the module docstring.
        reps, confidence, seed: bootstrap settings, see :func:`~torchrl_esr.report.aggregate`.

    Returns:
        ``{"confidence", "reps", "seed", "envs": [...], "algos": {algo: {"envs": {env:
        {"offline": agg or None, "online": agg or None}}, "overall": {...} or None,
        "overall_notes": [...]}}}`` where ``agg`` is :meth:`Aggregate.as_dict` and
        "overall" (only with more than one env) aggregates ``[seeds, envs]``.
    """
    if not results:
        raise ValueError("results is empty; pass {algo: {env: {'offline': [...], 'online': [...]}}}")
    kwargs = {"reps": reps, "confidence": confidence, "seed": seed}
    envs = _env_order(results)
    algos = {}
    for algo, per_env in results.items():
        cells = {}
        for env, cell in per_env.items():
            phases = {}
            for phase in PHASES:
                scores = _phase_scores(algo, env, cell, phase)
                phases[phase] = None if scores is None else _one(scores[:, None], **kwargs)
            if phases["offline"] is None and phases["online"] is None:
                raise ValueError(f"results['{algo}']['{env}'] has neither offline nor online scores")
            cells[env] = phases
        entry = {"envs": cells, "overall": None, "overall_notes": []}
        if len(envs) > 1:
            entry["overall"] = {}
            for phase in PHASES:
                entry["overall"][phase], note = _overall(algo, per_env, envs, phase, **kwargs)
                if note is not None:
                    entry["overall_notes"].append(note)
        algos[algo] = entry
    return {"confidence": confidence, "reps": reps, "seed": seed, "envs": envs, "algos": algos}


class _Footnotes:
    """Numbers distinct notes in order of first use and renders their markers."""

    def __init__(self) -> None:
        self.notes: list[str] = []

    def marker(self, note: str | None) -> str:
        if note is None:
            return ""
        if note not in self.notes:
            self.notes.append(note)
        return str(self.notes.index(note) + 1).translate(_SUPERSCRIPTS)


def _format_agg(agg: dict | None, decimals: int, footnotes: _Footnotes) -> str:
    if agg is None:
        return MISSING
    low, high = agg["iqm_ci"]
    return f"{agg['iqm']:.{decimals}f} [{low:.{decimals}f}, {high:.{decimals}f}]{footnotes.marker(agg['note'])}"


def _format_cell(phases: Mapping | None, decimals: int, footnotes: _Footnotes) -> str:
    if phases is None:
        return MISSING
    offline = _format_agg(phases["offline"], decimals, footnotes)
    online = _format_agg(phases["online"], decimals, footnotes)
    return f"{offline} → {online}"


def _seeds_label(entry: Mapping) -> str:
    counts = sorted({agg["seeds"] for phases in entry["envs"].values() for agg in phases.values() if agg is not None})
    span = str(counts[0]) if len(counts) == 1 else f"{counts[0]}–{counts[-1]}"
    return f"{span} seed" + ("" if counts == [1] else "s")


def format_score_table(
    summary: Mapping,
    *,
    decimals: int = 1,
    metric: str = "score",
    online: str | None = None,
    offline: str | None = None,
) -> str:
    """Render a :func:`score_summary` as a Markdown table with its legend and footnotes.

    Rows are environments (plus "IQM over envs" when there are several), columns are
    algorithms headed with their seed count; a cell reads
    ``offline IQM [low, high] → online IQM [low, high]``, "—" where a phase was not run.
    ``metric`` names the number in the legend (e.g. "return"); ``online`` and ``offline`` say what
    the two numbers are where they are not the last evaluations (default: the ``metric`` after
    fine-tuning, and after pre-training).
    """
    footnotes = _Footnotes()
    algos = summary["algos"]
    header = ["env"] + [f"{algo} ({_seeds_label(entry)})" for algo, entry in algos.items()]
    rows = [
        [env] + [_format_cell(entry["envs"].get(env), decimals, footnotes) for entry in algos.values()]
        for env in summary["envs"]
    ]
    if len(summary["envs"]) > 1:
        rows.append([OVERALL_ROW] + [_format_cell(entry["overall"], decimals, footnotes) for entry in algos.values()])
    lines = [*markdown_table(header, rows), ""]
    online = online or f"online {metric} (on M_j after fine-tuning)"
    offline = offline or f"Offline {metric} (on M_i after pre-training)"
    lines.append(
        f"{offline} → {online}: "
        f"IQM [{summary['confidence']:.0%} CI] over seeds, stratified bootstrap with "
        f"{summary['reps']} replications."
    )
    for i, note in enumerate(footnotes.notes, start=1):
        lines.append(f"- {str(i).translate(_SUPERSCRIPTS)} {note}.")
    for entry in algos.values():
        lines += [f"- {note}." for note in entry["overall_notes"]]
    return "\n".join(lines)


def score_table(
    results: Mapping[str, Mapping[str, Mapping[str, Sequence[float] | None]]],
    *,
    decimals: int = 1,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
) -> str:
    """Markdown table of :func:`score_summary` (call the two separately to keep the dict)."""
    summary = score_summary(results, reps=reps, confidence=confidence, seed=seed)
    return format_score_table(summary, decimals=decimals)


def summary_results(summaries: Sequence[Mapping], metric: str) -> dict:
    """``{algo: {env: {"offline": [...] or None, "online": [...]}}}`` of ``metric`` from run summaries.

    Args:
        summaries: ``summary.json`` dicts of finished runs (one per algo, env and seed).
        metric: a key of :data:`METRICS`, read from each phase's final evaluation.

    A phase without that metric (no pre-training, or no success signal) is None; an env whose
    runs have no online value of ``metric`` is left out.
    """
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {sorted(METRICS)}, got {metric!r}")
    results: dict = {}
    for summary in summaries:
        online = summary["online"].get(metric)
        if online is None:
            continue
        cell = results.setdefault(summary["algo"], {}).setdefault(summary["env"], {"offline": [], "online": []})
        cell["online"].append(online)
        offline = summary["offline"].get(metric)
        if offline is not None:
            cell["offline"].append(offline)
    for per_env in results.values():
        for cell in per_env.values():
            cell["offline"] = cell["offline"] or None
    return results


def metric_tables(summaries: Sequence[Mapping], *, decimals: int = 1, reps: int = DEFAULT_REPS, seed: int = 0) -> str:
    """Markdown: the return table, then the success-rate table when any run has a success signal."""
    sections = []
    for metric, label in METRICS.items():
        results = summary_results(summaries, metric)
        if results:
            table = format_score_table(score_summary(results, reps=reps, seed=seed), decimals=decimals, metric=label)
            sections.append(f"### {label.capitalize()}\n\n{table}")
    if not sections:
        raise ValueError("no run summary has an online evaluation")
    return "\n\n".join(sections)
