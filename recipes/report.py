"""One report for a sweep of the recipe: ``python recipes/report.py SWEEP_DIR [--out DIR]``.

    python recipes/esr_o2o.py -m experiment=reward_gap         # a grid: one folder per point under multirun/reward_gap
    python recipes/report.py multirun/reward_gap               # writes multirun/reward_gap/report/
    python recipes/report.py multirun/reward_gap --out results/rg --reps 5000

Reads every run folder under SWEEP_DIR (``summary.json``, ``config.yaml``, ``overrides.yaml``), or the
runs packed in an archive's ``runs.tar.xz`` (:mod:`torchrl_esr.report.archive`), and the sweep's
``multirun.yaml``, and writes under ``--out`` (default ``SWEEP_DIR/report``; where that report is
committed to git, as under ``benchmarks/results/``, ``reports/<name of SWEEP_DIR>/`` instead, saying so:
``--out SWEEP_DIR/report`` rewrites the committed one):

- ``report.md``: the table "offline score on M_i -> online score on M_j" per pair, data level and
  method (IQM [95% stratified-bootstrap CI] over seeds), the same for the area under the online
  curve, the probability of improvement of every ESR row over every other method (of the final
  score and of the area), the learning curves, the finished runs one by one, and every missing,
  running, stopped or failed grid point;
- ``report.json``: the same numbers, every grid point with its status, the curves' IQM and CI;
- ``curves/<pair>__<level>.png``: IQM online learning curves with shaded confidence intervals, and
  ``curves/all_shared.png`` with every pair and level pooled (IQM over the (pair, seed) runs);
- with ``--settling``, ``settling.md``: whether each method's pre-training has settled (its offline
  score and temperature flat over the last 20% of its steps, :mod:`torchrl_esr.report.settling`);
- with ``--select-against METHOD``, ``selection.md``: the pre-registered choice among the other
  methods against METHOD (:mod:`torchrl_esr.report.selection`), also printed;
- with ``--coverage``, ``coverage.md`` and ``coverage.png``: a data-coverage sweep's scores per data
  level and method, and the paper's coverage readings, each judged on them
  (:mod:`torchrl_esr.report.coverage`).

``--reuse OTHER:METHOD[,METHOD...]`` (repeatable) counts the finished runs of those methods in another
sweep or archive as this sweep's, in every table, curve and list, and ``report.md`` says so: for
methods that do not pre-train, whose runs do not depend on an offline budget this sweep varies. A
reused run whose online phase differs from this sweep's runs' (env pair, dataset, ``finetune``,
``eval``, ``network``, scale), a method of this sweep's own grid, or one without a finished run there
is refused, naming the setting (:mod:`torchrl_esr.report.reuse`):

    python recipes/report.py benchmarks/results/claim_settled --reuse benchmarks/results/claim:rlpd,sac

With ``--status`` it writes nothing and prints, in seconds even for a large sweep, each method's
grid points by status and about how long the rest will take (:mod:`torchrl_esr.report.status`):

    python recipes/report.py multirun/exploration_compare --status

Exit status: 0, or with ``--strict`` 1 when some grid point has not finished; 2 for a refused
argument, sweep or reuse.
See :mod:`torchrl_esr.report.grid` for what counts as missing, running, stopped and failed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

import torch
import yaml

from torchrl_esr.report.aggregate import DEFAULT_CONFIDENCE, DEFAULT_REPS
from torchrl_esr.report.archive import PackError
from torchrl_esr.report.coverage import CoverageScores, task_names, write_coverage
from torchrl_esr.report.grid import MULTIRUN_FILE, UNFINISHED, Sweep, scan_sweep
from torchrl_esr.report.reuse import Reuse, ReuseError, parse_reuse, reuse_runs
from torchrl_esr.report.selection import select_variant
from torchrl_esr.report.settling import format_settling, method_settling, read_settling
from torchrl_esr.report.status import format_progress, grid_progress, launcher_jobs
from torchrl_esr.report.writing import write_sweep_report
from torchrl_esr.third_party import quiet_console


def _replications(text: str) -> int:
    reps = int(text)
    if reps < 1:
        raise argparse.ArgumentTypeError(f"{reps}: give 1 or more bootstrap replications (default {DEFAULT_REPS})")
    return reps


def _coverage(text: str) -> float:
    confidence = float(text)
    if not 0 < confidence < 1:
        raise argparse.ArgumentTypeError(f"{confidence}: give a coverage in (0, 1), e.g. {DEFAULT_CONFIDENCE}")
    return confidence


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__
    )
    parser.add_argument("sweep_dir", type=Path, help="the sweep folder (hydra.sweep.dir)")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder; default SWEEP_DIR/report (reports/NAME if that is committed)",
    )
    parser.add_argument("--reps", type=_replications, default=DEFAULT_REPS, help="bootstrap replications")
    parser.add_argument("--confidence", type=_coverage, default=DEFAULT_CONFIDENCE, help="coverage of the intervals")
    parser.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    parser.add_argument("--strict", action="store_true", help="exit 1 when some grid point has not finished")
    parser.add_argument("--quiet", action="store_true", help="do not print the report")
    parser.add_argument(
        "--status", action="store_true", help="print how far the grid has got and the time left; write nothing"
    )
    parser.add_argument(
        "--jobs", type=int, default=None, help="with --status: jobs at once; default: the sweep's launcher's"
    )
    parser.add_argument(
        "--settling",
        action="store_true",
        help="also write settling.md: whether each method's pre-training settled (torchrl_esr.report.settling)",
    )
    parser.add_argument(
        "--coverage",
        action="store_true",
        help="also write coverage.md and coverage.png: the paper's data-coverage readings judged on the sweep",
    )
    parser.add_argument(
        "--reuse",
        metavar="SWEEP:METHOD[,METHOD...]",
        action="append",
        default=[],
        help="count the finished runs of METHOD in another sweep or archive as this sweep's (repeatable)",
    )
    parser.add_argument(
        "--select-against",
        metavar="METHOD",
        default=None,
        help="apply the pre-registered choice (docs/method.md section 2.9) of a variant over METHOD",
    )
    return parser.parse_args(argv)


def print_status(sweep, jobs: int | None) -> int:
    if jobs is None:
        multirun = sweep.path / MULTIRUN_FILE
        jobs = launcher_jobs(yaml.safe_load(multirun.read_text()) if multirun.is_file() else None)
    if jobs < 1:
        print(f"--jobs {jobs}: give the number of runs at once, 1 or more.", file=sys.stderr)
        return 2
    print(format_progress(grid_progress(sweep, torch.backends.cpu.get_cpu_capability()), jobs))
    return 0


def is_committed(path: Path) -> bool:
    """Whether git tracks ``path`` (False outside a git checkout or without git)."""
    if not path.parent.is_dir():
        return False
    try:
        found = subprocess.run(
            ["git", "ls-files", "--error-unmatch", path.name], cwd=path.parent, capture_output=True, check=False
        )
    except OSError:
        return False
    return found.returncode == 0


def output_folder(sweep_dir: Path, out: Path | None) -> tuple[Path, str]:
    """Where the report goes and what the last line says about it: ``out`` if given, else
    ``SWEEP_DIR/report``, or ``reports/<name>`` where that report is committed (a look at a committed
    grid leaves it as it is)."""
    if out is not None:
        return out, " (replacing the report there)" if (out / "report.md").exists() else ""
    default = sweep_dir / "report"
    if is_committed(default / "report.md"):
        elsewhere = Path("reports") / sweep_dir.resolve().name
        return elsewhere, f" ({default} is committed, so this report went to {elsewhere}; --out {default} rewrites it)"
    return default, " (replacing the report there)" if (default / "report.md").exists() else ""


_WHAT_TO_PASS = "pass a grid's sweep folder (multirun/<experiment>) or its archive (benchmarks/results/<experiment>)."


def with_reused_runs(sweep: Sweep, specs: Sequence[str]) -> tuple[Sweep, list[Reuse]]:
    """``sweep`` with the runs each ``--reuse`` spec names; raises ReuseError or PackError on a refusal."""
    reused = []
    for spec in specs:
        reuse = parse_reuse(spec)
        if not reuse.sweep.is_dir():
            raise ReuseError(f"--reuse {spec}: {reuse.sweep}: no such folder; {_WHAT_TO_PASS}")
        sweep, reuse = reuse_runs(sweep, reuse, scan_sweep(reuse.sweep))
        reused.append(reuse)
    return sweep, reused


def write_coverage_report(data: dict, tasks: tuple[str, str], out: Path, args, command: str) -> int:
    """Write coverage.md and coverage.png beside the report; 2 (and why, on stderr) for a sweep it cannot read."""
    try:
        scores = CoverageScores(data, reps=args.reps, confidence=args.confidence, seed=args.seed)
    except ValueError as err:
        print(err, file=sys.stderr)
        return 2
    coverage = write_coverage(scores, tasks, out, command=command)
    if not args.quiet:
        print(coverage)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    quiet_console()
    args = parse_args(argv)
    out, where = output_folder(args.sweep_dir, args.out)
    if not args.sweep_dir.is_dir():
        print(f"{args.sweep_dir}: no such folder; {_WHAT_TO_PASS}", file=sys.stderr)
        return 2
    try:
        own = scan_sweep(args.sweep_dir, skip=out)
        sweep, reused = with_reused_runs(own, args.reuse)
    except (PackError, ReuseError) as err:
        print(err, file=sys.stderr)
        return 2
    if not sweep.records:
        print(
            f"{args.sweep_dir}: no run folders and no multirun.yaml, nothing to report; {_WHAT_TO_PASS}",
            file=sys.stderr,
        )
        return 2
    if args.status:
        return print_status(own, args.jobs)
    methods = sorted({record.point.method for record in sweep.records})
    if args.select_against is not None and args.select_against not in methods:
        print(
            f"--select-against {args.select_against}: not a method of {args.sweep_dir} "
            f"(its methods: {', '.join(methods)}); name one of them.",
            file=sys.stderr,
        )
        return 2
    command = "python recipes/report.py " + " ".join(argv)
    text, data = write_sweep_report(
        sweep,
        out,
        reps=args.reps,
        confidence=args.confidence,
        seed=args.seed,
        command=command,
        reused=reused,
    )
    if not args.quiet:
        print(text)
    if args.select_against is not None:
        selection = select_variant(data, args.select_against).markdown()
        (out / "selection.md").write_text(selection)
        print(selection)
    if args.settling:
        settling = format_settling(method_settling(read_settling(own), seed=args.seed))
        (out / "settling.md").write_text(settling)
        print(settling)
    if args.coverage and write_coverage_report(data, task_names(sweep), out, args, command) != 0:
        return 2
    counts = data["counts"]
    print(
        f"wrote {out}/report.md, report.json and {len(data['curves'])} curve PNGs{where}; "
        + ", ".join(f"{n} {status}" for status, n in counts.items())
    )
    unfinished = sum(counts[status] for status in UNFINISHED)
    return 1 if args.strict and unfinished else 0


if __name__ == "__main__":
    sys.exit(main())
