"""``python recipes/esr_o2o.py ...`` as a user runs it, for tests: a subprocess in the repository, no display."""

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "MUJOCO_GL": "disable", "RL_WARNINGS": "False"}


def run_recipe(*overrides: str, timeout: float = 300, check: bool = True) -> subprocess.CompletedProcess:
    """Run the recipe with ``overrides``; with ``check``, assert it exited 0 (its stderr's end otherwise)."""
    result = subprocess.run(
        [sys.executable, "recipes/esr_o2o.py", *overrides], cwd=REPO, env=ENV, capture_output=True, text=True,
        timeout=timeout,
    )  # fmt: skip
    if check:
        assert result.returncode == 0, result.stderr[-4000:]
    return result


def start_recipe(*overrides: str) -> subprocess.Popen:
    """The recipe started in the background, its output discarded (to be killed by the test)."""
    return subprocess.Popen(
        [sys.executable, "recipes/esr_o2o.py", *overrides], cwd=REPO, env=ENV, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
