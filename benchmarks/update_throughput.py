"""Gradient updates per second of one full ESR-O2O update, beside TorchRL's REDQ and SAC.

    MUJOCO_GL=disable python benchmarks/update_throughput.py [--quick] [--threads T]
        [--device cpu|cuda] [--compile all|largest|first|none] [--hidden W] [--out benchmarks/results]

One update is: the loss forward, the sum of its ``loss_*`` entries, backward, one Adam
step over every trainable parameter, and ``torchrl.objectives.SoftUpdate.step()``, on a
batch of 256 random transitions. Widths (``--hidden``, default 256): psi cells (256, 256), Q head
(256,), actor (256, 256); the REDQ and SAC critics are ``num_qvalue_nets`` ReLU MLPs 256x2 on
concat(observation, action) with the same actor. Configurations timed at each ensemble
size n, on walker (obs 24, act 6) and quadruped (obs 78, act 12) sizes:

- ``esr``: ESRLoss, vectorised ensembles (one batched matmul per layer), eager;
- ``esr_loop``: the same loss member by member (``deactivate_vmap=True``);
- ``esr_finetune``: the fine-tuning update (``freeze_successor_features()``, psi frozen);
- ``redq``, ``sac``: TorchRL's ``REDQLoss`` / ``SACLoss`` with ``num_qvalue_nets=n``;
- ``esr_compiled``: ``esr`` with the loss forward and the sum of losses under
  ``torch.compile`` (AOTAutograd compiles the matching backward; Adam and SoftUpdate stay
  eager). Its losses and gradients are first compared with eager ones on the same
  parameters and seed; ``torch._inductor.config.fallback_random`` is switched on so both
  draw the same actor samples. A compile failure is recorded, not raised.

Timing: warm-up updates, then ``rounds`` rounds; in every round each configuration (and
a large float32 matmul, the machine's peak) is timed once, in an order rotated from round
to round, so that load from other processes hits all of them alike; reported numbers are
medians over rounds. CUDA work is synchronised before every clock read.

FLOPs of one update are counted by ``torch.utils.flop_counter.FlopCounterMode`` (matmuls
of forward and backward; elementwise ops, LayerNorm and Adam count zero), and the
achieved FLOP/s is divided by the median matmul peak. Results go to
``<out>/update_throughput.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn
from torch.utils.flop_counter import FlopCounterMode
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import LossModule, REDQLoss, SACLoss, SoftUpdate

from torchrl_esr.modules import make_actor, make_esr_networks, specs_from_dims
from torchrl_esr.objectives.esr import ESRLoss

ENVS: dict[str, tuple[int, int]] = {"walker": (24, 6), "quadruped": (78, 12)}  # (observation, action) widths
MEMBERS = (1, 2, 4, 6, 10)
QUICK_MEMBERS = (1, 10)
BATCH_SIZE = 256
HIDDEN = 256
GAMMA = 0.99
TAU = 0.005
LR = 3e-4
PEAK_SIZE_CPU, PEAK_SIZE_CUDA = 2048, 8192  # matmul sizes of the peak measurement
COMPILE_RTOL, COMPILE_ATOL = 1e-3, 1e-4
# targets for the CPU build, checked at the largest n
MAX_ESR_OVER_REDQ = 1.5
MIN_LOOP_OVER_VECTORISED = 1.5
MIN_PEAK_FRACTION = 0.30


@dataclass(frozen=True)
class Config:
    """One timed configuration: which loss, and how it runs."""

    name: str
    algo: str  # "esr", "redq" or "sac"
    vectorized: bool = True
    frozen: bool = False
    compiled: bool = False


EAGER_CONFIGS = (
    Config("esr", "esr"),
    Config("esr_loop", "esr", vectorized=False),
    Config("esr_finetune", "esr", frozen=True),
    Config("redq", "redq"),
    Config("sac", "sac"),
)
COMPILED_CONFIG = Config("esr_compiled", "esr", compiled=True)
COMPILE_MODES = ("all", "largest", "first", "none")


def make_batch(observation_dim: int, action_dim: int, batch_size: int, device: torch.device) -> TensorDict:
    """A batch of random transitions, none terminal, in the layout every loss here reads."""
    terminated = torch.zeros(batch_size, 1, dtype=torch.bool, device=device)
    return TensorDict(
        {
            "observation": torch.randn(batch_size, observation_dim, device=device),
            "action": torch.rand(batch_size, action_dim, device=device) * 2 - 1,
            "next": {
                "observation": torch.randn(batch_size, observation_dim, device=device),
                "reward": torch.randn(batch_size, 1, device=device),
                "done": terminated.clone(),
                "terminated": terminated,
            },
        },
        [batch_size],
        device=device,
    )


def make_loss(config: Config, observation_dim: int, action_dim: int, num_members: int, hidden: int) -> LossModule:
    """The loss of ``config`` for ``num_members`` ensemble members, hidden width ``hidden``, on CPU."""
    observation_spec, action_spec = specs_from_dims(observation_dim, action_dim)
    if config.algo == "esr":
        nets = make_esr_networks(
            observation_spec,
            action_spec,
            num_members=num_members,
            sf_cells=(hidden, hidden),
            head_cells=(hidden,),
            actor_cells=(hidden, hidden),
        )
        loss = ESRLoss(nets.actor, nets.successor_features, nets.qvalue, feature=nets.feature)
        loss.deactivate_vmap = not config.vectorized
        if config.frozen:
            loss.freeze_successor_features()
    elif config.algo in ("redq", "sac"):
        actor = make_actor(observation_dim, action_spec, (hidden, hidden))
        critic = ValueOperator(
            MLP(
                in_features=observation_dim + action_dim,
                out_features=1,
                num_cells=[hidden, hidden],
                activation_class=nn.ReLU,
            ),
            in_keys=["observation", "action"],
        )
        loss_class = REDQLoss if config.algo == "redq" else SACLoss
        loss = loss_class(actor, critic, num_qvalue_nets=num_members, deactivate_vmap=not config.vectorized)
    else:
        raise ValueError(f"Unknown algorithm {config.algo!r}; choose 'esr', 'redq' or 'sac'.")
    loss.make_value_estimator(gamma=GAMMA)
    return loss


def total_loss(loss: LossModule, batch: TensorDictBase) -> torch.Tensor:
    """Sum of the ``loss_*`` entries of ``loss(batch)`` (a shallow copy of it: losses write keys)."""
    out = loss(batch.copy())
    return sum(value for key, value in out.items() if key.startswith("loss_"))


class Update:
    """One full gradient update: total loss, backward, Adam over trainable parameters, soft target update.

    Args:
        loss: the loss module (its targets are updated by ``SoftUpdate``).
        loss_fn: ``batch -> scalar`` total loss; :func:`total_loss` or a compiled version of it.
    """

    def __init__(self, loss: LossModule, loss_fn: Callable[[TensorDictBase], torch.Tensor]):
        self.loss = loss
        self.loss_fn = loss_fn
        self.optimizer = torch.optim.Adam([p for p in loss.parameters() if p.requires_grad], lr=LR)
        self.target_updater = SoftUpdate(loss, tau=TAU)

    def __call__(self, batch: TensorDictBase) -> torch.Tensor:
        value = self.loss_fn(batch)
        self.optimizer.zero_grad(set_to_none=True)
        value.backward()
        self.optimizer.step()
        self.target_updater.step()
        return value.detach()


def build_update(
    config: Config, observation_dim: int, action_dim: int, num_members: int, hidden: int, device: torch.device
) -> Update:
    """The :class:`Update` of ``config`` on ``device`` (eager; see :func:`compile_update`)."""
    loss = make_loss(config, observation_dim, action_dim, num_members, hidden).to(device)
    return Update(loss, lambda batch: total_loss(loss, batch))


def compile_update(update: Update, batch: TensorDictBase, seed: int = 0) -> float:
    """Swap ``update``'s loss function for a ``torch.compile``d one after checking it against eager.

    Returns the largest absolute difference between eager and compiled total loss and
    gradients (same parameters, same seed). Raises ``RuntimeError`` when they disagree
    beyond ``rtol=1e-3, atol=1e-4``; compile errors propagate.
    """
    torch._inductor.config.fallback_random = True  # compiled sampling draws eager's random numbers
    loss = update.loss
    compiled = torch.compile(lambda b: total_loss(loss, b))
    params = [p for p in loss.parameters() if p.requires_grad]
    results = []
    for fn in (lambda b: total_loss(loss, b), compiled):
        torch.manual_seed(seed)
        value = fn(batch)
        grads = torch.autograd.grad(value, params, allow_unused=True)
        results.append([value.detach()] + [torch.zeros_like(p) if g is None else g for p, g in zip(params, grads)])
    diff = max((e - c).abs().max().item() for e, c in zip(*results))
    if not all(torch.allclose(e, c, rtol=COMPILE_RTOL, atol=COMPILE_ATOL) for e, c in zip(*results)):
        raise RuntimeError(f"compiled loss/gradients differ from eager by up to {diff:.3g}")
    update.loss_fn = compiled
    return diff


class _GlobalOnlyTracker:
    """Stands in for ``FlopCounterMode``'s ``ModuleTracker``, which crashes on TorchRL losses.

    The tracker keeps modules in a ``WeakKeyDictionary``; a lookup that compares a
    ``TensorDictParams`` with ``==`` gets a TensorDict back and ``bool()`` of it raises.
    Counting only the ``"Global"`` total needs no module tracking.
    """

    parents = {"Global"}

    def __enter__(self) -> _GlobalOnlyTracker:
        return self

    def __exit__(self, *exc_info) -> None:
        return None


def count_flops(fn: Callable[[], object]) -> int:
    """Matmul FLOPs (forward and backward) of one call of ``fn``, e.g. ``lambda: update(batch)``."""
    counter = FlopCounterMode(display=False)
    counter.mod_tracker = _GlobalOnlyTracker()
    with counter:
        fn()
    return counter.get_total_flops()


def synchronize(device: torch.device) -> None:
    """Wait for queued kernels on ``device`` so the clock measures finished work."""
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


class MatmulPeak:
    """The machine's float32 peak: ``size x size`` matmuls, FLOPs 2 size^3 each."""

    def __init__(self, device: torch.device, size: int | None = None):
        self.device = device
        self.size = size or (PEAK_SIZE_CUDA if device.type == "cuda" else PEAK_SIZE_CPU)
        self.a = torch.randn(self.size, self.size, device=device)
        self.b = torch.randn(self.size, self.size, device=device)
        self.calls = 10 if device.type == "cuda" else 2
        self.samples: list[float] = []

    def measure(self) -> float:
        """Time one batch of matmuls; appends and returns the FLOP/s."""
        flops = 2 * self.size**3 / seconds_per_call(lambda: self.a @ self.b, self.calls, self.device)
        self.samples.append(flops)
        return flops


def measure_group(
    env: str,
    num_members: int,
    configs: Sequence[Config],
    peak: MatmulPeak,
    device: torch.device,
    *,
    warmup: int,
    rounds: int,
    seconds_per_sample: float,
    hidden: int = HIDDEN,
    batch_size: int = BATCH_SIZE,
) -> list[dict]:
    """Time every config at one (env, n), interleaved with the matmul peak; one result dict per config."""
    observation_dim, action_dim = ENVS[env]
    batch = make_batch(observation_dim, action_dim, batch_size, device)
    rows, timed = [], []
    for config in configs:
        row = {"env": env, "num_members": num_members, "config": config.name}
        rows.append(row)
        torch.manual_seed(0)
        update = build_update(config, observation_dim, action_dim, num_members, hidden, device)
        if config.compiled:
            torch._dynamo.reset()  # a fresh cache per group: no recompile limit, no stale dynamic shapes
            start = time.perf_counter()
            try:
                row["compile_max_abs_diff"] = compile_update(update, batch)
                update(batch)  # compiles forward and backward graphs
            except Exception as error:
                row["compile_error"] = f"{type(error).__name__}: {str(error).splitlines()[0][:300]}"
                print(f"  {env} n={num_members} {config.name}: compile failed: {row['compile_error']}")
                continue
            row["compile_seconds"] = round(time.perf_counter() - start, 1)
        else:
            row["flops_per_update"] = count_flops(lambda: update(batch))
        first = seconds_per_call(lambda: update(batch), warmup, device)
        calls = max(1, math.ceil(seconds_per_sample / first))
        timed.append((row, update, calls))
    for row, _, _ in timed:
        row["samples_s"] = []
    jobs = [*timed, None]  # None: the matmul peak
    for r in range(rounds):
        for job in jobs[r % len(jobs) :] + jobs[: r % len(jobs)]:
            if job is None:
                peak.measure()
                continue
            row, update, calls = job
            row["samples_s"].append(seconds_per_call(lambda: update(batch), calls, device))
    for row, _, calls in timed:
        row["calls_per_sample"] = calls
        row["seconds_per_update"] = statistics.median(row["samples_s"])
        row["updates_per_s"] = 1.0 / row["seconds_per_update"]
    return rows


def add_derived(rows: list[dict], peak_flops: float) -> None:
    """Fill in FLOPs of compiled rows, the fraction of peak and the growth ratio to the smallest n."""
    flops = {(r["env"], r["num_members"]): r["flops_per_update"] for r in rows if r["config"] == "esr"}
    smallest = {}
    for row in sorted(rows, key=lambda r: r["num_members"]):
        if row["config"] == COMPILED_CONFIG.name:
            row["flops_per_update"] = flops.get((row["env"], row["num_members"]))
        if "updates_per_s" not in row:
            continue
        if row.get("flops_per_update") is not None:
            row["peak_fraction"] = row["flops_per_update"] * row["updates_per_s"] / peak_flops
        base = smallest.setdefault((row["env"], row["config"]), row)
        row["growth_vs_n_min"] = row["updates_per_s"] / base["updates_per_s"]


def check_targets(rows: list[dict]) -> list[dict]:
    """The three CPU targets, per env, at the largest n timed."""
    targets = []
    for env in dict.fromkeys(r["env"] for r in rows):
        n = max(r["num_members"] for r in rows if r["env"] == env)
        at = {r["config"]: r for r in rows if r["env"] == env and r["num_members"] == n and "updates_per_s" in r}
        esr_s, redq_s, loop_s = (at[c]["seconds_per_update"] for c in ("esr", "redq", "esr_loop"))
        best = max((at[c] for c in ("esr", COMPILED_CONFIG.name) if c in at), key=lambda r: r["peak_fraction"])
        for name, value, threshold, met in (
            (f"ESR time / REDQ time at n={n}", esr_s / redq_s, MAX_ESR_OVER_REDQ, esr_s / redq_s <= MAX_ESR_OVER_REDQ),
            (
                f"loop time / vectorised time at n={n}",
                loop_s / esr_s,
                MIN_LOOP_OVER_VECTORISED,
                loop_s / esr_s >= MIN_LOOP_OVER_VECTORISED,
            ),
            (
                f"ESR fraction of matmul peak at n={n} ({best['config']})",
                best["peak_fraction"],
                MIN_PEAK_FRACTION,
                best["peak_fraction"] >= MIN_PEAK_FRACTION,
            ),
        ):
            targets.append({"env": env, "name": name, "value": value, "threshold": threshold, "met": bool(met)})
    return targets


def markdown(report: dict) -> str:
    """The results as Markdown: settings, one table per env, the targets."""
    rows, settings = report["results"], report["settings"]
    lines = [
        f"One ESR-O2O update (loss, backward, Adam, SoftUpdate), batch {settings['batch_size']}, hidden {settings['hidden']}, "
        f"{settings['device']}, {settings['threads']} thread(s), {settings['rounds']} interleaved rounds, medians. "
        f"Matmul peak {report['peak_flops'] / 1e9:.1f} GFLOP/s (float32 {report['peak_matmul_size']}^2, same run).",
        "",
        f"Command: `{settings['command']}`",
        "",
        "Columns: updates/s per configuration; `t A/t B` = time per update of A over that of B (above 1: A is slower); "
        "`GFLOP` = matmul FLOPs of one ESR update; `%peak` = achieved FLOP/s / matmul peak; "
        "`growth` = updates/s relative to the smallest n.",
    ]
    compiled = COMPILED_CONFIG.name
    for env in dict.fromkeys(r["env"] for r in rows):
        lines += [
            "",
            f"### {env} (obs {ENVS[env][0]}, act {ENVS[env][1]})",
            "",
            "| n | esr | esr_loop | esr_compiled | esr_finetune | redq | sac | t esr/t redq | t esr/t sac | t loop/t vec | t compiled/t eager | GFLOP | %peak esr | %peak compiled | %peak finetune | growth esr | growth redq |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for n in sorted({r["num_members"] for r in rows if r["env"] == env}):
            at = {r["config"]: r for r in rows if r["env"] == env and r["num_members"] == n}

            def ups(c: str) -> str:
                if c not in at:
                    return "-"
                return "failed" if "compile_error" in at[c] else f"{at[c]['updates_per_s']:.1f}"

            def ratio(a: str, b: str) -> str:
                ok = all(c in at and "seconds_per_update" in at[c] for c in (a, b))
                return f"{at[a]['seconds_per_update'] / at[b]['seconds_per_update']:.2f}" if ok else "-"

            def frac(c: str) -> str:
                return f"{100 * at[c]['peak_fraction']:.0f}%" if c in at and "peak_fraction" in at[c] else "-"

            lines.append(
                f"| {n} | {ups('esr')} | {ups('esr_loop')} | {ups(compiled)} | {ups('esr_finetune')} | {ups('redq')} | {ups('sac')} "
                f"| {ratio('esr', 'redq')} | {ratio('esr', 'sac')} | {ratio('esr_loop', 'esr')} | {ratio(compiled, 'esr')} "
                f"| {at['esr']['flops_per_update'] / 1e9:.2f} | {frac('esr')} | {frac(compiled)} | {frac('esr_finetune')} "
                f"| {at['esr']['growth_vs_n_min']:.2f} | {at['redq']['growth_vs_n_min']:.2f} |"
            )
    lines += ["", "### Targets (CPU build)", ""]
    for t in report["targets"]:
        sign = "<=" if t["name"].startswith("ESR time") else ">="
        verdict = (
            "met" if t["met"] else f"missed by {abs(t['value'] - t['threshold']) / t['threshold']:.0%} of the threshold"
        )
        value = f"{100 * t['value']:.0f}%" if "peak" in t["name"] else f"{t['value']:.2f}"
        threshold = f"{100 * t['threshold']:.0f}%" if "peak" in t["name"] else f"{t['threshold']}"
        lines.append(f"- {t['env']}: {t['name']} = {value} (target {sign} {threshold}): **{verdict}**")
    errors = [r for r in rows if "compile_error" in r]
    if errors:
        lines += ["", "### Compile failures", ""]
        lines += [f"- {r['env']} n={r['num_members']}: `{r['compile_error']}`" for r in errors]
    return "\n".join(lines) + "\n"


def print_table(report: dict) -> None:
    """A compact console table: updates/s per config and the headline ratios."""
    names = [c.name for c in EAGER_CONFIGS] + [COMPILED_CONFIG.name]
    print(
        f"\n{'env':10s} {'n':>3s} "
        + " ".join(f"{c:>13s}" for c in names)
        + f" {'xREDQ':>6s} {'loop/vec':>8s} {'%peak':>6s}"
    )
    for env in dict.fromkeys(r["env"] for r in report["results"]):
        for n in sorted({r["num_members"] for r in report["results"] if r["env"] == env}):
            at = {r["config"]: r for r in report["results"] if r["env"] == env and r["num_members"] == n}
            cells = [
                f"{at[c]['updates_per_s']:13.1f}" if c in at and "updates_per_s" in at[c] else f"{'-':>13s}"
                for c in names
            ]
            esr = at["esr"]
            print(
                f"{env:10s} {n:3d} "
                + " ".join(cells)
                + f" {esr['seconds_per_update'] / at['redq']['seconds_per_update']:6.2f}"
                + f" {at['esr_loop']['seconds_per_update'] / esr['seconds_per_update']:8.2f}"
                + f" {100 * esr['peak_fraction']:5.0f}%"
            )
    print(f"matmul peak: {report['peak_flops'] / 1e9:.1f} GFLOP/s")
    for t in report["targets"]:
        print(
            f"{t['env']:10s} {t['name']}: {t['value']:.3f} (target {t['threshold']}) -> {'met' if t['met'] else 'MISSED'}"
        )


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda")
    parser.add_argument(
        "--threads", type=int, default=torch.get_num_threads(), help="intra-op CPU threads (default: all)"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"n in {QUICK_MEMBERS}, fewer rounds, compile only the first env's largest n",
    )
    parser.add_argument("--members", type=int, nargs="+", help=f"ensemble sizes (default {MEMBERS})")
    parser.add_argument("--envs", nargs="+", choices=tuple(ENVS), default=list(ENVS))
    parser.add_argument(
        "--compile",
        choices=COMPILE_MODES,
        help="where to time torch.compile (about a minute of compiling "
        "each on CPU): every (env, n), each env's largest n, the first env's largest n, or nowhere "
        "(default: largest; first with --quick)",
    )
    parser.add_argument("--hidden", type=int, default=HIDDEN, help=f"width of every hidden layer (default {HIDDEN})")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = parser.parse_args(argv)
    for flag, values in (("--threads", [args.threads]), ("--members", args.members or []), ("--hidden", [args.hidden])):
        if any(value < 1 for value in values):
            parser.error(f"{flag} {' '.join(map(str, values))}: every value must be 1 or more.")
    return args


def run(args: argparse.Namespace) -> dict:
    """Time every (env, n, config) of ``args``; returns the report that :func:`main` writes."""
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("--device cuda was asked for but torch.cuda.is_available() is False; use --device cpu.")
    if args.threads < 1:
        raise ValueError(f"--threads must be >= 1, got {args.threads}.")
    torch.set_num_threads(args.threads)
    members = tuple(args.members or (QUICK_MEMBERS if args.quick else MEMBERS))
    compile_mode = args.compile or ("first" if args.quick else "largest")
    warmup, rounds, seconds_per_sample = (2, 3, 0.15) if args.quick else (3, 5, 0.3)
    peak = MatmulPeak(device)
    peak.measure()  # warm-up
    peak.samples.clear()
    rows = []
    for env in args.envs:
        for n in members:
            largest = n == max(members)
            compiled = {"all": True, "largest": largest, "first": largest and env == args.envs[0], "none": False}[
                compile_mode
            ]
            configs = [*EAGER_CONFIGS, COMPILED_CONFIG] if compiled else list(EAGER_CONFIGS)
            start = time.perf_counter()
            rows += measure_group(
                env,
                n,
                configs,
                peak,
                device,
                warmup=warmup,
                rounds=rounds,
                seconds_per_sample=seconds_per_sample,
                hidden=args.hidden,
                batch_size=BATCH_SIZE,
            )
            print(f"{env} n={n}: {time.perf_counter() - start:.0f} s", flush=True)
    peak_flops = statistics.median(peak.samples)
    add_derived(rows, peak_flops)
    command = "python benchmarks/update_throughput.py" + (f" --device {args.device}" if args.device != "cpu" else "")
    command += f" --threads {args.threads}" + (" --quick" if args.quick else "")
    command += (f" --members {' '.join(map(str, args.members))}" if args.members else "") + (
        f" --compile {args.compile}" if args.compile else ""
    )
    command += f" --envs {' '.join(args.envs)}" if list(args.envs) != list(ENVS) else ""
    command += f" --hidden {args.hidden}" if args.hidden != HIDDEN else ""
    return {
        "settings": {
            "device": str(device),
            "threads": args.threads,
            "quick": args.quick,
            "members": list(members),
            "compile": compile_mode,
            "batch_size": BATCH_SIZE,
            "hidden": args.hidden,
            "warmup": warmup,
            "rounds": rounds,
            "command": command,
        },
        "machine": {
            "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "torch": torch.__version__,
            "gpu": torch.cuda.get_device_name(device) if device.type == "cuda" else None,
        },
        "peak_flops": peak_flops,
        "peak_matmul_size": peak.size,
        "peak_samples": peak.samples,
        "results": rows,
        "targets": check_targets(rows),
    }


def main(argv: Sequence[str] | None = None) -> dict:
    """Run the benchmark, print the table, write ``update_throughput.{json,md}`` under ``--out``."""
    args = parse_args(argv)
    report = run(args)
    print_table(report)
    args.out.mkdir(parents=True, exist_ok=True)
    name = "update_throughput" + (f"_hidden{args.hidden}" if args.hidden != HIDDEN else "")
    (args.out / f"{name}.json").write_text(json.dumps(report, indent=2) + "\n")
    (args.out / f"{name}.md").write_text(markdown(report))
    return report


if __name__ == "__main__":
    main()
