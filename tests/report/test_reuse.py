"""Runs of another sweep counted as this sweep's (``--reuse``): merged into every table, or refused."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from torchrl_esr.report.grid import scan_sweep
from torchrl_esr.report.reuse import Reuse, ReuseError, parse_reuse, reuse_runs
from torchrl_esr.report.writing import write_sweep_report

REPS = 200
ENV, LEVEL = "walker_run_jump", "medium-replay"
CELL = f"{ENV} · {LEVEL}"
ESR_FINAL = {0: 500.0, 1: 520.0}
RLPD_FINAL = {0: 400.0, 1: 440.0, 2: 420.0}


def config(algo: str, seed: int, pretrain_steps: int = 100, **finetune) -> dict:
    """A resolved config.yaml: the sections the online phase sees, and an offline budget."""
    return {
        "seed": seed,
        "env": {"name": ENV, "hparams": "locomotion"},
        "algo": {"name": algo},
        "dataset": {"kind": "project", "level": LEVEL},
        "pretrain": {"steps": pretrain_steps},
        "finetune": {"frames": 1000, "utd_ratio": 0.5, "eval_every": 500, **finetune},
        "eval": {"episodes": 5},
        "network": {"num_members": 6},
        "scale_name": "medium",
    }


def write_run(
    sweep: Path, algo: str, seed: int, final: float, *, pretrained: bool, pretrain_steps: int = 100, **finetune
) -> None:
    """A finished grid point: config.yaml, overrides.yaml and a summary.json with two online evaluations."""
    run = sweep / f"algo={algo},seed={seed}"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump(config(algo, seed, pretrain_steps, **finetune)))
    (run / "overrides.yaml").write_text(yaml.safe_dump([f"algo={algo}", f"seed={seed}"]))
    offline = {
        "task": "run",
        "gradient_steps": 100 if pretrained else 0,
        "score": {"return": 30.0} if pretrained else None,
    }
    evals = [[500, {"return": final / 2}], [1000, {"return": final}]]
    online = {"task": "jump", "frames": 1000, "score": {"return": final}, "evals": evals}
    (run / "summary.json").write_text(
        json.dumps({"env": ENV, "algo": algo, "seed": seed, "offline": offline, "online": online})
    )


@pytest.fixture
def sweeps(tmp_path) -> tuple[Path, Path]:
    """This sweep: esr, seeds 0-1, at a larger offline budget; the other: esr seed 0 and rlpd seeds 0-2."""
    mine, other = tmp_path / "settled", tmp_path / "claim"
    for seed, final in ESR_FINAL.items():
        write_run(mine, "esr", seed, final, pretrained=True)
    write_run(other, "esr", 0, 1.0, pretrained=True)
    for seed, final in RLPD_FINAL.items():
        write_run(other, "rlpd", seed, final, pretrained=False)
    return mine, other


def merged(mine: Path, other: Path, methods: tuple[str, ...] = ("rlpd",)):
    return reuse_runs(scan_sweep(mine), Reuse(other, methods), scan_sweep(other))


def test_reused_runs_are_rows_of_their_method_in_every_table_and_said_so_above_them(sweeps, tmp_path):
    mine, other = sweeps
    sweep, reuse = merged(mine, other)
    assert reuse.runs == 3
    text, data = write_sweep_report(sweep, tmp_path / "out", reps=REPS, reused=[reuse])
    rlpd = data["final"]["algos"]["rlpd"]["envs"][CELL]["online"]
    assert rlpd["iqm"] == pytest.approx(np.mean(list(RLPD_FINAL.values()))) and rlpd["seeds"] == 3
    area = data["area_under_curve"]["algos"]["rlpd"]["envs"][CELL]["online"]
    assert area["iqm"] == pytest.approx(0.75 * 420.0)  # (final / 2 + final) / 2, averaged over the 3 seeds
    assert "esr" in data["final"]["algos"] and data["final"]["algos"]["esr"]["envs"][CELL]["online"]["seeds"] == 2
    (improvement,) = [p for p in data["probability_of_improvement"] if (p["x"], p["y"]) == ("esr", "rlpd")]
    assert improvement["probability"] == pytest.approx(1.0)  # 500 and 520 beat 400, 420, 440
    assert set(data["curves"][CELL]["methods"]) == {"esr", "rlpd"}
    assert data["reused"] == [{"sweep": str(other), "methods": ["rlpd"], "runs": 3, "why": reuse.as_dict()["why"]}]
    said = text.index(f"Runs of rlpd (3 finished) come from `{other}`")
    assert said < text.index("## Offline score") and "do not pre-train" in text[said:]
    rows = [run for run in data["runs"] if run["method"] == "rlpd"]
    assert len(rows) == 3 and all(run["path"].startswith(str(other)) for run in rows)
    assert data["counts"]["finished"] == 5


def test_a_reused_run_whose_online_phase_differs_is_refused_naming_the_setting_and_both_values(sweeps):
    mine, other = sweeps
    write_run(other, "sac", 0, 300.0, pretrained=False, utd_ratio=1.0)
    with pytest.raises(ReuseError, match=r"`finetune.utd_ratio: 0.5 -> 1.0` \(this sweep's run .* -> .*sac"):
        merged(mine, other, ("rlpd", "sac"))


@pytest.mark.parametrize(
    ("methods", "why"),
    [
        (("esr",), "esr already in .*'s own grid"),
        (("td3",), "td3 has no finished run in .*its methods with finished runs: esr, rlpd"),
    ],
)
def test_a_method_of_this_sweep_or_one_without_a_finished_run_there_is_refused(sweeps, methods, why):
    mine, other = sweeps
    with pytest.raises(ReuseError, match=why):
        merged(mine, other, methods)


def test_a_reused_method_that_pre_trained_at_this_sweeps_offline_settings_is_counted(sweeps):
    mine, other = sweeps
    write_run(other, "iql", 0, 300.0, pretrained=True)
    sweep, reuse = merged(mine, other, ("iql",))
    assert [r.point.method for r in sweep.records].count("iql") == 1 and reuse.pretrained
    assert "their offline and online phases have this sweep's settings" in reuse.sentence()
    assert "scale_name, pretrain settings equal" in reuse.sentence()


def test_a_reused_method_that_pre_trained_at_another_offline_budget_is_refused_naming_it(sweeps):
    mine, other = sweeps
    write_run(other, "iql", 0, 300.0, pretrained=True, pretrain_steps=1000)
    with pytest.raises(ReuseError, match="`pretrain.steps: 100 -> 1000`.*the offline or online phase differs"):
        merged(mine, other, ("iql",))
    write_run(other, "sac", 0, 300.0, pretrained=False, pretrain_steps=1000)  # no offline phase: not compared
    assert merged(mine, other, ("sac",))[1].runs == 1


def test_parse_reuse_reads_the_sweep_and_its_methods():
    assert parse_reuse("benchmarks/results/claim:rlpd,sac") == Reuse(Path("benchmarks/results/claim"), ("rlpd", "sac"))
    with pytest.raises(ReuseError, match="give SWEEP:METHOD"):
        parse_reuse("benchmarks/results/claim")


def test_command_line_merges_or_refuses_with_exit_status_2(sweeps, tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("report_cli", Path(__file__).parents[2] / "recipes" / "report.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    mine, other = sweeps
    out = tmp_path / "out"
    assert cli.main([str(mine), "--reuse", f"{other}:rlpd", "--reps", str(REPS), "--quiet", "--out", str(out)]) == 0
    assert "Runs of rlpd (3 finished)" in (out / "report.md").read_text()
    assert cli.main([str(mine), "--reuse", f"{other}:esr", "--quiet", "--out", str(out)]) == 2
    assert cli.main([str(mine), "--reuse", f"{tmp_path / 'nowhere'}:rlpd", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "esr already in" in err and "nowhere: no such folder" in err


def test_a_setting_added_since_the_reused_runs_is_compared_at_its_neutral_value_whichever_side_is_older(tmp_path):
    old = tmp_path / "old"
    write_run(old, "esr", 0, 480.0, pretrained=True)  # stored before finetune.warmup_frames existed
    same, warmed = tmp_path / "same", tmp_path / "warmed"
    write_run(same, "esr_pex", 0, 500.0, pretrained=True, warmup_frames=0)  # the value that behaves as its absence
    write_run(warmed, "esr_pex", 0, 500.0, pretrained=True, warmup_frames=1000)
    assert merged(same, old, ("esr",))[1].runs == 1
    with pytest.raises(ReuseError, match="`finetune.warmup_frames: 1000 -> 0`"):
        merged(warmed, old, ("esr",))
