"""Noise from third-party libraries that a user can do nothing about is filtered, in torchrl_esr.third_party."""

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

# Each line makes one of the known warnings (the envs on creation, the scripted policy on a clipped
# action, the resource tracker for a semaphore a hard exit leaves behind); -W default shows them all.
NOISY = """
import multiprocessing, os
import numpy as np
import torchrl_esr
from torchrl_esr.envs import make_env
for family, task in [("antmaze", "umaze"), ("quadruped", "walk"), ("metaworld", "drawer-open")]:
    env = make_env(family, task, seed=0)
    env.rollout(2)
    env.close()
from metaworld.policies.policy import move
move(np.zeros(3), np.ones(3), p=10.0)
lock = multiprocessing.get_context("spawn").Lock()
print("done", flush=True)
os._exit(0)
"""


def test_known_third_party_noise_is_filtered():
    env = {**os.environ, "MUJOCO_GL": "disable", "OMP_NUM_THREADS": "1"}
    result = subprocess.run(
        [sys.executable, "-W", "default", "-c", NOISY], cwd=REPO, env=env, capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0 and result.stdout == "done\n", result.stderr[-3000:]
    for noise in ("is out of date", "AdroitHand", "in1d", "Constant(s) may be too high", "leaked semaphore"):
        assert noise not in result.stderr, result.stderr[-3000:]
