"""``seeds=[...]``: a pack of seeds in one process writes the run folders separate runs write, with their
numbers (exactly, on a CPU, where a pack makes each seed's update as its run does alone; the fused update of
CUDA: tests/train/test_packing.py), and a killed pack resumes."""

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf
from recipe_run import ENV, REPO, run_recipe, start_recipe

from torchrl_esr.grid_launch import subdir_override, swept_keys
from torchrl_esr.report import read_scalars
from torchrl_esr.report.grid import scan_sweep
from torchrl_esr.runs.checkpoint import latest_checkpoint, read_progress

TINY = ["env=reacher", "scale=tiny", "progress=false", "threads=1"]
LOSSES = ("offline/loss_sr", "offline/loss_qvalue", "offline/loss_actor", "online/loss_qvalue", "online/loss_actor")


def assert_same_numbers(run, expected):
    """The two runs' evaluations, training returns and logged losses are equal."""
    a, b = json.loads((expected / "summary.json").read_text()), json.loads((run / "summary.json").read_text())
    for phase in ("offline", "online"):
        assert b[phase]["evals"] == a[phase]["evals"]
    scalars_a, scalars_b = read_scalars(expected / "logs"), read_scalars(run / "logs")
    for name in (*LOSSES, "online/train_return"):
        np.testing.assert_array_equal(scalars_b[name], scalars_a[name], err_msg=name)


def test_a_pack_writes_the_folders_and_numbers_of_separate_seed_runs(minari_root, tmp_path):
    run_recipe(*TINY, f"dataset.root={minari_root}", "seeds=[0,1]", f"run_dir={tmp_path / 'pack'}")
    run_recipe(*TINY, f"dataset.root={minari_root}", "seed=1", f"run_dir={tmp_path / 'alone'}")

    assert sorted(p.name for p in (tmp_path / "pack").iterdir()) == ["seed=0", "seed=1"]
    packed, alone = tmp_path / "pack" / "seed=1", tmp_path / "alone"
    assert sorted(p.name for p in packed.iterdir()) == sorted(p.name for p in alone.iterdir())
    config_packed, config_alone = (yaml.safe_load((d / "config.yaml").read_text()) for d in (packed, alone))
    assert config_packed.pop("run_dir") == str(packed) and config_alone.pop("run_dir") == str(alone)
    assert config_packed == config_alone and config_packed["seed"] == 1 and config_packed["seeds"] is None
    overrides = yaml.safe_load((packed / "overrides.yaml").read_text())
    assert overrides[-1] == "seed=1" and f"run_dir='{packed}'" in overrides and not any("seeds" in o for o in overrides)
    OverridesParser.create().parse_overrides(overrides)  # as the report reads them
    assert_same_numbers(packed, alone)
    # seed 0 is its own run, not a copy of seed 1
    other = read_scalars(tmp_path / "pack" / "seed=0" / "logs")["offline/loss_qvalue"]
    assert not np.allclose(other, read_scalars(packed / "logs")["offline/loss_qvalue"])


@pytest.mark.slow  # three packs of two seeds: make test-slow
def test_a_killed_pack_resumes_to_the_numbers_of_an_uninterrupted_pack(minari_root, tmp_path):
    common = [
        *TINY, f"dataset.root={minari_root}", "seeds=[0,1]", "pretrain.steps=300", "pretrain.checkpoint_every=100",
        "finetune.frames=2000", "finetune.eval_every=1000",
    ]  # fmt: skip
    run_recipe(*common, f"run_dir={tmp_path / 'straight'}")

    killed = tmp_path / "killed"
    process = start_recipe(*common, f"run_dir={killed}")
    deadline = time.time() + 240
    while time.time() < deadline:
        last = latest_checkpoint(killed / "seed=1") if (killed / "seed=1").exists() else None
        if last is not None and read_progress(last)["offline_step"] >= 100:
            break
        assert process.poll() is None, "the pack ended before it could be killed"
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (killed / "seed=0" / "summary.json").exists()
    run_recipe(f"run_dir={killed}", "seeds=[0,1]", "resume=true", "progress=false")

    for seed in (0, 1):
        assert_same_numbers(killed / f"seed={seed}", tmp_path / "straight" / f"seed={seed}")


def test_a_seed_listed_twice_is_refused_before_any_folder_is_made(tmp_path):
    result = run_recipe("scale=tiny", "seeds=[0,1,0]", f"run_dir={tmp_path / 'pack'}", check=False)
    assert result.returncode == 2 and "lists seed 0 more than once" in result.stderr, result.stderr[-2000:]
    assert not (tmp_path / "pack").exists()


def test_a_grid_that_sweeps_seed_cannot_also_pack_seeds(tmp_path):
    sweep = tmp_path / "sweep"
    result = run_recipe("-m", "scale=tiny", "seed=0,1", "seeds=[0,1]", f"hydra.sweep.dir={sweep}", check=False)
    assert result.returncode != 0
    assert "also sweeps seed" in result.stderr and "hydra.sweeper.params.seed=0" in result.stderr
    assert not list(sweep.glob("*/seed=*"))  # no seed's run folder was made


@pytest.mark.slow  # a grid of two packs
def test_a_packed_grid_writes_each_points_seed_runs_and_reports_them(minari_root, tmp_path):
    sweep = tmp_path / "sweep"
    run_recipe("-m", *TINY, f"dataset.root={minari_root}", "algo=esr,sac", "seeds=[0,1]", f"hydra.sweep.dir={sweep}")
    assert sorted(str(p.parent.relative_to(sweep)) for p in sweep.glob("*/*/summary.json")) == [
        f"algo={algo}/seed={seed}" for algo in ("esr", "sac") for seed in (0, 1)
    ]
    again = run_recipe("-m", *TINY, f"dataset.root={minari_root}", "algo=esr,sac", "seeds=[0,1]",
                       f"hydra.sweep.dir={sweep}")  # fmt: skip
    assert again.stdout.count("already finished") == 4
    sweep_state = scan_sweep(sweep)  # what recipes/report.py reads
    assert sweep_state.expected_from == "multirun.yaml" and not sweep_state.unexpected
    assert {(r.point.algo, r.point.seed): r.status for r in sweep_state.records} == {
        (algo, seed): "finished" for algo in ("esr", "sac") for seed in (0, 1)
    }


def test_a_job_reads_the_keys_its_grid_sweeps_from_its_folder_name_override():
    hydra = OmegaConf.create({"overrides": {"hydra": ["hydra.launcher.n_jobs=1", subdir_override(["algo", "seed"])]}})
    assert swept_keys(hydra) == ["algo", "seed"]
    assert swept_keys(OmegaConf.create({"overrides": {"hydra": ["hydra.sweep.subdir=by_hand"]}})) is None


def test_ctrl_c_checkpoints_every_seed_and_prints_the_packs_resume_command(minari_root, tmp_path):
    pack = tmp_path / "pack"
    process = subprocess.Popen(
        [sys.executable, "recipes/esr_o2o.py", *TINY, f"dataset.root={minari_root}", "seeds=[0,1]",
         "pretrain.steps=300", "pretrain.checkpoint_every=100", f"run_dir={pack}"],
        cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.time() + 240
    while time.time() < deadline and not (pack / "seed=1" / "config.yaml").exists():
        assert process.poll() is None, process.communicate()[1][-3000:]
        time.sleep(0.05)
    time.sleep(1.0)  # inside pre-training
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=240)
    assert process.returncode == 128 + signal.SIGINT, err[-3000:]
    assert "Traceback" not in err and err.count("received SIGINT: stopping") == 1
    command = f"python recipes/esr_o2o.py run_dir={pack} seeds=[0,1] resume=true"
    assert err.endswith(f"the run folder is {pack}\nresume it with: {command}\n"), err[-3000:]
    steps = [read_progress(latest_checkpoint(pack / f"seed={seed}"))["offline_step"] for seed in (0, 1)]
    # each seed checkpointed at its next safe point: the one whose turn saw the request first is a step behind
    assert abs(steps[0] - steps[1]) <= 1 and min(steps) > 0 and max(steps) < 300, steps
