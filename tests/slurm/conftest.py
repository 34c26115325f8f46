"""The SLURM tests' cluster: a real one answering on this machine (``bash .ci/slurm/cluster.sh start``).

The tests here are marked ``slurm`` (outside ``make test``; ``make test-slurm`` runs them). Without
the SLURM commands or a controller that answers they are skipped with the reason, or fail where
``ESR_REQUIRE_SLURM=1`` (CI), so a missing cluster never passes silently. Each test's wall time is
printed at the end of the session.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time

import pytest

COMMANDS = ("sbatch", "squeue", "sacct", "scontrol", "scancel", "sinfo")
START = "bash .ci/slurm/cluster.sh start"
WALL_TIMES: dict[str, tuple[float, str]] = {}


def _unavailable() -> str | None:
    """Why no cluster can run the tests here, or None."""
    missing = [command for command in COMMANDS if shutil.which(command) is None]
    if missing:
        return f"the SLURM commands {', '.join(missing)} are not installed (start a test cluster: {START})"
    ping = subprocess.run(["scontrol", "ping"], capture_output=True, text=True)
    if ping.returncode != 0 or "UP" not in ping.stdout:
        return f"no SLURM controller answers (`scontrol ping`: {(ping.stdout + ping.stderr).strip()}); run {START}"
    accounting = subprocess.run(["sacct", "--noheader", "-X", "-S", "now"], capture_output=True, text=True)
    if accounting.returncode != 0:
        return f"the cluster keeps no job accounting (`sacct`: {accounting.stderr.strip()}); run {START}"
    return None


@pytest.fixture(scope="session")
def cluster() -> None:
    """A SLURM cluster with accounting answering on this machine; skips (or fails, in CI) without one."""
    reason = _unavailable()
    if reason is None:
        return
    if os.environ.get("ESR_REQUIRE_SLURM") == "1":
        pytest.fail(f"ESR_REQUIRE_SLURM=1 but {reason}")
    pytest.skip(f"SLURM tests skipped: {reason}")


@pytest.fixture(scope="session")
def record_wall_time():
    """``record(name, seconds, note)``: a line of the session's closing table of wall times."""

    def record(name: str, seconds: float, note: str) -> None:
        WALL_TIMES[name] = (seconds, note)

    return record


@pytest.fixture
def wall_time(request, record_wall_time):
    """Records the test's wall time and what it saw (call it with a one-line note)."""
    start = time.perf_counter()
    notes: list[str] = []
    yield notes.append
    record_wall_time(request.node.name, time.perf_counter() - start, "; ".join(notes) or "no note: it failed")


def pytest_terminal_summary(terminalreporter):
    if WALL_TIMES:
        terminalreporter.section("SLURM tests: wall time and what each saw")
        for name, (seconds, note) in WALL_TIMES.items():
            terminalreporter.write_line(f"{seconds:6.0f} s  {name}: {note}")
