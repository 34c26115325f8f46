"""Env steps per second of each family of torchrl_esr.envs, random actions, one process.

    MUJOCO_GL=disable python benchmarks/env_speed.py [--steps 3000]

Writes benchmarks/results/env_speed.json and env_speed.md. Each family is timed on one
task through ``make_env`` (TorchRL wrapper and transforms included), stepping with
``env.rollout(steps, break_when_any_done=False)`` (episodes reset automatically).
"""

import argparse
import importlib.util
import json
import os
import platform
import time
from pathlib import Path

import torch

from torchrl_esr.envs import make_env

# family -> (task timed, package it needs)
CASES = {
    "reacher": ("top_left", None),
    "walker": ("run", None),
    "quadruped": ("walk", None),
    "jaco": ("reach_top_left", None),
    "metaworld": ("drawer-open", "metaworld"),
    "antmaze": ("umaze", "gymnasium_robotics"),
}
RESULTS = Path(__file__).parent / "results"


def steps_per_second(family: str, task: str, steps: int, with_physics: bool) -> float:
    """Times ``steps`` random-action steps of ``family``/``task`` after one warm-up step."""
    env = make_env(family, task, seed=0, with_physics=with_physics)
    env.rollout(1)
    start = time.perf_counter()
    env.rollout(steps, break_when_any_done=False)
    return steps / (time.perf_counter() - start)


def main() -> None:
    """Times every family and writes the JSON and Markdown results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for family, (task, package) in CASES.items():
        if package is not None and importlib.util.find_spec(package) is None:
            print(f"{family}: skipped ({package} not installed)")
            continue
        with_physics = package is None
        rate = steps_per_second(family, task, args.steps, with_physics)
        rows.append({"family": family, "task": task, "with_physics": with_physics, "steps_per_s": round(rate, 1)})
        print(f"{family:10s} {task:15s} {rate:8.0f} steps/s")
    machine = {
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "env_speed.json").write_text(
        json.dumps({"steps": args.steps, "machine": machine, "results": rows}, indent=2) + "\n"
    )
    lines = [
        f"Env steps/s through `make_env`, random actions, {args.steps} steps, one thread "
        f"({machine['cores']} cores, Python {machine['python']}).",
        "",
        "| family | task | physics exported | steps/s |",
        "|---|---|---|---|",
        *(
            f"| {r['family']} | {r['task']} | {'yes' if r['with_physics'] else 'n/a'} | {r['steps_per_s']:.0f} |"
            for r in rows
        ),
    ]
    (RESULTS / "env_speed.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
