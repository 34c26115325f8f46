"""benchmarks/update_throughput.py at minute sizes: FLOP counting, the matmul replay, rows, targets, files."""

from __future__ import annotations

import json

import pytest
import torch

CPU = torch.device("cpu")


@pytest.fixture(scope="module")
def ut(load_benchmark):
    return load_benchmark("update_throughput")


@pytest.fixture
def tiny(ut, monkeypatch):
    case = ut.Case("small", 4, 2, 2, 8)
    monkeypatch.setitem(ut.CASES, "small", case)
    monkeypatch.setattr(ut, "BATCH_SIZE", 16)
    return case


def test_count_flops_of_a_matmul_is_2mnk(ut):
    a, b = torch.randn(3, 4), torch.randn(4, 5)
    assert ut.count_flops(lambda: a @ b) == 2 * 3 * 4 * 5


def test_the_replay_runs_the_updates_matmuls_at_their_shapes_and_nothing_else(ut, tiny):
    calls = ut.timed_updates(tiny, CPU, compile=False, with_sac=False)
    for phase in ("offline", "online"):
        recorded, replayed = ut._MatmulRecorder(), ut._MatmulRecorder()
        with recorded:
            calls[f"esr_{phase}"]()
        with replayed:
            calls[f"matmuls_{phase}"]()
        assert recorded.calls and [(f, [a[0] for a in args]) for f, args in replayed.calls] == [
            (f, [a[0] for a in args]) for f, args in recorded.calls
        ]
        assert ut.count_flops(calls[f"matmuls_{phase}"]) == ut.count_flops(calls[f"esr_{phase}"])
    # psi is frozen online: fewer products than offline
    assert ut.count_flops(calls["matmuls_online"]) < ut.count_flops(calls["matmuls_offline"])


def test_the_plain_floor_trains_the_same_shapes_as_the_project(ut, tiny):
    calls = ut.timed_updates(tiny, CPU, compile=False, with_sac=False)
    project, plain = ut.count_flops(calls["esr_offline"]), ut.count_flops(calls["plain_offline"])
    assert project == plain  # the same matrix products: the floor times the same work


def test_the_compiled_plain_floor_computes_the_eager_floors_loss(load_benchmark):
    plain_update = load_benchmark("plain_update")
    batch = (torch.randn(16, 4), torch.rand(16, 2) * 2 - 1, torch.randn(16), torch.randn(16, 4), torch.ones(16))
    losses = []
    # The compiled randn_like draws eager's. Inductor's own patch, not pytest's monkeypatch: pytest 9
    # undoes a setattr on a module without that name in its __dict__ by deleting it, which hides the
    # setting from every later compile in the worker.
    with torch._inductor.config.patch(fallback_random=True):
        for compile in (False, True):
            torch.manual_seed(0)
            floor = plain_update.PlainESRUpdate(4, 2, 2, 8, CPU, compile=compile)
            losses.append(floor._loss(*batch))
    assert losses[1].item() == pytest.approx(losses[0].item(), rel=1e-5)


def test_main_writes_the_tables_and_the_targets(ut, tiny, tmp_path):
    report = ut.main(["--quick", "--out", str(tmp_path)])
    written = json.loads((tmp_path / "update_throughput.json").read_text())
    configs = {r["config"] for r in written["results"]}
    assert {"esr_offline", "esr_online", "matmuls_offline", "matmuls_online", "plain_offline", "sac"} <= configs
    assert [t["name"].split(" (")[0] for t in report["targets"]] == [t[1] for t in ut.CPU_TARGETS]
    for target in written["targets"]:
        assert set(target) == {"case", "name", "value", "threshold", "met", "range"}
        assert target["met"] == (target["value"] >= target["threshold"])
        assert target["range"][0] <= target["value"] <= target["range"][1]
    row = next(r for r in written["results"] if r["config"] == "esr_offline")
    matmuls = next(r for r in written["results"] if r["config"] == "matmuls_offline")
    paired = sorted(m / u for m, u in zip(matmuls["samples_s"], row["samples_s"]))  # 3 rounds under --quick
    assert row["fraction_of_matmuls"] == pytest.approx(paired[1])
    assert row["fraction_of_matmuls_range"] == pytest.approx([paired[0], paired[-1]])
    assert "| esr_online |" in (tmp_path / "update_throughput.md").read_text()


def test_bad_device_is_named(ut, tmp_path):
    if torch.cuda.is_available():
        pytest.skip("a GPU is present")
    with pytest.raises(RuntimeError, match="--device cuda"):
        ut.main(["--device", "cuda", "--out", str(tmp_path)])
