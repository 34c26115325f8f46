"""Project datasets as a grid stage: one job collects, the others wait and read; nothing half written is read."""

import json
import logging
import multiprocessing
import os
import time
from dataclasses import asdict
from pathlib import Path

import pytest
import torch
from data_fakes import drop_checksums, make_episodes

import torchrl_esr.data.project as project
from torchrl_esr.data import DatasetError
from torchrl_esr.data.collect import LEVELS, TD3Settings, dataset_id, write_levels
from torchrl_esr.data.project import collection_lock, ensure_levels, offline_dataset
from torchrl_esr.envs import get_task_pair

PAIR = get_task_pair("reacher")
EXPERT = dataset_id("reacher", "top_left", "expert")
FORK = multiprocessing.get_context("fork")


def fake_collect(family, task, frames, seed, root, *, version=0, namespace="esr", overwrite=False, **kwargs):
    """Stands in for TD3: notes the call in ``<root>/collections.log``, takes a second, writes every level."""
    with open(Path(root) / "collections.log", "a") as log:
        log.write(f"{os.getpid()} seed={seed}\n")
    time.sleep(1.0)
    meta = {"algorithm": "td3", "frames": frames, "seed": seed, "td3": asdict(TD3Settings())}
    levels = {level: (make_episodes(lengths=(5,), obs_dim=6, terminal_last=(False,)), meta) for level in LEVELS}
    return write_levels(
        family, task, levels, seed=seed, root=root, version=version, namespace=namespace, overwrite=False
    )


def dataset_cfg(root, **overrides):
    cfg = {
        "namespace": "esr",
        "level": "expert",
        "source": None,
        "root": str(root),
        "collect_if_missing": True,
        "collect_frames": 1000,
        "collect_seed": 0,
        "collect": {},
        "drop_invalid": False,
    }
    return {**cfg, **overrides}


def collections(root):
    log = Path(root) / "collections.log"
    return log.read_text().splitlines() if log.exists() else []


def load_in_child(cfg, barrier, results):
    logging.getLogger(project.__name__).addHandler(logging.FileHandler(Path(cfg["root"]) / f"{os.getpid()}.log"))
    barrier.wait()
    dataset = offline_dataset(cfg, PAIR)
    results.put((len(dataset), float(dataset.data["observation"].sum())))


@pytest.fixture
def faked(monkeypatch):
    monkeypatch.setattr(project, "collect_levels", fake_collect)


def test_two_jobs_needing_a_missing_dataset_collect_it_once_and_both_load_it(tmp_path, faked):
    cfg, barrier, results = dataset_cfg(tmp_path), FORK.Barrier(2), FORK.Queue()
    jobs = [FORK.Process(target=load_in_child, args=(cfg, barrier, results)) for _ in range(2)]
    for job in jobs:
        job.start()
    for job in jobs:
        job.join(60)
    assert [job.exitcode for job in jobs] == [0, 0]
    loaded = [results.get(timeout=5) for _ in jobs]
    assert collections(tmp_path) == [collections(tmp_path)[0]] and collections(tmp_path)[0].endswith("seed=0")
    assert loaded[0] == loaded[1] and loaded[0][0] == 5
    logs = [log.read_text() for log in tmp_path.glob("*.log") if log.name != "collections.log"]
    assert sum("Another job is collecting the datasets esr/reacher-top_left" in log for log in logs) == 1


def hold_lock_then_collect(root, held):
    with collection_lock("reacher", "top_left", root=root):
        held.set()
        fake_collect("reacher", "top_left", 1000, 0, root)


def test_a_job_that_does_not_collect_waits_for_a_collect_stage(tmp_path):
    held = FORK.Event()
    stage = FORK.Process(target=hold_lock_then_collect, args=(tmp_path, held))
    stage.start()
    assert held.wait(30)
    dataset = offline_dataset(dataset_cfg(tmp_path, collect_if_missing=False), PAIR)  # waits, then reads
    stage.join(30)
    assert len(dataset) == 5 and len(collections(tmp_path)) == 1


def test_collection_seed_is_the_config_s_and_another_is_refused(tmp_path, faked):
    assert len(offline_dataset(dataset_cfg(tmp_path, collect_seed=3), PAIR)) == 5
    assert collections(tmp_path)[0].endswith("seed=3")
    with pytest.raises(DatasetError, match=r"seed: dataset 3, config 0.*dataset.collect_seed"):
        offline_dataset(dataset_cfg(tmp_path), PAIR)
    assert len(collections(tmp_path)) == 1


def test_a_dataset_folder_without_checksums_is_not_read_as_complete(tmp_path, faked):
    paths = ensure_levels("reacher", "top_left", ["expert"], 1000, 0, tmp_path)
    drop_checksums(paths["expert"])  # what a copy or writer stopped before the end leaves
    with pytest.raises(DatasetError, match=r"records no checksums.*not a dataset this project finished writing"):
        offline_dataset(dataset_cfg(tmp_path), PAIR)
    (paths["expert"] / "data" / "main_data.hdf5").unlink()
    with pytest.raises(DatasetError, match="not a complete Minari dataset"):
        offline_dataset(dataset_cfg(tmp_path, collect_if_missing=False), PAIR)


def test_a_crash_while_writing_the_levels_leaves_none_of_them(tmp_path, monkeypatch):
    import minari

    create = minari.create_dataset_from_buffers
    calls = []

    def crash_on_the_third(*args, **kwargs):
        calls.append(args[0])
        if len(calls) == 3:
            raise KeyboardInterrupt("killed mid-write")
        return create(*args, **kwargs)

    monkeypatch.setattr(minari, "create_dataset_from_buffers", crash_on_the_third)
    with pytest.raises(KeyboardInterrupt):
        fake_collect("reacher", "top_left", 1000, 0, tmp_path)
    assert not (tmp_path / "esr").exists()  # two levels were built, none renamed into place
    assert list(tmp_path.glob(".tmp-*")) == []
    monkeypatch.setattr(minari, "create_dataset_from_buffers", create)
    monkeypatch.setattr(project, "collect_levels", fake_collect)
    assert len(offline_dataset(dataset_cfg(tmp_path), PAIR)) == 5  # collected again from scratch


def test_collected_datasets_record_their_env_specs(tmp_path, faked):
    offline_dataset(dataset_cfg(tmp_path), PAIR)
    meta = json.loads((tmp_path / EXPERT / "data" / "metadata.json").read_text())
    assert json.loads(meta["env_spec"])["id"] == "torchrl_esr/reacher-top_left-v0"
    assert json.loads(meta["eval_env_spec"])["id"] == "torchrl_esr/reacher-bottom_left-v0"


def test_no_dataset_reads_nothing_and_normalises_nothing(tmp_path):
    dataset = offline_dataset({**dataset_cfg(tmp_path), "kind": "none", "collect_if_missing": True}, PAIR)
    assert len(dataset) == 0 and dataset.dataset_id == "none"
    assert (dataset.obs_dim, dataset.action_dim) == (6, 2)  # the reacher's specs
    obs = torch.randn(4, 6)
    torch.testing.assert_close(dataset.normalize(obs), obs, rtol=0, atol=0)
    assert not any(tmp_path.iterdir())  # nothing collected, no lock taken
