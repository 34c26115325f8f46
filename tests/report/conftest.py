"""Shared fixtures of the report tests: the Agg backend and a run logged by torchrl's CSVLogger."""

import matplotlib

matplotlib.use("Agg")

import pytest
from torchrl.record.loggers import CSVLogger

OFFLINE_ROWS = [(0, 10.0), (500, 40.0), (1000, 55.5)]
ONLINE_ROWS = [(0, 20.0), (200, 35.0), (400, 60.25)]
LOSS_ROWS = [(0, 3.0), (1, 2.5)]


LOGGED = {
    "offline/eval_return": OFFLINE_ROWS,
    "offline/loss_qvalue": LOSS_ROWS,
    "online/eval_return": ONLINE_ROWS,
}


@pytest.fixture
def logged():
    """The ``{name: [(step, value), ...]}`` rows that ``logged_run`` logs."""
    return LOGGED


@pytest.fixture
def logged_run(tmp_path):
    """A CSVLogger experiment ``tmp_path/run`` holding the rows of ``logged``."""
    logger = CSVLogger(exp_name="run", log_dir=str(tmp_path))
    for name, rows in LOGGED.items():
        for step, value in rows:
            logger.log_scalar(name, value, step=step)
    return tmp_path / "run"
