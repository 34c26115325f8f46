"""IQM, mean and stratified-bootstrap intervals against hand-computed values."""

import numpy as np
import pytest
from rliable import metrics

from torchrl_esr.report import aggregate, aggregate_curves, few_seeds_note

REPS = 300


def test_iqm_is_the_mean_of_the_middle_half():
    # 8 values pooled over 4 seeds x 2 tasks; the middle 50% is 3, 4, 5, 6.
    scores = np.array([[1.0, 1000.0], [7.0, 3.0], [5.0, 2.0], [4.0, 6.0]])  # [seeds, tasks]
    result = aggregate({"algo": scores}, reps=REPS)["algo"]
    assert result.iqm == pytest.approx((3 + 4 + 5 + 6) / 4)
    # mean of the per-task means: task 0 = (1+7+5+4)/4 = 4.25, task 1 = 1011/4 = 252.75
    assert result.mean == pytest.approx((4.25 + 252.75) / 2)
    assert (result.seeds, result.tasks, result.note) == (4, 2, None)


def test_intervals_contain_the_point_estimate():
    scores = np.random.default_rng(0).normal(size=(6, 3))
    result = aggregate({"algo": scores}, reps=REPS)["algo"]
    assert result.iqm_ci[0] <= result.iqm <= result.iqm_ci[1]
    assert result.mean_ci[0] <= result.mean <= result.mean_ci[1]
    assert result.iqm_ci[0] < result.iqm_ci[1]


def test_interval_of_constant_scores_is_the_point():
    result = aggregate({"algo": np.full((5, 2), 7.5)}, reps=REPS)["algo"]
    assert result.iqm == result.iqm_ci[0] == result.iqm_ci[1] == 7.5
    assert result.mean == result.mean_ci[0] == result.mean_ci[1] == 7.5


def test_interval_shrinks_with_more_seeds():
    rng = np.random.default_rng(1)
    few, many = rng.normal(size=(5, 1)), rng.normal(size=(80, 1))
    results = aggregate({"few": few, "many": many}, reps=REPS)
    width = {k: r.iqm_ci[1] - r.iqm_ci[0] for k, r in results.items()}
    assert width["many"] < 0.5 * width["few"]


def test_same_seed_same_intervals_and_global_rng_untouched():
    scores = np.random.default_rng(2).normal(size=(5, 2))
    np.random.seed(123)
    expected_next = np.random.rand()
    np.random.seed(123)
    first = aggregate({"a": scores}, reps=REPS, seed=7)["a"]
    assert np.random.rand() == expected_next  # the bootstrap restored numpy's global state
    second = aggregate({"a": scores}, reps=REPS, seed=7)["a"]
    other = aggregate({"a": scores}, reps=REPS, seed=8)["a"]
    assert first == second
    assert first.iqm_ci != other.iqm_ci


def test_few_seeds_are_aggregated_and_flagged():
    one = aggregate({"a": np.array([[3.0, 5.0]])}, reps=REPS)["a"]  # 1 seed x 2 tasks
    assert one.iqm == one.iqm_ci[0] == one.iqm_ci[1] == 4.0
    assert "one seed" in one.note and "trims nothing" in one.note
    three = aggregate({"a": np.array([[1.0], [2.0], [9.0]])}, reps=REPS)["a"]
    assert three.iqm == pytest.approx(4.0) == three.mean  # N = 3 < 4: nothing trimmed
    assert "3 seeds" in three.note
    assert few_seeds_note(3, 4) == (
        "IQM of 12 values trims 3 from each end; 3 seeds: the bootstrap interval understates the uncertainty"
    )
    assert few_seeds_note(4, 1) is None


def test_as_dict_is_json_ready():
    result = aggregate({"a": np.arange(8.0).reshape(4, 2)}, reps=REPS)["a"].as_dict()
    assert set(result) == {"iqm", "iqm_ci", "mean", "mean_ci", "seeds", "tasks", "confidence", "note"}
    assert isinstance(result["iqm_ci"], list) and len(result["iqm_ci"]) == 2


@pytest.mark.parametrize("seeds", [1, 2, 3, 4, 5, 7, 15])
@pytest.mark.parametrize("tasks", [1, 2, 5])
def test_iqm_is_rliables_to_the_last_bit(seeds, tasks):
    import scipy.stats

    from torchrl_esr.report.aggregate import _interquartile_mean

    rng = np.random.default_rng(seeds * 10 + tasks)
    scores = rng.normal(500.0, 300.0, size=(seeds, tasks))  # [seeds, tasks]
    scores[0, 0] = scores[-1, -1]  # a tie
    assert _interquartile_mean(scores.ravel(), axis=0) == metrics.aggregate_iqm(scores)
    curves = rng.normal(size=(seeds * tasks, 9))  # [runs, steps]
    assert np.array_equal(_interquartile_mean(curves, axis=0), scipy.stats.trim_mean(curves, 0.25, axis=0))
    integers = rng.integers(0, 1000, size=(seeds, tasks))
    assert _interquartile_mean(integers.ravel(), axis=0) == metrics.aggregate_iqm(integers)


def test_curve_iqm_matches_rliable_step_by_step():
    curves = np.random.default_rng(3).normal(size=(5, 2, 7))  # [seeds, tasks, steps]
    result = aggregate_curves({"a": curves}, reps=REPS)["a"]
    expected = [metrics.aggregate_iqm(curves[..., t]) for t in range(7)]
    np.testing.assert_allclose(result.iqm, expected)
    assert result.ci.shape == (2, 7)
    assert np.all(result.ci[0] <= result.iqm) and np.all(result.iqm <= result.ci[1])


@pytest.mark.parametrize(
    ("scores", "match"),
    [
        (np.ones(5), r"scores\[:, None\]"),
        (np.array([[1.0, np.nan]]), "NaN"),
        (np.ones((0, 3)), "empty"),
    ],
)
def test_bad_scores_are_rejected(scores, match):
    with pytest.raises(ValueError, match=match):
        aggregate({"a": scores}, reps=REPS)


def test_bad_settings_are_rejected():
    with pytest.raises(ValueError, match="confidence"):
        aggregate({"a": np.ones((4, 1))}, confidence=95)
    with pytest.raises(ValueError, match="reps"):
        aggregate({"a": np.ones((4, 1))}, reps=0)
