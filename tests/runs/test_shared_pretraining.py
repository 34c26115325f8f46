"""Shared pre-training: the wait for the producer, the published folder."""

import json
import multiprocessing
import threading

from torchrl_esr.runs.shared_pretraining import SharedPretraining


def test_publish_is_complete_once_and_find_reads_it_back(tmp_path):
    share = SharedPretraining(tmp_path / "shared" / "key")
    assert share.find() is None
    weights = tmp_path / "pretrained.pt"  # a folder (runs/pretrained.py), copied whole
    weights.mkdir()
    (weights / "state.pt").write_bytes(b"first")
    evals = [[10, {"return": 1.5}]]
    share.publish(weights, offline_step=10, offline_seconds=2.0, offline_evals=evals, source=tmp_path / "a")
    (weights / "state.pt").write_bytes(b"second")  # a later publisher (a resumed producer) changes nothing
    share.publish(weights, offline_step=99, offline_seconds=9.0, offline_evals=[], source=tmp_path / "b")
    found = share.find()
    assert (found.pretrained_file / "state.pt").read_bytes() == b"first" and found.offline_step == 10
    assert found.offline_evals == evals and found.source == str(tmp_path / "a")
    assert sorted(p.name for p in (tmp_path / "shared").iterdir()) == ["key"]  # no staging folder left
    assert json.loads((share.folder / "offline.json").read_text())["offline_seconds"] == 2.0


def _claim_and_hold(folder, ready, release):
    with SharedPretraining(folder).claimed():
        ready.set()
        release.wait(30)


def test_a_claim_waits_while_another_process_holds_it(tmp_path):
    context = multiprocessing.get_context("spawn")
    ready, release = context.Event(), context.Event()
    holder = context.Process(target=_claim_and_hold, args=(tmp_path / "key", ready, release))
    holder.start()
    claimed = threading.Event()

    def claim():
        with SharedPretraining(tmp_path / "key").claimed():
            claimed.set()

    waiter = threading.Thread(target=claim)
    try:
        assert ready.wait(60)
        waiter.start()
        assert not claimed.wait(1.0)  # still held by the other process
    finally:
        release.set()
        holder.join(30)
    waiter.join(30)
    assert claimed.is_set()


def test_a_dead_holder_releases_the_claim(tmp_path):
    context = multiprocessing.get_context("spawn")
    ready, release = context.Event(), context.Event()
    holder = context.Process(target=_claim_and_hold, args=(tmp_path / "key", ready, release))
    holder.start()
    assert ready.wait(60)
    holder.kill()
    holder.join(30)
    with SharedPretraining(tmp_path / "key").claimed():  # the OS released the dead holder's lock
        pass
