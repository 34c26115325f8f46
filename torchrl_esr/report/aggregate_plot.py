"""IQM learning curves of several algorithms with shaded bootstrap confidence intervals."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import EngFormatter

from torchrl_esr.report.aggregate import DEFAULT_CONFIDENCE, DEFAULT_REPS, CurveAggregate, aggregate_curves

__all__ = ["plot_aggregate_curves", "plot_curve_aggregates"]


def plot_aggregate_curves(
    curves: Mapping[str, np.ndarray],
    steps: np.ndarray,
    out_png: str | os.PathLike,
    *,
    title: str | None = None,
    xlabel: str = "online environment steps",
    ylabel: str = "IQM evaluation return",
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
) -> Figure:
    """Plot one IQM curve per algorithm with its shaded confidence band, and save a PNG.

    Args:
        curves: ``{algo: array [seeds, tasks, steps]}`` of evaluation scores; every run is
            evaluated at the same ``steps``.
        steps: ``[steps]`` x values shared by all algorithms.
        out_png: where to write the PNG; its folder is created if missing.
        title, xlabel, ylabel: figure text.
        reps, confidence, seed: bootstrap settings, see :func:`aggregate_curves`.

    Returns:
        The figure: one axis, one line per algorithm (labelled ``"algo (n seeds)"``, or
        ``"algo (n seeds x m tasks)"`` when pooled over tasks) and one
        shaded band per algorithm, in the order of ``curves``.
    """
    if not curves:
        raise ValueError("curves is empty; pass {algo: array [seeds, tasks, steps]}")
    steps = np.asarray(steps, dtype=np.float64)
    if steps.ndim != 1:
        raise ValueError(f"steps must be 1-D [steps]; got shape {steps.shape}")
    for algo, curve in curves.items():
        if np.shape(curve)[-1:] != steps.shape:
            raise ValueError(
                f"curves of '{algo}' have shape {np.shape(curve)} but steps has "
                f"{len(steps)} entries; the last axis of every curve must match steps"
            )
    aggregates = aggregate_curves(curves, reps=reps, confidence=confidence, seed=seed)
    return plot_curve_aggregates(
        aggregates, steps, out_png, title=title, xlabel=xlabel, ylabel=ylabel, confidence=confidence
    )


def _runs_label(agg: CurveAggregate) -> str:
    """``"5 seeds"``, or ``"3 seeds x 5 tasks"`` for a curve pooled over tasks."""
    seeds = f"{agg.seeds} seed" + ("s" if agg.seeds != 1 else "")
    return seeds if agg.tasks == 1 else f"{seeds} x {agg.tasks} tasks"


def plot_curve_aggregates(
    aggregates: Mapping[str, CurveAggregate],
    steps: np.ndarray,
    out_png: str | os.PathLike,
    *,
    title: str | None = None,
    xlabel: str = "online environment steps",
    ylabel: str = "IQM evaluation return",
    confidence: float = DEFAULT_CONFIDENCE,
) -> Figure:
    """:func:`plot_aggregate_curves` of aggregates already computed (:func:`aggregate_curves`), for a
    caller that also keeps their numbers; ``confidence`` only labels the bands."""
    steps = np.asarray(steps, dtype=np.float64)
    fig = Figure(figsize=(6.5, 4.0))
    ax = fig.subplots()
    for algo, agg in aggregates.items():
        (line,) = ax.plot(steps, agg.iqm, label=f"{algo} ({_runs_label(agg)})")
        ax.fill_between(steps, agg.ci[0], agg.ci[1], color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 20k, 1M
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small", title=f"IQM, shaded: {confidence:.0%} CI", title_fontsize="small")
    if title is not None:
        ax.set_title(title)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=120, bbox_inches="tight")
    return fig
