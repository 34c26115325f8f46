"""Issue 44's GPU targets as ``{name, value, threshold, met}`` (the format of ``update_throughput.json``'s).

    python benchmarks/gpu_targets.py [--results benchmarks/results/gpu]

Reads what ``benchmarks/gpu_check.sh`` measured under ``--results`` (``update_throughput.json`` of a CUDA
run; ``seed_packing_k1.json`` and ``seed_packing_k5.json``, ``benchmarks/seed_packing.py`` at paper walker
sizes) and writes ``<results>/targets.json``. A target not measured (no GPU run yet) is present with
``value`` and ``met`` ``null``. The run projection counts the updates alone (5 seeds packed: 1M offline and
250k online fused updates at the measured rates), not env steps or evaluations.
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
OFFLINE_UPDATES, ONLINE_UPDATES = 1_000_000, 250_000  # the paper's walker budgets (UTD 1)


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


def packed_ms(results: Path, seeds: int) -> tuple[dict[str, dict] | None, str]:
    """``seed_packing.py``'s CUDA rows at paper walker sizes for ``seeds``, by phase, and where they are from."""
    file = results / f"seed_packing_k{seeds}.json"
    if not file.exists():
        return None, f"unmeasured: no {file.name} (run benchmarks/gpu_check.sh on a GPU)"
    report = json.loads(file.read_text())
    if report["device"] == "cpu":
        return None, f"unmeasured: {file.name} is of the CPU"
    rows = {r["phase"]: r for r in report["rows"] if r["case"] == "paper_walker"}
    if set(rows) != {"offline", "online"}:
        return None, f"unmeasured: {file.name} has no paper_walker rows"
    return rows, f"{file.name}, {report['device']}"


def packing_figures(results: Path) -> tuple[float | None, float | None, str]:
    """5 packed seeds' time per update over one seed's (offline), the projected hours of a 5-seed paper walker
    run's updates, and the source."""
    one, source_one = packed_ms(results, 1)
    five, source_five = packed_ms(results, 5)
    if one is None or five is None:
        return None, None, source_one if one is None else source_five
    slowdown = five["offline"]["packed_ms"] / one["offline"]["separate_ms"]
    hours = (OFFLINE_UPDATES * five["offline"]["packed_ms"] + ONLINE_UPDATES * five["online"]["packed_ms"]) / 3.6e6
    return slowdown, hours, f"{source_one}; {source_five}"


def targets(results: Path) -> list[dict]:
    rate, source = graph_updates_per_s(results)
    slowdown, hours, packing = packing_figures(results)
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
            slowdown,
            at_least=False,
            note=packing,
        ),
        _target(
            "paper_walker",
            "a paper-scale walker run (1M offline + 250k online, 5 seeds packed) projected, hours, <=",
            RUN_HOURS,
            hours,
            at_least=False,
            note=f"{packing} (the updates alone)" if hours is not None else packing,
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
