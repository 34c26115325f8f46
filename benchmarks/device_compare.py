"""The first updates of the paper-size walker ESR learner on the CPU and on CUDA, eager and as CUDA graphs.

    MUJOCO_GL=disable python benchmarks/device_compare.py [--updates 10] [--out benchmarks/results/gpu]

Three learners from one seed (the weights are initialised on the CPU, so they start equal), fed the same
batches and the same action noise (drawn on the CPU and copied): ``cpu`` (eager), ``cuda`` (eager) and
``cuda_graph`` (``compile=True``: the loss's forward and backward replayed as CUDA graphs). ``--updates``
pre-training updates, the switch, as many fine-tuning updates. Reported per phase and loss: the largest
relative difference over the updates of ``cuda`` and ``cuda_graph`` from ``cpu``, and of ``cuda_graph`` from
``cuda`` (TorchRL's warning, pytorch/rl#3002: a CUDA-graph policy that drifted from eager). Needs CUDA; writes
``<out>/device_compare.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import torch
from update_throughput import CASES, Case, esr_agent, make_batch

RESULTS = Path(__file__).parent / "results" / "gpu"
LOSSES = ("loss_sr", "loss_qvalue", "loss_actor", "loss_alpha")
CPU, CUDA = torch.device("cpu"), torch.device("cuda")


def with_cpu_noise(agent, seed: int):
    """``agent`` whose action noise is drawn on the CPU from a generator seeded ``seed`` and copied to its device."""
    draw, generator = agent.loss.action_noise, torch.Generator().manual_seed(seed)

    def noise(batch):
        shape = draw(batch).shape
        return torch.randn(shape, generator=generator).to(batch.device)

    agent.loss.action_noise = noise
    return agent


def first_updates(
    updates: int, case: Case = CASES["paper_walker"], cuda: torch.device = CUDA
) -> dict[str, dict[str, list[float]]]:
    """``learner -> "phase/loss" -> values`` of the first ``updates`` updates of each phase (``cuda``: the
    device of the ``cuda`` learners; another one, the CPU, tests this script)."""
    batches = [make_batch(case, CPU) for _ in range(2 * updates)]
    learners = {}
    for name, device, compile in (("cpu", CPU, False), ("cuda", cuda, False), ("cuda_graph", cuda, True)):
        torch.manual_seed(0)  # the same weights
        learners[name] = with_cpu_noise(esr_agent(case, device, online=False, compile=compile), seed=1), device
    values = {name: {} for name in learners}
    for name, (agent, device) in learners.items():
        for step, batch in enumerate(batches):
            if step == updates:
                agent.start_finetuning()
            phase = "offline" if step < updates else "online"
            metrics = agent.update(batch.to(device), diagnostics=True)
            for key in LOSSES:
                values[name].setdefault(f"{phase}/{key}", []).append(float(metrics[key]))
    return values


def largest_difference(found: list[float], expected: list[float]) -> float:
    """The largest ``|found - expected| / max(|expected|, 1e-6)`` over the updates."""
    return max(abs(a - b) / max(abs(b), 1e-6) for a, b in zip(found, expected, strict=True))


def report(values: dict, updates: int) -> dict:
    rows = []
    for key in values["cpu"]:
        rows.append(
            {
                "loss": key,
                "cuda_vs_cpu": largest_difference(values["cuda"][key], values["cpu"][key]),
                "cuda_graph_vs_cpu": largest_difference(values["cuda_graph"][key], values["cpu"][key]),
                "cuda_graph_vs_cuda": largest_difference(values["cuda_graph"][key], values["cuda"][key]),
            }
        )
    return {
        "updates_per_phase": updates,
        "gpu": torch.cuda.get_device_name(),
        "torch": torch.__version__,
        "peak_gpu_memory_mib": torch.cuda.max_memory_allocated() / 2**20,
        "largest_relative_differences": rows,
        "values": values,
    }


def markdown(result: dict) -> str:
    lines = [
        f"First {result['updates_per_phase']} updates of each phase, paper walker sizes, batch 256, "
        f"{result['gpu']} (torch {result['torch']}); the largest relative difference over the updates.",
        "",
        "| phase/loss | cuda vs cpu | cuda graph vs cpu | cuda graph vs cuda eager |",
        "|---|---|---|---|",
    ]
    for row in result["largest_relative_differences"]:
        lines.append(
            f"| {row['loss']} | {row['cuda_vs_cpu']:.1e} | {row['cuda_graph_vs_cpu']:.1e} "
            f"| {row['cuda_graph_vs_cuda']:.1e} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=10, help="updates per phase (default 10)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="where to write (default benchmarks/results/gpu)")
    args = parser.parse_args(argv)
    if not torch.cuda.is_available():
        sys.exit("device_compare.py needs CUDA: torch.cuda.is_available() is False (a CUDA build of torch on a GPU).")
    result = report(first_updates(args.updates), args.updates)
    text = markdown(result)
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "device_compare.json").write_text(json.dumps(result, indent=2) + "\n")
    (args.out / "device_compare.md").write_text(text)
    return result


if __name__ == "__main__":
    main()
