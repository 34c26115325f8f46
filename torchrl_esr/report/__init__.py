"""Reports of runs: read logged scalars, plot learning curves, aggregate seeds, tabulate scores.

A sweep's report is three modules, one job each: :mod:`~torchrl_esr.report.grid` (the expected
points, from Hydra's own sweeper, and each run's status), :mod:`~torchrl_esr.report.statistics`
(score rows, probabilities of improvement, aligned curves) and :mod:`~torchrl_esr.report.writing`
(``report.md``, ``report.json``, the PNG curves); :mod:`~torchrl_esr.report.archive` packs a grid's
finished runs into one file and unpacks them.

The names below load on first use (:mod:`torchrl_esr._lazy`): matplotlib and the bootstrap
only when a report is made.
"""

from torchrl_esr._lazy import lazy_package

_EXPORTS = {
    "OFFLINE_EVAL_KEY": "torchrl_esr.report.learning_curve",
    "ONLINE_EVAL_KEY": "torchrl_esr.report.learning_curve",
    "Aggregate": "torchrl_esr.report.aggregate",
    "CurveAggregate": "torchrl_esr.report.aggregate",
    "aggregate": "torchrl_esr.report.aggregate",
    "aggregate_curves": "torchrl_esr.report.aggregate",
    "few_seeds_note": "torchrl_esr.report.aggregate",
    "find_scalars_dir": "torchrl_esr.report.scalars",
    "format_score_table": "torchrl_esr.report.table",
    "metric_tables": "torchrl_esr.report.table",
    "plot_aggregate_curves": "torchrl_esr.report.aggregate_plot",
    "plot_curve_aggregates": "torchrl_esr.report.aggregate_plot",
    "plot_learning_curve": "torchrl_esr.report.learning_curve",
    "read_scalars": "torchrl_esr.report.scalars",
    "score_summary": "torchrl_esr.report.table",
    "score_table": "torchrl_esr.report.table",
    "summary_results": "torchrl_esr.report.table",
}
__all__ = sorted(_EXPORTS)
lazy_package(__name__, _EXPORTS)
