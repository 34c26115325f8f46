"""Corrupt files are a DatasetError naming the file, never silent wrong values or a raw h5py error."""

import pytest
from data_fakes import drop_checksums, make_episodes, write_d4rl

from torchrl_esr.data import DatasetError, load_dataset, write_dataset
from torchrl_esr.data.minari_io import verify_checksums

DATASET_ID = "esr/reacher-top_left/expert-v0"


@pytest.fixture
def written(minari_root):
    path = write_dataset(DATASET_ID, make_episodes(lengths=(40, 30)))
    return path, path / "data" / "main_data.hdf5"


def overwrite(file, fraction, size=64):
    raw = bytearray(file.read_bytes())
    at = int(len(raw) * fraction)
    raw[at : at + size] = b"\xff" * size
    file.write_bytes(bytes(raw))


@pytest.mark.parametrize("fraction", [0.2, 0.5])
def test_overwritten_bytes_are_caught_by_the_checksum(written, fraction):
    path, main = written
    assert verify_checksums(path, required=True)
    overwrite(main, fraction)
    with pytest.raises(DatasetError, match=rf"{main}.*SHA-256.*delete the dataset folder.*collect_dataset.py"):
        load_dataset(DATASET_ID)


def test_truncated_file_is_caught(written):
    _, main = written
    main.write_bytes(main.read_bytes()[: main.stat().st_size // 2])
    with pytest.raises(DatasetError, match=rf"{main}.*corrupt or truncated"):
        load_dataset(DATASET_ID)


def test_missing_data_file_is_caught(written):
    path, main = written
    main.unlink()
    with pytest.raises(DatasetError, match="incomplete Minari dataset"):
        load_dataset(DATASET_ID)
    with pytest.raises(DatasetError, match=rf"{main} is missing"):
        verify_checksums(path)


def test_a_dataset_without_checksums_still_loads(written):
    path, _ = written
    drop_checksums(path)
    assert not verify_checksums(path)
    assert len(load_dataset(DATASET_ID)) == 70
    with pytest.raises(DatasetError, match="records no checksums"):
        load_dataset(DATASET_ID, require_checksums=True)


def test_without_checksums_no_raw_hdf5_error_escapes(written):
    """Bytes overwritten anywhere in a foreign file: it loads, or is a DatasetError naming the file (or the NaNs)."""
    path, main = written
    drop_checksums(path)
    clean = main.read_bytes()
    caught = 0
    for percent in range(0, 100, 2):
        main.write_bytes(clean)
        overwrite(main, percent / 100)
        try:
            load_dataset(DATASET_ID)
        except DatasetError as err:
            assert str(main) in str(err) or "non-finite values" in str(err), err  # 0xff bytes are NaNs
            caught += 1
    assert caught >= 5  # headers and B-trees were hit, not only raw values


def test_corrupt_d4rl_file_is_a_dataset_error(tmp_path):
    file = tmp_path / "antmaze.hdf5"
    write_d4rl(file, n=200)
    clean = file.read_bytes()
    caught = 0
    for percent in range(0, 100, 2):
        file.write_bytes(clean)
        overwrite(file, percent / 100)
        try:
            load_dataset(file)
        except DatasetError as err:
            assert str(file) in str(err) or "non-finite values" in str(err), err
            caught += 1
    assert caught >= 1
