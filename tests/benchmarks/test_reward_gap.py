"""benchmarks/reward_gap.py: aggregation of known scores, skipping and resuming runs, one tiny real benchmark."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from torchrl_esr.data import write_dataset
from torchrl_esr.data.collect import random_transitions

TINY = [
    "network.num_members=2",
    "network.sf_cells=[16]",
    "network.head_cells=[16]",
    "network.actor_cells=[16]",
    "pretrain.steps=20",
    "pretrain.eval_every=20",
    "pretrain.checkpoint_every=20",
    "pretrain.log_every=10",
    "pretrain.batch_size=32",
    "finetune.batch_size=32",
    "finetune.frames=1000",
    "finetune.frames_per_batch=250",
    "finetune.segment_episodes=1",
    "finetune.eval_every=500",
    "finetune.updates_per_frame=0.1",
    "eval.episodes=1",
    "threads=1",
]
REPS = 200


@pytest.fixture(scope="module")
def rg(load_benchmark):
    return load_benchmark("reward_gap")


def fake_summary(offline: float | None, curve: list[float], steps=(500, 1000)) -> dict:
    """A summary.json of the recipe's layout with the given offline score and online curve."""
    return {
        "offline": {
            "score": None if offline is None else {"return": offline, "return_std": 0.0},
            "evals": [] if offline is None else [[20, {"return": offline}]],
            "seconds": 3.0,
        },
        "online": {
            "score": {"return": curve[-1], "return_std": 0.0},
            "evals": [[s, {"return": v}] for s, v in zip(steps, curve)],
            "seconds": 7.0,
        },
        "process_seconds": 12.0,
    }


def write_run(run, summary: dict | None = None, config: dict | None = None) -> None:
    run.path.mkdir(parents=True)
    if config is not None:
        (run.path / "config.yaml").write_text(yaml.safe_dump(config))
    if summary is not None:
        run.summary_file.write_text(json.dumps(summary))


# ------------------------------------------------------------------ aggregation
def test_table_and_json_hold_the_iqm_of_known_scores(rg, tmp_path):
    runs = rg.plan(["reacher"], ["esr", "sac"], 4, tmp_path / "runs")
    esr_offline = [10.0, 20.0, 30.0, 400.0]
    esr_curves = [[1.0, 100.0], [3.0, 200.0], [5.0, 300.0], [7.0, 1000.0]]
    sac_curves = [[0.0, 8.0], [0.0, 4.0], [0.0, 2.0], [0.0, 6.0]]
    for run in runs:
        if run.algo == "esr":
            write_run(run, fake_summary(esr_offline[run.seed], esr_curves[run.seed]))
        else:
            write_run(run, fake_summary(None, sac_curves[run.seed]))
    rows = rg.read_runs(runs)
    text, data = rg.report(rows, {"argv": [], "scale": "small"}, tmp_path / "out", reps=REPS, wall_seconds=1.0)

    # IQM of 4 values: drop the lowest and the highest, average the middle two
    esr = data["final"]["algos"]["esr"]["envs"]["reacher"]
    assert esr["offline"]["iqm"] == pytest.approx(25.0) and esr["online"]["iqm"] == pytest.approx(250.0)
    sac = data["final"]["algos"]["sac"]["envs"]["reacher"]
    assert sac["offline"] is None and sac["online"]["iqm"] == pytest.approx(5.0)
    # area under the curve: per-seed means [50.5, 101.5, 152.5, 503.5] -> IQM 127
    area = data["area_under_curve"]["algos"]["esr"]["envs"]["reacher"]["online"]
    assert area["iqm"] == pytest.approx(127.0)
    low, high = esr["online"]["iqm_ci"]
    assert 100.0 <= low <= 250.0 <= high <= 1000.0
    # curves: IQM at every eval step
    curves = data["curves"]["reacher"]
    assert curves["steps"] == [500, 1000]
    np.testing.assert_allclose(curves["algos"]["esr"]["iqm"], [4.0, 250.0])
    np.testing.assert_allclose(curves["algos"]["sac"]["iqm"], [0.0, 5.0])

    assert "| reacher | 25.0 [" in text and "→ 250.0 [" in text and "| — → 5.0 [" in text
    assert "esr (4 seeds)" in text and "sac (4 seeds)" in text
    assert "| reacher | esr | 3 | 400.0 | 1000.0 | 7.0, 1000.0 |" in text
    assert (tmp_path / "out" / "reward_gap.md").read_text() == text
    assert json.loads((tmp_path / "out" / "reward_gap.json").read_text())["final"] == data["final"]
    assert (tmp_path / "out" / "reward_gap.reacher.png").stat().st_size > 10_000


def test_score_prefers_the_normalised_score_over_the_return(rg):
    assert rg.run_score({"return": 3.0, "success": 1.0, "score": 100.0}) == 100.0
    assert rg.run_score({"return": 3.0, "return_std": 1.0}) == 3.0
    with pytest.raises(ValueError, match="none of"):
        rg.run_score({"success": 1.0})


def test_curves_at_different_steps_are_an_error_naming_the_runs(rg, tmp_path):
    runs = rg.plan(["reacher"], ["esr"], 2, tmp_path)
    write_run(runs[0], fake_summary(1.0, [1.0, 2.0]))
    write_run(runs[1], fake_summary(1.0, [1.0, 2.0], steps=(400, 1000)))
    with pytest.raises(ValueError, match="esr/seed1: \\[400, 1000\\]"):
        rg.curves_of(rg.read_runs(runs), "reacher")


# ------------------------------------------------------------------ running
def test_finished_runs_are_skipped_and_interrupted_ones_resumed(rg, tmp_path):
    finished, interrupted, new = rg.plan(["reacher"], ["esr"], 3, tmp_path)
    write_run(finished, fake_summary(1.0, [1.0, 2.0]), rg.expected_config(finished.overrides("small", TINY)))
    write_run(interrupted, config={"seed": 1})
    calls = []

    def launcher(overrides, log_file):
        calls.append(list(overrides))
        Path(log_file).parent.mkdir(parents=True, exist_ok=True)
        (Path(log_file).parent / "summary.json").write_text("{}")
        return 0

    outcome = rg.run_all([finished, interrupted, new], "small", TINY, launcher=launcher)
    assert outcome == {"ran": [interrupted.label, new.label], "skipped": [finished.label], "failed": []}
    assert calls == [[*interrupted.overrides("small", TINY), "resume=true"], new.overrides("small", TINY)]
    assert calls[1][:4] == ["env=reacher", "algo=esr", "scale=small", "seed=2"] and calls[1][-1] == "threads=1"


def test_a_failed_run_is_reported_and_the_others_still_run(rg, tmp_path, capsys):
    first, second = rg.plan(["reacher"], ["esr"], 2, tmp_path)

    def launcher(overrides, log_file):
        Path(log_file).parent.mkdir(parents=True, exist_ok=True)
        Path(log_file).write_text("Traceback: boom\n")
        if "seed=1" in overrides:
            (Path(log_file).parent / "summary.json").write_text("{}")
        return 0 if "seed=1" in overrides else 1

    outcome = rg.run_all([first, second], "small", [], launcher=launcher)
    assert outcome == {"ran": [second.label], "skipped": [], "failed": [first.label]}
    assert "FAILED (exit code 1)" in capsys.readouterr().out


def test_a_finished_run_of_other_settings_stops_the_benchmark(rg, tmp_path):
    (run,) = rg.plan(["reacher"], ["esr"], 1, tmp_path)
    config = rg.expected_config(run.overrides("small", TINY))
    config["pretrain"]["steps"] = 99
    write_run(run, fake_summary(1.0, [1.0, 2.0]), config)
    with pytest.raises(RuntimeError, match="pretrain.steps: 99 -> 20"):
        rg.run_all([run], "small", TINY, launcher=lambda *_: pytest.fail("must not run"))


def test_command_line_defaults_and_bad_extras(rg):
    default = rg.parse_args([])
    assert default.algos == ["esr", "esr_vanilla", "iql", "rlpd", "pex", "sac"] and default.seeds == 5
    assert default.envs == ["reacher"] and default.scale == "small"
    quick = rg.parse_args(["--quick"])
    assert quick.algos == ["esr", "sac"] and quick.seeds == 3
    assert rg.parse_args(["--quick", "--seeds", "4"]).seeds == 4
    with pytest.raises(SystemExit):
        rg.parse_args(["--extra", "pretrain.steps"])
    with pytest.raises(ValueError, match="--seeds must be >= 1"):
        rg.plan(["reacher"], ["esr"], 0, Path("x"))


# ------------------------------------------------------------------ end to end
@pytest.fixture(scope="module")
def minari_root(tmp_path_factory):
    """One uniform-random reacher top_left episode (1000 transitions, with physics) as M_i's dataset."""
    root = tmp_path_factory.mktemp("minari")
    transitions = random_transitions("reacher", "top_left", episodes=1)
    write_dataset("esr-small/reacher-top_left/medium-replay-v0", transitions, root=root)
    return root


@pytest.mark.slow
def test_tiny_benchmark_end_to_end_then_nothing_to_rerun(rg, minari_root, tmp_path, capsys):
    argv = [
        "--algos",
        "esr",
        "--seeds",
        "2",
        "--runs-dir",
        str(tmp_path / "runs"),
        "--out",
        str(tmp_path / "out"),
        "--reps",
        str(REPS),
        "--extra",
        f"dataset.root={minari_root}",
        *TINY,
    ]
    assert rg.main(argv) == 0
    first = capsys.readouterr().out
    assert "[1/2] reacher/esr/seed0: done" in first and "[2/2] reacher/esr/seed1: done" in first

    data = json.loads((tmp_path / "out" / "reward_gap.json").read_text())
    summaries = [
        json.loads((tmp_path / "runs" / "reacher" / "esr" / f"seed{s}" / "summary.json").read_text()) for s in (0, 1)
    ]
    online = [s["online"]["score"]["return"] for s in summaries]
    offline = [s["offline"]["score"]["return"] for s in summaries]
    cell = data["final"]["algos"]["esr"]["envs"]["reacher"]
    # two seeds: the IQM trims nothing and is the mean
    assert cell["online"]["iqm"] == pytest.approx(np.mean(online))
    assert cell["offline"]["iqm"] == pytest.approx(np.mean(offline))
    assert data["curves"]["reacher"]["steps"] == [500, 1000]
    assert [r["seed"] for r in data["runs"]] == [0, 1] and data["missing_runs"] == []
    assert "total wall time" in first and "| reacher | esr | 1 |" in first

    assert rg.main(argv) == 0  # everything finished: skipped after the config check, same numbers
    second = capsys.readouterr().out
    assert "seed0: finished before, skipped" in second and "seed1: finished before, skipped" in second
    again = json.loads((tmp_path / "out" / "reward_gap.json").read_text())
    assert again["final"] == data["final"]
