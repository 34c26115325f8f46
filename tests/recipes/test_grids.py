"""Grids: every grid point of every experiment has its own folder; run folders resume, refuse or start."""

import itertools
import json
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir
from hydra._internal.config_loader_impl import get_overrides_dirname  # how Hydra named a job's folder
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper  # how Hydra orders a grid's points
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import Override
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from torchrl_esr.config import plain_config, run_settings
from torchrl_esr.config.schema import resumable_settings
from torchrl_esr.errors import ConfigError
from torchrl_esr.grid_launch import (
    NAME_MAX,
    GridLaunch,
    LostJobWatcher,
    point_dirname,
    subdir_override,
    varied_keys,
)
from torchrl_esr.report.archive import restore_finished_runs
from torchrl_esr.report.grid import scan_sweep
from torchrl_esr.runs.checkpoint import latest_checkpoint, read_progress
from torchrl_esr.runs.run_dir import RunDirectory, config_differences
from torchrl_esr.train.pretraining_identity import pretraining_key
from torchrl_esr.train.run import resume_rules
from torchrl_esr.train.task_checks import check_run

REPO = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO / "recipes" / "config"
TINY_SETTINGS = ["pretrain.steps=40", "finetune.utd_ratio=1", "progress=false"]  # on top of scale=tiny
TINY = ["scale=tiny", *TINY_SETTINGS]
EXPERIMENTS = sorted(path.stem for path in (CONFIG_DIR / "experiment").glob("*.yaml"))
ARCHIVES = sorted(path.parent for path in (REPO / "benchmarks" / "results").glob("*/multirun.yaml"))
# issue 36: an ad-hoc grid with these fixed overrides failed on every point with "File name too long"
ISSUE_FIXED = [
    "env=reacher", "network.num_members=2", "network.sf_cells=[16]", "network.head_cells=[16]",
    "network.actor_cells=[16]", "pretrain.steps=40", "pretrain.eval_every=20", "pretrain.checkpoint_every=20",
    "pretrain.log_every=10", "pretrain.batch_size=32", "finetune.batch_size=32", "finetune.frames_per_batch=250",
    "finetune.segment_episodes=1", "finetune.frames=500", "finetune.eval_every=500", "eval.episodes=1",
    "progress=false",
]  # fmt: skip
LONG = {"logger.project": ("p" * 150, "q" * 150), "logger.group": ("g" * 150, "h" * 150)}  # swept values alone > 255


def grid_axes(experiment: str) -> list[list[Override]]:
    """The axes of an experiment's ``hydra.sweeper.params``: each key's overrides, one per value."""
    params = yaml.safe_load((CONFIG_DIR / "experiment" / f"{experiment}.yaml").read_text())["hydra"]["sweeper"]
    parser = OverridesParser.create()
    parsed = parser.parse_overrides([f"{key}={value}" for key, value in params["params"].items()])
    values = [o.sweep_string_iterator() if o.is_sweep_override() else [o.value()] for o in parsed]
    return [parser.parse_overrides([f"{o.key_or_group}={v}" for v in vs]) for o, vs in zip(parsed, values)]


def grid_points(experiment: str) -> list[list[Override]]:
    """The job overrides Hydra's basic sweeper makes of an experiment's sweep: the product of its axes."""
    return [list(point) for point in itertools.product(*grid_axes(experiment))]


def as_strings(experiment: str, point: list[Override]) -> list[str]:
    return [f"experiment={experiment}", *(o.input_line for o in point)]


def grid_config(*overrides: str) -> DictConfig:
    """The config a multirun of the recipe starts from, as its launching process composes it."""
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return GlobalHydra.instance().hydra.compose_config("esr_o2o", list(overrides), run_mode=RunMode.MULTIRUN)


def job_folder(job: list[str], keys: list[str], *hydra_overrides: str) -> Path:
    """A grid job's folder as the job resolves it: its overrides composed with the launch's subdir override."""
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        overrides = [*hydra_overrides, subdir_override(keys), *job]
        cfg = compose(config_name="esr_o2o", overrides=overrides, return_hydra_config=True)
    return Path(cfg.hydra.sweep.dir) / cfg.hydra.sweep.subdir


def hydra_dirname(job: list[str], settings: DictConfig) -> str:
    """The folder name Hydra itself gives a job (``hydra.job.override_dirname``), which grids had before."""
    parsed = OverridesParser.create().parse_overrides(job)
    return get_overrides_dirname(
        parsed, exclude_keys=list(settings.exclude_keys), item_sep=settings.item_sep, kv_sep=settings.kv_sep
    )


def test_the_paper_grids_are_declared():
    assert {"paper_dmc", "paper_metaworld", "paper_antmaze", "ablation_n", "ablation_components"} <= set(EXPERIMENTS)
    assert {"data_coverage", "reward_gap"} <= set(EXPERIMENTS)
    assert len(grid_points("paper_dmc")) == 6 * 4 * 11 * 5
    assert len(grid_points("reward_gap")) == 6 * 5


def test_every_grid_is_listed_in_the_grids_page():
    listed = re.findall(r"^\| `([a-z_]+)`(?:, `([a-z_]+)`)? \|", (REPO / "docs" / "grids.md").read_text(), re.M)
    assert sorted(name for row in listed for name in row if name) == EXPERIMENTS


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_grid_point_gets_its_own_folder_named_by_the_swept_keys(experiment):
    # The folder name is the point's values of the keys the sweep varies (grid_launch.point_dirname):
    # checked against the folders full composes resolve on points that between them take every value of
    # every axis, then applied to the whole product, which composing point by point would take minutes.
    keys = varied_keys(grid_config(f"experiment={experiment}"))
    axes = grid_axes(experiment)
    assert keys == [axis[0].key_or_group for axis in axes if len(axis) > 1]  # the sweep's order
    covering = [[axis[i % len(axis)] for axis in axes] for i in range(max(map(len, axes)))]
    sweep_dir = Path("multirun") / experiment

    def folder(point: list[Override]) -> Path:
        return sweep_dir / point_dirname(as_strings(experiment, point), keys)

    assert [job_folder(as_strings(experiment, point), keys) for point in covering] == [folder(p) for p in covering]
    points = grid_points(experiment)
    assert len({folder(point) for point in points}) == len(points)
    assert all([item.split("=")[0] for item in folder(point).name.split(",")] == keys for point in points)
    # settings that do not change the experiment do not change the folder
    first = as_strings(experiment, points[0])
    assert job_folder([*first, "resume=auto", "progress=false", "threads=2"], keys) == folder(points[0])


def test_the_grid_that_failed_on_long_names_is_named_by_its_swept_keys_alone():
    keys = varied_keys(grid_config(*ISSUE_FIXED, "algo=esr,sac", "seed=0,1", "dataset.root=/tmp/d"))
    assert keys == ["algo", "seed"]
    job = [*ISSUE_FIXED, "algo=sac", "seed=1", "dataset.root=/tmp/d"]
    assert len(hydra_dirname(job, grid_config().hydra.job.config.override_dirname).encode()) > NAME_MAX  # Errno 36
    assert job_folder(job, keys) == Path("multirun/adhoc/algo=sac,seed=1")
    # an axis narrowed to one value on the command line keeps the key that the experiment sweeps
    assert varied_keys(grid_config("experiment=exploration_compare", "algo=esr_author")) == ["seed", "algo", "env"]


def test_a_grid_whose_swept_values_alone_are_too_long_gets_short_stable_hashed_names(tmp_path):
    sweeps = [f"{key}={','.join(values)}" for key, values in LONG.items()]
    keys = varied_keys(grid_config("experiment=reward_gap", *sweeps))
    assert keys == ["algo", "seed", *LONG]
    jobs = [
        ["experiment=reward_gap", "algo=esr", "seed=0", f"logger.project={project}", f"logger.group={group}"]
        for project, group in itertools.product(*LONG.values())
    ]
    names = [job_folder(job, keys).name for job in jobs]
    assert len(set(names)) == 4 and all(len(name.encode()) <= NAME_MAX for name in names)
    assert all(name.startswith("algo=esr,seed=0,logger.project=") and "sha256-" in name for name in names)
    assert [job_folder(job, keys).name for job in jobs] == names  # stable: a requeue finds its folder
    for name in names:
        (tmp_path / name).mkdir()  # the file system takes it


def test_a_packed_grids_seeds_are_one_value_and_name_no_folder():
    # seeds=[3,4,5,6,7] is one value, a list: the job trains those seeds, each in <its folder>/seed=<s>, so the
    # folder is named by the other swept keys (multirun/X/algo=a/seed=3); seeds=[0,1],[2,3] sweeps two lists.
    def config(*task: str) -> DictConfig:
        return OmegaConf.create({"hydra": {"sweeper": {"params": {"algo": "a,b"}}, "overrides": {"task": list(task)}}})

    job = ["experiment=X", "algo=a", "seeds=[3,4,5,6,7]"]
    keys = varied_keys(config("experiment=X", "seeds=[3,4,5,6,7]"))
    assert keys == ["algo"] and point_dirname(job, keys) == "algo=a"
    keys = varied_keys(config("seeds=[0,1],[2,3]"))
    assert keys == ["algo", "seeds"] and point_dirname(["algo=a", "seeds=[0,1]"], keys) == "algo=a,seeds=[0,1]"


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_grid_point_passes_the_start_up_checks(experiment):
    # Seeds aside, every combination of the axes is composed and checked as its run would check it.
    axes = [axis for axis in grid_axes(experiment) if axis[0].key_or_group != "seed"]
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        for point in itertools.product(*axes):
            overrides = [*as_strings(experiment, list(point)), "shared_pretraining=null"]  # a Hydra path otherwise
            check_run(run_settings(plain_config(compose(config_name="esr_o2o", overrides=overrides))))


def resolved(experiment: str, *overrides: str) -> dict:
    """A grid point's config as its run saves it (the share's folder, a Hydra path, set by hand)."""
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(config_name="esr_o2o", overrides=[f"experiment={experiment}", "shared_pretraining=x", *overrides])
    return plain_config(cfg)


@pytest.mark.parametrize("env", ["reacher", "reacher_br_tr"])
def test_the_comparison_runs_the_screens_settings_on_seeds_the_screen_never_used(env):
    screen = resolved("exploration_screen", f"env={env}", "algo=esr", "seed=2")
    comparison = resolved("exploration_compare", f"env={env}", "algo=esr", "seed=3")
    assert config_differences(screen, comparison, ignore=resumable_settings()) == ["seed: 2 -> 3"]
    assert screen["experiment_name"] != comparison["experiment_name"]
    seeds = {
        name: [int(o.value()) for axis in grid_axes(name) if axis[0].key_or_group == "seed" for o in axis]
        for name in ("exploration_screen", "exploration_compare")
    }
    assert seeds == {"exploration_screen": [0, 1, 2], "exploration_compare": [3, 4, 5, 6, 7]}


def test_esr_plus_is_the_option_the_screen_adopted_under_its_own_name():
    chosen = yaml.safe_load((CONFIG_DIR / "algo" / "esr_plus.yaml").read_text())["defaults"][0]
    selection = (REPO / "benchmarks" / "results" / "exploration_screen" / "report" / "selection.md").read_text()
    assert re.search(rf"\*\*{chosen}\*\* has the highest area IQM.*: adopted\.", selection)
    plus, option = (
        resolved("exploration_screen", "env=reacher", f"algo={name}")["algo"] for name in ("esr_plus", chosen)
    )
    assert (plus.pop("name"), option.pop("name")) == ("esr_plus", chosen)
    assert plus == option


@pytest.mark.parametrize("experiment", ["exploration_compare", "claim"])
def test_esr_plus_runs_right_after_esr_whose_pre_training_it_shares(experiment):
    algos = [o.value() for axis in grid_axes(experiment) if axis[0].key_or_group == "algo" for o in axis]
    assert algos[algos.index("esr") + 1] == "esr_plus"
    esr, plus = (resolved(experiment, f"algo={name}", "seed=3") for name in ("esr", "esr_plus"))
    assert pretraining_key(esr, threads=1) == pretraining_key(plus, threads=1)


def test_the_psi_online_diagnostic_is_the_claims_esr_with_psi_trained_and_shares_its_pre_training():
    claim = resolved("claim", "algo=esr", "seed=3")
    diagnostic = resolved("claim_sr_online", "algo=esr_sr_online", "seed=3")
    assert pretraining_key(claim, threads=1) == pretraining_key(diagnostic, threads=1)
    changed = config_differences(claim, diagnostic, ignore=resumable_settings())
    assert changed == ["algo.finetune_sr: False -> True", "algo.name: 'esr' -> 'esr_sr_online'"]
    shared = yaml.safe_load((CONFIG_DIR / "experiment" / "claim_sr_online.yaml").read_text())["shared_pretraining"]
    assert shared == "${hydra:sweep.dir}/../claim/.pretrained"  # the claim grid's published pre-trainings


def test_an_axis_narrowed_on_the_command_line_runs_a_subset_of_the_grid_in_its_order():
    # docs/grids.md, "Some rows first": `-m experiment=exploration_compare algo=esr,esr_plus,rlpd,sac`
    # replaces the config's algo axis where it stands (seed by seed), so its points are the full
    # grid's points without esr_author, in the full grid's order, with the full grid's folders.
    params = yaml.safe_load((CONFIG_DIR / "experiment" / "exploration_compare.yaml").read_text())["hydra"]["sweeper"]
    parser = OverridesParser.create()

    def points(*command_line: str) -> list[list[str]]:
        overrides = parser.parse_overrides([*(f"{k}={v}" for k, v in params["params"].items()), *command_line])
        return BasicSweeper.split_arguments(overrides, max_batch_size=None)[0]

    full, narrowed = points(), points("algo=esr,esr_plus,rlpd,sac")
    assert narrowed == [point for point in full if "algo=esr_author" not in point]
    assert len(full) == 125 and len(narrowed) == 100
    assert narrowed[0][0] == narrowed[19][0] == "seed=3" and narrowed[20][0] == "seed=4"


APP = f"""
import json
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig

import torchrl_esr.train  # the config schema


@hydra.main(config_path={str(CONFIG_DIR)!r}, config_name="esr_o2o", version_base="1.3")
def main(cfg):
    hydra_cfg = HydraConfig.get()
    Path(hydra_cfg.runtime.output_dir, "job.json").write_text(json.dumps(list(hydra_cfg.overrides.task)))


main()
"""


@pytest.mark.parametrize(
    ("swept", "names"),
    [
        (["algo=esr,sac", "seed=0,1"], [f"algo={a},seed={s}" for a in ("esr", "sac") for s in (0, 1)]),
        ([f"{key}={','.join(values)}" for key, values in LONG.items()], None),
    ],
    ids=["issue_grid", "long_swept_values"],
)
def test_a_multirun_puts_each_job_in_the_folder_of_its_swept_values(tmp_path, swept, names):
    # A Hydra app on the recipe's config, each job recording its overrides: the callback, the
    # override it appends and the resolver in the launcher's worker processes, end to end.
    (tmp_path / "app.py").write_text(APP)
    sweep = tmp_path / "sweep"
    command = [sys.executable, str(tmp_path / "app.py"), "-m", "hydra/launcher=local", f"hydra.sweep.dir={sweep}"]
    done = subprocess.run([*command, *ISSUE_FIXED, *swept], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    jobs = {path.parent.name: json.loads(path.read_text()) for path in sweep.glob("*/job.json")}
    assert len(jobs) == 4 and all(len(job) == len(ISSUE_FIXED) + 2 for job in jobs.values())
    keys = [line.split("=")[0] for line in swept]
    assert {name: point_dirname(job, keys) for name, job in jobs.items()} == {name: name for name in jobs}
    if names is not None:
        assert sorted(jobs) == names
    assert all(len(name.encode()) <= NAME_MAX for name in jobs)


def _restored(archive: Path, sweep_dir: Path) -> DictConfig:
    """``archive``'s runs restored into ``sweep_dir``; returns its ``multirun.yaml`` (the config it started from)."""
    restore_finished_runs(archive, sweep_dir)
    return OmegaConf.create(yaml.safe_load((archive / "multirun.yaml").read_text()))


def _resolved_subdir(sweep_dir: Path, job: list[str], keys: list[str], settings: DictConfig) -> str:
    """``hydra.sweep.subdir`` as a job of ``job``'s overrides in ``sweep_dir`` resolves it (the Hydra keys it reads)."""
    hydra = {
        "sweep": {"dir": str(sweep_dir), "subdir": subdir_override(keys).split("=", 1)[1]},
        "overrides": {"task": job},
        "job": {"override_dirname": hydra_dirname(job, settings), "config": {"override_dirname": settings}},
    }
    return OmegaConf.create({"hydra": hydra}).hydra.sweep.subdir


@pytest.mark.parametrize("archive", ARCHIVES, ids=lambda path: path.name)
def test_archived_grids_restored_resolve_to_their_folders_and_report_as_before(archive, tmp_path):
    # The archives of grids run before grid_launch carry Hydra's names (every non-excluded override),
    # later ones the swept keys' names. A restored grid's job resolves its own folder there (resume by
    # rerun), the report places every run, and a point the archive lacks gets the new name.
    grid = _restored(archive, tmp_path)
    keys = varied_keys(grid)
    settings = grid.hydra.job.config.override_dirname
    runs = sorted(path.parent for path in tmp_path.glob("*/summary.json"))
    assert runs
    for run in runs:
        job = yaml.safe_load((run / "overrides.yaml").read_text())
        assert run.name in (hydra_dirname(job, settings), point_dirname(job, keys))
        assert _resolved_subdir(tmp_path, job, keys, settings) == run.name
        unseen = [*(o for o in job if not o.startswith("seed=")), "seed=99"]
        assert _resolved_subdir(tmp_path, unseen, keys, settings) == point_dirname(unseen, keys)
    sweep = scan_sweep(tmp_path)
    assert len(sweep.by_status("finished")) + len(sweep.unexpected) == len(runs)
    assert not sweep.duplicates and not sweep.unreadable


def test_the_grid_callback_names_the_folders_and_on_slurm_watches_for_lost_jobs(monkeypatch):
    from submitit.slurm import slurm

    monkeypatch.setattr(slurm.SlurmJob, "watcher", slurm.SlurmJob.watcher)  # put back after the test
    config = grid_config("hydra/launcher=slurm", *ISSUE_FIXED, "algo=esr,sac", "seed=0,1")
    GridLaunch().on_multirun_start(config=config)
    appended = OmegaConf.to_container(config.hydra.overrides.hydra)[-1]  # unresolved, as Hydra reads it
    assert appended == "hydra.sweep.subdir=${grid_point_dir:'algo','seed'}"
    assert isinstance(slurm.SlurmJob.watcher, LostJobWatcher)

    config = grid_config("hydra.sweep.subdir=by_hand", "algo=esr,sac")
    GridLaunch().on_multirun_start(config=config)
    assert OmegaConf.to_container(config.hydra.overrides.hydra) == ["hydra.sweep.subdir=by_hand"]


def test_slurm_launcher_composes_with_overridable_resources():
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(
            config_name="esr_o2o",
            overrides=["hydra/launcher=slurm", "hydra.launcher.partition=gpu", "hydra.launcher.cpus_per_task=8"],
            return_hydra_config=True,
        )
    launcher = cfg.hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher")
    assert (launcher.partition, launcher.cpus_per_task, launcher.max_num_timeout) == ("gpu", 8, 20)


def test_submitit_renders_the_sbatch_script_with_the_configured_resources(tmp_path):
    slurm = pytest.importorskip("submitit.slurm.slurm")
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose(
            config_name="esr_o2o",
            overrides=["hydra/launcher=slurm", "hydra.launcher.partition=gpu", "hydra.launcher.mem_gb=32"],
            return_hydra_config=True,
        )
    launcher = cfg.hydra.launcher
    script = slurm._make_sbatch_string(
        command="python -m submitit.core._submit",
        folder=tmp_path,
        partition=launcher.partition,
        time=launcher.timeout_min,
        cpus_per_task=launcher.cpus_per_task,
        mem=f"{launcher.mem_gb}GB",
        signal_delay_s=launcher.signal_delay_s,
        array_parallelism=launcher.array_parallelism,
        map_count=100,
    )
    assert "#SBATCH --partition=gpu" in script and "#SBATCH --cpus-per-task=4" in script
    assert "#SBATCH --time=1440" in script and "#SBATCH --mem=32GB" in script
    assert "#SBATCH --array=0-99%64" in script
    assert "#SBATCH --signal=USR2@120" in script  # the run's graceful-stop signal, before the time limit


# ------------------------------------------------------------------ run folders
CONFIG = {"env": {"name": "reacher"}, "seed": 0, "resume": None}
RULES = resume_rules()  # what the schema says about resuming (the settings that may change, those added since)


def test_resume_auto_starts_fresh_continues_a_match_and_refuses_a_mismatch(tmp_path):
    with RunDirectory.open(tmp_path / "run", CONFIG, resume="auto", rules=RULES) as run:
        assert not run.resuming
        run.begin()
    with RunDirectory.open(
        tmp_path / "run", {**CONFIG, "resume": "auto", "threads": 3}, resume="auto", rules=RULES
    ) as run:
        assert run.resuming
    with pytest.raises(ConfigError, match="seed: 0 -> 1"):
        RunDirectory.open(tmp_path / "run", {**CONFIG, "seed": 1}, resume="auto", rules=RULES)


def test_grids_resume_by_default_single_runs_do_not(tmp_path):
    with RunDirectory.open(tmp_path / "run", CONFIG, resume=None, rules=RULES) as run:
        run.begin()
    with RunDirectory.open(tmp_path / "run", CONFIG, resume=None, in_grid=True, rules=RULES) as run:
        assert run.resuming
    with pytest.raises(ConfigError, match="already holds a run"):
        RunDirectory.open(tmp_path / "run", CONFIG, resume=None, rules=RULES)


def test_a_moved_run_folder_resumes(tmp_path):
    with RunDirectory.open(
        tmp_path / "a", {**CONFIG, "run_dir": str(tmp_path / "a")}, resume=False, rules=RULES
    ) as run:
        run.begin()
    os.rename(tmp_path / "a", tmp_path / "b")
    with RunDirectory.open(tmp_path / "b", {**CONFIG, "run_dir": str(tmp_path / "b")}, resume=True, rules=RULES) as run:
        assert run.resuming


def test_a_run_started_before_a_setting_was_added_resumes_with_its_neutral_value(tmp_path):
    with RunDirectory.open(tmp_path / "run", {**CONFIG, "algo": {"name": "esr"}}, resume=False, rules=RULES) as run:
        run.begin()
    upgraded = {**CONFIG, "algo": {"name": "esr", "reset_alpha": False, "optimism_updates": None}}
    with RunDirectory.open(tmp_path / "run", upgraded, resume=True, rules=RULES) as run:
        assert run.resuming
    switched_on = {**CONFIG, "algo": {"name": "esr", "reset_alpha": True}}
    with pytest.raises(ConfigError, match=r"algo.reset_alpha: '<missing>' -> True"):
        RunDirectory.open(tmp_path / "run", switched_on, resume=True, rules=RULES)


def test_a_start_that_never_began_leaves_no_folder_and_a_refused_one_changes_nothing(tmp_path):
    with pytest.raises(RuntimeError), RunDirectory.open(tmp_path / "new", CONFIG, resume=False):
        raise RuntimeError("the dataset could not be built")
    assert not (tmp_path / "new").exists()

    with RunDirectory.open(tmp_path / "old", CONFIG, resume=False) as run:
        run.overrides = ["seed=0"]
        run.begin()
    before = {path.name: path.read_bytes() for path in (tmp_path / "old").iterdir()}
    with pytest.raises(ConfigError):
        RunDirectory.open(tmp_path / "old", CONFIG, resume=False)
    assert {path.name: path.read_bytes() for path in (tmp_path / "old").iterdir()} == before


def test_a_failed_run_keeps_its_traceback_and_says_so_at_once(tmp_path, caplog):
    with pytest.raises(ValueError), RunDirectory.open(tmp_path / "run", CONFIG, resume=None, in_grid=True) as run:
        run.begin()
        raise ValueError("obs has 7 dims, the env 6")
    assert "failed: ValueError: obs has 7 dims, the env 6" in caplog.text  # logged when it happens
    first = (tmp_path / "run" / "error.txt").read_text()
    assert "Traceback" in first and first.rstrip().endswith("ValueError: obs has 7 dims, the env 6")

    with pytest.raises(KeyError), RunDirectory.open(tmp_path / "run", CONFIG, resume="auto"):
        raise KeyError("second attempt")  # a single run (not a grid): recorded, and Hydra prints it
    again = (tmp_path / "run" / "error.txt").read_text()
    assert again.startswith(first) and again.rstrip().endswith("KeyError: 'second attempt'")  # appended

    with pytest.raises(SystemExit), RunDirectory.open(tmp_path / "run", CONFIG, resume="auto"):
        raise SystemExit(143)  # a graceful stop is not a failure
    assert (tmp_path / "run" / "error.txt").read_text() == again


def test_in_a_grid_a_start_that_fails_or_is_refused_says_so_and_leaves_nothing_new(tmp_path, caplog):
    with pytest.raises(FileNotFoundError), RunDirectory.open(tmp_path / "run", CONFIG, resume=None, in_grid=True):
        raise FileNotFoundError("no dataset")
    assert "could not start: FileNotFoundError: no dataset" in caplog.text
    assert not (tmp_path / "run").exists()
    with RunDirectory.open(tmp_path / "run", CONFIG, resume=None, in_grid=True) as run:
        run.begin()
    with pytest.raises(ConfigError):
        RunDirectory.open(tmp_path / "run", {**CONFIG, "seed": 1}, resume=None, in_grid=True)
    assert "was refused: The run in" in caplog.text and "seed: 0 -> 1" in caplog.text


def _hold(path, ready, release):
    with RunDirectory.open(path, CONFIG, resume="auto") as run:
        run.begin()
        ready.set()
        release.wait(30)


def test_a_second_process_in_the_same_folder_is_refused(tmp_path):
    context = multiprocessing.get_context("spawn")
    ready, release = context.Event(), context.Event()
    holder = context.Process(target=_hold, args=(tmp_path / "run", ready, release))
    holder.start()
    try:
        assert ready.wait(60)
        with pytest.raises(ConfigError, match=f"Another process \\(pid {holder.pid}\\) is running"):
            RunDirectory.open(tmp_path / "run", CONFIG, resume="auto")
    finally:
        release.set()
        holder.join(30)
    with RunDirectory.open(tmp_path / "run", CONFIG, resume="auto") as run:  # free again once it ended
        assert run.resuming


# ------------------------------------------------------------------ real grids (slow)
def _recipe(*overrides, timeout=900, env=None):
    env = {**os.environ, "MUJOCO_GL": "disable", "RL_WARNINGS": "False", **(env or {})}
    return subprocess.run(
        [sys.executable, "recipes/esr_o2o.py", *overrides], cwd=REPO, env=env, capture_output=True, text=True,
        timeout=timeout,
    )  # fmt: skip


@pytest.mark.slow
def test_a_tiny_grid_runs_in_parallel_once_and_reports(minari_root, tmp_path):
    # issue 36's ad-hoc grid: 17 fixed overrides, which Hydra's folder names could not hold
    sweep = tmp_path / "sweep"
    grid = ["-m", "hydra/launcher=local", f"hydra.sweep.dir={sweep}", *ISSUE_FIXED, f"dataset.root={minari_root}",
            "algo=esr,sac", "seed=0,1"]  # fmt: skip
    first = _recipe(*grid)
    assert first.returncode == 0, first.stderr[-3000:]
    summaries = sorted(sweep.glob("*/summary.json"))
    assert [path.parent.name for path in summaries] == [
        f"algo={algo},seed={seed}" for algo in ("esr", "sac") for seed in (0, 1)
    ]
    recorded = yaml.safe_load((sweep / "algo=esr,seed=0" / "overrides.yaml").read_text())
    assert [line.split("=")[0] for line in recorded] == [
        *(line.split("=")[0] for line in ISSUE_FIXED),
        "dataset.root",
        "algo",
        "seed",
    ]  # every override, the fixed ones too
    stamps = [path.stat().st_mtime_ns for path in summaries]
    again = _recipe(*grid)
    assert again.returncode == 0 and again.stdout.count("already finished") == 4
    assert [path.stat().st_mtime_ns for path in summaries] == stamps  # nothing trained, nothing rewritten

    (sweep / "algo=sac,seed=1" / "summary.json").unlink()  # as if stopped before it wrote its summary
    report = subprocess.run(
        [sys.executable, "recipes/report.py", str(sweep)], cwd=REPO, capture_output=True, text=True, timeout=300
    )
    assert report.returncode == 0, report.stderr[-3000:]
    text = (sweep / "report" / "report.md").read_text()
    stopped = text.split("### Stopped (1)")[1].split("###")[0]
    assert "seed=1" in stopped and "resumes it" in stopped


@pytest.mark.slow
def test_a_restored_archived_grid_resumes_by_rerun_training_nothing(tmp_path):
    restore_finished_runs(REPO / "benchmarks" / "results" / "claim_pilot", tmp_path)

    def files() -> dict[Path, int]:  # all but the grid's multirun.yaml and the lock each job takes
        return {
            path: path.stat().st_mtime_ns
            for path in tmp_path.rglob("*")
            if path.is_file() and path.name not in ("multirun.yaml", ".lock")
        }

    before = files()
    again = _recipe("-m", "experiment=claim_pilot", "hydra/launcher=local", f"hydra.sweep.dir={tmp_path}")
    assert again.returncode == 0, again.stderr[-3000:]
    assert again.stdout.count("already finished") == 4
    assert files() == before  # in the archive's folders (Hydra's names), nothing trained or rewritten


@pytest.mark.slow
def test_sigterm_while_a_run_collects_its_dataset_ends_it_at_once_with_nothing_written(tmp_path):
    root, run_dir = tmp_path / "datasets", tmp_path / "run"
    process = subprocess.Popen(
        [
            sys.executable, "recipes/esr_o2o.py", *TINY, f"run_dir={run_dir}", f"dataset.root={root}",
            "dataset.collect_if_missing=true", "dataset.collect_frames=1000000",
        ],
        cwd=REPO, env={**os.environ, "MUJOCO_GL": "disable"}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    deadline = time.time() + 300
    while not list(root.glob(".locks/**/*.lock")):  # the collection holds its lock
        assert process.poll() is None and time.time() < deadline, "the run ended before collecting"
        time.sleep(0.05)
    time.sleep(2.0)  # into the collection's loop
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)  # a million frames would take hours
    assert process.returncode == -signal.SIGTERM, stderr[-2000:]
    assert b"stopping at the next checkpoint" not in stderr
    assert not [path for path in root.rglob("*") if path.is_file() and ".locks" not in path.parts]  # no dataset
    assert not (run_dir / "checkpoints").exists() or not any((run_dir / "checkpoints").iterdir())


@pytest.mark.slow
def test_sigterm_checkpoints_and_the_requeued_run_ends_equal_to_an_uninterrupted_one(minari_root, tmp_path):
    common = [
        f"dataset.root={minari_root}", "finetune.frames=1000", "finetune.eval_every=1000", *TINY,
        "pretrain.steps=400", "pretrain.checkpoint_every=100", "pretrain.eval_every=200",
    ]  # fmt: skip
    straight = tmp_path / "straight"
    assert _recipe(*common, f"run_dir={straight}").returncode == 0
    stopped = tmp_path / "stopped"
    process = subprocess.Popen(
        [sys.executable, "recipes/esr_o2o.py", *common, f"run_dir={stopped}", "resume=auto"],
        cwd=REPO, env={**os.environ, "MUJOCO_GL": "disable"}, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    deadline = time.time() + 300
    while latest_checkpoint(stopped) is None:
        assert process.poll() is None and time.time() < deadline, "the run ended before its first checkpoint"
        time.sleep(0.05)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode in (-signal.SIGTERM, 128 + signal.SIGTERM), stderr[-2000:]
    assert b"stopping at the next checkpoint" in stderr
    stopped_at = read_progress(latest_checkpoint(stopped))["offline_step"]
    assert 100 <= stopped_at < 400 and not (stopped / "summary.json").exists()

    assert _recipe(*common, f"run_dir={stopped}", "resume=auto").returncode == 0  # the requeued job
    a, b = (json.loads((path / "summary.json").read_text()) for path in (straight, stopped))
    assert a["offline"]["evals"] == b["offline"]["evals"] and a["online"]["evals"] == b["online"]["evals"]
