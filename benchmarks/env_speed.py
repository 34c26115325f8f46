"""Env steps per second of each family of torchrl_esr.envs, one process: random actions, and an
evaluation's deterministic actor through TorchRL's ``ProbabilisticActor`` and through
``deterministic_policy`` (the same actions without building the distribution).

    MUJOCO_GL=disable python benchmarks/env_speed.py [--steps 3000]

Writes benchmarks/results/env_speed.json and env_speed.md. Each family is timed on one
task through ``make_env`` (TorchRL wrapper and transforms included), stepping with
``env.rollout(steps, break_when_any_done=False)`` (episodes reset automatically); the actor
is ``make_actor``'s, 256 x 2 (the paper's width), with untrained weights.
"""

import argparse
import importlib.util
import json
import os
import platform
import time
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_esr.envs import make_env
from torchrl_esr.modules import deterministic_policy, make_actor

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


def steps_per_second(family: str, task: str, steps: int, with_physics: bool) -> dict[str, float]:
    """Steps/s of ``family``/``task``: random actions, TorchRL's deterministic actor, the lean one."""
    env = make_env(family, task, seed=0, with_physics=with_physics)
    actor = make_actor(env.observation_spec["observation"].shape[-1], env.action_spec)
    policies = {"random": None, "actor": actor, "lean": deterministic_policy(actor)}
    rates = {}
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for name, policy in policies.items():
            env.rollout(1, policy)  # warm-up
            start = time.perf_counter()
            env.rollout(steps, policy, break_when_any_done=False)
            rates[name] = steps / (time.perf_counter() - start)
    return rates


def main() -> None:
    """Times every family and writes the JSON and Markdown results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="env steps timed per policy (default 3000)")
    args = parser.parse_args()
    if args.steps < 1:
        parser.error(f"--steps {args.steps}: time 1 or more steps.")
    torch.set_num_threads(1)
    rows = []
    for family, (task, package) in CASES.items():
        if package is not None and importlib.util.find_spec(package) is None:
            print(f"{family}: skipped ({package} not installed)")
            continue
        with_physics = package is None
        rates = steps_per_second(family, task, args.steps, with_physics)
        rows.append(
            {
                "family": family,
                "task": task,
                "with_physics": with_physics,
                "steps_per_s": round(rates["random"], 1),
                "actor_steps_per_s": round(rates["actor"], 1),
                "lean_steps_per_s": round(rates["lean"], 1),
            }
        )
        print(
            f"{family:10s} {task:15s} {rates['random']:6.0f} random, {rates['actor']:6.0f} TorchRL actor, "
            f"{rates['lean']:6.0f} deterministic_policy steps/s"
        )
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
        f"Env steps/s through `make_env`, {args.steps} steps, one thread "
        f"({machine['cores']} cores, Python {machine['python']}): random actions, then the deterministic "
        "action of a 256 x 2 tanh-normal actor through TorchRL's `ProbabilisticActor` and through "
        "`deterministic_policy` (the same actions; what `evaluate` uses). "
        "`t actor/t lean`: time per step of the first over the second.",
        "",
        f"Command: `MUJOCO_GL=disable python benchmarks/env_speed.py --steps {args.steps}`",
        "",
        "| family | task | physics exported | random | TorchRL actor | deterministic_policy | t actor/t lean |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {r['family']} | {r['task']} | {'yes' if r['with_physics'] else 'n/a'} | {r['steps_per_s']:.0f} "
            f"| {r['actor_steps_per_s']:.0f} | {r['lean_steps_per_s']:.0f} "
            f"| {r['lean_steps_per_s'] / r['actor_steps_per_s']:.2f} |"
            for r in rows
        ),
    ]
    (RESULTS / "env_speed.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
