"""A sweep's report written: ``report.md`` (Markdown tables), ``report.json`` and the PNG curves.

The numbers come from :mod:`torchrl_esr.report.statistics`, the grid and its statuses from
:mod:`torchrl_esr.report.grid`; see both for what the scores and statuses mean.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from torchrl_esr.report.aggregate import DEFAULT_CONFIDENCE, DEFAULT_REPS, aggregate_curves
from torchrl_esr.report.aggregate_plot import plot_curve_aggregates
from torchrl_esr.report.grid import STATUSES, RunRecord, Sweep
from torchrl_esr.report.reuse import Reuse
from torchrl_esr.report.statistics import (
    ALL_SHARED,
    cell_curves,
    improvements,
    pooled_curves,
    run_row,
    score_results,
)
from torchrl_esr.report.table import format_score_table, markdown_table, score_summary

__all__ = ["write_sweep_report"]

CURVES_DIR = "curves"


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


def _evaluated_again(row: Mapping) -> str:
    """``offline / online (episodes)`` of a run's agents evaluated again, "—" for one it has not."""
    scores = (row["offline_reevaluated"], row["reevaluated"])
    if scores == (None, None):
        return "—"
    episodes = sorted({n for n in (row["offline_reevaluated_episodes"], row["reevaluated_episodes"]) if n})
    cells = ["—" if score is None else f"{score:.1f}" for score in scores]
    return f"{cells[0]} / {cells[1]} ({', '.join(map(str, episodes))})"


def _per_run_table(rows: Sequence[dict]) -> str:
    """One row per finished run; the column of the agents evaluated again only where a run has one."""
    again = [_evaluated_again(r) for r in rows]
    with_again = any(cell != "—" for cell in again)
    header = ["env", "level", "method", "seed", "offline", "online", "area"]
    header += ["evaluated again: offline / online (episodes)"] * with_again + ["online curve", "process s"]
    table = []
    for r, again_cell in zip(rows, again):
        seconds = "—" if r["process_seconds"] is None else f"{r['process_seconds']:.0f}"
        if r["pretrained_by"]:
            seconds += " (shared pre-training)"
        cells = [r["env"], r["level"], r["method"], str(r["seed"])]
        cells += ["—" if r["offline"] is None else f"{r['offline']:.1f}", f"{r['online']:.1f}", f"{r['area']:.1f}"]
        cells += [again_cell] * with_again + [", ".join(f"{v:.1f}" for v in r["curve"]), seconds]
        table.append(cells)
    return "\n".join(markdown_table(header, table))


def _improvement_table(improvements: Sequence[dict]) -> str:
    if not improvements:
        return "No ESR row shares a pair and level with another method."
    header = ["ESR row X", "other Y", "pair · level", "P(X > Y) [CI]", "seeds X / Y"]
    rows = [
        [
            item["x"],
            item["y"],
            item["cell"],
            f"{item['probability']:.2f} [{item['ci'][0]:.2f}, {item['ci'][1]:.2f}]",
            f"{item['runs_x']} / {item['runs_y']}",
        ]
        for item in improvements
    ]
    return "\n".join(markdown_table(header, rows))


def _finished(sweep: Sweep) -> list[RunRecord]:
    """The finished runs of the grid and those found beside it, in grid order."""
    extra = [record for record in sweep.unexpected if record.status == "finished"]
    return sorted(sweep.by_status("finished") + extra, key=lambda record: record.point)


def _head(sweep: Sweep, counts: Mapping[str, int], command: str | None, reused: Sequence[Reuse]) -> list[str]:
    return [
        f"# Sweep report: `{sweep.path}`",
        "",
        *([f"`{command}`", ""] if command else []),
        f"Grid points ({len(sweep.records)}, from {sweep.expected_from}"
        + (", with the reused runs below" if reused else "")
        + "): "
        + ", ".join(f"{counts[s]} {s}" for s in STATUSES)
        + ". Score = the evaluation's `score` where the env family has one (success x 100), else `return`.",
        "",
        *(line for reuse in reused for line in (reuse.sentence(), "")),
    ]


def _sweep_data(sweep: Sweep, rows: list[dict], reused: Sequence[Reuse]) -> dict:
    """``report.json`` before its numbers: the grid points with their statuses, the other folders, the runs."""
    return {
        "sweep": str(sweep.path),
        "expected_from": sweep.expected_from,
        "reused": [reuse.as_dict() for reuse in reused],
        "counts": {status: len(sweep.by_status(status)) for status in STATUSES},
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
        "reevaluated": None,
        "probability_of_improvement": [],
        "probability_of_improvement_area": [],
        "probability_of_improvement_reevaluated": [],
        "curves": {},
        "runs": rows,
    }


def _score_numbers(rows: Sequence[dict], **kwargs) -> dict:
    """The score tables (final online score, area, and the final agent evaluated again where some run
    was) and the ESR rows' probabilities of improvement."""
    reevaluated = [row for row in rows if row["reevaluated"] is not None]
    again = score_results(reevaluated, "reevaluated", offline_key="offline_reevaluated")
    return {
        "final": score_summary(score_results(rows, "online"), **kwargs),
        "area_under_curve": score_summary(score_results(rows, "area"), **kwargs),
        "reevaluated": score_summary(again, **kwargs) if reevaluated else None,
        "probability_of_improvement": improvements(rows, **kwargs),
        "probability_of_improvement_area": improvements(rows, "area", **kwargs),
        "probability_of_improvement_reevaluated": improvements(reevaluated, "reevaluated", **kwargs),
    }


def _curve_pngs(rows: Sequence[dict], cells: Sequence[str], out: Path, **kwargs) -> tuple[dict, list[str]]:
    """Plot each cell's IQM curves, and with several cells the pooled ones; returns their
    ``report.json`` entries and the notes on runs left out."""
    figures, notes = {}, []
    for cell in cells:
        steps, curves, cell_notes = cell_curves(rows, cell)
        notes += cell_notes
        if len(steps) == 0:
            notes.append(f"{cell}: the runs share no evaluation step; no curve")
            continue
        png = out / CURVES_DIR / f"{_slug(cell.replace(' · ', '__'))}.png"
        figures[cell] = _curve_figure(curves, steps, png, out, f"{cell}: online fine-tuning on M_j", **kwargs)
    if len(cells) > 1:
        steps, curves, pooled_notes = pooled_curves(rows, cells)
        notes += pooled_notes
        if curves and len(steps):
            png = out / CURVES_DIR / f"{_slug(ALL_SHARED)}.png"
            title = "all pairs and levels: IQM over every (pair, seed) run"
            figures[ALL_SHARED] = _curve_figure(curves, steps, png, out, title, **kwargs)
    return figures, notes


def _remove_stale_curves(out: Path, figures: Mapping[str, dict]) -> None:
    """Delete the PNGs of cells an earlier report had and this one has not."""
    kept = {figure["png"] for figure in figures.values()}
    for stale in sorted((out / CURVES_DIR).glob("*.png")):
        if stale.relative_to(out).as_posix() not in kept:
            stale.unlink()


def _reevaluated_section(data: Mapping) -> list[str]:
    """The table of the agents evaluated again (``recipes/evaluate_run.py``), where some run's final one was."""
    if data["reevaluated"] is None:
        return []
    rows = data["runs"]
    online = [row for row in rows if row["reevaluated"] is not None]
    offline = [row for row in online if row["offline_reevaluated"] is not None]
    episodes = " or ".join(str(n) for n in sorted({row["reevaluated_episodes"] for row in online}))
    return [
        f"## The agents evaluated again on {episodes} episodes",
        "",
        format_score_table(
            data["reevaluated"],
            offline="The pre-trained agent's score on M_i",
            online=f"the final online agent's score on M_j, each over {episodes} fresh episodes",
        ),
        "",
        f"{len(online)} of the {len(rows)} finished runs had their final agent evaluated again, {len(offline)} of "
        "those their pre-trained agent too (`recipes/evaluate_run.py RUN --episodes N [--phase offline]`, on "
        "episodes none of the run's evaluations used); a cell's seeds are those runs'. The tables above rest on "
        "each run's last evaluations.",
        "",
        "Probability of improvement of the ESR rows on the final agent evaluated again:",
        "",
        _improvement_table(data["probability_of_improvement_reevaluated"]),
        "",
    ]


def _tables(data: Mapping, notes: Sequence[str], reps: int, confidence: float) -> list[str]:
    """The report's body: score tables, probabilities of improvement, curves and the finished runs."""
    pngs = [figure["png"] for figure in data["curves"].values()]
    pooled = data["curves"].get(ALL_SHARED)
    return [
        "## Offline score on M_i → online score on M_j",
        "",
        format_score_table(data["final"]),
        "",
        "## Area under the online curve (online score averaged over the online evaluations)",
        "",
        format_score_table(
            data["area_under_curve"], online="area (online score on M_j averaged over the online evaluations)"
        ),
        "",
        *_reevaluated_section(data),
        "## Probability of improvement of the ESR rows (final online score)",
        "",
        _improvement_table(data["probability_of_improvement"]),
        "",
        f"rliable's P(X > Y) (Mann-Whitney U over seeds, averaged over tasks), {confidence:.0%} "
        f"stratified-bootstrap CI with {reps} replications; 'all shared' pools the pairs and levels both rows ran.",
        "",
        "## Probability of improvement of the ESR rows (area under the online curve)",
        "",
        _improvement_table(data["probability_of_improvement_area"]),
        "",
        "## Online learning curves",
        "",
        *[f"![{name}]({name})" for name in pngs],
        *(
            [
                f"`{pooled['png']}` pools the pairs and levels: at each evaluation step, "
                "the IQM over every (pair, seed) run of the methods that ran all of them with the same seeds."
            ]
            if pooled is not None
            else []
        ),
        *[f"- {note}." for note in notes],
        "",
        "## Finished runs",
        "",
        _per_run_table(data["runs"]),
        "",
        "Process seconds: the run's processes, summed over resumes; a run marked (shared pre-training) "
        "fine-tuned from another run's pre-training (`shared_pretraining`) and counts only its own time.",
        "",
    ]


def write_sweep_report(
    sweep: Sweep,
    out: str | os.PathLike,
    *,
    reps: int = DEFAULT_REPS,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
    command: str | None = None,
    reused: Sequence[Reuse] = (),
) -> tuple[str, dict]:
    """Write ``report.md``, ``report.json`` and ``curves/<pair>__<level>.png`` under ``out``
    (removing the curves of cells an earlier report had and this one has not). ``reused`` says which
    methods' runs of ``sweep`` come from another sweep (:func:`~torchrl_esr.report.reuse.reuse_runs`).

    Returns the Markdown text and the JSON dict that were written.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kwargs = {"reps": reps, "confidence": confidence, "seed": seed}
    data = _sweep_data(sweep, [run_row(record) for record in _finished(sweep)], reused)
    body = ["No finished run yet: no table.", ""]
    if data["runs"]:
        data.update(_score_numbers(data["runs"], **kwargs))
        data["curves"], notes = _curve_pngs(data["runs"], data["final"]["envs"], out, **kwargs)
        _remove_stale_curves(out, data["curves"])
        body = _tables(data, notes, reps, confidence)
    text = "\n".join(
        _head(sweep, data["counts"], command, reused) + body + ["## Runs not in the tables", "", *_status_lines(sweep)]
    )
    (out / "report.md").write_text(text)
    (out / "report.json").write_text(json.dumps(data, indent=2))
    return text, data
