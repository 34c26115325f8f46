"""Grids through ``hydra/launcher=slurm`` on a real single-node cluster (``.ci/slurm/cluster.sh``).

Every run is tiny (seconds of training) but long enough to be interrupted between checkpoints
(1000 pre-training steps, a checkpoint every 100), on one CPU per job, so two jobs run at once on
a two-core machine. A grid's results are compared, evaluation for evaluation, with the
uninterrupted 2 x 2 grid's. Slurm holds a requeued job for about two minutes (its ``BeginTime``);
the tests release it at once (``scontrol update StartTime=now``), which changes nothing but the wait.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from torchrl_esr.grid_launch import LOST, LostJobWatcher
from torchrl_esr.report.grid import read_run
from torchrl_esr.runs.checkpoint import latest_checkpoint, read_progress

pytestmark = pytest.mark.slurm

REPO = Path(__file__).resolve().parents[2]
RUN = [
    "scale=tiny", "finetune.utd_ratio=1", "progress=false", "pretrain.steps=1000", "pretrain.checkpoint_every=100",
    "pretrain.eval_every=500", "finetune.frames=1000", "finetune.eval_every=1000",
]  # fmt: skip
COLLECT = [
    "dataset.collect_frames=1000",
    "dataset.collect.td3.init_random_frames=500",
    "dataset.collect.rollout_episodes=1",
]
SLURM = [
    "hydra/launcher=slurm",
    "hydra.launcher.cpus_per_task=1",
    "hydra.launcher.mem_gb=2",
    "hydra.launcher.timeout_min=30",
]
ENV = {**os.environ, "MUJOCO_GL": "disable", "RL_WARNINGS": "False"}
TIMEOUT = 900  # seconds for one grid command; a tiny grid takes one or two minutes


@dataclass
class Grid:
    """A grid's sweep folder, its command and the first launch's outcome."""

    sweep: Path
    command: list[str]
    done: subprocess.CompletedProcess
    seconds: float


def grid_command(sweep: Path, datasets: Path, *axes: str) -> list[str]:
    return [
        sys.executable, "recipes/esr_o2o.py", "-m", *SLURM, f"hydra.sweep.dir={sweep}", f"dataset.root={datasets}",
        *RUN, *COLLECT, *axes,
    ]  # fmt: skip


def submitted_jobs(sweep: Path) -> list[str]:
    """The SLURM job ids that the sweep's launches submitted (submitit's folders under ``.submitit``)."""
    return sorted({path.name.split("_")[0] for path in (sweep / ".submitit").glob("*")})


def sweep_of(command: list[str]) -> Path:
    return Path(next(arg for arg in command if arg.startswith("hydra.sweep.dir=")).split("=", 1)[1])


def run(command: list[str]) -> subprocess.CompletedProcess:
    """The grid command to its end; past :data:`TIMEOUT` its jobs are cancelled and the test fails."""
    try:
        return subprocess.run(command, cwd=REPO, env=ENV, capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        subprocess.run(["scancel", *submitted_jobs(sweep_of(command))], check=False)
        raise


@pytest.fixture
def launch(tmp_path):
    """``launch(command)``: the grid command in the background, its output in ``tmp_path/launcher.log``.

    After the test, a launcher still running is stopped and its jobs cancelled, so that a failed
    test leaves the cluster free for the next.
    """
    launched: list[tuple[subprocess.Popen, Path]] = []

    def start(command: list[str]) -> subprocess.Popen:
        log = (tmp_path / "launcher.log").open("w")
        process = subprocess.Popen(command, cwd=REPO, env=ENV, stdout=log, stderr=subprocess.STDOUT)
        launched.append((process, sweep_of(command)))
        return process

    yield start
    for process, sweep in launched:
        if process.poll() is None:
            process.kill()
            process.wait()
        if jobs := submitted_jobs(sweep):
            subprocess.run(["scancel", *jobs], check=False)


def evals(run_dir: Path) -> tuple[list, list]:
    summary = json.loads((run_dir / "summary.json").read_text())
    return summary["offline"]["evals"], summary["online"]["evals"]


def job_logs(sweep: Path) -> dict[str, str]:
    """``{job id: its stdout and stderr}`` of every SLURM job the sweep's launches submitted."""
    logs: dict[str, str] = {}
    for path in sorted((sweep / ".submitit").glob("*/*_log.*")):
        logs[path.parent.name] = logs.get(path.parent.name, "") + path.read_text(errors="replace")
    return logs


def wait_until(condition, what: str, timeout: float = 300, process: subprocess.Popen | None = None):
    """Poll ``condition`` until it returns something true; fail after ``timeout`` s or once ``process`` ended."""
    deadline = time.time() + timeout
    while not (value := condition()):
        assert process is None or process.poll() is None, f"the grid command ended before {what}"
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)
    return value


def checkpointed_step(run_dir: Path) -> int | None:
    checkpoint = latest_checkpoint(run_dir) if (run_dir / "checkpoints").is_dir() else None
    return None if checkpoint is None else read_progress(checkpoint)["offline_step"]


def slurm_job(run_dir: Path) -> dict[str, str] | None:
    """The SLURM ids of the job running in ``run_dir`` (from its lock's pid), or None before it runs."""
    try:
        pid = int((run_dir / ".lock").read_text())
        environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    except (OSError, ValueError):
        return None
    env = dict(item.decode().split("=", 1) for item in environ if b"=" in item)
    if "SLURM_ARRAY_JOB_ID" not in env:
        return None
    return {"array": f"{env['SLURM_ARRAY_JOB_ID']}_{env['SLURM_ARRAY_TASK_ID']}", "job": env["SLURM_JOB_ID"]}


def job_pids(job: str, step: str | None = None) -> list[int]:
    """The processes of SLURM job ``job`` (of its step ``step``, e.g. ``batch`` or ``0``) on this node."""
    listed = subprocess.run(["scontrol", "listpids", job], capture_output=True, text=True)
    rows = [line.split() for line in listed.stdout.splitlines()[1:]]
    return [int(row[0]) for row in rows if len(row) > 2 and row[0].isdigit() and step in (None, row[2])]


def kill_job(job: str) -> None:
    """SIGKILL every process of ``job`` (once it has some): it ends FAILED, with no result."""
    for pid in wait_until(lambda: job_pids(job), f"the processes of {job}", timeout=60):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def queue_state(job: str) -> str:
    out = subprocess.run(["squeue", "--noheader", "--format=%T|%r", f"--jobs={job}"], capture_output=True, text=True)
    return out.stdout.strip()


def release_requeued(job: str) -> str:
    """Wait until ``job`` is requeued (pending until its BeginTime) and let it start now; returns what squeue said."""
    state = wait_until(lambda: (s := queue_state(job)).startswith("PENDING") and s, f"{job} to be requeued")
    subprocess.run(["scontrol", "update", f"JobId={job}", "StartTime=now"], check=True)
    return state


def stamps(sweep: Path) -> dict[Path, int]:
    """Modification times of the files of the sweep's run folders: not the launcher's (``.submitit``,
    ``multirun.yaml``) nor the ``.lock`` that each job writes its pid in."""
    return {
        path: path.stat().st_mtime_ns
        for path in sweep.rglob("*")
        if path.is_file() and ".submitit" not in path.parts and path.name not in ("multirun.yaml", ".lock")
    }


@pytest.fixture(scope="module")
def datasets(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("minari")  # empty: the first grid's jobs collect the dataset


@pytest.fixture(scope="module")
def reference(cluster, datasets, tmp_path_factory, record_wall_time) -> Grid:
    """The uninterrupted 2 x 2 grid, algo=esr,sac x seed=0,1, the first to need the missing dataset."""
    sweep = tmp_path_factory.mktemp("reference")
    command = grid_command(sweep, datasets, "algo=esr,sac", "seed=0,1")
    start = time.perf_counter()
    done = run(command)
    seconds = time.perf_counter() - start
    record_wall_time("2 x 2 grid, first launch (module fixture)", seconds, f"exit status {done.returncode}")
    return Grid(sweep, command, done, seconds)


def test_a_2x2_grid_ends_with_4_summaries_and_the_same_command_again_rewrites_nothing(reference, wall_time):
    assert reference.done.returncode == 0, reference.done.stderr[-4000:]
    runs = sorted(path.parent.name for path in reference.sweep.glob("*/summary.json"))
    assert runs == [f"algo={algo},seed={seed}" for algo in ("esr", "sac") for seed in (0, 1)]
    assert all(evals(reference.sweep / name)[1] for name in runs)
    first_jobs = set(job_logs(reference.sweep))
    before = stamps(reference.sweep)

    start = time.perf_counter()
    again = run(reference.command)
    seconds = time.perf_counter() - start
    assert again.returncode == 0, again.stderr[-4000:]
    new_jobs = {job: log for job, log in job_logs(reference.sweep).items() if job not in first_jobs}
    assert len(new_jobs) == 4 and all("already finished" in log for log in new_jobs.values())
    assert stamps(reference.sweep) == before  # nothing trained, nothing rewritten
    assert seconds < reference.seconds
    wall_time(
        f"4 summaries in {reference.seconds:.0f} s; again: 4 jobs each 'already finished' in {seconds:.0f} s, "
        f"{len(before)} files unchanged"
    )


def test_of_two_jobs_needing_the_missing_dataset_one_collects_and_the_other_waits_and_reads_it(
    reference, datasets, wall_time
):
    assert reference.done.returncode == 0, reference.done.stderr[-4000:]
    logs = job_logs(reference.sweep)
    collected = [job for job, log in logs.items() if "medium-replay-v0: " in log and "transitions" in log]
    waited = [job for job, log in logs.items() if "Another job is collecting the datasets" in log]
    assert len(collected) == 1 and waited and collected[0] not in waited
    assert [path.name for path in (datasets / "esr-demo").iterdir() if path.is_dir()] == ["reacher-top_left"]
    ids = {json.loads((path.parent / "summary.json").read_text())["dataset"]["id"] for path in
           reference.sweep.glob("*/summary.json")}  # fmt: skip
    assert len(ids) == 1
    wall_time(f"job {collected[0]} collected, {', '.join(waited)} waited for it; all 4 runs read {ids.pop()}")


def test_preemption_by_usr2_and_a_scontrol_requeue_each_end_equal_to_an_uninterrupted_run(
    reference, datasets, tmp_path, launch, wall_time
):
    assert reference.done.returncode == 0, reference.done.stderr[-4000:]
    sweep = tmp_path / "grid"
    grid = launch(grid_command(sweep, datasets, "algo=esr", "seed=0,1"))
    preempted, requeued = sweep / "seed=0", sweep / "seed=1"
    jobs = {}
    for run_dir in (preempted, requeued):
        wait_until(lambda r=run_dir: checkpointed_step(r), f"a checkpoint in {run_dir.name}", process=grid)
        jobs[run_dir] = wait_until(lambda r=run_dir: slurm_job(r), f"the job of {run_dir.name}")
    subprocess.run(["scancel", "--signal=USR2", jobs[preempted]["array"]], check=True)  # preemption / time limit
    subprocess.run(["scontrol", "requeue", jobs[requeued]["array"]], check=True)  # SIGTERM, then requeued
    seen = {run_dir: release_requeued(jobs[run_dir]["array"]) for run_dir in (preempted, requeued)}
    stopped_at = {run_dir: checkpointed_step(run_dir) for run_dir in (preempted, requeued)}
    assert grid.wait(TIMEOUT) == 0, (tmp_path / "launcher.log").read_text()[-4000:]

    logs = job_logs(sweep)
    for run_dir, signame in ((preempted, "SIGUSR2"), (requeued, "SIGTERM")):
        log = logs[jobs[run_dir]["array"]]
        assert f"received {signame}: stopping at the next checkpoint" in log
        assert log.count("Starting with JobEnvironment") == 2  # the first start, and the requeued one
        assert 100 <= stopped_at[run_dir] < 1000
        assert evals(run_dir) == evals(reference.sweep / f"algo=esr,{run_dir.name}")
    wall_time(
        f"USR2: stopped at pre-training step {stopped_at[preempted]}, requeued by submitit ({seen[preempted]}); "
        f"scontrol requeue: SIGTERM, stopped at step {stopped_at[requeued]} ({seen[requeued]}); "
        "both resumed to every evaluation of the uninterrupted run"
    )


def test_a_job_step_killed_fails_its_point_only_and_the_relaunch_finishes_it_from_its_checkpoint(
    reference, datasets, tmp_path, launch, wall_time
):
    assert reference.done.returncode == 0, reference.done.stderr[-4000:]
    sweep = tmp_path / "grid"
    command = grid_command(sweep, datasets, "algo=esr", "seed=0,1")
    start = time.perf_counter()
    grid = launch(command)
    survivor, killed = sweep / "seed=0", sweep / "seed=1"
    wait_until(lambda: checkpointed_step(killed), "a checkpoint of the job to kill", process=grid)
    job = wait_until(lambda: slurm_job(killed), "the job to kill")
    srun = [pid for pid in job_pids(job["job"], "batch") if Path(f"/proc/{pid}/comm").read_text().strip() == "srun"]
    task = job_pids(job["job"], "0")  # the run's python
    assert srun and task
    for pid in task + srun:
        os.kill(pid, signal.SIGKILL)  # as on a node lost: the step dies at once, checkpointing nothing more
    returncode = grid.wait(TIMEOUT)
    seconds = time.perf_counter() - start
    output = (tmp_path / "launcher.log").read_text()
    assert returncode != 0 and "has not produced any output (state: FAILED" in output, output[-4000:]
    assert (survivor / "summary.json").is_file()  # the launcher let the other point end first
    record = read_run(killed)
    assert record.status == "stopped" and "from its last checkpoint" in record.note
    stopped_at = checkpointed_step(killed)
    state = subprocess.run(["sacct", "--noheader", "-X", "--parsable2", "-o", "State", "-j", job["array"]],
                           capture_output=True, text=True).stdout.strip()  # fmt: skip

    before = (survivor / "summary.json").stat().st_mtime_ns
    start_again = time.perf_counter()
    again = run(command)
    seconds_again = time.perf_counter() - start_again
    assert again.returncode == 0, again.stderr[-4000:]
    assert (survivor / "summary.json").stat().st_mtime_ns == before
    assert evals(killed) == evals(reference.sweep / "algo=esr,seed=1")
    assert evals(survivor) == evals(reference.sweep / "algo=esr,seed=0")
    wall_time(
        f"the step's python and srun killed, last checkpoint at pre-training step {stopped_at}: sacct {state}, "
        f"the launcher returned {returncode} "
        f"after {seconds:.0f} s with the other point finished; the relaunch ({seconds_again:.0f} s) resumed it "
        "to every evaluation of the uninterrupted run"
    )


@pytest.mark.parametrize("accounting", [True, False], ids=["sacct", "no_accounting"])
def test_a_lost_job_is_found_and_reported_once_the_others_ended(cluster, tmp_path, monkeypatch, accounting, wall_time):
    if not accounting:  # a cluster without accounting: sacct fails on every call
        (tmp_path / "bin").mkdir()
        (tmp_path / "bin" / "sacct").write_text(
            "#!/bin/sh\necho 'sacct: error: accounting storage is disabled' >&2\nexit 1\n"
        )
        (tmp_path / "bin" / "sacct").chmod(0o755)
        monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}:{os.environ['PATH']}")
    submit = ["sbatch", "--parsable", "--cpus-per-task=1", "--mem=100M", f"--output={tmp_path}/%j.out", "--wrap"]
    lost = subprocess.run([*submit, "sleep 300"], capture_output=True, text=True, check=True).stdout.strip()
    other = subprocess.run([*submit[:-1], "--array=0", "--wrap", "sleep 15"], capture_output=True, text=True,
                           check=True).stdout.strip()  # fmt: skip
    try:
        watcher = LostJobWatcher(delay_s=1)
        for job in (lost, other, f"{other}_0"):  # submitit registers an array and its tasks
            watcher.register_job(job)
            wait_until(lambda j=job: queue_state(j).startswith("RUNNING"), f"{job} to run", timeout=60)
        kill_job(lost)  # its processes die without a result, as on a node lost
        state = wait_until(
            lambda: (s := watcher.get_state(lost, mode="force")) not in LostJobWatcher.INCOMPLETE and s,
            f"{lost} to end",
        )
        assert state == ("FAILED" if accounting else LOST), state
        assert not watcher.is_done(lost, mode="force")  # the other job still runs: not reported yet
        wait_until(lambda: watcher.is_done(lost, mode="force"), f"{lost} reported", timeout=60)
        assert not queue_state(other)  # reported once the other job had left the queue
    finally:
        subprocess.run(["scancel", lost, other], check=True)
    wall_time(f"killed job {lost} seen as {state}; reported done once job {other} had ended")
