"""Every bad input raises a DatasetError that names the problem and the fix."""

import numpy as np
import pytest
import torch
from data_fakes import drop_checksums, write_d4rl, write_utds_episode

from torchrl_esr.data import DatasetError, load_dataset, write_dataset


def test_missing_source_lists_layouts_and_the_collect_command(minari_root):
    with pytest.raises(DatasetError) as err:
        load_dataset("esr/walker-run/medium-v0")
    msg = str(err.value)
    assert "esr/walker-run/medium-v0" in msg and str(minari_root) in msg
    assert "python recipes/collect_dataset.py env=<pair> level=<level>" in msg
    assert "UTDS" in msg and "D4RL" in msg and "Minari" in msg


def test_folder_in_no_known_layout(tmp_path):
    (tmp_path / "notes.txt").write_text("hi")
    with pytest.raises(DatasetError, match="not in an accepted dataset layout"):
        load_dataset(tmp_path)


def test_size_mismatch_names_both_sizes(tmp_path):
    write_utds_episode(tmp_path, 0, 3, obs_dim=3, act_dim=2)
    with pytest.raises(DatasetError, match="observation size 3 .* observation size is 24"):
        load_dataset(tmp_path, expected_obs_dim=24)
    with pytest.raises(DatasetError, match="action size 2 .* action size is 6"):
        load_dataset(tmp_path, expected_action_dim=6)


def test_nan_is_reported_with_count_and_first_location(episodes, minari_root):
    episodes["next", "reward"][5] = float("nan")
    episodes["observation"][6, 1] = float("inf")  # a state: also row 5's next observation
    episodes["next", "observation"][5, 1] = float("inf")
    write_dataset("esr/bad/nan-v0", episodes)
    with pytest.raises(
        DatasetError, match=r"2 of 7 transitions .*'next/reward': 1.*first is at row 5 \(episode 1\).*drop_invalid=True"
    ):
        load_dataset("esr/bad/nan-v0")
    with pytest.warns(UserWarning, match="dropping those transitions"):
        ds = load_dataset("esr/bad/nan-v0", drop_invalid=True)
    assert len(ds) == 5 and torch.isfinite(ds.data["next", "reward"]).all()


def test_truncated_npz_episode(tmp_path):
    arrays = write_utds_episode(tmp_path, 0, 5)
    np.savez(tmp_path / "episode_000000_5.npz", **{k: v[:4] for k, v in arrays.items()})
    with pytest.raises(DatasetError, match="truncated: its name says 5 steps"):
        load_dataset(tmp_path)


def test_empty_npz_episode(tmp_path):
    write_utds_episode(tmp_path, 0, 0)
    with pytest.raises(DatasetError, match="empty episode"):
        load_dataset(tmp_path)


def test_corrupt_npz(tmp_path):
    write_utds_episode(tmp_path, 0, 3)
    (tmp_path / "episode_000001_3.npz").write_bytes(b"PK\x03\x04 not a zip archive")
    with pytest.raises(DatasetError, match="episode_000001_3.npz: the npz file is corrupt"):
        load_dataset(tmp_path)


def test_npz_without_a_key(tmp_path):
    np.savez(tmp_path / "episode_000000_2.npz", observation=np.zeros((3, 2)), physics=np.zeros((3, 2)))
    with pytest.raises(DatasetError, match=r"lacks the keys \['action', 'reward', 'discount'\]"):
        load_dataset(tmp_path)


def test_corrupt_and_truncated_hdf5(tmp_path):
    good = tmp_path / "good.hdf5"
    write_d4rl(good, n=2000)
    cut = tmp_path / "cut.hdf5"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(DatasetError, match="truncated or corrupt"):
        load_dataset(cut)
    garbage = tmp_path / "garbage.hdf5"
    garbage.write_bytes(b"\x00" * 100)
    with pytest.raises(DatasetError, match="garbage.hdf5: the hdf5 file is truncated or corrupt"):
        load_dataset(garbage)


def test_d4rl_with_unequal_lengths(tmp_path):
    import h5py

    path = tmp_path / "short.hdf5"
    with h5py.File(path, "w") as f:
        for key, n in [("observations", 5), ("actions", 5), ("rewards", 4), ("terminals", 5), ("timeouts", 5)]:
            f[key] = np.zeros((n, 2) if key in ("observations", "actions") else n)
    with pytest.raises(DatasetError, match="empty or truncated"):
        load_dataset(path)


def test_incomplete_minari_dataset(episodes, minari_root):
    path = write_dataset("esr/x/y-v0", episodes)
    (path / "data" / "main_data.hdf5").unlink()
    with pytest.raises(DatasetError, match="incomplete Minari dataset"):
        load_dataset("esr/x/y-v0")


def test_truncated_minari_episode(episodes, minari_root):
    import h5py

    path = write_dataset("esr/x/y-v0", episodes)
    with h5py.File(path / "data" / "main_data.hdf5", "a") as f:
        del f["episode_1/rewards"]
        f["episode_1/rewards"] = np.zeros(2, np.float32)
    with pytest.raises(DatasetError, match="main_data.hdf5 does not match the SHA-256"):
        load_dataset("esr/x/y-v0")
    drop_checksums(path)  # as another writer's dataset: the episode lengths still give it away
    with pytest.raises(DatasetError, match="episode episode_1 is truncated"):
        load_dataset("esr/x/y-v0")


def test_writing_nothing_is_refused(episodes, minari_root):
    with pytest.raises(DatasetError, match="non-empty"):
        write_dataset("esr/x/empty-v0", episodes[:0])
    assert not (minari_root / "esr/x/empty-v0").exists()
