"""Learning-curve and aggregate-curve figures: what they draw, not only that a PNG exists."""

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from torchrl_esr.report import aggregate_curves, plot_aggregate_curves, plot_learning_curve

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 1000


def _dashed_vertical_lines(ax):
    return [line for line in ax.get_lines() if line.get_linestyle() == "--" and len(set(line.get_xdata())) == 1]


def test_learning_curve_of_a_logged_run_has_both_phases_and_the_switch(logged_run, logged, tmp_path):
    out = tmp_path / "plots" / "learning_curve.png"
    fig = plot_learning_curve(logged_run, out, title="esr on reacher", online_task="bottom_right")
    _assert_png(out)
    offline_ax, online_ax = fig.axes
    (offline_line,) = offline_ax.get_lines()
    np.testing.assert_array_equal(offline_line.get_xydata(), np.array(logged["offline/eval_return"]))
    curve, switch = online_ax.get_lines()
    np.testing.assert_array_equal(curve.get_xydata(), np.array(logged["online/eval_return"]))
    assert _dashed_vertical_lines(online_ax) == [switch]
    assert switch.get_xdata()[0] == 0.0 and switch.get_color() == "black"
    assert "gradient steps" in offline_ax.get_xlabel()
    assert "environment steps" in online_ax.get_xlabel() and "bottom_right" in online_ax.get_xlabel()
    assert offline_ax.get_ylabel() == "evaluation return"
    (legend,) = fig.legends
    labels = [text.get_text() for text in legend.get_texts()]
    assert labels == [
        "offline pre-training on M_i",
        "online fine-tuning on bottom_right",
        "switch to the online task",
    ]
    assert fig.texts[0].get_text() == "esr on reacher"


def test_learning_curve_with_one_phase_has_no_switch_line(tmp_path):
    online = np.array([[0.0, 1.0], [100.0, 2.0]])
    fig = plot_learning_curve({"online/eval_return": online}, tmp_path / "sac.png")
    _assert_png(tmp_path / "sac.png")
    (ax,) = fig.axes
    assert _dashed_vertical_lines(ax) == []
    np.testing.assert_array_equal(ax.get_lines()[0].get_xydata(), online)


def test_learning_curve_without_eval_scalars_names_what_was_logged(tmp_path):
    with pytest.raises(ValueError, match="offline/loss_qvalue"):
        plot_learning_curve({"offline/loss_qvalue": np.ones((2, 2))}, tmp_path / "x.png")


def test_aggregate_curves_draw_one_iqm_line_and_band_per_algo(tmp_path):
    rng = np.random.default_rng(0)
    curves = {"esr": rng.normal(size=(5, 2, 6)), "sac": rng.normal(size=(3, 2, 6))}
    steps = np.arange(6) * 1000.0
    out = tmp_path / "curves.png"
    fig = plot_aggregate_curves(curves, steps, out, reps=200, seed=4)
    _assert_png(out)
    (ax,) = fig.axes
    expected = aggregate_curves(curves, reps=200, seed=4)
    lines = ax.get_lines()
    assert [line.get_label() for line in lines] == ["esr (5 seeds x 2 tasks)", "sac (3 seeds x 2 tasks)"]
    for line, algo in zip(lines, curves):
        np.testing.assert_array_equal(line.get_xdata(), steps)
        np.testing.assert_allclose(line.get_ydata(), expected[algo].iqm)
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 2
    # The band spans the bootstrap interval: its vertices reach the lowest and highest bounds.
    for band, algo in zip(bands, curves):
        ys = band.get_paths()[0].vertices[:, 1]
        assert ys.min() == pytest.approx(expected[algo].ci[0].min())
        assert ys.max() == pytest.approx(expected[algo].ci[1].max())


def test_aggregate_curves_reject_steps_of_the_wrong_length(tmp_path):
    with pytest.raises(ValueError, match="must match steps"):
        plot_aggregate_curves({"a": np.ones((2, 1, 5))}, np.arange(4), tmp_path / "x.png")
