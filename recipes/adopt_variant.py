"""Issue 46's adoption rule across the families of task pairs (:mod:`torchrl_esr.report.adoption`).

    python recipes/report.py multirun/expansion_screen_reacher \\
        --reuse benchmarks/results/exploration_compare:esr,esr_plus,rlpd,sac
    python recipes/report.py multirun/expansion_screen_walker \\
        --reuse benchmarks/results/claim_settled:esr,esr_plus,pex,iql --reuse benchmarks/results/claim:rlpd,sac
    python recipes/adopt_variant.py reacher=multirun/expansion_screen_reacher/report/report.json \\
        walker=multirun/expansion_screen_walker/report/report.json --out benchmarks/results/expansion_screen/adoption.md

Prints the selection record (each method's readings, each candidate's unmet conditions, the verdict) and
writes it to ``--out`` when given.
"""

import argparse
import json
import sys
from pathlib import Path

from torchrl_esr.report.adoption import adopt_across_families

CANDIDATES = (
    "esr_pex,esr_pex_copy,esr_pex_reinit,esr_pex_warmup"  # expansion_screen_reacher.yaml's, fixed before the runs
)


def family_report(argument: str) -> tuple[str, dict]:
    """``FAMILY=PATH`` -> (family, the report.json at PATH)."""
    family, sep, path = argument.partition("=")
    if not sep or not family:
        raise argparse.ArgumentTypeError(
            f"{argument!r}: expected FAMILY=PATH/report.json, e.g. reacher=multirun/x/report/report.json"
        )
    if not Path(path).is_file():
        raise argparse.ArgumentTypeError(
            f"{path}: no such report; write it first with python recipes/report.py SWEEP_DIR"
        )
    return family, json.loads(Path(path).read_text())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n")[0], epilog=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "reports", nargs="+", type=family_report, metavar="FAMILY=REPORT_JSON", help="one per family of pairs"
    )
    parser.add_argument("--candidates", default=CANDIDATES, help=f"comma-separated (default: {CANDIDATES})")
    parser.add_argument("--incumbents", default="esr,esr_plus", help="the bar: the better of these on each measure")
    parser.add_argument("--baseline", default="sac", help="P(candidate > BASELINE) of the area must reach --threshold")
    parser.add_argument("--threshold", type=float, default=0.75)
    parser.add_argument("--out", type=Path, help="also write the record here (markdown)")
    args = parser.parse_args(argv)
    try:
        adoption = adopt_across_families(
            dict(args.reports),
            args.candidates.split(","),
            incumbents=tuple(args.incumbents.split(",")),
            baseline=args.baseline,
            threshold=args.threshold,
        )
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    record = adoption.markdown()
    print(record)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(record)
    return 0


if __name__ == "__main__":
    sys.exit(main())
