"""Paper-style score tables and their JSON summary."""

import json

import numpy as np
import pytest

from torchrl_esr.report import aggregate, format_score_table, metric_tables, score_summary, score_table, summary_results

REPS = 200
RESULTS = {
    "esr": {
        "reacher": {"offline": [1.0, 2.0, 3.0, 4.0], "online": [10.0, 10.0, 10.0, 10.0]},
        "walker": {"offline": [5.0, 6.0, 7.0, 8.0], "online": [20.0, 20.0, 20.0, 20.0]},
    },
    "sac": {
        "reacher": {"offline": None, "online": [4.0, 4.0, 4.0, 4.0]},
        "walker": {"online": [6.0, 6.0, 6.0, 6.0]},
    },
}


def _lines(table: str) -> dict[str, list[str]]:
    """Table rows by their first cell, each split into cells."""
    rows = [line.strip("|").split(" | ") for line in table.splitlines() if line.startswith("| ")]
    return {row[0].strip(): [cell.strip() for cell in row[1:]] for row in rows}


def test_table_cells_read_offline_arrow_online_with_intervals():
    rows = _lines(score_table(RESULTS, reps=REPS))
    assert rows["env"] == ["esr (4 seeds)", "sac (4 seeds)"]
    esr_reacher = aggregate({"x": np.array([[1.0], [2.0], [3.0], [4.0]])}, reps=REPS)["x"]
    low, high = esr_reacher.iqm_ci
    # IQM of 1..4 = mean(2, 3) = 2.5; constant online scores have a zero-width interval.
    assert rows["reacher"][0] == f"2.5 [{low:.1f}, {high:.1f}] → 10.0 [10.0, 10.0]"
    assert rows["reacher"][1] == "— → 4.0 [4.0, 4.0]"
    assert rows["walker"][1] == "— → 6.0 [6.0, 6.0]"


def test_overall_row_pools_seeds_and_envs():
    summary = score_summary(RESULTS, reps=REPS)
    overall = summary["algos"]["esr"]["overall"]
    assert overall["offline"]["iqm"] == pytest.approx(4.5)  # middle half of 1..8: 3, 4, 5, 6
    assert overall["offline"]["tasks"] == 2
    assert overall["online"]["iqm"] == pytest.approx(15.0)
    assert summary["algos"]["sac"]["overall"]["offline"] is None
    rows = _lines(format_score_table(summary))
    assert rows["IQM over envs"][0].startswith("4.5 [")
    assert rows["IQM over envs"][0].endswith("→ 15.0 [15.0, 15.0]")


def test_summary_is_json_serialisable_and_round_trips():
    summary = score_summary(RESULTS, reps=REPS)
    restored = json.loads(json.dumps(summary))
    assert restored == summary
    assert restored["envs"] == ["reacher", "walker"]
    assert restored["algos"]["esr"]["envs"]["walker"]["online"]["seeds"] == 4
    assert format_score_table(restored) == format_score_table(summary)


def test_few_seeds_get_a_footnote_and_decimals_apply():
    results = {"pex": {"reacher": {"offline": [1.234, 1.234], "online": [2.0, 2.0]}}}
    table = score_table(results, reps=REPS, decimals=2)
    assert "1.23 [1.23, 1.23]¹ → 2.00 [2.00, 2.00]¹" in table
    assert "pex (2 seeds)" in table
    assert "- ¹ IQM of 2 values trims nothing and equals the mean" in table
    assert "IQM over envs" not in table  # one env: no overall row
    one_seed = score_table({"sac": {"reacher": {"offline": None, "online": [5.0]}}}, reps=REPS)
    assert "- ¹ IQM of 1 value trims nothing and equals the mean; one seed" in one_seed


def test_the_legend_says_what_the_online_number_is():
    summary = score_summary(RESULTS, reps=REPS)
    assert "→ online return (on M_j after fine-tuning): IQM [95% CI]" in format_score_table(summary, metric="return")
    area = format_score_table(summary, online="area (the mean online score)")
    assert "Offline score (on M_i after pre-training) → area (the mean online score): IQM" in area


def test_unequal_seeds_across_envs_give_no_overall_score_and_say_why():
    results = {"iql": {"a": {"online": [1.0, 2.0, 3.0, 4.0]}, "b": {"online": [1.0] * 5}}}
    summary = score_summary(results, reps=REPS)
    assert summary["algos"]["iql"]["overall"]["online"] is None
    table = format_score_table(summary)
    assert "iql (4–5 seeds)" in table
    assert "needs the same seeds on every env" in table


@pytest.mark.parametrize(
    ("results", "match"),
    [
        ({}, "results is empty"),
        ({"a": {"e": {"online": [1.0], "final": [2.0]}}}, "expected only"),
        ({"a": {"e": {"offline": None}}}, "neither offline nor online"),
        ({"a": {"e": {"online": [[1.0, 2.0]]}}}, "one score per seed"),
    ],
)
def test_bad_results_are_rejected(results, match):
    with pytest.raises(ValueError, match=match):
        score_summary(results, reps=REPS)


def _run(algo, env, seed, *, offline, online):
    """A ``summary.json`` as :func:`~torchrl_esr.train.summary.run_summary` writes it, from final evaluations."""
    from types import SimpleNamespace

    from torchrl_esr.config.choices import FinetuneData
    from torchrl_esr.config.schema import AlgoConfig, FinetuneConfig, RunConfig
    from torchrl_esr.envs import get_task_pair
    from torchrl_esr.train.loop import Progress
    from torchrl_esr.train.summary import run_summary

    class Dataset(SimpleNamespace):
        def __len__(self):
            return 10

    progress = Progress(
        offline_evals=[[100, offline]] if offline else [], online_evals=[[200, online]], process_seconds=1.0
    )
    settings = RunConfig(
        algo=AlgoConfig(name=algo), seed=seed, scale_name="small", finetune=FinetuneConfig(data=FinetuneData.auto)
    )
    return run_summary(settings, get_task_pair(env), Dataset(dataset_id="d", source="s"), progress)


def test_run_summary_reports_return_next_to_success():
    meta = _run("esr", "metaworld_drawer", 0, offline=None, online={"return": 2278.0, "success": 1.0, "score": 100.0})
    assert (meta["online"]["return"], meta["online"]["success"]) == (2278.0, 1.0)
    assert meta["offline"]["return"] is None and meta["offline"]["success"] is None
    dmc = _run("esr", "reacher", 0, offline={"return": 5.0}, online={"return": 7.0})
    assert (dmc["offline"]["return"], dmc["online"]["return"], dmc["online"]["success"]) == (5.0, 7.0, None)


def test_metric_tables_show_return_and_success_for_metaworld_and_return_only_for_dmc():
    meta = [
        _run(
            "esr",
            "metaworld_drawer",
            s,
            offline={"return": 3000.0 + s, "success": 1.0},
            online={"return": 2000.0 + s, "success": 0.5},
        )
        for s in range(4)
    ]
    results = summary_results(meta, "return")
    assert results["esr"]["metaworld_drawer"]["online"] == [2000.0, 2001.0, 2002.0, 2003.0]
    assert results["esr"]["metaworld_drawer"]["offline"] == [3000.0, 3001.0, 3002.0, 3003.0]
    text = metric_tables(meta, reps=REPS)
    return_part, success_part = text.split("### Success rate")
    assert "### Return" in return_part and "2001.5" in return_part  # IQM of the four returns
    assert "→ online return" in return_part and "→ online success rate" in success_part
    assert "1.0 [1.0, 1.0] → 0.5 [0.5, 0.5]" in success_part

    dmc = [_run("sac", "reacher", s, offline=None, online={"return": 4.0}) for s in range(2)]
    assert summary_results(dmc, "success") == {}
    text = metric_tables(dmc, reps=REPS)
    assert "### Return" in text and "Success" not in text
    assert _lines(text)["reacher"][0].startswith("— → 4.0 [4.0, 4.0]")  # two seeds: footnoted
    with pytest.raises(ValueError, match="metric must be one of"):
        summary_results(dmc, "score")
