"""The sweep report: grid points and their status, IQM tables, curves and files of a fake multirun sweep."""

from __future__ import annotations

import fcntl
import importlib.util
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
import yaml

import torchrl_esr.report.grid as grid_module
from torchrl_esr.config.choices import FinetuneData
from torchrl_esr.config.schema import AlgoConfig, FinetuneConfig, RunConfig
from torchrl_esr.data.dataset import NO_DATASET
from torchrl_esr.envs import get_task_pair
from torchrl_esr.grid_launch import HASH_PREFIX
from torchrl_esr.report.archive import PACK_FILE, archive_finished_runs
from torchrl_esr.report.grid import expected_points, read_run, scan_sweep
from torchrl_esr.report.statistics import ALL_SHARED, pairwise_improvement
from torchrl_esr.report.status import format_progress, grid_progress, launcher_jobs
from torchrl_esr.report.writing import write_sweep_report
from torchrl_esr.runs.layout import RunLayout
from torchrl_esr.runs.run_dir import RunDirectory
from torchrl_esr.train.loop import Progress
from torchrl_esr.train.summary import run_summary

REPS = 200
LEVEL = "medium-replay"
CELL = f"reacher · {LEVEL}"
STEPS = (500, 1000)
# esr: 4 seeds, IQM of 4 values = mean of the middle two.
ESR_OFFLINE = [1.0, 2.0, 3.0, 100.0]  # IQM 2.5
ESR_CURVES = [[1.0, 10.0], [3.0, 20.0], [5.0, 30.0], [7.0, 400.0]]  # final IQM 25; area IQM mean(11.5, 17.5) = 14.5
SAC_CURVE = [0.0, 5.0]


class FakeDataset(NamedTuple):
    """What :func:`run_summary` reads of an OfflineDataset."""

    dataset_id: str
    source: str

    def __len__(self) -> int:
        return 10


def config(algo: str, seed: int, env: str = "reacher") -> dict:
    """The keys of the recipe's resolved config.yaml that the report reads."""
    return {
        "seed": seed,
        "env": {"name": env, "backup_entropy": True},
        "algo": {"name": algo, "lr": 3e-4},
        "dataset": {"kind": "project", "level": LEVEL},
        "finetune": {"data": "online"},
        "scale_name": "small",
    }


def summary(algo: str, seed: int, offline: float | None, curve: list[float], env: str = "reacher") -> dict:
    """A summary.json written by the recipe's own :func:`run_summary`."""
    progress = Progress(
        phase="done",
        offline_step=0 if offline is None else 20,
        online_frames=STEPS[-1],
        offline_seconds=3.0,
        online_seconds=7.0,
        process_seconds=12.0,
        offline_evals=[] if offline is None else [[20, {"return": offline, "return_std": 0.0}]],
        online_evals=[[step, {"return": value, "return_std": 0.0}] for step, value in zip(STEPS, curve)],
    )
    dataset = FakeDataset(f"esr/reacher-top_left/{LEVEL}-v0", "minari")
    settings = RunConfig(
        algo=AlgoConfig(name=algo), seed=seed, scale_name="small", finetune=FinetuneConfig(data=FinetuneData.online)
    )  # what run_summary reads, as config() has it
    return run_summary(settings, get_task_pair(env), dataset, progress)


def write_job(
    sweep: Path, algo: str, seed: int, *, result: dict | None = None, lock_pid: int | None = None, env: str = "reacher"
) -> Path:
    """A grid point's folder (``hydra.job.override_dirname``) as the recipe writes it: config.yaml,
    overrides.yaml, summary.json once finished, a ``.lock`` holding a pid."""
    job = sweep / f"algo={algo},env={env},seed={seed}"
    job.mkdir(parents=True)
    (job / "overrides.yaml").write_text(yaml.safe_dump([f"env={env}", f"algo={algo}", f"seed={seed}"]))
    (job / "config.yaml").write_text(yaml.safe_dump(config(algo, seed, env)))
    if result is not None:
        (job / "summary.json").write_text(json.dumps(result))
    if lock_pid is not None:
        (job / ".lock").write_text(f"{lock_pid}\n")
    return job


def write_multirun(sweep: Path, task: list[str], params: dict | None = None) -> None:
    base = {**config("esr", 0), "hydra": {"overrides": {"task": task}, "sweeper": {"params": params}}}
    (sweep / "multirun.yaml").write_text(yaml.safe_dump(base))


@pytest.fixture
def sweep_dir(tmp_path) -> Iterator[Path]:
    """Grid reacher x {esr, sac} x seeds 0-3: esr all finished; sac 0 finished, 1 running, 2 stopped, 3 missing."""
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["env=reacher", "algo=esr,sac", "seed=range(0,4)"])
    for seed in range(4):
        write_job(sweep, "esr", seed, result=summary("esr", seed, ESR_OFFLINE[seed], ESR_CURVES[seed]))
    write_job(sweep, "sac", 0, result=summary("sac", 0, None, SAC_CURVE))
    running = write_job(sweep, "sac", 1, lock_pid=os.getpid())
    write_job(sweep, "sac", 2, lock_pid=os.getpid())  # a lock file nobody holds and no error: the run was killed
    with (running / ".lock").open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # held, as a live RunDirectory holds it
        yield sweep


def statuses(sweep) -> dict[tuple[str, int], str]:
    return {(r.point.algo, r.point.seed): r.status for r in sweep.records}


def test_every_grid_point_gets_its_status(sweep_dir):
    sweep = scan_sweep(sweep_dir)
    assert sweep.expected_from == "multirun.yaml"
    assert statuses(sweep) == {
        **{("esr", seed): "finished" for seed in range(4)},
        ("sac", 0): "finished",
        ("sac", 1): "running",
        ("sac", 2): "stopped",
        ("sac", 3): "missing",
    }
    assert {r.point.level for r in sweep.records} == {LEVEL}


def test_points_are_placed_by_what_their_folders_hold_whatever_the_folders_names(sweep_dir):
    # grid_launch's names (the swept keys alone, a hash where too long) beside Hydra's older ones
    os.rename(sweep_dir / "algo=esr,env=reacher,seed=0", sweep_dir / "algo=esr,seed=0")
    os.rename(sweep_dir / "algo=sac,env=reacher,seed=2", sweep_dir / f"algo=sac,{HASH_PREFIX}0123456789abcdef")
    sweep = scan_sweep(sweep_dir)
    assert statuses(sweep) == {
        **{("esr", seed): "finished" for seed in range(4)},
        ("sac", 0): "finished",
        ("sac", 1): "running",
        ("sac", 2): "stopped",
        ("sac", 3): "missing",
    }
    assert not sweep.duplicates and not sweep.unexpected and not sweep.unreadable


def test_an_empty_grid_folder_is_a_failed_point(sweep_dir):
    (sweep_dir / "algo=sac,env=reacher,seed=3").mkdir()  # the job stopped before its run began
    record = {(r.point.algo, r.point.seed): r for r in scan_sweep(sweep_dir).records}[("sac", 3)]
    assert record.status == "failed" and "no config.yaml" in record.note


def test_without_multirun_yaml_the_grid_is_inferred_from_the_folders(sweep_dir):
    (sweep_dir / "multirun.yaml").unlink()
    sweep = scan_sweep(sweep_dir)
    assert sweep.expected_from == "folders"
    assert statuses(sweep)[("sac", 3)] == "missing"  # esr ran seed 3, so sac should have
    assert statuses(sweep)[("sac", 2)] == "stopped"


def test_report_tables_hold_the_hand_computed_iqm(sweep_dir, tmp_path):
    text, data = write_sweep_report(scan_sweep(sweep_dir), tmp_path / "out", reps=REPS)
    esr = data["final"]["algos"]["esr"]["envs"][CELL]
    assert esr["online"]["iqm"] == pytest.approx(25.0)
    assert esr["offline"]["iqm"] == pytest.approx(2.5)
    low, high = esr["online"]["iqm_ci"]
    assert low <= 25.0 <= high
    assert data["area_under_curve"]["algos"]["esr"]["envs"][CELL]["online"]["iqm"] == pytest.approx(14.5)
    sac = data["final"]["algos"]["sac"]["envs"][CELL]
    assert sac["offline"] is None and sac["online"]["iqm"] == pytest.approx(5.0) and sac["online"]["seeds"] == 1
    assert f"| {CELL} | 2.5 [" in text and "→ 25.0 [" in text
    # Every esr seed beats sac's one seed: P(esr > sac) = 1; only ESR rows are compared.
    (improvement,) = data["probability_of_improvement"]
    assert (improvement["x"], improvement["y"], improvement["cell"]) == ("esr", "sac", CELL)
    assert improvement["probability"] == pytest.approx(1.0)
    assert (improvement["runs_x"], improvement["runs_y"]) == (4, 1)


def test_report_lists_missing_running_and_stopped_points_and_writes_its_files(sweep_dir, tmp_path):
    out = tmp_path / "out"
    (out / "curves").mkdir(parents=True)
    (out / "curves" / "reacher__another-level.png").write_bytes(b"an earlier report's cell")
    text, data = write_sweep_report(scan_sweep(sweep_dir), out, reps=REPS)
    assert [p.name for p in (out / "curves").iterdir()] == [Path(data["curves"][CELL]["png"]).name]
    not_finished = text.split("## Runs not in the tables")[1]
    assert "### Failed (0)" in not_finished
    for status, seed in (("Missing", 3), ("Running", 1), ("Stopped", 2)):
        section = not_finished.split(f"### {status} (1)")[1].split("###")[0]
        assert f"env=reacher algo=sac level={LEVEL} seed={seed}" in section
    assert data["counts"] == {"finished": 5, "running": 1, "stopped": 1, "failed": 0, "missing": 1}
    points = {(p["algo"], p["seed"]): p["status"] for p in data["points"]}
    assert points[("sac", 3)] == "missing" and points[("sac", 2)] == "stopped"
    assert (out / "report.md").read_text() == text
    assert json.loads((out / "report.json").read_text())["counts"] == data["counts"]
    png = out / data["curves"][CELL]["png"]
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["curves"][CELL]["steps"] == list(STEPS)
    assert f"]({data['curves'][CELL]['png']})" in text


def test_swept_keys_beyond_the_four_become_variants_of_the_method(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["algo=esr", "seed=0,1"], params={"network.num_members": "2,4"})
    points, variant_keys = expected_points(sweep / "multirun.yaml")
    assert variant_keys == ["network.num_members"]
    assert sorted(p.method for p in points) == ["esr[network.num_members=2]"] * 2 + ["esr[network.num_members=4]"] * 2
    job = write_job(sweep, "esr", 0, result=summary("esr", 0, 1.0, [1.0, 2.0]))
    (job / "overrides.yaml").write_text(yaml.safe_dump(["algo=esr", "seed=0", "network.num_members=4"]))
    record = read_run(job, variant_keys)
    assert record.status == "finished" and record.point.method == "esr[network.num_members=4]"
    assert sum(r.status == "missing" for r in scan_sweep(sweep).records) == 3


def test_the_expected_points_are_the_jobs_hydras_sweeper_makes(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    params = {"algo": "choice(esr,sac)", "seed": "range(0,3)", "env": "reacher,reacher_tl_tr"}
    write_multirun(sweep, ["seed=5", "+network.num_members=range(2,6,2)"], params=params)
    points, variant_keys = expected_points(sweep / "multirun.yaml")
    assert variant_keys == ["network.num_members"]  # '+' adds the key; seed=5 on the command line is not swept
    assert len(points) == 2 * 2 * 2 and {p.seed for p in points} == {5}  # the task's seed=5 wins over the params
    assert {p.method for p in points} == {f"{a}[network.num_members={n}]" for a in ("esr", "sac") for n in (2, 4)}
    assert {p.env for p in points} == {"reacher", "reacher_tl_tr"} and {p.level for p in points} == {LEVEL}


def test_command_line_writes_the_report_into_the_sweep(sweep_dir, capsys):
    spec = importlib.util.spec_from_file_location("report_cli", Path(__file__).parents[2] / "recipes" / "report.py")
    cli = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cli)
    assert cli.main([str(sweep_dir), "--reps", str(REPS), "--quiet"]) == 0
    strict = [str(sweep_dir), "--reps", str(REPS), "--quiet", "--strict", "--select-against", "sac"]
    assert cli.main(strict) == 1  # 3 points unfinished
    selection = (sweep_dir / "report" / "selection.md").read_text()
    assert "| esr | 14.5 [" in selection and "Provisional, 3 grid points" in selection
    assert cli.main([str(sweep_dir), "--select-against", "td3"]) == 2  # refused before any work
    assert (sweep_dir / "report" / "report.md").is_file()
    assert (sweep_dir / "report" / "curves").is_dir()
    # The report folder inside the sweep is not mistaken for a run on the second call.
    data = json.loads((sweep_dir / "report" / "report.json").read_text())
    assert data["unreadable"] == [] and data["counts"]["finished"] == 5
    out, err = capsys.readouterr()
    assert "1 missing" in out and "--select-against td3: not a method" in err and "esr, sac" in err


def _without_paths(data: dict) -> dict:
    """``report.json`` without where its runs lie."""
    points = [{k: v for k, v in point.items() if k != "path"} for point in data["points"]]
    runs = [{k: v for k, v in run.items() if k != "path"} for run in data["runs"]]
    return {**data, "sweep": None, "points": points, "runs": runs}


def test_the_report_of_an_archive_read_from_its_pack_equals_the_report_of_the_sweep(tmp_path):
    sweep = tmp_path / "multirun" / "grid"
    sweep.mkdir(parents=True)
    write_multirun(sweep, ["env=reacher", "algo=esr,sac", "seed=range(0,2)"])
    for seed in range(2):
        write_job(sweep, "esr", seed, result=summary("esr", seed, ESR_OFFLINE[seed], ESR_CURVES[seed]))
    write_job(sweep, "sac", 0, result=summary("sac", 0, None, SAC_CURVE))
    write_job(sweep, "sac", 1)  # not finished: not packed, missing from the archive
    archive = tmp_path / "results" / "grid"
    archive_finished_runs(sweep, archive)
    assert sorted(p.name for p in archive.iterdir()) == ["multirun.yaml", PACK_FILE]

    archived = scan_sweep(archive)
    assert {r.point.seed: r.path for r in archived.by_status("finished") if r.point.algo == "esr"} == {
        seed: archive / PACK_FILE / f"algo=esr,env=reacher,seed={seed}" for seed in range(2)
    }
    assert statuses(archived) == {**statuses(scan_sweep(sweep)), ("sac", 1): "missing"}
    _, from_sweep = write_sweep_report(scan_sweep(sweep), tmp_path / "a", reps=REPS)
    _, from_pack = write_sweep_report(archived, tmp_path / "b", reps=REPS)
    from_sweep["counts"].update(stopped=0, missing=1)  # sac 1 is stopped in the sweep, not archived
    sac_1 = next(p for p in from_sweep["points"] if p["algo"] == "sac" and p["seed"] == 1)
    sac_1.update(status="missing", note=None)
    assert _without_paths(from_pack) == _without_paths(from_sweep)
    assert from_pack["final"]["algos"]["esr"] and from_pack["runs"]


def test_a_run_fine_tuned_from_a_shared_pretraining_is_marked_in_the_per_run_table(sweep_dir, tmp_path):
    job = sweep_dir / "algo=esr,env=reacher,seed=1"
    result = json.loads((job / "summary.json").read_text())
    result["offline"]["pretrained_by"] = str(sweep_dir / "algo=esr,env=reacher,seed=0")
    (job / "summary.json").write_text(json.dumps(result))
    text, _ = write_sweep_report(scan_sweep(sweep_dir), tmp_path / "out", reps=REPS)
    rows = [line for line in text.splitlines() if line.startswith("| reacher |") and "| esr |" in line]
    marked = [line for line in rows if "12 (shared pre-training)" in line]
    assert len(rows) == 4 and len(marked) == 1 and "| 1 |" in marked[0]


def test_a_failed_run_shows_the_last_line_of_its_error_file(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["env=reacher", "algo=sac", "seed=0"])
    job = write_job(sweep, "sac", 0, lock_pid=os.getpid())  # begun, nobody holds the lock, no summary
    with RunDirectory.open(job, yaml.safe_load((job / "config.yaml").read_text()), resume=True) as run:
        try:
            raise RuntimeError("Error(s) in loading state_dict for ESRLoss")
        except RuntimeError as error:
            run.record_failure(error)
    (record,) = scan_sweep(sweep).records
    assert record.status == "failed"
    assert record.note.endswith("error.txt: RuntimeError: Error(s) in loading state_dict for ESRLoss")


def test_a_run_killed_without_an_error_is_stopped_and_says_where_the_grid_resumes_it(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["env=reacher", "algo=sac", "seed=0,1"])
    fresh = write_job(sweep, "sac", 0)  # killed before its first checkpoint
    resumable = write_job(sweep, "sac", 1)
    (RunLayout(resumable).checkpoint_dir / "checkpoint-000000000000").mkdir(parents=True)
    records = {r.point.seed: r for r in scan_sweep(sweep).records}
    assert [records[seed].status for seed in (0, 1)] == ["stopped", "stopped"]
    assert records[0].note.endswith("resumes it from the start (no checkpoint yet)")
    assert records[1].note.endswith("resumes it from its last checkpoint")
    error = "--- 2026-12-18 12:00:00, pid 1\nTraceback ...\nValueError: NaN in the batch\n"
    RunLayout(fresh).error_file.write_text(error)
    assert scan_sweep(sweep).records[0].status == "failed"  # an error recorded: failed, not stopped


def test_the_probability_of_improvement_is_given_for_the_final_score_and_for_the_area(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["env=reacher", "algo=esr,sac", "seed=range(0,2)"])
    for seed in range(2):  # esr ends higher (10 > 6) but has the smaller area (5 < 7)
        write_job(sweep, "esr", seed, result=summary("esr", seed, 1.0, [0.0, 10.0]))
        write_job(sweep, "sac", seed, result=summary("sac", seed, None, [8.0, 6.0]))
    text, data = write_sweep_report(scan_sweep(sweep), tmp_path / "out", reps=REPS)
    (final,), (area,) = data["probability_of_improvement"], data["probability_of_improvement_area"]
    assert (final["x"], final["y"], area["x"], area["y"]) == ("esr", "sac", "esr", "sac")
    assert final["probability"] == pytest.approx(1.0) and area["probability"] == pytest.approx(0.0)
    assert "## Probability of improvement of the ESR rows (area under the online curve)" in text


def test_a_run_without_a_dataset_is_reported_at_level_none(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["env=reacher", "algo=sac", "seed=0,1", "dataset=none"])
    multirun = yaml.safe_load((sweep / "multirun.yaml").read_text())
    multirun["dataset"]["kind"] = "none"  # dataset/none.yaml keeps project.yaml's unused level
    (sweep / "multirun.yaml").write_text(yaml.safe_dump(multirun))
    job = write_job(sweep, "sac", 0, result=summary("sac", 0, None, SAC_CURVE))
    job_config = yaml.safe_load((job / "config.yaml").read_text())
    job_config["dataset"]["kind"] = "none"
    (job / "config.yaml").write_text(yaml.safe_dump(job_config))
    expected, _ = expected_points(sweep / "multirun.yaml")
    assert {p.level for p in expected} == {grid_module.NO_DATASET}
    result = scan_sweep(sweep)
    assert statuses(result) == {("sac", 0): "finished", ("sac", 1): "missing"}  # the run found is an expected point
    assert NO_DATASET == grid_module.NO_DATASET  # the kind the data package gives dataset=none


@pytest.mark.parametrize("runs_x, runs_y, tasks", [(1, 1, 1), (5, 5, 1), (3, 7, 4), (6, 2, 5)])
def test_the_pairwise_improvement_equals_rliables(runs_x, runs_y, tasks):
    from rliable import metrics

    rng = np.random.default_rng(runs_x * 100 + runs_y * 10 + tasks)
    x = rng.integers(0, 4, size=(runs_x, tasks)).astype(float)  # few values: many ties
    y = rng.integers(0, 4, size=(runs_y, tasks)).astype(float)
    assert pairwise_improvement(x, y) == pytest.approx(metrics.probability_of_improvement(x, y), abs=1e-12)
    assert pairwise_improvement(x, x) == pytest.approx(0.5)
    assert pairwise_improvement(x + 10, y) == 1.0


def test_two_pairs_are_pooled_into_one_probability_of_improvement_and_one_curve(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["env=reacher,reacher_tl_tr", "algo=esr,sac,iql", "seed=0,1"])
    curves = {  # (algo, env) -> the two seeds' curves at STEPS
        ("esr", "reacher"): [[1.0, 10.0], [3.0, 20.0]],
        ("esr", "reacher_tl_tr"): [[5.0, 30.0], [7.0, 2.0]],
        ("sac", "reacher"): [[0.0, 15.0], [2.0, 5.0]],
        ("sac", "reacher_tl_tr"): [[4.0, 1.0], [6.0, 3.0]],
        ("iql", "reacher"): [[0.0, 0.0], [0.0, 0.0]],  # iql has not run reacher_tl_tr: left out of the pooled curve
    }
    for (algo, env), runs in curves.items():
        for seed, curve in enumerate(runs):
            write_job(sweep, algo, seed, env=env, result=summary(algo, seed, None, curve, env=env))
    text, data = write_sweep_report(scan_sweep(sweep), tmp_path / "out", reps=REPS)

    # final scores: reacher esr (10, 20) vs sac (15, 5): 3 of 4 pairs; tl_tr esr (30, 2) vs sac (1, 3): 3 of 4
    pooled = {(i["x"], i["y"]): i for i in data["probability_of_improvement"] if i["cell"] == ALL_SHARED}
    assert pooled[("esr", "sac")]["probability"] == pytest.approx((3 / 4 + 3 / 4) / 2)
    assert pooled[("esr", "sac")]["tasks"] == 2 and ("esr", "iql") not in pooled  # iql shares one pair only
    # areas: esr reacher (5.5, 11.5) vs sac (7.5, 3.5): 3 of 4; tl_tr esr (17.5, 4.5) vs sac (2.5, 4.5): 3 and a tie
    area = {(i["x"], i["y"]): i for i in data["probability_of_improvement_area"] if i["cell"] == ALL_SHARED}
    assert area[("esr", "sac")]["probability"] == pytest.approx((3 / 4 + 3.5 / 4) / 2)

    curve = data["curves"][ALL_SHARED]
    assert curve["steps"] == list(STEPS) and set(curve["methods"]) == {"esr", "sac"}
    # IQM of the 4 (pair, seed) values at each step = the mean of the middle two
    assert curve["methods"]["esr"]["iqm"] == pytest.approx([(3.0 + 5.0) / 2, (10.0 + 20.0) / 2])
    assert curve["methods"]["sac"]["iqm"] == pytest.approx([(2.0 + 4.0) / 2, (3.0 + 5.0) / 2])
    assert curve["methods"]["esr"]["tasks"] == 2 and curve["methods"]["esr"]["seeds"] == 2
    assert (tmp_path / "out" / curve["png"]).read_bytes()[:4] == b"\x89PNG"
    assert f"]({curve['png']})" in text and "all shared: iql left out" in text


# ------------------------------------------------------------------ --status: progress and time left


def timed(algo: str, seed: int, seconds: float) -> dict:
    return {**summary(algo, seed, 1.0, [0.0, 5.0]), "process_seconds": seconds}


@pytest.fixture
def timed_grid(tmp_path) -> Path:
    """reacher x {esr, sac, iql} x seeds 0-3: esr 3 finished (600, 900, 2400 s), 1 missing; sac 1 finished
    (120 s), 1 stopped, 2 missing; iql nothing finished."""
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["env=reacher", "algo=esr,sac,iql", "seed=range(0,4)"])
    for seed, seconds in enumerate((600.0, 900.0, 2400.0)):
        write_job(sweep, "esr", seed, result=timed("esr", seed, seconds))
    write_job(sweep, "sac", 0, result=timed("sac", 0, 120.0))
    write_job(sweep, "sac", 1)  # a begun run without a summary, a live lock or an error: stopped
    return sweep


def test_each_method_is_counted_by_status_and_timed_by_its_median_run(timed_grid):
    progress = {row.method: row for row in grid_progress(scan_sweep(timed_grid))}
    assert progress["esr"].counts == {"finished": 3, "running": 0, "stopped": 0, "failed": 0, "missing": 1}
    assert progress["sac"].counts == {"finished": 1, "running": 0, "stopped": 1, "failed": 0, "missing": 2}
    assert progress["iql"].counts == {"finished": 0, "running": 0, "stopped": 0, "failed": 0, "missing": 4}
    assert progress["esr"].run_seconds == 900.0  # the median of 600, 900, 2400
    assert progress["esr"].seconds_left == 900.0
    assert progress["sac"].seconds_left == 3 * 120.0  # the stopped point counts as a whole run
    assert progress["iql"].run_seconds is None and progress["iql"].seconds_left is None


def test_runs_on_several_kinds_of_cpu_are_timed_by_those_of_this_machines_kind(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["env=reacher", "algo=esr,sac", "seed=range(0,4)"])
    for seed, (seconds, kind) in enumerate(((1000.0, "AVX2"), (1200.0, "AVX2"), (500.0, "AVX512"))):
        result = timed("esr", seed, seconds)
        write_job(sweep, "esr", seed, result={**result, "machine": {**result["machine"], "cpu_capability": kind}})
    result = timed("sac", 0, 100.0)
    write_job(sweep, "sac", 0, result={**result, "machine": {**result["machine"], "cpu_capability": "AVX2"}})
    scanned = scan_sweep(sweep)
    on_avx512 = {row.method: row for row in grid_progress(scanned, "AVX512")}
    assert (on_avx512["esr"].run_seconds, on_avx512["esr"].timed_on) == (500.0, "AVX512")
    assert (on_avx512["sac"].run_seconds, on_avx512["sac"].timed_on) == (100.0, None)  # no AVX512 run: all
    assert "| esr | 3 | 0 | 0 | 0 | 1 | 8 min (its AVX512 runs) | 8 min |" in format_progress(
        list(on_avx512.values()), jobs=1
    )
    assert {row.method: row.run_seconds for row in grid_progress(scanned, "AVX2")}["esr"] == 1100.0
    assert {row.method: row.run_seconds for row in grid_progress(scanned)}["esr"] == 1000.0  # median of all


def test_the_estimate_divides_by_the_jobs_at_once_and_names_the_untimed_methods(timed_grid):
    text = format_progress(grid_progress(scan_sweep(timed_grid)), jobs=2)
    assert "| method | finished | running | stopped | failed | missing | median run" in text
    assert "| esr | 3 | 0 | 0 | 0 | 1 | 15 min | 15 min |" in text
    assert "| iql | 0 | 0 | 0 | 0 | 4 | — | unknown (no finished run) |" in text
    # (900 + 360) s = 21 min of process time, 10.5 min at 2 jobs
    assert text.endswith(
        "4 of 12 grid points finished; about 21 min of process time left, 10 min at 2 jobs at once, "
        "not counting iql (no finished run to time)."
    )
    untimed = [row for row in grid_progress(scan_sweep(timed_grid)) if row.method == "iql"]
    assert format_progress(untimed, jobs=2).endswith(
        "0 of 4 grid points finished; no estimate yet: no method has a finished run to time."
    )
    with pytest.raises(ValueError, match="jobs must be at least 1"):
        format_progress([], jobs=0)


def test_jobs_at_once_come_from_the_sweeps_launcher():
    assert launcher_jobs({"hydra": {"launcher": {"n_jobs": 2}}}) == 2
    assert launcher_jobs({"hydra": {"launcher": {"array_parallelism": 64}}}) == 64
    assert launcher_jobs({"hydra": {"launcher": {"n_jobs": -1}}}) == 1  # joblib's "all cores" is not a count
    assert launcher_jobs(None) == 1


def test_the_command_line_refuses_a_folder_without_runs_and_writes_nothing(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("report_cli", Path(__file__).parents[2] / "recipes" / "report.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main([str(tmp_path / "nope")]) == 2
    assert "no such folder; pass a grid's sweep folder" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert script.main([str(empty)]) == 2
    assert "no run folders and no multirun.yaml" in capsys.readouterr().err
    assert sorted(tmp_path.rglob("*")) == [empty]  # no report folder written
    for bad in (["--reps", "0"], ["--confidence", "1.5"], ["--confidence", "0"]):
        with pytest.raises(SystemExit) as stop:
            script.main([str(empty), *bad])
        assert stop.value.code == 2 and "Traceback" not in capsys.readouterr().err


def test_the_command_line_prints_the_status_and_writes_nothing(timed_grid, capsys):
    spec = importlib.util.spec_from_file_location("report_cli", Path(__file__).parents[2] / "recipes" / "report.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    before = sorted(timed_grid.rglob("*"))
    assert script.main([str(timed_grid), "--status", "--jobs", "3"]) == 0
    out = capsys.readouterr().out
    assert "at 3 jobs at once" in out and "| sac | 1 | 0 | 1 | 0 | 2 | 2 min | 6 min |" in out
    assert sorted(timed_grid.rglob("*")) == before
    assert script.main([str(timed_grid), "--status", "--jobs", "0"]) == 2
