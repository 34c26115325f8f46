"""benchmarks/update_throughput.py at minute sizes: FLOP counting, timing rows, targets, the written files."""

from __future__ import annotations

import json

import pytest
import torch

CPU = torch.device("cpu")


@pytest.fixture(scope="module")
def ut(load_benchmark):
    return load_benchmark("update_throughput")


def test_count_flops_of_a_matmul_is_2mnk(ut):
    a, b = torch.randn(3, 4), torch.randn(4, 5)
    assert ut.count_flops(lambda: a @ b) == 2 * 3 * 4 * 5


def test_count_flops_of_one_esr_update(ut):
    batch = ut.make_batch(4, 2, 16, CPU)
    flops = {}
    for config in ut.EAGER_CONFIGS:
        update = ut.build_update(config, 4, 2, 3, 8, CPU)
        flops[config.name] = ut.count_flops(lambda: update(batch))
    # the loop path runs the same matmuls member by member; freezing psi drops its weight gradients
    assert flops["esr_loop"] == flops["esr"]
    assert 0 < flops["esr_finetune"] < flops["esr"]
    assert all(value > 0 for value in flops.values())


def test_update_changes_parameters_and_targets(ut):
    update = ut.build_update(ut.Config("esr", "esr"), 4, 2, 2, 8, CPU)
    loss = update.loss
    before = loss.sf_network_params.clone(), loss.target_sf_network_params.clone()
    value = update(ut.make_batch(4, 2, 16, CPU))
    assert value.ndim == 0 and torch.isfinite(value)
    assert not torch.equal(before[0]["net", "out", "weight"], loss.sf_network_params["net", "out", "weight"])
    # SoftUpdate moved the target by tau towards the (already stepped) parameters
    expected = torch.lerp(before[1]["net", "out", "weight"], loss.sf_network_params["net", "out", "weight"], ut.TAU)
    torch.testing.assert_close(loss.target_sf_network_params["net", "out", "weight"], expected)


def test_measure_group_rows(ut):
    peak = ut.MatmulPeak(CPU, size=32)
    configs = [ut.Config("esr", "esr"), ut.Config("redq", "redq")]
    rows = ut.measure_group(
        "walker", 2, configs, peak, CPU, warmup=1, rounds=3, seconds_per_sample=0.0, hidden=8, batch_size=8
    )
    assert [r["config"] for r in rows] == ["esr", "redq"]
    assert len(peak.samples) == 3  # one matmul sample per round, interleaved
    for row in rows:
        assert len(row["samples_s"]) == 3 and row["calls_per_sample"] == 1
        assert row["seconds_per_update"] == sorted(row["samples_s"])[1]
        assert row["updates_per_s"] == 1.0 / row["seconds_per_update"]


def test_compile_failure_is_recorded_not_raised(ut, monkeypatch):
    def failing_compile(update, batch):
        raise RuntimeError("inductor exploded\nsecond line")

    monkeypatch.setattr(ut, "compile_update", failing_compile)
    peak = ut.MatmulPeak(CPU, size=32)
    rows = ut.measure_group(
        "walker", 1, [ut.COMPILED_CONFIG], peak, CPU, warmup=1, rounds=1, seconds_per_sample=0.0, hidden=8, batch_size=8
    )
    assert rows == [
        {
            "env": "walker",
            "num_members": 1,
            "config": "esr_compiled",
            "compile_error": "RuntimeError: inductor exploded",
        }
    ]


def _row(config, n, seconds, flops=None):
    row = {
        "env": "walker",
        "num_members": n,
        "config": config,
        "seconds_per_update": seconds,
        "updates_per_s": 1 / seconds,
    }
    return row if flops is None else {**row, "flops_per_update": flops}


def test_derived_numbers_and_targets(ut):
    rows = [
        _row("esr", 1, 0.01, 1e9),
        _row("esr", 10, 0.04, 8e9),
        _row("esr_loop", 10, 0.08, 8e9),
        _row("redq", 1, 0.01, 1e9),
        _row("redq", 10, 0.02, 4e9),
        _row("esr_compiled", 10, 0.05),
    ]
    ut.add_derived(rows, peak_flops=400e9)
    esr10 = rows[1]
    assert esr10["peak_fraction"] == pytest.approx(8e9 * 25 / 400e9)  # 0.5
    assert esr10["growth_vs_n_min"] == pytest.approx(0.25)
    assert rows[-1]["flops_per_update"] == 8e9  # compiled rows take the eager ESR count
    assert rows[-1]["peak_fraction"] == pytest.approx(8e9 * 20 / 400e9)
    targets = {t["name"].split(" at ")[0]: t for t in ut.check_targets(rows)}
    assert targets["ESR time / REDQ time"]["value"] == pytest.approx(2.0) and not targets["ESR time / REDQ time"]["met"]
    assert (
        targets["loop time / vectorised time"]["value"] == pytest.approx(2.0)
        and targets["loop time / vectorised time"]["met"]
    )
    peak_target = next(t for t in ut.check_targets(rows) if "peak" in t["name"])
    assert peak_target["met"] and "(esr)" in peak_target["name"]  # eager beats compiled here


def test_main_writes_json_and_markdown(ut, monkeypatch, tmp_path):
    monkeypatch.setattr(ut, "HIDDEN", 8)
    monkeypatch.setattr(ut, "BATCH_SIZE", 8)
    monkeypatch.setattr(ut, "PEAK_SIZE_CPU", 64)
    report = ut.main(
        [
            "--quick",
            "--threads",
            "1",
            "--members",
            "1",
            "2",
            "--envs",
            "walker",
            "--compile",
            "none",
            "--out",
            str(tmp_path),
        ]
    )
    written = json.loads((tmp_path / "update_throughput.json").read_text())
    assert written["settings"]["hidden"] == 8 and written["settings"]["members"] == [1, 2]
    assert {(r["num_members"], r["config"]) for r in written["results"]} == {
        (n, c.name) for n in (1, 2) for c in ut.EAGER_CONFIGS
    }
    assert all(r["growth_vs_n_min"] == 1.0 for r in written["results"] if r["num_members"] == 1)
    assert len(written["targets"]) == 3 and written["targets"] == report["targets"]
    md = (tmp_path / "update_throughput.md").read_text()
    assert "### walker (obs 24, act 6)" in md and "### Targets (CPU build)" in md
    assert md.count("\n| 1 |") == 1 and md.count("\n| 2 |") == 1


def test_another_width_is_timed_and_written_beside_the_default_table(ut, monkeypatch, tmp_path):
    monkeypatch.setattr(ut, "HIDDEN", 8)
    monkeypatch.setattr(ut, "BATCH_SIZE", 8)
    monkeypatch.setattr(ut, "PEAK_SIZE_CPU", 64)
    args = ["--quick", "--threads", "1", "--members", "2", "--envs", "walker", "--compile", "none"]
    ut.main([*args, "--hidden", "4", "--out", str(tmp_path)])
    written = json.loads((tmp_path / "update_throughput_hidden4.json").read_text())
    assert written["settings"]["hidden"] == 4 and written["settings"]["command"].endswith("--hidden 4")
    assert not (tmp_path / "update_throughput.json").exists()  # the default width's table is left alone
    assert "hidden 4" in (tmp_path / "update_throughput_hidden4.md").read_text()


def test_bad_device_is_named(ut, tmp_path):
    if torch.cuda.is_available():
        pytest.skip("a GPU is present")
    with pytest.raises(RuntimeError, match="--device cuda"):
        ut.main(["--device", "cuda", "--out", str(tmp_path)])


@pytest.mark.slow
def test_compiled_update_matches_eager(ut):
    update = ut.build_update(ut.Config("esr", "esr"), 4, 2, 2, 8, CPU)
    diff = ut.compile_update(update, ut.make_batch(4, 2, 16, CPU))
    assert diff < ut.COMPILE_ATOL
    assert update.loss_fn is not None and torch.isfinite(update(ut.make_batch(4, 2, 16, CPU)))


@pytest.mark.parametrize("bad", [["--members", "4", "0"], ["--hidden", "0"], ["--threads", "0"]])
def test_a_count_below_one_is_a_command_line_error(ut, bad, capsys):
    with pytest.raises(SystemExit) as stop:
        ut.parse_args(bad)
    assert stop.value.code == 2 and "must be 1 or more" in capsys.readouterr().err
