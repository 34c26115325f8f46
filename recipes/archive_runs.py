"""Keep a grid's finished runs across machines (see :mod:`torchrl_esr.report.archive`).

    python recipes/archive_runs.py multirun/reward_gap benchmarks/results/reward_gap            # after runs finish
    python recipes/archive_runs.py --restore benchmarks/results/reward_gap multirun/reward_gap  # on a new machine
    python recipes/archive_runs.py --restore benchmarks/results/reward_gap multirun/my_grid \
        --only algo=esr                                # another grid's points that this one already ran

The first adds each newly finished run's summary, configs and CSV metrics (no checkpoints) to
the archive's one packed file, ``runs.tar.xz`` (runs already in it keep their files; an
evaluation written since by ``recipes/evaluate_run.py`` joins its run), and
copies the sweep's multirun.yaml, to be committed; the second unpacks them into a sweep folder,
so the same grid command trains only the points that have not finished. ``--only`` restores
the runs whose overrides hold all of the given ones (and not the archive's multirun.yaml): the
target grid skips them when their settings equal its own, and refuses them, naming the
differences, otherwise.
"""

import argparse

from torchrl_esr.report.archive import PackError, archive_finished_runs, restore_finished_runs


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("source", help="the sweep folder (or, with --restore, the archive)")
    parser.add_argument("destination", help="the archive (or, with --restore, the sweep folder)")
    parser.add_argument("--restore", action="store_true", help="unpack an archive into a sweep folder")
    parser.add_argument("--only", nargs="+", default=[], metavar="KEY=VALUE",
                        help="with --restore: only the runs whose overrides hold all of these")  # fmt: skip
    args = parser.parse_args(argv)
    if args.only and not args.restore:
        parser.error("--only selects runs to restore; give it with --restore")
    try:
        if args.restore:
            copied = restore_finished_runs(args.source, args.destination, only=args.only)
            print(f"{len(copied)} finished run(s) unpacked into {args.destination}" + _listed(copied))
            return
        archived = archive_finished_runs(args.source, args.destination)
    except (FileNotFoundError, PackError) as err:
        parser.error(str(err))
    print(f"{len(archived.added)} finished run(s) added to the pack of {args.destination}" + _listed(archived.added))
    for run, files in archived.completed.items():
        print(f"  {run}: packed already; its {', '.join(files)} added")


def _listed(runs) -> str:
    return "".join(f"\n  {run}" for run in runs)


if __name__ == "__main__":
    main()
