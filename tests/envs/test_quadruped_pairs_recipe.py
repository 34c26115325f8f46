"""The quadruped pairs roll -> walk (paper Sec. 4) and roll_fast -> run (the authors' script) through
``python recipes/esr_o2o.py`` with tiny settings, on one generated episode of M_i."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from torchrl_esr.data import write_dataset
from torchrl_esr.data.collect import random_transitions
from torchrl_esr.envs import get_task_pair

REPO = Path(__file__).resolve().parents[2]
TINY = ["scale=tiny", "finetune.data=relabeled", "progress=false", "threads=1"]


@pytest.mark.parametrize("name", ["quadruped_roll_walk", "quadruped_roll_fast_run"])
def test_quadruped_pair_runs_the_tiny_recipe(name, tmp_path):
    pair = get_task_pair(name)
    root = tmp_path / "minari"
    transitions = random_transitions(pair.family, pair.offline_task, episodes=1)
    write_dataset(f"esr-demo/{pair.family}-{pair.offline_task}/medium-replay-v0", transitions, root=root)
    run_dir = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "recipes/esr_o2o.py", f"env={name}", f"dataset.root={root}", f"run_dir={run_dir}", *TINY],
        cwd=REPO,
        env={**os.environ, "MUJOCO_GL": "disable", "RL_WARNINGS": "False"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-4000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["env"] == name
    assert (summary["offline"]["task"], summary["online"]["task"]) == (pair.offline_task, pair.online_task)
    assert summary["offline"]["gradient_steps"] == 20 and summary["online"]["frames"] == 1000
    assert 0 <= summary["online"]["score"]["return"] <= 1000  # quadruped rewards are in [0, 1] per step
