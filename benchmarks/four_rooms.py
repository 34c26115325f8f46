"""The four-room example of the paper (Sec. 4, Figures 1-2): tabular IQL vs tabular SR.

Per seed: log an offline dataset for goal A, pre-train tabular IQL and tabular SR on it, then
fine-tune each online with the goal moved to B and count the online steps until its greedy
policy is optimal for B from the start (``torchrl_esr.gridworld.experiment`` has the protocol,
``torchrl_esr.gridworld.four_rooms`` the map). Runs that are not optimal within the budget are
counted at the budget, so their statistics are lower bounds, and the table says how many.

Writes ``four_rooms.{json,md,png}`` under ``--out``. The figure shows seed 0 after pre-training
(goal A) and after ``--figure-steps`` online steps (goal B), for both methods.

    python benchmarks/four_rooms.py            # 10 seeds, well under a minute on 1 CPU core
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import scipy.stats

from torchrl_esr.gridworld.agents import TabularIQL, TabularSR
from torchrl_esr.gridworld.experiment import finetune, pretrain
from torchrl_esr.gridworld.four_rooms import (
    GOAL_A,
    GOAL_B,
    FourRooms,
    Transitions,
    collect_dataset,
    greedy_policy_is_optimal,
)
from torchrl_esr.gridworld.plot import draw_map, draw_policy, draw_values


@dataclass(frozen=True)
class Settings:
    """Every number the benchmark uses (written to the JSON next to the results)."""

    gamma: float = 0.99
    lr: float = 0.5
    expectile: float = 0.9
    reward_lr: float = 1.0
    dataset_episodes: int = 100
    behaviour_epsilon: float = 0.5
    start_probability: float = 0.5
    max_episode_steps: int = 100
    offline_iterations: int = 150
    online_epsilon: float = 0.1
    batch_size: int = 32
    online_budget: int = 5000


def make_agents(s: Settings, n_states: int, n_actions: int) -> dict[str, TabularIQL | TabularSR]:
    """Fresh IQL and SR agents."""
    return {
        "IQL": TabularIQL(n_states, n_actions, gamma=s.gamma, expectile=s.expectile, lr=s.lr),
        "SR": TabularSR(n_states, n_actions, gamma=s.gamma, lr=s.lr, reward_lr=s.reward_lr),
    }


def run_seed(s: Settings, seed: int, online_steps: int | None = None) -> dict:
    """Pre-train and fine-tune both agents for one seed.

    Args:
        s: settings.
        seed: seeds the dataset (``seed``) and the online interaction (``10_000 + seed``).
        online_steps: None stops each agent when its greedy policy is optimal (the table);
            a number runs exactly that many online steps (the figure).
    """
    env_a = FourRooms(GOAL_A, max_episode_steps=s.max_episode_steps)
    env_b = FourRooms(GOAL_B, max_episode_steps=s.max_episode_steps)
    data: Transitions = collect_dataset(
        env_a, s.dataset_episodes, s.behaviour_epsilon, np.random.default_rng(seed), s.start_probability
    )
    out = {"dataset_transitions": len(data)}
    for name, agent in make_agents(s, env_a.n_states, env_a.n_actions).items():
        pretrain(agent, data, s.offline_iterations)
        q_offline = agent.q_values().copy()
        result = finetune(
            agent,
            env_b,
            np.random.default_rng(10_000 + seed),
            max_steps=online_steps or s.online_budget,
            epsilon=s.online_epsilon,
            batch_size=s.batch_size,
            stop_when_optimal=online_steps is None,
        )
        out[name] = {
            "offline_optimal_for_A": greedy_policy_is_optimal(env_a, q_offline),
            "steps_to_optimal": result.steps_to_optimal,
            "q_offline": q_offline,
            "q_online": agent.q_values().copy(),
        }
    return out


def summarise(steps: list[int | None], budget: int) -> dict:
    """Mean, std and Student-t 95% CI of steps-to-optimal, censored runs counted at ``budget``."""
    x = np.array([budget if v is None else v for v in steps], dtype=float)  # [seeds]
    half = scipy.stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return {
        "mean": x.mean(),
        "std": x.std(ddof=1),
        "ci95": [x.mean() - half, x.mean() + half],
        "median": float(np.median(x)),
        "censored": sum(v is None for v in steps),
        "per_seed": steps,
    }


def markdown(summary: dict, s: Settings, seeds: int, ratio: float, wall_s: float) -> str:
    """The results table as Markdown."""
    lines = [
        f"# Four rooms: online steps until the greedy policy is optimal for goal B ({seeds} seeds)",
        "",
        "| method | optimal for A after pre-training | mean | std | 95% CI | median "
        f"| not optimal within {s.online_budget} |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, row in summary.items():
        lo, hi = row["ci95"]
        lines.append(
            f"| {name} | {row['offline_optimal_for_A']}/{seeds} | {row['mean']:.0f} "
            f"| {row['std']:.0f} | [{lo:.0f}, {hi:.0f}] | {row['median']:.0f} "
            f"| {row['censored']}/{seeds} |"
        )
    lines += [
        "",
        f"Ratio of means IQL / SR: **{ratio:.2f}** (> 1 means SR reaches the optimal policy "
        "for B in fewer online steps).",
        "Runs not optimal within the budget are counted at the budget, so means are lower "
        "bounds when that column is not 0.",
        "",
        "Why the two differ: SR keeps the reward in its own table w, regressed from observed "
        "rewards (step size 1), so its first online visit to the old goal A with reward 0 sets "
        "w[A] = 0 and all of its A-driven values vanish at once; it then explores (all-equal "
        "Q) until it meets B and re-propagates by TD on M. IQL's Q holds the old reward in "
        "every entry, which TD must unlearn pair by pair (a factor of about gamma per update "
        "along the old route), so its greedy policy keeps returning to A's room; and its "
        "tau = 0.9 expectile values on a mixed online buffer can rank a detour above the "
        "shortest route. Both learn from online data only, with the same step size, batch "
        "and exploration.",
        "",
        "Per seed (None = not optimal within the budget): "
        + "; ".join(f"{name} {row['per_seed']}" for name, row in summary.items())
        + ".",
        f"Settings: {json.dumps(s.__dict__)}. Wall time {wall_s:.1f} s.",
        "",
    ]
    return "\n".join(lines)


def figure(s: Settings, online_steps: int, path: Path) -> None:
    """2 x 5 panel for seed 0: map, IQL values/policy, SR values/policy; before and after the switch."""
    env_a, env_b = FourRooms(GOAL_A), FourRooms(GOAL_B)
    run = run_seed(s, seed=0, online_steps=online_steps)
    fig, axes = plt.subplots(2, 5, figsize=(15, 6.4))
    rows = (
        ("q_offline", env_a, None, "offline, goal A"),
        ("q_online", env_b, env_a.goal_state, f"after {online_steps} online steps, goal B"),
    )
    for ax_row, (key, env, old_goal, when) in zip(axes, rows):
        draw_map(ax_row[0], env, f"task: {when}", old_goal)
        for i, name in enumerate(("IQL", "SR")):
            q = run[name][key]
            image = draw_values(ax_row[1 + 2 * i], env, q, f"{name} max_a Q", old_goal)
            fig.colorbar(image, ax=ax_row[1 + 2 * i], fraction=0.046, pad=0.03)
            optimal = "optimal" if greedy_policy_is_optimal(env, q) else "not optimal"
            draw_policy(ax_row[2 + 2 * i], env, q, f"{name} greedy policy ({optimal})", old_goal)
    fig.suptitle(
        "Four rooms (seed 0): S start, G goal; top: pre-trained on A; "
        "bottom: fine-tuned online with the goal moved to B"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    """Run the benchmark and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument(
        "--budget", type=int, default=Settings.online_budget, help="online steps before a run counts as not optimal"
    )
    parser.add_argument(
        "--figure-steps", type=int, default=1500, help="online steps shown in the bottom row of the figure"
    )
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = parser.parse_args()
    if args.seeds < 2:
        parser.error("--seeds must be >= 2 for a standard deviation and a confidence interval.")
    if args.budget < 1 or args.figure_steps < 1:
        parser.error("--budget and --figure-steps must be 1 or more online steps.")
    s = Settings(online_budget=args.budget)
    start = time.perf_counter()
    runs = [run_seed(s, seed) for seed in range(args.seeds)]
    summary = {}
    for name in ("IQL", "SR"):
        summary[name] = summarise([r[name]["steps_to_optimal"] for r in runs], s.online_budget)
        summary[name]["offline_optimal_for_A"] = sum(r[name]["offline_optimal_for_A"] for r in runs)
    ratio = summary["IQL"]["mean"] / summary["SR"]["mean"]
    args.out.mkdir(parents=True, exist_ok=True)
    figure(s, args.figure_steps, args.out / "four_rooms.png")
    wall_s = time.perf_counter() - start
    table = markdown(summary, s, args.seeds, ratio, wall_s)
    print(table)
    (args.out / "four_rooms.md").write_text(table)
    payload = {
        "settings": s.__dict__,
        "seeds": args.seeds,
        "figure_steps": args.figure_steps,
        "ratio_iql_over_sr": ratio,
        "wall_s": wall_s,
        "methods": summary,
        "dataset_transitions": [r["dataset_transitions"] for r in runs],
    }
    (args.out / "four_rooms.json").write_text(json.dumps(payload, indent=2, default=float) + "\n")


if __name__ == "__main__":
    main()
