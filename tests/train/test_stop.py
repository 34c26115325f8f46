"""GracefulStop: Ctrl-C is recorded like SIGTERM, a second Ctrl-C stops at once, on_stop hears of the stop;
and what a recipe's stop prints with StopNotice and run_command: what happened, the run folder, the resume
command, once each."""

import os
import signal
from types import SimpleNamespace

import pytest

from torchrl_esr.train.command import StopNotice, run_command
from torchrl_esr.train.stop import GracefulStop


@pytest.fixture(autouse=True)
def pythons_own_sigint_handler():
    """Python's default Ctrl-C handler for the test, whatever the process had (an xdist worker may ignore SIGINT)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_ctrl_c_is_recorded_and_honoured_as_a_keyboard_interrupt_after_on_stop():
    told = []
    with pytest.raises(KeyboardInterrupt), GracefulStop(on_stop=told.append) as stop:
        os.kill(os.getpid(), signal.SIGINT)
        assert stop.requested and stop.signum == signal.SIGINT  # recorded: the loop checkpoints first
        stop.honour()  # Python's own handler: KeyboardInterrupt
    assert told == ["received SIGINT, checkpointed"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_a_second_ctrl_c_stops_at_once(capsys):
    with pytest.raises(KeyboardInterrupt), GracefulStop():
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)
    assert "Ctrl-C again stops at once" in capsys.readouterr().err


# ---------------------------------------------------------------------------- what the user reads
SCRIPT = "recipes/esr_o2o.py"


def stopped_recipe(tmp_path, *, begun: bool, interrupts: int):
    """A recipe's task as :mod:`recipes.esr_o2o` nests it, stopped by ``interrupts`` Ctrl-Cs; what it
    printed on stderr, line by line, and its exit status. A run not yet begun has no GracefulStop yet."""
    run = SimpleNamespace(path=tmp_path / "run", begun=begun)

    def main():
        with StopNotice(run, script=SCRIPT) as notice:
            if not begun:
                os.kill(os.getpid(), signal.SIGINT)  # during start-up or collection: Python's own KeyboardInterrupt
            with GracefulStop(on_stop=notice) as stop:
                for _ in range(interrupts):
                    os.kill(os.getpid(), signal.SIGINT)
                stop.honour()  # the loop's next checkpoint, written

    with pytest.raises(SystemExit) as stopped:
        run_command(main, script=SCRIPT, argv=[])
    return stopped.value.code, run.path


@pytest.fixture
def stderr_lines(capsys, monkeypatch):
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    return lambda: capsys.readouterr().err.splitlines()


def test_a_checkpointed_ctrl_c_says_what_happened_the_run_folder_and_the_resume_command_once_each(
    tmp_path, stderr_lines
):
    status, folder = stopped_recipe(tmp_path, begun=True, interrupts=1)
    assert status == 130
    assert stderr_lines() == [
        "received SIGINT: stopping at the next checkpoint (Ctrl-C again stops at once)",
        f"stopped (received SIGINT, checkpointed): the run folder is {folder}",
        f"resume it with: python {SCRIPT} run_dir={folder} resume=true",
    ]


def test_a_second_ctrl_c_says_the_run_was_not_checkpointed_and_how_to_resume(tmp_path, stderr_lines):
    status, folder = stopped_recipe(tmp_path, begun=True, interrupts=2)
    assert status == 130
    assert stderr_lines() == [
        "received SIGINT: stopping at the next checkpoint (Ctrl-C again stops at once)",
        f"stopped (Ctrl-C, not checkpointed): the run folder is {folder}",
        f"resume it with: python {SCRIPT} run_dir={folder} resume=true",
    ]


def test_a_ctrl_c_before_the_run_began_is_one_line_with_nothing_to_resume(tmp_path, stderr_lines):
    status, _ = stopped_recipe(tmp_path, begun=False, interrupts=0)
    assert status == 130
    assert stderr_lines() == [f"interrupted: {SCRIPT} stopped (Ctrl-C)"]
