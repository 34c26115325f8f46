"""Reports of runs: read logged scalars, plot learning curves, aggregate seeds, tabulate scores."""

from torchrl_esr.report.aggregate import (
    Aggregate,
    CurveAggregate,
    aggregate,
    aggregate_curves,
    few_seeds_note,
)
from torchrl_esr.report.aggregate_plot import plot_aggregate_curves, plot_curve_aggregates
from torchrl_esr.report.learning_curve import (
    OFFLINE_EVAL_KEY,
    ONLINE_EVAL_KEY,
    plot_learning_curve,
)
from torchrl_esr.report.scalars import find_scalars_dir, read_scalars
from torchrl_esr.report.table import format_score_table, metric_tables, score_summary, score_table, summary_results

__all__ = [
    "OFFLINE_EVAL_KEY",
    "ONLINE_EVAL_KEY",
    "Aggregate",
    "CurveAggregate",
    "aggregate",
    "aggregate_curves",
    "few_seeds_note",
    "find_scalars_dir",
    "format_score_table",
    "metric_tables",
    "plot_aggregate_curves",
    "plot_curve_aggregates",
    "plot_learning_curve",
    "read_scalars",
    "score_summary",
    "score_table",
    "summary_results",
]
