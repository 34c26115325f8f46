import pytest

from torchrl_esr.report.selection import select_variant
from torchrl_esr.report.statistics import ALL_SHARED


def report(areas, p_area, p_final, *, unfinished=()):
    """A report.json of 3 points per method; ``areas``: method -> area IQM (None: not on every pair)."""
    points = [
        {"method": m, "status": "missing" if (m, seed) in unfinished else "finished"}
        for m in ["esr", *areas]
        for seed in range(3)
    ]
    algos = {
        m: {"overall": None if a is None else {"online": {"iqm": a, "iqm_ci": [a - 1, a + 1]}}}
        for m, a in areas.items()
    }

    def pooled(p):
        return [{"x": m, "y": "esr", "cell": ALL_SHARED, "probability": v} for m, v in p.items()] + [
            {"x": m, "y": "esr", "cell": "reacher · medium-replay", "probability": 1.0}
            for m in p  # per pair: ignored
        ]

    return {
        "points": points,
        "area_under_curve": {"envs": ["reacher · medium-replay", "reacher_tl_tr · medium-replay"], "algos": algos},
        "probability_of_improvement_area": pooled(p_area),
        "probability_of_improvement": pooled(p_final),
    }


def test_the_highest_area_iqm_is_chosen_and_adopted_when_it_beats_the_reference_on_both():
    data = report({"a": 300.0, "b": 500.0, "c": None}, p_area={"a": 0.9, "b": 0.6}, p_final={"a": 0.9, "b": 0.55})
    selection = select_variant(data)
    assert [c.method for c in selection.candidates] == ["b", "a", "c"]
    assert selection.best.method == "b" and selection.complete and selection.adopted
    assert selection.verdict().startswith("**b** has the highest area IQM") and selection.verdict().endswith("adopted.")
    assert "| b | 500.0 [499.0, 501.0] | 3 / 3 | 0.60 | 0.55 |" in selection.markdown()


def test_a_best_variant_at_the_threshold_is_not_adopted_and_the_next_one_does_not_take_its_place():
    data = report({"a": 300.0, "b": 500.0}, p_area={"a": 0.9, "b": 0.7}, p_final={"a": 0.9, "b": 0.5})
    selection = select_variant(data)
    assert selection.best.method == "b" and not selection.passes and not selection.adopted
    assert "0.50 for the final score" in selection.verdict() and "no variant is adopted" in selection.verdict()


def test_an_unfinished_grid_gives_a_provisional_verdict_and_adopts_nothing():
    data = report({"a": 300.0}, p_area={"a": 0.9}, p_final={"a": 0.9}, unfinished={("esr", 2), ("a", 1)})
    selection = select_variant(data)
    assert selection.passes and not selection.complete and not selection.adopted
    assert selection.verdict().startswith("Provisional, 2 grid points") and "would be adopted" in selection.verdict()


def test_without_pooled_probabilities_nothing_passes():
    data = report({"a": 300.0}, p_area={}, p_final={})
    assert select_variant(data).candidates[0].p_area is None and not select_variant(data).passes


def test_an_unknown_reference_or_candidate_names_the_sweeps_methods():
    data = report({"a": 1.0}, p_area={}, p_final={})
    with pytest.raises(ValueError, match="'sac' is not a method of this sweep .methods: a, esr"):
        select_variant(data, "sac")
    with pytest.raises(ValueError, match="b: not methods"):
        select_variant(data, candidates=["a", "b"])
