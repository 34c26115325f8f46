"""Env steps per second of each family of torchrl_esr.envs, one process: random actions and the
evaluation's deterministic actor through TorchRL's rollout, then the cost per env step of an
evaluation and of online collection, TorchRL's way (as before issue 32) against the project's.

    MUJOCO_GL=disable python benchmarks/env_speed.py [--steps 3000] [--episodes 5] [--out DIR]

Writes env_speed.json and env_speed.md to ``--out`` (default: outputs/benchmarks, which git
ignores; ``--out benchmarks/results`` rewrites the committed figures). Each family is
timed on one task through ``make_env`` (TorchRL wrapper and transforms included) with
``make_actor``'s actor, 256 x 2 (the paper's width), untrained:

- steps/s of ``env.rollout(steps, break_when_any_done=False)`` (episodes reset automatically)
  with random actions, TorchRL's ``ProbabilisticActor`` and ``deterministic_policy``;
- the simulator alone (the raw env inside the TorchRL wrapper, one fixed action), the floor
  of every figure below;
- evaluation, ``--episodes`` full episodes: TorchRL's ``env.rollout`` episode by episode on a
  fresh env (the evaluator before issue 32) against the run's evaluator from
  ``torchrl_esr.train.builders.evaluator`` (the episodes stepped together in envs built once;
  Meta-World, whose task is drawn at construction, one after the other on a fresh env);
- collection, ``--steps`` frames of the stochastic actor in batches of 500: a
  ``torchrl.collectors.Collector`` against ``LeanCollector`` (the same transitions), each built
  on a fresh env as one fine-tuning segment builds it.

Old and new are timed alternately, ``--repeats`` times each, and the fastest of each is kept:
the ratio is the figure to read on a loaded machine.
"""

import argparse
import importlib.util
import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_esr.envs import episode_length, make_env
from torchrl_esr.modules import deterministic_policy, make_actor
from torchrl_esr.train.builders import evaluator
from torchrl_esr.train.rollout import LeanCollector

# family -> (task timed, package it needs)
CASES = {
    "reacher": ("top_left", None),
    "walker": ("run", None),
    "quadruped": ("walk", None),
    "jaco": ("reach_top_left", None),
    "metaworld": ("drawer-open", "metaworld"),
    "antmaze": ("umaze", "gymnasium_robotics"),
}
LOCAL = Path(__file__).resolve().parents[1] / "outputs" / "benchmarks"
FRAMES_PER_BATCH = 500
EVALUATION_TARGET = 4.0  # issue 32: evaluation >= 4x cheaper per env step


class _Agent:
    def __init__(self, policy):
        self.policy = policy


def steps_per_second(env, actor, steps: int) -> dict[str, float]:
    """Steps/s of ``env.rollout``: random actions, TorchRL's deterministic actor, ``deterministic_policy``."""
    rates = {}
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for name, policy in {"random": None, "actor": actor, "lean": deterministic_policy(actor)}.items():
            env.rollout(1, policy)  # warm-up
            start = time.perf_counter()
            env.rollout(steps, policy, break_when_any_done=False)
            rates[name] = steps / (time.perf_counter() - start)
    return rates


def simulator_seconds_per_step(env, steps: int) -> float:
    """The simulator alone: the raw env under the TorchRL wrapper stepped with one fixed action."""
    raw = env.base_env._env
    action = env.base_env.read_action(env.action_spec.rand())
    raw.reset()
    start = time.perf_counter()
    for _ in range(steps):
        out = raw.step(action)  # a dm_env resets itself after its last step; a Gym env is reset here
        if not hasattr(out, "step_type") and (out[2] or out[3]):  # gymnasium: terminated or truncated
            raw.reset()
    return (time.perf_counter() - start) / steps


def torchrl_evaluation(make: Callable[[int], object], actor, episodes: int, max_steps: int, seed: int) -> None:
    """The evaluator before issue 32: a fresh env, TorchRL's rollout episode by episode."""
    env = make(seed)
    policy = deterministic_policy(actor)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes):
            env.rollout(max_steps, policy, break_when_any_done=True)
    env.close()


def torchrl_collection(env, actor, frames: int) -> None:
    """One fine-tuning segment before issue 32: a fresh TorchRL ``Collector`` over ``frames``."""
    collector = Collector(
        env, actor, frames_per_batch=FRAMES_PER_BATCH, total_frames=frames, auto_register_policy_transforms=False
    )
    for _ in collector:
        pass
    collector.shutdown()


def lean_collection(env, actor, frames: int) -> None:
    """One fine-tuning segment now: a ``LeanCollector`` over ``frames``."""
    collector = LeanCollector(env, actor, FRAMES_PER_BATCH)
    for _ in range(-(-frames // FRAMES_PER_BATCH)):
        collector.next_batch(random=False)
    collector.close()


def fastest(runs: dict[str, Callable[[], None]], repeats: int) -> dict[str, float]:
    """Seconds of each run, the fastest of ``repeats``, the runs alternating."""
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(repeats):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            best[name] = min(best[name], time.perf_counter() - start)
    return best


def time_family(family: str, task: str, args) -> dict:
    """All the figures of one family (see the module docstring)."""
    with_physics = family in ("reacher", "walker", "quadruped", "jaco")

    def make(seed: int):
        return make_env(family, task, seed=seed, with_physics=with_physics)

    env = make(0)
    actor = make_actor(env.observation_spec["observation"].shape[-1], env.action_spec)
    rates = steps_per_second(env, actor, args.steps)
    simulator = simulator_seconds_per_step(env, args.steps)
    env.close()

    length = episode_length(family, task)
    run_evaluator = evaluator(make, episodes=args.episodes, max_steps=length, seed=0, reseedable=family != "metaworld")
    agent = _Agent(actor)
    run_evaluator(agent, 0)  # builds the envs, as a run's first evaluation does
    evaluation = fastest(
        {
            "old": lambda: torchrl_evaluation(make, actor, args.episodes, length, seed=1),
            "new": lambda: run_evaluator(agent, 1),
        },
        args.repeats,
    )
    eval_steps = args.episodes * length
    collection = fastest(
        {
            "old": lambda: torchrl_collection(make(2), actor, args.steps),
            "new": lambda: lean_collection(make(2), actor, args.steps),
        },
        args.repeats,
    )
    frames = -(-args.steps // FRAMES_PER_BATCH) * FRAMES_PER_BATCH
    return {
        "family": family,
        "task": task,
        "with_physics": with_physics,
        "steps_per_s": round(rates["random"], 1),
        "actor_steps_per_s": round(rates["actor"], 1),
        "lean_steps_per_s": round(rates["lean"], 1),
        "simulator_ms_per_step": round(1e3 * simulator, 4),
        "eval_steps": eval_steps,
        "eval_old_ms_per_step": round(1e3 * evaluation["old"] / eval_steps, 4),
        "eval_new_ms_per_step": round(1e3 * evaluation["new"] / eval_steps, 4),
        "eval_speedup": round(evaluation["old"] / evaluation["new"], 2),
        "collect_frames": frames,
        "collect_old_ms_per_step": round(1e3 * collection["old"] / frames, 4),
        "collect_new_ms_per_step": round(1e3 * collection["new"] / frames, 4),
        "collect_speedup": round(collection["old"] / collection["new"], 2),
    }


def write(out: Path, args, machine: dict, rows: list[dict]) -> None:
    """``env_speed.json`` (with the ``targets`` list) and ``env_speed.md`` under ``out``."""
    targets = [
        {
            "env": r["family"],
            "name": "evaluation: old time / new time per env step",
            "value": r["eval_speedup"],
            "threshold": EVALUATION_TARGET,
            "met": r["eval_speedup"] >= EVALUATION_TARGET,
        }
        for r in rows
    ]
    settings = {"steps": args.steps, "episodes": args.episodes, "repeats": args.repeats}
    out.mkdir(parents=True, exist_ok=True)
    (out / "env_speed.json").write_text(
        json.dumps({**settings, "machine": machine, "results": rows, "targets": targets}, indent=2) + "\n"
    )
    command = (
        f"MUJOCO_GL=disable python benchmarks/env_speed.py --steps {args.steps} --episodes {args.episodes} "
        f"--repeats {args.repeats} --out {args.out}"
    )
    lines = [
        f"Env speed through `make_env`, one thread ({machine['cores']} cores, Python {machine['python']}), "
        "a 256 x 2 tanh-normal actor, untrained.",
        "",
        f"Command: `{command}`",
        "",
        f"Steps/s of `env.rollout`, {args.steps} steps: random actions, then the deterministic action through "
        "TorchRL's `ProbabilisticActor` and through `deterministic_policy` (the same actions).",
        "",
        "| family | task | physics exported | random | TorchRL actor | deterministic_policy | t actor/t lean |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {r['family']} | {r['task']} | {'yes' if r['with_physics'] else 'n/a'} | {r['steps_per_s']:.0f} "
            f"| {r['actor_steps_per_s']:.0f} | {r['lean_steps_per_s']:.0f} "
            f"| {r['lean_steps_per_s'] / r['actor_steps_per_s']:.2f} |"
            for r in rows
        ),
        "",
        f"Milliseconds per env step (fastest of {args.repeats}, old and new alternating). Simulator alone: "
        f"the raw simulator under the TorchRL wrapper with a fixed action (the floor). Evaluation: "
        f"{args.episodes} full episodes, TorchRL's `env.rollout` episode by episode on a fresh env (old) against "
        "`builders.evaluator` (new: the episodes stepped together, one policy call per step, envs built once; "
        f"Meta-World one after the other on a fresh env). Collection: {args.steps} frames of the stochastic "
        f"actor in batches of {FRAMES_PER_BATCH} on a fresh env, `torchrl.collectors.Collector` (old) against "
        "`LeanCollector` (new, the same transitions).",
        "",
        "| family | simulator alone | eval old | eval new | old/new | target | collect old | collect new | old/new |",
        "|---|---|---|---|---|---|---|---|---|",
        *(
            f"| {r['family']} | {r['simulator_ms_per_step']:.3f} | {r['eval_old_ms_per_step']:.3f} "
            f"| {r['eval_new_ms_per_step']:.3f} "
            f"| {r['eval_speedup']:.2f} | {'met' if t['met'] else 'not met'} (>= {EVALUATION_TARGET:g}) "
            f"| {r['collect_old_ms_per_step']:.3f} | {r['collect_new_ms_per_step']:.3f} | {r['collect_speedup']:.2f} |"
            for r, t in zip(rows, targets)
        ),
    ]
    (out / "env_speed.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    """Times every family and writes the JSON and Markdown results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="env steps timed per policy and collected (3000)")
    parser.add_argument("--episodes", type=int, default=5, help="episodes per evaluation (5, the small scale's)")
    parser.add_argument("--repeats", type=int, default=2, help="timings of old and new, the fastest kept (2)")
    parser.add_argument("--families", nargs="+", choices=list(CASES), default=list(CASES), help="(all)")
    parser.add_argument("--out", type=Path, default=LOCAL, help=f"where the results go ({LOCAL})")
    args = parser.parse_args()
    for flag in ("steps", "episodes", "repeats"):
        if getattr(args, flag) < 1:
            parser.error(f"--{flag} {getattr(args, flag)}: 1 or more.")
    torch.set_num_threads(1)
    print(f"writing {args.out / 'env_speed.json'} and {args.out / 'env_speed.md'}")
    rows = []
    for family in args.families:
        task, package = CASES[family]
        if package is not None and importlib.util.find_spec(package) is None:
            print(f"{family}: skipped ({package} not installed)")
            continue
        row = time_family(family, task, args)
        rows.append(row)
        print(
            f"{family:10s} {task:15s} {row['steps_per_s']:6.0f} random, {row['actor_steps_per_s']:6.0f} TorchRL actor, "
            f"{row['lean_steps_per_s']:6.0f} deterministic_policy steps/s; ms/step: simulator "
            f"{row['simulator_ms_per_step']:.3f}, evaluation "
            f"{row['eval_old_ms_per_step']:.3f} -> {row['eval_new_ms_per_step']:.3f} ({row['eval_speedup']:.2f}x), "
            f"collection {row['collect_old_ms_per_step']:.3f} -> {row['collect_new_ms_per_step']:.3f} "
            f"({row['collect_speedup']:.2f}x)",
            flush=True,
        )
    machine = {
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
    }
    write(args.out, args, machine, rows)


if __name__ == "__main__":
    main()
