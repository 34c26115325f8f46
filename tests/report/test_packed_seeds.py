"""A packed grid (``seeds=[...]``: one job trains k seeds, each in its own run folder ``POINT/seed=<s>``)
is reported, archived and restored as the same runs laid out as separate seed points."""

from __future__ import annotations

import fcntl
import json
import os
import tarfile
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from hydra.core.override_parser.overrides_parser import OverridesParser
from test_sweep import (
    ESR_CURVES,
    ESR_OFFLINE,
    REPS,
    SAC_CURVE,
    _without_paths,
    config,
    statuses,
    summary,
    write_job,
    write_multirun,
)

from torchrl_esr.report.archive import PACK_FILE, archive_finished_runs, restore_finished_runs
from torchrl_esr.report.grid import expected_points, scan_sweep
from torchrl_esr.report.status import grid_progress
from torchrl_esr.report.writing import write_sweep_report

SEEDS = [0, 1, 2, 3]
PACKED = f"seeds=[{','.join(map(str, SEEDS))}]"  # one value, a list: not a swept key, so no folder name holds it


def write_packed_multirun(sweep: Path, task: list[str], params: dict | None = None) -> None:
    """``multirun.yaml`` as Hydra writes it for ``task``: a fixed ``seeds=[...]`` is in the composed config too."""
    write_multirun(sweep, task, params)
    multirun = yaml.safe_load((sweep / "multirun.yaml").read_text())
    fixed = [o for o in OverridesParser.create().parse_overrides(task) if o.key_or_group == "seeds"]
    multirun["seeds"] = fixed[0].value() if fixed and not fixed[0].is_sweep_override() else None  # a sweep: unset
    (sweep / "multirun.yaml").write_text(yaml.safe_dump(multirun))


def write_packed_seed(
    point: Path, algo: str, seed: int, *, result: dict | None = None, lock_pid: int | None = None
) -> Path:
    """Seed ``seed``'s run of a packed grid point: the ordinary run folder ``POINT/seed=<s>``, as a separate run
    of that seed writes it (``config.yaml`` with ``seed: s``, ``seeds: null``, its own ``run_dir``)."""
    run = point / f"seed={seed}"
    run.mkdir(parents=True)
    (run / "overrides.yaml").write_text(yaml.safe_dump(["env=reacher", f"algo={algo}", PACKED]))
    (run / "config.yaml").write_text(yaml.safe_dump({**config(algo, seed), "seeds": None, "run_dir": str(run)}))
    (run / "logs" / "metrics" / "scalars").mkdir(parents=True)
    (run / "logs" / "metrics" / "scalars" / "online_eval_return.csv").write_text("1000,5.0\n")
    if result is not None:
        (run / "summary.json").write_text(json.dumps(result))
    if lock_pid is not None:
        (run / ".lock").write_text(f"{lock_pid}\n")
    return run


@pytest.fixture
def separate_dir(tmp_path) -> Iterator[Path]:
    """test_sweep's grid as separate seed points: esr seeds 0-3 finished; sac 0 finished, 1 running, 2 stopped,
    3 missing."""
    sweep = tmp_path / "separate"
    sweep.mkdir()
    write_multirun(sweep, ["env=reacher", "algo=esr,sac", "seed=range(0,4)"])
    for seed in SEEDS:
        write_job(sweep, "esr", seed, result=summary("esr", seed, ESR_OFFLINE[seed], ESR_CURVES[seed]))
    write_job(sweep, "sac", 0, result=summary("sac", 0, None, SAC_CURVE))
    running = write_job(sweep, "sac", 1, lock_pid=os.getpid())
    write_job(sweep, "sac", 2, lock_pid=os.getpid())  # a lock nobody holds and no error: killed
    with (running / ".lock").open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        yield sweep


@pytest.fixture
def packed_dir(tmp_path) -> Iterator[Path]:
    """The same runs from ``-m env=reacher algo=esr,sac seeds=[0,1,2,3]``: two jobs, folders ``algo=esr`` and
    ``algo=sac`` (the swept key), each holding its seeds' run folders; sac's seed 3 has none."""
    sweep = tmp_path / "packed"
    sweep.mkdir()
    write_packed_multirun(sweep, ["env=reacher", "algo=esr,sac", PACKED])
    for seed in SEEDS:
        write_packed_seed(
            sweep / "algo=esr", "esr", seed, result=summary("esr", seed, ESR_OFFLINE[seed], ESR_CURVES[seed])
        )
    write_packed_seed(sweep / "algo=sac", "sac", 0, result=summary("sac", 0, None, SAC_CURVE))
    running = write_packed_seed(sweep / "algo=sac", "sac", 1, lock_pid=os.getpid())
    write_packed_seed(sweep / "algo=sac", "sac", 2, lock_pid=os.getpid())
    with (running / ".lock").open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        yield sweep


def test_each_seed_of_a_packed_point_has_its_own_status(packed_dir):
    sweep = scan_sweep(packed_dir)
    assert sweep.expected_from == "multirun.yaml"
    assert statuses(sweep) == {
        **{("esr", seed): "finished" for seed in SEEDS},
        ("sac", 0): "finished",
        ("sac", 1): "running",
        ("sac", 2): "stopped",
        ("sac", 3): "missing",  # no folder algo=sac/seed=3
    }
    assert not sweep.unexpected and not sweep.duplicates and not sweep.unreadable
    by_seed = {(r.point.algo, r.point.seed): r.path for r in sweep.records}
    assert by_seed[("esr", 2)] == packed_dir / "algo=esr" / "seed=2" and by_seed[("sac", 3)] is None
    (esr, sac) = grid_progress(sweep)
    assert esr.counts["finished"] == 4 and sac.left == 3


def test_a_packed_grid_reports_as_the_same_runs_in_separate_seed_points(packed_dir, separate_dir, tmp_path):
    text_packed, packed = write_sweep_report(scan_sweep(packed_dir), tmp_path / "a", reps=REPS)
    text_separate, separate = write_sweep_report(scan_sweep(separate_dir), tmp_path / "b", reps=REPS)
    assert _without_paths(packed) == _without_paths(separate)
    assert packed["counts"] == {"finished": 5, "running": 1, "stopped": 1, "failed": 0, "missing": 1}
    assert packed["final"]["algos"]["esr"]["envs"]["reacher · medium-replay"]["online"]["seeds"] == 4
    assert text_packed.split("## Runs not in the tables")[0].replace(str(packed_dir), "") == text_separate.split(
        "## Runs not in the tables"
    )[0].replace(str(separate_dir), "")


def test_a_packed_job_refused_at_start_up_fails_each_of_its_seeds(tmp_path):
    # The recipe leaves a refused job's folder as Hydra made it, empty: every seed of the job failed.
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_packed_multirun(sweep, ["env=reacher", "algo=esr,sac", PACKED])
    for seed in SEEDS:
        write_packed_seed(sweep / "algo=esr", "esr", seed, result=summary("esr", seed, 1.0, [1.0, 2.0]))
    (sweep / "algo=sac").mkdir()
    records = {(r.point.algo, r.point.seed): r for r in scan_sweep(sweep).records}
    assert [records[("sac", seed)].status for seed in SEEDS] == ["failed"] * 4
    assert all("no config.yaml" in records[("sac", seed)].note for seed in SEEDS)
    assert [records[("esr", seed)].status for seed in SEEDS] == ["finished"] * 4


def test_a_sweep_over_lists_of_seeds_expects_each_jobs_seeds(tmp_path):
    # seeds=[0,1],[2,3] sweeps two lists: two jobs, folders named by them; an empty one failed both its seeds
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_packed_multirun(sweep, ["env=reacher", "algo=esr", "seeds=[0,1],[2,3]"])
    points, variant_keys = expected_points(sweep / "multirun.yaml")
    assert variant_keys == [] and {p.seed for p in points} == set(SEEDS) and {p.method for p in points} == {"esr"}
    for seed in (0, 1):
        write_packed_seed(sweep / "seeds=[0,1]", "esr", seed, result=summary("esr", seed, 1.0, [1.0, 2.0]))
    (sweep / "seeds=[2,3]").mkdir()
    result = scan_sweep(sweep)
    assert statuses(result) == {
        ("esr", 0): "finished",
        ("esr", 1): "finished",
        ("esr", 2): "failed",
        ("esr", 3): "failed",
    }
    assert not result.unexpected and not result.unreadable


def test_a_job_with_seeds_expects_its_seeds_whatever_seed_the_sweep_gives(tmp_path):
    # An experiment sweeping seed with seeds=[...] on the command line (which the recipe refuses): the
    # expected points are each job's seeds, not its seed; the jobs that differ only in seed are one point set.
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_packed_multirun(sweep, ["algo=esr,sac", "seeds=[5,6]"], params={"seed": "range(0,3)"})
    points, variant_keys = expected_points(sweep / "multirun.yaml")
    assert variant_keys == []
    assert sorted((p.algo, p.seed) for p in points) == [("esr", 5), ("esr", 6), ("sac", 5), ("sac", 6)]


def test_seeds_set_by_the_experiment_itself_are_expected_too(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_packed_multirun(sweep, ["algo=esr,sac"])
    multirun = yaml.safe_load((sweep / "multirun.yaml").read_text())
    (sweep / "multirun.yaml").write_text(yaml.safe_dump({**multirun, "seeds": [3, 4, 5]}))  # the config's seeds
    points, _ = expected_points(sweep / "multirun.yaml")
    assert sorted((p.algo, p.seed) for p in points) == [(a, s) for a in ("esr", "sac") for s in (3, 4, 5)]


def test_without_multirun_yaml_packed_seeds_are_inferred_from_their_folders(packed_dir):
    (packed_dir / "multirun.yaml").unlink()
    sweep = scan_sweep(packed_dir)
    assert sweep.expected_from == "folders"
    assert statuses(sweep)[("sac", 3)] == "missing" and statuses(sweep)[("sac", 2)] == "stopped"


def test_a_packed_grid_is_archived_restored_and_reported_from_its_pack_as_its_folders(packed_dir, tmp_path):
    archive, restored = tmp_path / "results" / "packed", tmp_path / "restored"
    added = archive_finished_runs(packed_dir, archive).added
    assert added == [f"algo=esr/seed={seed}" for seed in SEEDS] + ["algo=sac/seed=0"]  # finished seeds only
    with tarfile.open(archive / PACK_FILE) as tar:
        names = set(tar.getnames())
    assert "algo=esr/seed=2/logs/metrics/scalars/online_eval_return.csv" in names
    assert "algo=esr/seed=2/summary.json" in names and not any(name.startswith("algo=sac/seed=1") for name in names)

    archived = scan_sweep(archive)
    assert archived.by_status("finished")[0].path == archive / PACK_FILE / "algo=esr" / "seed=0"
    assert statuses(archived) == {**statuses(scan_sweep(packed_dir)), ("sac", 1): "missing", ("sac", 2): "missing"}
    _, from_sweep = write_sweep_report(scan_sweep(packed_dir), tmp_path / "a", reps=REPS)
    _, from_pack = write_sweep_report(archived, tmp_path / "b", reps=REPS)
    assert from_pack["final"] == from_sweep["final"] and from_pack["runs"] and len(from_pack["runs"]) == 5

    assert restore_finished_runs(archive, restored) == [restored / name for name in added]
    assert (restored / "algo=esr" / "seed=2" / "summary.json").read_bytes() == (
        packed_dir / "algo=esr" / "seed=2" / "summary.json"
    ).read_bytes()
    assert statuses(scan_sweep(restored)) == statuses(archived)
