"""Offline, online and fine-tuning buffers: immutability, stored keys, exact mixing."""

import pytest
import torch
from data_fakes import make_episodes

from torchrl_esr.data import (
    TRANSITION_KEYS,
    DatasetError,
    OfflineDataset,
    make_finetune_buffer,
    make_offline_buffer,
    make_online_buffer,
)


def offline_dataset(n_steps=40, reward=0.0):
    data = make_episodes(lengths=(n_steps,), terminal_last=(False,))
    data["next", "reward"].fill_(reward)
    return OfflineDataset.from_transitions(data, dataset_id="test")


def collector_like_batch(n=30, reward=1.0):
    """Online transitions with the extras a torchrl Collector adds."""
    data = make_episodes(lengths=(n,), terminal_last=(False,), seed=3)
    data["next", "reward"].fill_(reward)
    data["done"] = torch.zeros(n, 1, dtype=torch.bool)
    data["collector", "traj_ids"] = torch.zeros(n, dtype=torch.long)
    return data


def sorted_keys(td):
    return sorted(map(str, td.keys(include_nested=True, leaves_only=True)))


EXPECTED_KEYS = sorted(map(str, [k for k in TRANSITION_KEYS]))


def test_offline_buffer_is_immutable_and_samples_the_dataset():
    ds = offline_dataset()
    rb = make_offline_buffer(ds, batch_size=16)
    batch = rb.sample()
    assert batch.batch_size == (16,)
    rows = batch["index"]
    assert torch.equal(batch["observation"], ds.data["observation"][rows])
    with pytest.raises(RuntimeError, match="doesn't allow writing"):
        rb.extend(ds.data[:2])
    assert len(rb) == len(ds)


def test_online_buffer_grows_and_stores_only_transition_keys():
    rb = make_online_buffer(capacity=100, batch_size=8)
    rb.extend(collector_like_batch(30))
    assert len(rb) == 30
    rb.extend(collector_like_batch(30))
    assert len(rb) == 60
    stored = rb.storage._storage.exclude("index")  # torchrl also stores the write index
    assert sorted_keys(stored) == EXPECTED_KEYS


def test_online_buffer_names_missing_keys():
    rb = make_online_buffer(capacity=10, batch_size=2)
    with pytest.raises(KeyError, match="lack the keys"):
        rb.extend(collector_like_batch(4).exclude(("next", "terminated")))


@pytest.mark.parametrize("fraction, batch_size", [(0.5, 256), (0.5, 7), (0.25, 40), (0.9, 10)])
def test_symmetric_batches_hold_exactly_the_offline_fraction(fraction, batch_size):
    online = make_online_buffer(capacity=1000, batch_size=batch_size)
    buffer = make_finetune_buffer(
        "symmetric", online, offline_dataset(reward=0.0), batch_size=batch_size, offline_fraction=fraction
    )
    buffer.extend(collector_like_batch(50, reward=1.0))
    for _ in range(5):
        batch = buffer.sample()
        assert batch.batch_size == (batch_size,)
        n_offline = int((batch["next", "reward"] == 0).sum())
        assert n_offline == round(fraction * batch_size)
        assert sorted_keys(batch) == EXPECTED_KEYS


def test_mixed_buffer_samples_offline_only_before_online_data():
    buffer = make_finetune_buffer("symmetric", make_online_buffer(100, 8), offline_dataset(), batch_size=8)
    assert (buffer.sample()["next", "reward"] == 0).all()


def test_online_mode_never_returns_offline_rows():
    online = make_online_buffer(capacity=100, batch_size=16)
    online.extend(collector_like_batch(20, reward=1.0))  # extending the online buffer directly
    buffer = make_finetune_buffer("online", online, offline_dataset(), batch_size=16)
    batch = buffer.sample()
    assert (batch["next", "reward"] == 1).all() and sorted_keys(batch) == EXPECTED_KEYS
    assert buffer.offline_fraction == 0.0


def test_relabeled_mode_recomputes_offline_rewards_from_next_physics():
    ds = offline_dataset(reward=0.0)
    online = make_online_buffer(capacity=100, batch_size=64)
    online.extend(collector_like_batch(20, reward=1.0))

    def target_reward(next_physics, action):  # a made-up M_j reward: first physics coordinate + 10
        return next_physics[:, 0] + 10.0

    buffer = make_finetune_buffer("relabeled", online, ds, batch_size=64, relabel=target_reward)
    batch = buffer.sample()
    offline_rows = batch[:32]  # the offline part comes first
    assert (offline_rows["next", "reward"] > 5).all() and (batch[32:]["next", "reward"] == 1).all()
    # each offline reward is the relabelled reward of the row with that next observation
    expected = dict(
        zip(
            map(tuple, ds.data["next", "observation"].tolist()),
            (ds.data["next", "physics"][:, 0] + 10).float().tolist(),
        )
    )
    for obs, r in zip(
        offline_rows["next", "observation"].tolist(), offline_rows["next", "reward"].squeeze(-1).tolist()
    ):
        assert r == pytest.approx(expected[tuple(obs)], abs=0)
    assert (ds.data["next", "reward"] == 0).all()  # the dataset itself is not modified


def test_relabeled_needs_physics():
    ds = offline_dataset()
    ds.data = ds.data.exclude("physics", ("next", "physics"))
    with pytest.raises(DatasetError, match="stores no physics state"):
        make_finetune_buffer(
            "relabeled", make_online_buffer(10, 2), ds, batch_size=2, relabel=("reacher", "bottom_left")
        )


def test_bad_mode_and_missing_offline_data():
    online = make_online_buffer(10, 2)
    with pytest.raises(ValueError, match="unknown fine-tuning data mode 'mixed'"):
        make_finetune_buffer("mixed", online, batch_size=2)
    with pytest.raises(ValueError, match="pass offline_dataset"):
        make_finetune_buffer("symmetric", online, batch_size=2)
    with pytest.raises(ValueError, match="needs relabel"):
        make_finetune_buffer("relabeled", online, offline_dataset(), batch_size=2)


def test_relabeled_with_task_pair_matches_live_rewards_of_the_online_task():
    """Offline data logged on reacher top_left, relabelled for bottom_left = live bottom_left rewards."""
    from torchrl_esr.envs import make_env

    env_i = make_env("reacher", "top_left", seed=0, with_physics=True)
    env_j = make_env("reacher", "bottom_left", seed=0, with_physics=True)
    torch.manual_seed(0)
    actions = torch.rand(60, 2) * 2 - 1
    roll_i = env_i.rollout(60, lambda td: td.set("action", actions[td["step_count"].squeeze()]))
    torch.manual_seed(0)
    roll_j = env_j.rollout(60, lambda td: td.set("action", actions[td["step_count"].squeeze()]))
    assert torch.equal(roll_i["next", "physics"], roll_j["next", "physics"])  # same dynamics
    assert not torch.equal(roll_i["next", "reward"], roll_j["next", "reward"])  # different rewards
    assert (roll_j["next", "reward"] > 0).all()  # tiny (the arm is far from the target) but exact
    data = roll_i.select(*TRANSITION_KEYS, "physics", ("next", "physics"))
    data["episode"] = torch.zeros(60, dtype=torch.long)
    ds = OfflineDataset.from_transitions(data, dataset_id="reacher-top_left")
    buffer = make_finetune_buffer(
        "relabeled", make_online_buffer(10, 60), ds, batch_size=60, relabel=("reacher", "bottom_left")
    )
    batch = buffer.sample()  # all offline: the online buffer is empty
    live = dict(zip(map(tuple, roll_j["next", "observation"].tolist()), roll_j["next", "reward"].squeeze(-1).tolist()))
    for obs, r in zip(batch["next", "observation"].tolist(), batch["next", "reward"].squeeze(-1).tolist()):
        assert r == live[tuple(obs)]
    assert len(live) == 60
