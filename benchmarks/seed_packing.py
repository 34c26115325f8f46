"""What packing k seeds into one process costs per update, against the k seeds' separate updates, as ratios.

    MUJOCO_GL=disable python benchmarks/seed_packing.py [--quick] [--seeds 4] [--threads 1] [--device cpu|cuda]
        [--cases small paper_walker] [--rounds 7] [--out DIR]

For each case (``update_throughput.py``'s sizes, batch 256) and phase (pre-training; fine-tuning with psi
frozen), it times side by side, in rounds whose order alternates, ``k`` ESR learners of different seeds:

- ``separate``: each learner's own ``update`` on its own batch, one after another (what k runs do);
- ``packed``: the same k updates as a pack makes them (``train/packing.py``): each seed's action noise drawn,
  then one fused call (the seeds' loss terms ``vmap``-ped over their stacked parameters, one backward).

With ``--recipe``, also the whole command: ``python recipes/esr_o2o.py scale=tiny pretrain.steps=200
seeds=[0..k-1]`` against the k runs ``seed=s`` one after another, each as a fresh process, their CPU
time (user + system of the child processes) and wall time; on a CPU the pack makes the updates one by one
(``train/packing.py``, ``fuses_updates``), so this is what the pack itself costs or saves.

Reported per round: process time (CPU seconds of this process, all threads) and wall time per k updates;
the ratio ``packed / separate`` is the median of the rounds' paired ratios, with their range. The target of
issue 44 on the CPU is the recipe's (``--recipe``) CPU-time ratio <= 1 at k = 4 on one thread; on CUDA the
fused call should take at most 1.5x one seed's update for k = 5 (``gpu_check.sh``, ``gpu_targets.py``). Results go to
``<out>/seed_packing_k<seeds>.{json,md}`` (``--out`` defaults to ``benchmarks/results/local``).
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import torch
from update_throughput import CASES, RESULTS, esr_agent, make_batch, synchronize

from torchrl_esr.train.packing import UpdateRequest, make_updates


def learners(case, device: torch.device, seeds: int, *, online: bool) -> list:
    agents = []
    for seed in range(seeds):
        torch.manual_seed(seed)
        agents.append(esr_agent(case, device, online=online, compile=False))
    return agents


def separate(agents: list, batches: list) -> Callable[[], None]:
    def run() -> None:
        for agent, batch in zip(agents, batches):
            agent.update(batch, diagnostics=False)

    return run


def packed(agents: list, batches: list) -> Callable[[], None]:
    def run() -> None:
        requests = [UpdateRequest(a, b, a.loss.action_noise(b), False) for a, b in zip(agents, batches)]
        make_updates(requests)

    return run


def timed(fn: Callable[[], None], calls: int, device: torch.device) -> tuple[float, float]:
    """(process seconds, wall seconds) per call of ``fn``."""
    synchronize(device)
    cpu, wall = time.process_time(), time.perf_counter()
    for _ in range(calls):
        fn()
    synchronize(device)
    return (time.process_time() - cpu) / calls, (time.perf_counter() - wall) / calls


def measure(case, device: torch.device, *, seeds: int, online: bool, rounds: int, calls: int) -> dict:
    agents = {kind: learners(case, device, seeds, online=online) for kind in ("separate", "packed")}
    batches = [make_batch(case, device) for _ in range(seeds)]
    runs = {"separate": separate(agents["separate"], batches), "packed": packed(agents["packed"], batches)}
    for fn in runs.values():  # warm-up
        fn(), fn()
    samples: dict[str, list[tuple[float, float]]] = {kind: [] for kind in runs}
    for index in range(rounds):
        order = list(runs) if index % 2 == 0 else list(reversed(runs))
        for kind in order:
            samples[kind].append(timed(runs[kind], calls, device))
    cpu_ratios = [p[0] / s[0] for p, s in zip(samples["packed"], samples["separate"])]
    wall_ratios = [p[1] / s[1] for p, s in zip(samples["packed"], samples["separate"])]
    return {
        "case": case.name,
        "phase": "online" if online else "offline",
        "seeds": seeds,
        "separate_ms": 1e3 * statistics.median(s[1] for s in samples["separate"]),
        "packed_ms": 1e3 * statistics.median(s[1] for s in samples["packed"]),
        "process_time_ratio": statistics.median(cpu_ratios),
        "process_time_ratio_range": [min(cpu_ratios), max(cpu_ratios)],
        "wall_ratio": statistics.median(wall_ratios),
        "wall_ratio_range": [min(wall_ratios), max(wall_ratios)],
    }


RECIPE = ["recipes/esr_o2o.py", "scale=tiny", "pretrain.steps=200", "progress=false", "threads=1"]


def child_seconds(command: list[str]) -> tuple[float, float]:
    """(CPU seconds of the child processes, wall seconds) of running ``command`` to its end."""
    before, wall = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, cwd=Path(__file__).parents[1])
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, time.perf_counter() - wall


def measure_recipe(seeds: int, device: str) -> dict:
    """A pack of ``seeds`` runs of the recipe against the same runs one after another, each its own process."""
    with tempfile.TemporaryDirectory() as folder:
        common = [sys.executable, *RECIPE, f"device={device}"]
        packed = child_seconds([*common, f"seeds=[{','.join(map(str, range(seeds)))}]", f"run_dir={folder}/pack"])
        separate = [child_seconds([*common, f"seed={s}", f"run_dir={folder}/seed{s}"]) for s in range(seeds)]
    cpu, wall = sum(s[0] for s in separate), sum(s[1] for s in separate)
    return {"seeds": seeds, "separate_cpu_s": cpu, "packed_cpu_s": packed[0], "cpu_ratio": packed[0] / cpu,
            "separate_wall_s": wall, "packed_wall_s": packed[1], "wall_ratio": packed[1] / wall}  # fmt: skip


def markdown(report: dict) -> str:
    lines = [
        f"# Seed packing: {report['seeds']} seeds' updates, fused vs one by one ({report['device']}, "
        f"{report['threads']} thread(s))",
        "",
        f"`{report['command']}` on {report['machine']}, torch {report['torch']}. Milliseconds per k updates "
        "(medians of rounds), one by one or as the fused call of a CUDA pack; ratios fused / one by one, paired "
        "within each round (median [range]).",
        "",
        "| case | phase | separate ms | fused ms | process-time ratio | wall ratio |",
        "|---|---|---|---|---|---|",
    ]
    for row in report["rows"]:
        low, high = row["process_time_ratio_range"]
        wlow, whigh = row["wall_ratio_range"]
        lines.append(
            f"| {row['case']} | {row['phase']} | {row['separate_ms']:.1f} | {row['packed_ms']:.1f} | "
            f"{row['process_time_ratio']:.2f} [{low:.2f}, {high:.2f}] | "
            f"{row['wall_ratio']:.2f} [{wlow:.2f}, {whigh:.2f}] |"
        )
    if report.get("recipe"):
        r = report["recipe"]
        lines += [
            "",
            f"The recipe, `{' '.join(RECIPE[1:])}`, {r['seeds']} seeds: packed in one process "
            f"{r['packed_cpu_s']:.1f} CPU s ({r['packed_wall_s']:.1f} s wall) against {r['separate_cpu_s']:.1f} "
            f"({r['separate_wall_s']:.1f}) for the runs one after another: ratio {r['cpu_ratio']:.2f} CPU, "
            f"{r['wall_ratio']:.2f} wall.",
        ]
    lines += ["", "| target | value | threshold | met |", "|---|---|---|---|"]
    for target in report["targets"]:
        value = "unmeasured" if target["value"] is None else f"{target['value']:.2f}"
        lines.append(f"| {target['name']} | {value} | {target['threshold']} | {target['met']} |")
    return "\n".join(lines) + "\n"


def targets(recipe: dict | None, device: torch.device, seeds: int, threads: int) -> list[dict]:
    """Issue 44's CPU target where this run measures it (``--recipe``, k = 4, one thread: the packed command's
    CPU time over the k separate runs'); the GPU one stays unmeasured here (``gpu_targets.py`` reads it)."""
    out = []
    if recipe is not None and device.type == "cpu" and seeds == 4 and threads == 1:
        value = recipe["cpu_ratio"]
        name = "the recipe, 4 seeds packed / the 4 runs one by one, CPU time (1 thread)"
        out.append({"name": name, "value": value, "threshold": "<= 1.0", "met": value <= 1.0})
    out.append(
        {"name": "5 packed seeds / 1 seed, time per update (H100)", "value": None, "threshold": "<= 1.5", "met": None}
    )
    return out


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--cases", nargs="+", default=["small"], choices=sorted(CASES))
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--calls", type=int, default=20, help="k-update calls per round and kind")
    parser.add_argument("--quick", action="store_true", help="3 rounds of 5 calls")
    parser.add_argument("--recipe", action="store_true", help="also time the whole command, packed and one by one")
    parser.add_argument("--out", type=Path, default=RESULTS / "local")
    return parser.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> dict:
    args = parse_args(argv)
    rounds, calls = (3, 5) if args.quick else (args.rounds, args.calls)
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    rows = [
        measure(CASES[name], device, seeds=args.seeds, online=online, rounds=rounds, calls=calls)
        for name in args.cases
        for online in (False, True)
    ]
    report = {
        "command": "python benchmarks/seed_packing.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "machine": f"{platform.processor() or platform.machine()}, {torch.backends.cpu.get_cpu_capability()}",
        "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
        "torch": torch.__version__,
        "threads": args.threads,
        "seeds": args.seeds,
        "rows": rows,
    }
    report["recipe"] = measure_recipe(args.seeds, args.device) if args.recipe else None
    report["targets"] = targets(report["recipe"], device, args.seeds, args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"seed_packing_k{args.seeds}.json").write_text(json.dumps(report, indent=1))
    (args.out / f"seed_packing_k{args.seeds}.md").write_text(markdown(report))
    print(markdown(report))
    return report


if __name__ == "__main__":
    main()
