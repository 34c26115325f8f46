"""Process time of a shortened ``small`` ESR run: this tree against another commit, interleaved.

    MUJOCO_GL=disable python benchmarks/run_speed.py --baseline REF [--repeats 2] [--steps 1000]
        [--frames 4000] [--current KEY=VALUE ...] [--out benchmarks/results/local]

Both trees run the same command, ``recipes/esr_o2o.py env=reacher scale=small`` with the budgets cut to
``--steps`` offline updates and ``--frames`` online frames (an evaluation of 3 episodes at the end of
each phase and one half-way through fine-tuning), one thread, on the committed ``esr-small`` reacher
dataset (copied to a scratch folder). The baseline is a ``git worktree`` of ``REF``; each run is a fresh
process whose ``import torchrl_esr`` resolves to its own tree. Runs alternate (baseline, this tree, then
the other order), so load from other processes hits both alike. ``--current`` adds overrides to this
tree's runs only (``--current compile=true``: this tree compiled against the baseline as it ran).
Reported per run: the process's CPU time (user + system, from ``getrusage`` of the child) and the phase
wall times from its ``summary.json``; the table gives medians and the ratio baseline / this tree.
Results go to ``<out>/run_speed.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from torchrl_esr.runs.layout import RunLayout

ROOT = Path(__file__).resolve().parents[1]
DATASET = ROOT / "benchmarks" / "datasets" / "esr-small"
PAIR_DATASET = "reacher-top_left"


def run_command(steps: int, frames: int, run_dir: Path, dataset_root: Path, extra: Sequence[str] = ()) -> list[str]:
    """The recipe's command line for one shortened ``small`` run, with ``extra`` overrides."""
    return [
        sys.executable, "recipes/esr_o2o.py", "env=reacher", "scale=small", "seed=0", "threads=1", "progress=false",
        f"run_dir={run_dir}", f"dataset.root={dataset_root}",
        f"pretrain.steps={steps}", f"pretrain.eval_every={steps}", f"pretrain.checkpoint_every={steps}",
        f"pretrain.log_every={max(1, steps // 10)}", f"finetune.frames={frames}", f"finetune.eval_every={frames // 2}",
        *extra,
    ]  # fmt: skip


def timed_run(tree: Path, command: list[str], run_dir: Path) -> dict:
    """Run ``command`` in ``tree``; its CPU seconds, wall seconds and the phase times of its summary."""
    env = {**os.environ, "PYTHONPATH": str(tree), "MUJOCO_GL": "disable", "HYDRA_FULL_ERROR": "1"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode:
        raise RuntimeError(f"the run in {tree} failed ({done.returncode}):\n{done.stderr[-3000:]}")
    summary = json.loads(RunLayout(run_dir).summary_file.read_text())
    return {
        "cpu_seconds": (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime),
        "wall_seconds": wall,
        "offline_seconds": summary["offline"]["seconds"],
        "online_seconds": summary["online"]["seconds"],
        "offline_return": summary["offline"]["return"],
        "online_return": summary["online"]["return"],
    }


def measure(
    baseline: Path, current: Path, *, repeats: int, steps: int, frames: int, scratch: Path, extra: Sequence[str]
) -> dict:
    """Alternate the two trees ``repeats`` times each (``extra`` overrides for ``current``); every run's figures."""
    dataset_root = scratch / "datasets"
    shutil.copytree(DATASET / PAIR_DATASET, dataset_root / "esr-small" / PAIR_DATASET)
    shutil.copy(DATASET / "namespace_metadata.json", dataset_root / "esr-small")
    runs = {"baseline": [], "current": []}
    for r in range(repeats):
        order = (("baseline", baseline), ("current", current))
        for name, tree in order if r % 2 == 0 else order[::-1]:
            run_dir = scratch / f"{name}_{r}"
            command = run_command(steps, frames, run_dir, dataset_root, extra if name == "current" else ())
            runs[name].append(timed_run(tree, command, run_dir))
            print(f"{name} run {r}: {runs[name][-1]['cpu_seconds']:.0f} s of CPU", flush=True)
    return runs


def summarize(runs: dict) -> dict:
    """Medians per tree and the ratios baseline / current."""
    keys = ("cpu_seconds", "wall_seconds", "offline_seconds", "online_seconds")
    medians = {name: {k: statistics.median(r[k] for r in rows) for k in keys} for name, rows in runs.items()}
    ratios = {k: medians["baseline"][k] / medians["current"][k] for k in keys}
    return {"medians": medians, "ratios": ratios}


def markdown(report: dict) -> str:
    m, ratio = report["summary"]["medians"], report["summary"]["ratios"]
    lines = [
        f"A shortened `small` ESR run (reacher, {report['steps']} offline updates, {report['frames']} online frames, "
        f"1 thread), {report['repeats']} runs per tree, alternating; medians.",
        "",
        f"Command: `{report['command']}`; baseline `{report['baseline']}`, this tree `{report['current']}`"
        + (f" with `{' '.join(report['current_overrides'])}`." if report["current_overrides"] else "."),
        "",
        "| | CPU s (process) | wall s | offline phase s | online phase s |",
        "|---|---|---|---|---|",
    ]
    for name in ("baseline", "current"):
        lines.append(f"| {name} | " + " | ".join(f"{m[name][k]:.1f}" for k in ratio) + " |")
    lines.append("| **baseline / current** | " + " | ".join(f"**{ratio[k]:.2f}**" for k in ratio) + " |")
    return "\n".join(lines) + "\n"


def git_revision(tree: Path) -> str:
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tree, capture_output=True, text=True).stdout
    dirty = subprocess.run(["git", "status", "--porcelain"], cwd=tree, capture_output=True, text=True).stdout
    return head.strip() + ("+uncommitted" if dirty.strip() else "")


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", required=True, help="the commit to compare with (e.g. the main before a change)")
    parser.add_argument("--repeats", type=int, default=2, help="runs per tree (default 2)")
    parser.add_argument("--steps", type=int, default=1000, help="offline updates (default 1000)")
    parser.add_argument("--frames", type=int, default=4000, help="online frames, whole episodes (default 4000)")
    parser.add_argument("--current", nargs="*", default=[], metavar="KEY=VALUE", help="overrides for this tree only")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "local")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="run_speed_") as scratch:
        baseline = Path(scratch) / "baseline_tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(baseline), args.baseline], cwd=ROOT, check=True)
        try:
            runs = measure(
                baseline, ROOT, repeats=args.repeats, steps=args.steps, frames=args.frames, scratch=Path(scratch),
                extra=args.current,
            )  # fmt: skip
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(baseline)], cwd=ROOT, check=False)
    report = {
        "command": "python benchmarks/run_speed.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "baseline": args.baseline,
        "current": git_revision(ROOT),
        "repeats": args.repeats,
        "steps": args.steps,
        "frames": args.frames,
        "current_overrides": args.current,
        "runs": runs,
        "summary": summarize(runs),
    }
    text = markdown(report)
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "run_speed.json").write_text(json.dumps(report, indent=2) + "\n")
    (args.out / "run_speed.md").write_text(text)
    return report


if __name__ == "__main__":
    main()
