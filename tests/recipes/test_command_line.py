"""The recipe's command line as a user meets it: one-line errors, ``--help``, stops that say how to resume.

Every command runs as a subprocess from a fresh working directory (not the checkout), so a test also
sees what the command wrote there.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from torchrl_esr.report import read_scalars
from torchrl_esr.runs.checkpoint import latest_checkpoint, read_progress

REPO = Path(__file__).resolve().parents[2]
RECIPE = str(REPO / "recipes" / "esr_o2o.py")
TINY = ["scale=tiny", "pretrain.steps=40", "progress=false", "threads=1"]
ENV = {**os.environ, "MUJOCO_GL": "disable", "RL_WARNINGS": "False"}
ENV.pop("HYDRA_FULL_ERROR", None)


def recipe(*overrides, cwd, timeout=120, env=ENV):
    return subprocess.run(
        [sys.executable, RECIPE, *overrides], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )


# (overrides, the start of the message after "ConfigError: ", a piece of the fix it must name)
BAD_INPUTS = [
    (["env=reacherr"], "env=reacherr is not an option of env.", "choose one of antmaze_large_diverse"),
    (["algo=esrr"], "algo=esrr is not an option of algo.", "esr, esr_alpha_reset"),
    (["scale=huge"], "scale=huge is not an option of scale.", "demo, medium, paper, small, tiny"),
    (["dataset=bogus"], "dataset=bogus is not an option of dataset.", "d4rl, minari, none, project, utds"),
    (["experiment=nope"], "experiment=nope is not an option of experiment.", "claim"),
    (["hydra/launcher=nope"], "hydra/launcher=nope is not an option of hydra/launcher.", "local"),
    (["seed=abc"], "seed=abc: Value 'abc' of type 'str' could not be converted to Integer.", "give seed a value"),
    (["network.num_members=x"], "network.num_members=x: Value 'x'", "give network.num_members a value"),
    (["algo.lr=fast"], "algo.lr=fast: Value 'fast'", "Float"),
    (["progress=maybe"], "progress=maybe: Value 'maybe' is not a valid bool", "give progress a value"),
    (["dataset.kind=bogus"], "dataset.kind=bogus: Invalid value 'bogus'", "[project, utds, d4rl, minari, none]"),
    (["finetune.data=nope"], "finetune.data=nope: Invalid value 'nope'", "[auto, online, relabeled, symmetric]"),
    (["logger.extra=foo"], "logger.extra=foo: Invalid value 'foo'", "[tensorboard, wandb]"),
    (["foo=1"], "foo is not a setting of this recipe.", "--help` lists the settings"),
    (["optim=adam"], "optim is not a setting of this recipe.", "Fix: drop it"),
    (["+optim=adam"], "optim is not a setting of this recipe.", "Fix: drop it"),
    (["pretrain.stepz=3"], "pretrain.stepz is not a setting of this recipe", "did you mean pretrain.steps"),
    (["algo=iql", "algo.num_members=3"], "algo.num_members is not a setting of the method chosen", "--package algo"),
    (["+seed=3"], "seed is a setting already.", "seed=<value>"),
    (["~seed"], "seed has no value.", "set seed=<value>"),
    (["seed=[1"], "cannot read the override 'seed=[1'", "'key=[1,2]'"),
    (["resume=maybe"], "resume must be true, false or auto", "'maybe'"),
    (["eval.episodes=0"], "eval.episodes must be >= 1, got 0.", "eval.episodes to a value >= 1"),
    (["algo.gamma=1.5"], "algo.gamma must be in (0, 1]", "1.5"),
    (["threads=-1"], "threads must be >= 1 or null, got -1.", "null"),
    (["device=tpu"], "device=tpu: the recipe trains on the CPU or on CUDA.", "device=cpu, device=cuda"),
    (["dataset.level=bad"], "dataset.level='bad' is not a level of the reacher datasets", "medium-replay"),
    (["env=metaworld_drawer", "finetune.data=relabeled"], "finetune.data=relabeled needs DMC physics", "symmetric"),
    (["pretrain.steps=0"], "pretrain.steps=0 skips pre-training, but algo=esr learns offline", "pretrained=<path"),
    (["dataset=none"], "dataset=none gives no offline data, but algo=esr pre-trains", "algo=sac"),
    (["resume=true"], "resume=true but", "holds no run"),
    (["pretrained=runs/x/pretrained.pt"], "pretrained=", "finished offline phase"),
]


@pytest.mark.parametrize("overrides, message, fix", BAD_INPUTS, ids=[" ".join(case[0]) for case in BAD_INPUTS])
def test_a_mistake_ends_with_one_line_naming_the_setting_and_the_fix_and_writes_nothing(
    overrides, message, fix, tmp_path
):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    started = time.perf_counter()
    result = recipe(*overrides, "run_dir=run", f"dataset.root={tmp_path / 'datasets'}", cwd=cwd)
    seconds = time.perf_counter() - started
    assert result.returncode == 2, result.stderr[-3000:]
    assert result.stderr.startswith("ConfigError: " + message), result.stderr
    assert fix in result.stderr and result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert list(tmp_path.rglob("*")) == [cwd]  # no run folder, no .locks, no datasets folder, no outputs/
    assert seconds < 20  # the start-up checks load no torch, build no env (about 1-2 s on an idle machine)


@pytest.mark.skipif(torch.cuda.is_available(), reason="a machine without CUDA")
def test_device_cuda_without_cuda_ends_with_one_line_naming_the_fix_and_writes_nothing(tmp_path):
    result = recipe("device=cuda", "run_dir=run", f"dataset.root={tmp_path / 'datasets'}", *TINY, cwd=tmp_path)
    assert result.returncode == 2, result.stderr[-3000:]
    assert result.stderr.startswith("ConfigError: device=cuda: this machine or torch build has no CUDA")
    assert "Fix: device=cpu or device=auto" in result.stderr and result.stderr.count("\n") == 1
    assert list(tmp_path.rglob("*")) == []  # no run folder, no datasets folder


def test_hydra_full_error_gives_hydras_own_output(tmp_path):
    result = recipe("env=reacherr", cwd=tmp_path, env={**ENV, "HYDRA_FULL_ERROR": "1"})
    assert result.returncode == 1 and "Traceback" in result.stderr and "Could not find 'env/reacherr'" in result.stderr


def test_help_lists_the_settings_grouped_with_their_value_and_description(tmp_path):
    result = recipe("scale=tiny", "algo=iql", "--help", cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    out = result.stdout
    assert "iql*" in out and "tiny*" in out and "reacher*" in out  # the options in use
    for section in ("run:", "dataset (the offline data of M_i):", "pretrain (offline phase on M_i):", "eval:"):
        assert f"\n{section}\n" in out, section
    lines = {line.split()[0]: line for line in out.splitlines() if line.startswith("  ") and "=" in line.split()[0]}
    assert lines["pretrain.steps=20"].endswith("gradient steps")  # tiny's value, the schema's docstring
    assert lines["eval.episodes=1"].endswith("episodes per evaluation")
    assert "Minari datasets folder" in lines["dataset.root=null"]
    assert "--cfg job" in out and len(out.splitlines()) < 90 and not list(tmp_path.iterdir())
    assert "pretrain:\n  steps: 20" in recipe("scale=tiny", "--cfg", "job", cwd=tmp_path).stdout  # the full dump


def test_ctrl_c_checkpoints_says_how_to_resume_and_the_resumed_run_equals_an_uninterrupted_one(minari_root, tmp_path):
    common = [
        "env=reacher", "finetune.frames=2000", "finetune.eval_every=1000", *TINY,
        "pretrain.steps=300", "pretrain.checkpoint_every=100", "pretrain.eval_every=150",
    ]  # fmt: skip
    straight = recipe(
        *common, f"dataset.root={minari_root}", f"run_dir={tmp_path / 'straight'}", cwd=tmp_path, timeout=300
    )
    assert straight.returncode == 0, straight.stderr[-3000:]

    # relative folders, from the working directory: the resume command names the absolute run folder, and
    # the resumed run, started from another directory, reads the same dataset
    relative_root = os.path.relpath(minari_root, tmp_path)
    process = subprocess.Popen(
        [sys.executable, RECIPE, *common, "run_dir=stopped", f"dataset.root={relative_root}"], cwd=tmp_path,
        env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    stopped = tmp_path / "stopped"
    deadline = time.time() + 240
    while time.time() < deadline and not (stopped / "config.yaml").exists():
        assert process.poll() is None, process.communicate()[1][-3000:]
        time.sleep(0.05)
    time.sleep(1.0)  # inside pre-training
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=240)
    assert process.returncode == 128 + signal.SIGINT, err[-3000:]
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert "received SIGINT: stopping at the next checkpoint (Ctrl-C again stops at once)" in err
    command = f"python {RECIPE} run_dir={stopped} resume=true"
    assert err.endswith(f"the run folder is {stopped}\nresume it with: {command}\n"), err[-3000:]  # nothing after
    assert err.count("run folder") == 1 and err.count("resume=true") == 1 and "interrupted" not in err
    assert f"dataset.root={minari_root}" in (stopped / "overrides.yaml").read_text()  # recorded absolute
    at = read_progress(latest_checkpoint(stopped))
    assert at["phase"] == "offline" and 0 < at["offline_step"] < 300  # checkpointed where it stopped

    resumed = recipe(f"run_dir={stopped}", "resume=true", "progress=false", cwd=REPO, timeout=300)  # another cwd
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert f"resuming {stopped} from its checkpoint at offline step {at['offline_step']}" in resumed.stdout
    a = json.loads((tmp_path / "straight" / "summary.json").read_text())
    b = json.loads((stopped / "summary.json").read_text())
    assert a["offline"]["evals"] == b["offline"]["evals"] and a["online"]["evals"] == b["online"]["evals"]
    scalars_a, scalars_b = read_scalars(tmp_path / "straight" / "logs"), read_scalars(stopped / "logs")
    for name in ("offline/loss_qvalue", "offline/loss_sr", "online/loss_qvalue", "online/loss_actor"):
        np.testing.assert_array_equal(scalars_a[name], scalars_b[name], err_msg=name)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stopped", "straight"]  # nothing else in the cwd


def test_all_checkpoints_damaged_is_one_line_with_exit_status_2(minari_root, tmp_path):
    run_dir = tmp_path / "run"
    common = ["env=reacher", f"dataset.root={minari_root}", "finetune.frames=1000", "finetune.eval_every=1000", *TINY]
    assert recipe(*common, f"run_dir={run_dir}", cwd=tmp_path, timeout=300).returncode == 0
    (run_dir / "summary.json").unlink()
    for checkpoint in (run_dir / "checkpoints").iterdir():
        for file in checkpoint.rglob("*"):
            if file.is_file() and file.suffix != ".json":
                file.write_bytes(b"damaged")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    result = recipe(f"run_dir={run_dir}", "resume=true", cwd=tmp_path, timeout=300)
    assert result.returncode == 2 and result.stderr.startswith("CheckpointError: "), result.stderr[-3000:]
    assert "damaged" in result.stderr and "Traceback" not in result.stderr and "resume it with" not in result.stderr
    after = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    assert [p for p in after if p not in before] == [Path("run/error.txt")]  # the run's record of the failure


@pytest.mark.parametrize(
    "override, message",
    [
        ("env=reacherr", "ConfigError: Unknown task pair 'reacherr'"),
        ("level=bogus", "ConfigError: level='bogus' is not a level of reacher. Fix: choose one of medium"),
        ("frames=abc", "ConfigError: frames='abc' is not an integer. Fix: give frames an integer"),
        ("foo=1", "ConfigError: foo is not a setting of this recipe."),
    ],
)
def test_collect_dataset_mistakes_are_one_line_and_write_nothing(override, message, tmp_path):
    script = str(REPO / "recipes" / "collect_dataset.py")
    result = subprocess.run(
        [sys.executable, script, override, "root=datasets"], cwd=tmp_path, env=ENV, capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert result.returncode == 2 and result.stderr.startswith(message), result.stderr[-3000:]
    assert result.stderr.count("\n") == 1 and not list(tmp_path.iterdir())  # no outputs/, no datasets folder
