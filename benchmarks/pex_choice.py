"""Which policy a finished ``esr_pex*`` run's policy set acts with on M_j, and what its Q heads say of each.

    MUJOCO_GL=disable python benchmarks/pex_choice.py multirun/expansion_screen_reacher --episodes 3
    MUJOCO_GL=disable python benchmarks/pex_choice.py RUN_DIR [RUN_DIR ...] --out /tmp/pex_choice.jsonl
    MUJOCO_GL=disable python benchmarks/pex_choice.py RUN_DIR --at switch     # the agent right after the switch

For each finished run with ``algo.policy_expansion`` (a folder of runs stands for every such run under
it), the agent is rebuilt from the run's ``config.yaml`` as ``recipes/esr_o2o.py`` builds it (the
dataset's normalisation, ``make_agent``, ``start_finetuning()``), its final checkpoint's modules are
loaded (``--at switch``: its ``pretrained.pt``, then the switch, with pi_1 freshly drawn), and
``--episodes`` episodes of the online task M_j are rolled out (seeded as ``recipes/evaluate_run.py``
seeds them, the run seed + 10,000,000) by four policies, each episode from the same start in all four:

- ``set``: the policy set as evaluated (both policies' modes, the argmax of the choice);
- ``set_explore``: the policy set as it collects (a_0 ~ pi_0, a_1 ~ pi_1, w ~ softmax);
- ``pi0`` / ``pi1``: the mode of pi_0 (the frozen pre-trained actor) or of pi_1 alone.

At every step both policies' actions are valued as the choice values them (``expansion_value``: the
minimum over the Q heads on psi, docs/method.md section 2.11), whichever policy acts. Reported per
policy: the return on M_j, the fraction of steps where pi_1 would be chosen (``pi1_frac``), the mean
``p(pi_1)``, the mean V(s, a_0) and V(s, a_1), the mean distance ``|a_1 - a_0|`` (``action_gap``), and
the mean discounted return-to-go of M_j's reward from the first half of each episode (``mc``,
comparable to the acting policy's V; the heads' targets also hold the entropy bonus). Prints one line
per run and policy; ``--out`` writes them as JSON lines. Reads the runs only.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

import torch
import yaml
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_esr.objectives.pex import expand_choice, expansion_choice
from torchrl_esr.runs.checkpoint import latest_checkpoint, load_checkpoint, read_progress
from torchrl_esr.runs.layout import RunLayout
from torchrl_esr.train.reevaluate import REEVALUATION_SEED_OFFSET

POLICIES = ("set", "set_explore", "pi0", "pi1")


def policy_expansion_runs(paths: list[Path]) -> list[Path]:
    """The finished runs among ``paths`` and under those that are folders of runs, with ``algo.policy_expansion``."""
    runs = []
    for path in paths:
        for config_file in sorted(
            [path / "config.yaml"] if (path / "config.yaml").is_file() else path.glob("*/config.yaml")
        ):
            config = yaml.safe_load(config_file.read_text())
            if (config_file.parent / "summary.json").is_file() and config["algo"].get("policy_expansion"):
                runs.append(config_file.parent)
    return runs


def run_agent(run_dir: Path, at: str):
    """The run's agent rebuilt from ``config.yaml`` as it stood ``at`` its ``"final"`` checkpoint (the run's
    end) or right after the ``"switch"`` (its ``pretrained.pt``, then ``start_finetuning()``: pi_1 and any
    re-initialised heads freshly drawn, not the run's own draw). Returns ``(agent, pair, dataset, settings)``."""
    from torchrl_esr.config import run_settings
    from torchrl_esr.train.builders import make_agent, offline_dataset
    from torchrl_esr.train.run import pretrained_io, run_dataset
    from torchrl_esr.train.seeding import seed_everything
    from torchrl_esr.train.task_checks import check_task

    layout = RunLayout(run_dir)
    config = yaml.safe_load(layout.config_file.read_text())
    settings = run_settings(config)
    pair = check_task(settings)
    data_settings = dataclasses.replace(settings.dataset, collect_if_missing=False)
    dataset = run_dataset(offline_dataset(data_settings, pair, progress=False), settings)
    seed_everything(settings.seed)
    agent = make_agent(settings.algo, settings.network, pair)
    if at == "switch":
        pretrained_io(agent, dataset, config).load(layout.pretrained_file)
        agent.start_finetuning()
        return agent, pair, dataset, settings
    last = latest_checkpoint(layout.path)
    progress = read_progress(last)
    if progress["phase"] != "done" or progress["online_frames"] != settings.finetune.frames:
        raise ValueError(f"{last} is not {run_dir}'s end ({progress}); finish the run first.")
    agent.start_finetuning()  # the fine-tuning modules an online checkpoint holds
    load_checkpoint(last, {"modules": agent.state_modules()}, restore_rng=False, verify=False)  # verified above
    return agent, pair, dataset, settings


@torch.no_grad()
def rollout(agent, env, policy: str, max_steps: int) -> dict[str, torch.Tensor]:
    """One episode of ``policy`` (one of :data:`POLICIES`) from ``env``'s reset: per step ``[T]`` the reward,
    V(s, a_0), V(s, a_1), p(pi_1), the choice w (1: pi_1) the set makes between the two and ``|a_1 - a_0|``."""
    loss = agent.loss
    explore = policy == "set_explore"
    td = env.reset()
    steps = []
    with set_exploration_type(ExplorationType.RANDOM if explore else ExplorationType.DETERMINISTIC):
        for _ in range(max_steps):
            state = td.select(*agent.policy.in_keys).unsqueeze(0)  # [1]
            action_0 = loss.offline_actor(state.clone())[loss.tensor_keys.action]  # [1, A]
            action_1 = loss.actor_network(state.clone())[loss.tensor_keys.action]
            values = torch.stack([loss.expansion_value(state, action_0), loss.expansion_value(state, action_1)], -1)
            probs, choice = expansion_choice(values, loss.inv_temperature, sample=explore)  # [1, 2], [1]
            if policy == "set":  # the run's own acting policy picks the same action
                acted = agent.policy(state.clone())[loss.tensor_keys.action]
                torch.testing.assert_close(acted, expand_choice(choice, action_0, action_1))
            action = {"pi0": action_0, "pi1": action_1}.get(policy, expand_choice(choice, action_0, action_1))
            td = env.step(td.set("action", action[0]))
            gap = (action_1 - action_0).norm(dim=-1)  # [1]
            steps.append(torch.cat([td["next", "reward"].reshape(1), values[0], probs[0, 1:], choice.float(), gap]))
            done = td["next", "done"].item()
            td = td["next"]
            if done:
                break
    reward, value_0, value_1, prob_1, chosen, gap = torch.stack(steps).T  # [T] each
    return {"reward": reward, "value_0": value_0, "value_1": value_1, "prob_1": prob_1, "chosen": chosen, "gap": gap}


def discounted_to_go(reward: torch.Tensor, gamma: float) -> torch.Tensor:
    """``G_t = sum_k gamma^k r_{t+k}`` within the episode, ``[T]``."""
    returns, running = torch.empty_like(reward), 0.0
    for t in range(reward.numel() - 1, -1, -1):
        running = reward[t] + gamma * running
        returns[t] = running
    return returns


def summarise(episodes: list[dict[str, torch.Tensor]], policy: str, gamma: float) -> dict:
    """The per-policy figures over ``episodes``."""
    cat = {key: torch.cat([episode[key] for episode in episodes]) for key in episodes[0]}
    acted_value = [
        {"pi0": e["value_0"], "pi1": e["value_1"]}.get(policy, torch.where(e["chosen"] > 0, e["value_1"], e["value_0"]))
        for e in episodes
    ]
    half = [slice(0, e["reward"].numel() // 2) for e in episodes]
    return {
        "return": sum(e["reward"].sum().item() for e in episodes) / len(episodes),
        "returns": [round(e["reward"].sum().item(), 1) for e in episodes],
        "pi1_frac": cat["chosen"].mean().item(),
        "p_pi1": cat["prob_1"].mean().item(),
        "v0": cat["value_0"].mean().item(),
        "v1": cat["value_1"].mean().item(),
        "action_gap": cat["gap"].mean().item(),
        "v_acted": torch.cat([v[h] for v, h in zip(acted_value, half)]).mean().item(),
        "mc": torch.cat([discounted_to_go(e["reward"], gamma)[h] for e, h in zip(episodes, half)]).mean().item(),
    }


def diagnose(run_dir: Path, episodes: int, at: str) -> list[dict]:
    """One record per policy of :data:`POLICIES` for the run in ``run_dir``'s agent ``at`` (:func:`run_agent`)."""
    from torchrl_esr.train.builders import env_factory

    agent, pair, dataset, settings = run_agent(run_dir, at)
    make = env_factory(pair, pair.online_task, dataset)
    seed = settings.seed + REEVALUATION_SEED_OFFSET
    records = []
    for policy in POLICIES:
        env = make(seed)  # the same starts for every policy
        rolled = [rollout(agent, env, policy, pair.episode_length) for _ in range(episodes)]
        env.close()
        records.append(
            {
                "run": run_dir.name,
                "at": at,
                "algo": settings.algo.name,
                "env": pair.name,
                "seed": settings.seed,
                "policy": policy,
                **summarise(rolled, policy, settings.algo.gamma),
            }
        )
    return records


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("paths", type=Path, nargs="+", help="finished runs, or folders of runs (read only)")
    parser.add_argument("--episodes", type=int, default=3, help="episodes per policy (default 3)")
    parser.add_argument("--at", choices=("final", "switch"), default="final",
                        help="the agent the run ended with (default), or the one right after its switch")  # fmt: skip
    parser.add_argument("--out", type=Path, default=None, help="a JSON-lines file to write the records to")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    runs = policy_expansion_runs(args.paths)
    if not runs:
        print(f"no finished run with algo.policy_expansion under {[str(p) for p in args.paths]}", file=sys.stderr)
        return 2
    records = (record for run_dir in runs for record in diagnose(run_dir, args.episodes, args.at))
    with open(args.out or os.devnull, "x" if args.out else "w") as out:
        for record in records:
            print(describe(record), flush=True)
            out.write(json.dumps(record) + "\n")
            out.flush()
    return 0


def describe(record: dict) -> str:
    """One printed line of a record."""
    return (
        f"{record['at']:6s} {record['algo']:15s} {record['env']:14s} {record['policy']:11s} "
        f"return {record['return']:6.1f} pi1_frac {record['pi1_frac']:.2f} p_pi1 {record['p_pi1']:.2f} "
        f"V0 {record['v0']:6.2f} V1 {record['v1']:6.2f} gap {record['action_gap']:.2f} "
        f"V_acted {record['v_acted']:6.2f} mc {record['mc']:6.2f}"
    )


if __name__ == "__main__":
    sys.exit(main())
