"""benchmarks/pex_choice.py's arithmetic: the discounted return-to-go and the per-policy figures."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(scope="module")
def pc(load_benchmark):
    return load_benchmark("pex_choice")


def test_discounted_to_go_sums_the_later_rewards_discounted(pc):
    returns = pc.discounted_to_go(torch.tensor([1.0, 0.0, 2.0]), 0.5)
    torch.testing.assert_close(returns, torch.tensor([1.5, 1.0, 2.0]))


def test_summarise_values_the_action_the_set_took_and_counts_its_choices(pc):
    episode = {
        "reward": torch.tensor([0.0, 1.0, 1.0, 1.0]),
        "value_0": torch.tensor([1.0, 2.0, 3.0, 4.0]),
        "value_1": torch.tensor([5.0, 6.0, 7.0, 8.0]),
        "prob_1": torch.tensor([0.2, 0.8, 0.6, 0.4]),
        "chosen": torch.tensor([0.0, 1.0, 1.0, 0.0]),
        "gap": torch.tensor([0.1, 0.1, 0.3, 0.3]),
    }
    record = pc.summarise([episode], "set", gamma=1.0)
    assert record["return"] == 3.0 and record["pi1_frac"] == 0.5
    assert record["v_acted"] == pytest.approx((1.0 + 6.0) / 2)  # the first half: pi_0's value, then pi_1's
    assert record["mc"] == pytest.approx((3.0 + 3.0) / 2)
    assert pc.summarise([episode], "pi1", gamma=1.0)["v_acted"] == pytest.approx((5.0 + 6.0) / 2)
    assert record["action_gap"] == pytest.approx(0.2)
