"""Reward-gap comparison: offline pre-training on M_i, online fine-tuning on M_j, over seeds.

    MUJOCO_GL=disable python benchmarks/reward_gap.py                # reacher, 6 methods, 5 seeds, scale=small
    MUJOCO_GL=disable python benchmarks/reward_gap.py --quick        # reacher, esr and sac, 3 seeds
    MUJOCO_GL=disable python benchmarks/reward_gap.py --envs reacher walker_run_jump --algos esr iql --seeds 5
    MUJOCO_GL=disable python benchmarks/reward_gap.py --extra finetune.frames=5000 eval.episodes=2

For every (env, algo, seed) the script runs ``python recipes/esr_o2o.py env=<env> algo=<algo>
scale=<scale> seed=<seed> run_dir=<runs-dir>/<env>/<algo>/seed<seed> [extra]`` as a
subprocess, one after the other. One run is one pre-training and the fine-tuning that starts
from it (the offline score is that pre-trained agent's on M_i, the online score the fine-tuned
agent's on M_j). A run whose ``summary.json`` exists is not run again, after checking that its
``config.yaml`` is the one these settings give (otherwise the script stops: a finished run of
other settings would be mixed into the table); a run folder without ``summary.json`` (an
interrupted run) is continued with ``resume=true``. So a killed benchmark continues where it
stopped when started again with the same arguments. A run that fails is reported with the end
of its log; the others still run, and the report says which runs are missing.

Every run gets ``dataset.collect_if_missing=true`` (``--extra`` can override it), so the first
run of an env collects M_i's dataset with the recipe's collector and the other runs reuse it.
Its collection time is part of that run's wall time.

Score of a run: the ``score`` entry of an evaluation where the env family has one (success x
100, AntMaze and Meta-World), else ``return`` (DMC). Offline score: the last evaluation on M_i
(``summary["offline"]["score"]``; none for methods without pre-training, e.g. SAC). Online score:
the last evaluation on M_j. The learning curve is the score at every online evaluation, and its
mean over the evaluations (the normalised area under the curve) is tabulated too.

Aggregation (``torchrl_esr.report``, rliable): per algo and env, the interquartile mean (IQM) over
seeds with its 95% stratified-bootstrap confidence interval; with several envs also over envs.
Writes under ``--out`` (default ``benchmarks/results``):

- ``reward_gap.md``: the table "offline score -> online score", the area-under-curve table,
  per-run numbers and wall times;
- ``reward_gap.json``: settings, per-run scores and curves, the aggregates and wall times;
- ``reward_gap.<env>.png``: IQM online learning curves with shaded confidence intervals.

Nothing in the tables is typed in: they are computed from the runs' ``summary.json`` files.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
import yaml

from torchrl_esr.report import (
    aggregate_curves,
    format_score_table,
    plot_aggregate_curves,
    score_summary,
)
from torchrl_esr.train.run_dir import RESUMABLE_CHANGES
from torchrl_esr.train.run_dir import config_differences as run_config_differences

REPO = Path(__file__).resolve().parents[1]
RECIPE = REPO / "recipes" / "esr_o2o.py"
CONFIG_DIR = REPO / "recipes" / "config"
DEFAULT_ALGOS = ("esr", "esr_vanilla", "iql", "rlpd", "pex", "sac")
QUICK_ALGOS = ("esr", "sac")
DEFAULT_SEEDS = 5
QUICK_SEEDS = 3
BASE_OVERRIDES = ("dataset.collect_if_missing=true", "progress=false")
# Config keys that may differ between a finished run and the settings that would make it again.
IGNORED_KEYS = RESUMABLE_CHANGES | {"run_dir", "resume"}
METRICS = ("score", "return")  # the first one an evaluation has is the run's score
LOG_NAME = "recipe.log"
LOG_TAIL = 3000


@dataclass(frozen=True)
class Run:
    """One (env, algo, seed) run of the recipe and its folder."""

    env: str
    algo: str
    seed: int
    path: Path

    @property
    def label(self) -> str:
        return f"{self.env}/{self.algo}/seed{self.seed}"

    @property
    def summary_file(self) -> Path:
        return self.path / "summary.json"

    def overrides(self, scale: str, extra: Sequence[str]) -> list[str]:
        """The recipe's command-line overrides for this run (``extra`` last, so it wins)."""
        return [
            f"env={self.env}",
            f"algo={self.algo}",
            f"scale={scale}",
            f"seed={self.seed}",
            f"run_dir={self.path}",
            *BASE_OVERRIDES,
            *extra,
        ]


def plan(envs: Sequence[str], algos: Sequence[str], seeds: int, runs_dir: Path) -> list[Run]:
    """Every run of the benchmark, env by env, algo by algo, seed by seed."""
    if seeds < 1:
        raise ValueError(f"--seeds must be >= 1; got {seeds}")
    runs_dir = Path(runs_dir).resolve()
    return [
        Run(env, algo, seed, runs_dir / env / algo / f"seed{seed}")
        for env in envs
        for algo in algos
        for seed in range(seeds)
    ]


# ------------------------------------------------------------------ running
def expected_config(overrides: Sequence[str]) -> dict:
    """The resolved config the recipe makes from ``overrides`` (as it writes it to config.yaml)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name="esr_o2o", overrides=list(overrides))
    return OmegaConf.to_container(cfg, resolve=True)


def config_differences(saved: dict, expected: dict) -> list[str]:
    """``"key: saved -> expected"`` for every setting that differs, ignoring :data:`IGNORED_KEYS`."""
    return run_config_differences(saved, expected, ignore=IGNORED_KEYS)


def check_finished_run(run: Run, overrides: Sequence[str]) -> None:
    """Raise if the finished ``run`` was made with other settings than ``overrides`` give."""
    config_file = run.path / "config.yaml"
    if not config_file.is_file():
        raise RuntimeError(f"{run.summary_file} exists but {config_file} does not; delete {run.path} to run it again.")
    changed = config_differences(yaml.safe_load(config_file.read_text()), expected_config(overrides))
    if changed:
        raise RuntimeError(
            f"The finished run {run.path} was made with other settings: "
            + "; ".join(changed)
            + ". Use the settings it was made with, another --runs-dir, or delete the folder to run it again."
        )


def launch(overrides: Sequence[str], log_file: Path) -> int:
    """Run the recipe with ``overrides`` in a subprocess, appending its output to ``log_file``."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "disable"), "RL_WARNINGS": "False"}
    log_file.parent.mkdir(parents=True, exist_ok=True)
    with log_file.open("a") as log:
        log.write(f"$ {sys.executable} {RECIPE} {' '.join(overrides)}\n")
        log.flush()
        return subprocess.run(
            [sys.executable, str(RECIPE), *overrides], cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT
        ).returncode


def run_all(
    runs: Sequence[Run], scale: str, extra: Sequence[str], launcher: Callable[[Sequence[str], Path], int] = launch
) -> dict[str, list[str]]:
    """Run every run that has no ``summary.json`` yet; returns ``{"ran", "skipped", "failed"}`` labels."""
    outcome: dict[str, list[str]] = {"ran": [], "skipped": [], "failed": []}
    for index, run in enumerate(runs, start=1):
        overrides = run.overrides(scale, extra)
        head = f"[{index}/{len(runs)}] {run.label}"
        if run.summary_file.exists():
            check_finished_run(run, overrides)
            outcome["skipped"].append(run.label)
            print(f"{head}: finished before, skipped", flush=True)
            continue
        if (run.path / "config.yaml").exists():
            overrides.append("resume=true")  # an interrupted run: continue it
        started = time.perf_counter()
        code = launcher(overrides, run.path / LOG_NAME)
        seconds = time.perf_counter() - started
        if code == 0 and run.summary_file.exists():
            outcome["ran"].append(run.label)
            print(f"{head}: done in {seconds:.0f} s", flush=True)
        else:
            outcome["failed"].append(run.label)
            log = run.path / LOG_NAME
            tail = log.read_text()[-LOG_TAIL:] if log.exists() else "(no log)"
            print(f"{head}: FAILED (exit code {code}) after {seconds:.0f} s; end of {log}:\n{tail}", flush=True)
    return outcome


# ------------------------------------------------------------------ aggregating
def run_score(metrics: dict) -> float:
    """The headline number of one evaluation: its first metric of :data:`METRICS`."""
    for name in METRICS:
        if name in metrics:
            return float(metrics[name])
    raise ValueError(f"an evaluation has none of {METRICS}: {sorted(metrics)}")


def read_runs(runs: Sequence[Run]) -> list[dict]:
    """Per finished run: its scores, online curve and timings from ``summary.json``."""
    rows = []
    for run in runs:
        if not run.summary_file.exists():
            continue
        summary = json.loads(run.summary_file.read_text())
        offline, online = summary["offline"], summary["online"]
        if online["score"] is None:
            raise ValueError(f"{run.summary_file} has no online evaluation; was finetune.frames 0?")
        rows.append(
            {
                "env": run.env,
                "algo": run.algo,
                "seed": run.seed,
                "offline": None if offline["score"] is None else run_score(offline["score"]),
                "online": run_score(online["score"]),
                "curve_steps": [int(step) for step, _ in online["evals"]],
                "curve": [run_score(metrics) for _, metrics in online["evals"]],
                "offline_seconds": offline["seconds"],
                "online_seconds": online["seconds"],
                "process_seconds": summary["process_seconds"],
            }
        )
    return rows


def score_results(rows: Sequence[dict], key: Callable[[dict], float | None]) -> dict:
    """``{algo: {env: {"offline": [...] or None, "online": [...]}}}`` for ``score_summary``.

    ``key(row)`` gives the online number of a run (final score, or mean over the curve).
    """
    results: dict = {}
    for row in rows:
        cell = results.setdefault(row["algo"], {}).setdefault(row["env"], {"offline": [], "online": []})
        cell["online"].append(key(row))
        if row["offline"] is not None:
            cell["offline"].append(row["offline"])
    for per_env in results.values():
        for cell in per_env.values():
            if not cell["offline"]:
                cell["offline"] = None  # no pre-training (e.g. SAC from scratch)
    return results


def curves_of(rows: Sequence[dict], env: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``(steps [k], {algo: scores [seeds, 1, k]})`` of one env; every run must share the steps."""
    rows = [row for row in rows if row["env"] == env]
    steps = rows[0]["curve_steps"]
    different = [f"{r['algo']}/seed{r['seed']}: {r['curve_steps']}" for r in rows if r["curve_steps"] != steps]
    if different:
        raise ValueError(
            f"the online evaluations of {env} are at different steps ({rows[0]['algo']}/seed{rows[0]['seed']}: "
            f"{steps}; " + "; ".join(different) + "); run every algo with the same finetune.frames and eval_every"
        )
    curves: dict[str, list] = {}
    for row in rows:
        curves.setdefault(row["algo"], []).append(row["curve"])
    return np.asarray(steps), {algo: np.asarray(c)[:, None, :] for algo, c in curves.items()}  # [seeds, 1, k]


def _per_run_table(rows: Sequence[dict]) -> str:
    lines = [
        "| env | algo | seed | offline score | online score | online curve | offline s | online s | process s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        offline = "—" if r["offline"] is None else f"{r['offline']:.1f}"
        curve = ", ".join(f"{v:.1f}" for v in r["curve"])
        lines.append(
            f"| {r['env']} | {r['algo']} | {r['seed']} | {offline} | {r['online']:.1f} | {curve} | "
            f"{r['offline_seconds']:.0f} | {r['online_seconds']:.0f} | {r['process_seconds']:.0f} |"
        )
    return "\n".join(lines)


def report(
    rows: Sequence[dict], settings: dict, out: Path, *, reps: int, wall_seconds: float, missing: Sequence[str] = ()
) -> tuple[str, dict]:
    """Aggregate ``rows`` (from :func:`read_runs`) and write ``reward_gap.{md,json}`` and the curves.

    Returns the Markdown text and the JSON dict that were written.
    """
    if not rows:
        raise ValueError("no finished runs to aggregate; every run failed or none was planned")
    out.mkdir(parents=True, exist_ok=True)
    final = score_summary(score_results(rows, lambda r: r["online"]), reps=reps)
    area = score_summary(score_results(rows, lambda r: float(np.mean(r["curve"]))), reps=reps)
    curve_json, figures = {}, []
    for env in final["envs"]:
        steps, curves = curves_of(rows, env)
        png = out / f"reward_gap.{env}.png"
        plot_aggregate_curves(
            curves, steps, png, title=f"{env}: online fine-tuning on M_j", ylabel="IQM evaluation score", reps=reps
        )
        figures.append(png.name)
        curve_json[env] = {
            "steps": steps.tolist(),
            "algos": {
                algo: {"iqm": agg.iqm.tolist(), "ci": agg.ci.tolist(), "seeds": agg.seeds}
                for algo, agg in aggregate_curves(curves, reps=reps).items()
            },
        }
    run_seconds = sum(r["process_seconds"] for r in rows)
    data = {
        "settings": settings,
        "wall_seconds": wall_seconds,
        "sum_of_run_seconds": run_seconds,
        "missing_runs": list(missing),
        "final": final,
        "area_under_curve": area,
        "curves": curve_json,
        "runs": list(rows),
    }
    (out / "reward_gap.json").write_text(json.dumps(data, indent=2))

    command = "python benchmarks/reward_gap.py " + " ".join(settings["argv"])
    text = "\n".join(
        [
            f"# Reward gap: offline score on M_i → online score on M_j (scale={settings['scale']})",
            "",
            f"`{command.strip()}`; score = evaluation `score` where the family has one, else `return`.",
            "",
            format_score_table(final),
            "",
            "## Online score averaged over the online evaluations (area under the learning curve)",
            "",
            format_score_table(area),
            "",
            *[f"![learning curves]({name})" for name in figures],
            "",
            "## Runs",
            "",
            _per_run_table(rows),
            "",
            f"Missing runs (failed or not run): {', '.join(missing) if missing else 'none'}.",
            f"Wall time of this invocation: {wall_seconds:.0f} s; sum of the runs' process times: {run_seconds:.0f} s"
            f" ({run_seconds / 3600:.2f} h).",
            "",
        ]
    )
    (out / "reward_gap.md").write_text(text)
    return text, data


# ------------------------------------------------------------------ command line
def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--envs", nargs="+", default=["reacher"], help="env pairs (recipes/config/env)")
    parser.add_argument(
        "--algos", nargs="+", default=None, help=f"methods (recipes/config/algo); default {' '.join(DEFAULT_ALGOS)}"
    )
    parser.add_argument("--seeds", type=int, default=None, help=f"seeds 0..N-1; default {DEFAULT_SEEDS}")
    parser.add_argument(
        "--quick",
        action="store_true",
        help=f"{QUICK_SEEDS} seeds, {' and '.join(QUICK_ALGOS)} only (unless --seeds/--algos say otherwise)",
    )
    parser.add_argument("--scale", default="small", help="recipe scale: demo | small | paper")
    parser.add_argument("--extra", nargs="+", default=[], metavar="KEY=VALUE", help="overrides passed to every run")
    parser.add_argument("--runs-dir", type=Path, default=REPO / "benchmarks" / "results" / "reward_gap_runs")
    parser.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap replications")
    args = parser.parse_args(argv)
    args.algos = args.algos or list(QUICK_ALGOS if args.quick else DEFAULT_ALGOS)
    if args.seeds is None:
        args.seeds = QUICK_SEEDS if args.quick else DEFAULT_SEEDS
    bad = [item for item in args.extra if "=" not in item]
    if bad:
        parser.error(f"--extra takes KEY=VALUE overrides, e.g. finetune.frames=5000; got {bad}")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the missing runs, aggregate all finished ones, print the table; 1 if a run is missing."""
    started = time.perf_counter()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(argv)
    runs = plan(args.envs, args.algos, args.seeds, args.runs_dir)
    outcome = run_all(runs, args.scale, args.extra)
    rows = read_runs(runs)
    finished = {f"{r['env']}/{r['algo']}/seed{r['seed']}" for r in rows}
    missing = [run.label for run in runs if run.label not in finished]
    settings = {
        "argv": argv,
        "envs": args.envs,
        "algos": args.algos,
        "seeds": args.seeds,
        "scale": args.scale,
        "extra": args.extra,
        "base_overrides": list(BASE_OVERRIDES),
        "runs_dir": str(args.runs_dir),
        "ran": outcome["ran"],
        "skipped": outcome["skipped"],
        "failed": outcome["failed"],
    }
    wall = time.perf_counter() - started
    text, _ = report(rows, settings, args.out, reps=args.reps, wall_seconds=wall, missing=missing)
    print(text)
    wall = time.perf_counter() - started
    print(
        f"total wall time: {wall:.0f} s ({wall / 60:.1f} min); "
        f"{len(outcome['ran'])} ran, {len(outcome['skipped'])} skipped, {len(missing)} missing"
    )
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
