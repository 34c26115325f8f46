"""Archiving a grid's finished runs and restoring them on another machine."""

import importlib.util
import json
from pathlib import Path

import pytest
import yaml

from torchrl_esr.errors import ConfigError
from torchrl_esr.grid_launch import HASH_PREFIX, point_dirname
from torchrl_esr.report.archive import archive_finished_runs, restore_finished_runs
from torchrl_esr.runs.run_dir import RunDirectory

CONFIG = {"env": {"name": "reacher"}, "algo": {"name": "esr"}, "seed": 0, "resume": None}


def _run(folder, *, finished: bool):
    (folder / "checkpoints" / "checkpoint-000000000000").mkdir(parents=True)
    (folder / "checkpoints" / "checkpoint-000000000000" / "state.pt").write_bytes(b"x" * 1000)
    (folder / "pretrained.pt").write_bytes(b"y" * 1000)
    (folder / "logs" / "metrics" / "scalars").mkdir(parents=True)
    (folder / "logs" / "metrics" / "scalars" / "online_eval_return.csv").write_text("1000,5.0\n")
    (folder / "config.yaml").write_text(yaml.safe_dump(CONFIG))
    (folder / "overrides.yaml").write_text(yaml.safe_dump(["algo=esr", "seed=0"]))
    if finished:
        (folder / "summary.json").write_text(json.dumps({"online": {"evals": [[1000, {"return": 5.0}]]}}))


def test_only_finished_runs_and_their_small_files_are_archived_then_restored(tmp_path):
    sweep = tmp_path / "multirun" / "grid"
    _run(sweep / "algo=esr,seed=0", finished=True)
    _run(sweep / "algo=esr,seed=1", finished=False)
    (sweep / "multirun.yaml").write_text("hydra: {}\n")
    archive = tmp_path / "results" / "grid"

    assert archive_finished_runs(sweep, archive) == [archive / "algo=esr,seed=0"]
    kept = sorted(p.relative_to(archive).as_posix() for p in archive.rglob("*") if p.is_file())
    assert kept == [
        "algo=esr,seed=0/config.yaml",
        "algo=esr,seed=0/logs/metrics/scalars/online_eval_return.csv",
        "algo=esr,seed=0/overrides.yaml",
        "algo=esr,seed=0/summary.json",
        "multirun.yaml",
    ]
    assert archive_finished_runs(sweep, archive) == []  # already there: nothing copied or overwritten

    machine_b = tmp_path / "elsewhere" / "multirun" / "grid"
    assert restore_finished_runs(archive, machine_b) == [machine_b / "algo=esr,seed=0"]
    with RunDirectory.open(machine_b / "algo=esr,seed=0", CONFIG, resume=None, in_grid=True) as run:
        assert run.finished  # the grid skips it


def test_restore_keeps_a_run_the_sweep_already_holds(tmp_path):
    archive, sweep = tmp_path / "archive", tmp_path / "sweep"
    _run(archive / "algo=esr,seed=0", finished=True)
    _run(sweep / "algo=esr,seed=0", finished=False)  # resumed here, not yet finished
    assert restore_finished_runs(archive, sweep) == []
    assert not (sweep / "algo=esr,seed=0" / "summary.json").exists()
    assert (sweep / "algo=esr,seed=0" / "pretrained.pt").exists()


def test_a_missing_sweep_folder_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="No sweep folder at .*hydra.sweep.dir"):
        archive_finished_runs(tmp_path / "nope", tmp_path / "archive")


def test_the_command_line_names_a_missing_folder_without_a_traceback(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location(
        "archive_cli", Path(__file__).parents[2] / "recipes" / "archive_runs.py"
    )
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    for argv in ([str(tmp_path / "nope"), str(tmp_path / "archive")], ["--restore", str(tmp_path / "nope"), "x"]):
        with pytest.raises(SystemExit) as stop:
            script.main(argv)
        assert stop.value.code == 2
        assert "Traceback" not in capsys.readouterr().err
    assert sorted(tmp_path.iterdir()) == []  # nothing created


def test_a_filtered_restore_seeds_another_grid_with_the_points_it_shares(tmp_path):
    archive, other_grid = tmp_path / "results" / "screen", tmp_path / "multirun" / "compare"
    for algo in ("esr", "esr_alpha_reset"):
        _run(archive / f"algo={algo},seed=0", finished=True)
        (archive / f"algo={algo},seed=0" / "overrides.yaml").write_text(yaml.safe_dump([f"algo={algo}", "seed=0"]))
    (archive / "multirun.yaml").write_text("hydra: {}\n")

    assert restore_finished_runs(archive, other_grid, only=["algo=esr"]) == [other_grid / "algo=esr,seed=0"]
    assert sorted(p.name for p in other_grid.iterdir()) == ["algo=esr,seed=0"]  # no multirun.yaml of another grid
    renamed = {**CONFIG, "experiment_name": "compare"}  # the same point under the other grid's name
    with RunDirectory.open(other_grid / "algo=esr,seed=0", renamed, resume=None, in_grid=True) as run:
        assert run.finished
    with pytest.raises(ConfigError, match="seed: 0 -> 1"):
        RunDirectory.open(other_grid / "algo=esr,seed=0", {**renamed, "seed": 1}, resume=None, in_grid=True)


def test_folders_of_any_name_are_archived_and_restored_under_their_names(tmp_path):
    # grid_launch's names (the swept keys, a hash past 255 bytes) beside Hydra's older ones
    sweep, archive, restored = tmp_path / "sweep", tmp_path / "archive", tmp_path / "restored"
    long = [f"logger.project={'p' * 150}", f"logger.group={'g' * 150}", "seed=0"]
    names = [point_dirname(long, ["logger.project", "logger.group", "seed"]), "seed=1", "algo=esr,env=reacher,seed=2"]
    for name in names:
        _run(sweep / name, finished=True)
    assert HASH_PREFIX in names[0]
    assert {path.name for path in archive_finished_runs(sweep, archive)} == set(names)
    assert {path.name for path in restore_finished_runs(archive, restored)} == set(names)
