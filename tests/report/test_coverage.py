"""The data-coverage readings judged one by one on fake numbers, and coverage.md / coverage.png written."""

from __future__ import annotations

import pytest

from torchrl_esr.report.coverage import (
    DOES_NOT_HOLD,
    HOLDS,
    MEASURES,
    NOT_JUDGED,
    READINGS,
    WITHIN_NOISE,
    CoverageScores,
    write_coverage,
)
from torchrl_esr.report.statistics import score_results
from torchrl_esr.report.table import score_summary

REPS = 100
ENV = "quadruped_roll_walk"
# (method, level) -> (offline mean, final online mean), shaped as the paper reads: every reading holds.
PAPER_LIKE = {
    ("esr_vanilla", "medium"): (100.0, 100.0),
    ("esr_vanilla", "medium-replay"): (200.0, 300.0),
    ("esr_vanilla", "expert"): (50.0, 50.0),
    ("esr_vanilla", "replay"): (400.0, 400.0),  # offline range 350, online range 350
    ("esr", "medium"): (300.0, 500.0),
    ("esr", "medium-replay"): (310.0, 580.0),
    ("esr", "expert"): (290.0, 400.0),
    ("esr", "replay"): (320.0, 600.0),  # offline range 30, online range 200; |replay - mr| 20 < |replay - expert| 200
}
# Per reading: one mean that breaks its ordering, and one (method, level) it cannot be judged without.
BROKEN = {
    "R1": (("esr_vanilla", "replay"), (10.0, 400.0)),  # replay below expert offline
    "R2": (("esr_vanilla", "expert"), (50.0, 350.0)),  # expert above medium-replay online
    "R3": (("esr", "expert"), (-100.0, 400.0)),  # esr's offline range 420 > 350
    "R4": (("esr", "expert"), (290.0, 590.0)),  # expert above medium-replay online
    "R5": (("esr", "expert"), (290.0, -100.0)),  # esr's online range 700 > 350
}
NEEDED = {
    "R1": ("esr_vanilla", "expert"),
    "R2": ("esr_vanilla", "medium"),
    "R3": ("esr", "medium"),
    "R4": ("esr", "expert"),
    "R5": ("esr_vanilla", "replay"),
}


def report_data(means: dict, spread: float = 1.0) -> dict:
    """The report.json numbers of three seeds per (method, level): mean - spread, mean, mean + spread."""
    rows = []
    for (method, level), (offline, online) in means.items():
        for seed, shift in enumerate((-spread, 0.0, spread)):
            rows.append(
                {
                    "env": ENV,
                    "method": method,
                    "level": level,
                    "seed": seed,
                    "cell": f"{ENV} · {level}",
                    "offline": offline + shift,
                    "online": online + shift,
                    "area": online / 2 + shift,
                }
            )
    kwargs = {"reps": REPS, "seed": 0}
    return {
        "runs": rows,
        "final": score_summary(score_results(rows, "online"), **kwargs),
        "area_under_curve": score_summary(score_results(rows, "area"), **kwargs),
    }


def judge(key: str, means: dict, spread: float = 1.0):
    (reading,) = [reading for reading in READINGS if reading.key == key]
    return reading.judge(CoverageScores(report_data(means, spread), reps=REPS))


@pytest.mark.parametrize("key", sorted(BROKEN))
def test_a_reading_holds_where_its_orderings_hold_and_the_intervals_separate(key):
    verdict, judged = judge(key, PAPER_LIKE)
    assert verdict == HOLDS and {one for one, _ in judged} == {HOLDS}


@pytest.mark.parametrize("key", sorted(BROKEN))
def test_a_reading_holds_within_noise_where_the_means_order_but_the_intervals_overlap(key):
    verdict, judged = judge(key, PAPER_LIKE, spread=400.0)  # same means, seeds 400 apart
    assert verdict == WITHIN_NOISE and WITHIN_NOISE in {one for one, _ in judged}


@pytest.mark.parametrize("key", sorted(BROKEN))
def test_a_reading_does_not_hold_where_one_ordering_fails_on_the_means(key):
    cell, means = BROKEN[key]
    verdict, judged = judge(key, {**PAPER_LIKE, cell: means})
    assert verdict == DOES_NOT_HOLD and sum(one == DOES_NOT_HOLD for one, _ in judged) >= 1


@pytest.mark.parametrize("key", sorted(NEEDED))
def test_a_reading_is_not_judged_without_a_level_it_needs(key):
    means = {cell: value for cell, value in PAPER_LIKE.items() if cell != NEEDED[key]}
    verdict, judged = judge(key, means)
    assert verdict == NOT_JUDGED and any(numbers.startswith("no finished run for") for _, numbers in judged)


def test_the_online_readings_are_judged_again_on_the_area_and_only_they():
    on_area = {reading.key: reading.with_metrics(MEASURES["on the online area"]) for reading in READINGS}
    assert on_area["R1"] is None and on_area["R3"] is None  # offline readings: no second verdict
    scores = CoverageScores(report_data(PAPER_LIKE), reps=REPS)
    for key in ("R2", "R4", "R5"):
        assert on_area[key].judge(scores)[0] == HOLDS  # PAPER_LIKE's area is online / 2: the same orderings
    # vanilla expert: final online 50 (below medium-replay's 300), area 175 (above medium-replay's 150)
    area_broken = report_data(PAPER_LIKE)
    for row in area_broken["runs"]:
        if (row["method"], row["level"]) == ("esr_vanilla", "expert"):
            row["area"] += 150.0
    area_broken["area_under_curve"] = score_summary(score_results(area_broken["runs"], "area"), reps=REPS, seed=0)
    scores = CoverageScores(area_broken, reps=REPS)
    (r2,) = [reading for reading in READINGS if reading.key == "R2"]
    assert r2.judge(scores)[0] == HOLDS and on_area["R2"].judge(scores)[0] == DOES_NOT_HOLD
    assert any("esr_vanilla medium-replay 150.0 [" in numbers for _, numbers in on_area["R2"].judge(scores)[1])


def test_one_seed_orders_the_means_but_never_separates():
    one_seed = report_data(PAPER_LIKE, spread=0.0)
    one_seed["runs"] = [row for row in one_seed["runs"] if row["seed"] == 1]
    kwargs = {"reps": REPS, "seed": 0}
    one_seed["final"] = score_summary(score_results(one_seed["runs"], "online"), **kwargs)
    verdict, _ = READINGS[0].judge(CoverageScores(one_seed, reps=REPS))
    assert verdict == WITHIN_NOISE


def test_the_numbers_a_reading_rests_on_are_the_means_and_the_bootstrap_ranges():
    _, (replay_over_expert,) = judge("R1", PAPER_LIKE)
    assert (
        replay_over_expert[1].startswith("esr_vanilla replay 400.0 [")
        and "esr_vanilla expert 50.0 [" in (replay_over_expert[1])
    )
    _, ((_, ranges),) = judge("R5", PAPER_LIKE)
    assert "esr_vanilla range over the levels 350.0 [" in ranges and "esr range over the levels 200.0 [" in ranges


def test_coverage_md_tabulates_every_level_and_method_and_the_png_is_drawn(tmp_path):
    scores = CoverageScores(report_data(PAPER_LIKE), reps=REPS)
    text = write_coverage(scores, ("roll", "walk"), tmp_path, command="python recipes/report.py X --coverage")
    assert (tmp_path / "coverage.md").read_text() == text
    assert "| level | method | seeds | offline on roll | final online on walk | online area on walk |" in text
    assert "| replay | esr | 3 | 320.0 [" in text and "] | 600.0 [" in text and "] | 300.0 [" in text
    assert "| reading | section | claim | verdict | on the online area |" in text
    assert text.count("**holds** |") == len(READINGS) + 3  # R2, R4, R5 hold on the area too
    assert "| R1 | " in text and "| **holds** | — |" in text  # an offline reading has no area verdict
    assert (tmp_path / "coverage.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_sweep_of_several_env_pairs_is_refused():
    data = report_data(PAPER_LIKE)
    data["runs"][0] = {**data["runs"][0], "env": "walker_run_jump"}
    with pytest.raises(ValueError, match="one env pair; this sweep has 2"):
        CoverageScores(data)


def test_where_the_agents_were_evaluated_again_every_reading_is_judged_on_those_scores_too(tmp_path):
    data = report_data(PAPER_LIKE)
    for row in data["runs"]:  # evaluated again: the same scores, but vanilla's expert well above them
        broken = (row["method"], row["level"]) == ("esr_vanilla", "expert")
        row["offline_reevaluated"] = row["offline"] + (500.0 if broken else 0.0)
        row["reevaluated"] = row["online"] + (300.0 if broken else 0.0)
    kwargs = {"reps": REPS, "seed": 0}
    data["reevaluated"] = score_summary(score_results(data["runs"], "reevaluated", "offline_reevaluated"), **kwargs)
    scores = CoverageScores(data, reps=REPS)
    again = {reading.key: reading.with_metrics(MEASURES["on the agents evaluated again"]) for reading in READINGS}
    assert again["R1"].judge(scores)[0] == DOES_NOT_HOLD  # vanilla expert 550 above replay 400 offline
    assert again["R2"].judge(scores)[0] == DOES_NOT_HOLD  # vanilla expert 350 above medium-replay 300 online
    assert again["R4"].judge(scores)[0] == HOLDS  # esr's numbers unchanged
    text = write_coverage(scores, ("roll", "walk"), tmp_path)
    assert "| verdict | on the online area | on the agents evaluated again |" in text
    assert (
        "| offline on roll | pre-trained agent on roll, evaluated again | final online on walk | "
        "final agent on walk, evaluated again | online area on walk |"
    ) in text
    r1, r2 = (next(line for line in text.splitlines() if line.startswith(f"| {key} |")) for key in ("R1", "R2"))
    assert r1.endswith("| **holds** | — | **does not hold** |")  # no area for an offline reading
    assert r2.endswith("| **holds** | **holds** | **does not hold** |")
    assert "On the agents evaluated again: does not hold" in text
    assert "esr_vanilla expert 550.0 [" in text


def test_without_evaluations_again_there_is_no_such_column(tmp_path):
    text = write_coverage(CoverageScores(report_data(PAPER_LIKE), reps=REPS), ("roll", "walk"), tmp_path)
    assert "evaluated again" not in text
