"""Evaluate a finished run's final agent again, on many episodes (see :mod:`torchrl_esr.train.reevaluate`).

    python recipes/evaluate_run.py runs/x                                  # 50 episodes of the online task
    python recipes/evaluate_run.py runs/x --episodes 200 --out /tmp/x.json
    python recipes/evaluate_run.py runs/x --phase offline                  # its pre-trained agent, on M_i
    python recipes/evaluate_run.py runs/x --episodes 5 --eval-seed 45000  # seed 0's last eval at 25000 frames

Rebuilds the run's data normalisation, envs and agent from its config.yaml, loads the agent it
ended with (the online phase: its final checkpoint; the offline phase: its pretrained.pt) and
evaluates it on episodes seeded apart from all of the run's own evaluations (run seed +
10,000,000; ``--eval-seed`` chooses another: the run's evaluations were seeded seed + 10,000 +
step offline and seed + 20,000 + frames online). Prints one line and writes the result, each
episode's return included, as JSON to ``--out`` (default RUN_DIR/final_evaluation.json, offline
RUN_DIR/pretrained_evaluation.json: where ``archive_runs.py`` packs it and ``report.py`` reads it),
never over an existing file. Nothing else is written. A folder or file to fix stops it with its
message alone (exit status 2).
"""

import argparse
import json
from pathlib import Path

from torchrl_esr.errors import ConfigError
from torchrl_esr.runs.layout import RunLayout
from torchrl_esr.train.reevaluate import PHASES, evaluate_run
from torchrl_esr.train.run import exit_on_user_error


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("run_dir", type=Path, help="the folder of a finished run (read only)")
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes (default 50)")
    parser.add_argument("--phase", choices=PHASES, default="online", help="online: the final agent, on M_j; "
                        "offline: the pre-trained one (pretrained.pt), on M_i")  # fmt: skip
    parser.add_argument("--eval-seed", type=int, default=None,
                        help="the episodes' seed (default: the run seed + 10,000,000)")  # fmt: skip
    parser.add_argument("--threads", type=int, default=1, help="intra-op threads (default 1)")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="the JSON file to write (default RUN_DIR/final_evaluation.json; offline: pretrained_evaluation.json)",
    )
    return parser.parse_args(argv)


@exit_on_user_error  # a folder or file to fix: its message alone, exit status 2
def main(argv=None) -> None:
    args = parse_args(argv)
    out = args.out or RunLayout(args.run_dir).evaluation_file(args.phase)  # packed with the run (archive_runs.py)
    if out.exists():
        raise ConfigError(
            f"{out} exists already; it is never overwritten. Fix: give --out another path, or delete {out}."
        )

    print(f"evaluating the final {args.phase} agent of {args.run_dir} on {args.episodes} episodes", flush=True)
    result = evaluate_run(
        args.run_dir, episodes=args.episodes, phase=args.phase, eval_seed=args.eval_seed, threads=args.threads
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "x") as file:  # "x": refused, not overwritten, should the file have appeared meanwhile
        file.write(json.dumps(result, indent=2) + "\n")
    logged = f"{result['logged_return']:.2f}" if result["logged_return"] is not None else "none"
    print(
        f"{result['phase']} {result['task']}: return {result['return']:.2f} (std {result['return_std']:.2f}) over "
        f"{result['episodes']} episodes of seed {result['eval_seed']}; the run's last evaluation: {logged} over "
        f"{result['logged_episodes']} -> {out}"
    )


if __name__ == "__main__":
    main()
