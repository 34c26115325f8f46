"""The GPU check's parts that run without a GPU: the script's syntax and its stop without CUDA, the targets
file with unmeasured targets present, and the device comparison's bookkeeping (its "CUDA" on the CPU)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "benchmarks" / "gpu_check.sh"
CPU = torch.device("cpu")


@pytest.fixture(scope="module")
def targets(load_benchmark):
    return load_benchmark("gpu_targets")


def test_the_script_parses():
    assert subprocess.run(["bash", "-n", str(SCRIPT)], capture_output=True).returncode == 0


@pytest.mark.skipif(torch.cuda.is_available(), reason="a machine without CUDA")
def test_without_cuda_the_script_stops_at_once_naming_the_fix_and_writes_nothing(tmp_path):
    out = tmp_path / "gpu"
    result = subprocess.run(
        ["bash", str(SCRIPT), str(out)], env={"PATH": "/usr/bin:/bin", "PYTHON": sys.executable},
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 3, result.stderr[-2000:]
    assert result.stderr.startswith("gpu_check.sh needs CUDA") and "Fix: run it on a machine with an NVIDIA GPU" in (
        result.stderr
    )
    assert not out.exists()


def test_the_targets_are_present_unmeasured_until_a_gpu_run(targets, tmp_path):
    found = targets.main(["--results", str(tmp_path)])
    written = json.loads((tmp_path / "targets.json").read_text())["targets"]
    assert written == found and len(found) == 3
    assert all(t["value"] is None and t["met"] is None and t["threshold"] > 0 for t in found)
    assert {"name", "value", "threshold", "met"} <= set(found[0])


def test_a_cuda_runs_rate_fills_its_target(targets, tmp_path):
    report = {
        "settings": {"device": "cuda"},
        "machine": {"gpu": "NVIDIA H100"},
        "results": [{"case": "paper_walker", "config": "esr_offline_compiled", "updates_per_s": 1234.5}],
    }
    (tmp_path / "update_throughput.json").write_text(json.dumps(report))
    graph, *packing = targets.main(["--results", str(tmp_path)])
    assert graph["value"] == 1234.5 and graph["met"] is True and "NVIDIA H100" in graph["note"]
    assert all(t["met"] is None for t in packing)  # no packed seeds measured on the GPU yet


def test_packed_seeds_measured_on_a_gpu_fill_their_targets(targets, tmp_path):
    def write(seeds: int, separate_ms: float, offline_ms: float, online_ms: float, device: str = "NVIDIA H100"):
        rows = [
            {"case": "paper_walker", "phase": "offline", "separate_ms": separate_ms, "packed_ms": offline_ms},
            {"case": "paper_walker", "phase": "online", "separate_ms": separate_ms, "packed_ms": online_ms},
        ]
        (tmp_path / f"seed_packing_k{seeds}.json").write_text(json.dumps({"device": device, "rows": rows}))

    write(1, separate_ms=2.0, offline_ms=2.0, online_ms=1.5)
    write(5, separate_ms=10.0, offline_ms=2.5, online_ms=2.0)
    _, slowdown, hours = targets.main(["--results", str(tmp_path)])
    assert slowdown["value"] == pytest.approx(1.25) and slowdown["met"] is True
    assert hours["value"] == pytest.approx((1e6 * 2.5 + 2.5e5 * 2.0) / 3.6e6) and hours["met"] is True
    write(5, separate_ms=10.0, offline_ms=2.5, online_ms=2.0, device="cpu")  # a CPU run fills nothing
    assert all(t["value"] is None for t in targets.main(["--results", str(tmp_path)])[1:])


def test_the_device_comparison_shares_weights_batches_and_noise(load_benchmark, monkeypatch):
    """Its "CUDA" learners on the CPU: eager equals the CPU learner exactly, the compiled one to rounding."""
    ut = load_benchmark("update_throughput")
    compare = load_benchmark("device_compare")
    monkeypatch.setattr(ut, "BATCH_SIZE", 16)
    values = compare.first_updates(2, ut.Case("tiny", 4, 2, 2, 8), CPU)
    assert set(values["cpu"]) == {f"{phase}/{key}" for phase in ("offline", "online") for key in compare.LOSSES}
    for key, expected in values["cpu"].items():
        assert values["cuda"][key] == expected, key
        assert compare.largest_difference(values["cuda_graph"][key], expected) < 1e-4, key
    assert values["cpu"]["online/loss_sr"] == [0.0, 0.0]  # psi frozen after the switch
