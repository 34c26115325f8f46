"""A short paper-size walker run of the recipe on CUDA and the same, shorter, on the CPU: updates/s per phase.

    MUJOCO_GL=disable python benchmarks/walker_device_run.py [--steps 5000] [--frames 4000]
        [--cpu-steps 200] [--cpu-frames 1000] [--out benchmarks/results/gpu]

``recipes/esr_o2o.py env=walker_run_jump`` on the committed ``esr-medium`` walker dataset (copied to a
scratch folder), with the paper's networks (n=10, 256 wide) and update-to-data ratio 1, ``compile=true``;
``--steps`` offline updates and ``--frames`` online frames on ``device=cuda``, ``--cpu-steps`` and
``--cpu-frames`` on ``device=cpu`` (one paper-size update costs about 0.1 s there). Reported per run: each
phase's seconds and updates (or frames) per second from its ``summary.json``, its evaluations' returns, and
the whole process's wall time. The first updates of the two devices on the same batches are compared by
``benchmarks/device_compare.py``. Needs CUDA; writes ``<out>/walker_device_run.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DATASET = ROOT / "benchmarks" / "datasets" / "esr-medium"
RESULTS = ROOT / "benchmarks" / "results" / "gpu"
PAPER_NETWORKS = [
    "network.num_members=10",
    "network.sf_cells=[256,256]",
    "network.head_cells=[256]",
    "network.actor_cells=[256,256]",
    "network.critic_cells=[256,256]",
]


def command(device: str, steps: int, frames: int, run_dir: Path, dataset_root: Path) -> list[str]:
    """The recipe's command line of one short run on ``device``."""
    return [
        sys.executable, str(ROOT / "recipes" / "esr_o2o.py"), "env=walker_run_jump", "scale=medium", *PAPER_NETWORKS,
        f"device={device}", "compile=true", "progress=false", f"run_dir={run_dir}", f"dataset.root={dataset_root}",
        f"pretrain.steps={steps}", f"pretrain.eval_every={steps}", f"pretrain.log_every={min(100, steps)}",
        f"pretrain.checkpoint_every={steps}", f"finetune.frames={frames}", f"finetune.eval_every={frames}",
        "finetune.frames_per_batch=500", "finetune.utd_ratio=1", "eval.episodes=2",
    ]  # fmt: skip


def run(device: str, steps: int, frames: int, scratch: Path) -> dict:
    run_dir = scratch / f"run-{device}"
    started = time.perf_counter()
    result = subprocess.run(
        command(device, steps, frames, run_dir, scratch / "datasets"),
        env={**os.environ, "MUJOCO_GL": "disable", "RL_WARNINGS": "False"},
        capture_output=True,
        text=True,
    )
    if result.returncode:
        sys.exit(f"the {device} run failed (exit {result.returncode}):\n{result.stderr[-3000:]}")
    summary = json.loads((run_dir / "summary.json").read_text())
    offline, online = summary["offline"], summary["online"]
    return {
        "device": device,
        "wall_seconds": time.perf_counter() - started,
        "offline_steps": offline["gradient_steps"],
        "offline_seconds": offline["seconds"],
        "offline_updates_per_s": offline["gradient_steps"] / offline["seconds"],
        "online_frames": online["frames"],
        "online_seconds": online["seconds"],
        "online_frames_per_s": online["frames"] / online["seconds"],
        "offline_return": offline["return"],
        "online_return": online["return"],
    }


def markdown(report: dict) -> str:
    lines = [
        f"Short walker runs of the recipe, paper networks, compile=true, {report['gpu']}; each phase's time includes "
        "its compile and evaluations (2 episodes at each phase's end).",
        "",
        "| device | offline updates | updates/s | online frames | frames/s (1 update each) | process wall s |",
        "|---|---|---|---|---|---|",
    ]
    for r in report["runs"]:
        lines.append(
            f"| {r['device']} | {r['offline_steps']} | {r['offline_updates_per_s']:.1f} | {r['online_frames']} "
            f"| {r['online_frames_per_s']:.1f} | {r['wall_seconds']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="offline updates on CUDA")
    parser.add_argument("--frames", type=int, default=4000, help="online frames on CUDA")
    parser.add_argument("--cpu-steps", type=int, default=200, help="offline updates on the CPU")
    parser.add_argument("--cpu-frames", type=int, default=1000, help="online frames on the CPU")
    parser.add_argument("--out", type=Path, default=RESULTS, help="where to write (default benchmarks/results/gpu)")
    args = parser.parse_args(argv)
    import torch

    if not torch.cuda.is_available():
        sys.exit("walker_device_run.py needs CUDA: torch.cuda.is_available() is False.")
    with tempfile.TemporaryDirectory(prefix="walker-device-") as scratch:
        scratch = Path(scratch)
        shutil.copytree(DATASET, scratch / "datasets" / DATASET.name)
        runs = [run("cuda", args.steps, args.frames, scratch), run("cpu", args.cpu_steps, args.cpu_frames, scratch)]
    report = {"gpu": torch.cuda.get_device_name(), "torch": torch.__version__, "runs": runs}
    text = markdown(report)
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "walker_device_run.json").write_text(json.dumps(report, indent=2) + "\n")
    (args.out / "walker_device_run.md").write_text(text)
    return report


if __name__ == "__main__":
    main()
