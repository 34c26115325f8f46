"""The numbers of a sweep's report, from its finished runs: per-run score rows, the probability of
improvement, and the learning curves aligned per cell and pooled over cells (no files written).

Scores: the evaluation's ``score`` where the env family has one (success x 100), else ``return``;
offline = last evaluation on M_i (none for methods without pre-training), online = last evaluation
on M_j, area = mean over the online evaluations (the area under the learning curve divided by its
length, for evenly spaced evaluations), reevaluated and offline_reevaluated = the final online
agent's score on the many episodes of ``final_evaluation.json``, and the pre-trained agent's of
``pretrained_evaluation.json`` (``recipes/evaluate_run.py``; None without one).
Aggregates are :mod:`torchrl_esr.report.aggregate`'s IQM with stratified-bootstrap intervals over
seeds; the probability of improvement is rliable's (``metrics.probability_of_improvement``,
Mann-Whitney U, computed by :func:`pairwise_improvement`) with its stratified-bootstrap interval.
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Mapping, Sequence

import numpy as np

from torchrl_esr.report.aggregate import DEFAULT_CONFIDENCE, DEFAULT_REPS, _rliable, _seeded_numpy_global_rng
from torchrl_esr.report.grid import RunRecord

__all__ = [
    "ALL_SHARED",
    "cell_curves",
    "improvements",
    "is_esr",
    "pairwise_improvement",
    "pooled_curves",
    "probability_of_improvement",
    "run_row",
    "run_score",
    "score_results",
]

METRICS = ("score", "return")  # the first one an evaluation has is the run's score
ESR_PREFIX = "esr"
ALL_SHARED = "all shared"  # the cell of a probability of improvement pooled over the pairs and levels


def is_esr(method: str) -> bool:
    """Whether a table row is an ESR variant (its algorithm name starts with ``esr``)."""
    return method.startswith(ESR_PREFIX)


def run_score(metrics: Mapping) -> float:
    """The headline number of one evaluation: its first metric of :data:`METRICS`."""
    for name in METRICS:
        if name in metrics:
            return float(metrics[name])
    raise ValueError(f"an evaluation has none of {METRICS}: {sorted(metrics)}")


def _evaluated_again(record: RunRecord, phase: str) -> tuple[float | None, int | None]:
    """The score and episodes of the run's ``phase`` agent evaluated again, or (None, None)."""
    evaluation = record.evaluations.get(phase)
    return (None, None) if evaluation is None else (run_score(evaluation), int(evaluation["episodes"]))


def run_row(record: RunRecord) -> dict:
    """One finished run's row: its point, offline, online, area and re-evaluated scores, its curve and times."""
    summary = record.summary
    reevaluated, reevaluated_episodes = _evaluated_again(record, "online")
    offline_reevaluated, offline_reevaluated_episodes = _evaluated_again(record, "offline")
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
        "reevaluated": reevaluated,
        "reevaluated_episodes": reevaluated_episodes,
        "offline_reevaluated": offline_reevaluated,
        "offline_reevaluated_episodes": offline_reevaluated_episodes,
        "curve_steps": [step for step, _ in curve],
        "curve": values,
        "offline_seconds": offline.get("seconds"),
        "online_seconds": online.get("seconds"),
        "process_seconds": summary.get("process_seconds"),
        "pretrained_by": offline.get("pretrained_by"),
    }


def score_results(rows: Sequence[dict], key: str, offline_key: str = "offline") -> dict:
    """``{method: {cell: {"offline": [...] or None, "online": [...]}}}`` of ``row[offline_key]`` and
    ``row[key]``, for :func:`score_summary`."""
    results: dict = {}
    for row in rows:
        cell = results.setdefault(row["method"], {}).setdefault(row["cell"], {"offline": [], "online": []})
        cell["online"].append(row[key])
        if row[offline_key] is not None:
            cell["offline"].append(row[offline_key])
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


def improvements(rows: Sequence[dict], key: str = "online", **kwargs) -> list[dict]:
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


def cell_curves(rows: Sequence[dict], cell: str) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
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


def pooled_curves(rows: Sequence[dict], cells: Sequence[str]) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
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
