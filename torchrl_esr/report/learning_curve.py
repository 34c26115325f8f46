"""The learning curve of one run, in the paper's style (its Figure "motivating").

Offline pre-training on M_i on the left (x = gradient steps), a black dashed line at the
switch, online fine-tuning on M_j on the right (x = environment steps). The two phases count
different things, so each gets its own panel and x axis; the panels share the y axis and
touch, so the figure reads as one timeline cut by the dashed line.

Figures are built with ``matplotlib.figure.Figure`` (no pyplot), so nothing is left open
in pyplot's global state and no GUI backend is needed; PNGs are drawn by Agg.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import EngFormatter

from torchrl_esr.report.scalars import read_scalars

__all__ = ["OFFLINE_EVAL_KEY", "ONLINE_EVAL_KEY", "plot_learning_curve"]

OFFLINE_EVAL_KEY = "offline/eval_return"
ONLINE_EVAL_KEY = "online/eval_return"
OFFLINE_COLOR = "tab:blue"
ONLINE_COLOR = "tab:orange"
SWITCH_MARGIN = 0.06  # of the online x range, left of the switch line
SWITCH_STYLE = {"color": "black", "linestyle": "--", "linewidth": 1.5}


def _curve(scalars: Mapping[str, np.ndarray], key: str) -> np.ndarray | None:
    """The ``[k, 2]`` (step, value) array of ``key``, or None when absent or empty."""
    curve = scalars.get(key)
    if curve is None or len(curve) == 0:
        return None
    curve = np.asarray(curve, dtype=np.float64)
    if curve.ndim != 2 or curve.shape[1] != 2:
        raise ValueError(f"scalar '{key}' has shape {curve.shape}; expected [k, 2] (step, value)")
    return curve


def plot_learning_curve(
    source: str | os.PathLike | Mapping[str, np.ndarray],
    out_png: str | os.PathLike,
    *,
    title: str | None = None,
    offline_key: str = OFFLINE_EVAL_KEY,
    online_key: str = ONLINE_EVAL_KEY,
    offline_task: str = "M_i",
    online_task: str = "M_j",
    ylabel: str = "evaluation return",
) -> Figure:
    """Plot a run's offline and online evaluation curves and save them as a PNG.

    Args:
        source: a run directory (read with :func:`read_scalars`) or its scalars,
            ``{name: array [k, 2]}`` of (step, value) rows.
        out_png: where to write the PNG; its folder is created if missing.
        title: figure title.
        offline_key: scalar evaluated on M_i during pre-training, x = gradient step.
        online_key: scalar evaluated on M_j during fine-tuning, x = environment step.
        offline_task, online_task: task names shown in the legend and axis labels.
        ylabel: y-axis label, e.g. "normalised score" for AntMaze.

    Returns:
        The figure, so callers and tests can inspect its axes. With both phases it has two
        axes (offline, online) and the dashed switch line is on the online one at x = 0;
        with one phase it has one axis and no switch line.

    Raises:
        ValueError: when neither scalar was logged (the message lists those that were).
    """
    scalars = read_scalars(source) if isinstance(source, (str, os.PathLike)) else source
    offline = _curve(scalars, offline_key)  # [k_off, 2]
    online = _curve(scalars, online_key)  # [k_on, 2]
    if offline is None and online is None:
        raise ValueError(
            f"neither '{offline_key}' nor '{online_key}' has any rows; logged scalars: "
            f"{sorted(scalars)}; pass offline_key/online_key naming the evaluation scalars"
        )

    phases = [  # (curve, colour, legend label, x label), left to right
        (offline, OFFLINE_COLOR, f"offline pre-training on {offline_task}", f"offline gradient steps ({offline_task})"),
        (online, ONLINE_COLOR, f"online fine-tuning on {online_task}", f"online environment steps ({online_task})"),
    ]
    phases = [phase for phase in phases if phase[0] is not None]
    fig = Figure(figsize=(9.0 if len(phases) == 2 else 5.5, 4.0))
    axes = fig.subplots(1, len(phases), sharey=True, squeeze=False)[0]
    fig.subplots_adjust(wspace=0.0)
    for ax, (curve, color, label, xlabel) in zip(axes, phases):
        ax.plot(curve[:, 0], curve[:, 1], marker="o", markersize=3, color=color, label=label)
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
        ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 20k, 1M
    axes[0].set_ylabel(ylabel)
    if len(phases) == 2:
        offline_ax, online_ax = axes
        # The dashed line alone separates the phases: hide the spines between the panels and
        # keep a margin left of x = 0 so the tick labels "100k" and "0" do not collide.
        offline_ax.spines["right"].set_visible(False)
        online_ax.spines["left"].set_visible(False)
        online_ax.tick_params(axis="y", left=False)
        online_ax.axvline(0.0, label="switch to the online task", **SWITCH_STYLE)
        online_ax.set_xlim(left=-SWITCH_MARGIN * max(float(online[-1, 0]), 1.0))
    handles = [h for ax in axes for h in ax.get_legend_handles_labels()[0]]
    # Below the axes, so it never hides a curve.
    fig.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        ncol=len(handles),
        fontsize="small",
        frameon=False,
    )
    if title is not None:
        fig.suptitle(title)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=120, bbox_inches="tight")
    return fig
