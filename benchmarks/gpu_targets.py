"""Issue 44's GPU targets as ``{name, value, threshold, met}`` (the format of ``update_throughput.json``'s).

    python benchmarks/gpu_targets.py [--results benchmarks/results/gpu]

Reads what ``benchmarks/gpu_check.sh`` measured under ``--results`` (``update_throughput.json`` of a CUDA
run) and writes ``<results>/targets.json``. A target not measured (no GPU run yet, or seed packing, issue
44's item 3, not built) is present with ``value`` and ``met`` ``null``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

RESULTS = Path(__file__).parent / "results" / "gpu"
UPDATES_PER_S = 1000.0  # the paper-size ESR update with the CUDA graph
PACKED_SLOWDOWN = 1.5  # 5 packed seeds' time per update over one seed's
RUN_HOURS = 3.0  # 1M offline + 250k online updates, 5 seeds packed, projected from the measured rates
PACKING = "needs seed packing (issue 44, item 3), not built"


def _target(case: str, name: str, threshold: float, value: float | None, *, at_least: bool, note: str) -> dict:
    met = None if value is None else (value >= threshold if at_least else value <= threshold)
    return {"case": case, "name": name, "value": value, "threshold": threshold, "met": met, "note": note}


def graph_updates_per_s(results: Path) -> tuple[float | None, str]:
    """The CUDA-graph paper walker offline update's rate in ``results/update_throughput.json``, and where it is from."""
    file = results / "update_throughput.json"
    if not file.exists():
        return None, f"unmeasured: no {file.name} (run benchmarks/gpu_check.sh on a GPU)"
    report = json.loads(file.read_text())
    if not report["settings"]["device"].startswith("cuda"):
        return None, f"unmeasured: {file.name} is of device {report['settings']['device']}"
    rows = [r for r in report["results"] if (r["case"], r["config"]) == ("paper_walker", "esr_offline_compiled")]
    if not rows:
        return None, f"unmeasured: {file.name} has no paper_walker esr_offline_compiled row (run it with --compile)"
    return rows[0]["updates_per_s"], f"{file.name}, {report['machine']['gpu']}"


def targets(results: Path) -> list[dict]:
    rate, source = graph_updates_per_s(results)
    return [
        _target(
            "paper_walker",
            "ESR offline update with the CUDA graph (compile=true), updates/s, >=",
            UPDATES_PER_S,
            rate,
            at_least=True,
            note=source,
        ),
        _target(
            "paper_walker",
            "5 packed seeds' time per update / one seed's, <=",
            PACKED_SLOWDOWN,
            None,
            at_least=False,
            note=f"unmeasured: {PACKING}",
        ),
        _target(
            "paper_walker",
            "a paper-scale walker run (1M offline + 250k online, 5 seeds packed) projected, hours, <=",
            RUN_HOURS,
            None,
            at_least=False,
            note=f"unmeasured: {PACKING}",
        ),
    ]


def main(argv: Sequence[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=RESULTS, help="gpu_check.sh's folder (benchmarks/results/gpu)")
    args = parser.parse_args(argv)
    found = targets(args.results)
    args.results.mkdir(parents=True, exist_ok=True)
    (args.results / "targets.json").write_text(json.dumps({"targets": found}, indent=2) + "\n")
    for target in found:
        print(f"{target['name']} {target['threshold']}: {target['value']} (met: {target['met']}; {target['note']})")
    return found


if __name__ == "__main__":
    main()
