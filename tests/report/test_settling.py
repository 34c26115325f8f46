"""Whether pre-training settled: the window means, alpha's ratio and the verdict over seeds, read from a
sweep folder and from its pack alike."""

import json

import numpy as np
import pytest
import yaml
from torchrl.record.loggers import CSVLogger

from torchrl_esr.report.archive import archive_finished_runs
from torchrl_esr.report.grid import scan_sweep
from torchrl_esr.report.settling import (
    ALPHA,
    ENTROPY,
    SCORE,
    RunSettling,
    format_settling,
    method_settling,
    read_settling,
    run_settling,
)

STEPS = 100


def series(rows):
    return np.array(rows, dtype=np.float64)


def test_the_last_fifth_of_the_offline_steps_is_compared_with_the_fifth_before():
    # evaluations every 10 steps: (60, 80] holds 70 and 80, (80, 100] holds 90 and 100
    evals = series([(step, step / 10) for step in range(10, 101, 10)])
    alpha = series([(0, 1.0), (75, 0.6), (80, 0.5), (95, 0.45), (100, 0.4)])
    entropy = series([(100, -2.5)])
    run = run_settling("esr", 3, {SCORE: evals, ALPHA: alpha, ENTROPY: entropy}, STEPS)
    assert (run.score_before, run.score_last) == (7.5, 9.5)
    assert run.score_change == 2.0
    assert (run.alpha_before, run.alpha_last) == (0.5, 0.4) and run.alpha_ratio == pytest.approx(0.8)
    assert run.entropy_last == -2.5 and (run.method, run.seed, run.steps) == ("esr", 3, STEPS)


def test_a_method_without_a_temperature_or_a_run_without_offline_evaluations():
    evals = series([(step, 1.0) for step in range(20, 101, 20)])
    run = run_settling("iql", 0, {SCORE: evals}, STEPS)
    assert run.alpha_ratio is None and run.entropy_last is None and run.score_change == 0.0
    assert run_settling("sac", 0, {"online/eval_return": evals}, STEPS) is None
    assert run_settling("esr", 0, {SCORE: evals}, 0) is None


def fake(method, seed, change, alpha_ratio=1.0):
    return RunSettling(method, seed, STEPS, 10.0, 10.0 + change, 0.1, 0.1 * alpha_ratio, None)


def test_flat_scores_and_a_steady_alpha_settle_a_trend_or_a_moving_alpha_do_not():
    runs = [fake("flat", s, c) for s, c in enumerate((-1.0, 0.5, 1.0, -0.5))]
    runs += [fake("rising", s, c) for s, c in enumerate((9.0, 11.0, 10.0, 12.0))]
    runs += [fake("alpha", s, c, alpha_ratio=r) for s, (c, r) in enumerate(((-1, 1.0), (1, 0.5), (0, 1.0)))]
    runs += [fake("one", 0, 5.0)]
    verdicts = {m.method: m for m in method_settling(runs)}
    assert verdicts["flat"].settled is True and verdicts["flat"].alpha_steady is True
    low, high = verdicts["rising"].change_interval
    assert 9.0 <= low < high <= 12.0 and verdicts["rising"].settled is False
    assert verdicts["alpha"].alpha_steady is False and verdicts["alpha"].settled is False
    assert verdicts["one"].change_interval is None and verdicts["one"].settled is None
    table = format_settling(list(verdicts.values()))
    assert "| rising | 4 | 10.5 [" in table and "| one | 1 | 5.0 | 0.10-0.10 |" not in table
    assert "| one | 1 | 5.0 | 1.00-1.00 | one seed: not judged |" in table


def write_run(sweep, algo, seed, evals, level="medium-replay"):
    """A finished grid point with offline evaluations logged through torchrl's CSVLogger."""
    run = sweep / f"algo={algo},seed={seed},dataset.level={level}"
    logger = CSVLogger(exp_name="metrics", log_dir=str(run / "logs"))
    for step, value in evals:
        logger.log_scalar(SCORE, value, step=step)
    logger.log_scalar(ALPHA, 0.2, step=80)
    logger.log_scalar(ALPHA, 0.2, step=STEPS)
    config = {
        "seed": seed,
        "env": {"name": "reacher"},
        "algo": {"name": algo},
        "dataset": {"kind": "project", "level": level},
    }
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    (run / "overrides.yaml").write_text(yaml.safe_dump([f"algo={algo}", f"seed={seed}"]))
    online = {"score": {"return": 1.0}, "return": 1.0, "evals": [[10, {"return": 1.0}]]}
    summary = {"env": "reacher", "algo": algo, "seed": seed, "offline": {"gradient_steps": STEPS}, "online": online}
    (run / "summary.json").write_text(json.dumps(summary))


def test_a_sweep_and_its_pack_give_the_same_figures(tmp_path):
    sweep = tmp_path / "sweep"
    for seed, offset in enumerate((0.0, 2.0)):
        write_run(sweep, "esr", seed, [(step, step / 10 + offset) for step in range(20, 101, 20)])
    from_folders = read_settling(scan_sweep(sweep))
    archive_finished_runs(sweep, tmp_path / "archive")
    from_pack = read_settling(scan_sweep(tmp_path / "archive"))
    assert sorted(from_folders, key=lambda r: r.seed) == sorted(from_pack, key=lambda r: r.seed)
    assert len(from_pack) == 2 and {run.score_change for run in from_pack} == {2.0}  # (80, 100]: 10 against (60, 80]: 8
    assert {run.alpha_ratio for run in from_pack} == {1.0}


def test_in_a_sweep_of_several_levels_each_level_of_a_method_is_judged_on_its_own(tmp_path):
    sweep = tmp_path / "sweep"
    for level, offset in (("expert", 0.0), ("replay", 5.0)):
        write_run(sweep, "esr", 0, [(step, step / 10 + offset) for step in range(20, 101, 20)], level=level)
    runs = read_settling(scan_sweep(sweep))
    assert sorted((run.method, run.seed) for run in runs) == [("esr · expert", 0), ("esr · replay", 0)]
    assert [method.change_interval for method in method_settling(runs)] == [None, None]  # one seed each
