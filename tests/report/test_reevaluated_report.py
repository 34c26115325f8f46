"""The report reads a run's agents evaluated again (recipes/evaluate_run.py: final_evaluation.json and
pretrained_evaluation.json): their table, their column, and a file it cannot read left out with a warning."""

from __future__ import annotations

import json

import pytest
from test_sweep import CELL, REPS, sweep_dir  # noqa: F401  (sweep_dir: a fixture)

from torchrl_esr.report.grid import scan_sweep
from torchrl_esr.report.writing import write_sweep_report

AGAIN = {0: 10.0, 1: 20.0, 2: 60.0}  # esr seeds evaluated again; seed 3 was not


def final_evaluation(phase: str, value: float, episodes: int = 50) -> str:
    """The keys of evaluate_run's JSON that the report reads."""
    return json.dumps({"phase": phase, "episodes": episodes, "return": value, "returns": [value] * episodes})


def test_the_agents_evaluated_again_get_their_own_table_and_column(sweep_dir, tmp_path):  # noqa: F811
    for seed, value in AGAIN.items():
        (sweep_dir / f"algo=esr,env=reacher,seed={seed}" / "final_evaluation.json").write_text(
            final_evaluation("online", value)
        )
    (sweep_dir / "algo=esr,env=reacher,seed=0" / "pretrained_evaluation.json").write_text(
        final_evaluation("offline", 4.0)
    )
    text, data = write_sweep_report(scan_sweep(sweep_dir), tmp_path / "out", reps=REPS)

    again = data["reevaluated"]["algos"]
    assert list(again) == ["esr"]
    assert again["esr"]["envs"][CELL]["online"]["mean"] == pytest.approx(30.0)
    assert again["esr"]["envs"][CELL]["online"]["seeds"] == 3
    assert again["esr"]["envs"][CELL]["offline"]["mean"] == pytest.approx(4.0)  # the pre-trained agent's, 1 seed
    rows = {(row["method"], row["seed"]): row for row in data["runs"]}
    assert (rows["esr", 0]["reevaluated"], rows["esr", 0]["reevaluated_episodes"]) == (10.0, 50)
    assert (rows["esr", 0]["offline_reevaluated"], rows["esr", 1]["offline_reevaluated"]) == (4.0, None)
    assert rows["esr", 3]["reevaluated"] is None and rows["sac", 0]["reevaluated"] is None
    assert "## The agents evaluated again on 50 episodes" in text
    assert "3 of the 5 finished runs had their final agent evaluated again, 1 of those their pre-trained" in text
    assert "The pre-trained agent's score on M_i → the final online agent's score on M_j" in text
    lines = [line for line in text.splitlines() if line.startswith("| reacher |")]
    assert "| 4.0 / 10.0 (50) |" in next(line for line in lines if "| esr | 0 |" in line)
    assert "| — / 20.0 (50) |" in next(line for line in lines if "| esr | 1 |" in line)
    assert data["probability_of_improvement_reevaluated"] == []  # sac has no final agent evaluated again


def test_without_a_final_evaluation_the_report_has_no_such_table(sweep_dir, tmp_path):  # noqa: F811
    text, data = write_sweep_report(scan_sweep(sweep_dir), tmp_path / "out", reps=REPS)
    assert data["reevaluated"] is None and "evaluated again" not in text  # no table, no column of dashes
    assert "| area | online curve | process s |" in text
    assert all(row["reevaluated"] is None for row in data["runs"])


@pytest.mark.parametrize(
    "contents", ["{not json", '{"return": 5.0}', "[1, 2]", final_evaluation("offline", 5.0)]
)  # the last: the pre-trained agent's evaluation under the final agent's name
def test_an_evaluation_it_cannot_read_is_left_out_with_the_file_and_the_fix(sweep_dir, tmp_path, contents):  # noqa: F811
    run = sweep_dir / "algo=esr,env=reacher,seed=0"
    (run / "final_evaluation.json").write_text(contents)
    warning = (
        r"final_evaluation.json: not an evaluation of the online agent .* recipes/evaluate_run.py .* --phase online"
    )
    with pytest.warns(UserWarning, match=warning):
        sweep = scan_sweep(sweep_dir)
    (record,) = [r for r in sweep.records if r.path == run]
    assert record.status == "finished" and record.evaluations == {}
    _, data = write_sweep_report(sweep, tmp_path / "out", reps=REPS)
    assert data["reevaluated"] is None


def test_the_esr_rows_probability_of_improvement_is_given_on_the_score_evaluated_again(sweep_dir, tmp_path):  # noqa: F811
    for seed, value in AGAIN.items():
        (sweep_dir / f"algo=esr,env=reacher,seed={seed}" / "final_evaluation.json").write_text(
            final_evaluation("online", value)
        )
    (sweep_dir / "algo=sac,env=reacher,seed=0" / "final_evaluation.json").write_text(final_evaluation("online", 15.0))
    text, data = write_sweep_report(scan_sweep(sweep_dir), tmp_path / "out", reps=REPS)
    (improvement,) = data["probability_of_improvement_reevaluated"]
    assert (improvement["x"], improvement["y"], improvement["cell"]) == ("esr", "sac", CELL)
    assert improvement["probability"] == pytest.approx(2 / 3)  # 20 and 60 above sac's 15, 10 below
    assert (improvement["runs_x"], improvement["runs_y"]) == (3, 1)
    assert "| esr | sac | " + CELL + " | 0.67 [" in text
