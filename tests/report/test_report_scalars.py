"""read_scalars on files written by torchrl's real CSVLogger."""

import numpy as np
import pytest
from torchrl.record.loggers import CSVLogger

from torchrl_esr.report import find_scalars_dir, read_scalars


def test_reads_every_scalar_with_slashed_names(logged_run, logged):
    scalars = read_scalars(logged_run)
    assert sorted(scalars) == ["offline/eval_return", "offline/loss_qvalue", "online/eval_return"]
    for name, rows in logged.items():
        np.testing.assert_array_equal(scalars[name], np.array(rows))
    assert scalars["online/eval_return"].shape == (3, 2)


def test_log_dir_with_one_experiment_is_accepted(logged_run, logged):
    assert find_scalars_dir(logged_run.parent) == logged_run / "scalars"
    np.testing.assert_array_equal(
        read_scalars(logged_run.parent)["offline/eval_return"], np.array(logged["offline/eval_return"])
    )


def test_resumed_run_keeps_the_last_value_of_a_repeated_step(logged_run):
    # A resumed run opens the same files in append mode and logs some steps again.
    resumed = CSVLogger(exp_name="run", log_dir=str(logged_run.parent))
    resumed.log_scalar("online/eval_return", 99.0, step=400)
    resumed.log_scalar("online/eval_return", 70.0, step=600)
    resumed.log_scalar("online/eval_return", 30.0, step=200)
    curve = read_scalars(logged_run)["online/eval_return"]
    np.testing.assert_array_equal(curve, [[0, 20.0], [200, 30.0], [400, 99.0], [600, 70.0]])


def test_truncated_last_line_is_dropped_with_a_warning(logged_run, logged):
    path = logged_run / "scalars" / "online" / "eval_return.csv"
    path.write_text(path.read_text() + "600,")
    with pytest.warns(UserWarning, match="truncated last line"):
        curve = read_scalars(logged_run)["online/eval_return"]
    np.testing.assert_array_equal(curve, np.array(logged["online/eval_return"]))


def test_malformed_line_in_the_middle_is_an_error(logged_run):
    path = logged_run / "scalars" / "offline" / "eval_return.csv"
    path.write_text("0,1.0\nstep,value\n5,2.0\n")
    with pytest.raises(ValueError, match="line 2"):
        read_scalars(logged_run)


def test_empty_scalar_file_gives_zero_rows(logged_run):
    (logged_run / "scalars" / "empty.csv").write_text("")
    assert read_scalars(logged_run)["empty"].shape == (0, 2)


def test_missing_and_ambiguous_run_dirs_are_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_scalars(tmp_path / "nope")
    with pytest.raises(FileNotFoundError, match="exp_name"):
        read_scalars(tmp_path)
    for name in ("a", "b"):
        CSVLogger(exp_name=name, log_dir=str(tmp_path)).log_scalar("x", 1.0, step=0)
    with pytest.raises(ValueError, match="several experiments"):
        read_scalars(tmp_path)
