"""Gradient updates per second of the project's updates against their floors, as ratios.

    MUJOCO_GL=disable python benchmarks/update_throughput.py [--quick] [--threads 1] [--device cpu|cuda]
        [--compile] [--rounds 9] [--cases small paper_walker paper_quadruped] [--out DIR]

For each case (``small``: reacher sizes, n=6, 128 wide, the ``small`` scale; ``paper_*``: n=10, 256 wide
on walker and quadruped sizes), batch 256, it times side by side, in rounds whose order rotates:

- ``esr_offline`` / ``esr_online``: ``ESRAgent.update`` as the training loop calls it between logging
  steps (the hot path: ``diagnostics=False``), in pre-training and after ``start_finetuning()`` (psi frozen);
- ``*_compiled`` (``--compile``): the same with ``compile=True`` (the loss terms under ``torch.compile``,
  AOTAutograd compiling their backward; on CUDA ``mode="reduce-overhead"``: the CUDA-graph update);
- ``sac``: the project's SAC from scratch (``algo=sac``: TorchRL's ``SACLoss``, twin critics);
- ``plain_offline`` / ``plain_online``: ``benchmarks/plain_update.py``, the same networks and losses in
  plain PyTorch with a fused Adam step (the floor a lean eager update can reach); with ``--compile`` also
  ``plain_*_compiled``, its loss under ``torch.compile`` (the floor a compiled update can reach);
- ``matmuls_offline`` / ``matmuls_online``: only the matrix products of one ``esr`` update (forward and
  backward), recorded at dispatch and replayed on fresh tensors of the same shapes and strides.

Reported: updates/s (medians over rounds), each update's speed as a fraction of its matmuls replayed alone
(``t matmuls / t update``, paired within each round: the median and the range of the rounds' ratios),
and the FLOP limit (matmul FLOPs of one update at the machine's measured float32 peak, a ``2048^2``
matmul on CPU). The ``targets`` of issue 32 are checked on the ``small`` case
(and on CUDA the paper-size updates/s). Results go to ``<out>/update_throughput.{json,md}`` (``--out``
defaults to ``benchmarks/results/local``, so a look does not rewrite the committed figures).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
from plain_update import PlainESRUpdate
from tensordict import TensorDict
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import FlopCounterMode

from torchrl_esr.config.schema import NetworkConfig, SACConfig
from torchrl_esr.modules import make_esr_networks, specs_from_dims
from torchrl_esr.train.agent import AgentSpec
from torchrl_esr.train.allocator import keep_freed_memory
from torchrl_esr.train.baselines.online import _sac_agent
from torchrl_esr.train.device import building_on
from torchrl_esr.train.esr_agent import ESRAgent

BATCH_SIZE = 256
RESULTS = Path(__file__).parent / "results"


@dataclass(frozen=True)
class Case:
    """Sizes of one timed case."""

    name: str
    observation_dim: int
    action_dim: int
    num_members: int
    hidden: int


CASES = {
    "small": Case("small", 6, 2, 6, 128),  # reacher at scale=small
    "paper_walker": Case("paper_walker", 24, 6, 10, 256),
    "paper_quadruped": Case("paper_quadruped", 78, 12, 10, 256),
}
# issue 32's targets: (case, name, the update (its compiled twin counts too) over its matmuls, threshold)
CPU_TARGETS = (
    ("small", "esr_offline speed / its matmuls' speed", "esr_offline", 0.80),
    ("small", "esr_online speed / its matmuls' speed", "esr_online", 0.65),
)
GPU_MIN_UPDATES_PER_S = 1000.0
MATMULS = {"mm", "bmm", "addmm", "baddbmm"}


def make_batch(case: Case, device: torch.device) -> TensorDict:
    """Random transitions, none terminal, in the layout the losses read."""
    not_done = torch.zeros(BATCH_SIZE, 1, dtype=torch.bool, device=device)
    return TensorDict(
        {
            "observation": torch.randn(BATCH_SIZE, case.observation_dim, device=device),
            "action": torch.rand(BATCH_SIZE, case.action_dim, device=device) * 2 - 1,
            "next": {
                "observation": torch.randn(BATCH_SIZE, case.observation_dim, device=device),
                "reward": torch.randn(BATCH_SIZE, 1, device=device),
                "done": not_done.clone(),
                "terminated": not_done.clone(),
            },
        },
        [BATCH_SIZE],
        device=device,
    )


def esr_agent(case: Case, device: torch.device, *, online: bool, compile: bool) -> ESRAgent:
    """``algo=esr``'s learner at ``case``'s sizes (pre-training, or fine-tuning with psi frozen)."""
    cells = (case.hidden, case.hidden)
    nets = make_esr_networks(
        *specs_from_dims(case.observation_dim, case.action_dim, device=device),
        num_members=case.num_members, sf_cells=cells, head_cells=(case.hidden,), actor_cells=cells, device=device,
    )  # fmt: skip
    with building_on(device):  # as the recipe builds it: TorchRL's value estimator's gamma on the device too
        agent = ESRAgent(
            nets, lr=3e-4, tau=0.005, gamma=0.99, compile=compile, target_entropy="auto", target_entropy_scale=0.5
        )
    if online:
        agent.start_finetuning()
    return agent


def sac_agent(case: Case, device: torch.device):
    """``algo=sac``'s learner, critics and actor ``case.hidden`` wide."""
    algo = SACConfig(name="sac", alpha_init=1.0, target_entropy="auto", gamma=0.99, lr=3e-4, tau=0.005)
    cells = [case.hidden, case.hidden]
    network = NetworkConfig(actor_cells=cells, critic_cells=cells)
    with building_on(device):  # as the recipe builds it (train/builders.py, make_agent)
        return _sac_agent(algo, AgentSpec(network, case.observation_dim, case.action_dim, device=device))


class _MatmulRecorder(TorchDispatchMode):
    """Records every matrix product's op and its tensor arguments' shapes and strides."""

    def __init__(self):
        super().__init__()
        self.calls = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func.overloadpacket.__name__ in MATMULS:
            self.calls.append((func, [(a.shape, a.stride()) if isinstance(a, torch.Tensor) else a for a in args]))
        return func(*args, **(kwargs or {}))


def matmul_replay(update: Callable[[], object], device: torch.device) -> Callable[[], None]:
    """The matrix products of one call of ``update``, as a function that runs them alone on fresh tensors."""
    recorder = _MatmulRecorder()
    with recorder:
        update()
    calls = []
    for func, args in recorder.calls:
        tensors = []
        for arg in args:
            if not isinstance(arg, tuple):
                tensors.append(arg)
                continue
            shape, stride = arg
            size = 1 + sum((s - 1) * st for s, st in zip(shape, stride))
            tensors.append(torch.randn(size, device=device).as_strided(shape, stride))
        calls.append((func, tensors))

    def replay() -> None:
        for func, tensors in calls:
            func(*tensors)

    return replay


class _GlobalOnlyTracker:
    """Stands in for ``FlopCounterMode``'s ``ModuleTracker``, which crashes on TorchRL losses.

    The tracker keeps modules in a ``WeakKeyDictionary``; a lookup that compares a ``TensorDictParams``
    with ``==`` gets a TensorDict back and ``bool()`` of it raises. The total needs no module tracking.
    """

    parents = {"Global"}

    def __enter__(self) -> _GlobalOnlyTracker:
        return self

    def __exit__(self, *exc_info) -> None:
        return None


def count_flops(fn: Callable[[], object]) -> int:
    """Matmul FLOPs (forward and backward) of one call of ``fn``."""
    counter = FlopCounterMode(display=False)
    counter.mod_tracker = _GlobalOnlyTracker()
    with counter:
        fn()
    return counter.get_total_flops()


def synchronize(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def seconds_per_call(fn: Callable[[], object], calls: int, device: torch.device) -> float:
    """Mean wall time of ``calls`` calls of ``fn``, synchronised at both ends."""
    synchronize(device)
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    synchronize(device)
    return (time.perf_counter() - start) / calls


def peak_flops(device: torch.device, rounds: int) -> float:
    """The float32 matmul peak: the median over ``rounds`` of ``size^2`` products."""
    size = 8192 if device.type == "cuda" else 2048
    a, b = torch.randn(size, size, device=device), torch.randn(size, size, device=device)
    seconds_per_call(lambda: a @ b, 1, device)
    return statistics.median(2 * size**3 / seconds_per_call(lambda: a @ b, 2, device) for _ in range(rounds))


def hot_path_update(agent, batch: TensorDict) -> Callable[[], None]:
    """``agent.update(batch)`` as the training loop calls it between logging steps (no diagnostics)."""
    return lambda: agent.update(batch, diagnostics=False)


def timed_updates(
    case: Case, device: torch.device, *, compile: bool, with_sac: bool
) -> dict[str, Callable[[], object]]:
    """Every configuration of ``case`` as a no-argument call (one update each).

    Each update has its own copy of the batch: the losses write into it (``td_error``, SAC's ``loc`` and
    ``scale``), and a key another loss added would fail a compiled update's guards and recompile it.
    """
    batch = make_batch(case, device)
    obs, action = batch["observation"], batch["action"]
    reward, next_obs = batch["next", "reward"].squeeze(-1), batch["next", "observation"]
    not_terminated = (~batch["next", "terminated"]).squeeze(-1).float()
    plain_sizes = (case.observation_dim, case.action_dim, case.num_members, case.hidden)
    calls = {}
    for phase, online in (("offline", False), ("online", True)):
        agent = esr_agent(case, device, online=online, compile=False)
        calls[f"esr_{phase}"] = hot_path_update(agent, batch.clone())
        calls[f"matmuls_{phase}"] = matmul_replay(calls[f"esr_{phase}"], device)
        plain = PlainESRUpdate(*plain_sizes, device)
        if online:
            plain.freeze()
        calls[f"plain_{phase}"] = lambda plain=plain: plain.update(obs, action, reward, next_obs, not_terminated)
        if compile:
            compiled = esr_agent(case, device, online=online, compile=True)
            calls[f"esr_{phase}_compiled"] = hot_path_update(compiled, batch.clone())
            plain = PlainESRUpdate(*plain_sizes, device, compile=True)
            if online:
                plain.freeze()
            calls[f"plain_{phase}_compiled"] = lambda plain=plain: plain.update(
                obs, action, reward, next_obs, not_terminated
            )
    if with_sac:
        sac = sac_agent(case, device)
        calls["sac"] = hot_path_update(sac, batch.clone())
    return calls


def measure_case(case: Case, device: torch.device, *, compile: bool, rounds: int, seconds: float) -> list[dict]:
    """Time every configuration of ``case``, interleaved; one row per configuration."""
    torch._dynamo.reset()  # a fresh compile cache per case: other sizes' guards count against the recompile limit
    calls = timed_updates(case, device, compile=compile, with_sac=True)
    rows = {}
    for name, call in calls.items():
        start = time.perf_counter()
        flops = count_flops(call) if not name.endswith("_compiled") else None
        warm = time.perf_counter()
        first = seconds_per_call(call, 2, device)
        row = {"case": case.name, "config": name, "flops_per_update": flops, "samples_s": []}
        if name.endswith("_compiled"):
            row["compile_seconds"] = round(warm - start + 2 * first, 1)
        rows[name] = (row, call, max(1, round(seconds / max(first, 1e-6))))
    order = list(rows.values())
    for r in range(rounds):
        for row, call, n in order[r % len(order) :] + order[: r % len(order)]:
            row["samples_s"].append(seconds_per_call(call, n, device))
    for row, _, _ in order:
        row["seconds_per_update"] = statistics.median(row["samples_s"])
        row["updates_per_s"] = 1.0 / row["seconds_per_update"]
    return [row for row, _, _ in order]


def paired_ratio(numerator: dict, denominator: dict) -> tuple[float, list[float]]:
    """Median and range over rounds of ``numerator``'s time / ``denominator``'s time in the same round.

    Each round times every configuration back to back, so a round's pair shares the machine's load:
    the ratio of each pair is steadier than the ratio of two medians on a machine whose load drifts.
    """
    ratios = [a / b for a, b in zip(numerator["samples_s"], denominator["samples_s"], strict=True)]
    return statistics.median(ratios), [min(ratios), max(ratios)]


def add_derived(rows: list[dict], peak: float) -> None:
    """Each update's fraction of its matmuls' speed and the FLOP limit in updates/s."""
    at = {(r["case"], r["config"]): r for r in rows}
    for row in rows:
        phase = "online" if "online" in row["config"] else "offline"
        matmuls = at.get((row["case"], f"matmuls_{phase}"))
        if row["config"] != "sac" and matmuls is not None:
            row["fraction_of_matmuls"], row["fraction_of_matmuls_range"] = paired_ratio(matmuls, row)
        flops = row["flops_per_update"] or at[(row["case"], f"esr_{phase}")]["flops_per_update"]
        row["flop_limit_updates_per_s"] = peak / flops if flops else None


def check_targets(rows: list[dict], device: torch.device) -> list[dict]:
    """Issue 32's targets, as ``{name, value, threshold, met}``; reads :func:`add_derived`'s fractions."""
    at = {(r["case"], r["config"]): r for r in rows}
    targets = []
    for case, name, config, threshold in CPU_TARGETS:
        if device.type == "cpu" and (case, config) in at:
            best = max(
                (at[k] for k in ((case, config), (case, f"{config}_compiled")) if k in at),
                key=lambda r: r["updates_per_s"],
            )
            value, spread = best["fraction_of_matmuls"], best["fraction_of_matmuls_range"]
            targets.append(
                {
                    "case": case,
                    "name": f"{name} ({best['config']})",
                    "value": value,
                    "range": spread,
                    "threshold": threshold,
                    "met": value >= threshold,
                }
            )
    if device.type == "cuda":
        for (case, config), row in at.items():
            if case.startswith("paper") and config.startswith("esr_offline"):
                value = row["updates_per_s"]
                targets.append(
                    {
                        "case": case,
                        "name": f"{config} updates/s",
                        "value": value,
                        "threshold": GPU_MIN_UPDATES_PER_S,
                        "met": value >= GPU_MIN_UPDATES_PER_S,
                    }
                )
    return targets


def _range(target: dict) -> str:
    return f" (rounds: {target['range'][0]:.2f}-{target['range'][1]:.2f})" if "range" in target else ""


def markdown(report: dict) -> str:
    """The report as Markdown: one table per case, then the targets."""
    s = report["settings"]
    lines = [
        f"Updates/s, batch {BATCH_SIZE}, {s['device']} ({report['machine']['gpu'] or report['machine']['cpu']}), "
        f"{s['threads']} thread(s), {s['rounds']} interleaved rounds, medians; float32 matmul peak "
        f"{report['peak_flops'] / 1e9:.1f} GFLOP/s in the same run.",
        "",
        f"Command: `{s['command']}`",
        "",
        "`of matmuls` = time of the update's matrix products replayed alone / time of the update (1.0: the update "
        "costs no more than its matmuls), the median of the rounds' paired ratios (their range in parentheses); "
        "`FLOP limit` = updates/s if the matmuls ran at the peak.",
    ]
    for case in dict.fromkeys(r["case"] for r in report["results"]):
        c = CASES[case]
        lines += [
            "",
            f"### {case} (obs {c.observation_dim}, act {c.action_dim}, n={c.num_members}, {c.hidden} wide)",
            "",
        ]
        lines += ["| config | updates/s | of matmuls | FLOP limit | compile s |", "|---|---|---|---|---|"]
        for r in (r for r in report["results"] if r["case"] == case):
            frac = "-"
            if "fraction_of_matmuls" in r:
                low, high = r["fraction_of_matmuls_range"]
                frac = f"{r['fraction_of_matmuls']:.2f} ({low:.2f}-{high:.2f})"
            limit = f"{r['flop_limit_updates_per_s']:.0f}" if r.get("flop_limit_updates_per_s") else "-"
            lines.append(
                f"| {r['config']} | {r['updates_per_s']:.1f} | {frac} | {limit} | {r.get('compile_seconds', '-')} |"
            )
    if report.get("peak_gpu_memory_mib"):
        memory = ", ".join(f"{case} {mib:.0f} MiB" for case, mib in report["peak_gpu_memory_mib"].items())
        lines += ["", f"Peak GPU memory (`torch.cuda.max_memory_allocated`, all of a case's configurations): {memory}."]
    lines += ["", "### Targets", ""]
    for t in report["targets"]:
        lines.append(
            f"- {t['case']}: {t['name']} = {t['value']:.2f}{_range(t)} (target >= {t['threshold']}): "
            f"**{'met' if t['met'] else 'missed'}**"
        )
    return "\n".join(lines) + "\n"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda")
    parser.add_argument("--threads", type=int, default=1, help="intra-op CPU threads (default 1)")
    parser.add_argument("--quick", action="store_true", help="the small case only, fewer and shorter rounds")
    parser.add_argument("--rounds", type=int, default=9, help="interleaved rounds (default 9; --quick: 3)")
    parser.add_argument("--cases", nargs="+", choices=tuple(CASES), help="cases to time (default: all)")
    parser.add_argument(
        "--compile", action="store_true", help="also time compile=true (a minute or more to compile on CPU)"
    )
    parser.add_argument(
        "--out", type=Path, default=RESULTS / "local", help="where to write (default benchmarks/results/local)"
    )
    args = parser.parse_args(argv)
    if args.threads < 1:
        parser.error(f"--threads {args.threads}: must be 1 or more.")
    if args.rounds < 1:
        parser.error(f"--rounds {args.rounds}: must be 1 or more.")
    return args


def run(args: argparse.Namespace) -> dict:
    """Time every case of ``args``; the report :func:`main` writes."""
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("--device cuda was asked for but torch.cuda.is_available() is False; use --device cpu.")
    torch.set_num_threads(args.threads)
    keep_freed_memory()  # as a training run does (torchrl_esr/train/allocator.py), for every configuration
    cases = args.cases or (["small"] if args.quick else list(CASES))
    rounds, seconds = (3, 0.2) if args.quick else (args.rounds, 0.5)
    peak = peak_flops(device, rounds)
    rows, peak_memory = [], {}
    for name in cases:
        start = time.perf_counter()
        if device.type == "cuda":
            torch.cuda.reset_peak_memory_stats(device)
        rows += measure_case(CASES[name], device, compile=args.compile, rounds=rounds, seconds=seconds)
        if device.type == "cuda":  # every configuration of the case alive at once
            peak_memory[name] = torch.cuda.max_memory_allocated(device) / 2**20
        print(f"{name}: {time.perf_counter() - start:.0f} s", flush=True)
    add_derived(rows, peak)
    command = f"python benchmarks/update_throughput.py --threads {args.threads}" + (
        f" --device {args.device}" if device.type != "cpu" else ""
    )
    command += (" --quick" if args.quick else f" --rounds {args.rounds}") + (" --compile" if args.compile else "")
    command += f" --cases {' '.join(args.cases)}" if args.cases else ""
    return {
        "settings": {
            "device": str(device),
            "threads": args.threads,
            "rounds": rounds,
            "cases": cases,
            "command": command,
        },
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "torch": torch.__version__,
            "gpu": torch.cuda.get_device_name(device) if device.type == "cuda" else None,
        },
        "peak_flops": peak,
        "peak_gpu_memory_mib": peak_memory,
        "results": rows,
        "targets": check_targets(rows, device),
    }


def main(argv: Sequence[str] | None = None) -> dict:
    """Run, print the Markdown, write ``update_throughput.{json,md}`` under ``--out``."""
    args = parse_args(argv)
    report = run(args)
    text = markdown(report)
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "update_throughput.json").write_text(json.dumps(report, indent=2) + "\n")
    (args.out / "update_throughput.md").write_text(text)
    print(f"written: {args.out / 'update_throughput.json'} and .md")
    return report


if __name__ == "__main__":
    main()
