"""Evaluate a finished run's final agent again, on many episodes (see :mod:`torchrl_esr.train.reevaluate`).

    python recipes/evaluate_run.py runs/x                                  # 50 episodes of the online task
    python recipes/evaluate_run.py runs/x --episodes 200 --out /tmp/x.json
    python recipes/evaluate_run.py runs/x --phase offline                  # its pre-trained agent, on M_i
    python recipes/evaluate_run.py runs/x --episodes 5 --eval-seed 45000  # seed 0's last eval at 25000 frames
    python recipes/evaluate_run.py multirun/reward_gap --episodes 50      # every finished run of a sweep

Rebuilds the run's data normalisation, envs and agent from its config.yaml, loads the agent it
ended with (the online phase: its final checkpoint; the offline phase: its pretrained.pt) and
evaluates it on episodes seeded apart from all of the run's own evaluations (run seed +
10,000,000; ``--eval-seed`` chooses another: the run's evaluations were seeded seed + 10,000 +
step offline and seed + 20,000 + frames online). Prints one line and writes the result, each
episode's return included, as JSON to ``--out`` (default RUN_DIR/final_evaluation.json, offline
RUN_DIR/pretrained_evaluation.json: where ``archive_runs.py`` packs it and ``report.py`` reads it),
never over an existing file. Nothing else is written. A folder or file to fix stops it with its
message alone (exit status 2).

Given a folder that holds runs rather than being one (a sweep, or any folder of runs), it evaluates
each finished run under it that has no evaluation of that phase yet, into its own folder, one after
the other; a run it cannot evaluate is named with its message and skipped, and the exit status is
then 2.
"""

import argparse
import json
import sys
from pathlib import Path

from torchrl_esr.errors import ConfigError, DatasetError
from torchrl_esr.report.archive import finished_run_folders
from torchrl_esr.runs.layout import RunLayout
from torchrl_esr.train.reevaluate import PHASES, evaluate_run
from torchrl_esr.train.run import exit_on_user_error


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument(
        "run_dir", type=Path, help="the folder of a finished run (read only), or a folder of runs such as a sweep"
    )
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


def evaluate_one(run_dir: Path, out: Path, args: argparse.Namespace) -> None:
    """Evaluate the run in ``run_dir`` and write ``out``; ConfigError or DatasetError for a run or file to fix."""
    if out.exists():
        raise ConfigError(
            f"{out} exists already; it is never overwritten. Fix: give --out another path, or delete {out}."
        )
    print(f"evaluating the final {args.phase} agent of {run_dir} on {args.episodes} episodes", flush=True)
    result = evaluate_run(
        run_dir, episodes=args.episodes, phase=args.phase, eval_seed=args.eval_seed, threads=args.threads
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


def evaluate_folder(folder: Path, args: argparse.Namespace) -> None:
    """Evaluate every finished run under ``folder`` that has no evaluation of ``args.phase`` yet."""
    if args.out is not None:
        raise ConfigError(
            f"--out names one file, and {folder} holds several runs: each run's evaluation goes into its own "
            "folder. Fix: leave --out out, or give one run's folder."
        )
    runs = finished_run_folders(folder)
    if not runs:
        raise ConfigError(
            f"{folder} holds no finished run (no folder under it with a summary.json and a config.yaml). Fix: point "
            "it at a run that recipes/esr_o2o.py wrote, or at a sweep of them (multirun/<experiment>)."
        )
    todo = [run for run in runs if not RunLayout(run).evaluation_file(args.phase).exists()]
    print(f"{folder}: {len(runs)} finished runs, {len(runs) - len(todo)} evaluated already, {len(todo)} to evaluate")
    failed = []
    for run in todo:
        try:
            evaluate_one(run, RunLayout(run).evaluation_file(args.phase), args)
        except (ConfigError, DatasetError) as err:
            print(f"skipped {run}: {err}", file=sys.stderr, flush=True)
            failed.append(run)
    if failed:
        raise ConfigError(
            f"{len(failed)} of {len(todo)} runs could not be evaluated (named above): "
            + ", ".join(run.name for run in failed)
        )


@exit_on_user_error  # a folder or file to fix: its message alone, exit status 2
def main(argv=None) -> None:
    args = parse_args(argv)
    layout = RunLayout(args.run_dir)
    if args.run_dir.is_dir() and not layout.config_file.is_file():
        evaluate_folder(args.run_dir, args)
        return
    evaluate_one(args.run_dir, args.out or layout.evaluation_file(args.phase), args)  # packed with the run


if __name__ == "__main__":
    main()
