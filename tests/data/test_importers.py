"""UTDS/ExORL and D4RL importers on files written in the real layouts."""

import numpy as np
import torch
from data_fakes import write_d4rl, write_utds_episode

from torchrl_esr.data import import_d4rl_hdf5, import_utds, load_dataset


def test_utds_transitions_follow_the_dummy_first_row_convention(tmp_path):
    folder = tmp_path / "walker_run-td3-medium" / "data"
    ep3 = write_utds_episode(folder, 3, 2, terminal=True)
    ep0 = write_utds_episode(folder, 0, 3)
    data = import_utds(tmp_path / "walker_run-td3-medium")  # finds data/ itself
    assert data.batch_size == (5,)
    # episode 0 first (sorted by index), then episode 3; transition t uses rows t-1 and t
    for row, (ep, t) in enumerate([(ep0, 1), (ep0, 2), (ep0, 3), (ep3, 1), (ep3, 2)]):
        np.testing.assert_array_equal(data["observation"][row].numpy(), ep["observation"][t - 1])
        np.testing.assert_array_equal(data["action"][row].numpy(), ep["action"][t])
        np.testing.assert_array_equal(data["next", "reward"][row].numpy(), ep["reward"][t])
        np.testing.assert_array_equal(data["next", "observation"][row].numpy(), ep["observation"][t])
        np.testing.assert_array_equal(data["physics"][row].numpy(), ep["physics"][t - 1])
        np.testing.assert_array_equal(data["next", "physics"][row].numpy(), ep["physics"][t])
    assert data["episode"].tolist() == [0, 0, 0, 3, 3]
    assert data["next", "terminated"].squeeze(-1).tolist() == [False, False, False, False, True]
    assert data["next", "truncated"].squeeze(-1).tolist() == [False, False, True, False, False]
    assert data["next", "done"].squeeze(-1).tolist() == [False, False, True, False, True]
    assert data["physics"].dtype == torch.float64 and data["observation"].dtype == torch.float32


def test_load_dataset_reads_utds_folders(tmp_path):
    write_utds_episode(tmp_path, 0, 4)
    ds = load_dataset(tmp_path, expected_obs_dim=3, expected_action_dim=2)
    assert len(ds) == 4 and ds.dataset_id == tmp_path.name


def test_d4rl_drops_timeout_rows_and_clips_actions(tmp_path):
    path = tmp_path / "antmaze-umaze-v2.hdf5"
    arr = write_d4rl(path, n=10, timeouts_at=(4,), terminals_at=(2,))
    data = import_d4rl_hdf5(path)
    kept = [0, 1, 2, 3, 5, 6, 7, 8]  # row 4 is a timeout (its successor is a reset), row 9 has no successor
    np.testing.assert_array_equal(data["observation"].numpy(), arr["observations"][kept])
    np.testing.assert_array_equal(data["next", "observation"].numpy(), arr["observations"][[k + 1 for k in kept]])
    np.testing.assert_array_equal(data["next", "reward"].squeeze(-1).numpy(), arr["rewards"][kept])
    clip = 1 - 1e-5
    np.testing.assert_array_equal(data["action"].numpy(), np.clip(arr["actions"][kept], -clip, clip))
    assert data["action"].abs().max() <= clip and np.abs(arr["actions"]).max() > 1
    assert data["next", "terminated"].squeeze(-1).tolist() == [False, False, True, False] + [False] * 4
    assert data["next", "truncated"].squeeze(-1).tolist() == [False, False, False, True] + [False] * 3 + [True]
    assert data["episode"].tolist() == [0, 0, 0, 0, 1, 1, 1, 1]


def test_d4rl_with_next_observations_keeps_every_row(tmp_path):
    path = tmp_path / "d.hdf5"
    arr = write_d4rl(path, n=6, timeouts_at=(2, 5), terminals_at=(), next_obs=True)
    data = load_dataset(path)
    assert len(data) == 6
    np.testing.assert_array_equal(data.data["next", "observation"].numpy(), arr["next_observations"])
    assert data.data["next", "truncated"].squeeze(-1).tolist() == [False, False, True, False, False, True]
    assert data.data["episode"].tolist() == [0, 0, 0, 1, 1, 1]
