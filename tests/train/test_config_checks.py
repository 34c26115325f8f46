"""Every setting that cannot work stops the run at start-up, naming the setting, before anything is written."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from torchrl_esr.errors import ConfigError
from torchrl_esr.train.config import check_config, check_learner

REPO = Path(__file__).resolve().parents[2]

REJECTED = [
    ("pretrain.steps=-1", "pretrain.steps must be >= 0"),
    ("pretrain.batch_size=0", "pretrain.batch_size must be >= 1"),
    ("pretrain.eval_every=0", "pretrain.eval_every must be >= 1"),
    ("pretrain.log_every=0", "pretrain.log_every must be >= 1"),
    ("pretrain.checkpoint_every=-5", "pretrain.checkpoint_every must be >= 1"),
    ("finetune.frames=-1", "finetune.frames must be >= 0"),
    ("finetune.frames_per_batch=0", "finetune.frames_per_batch must be >= 1"),
    ("finetune.segment_episodes=0", "finetune.segment_episodes must be >= 1"),
    ("finetune.utd_ratio=0", "finetune.utd_ratio must be > 0"),
    ("finetune.utd_ratio=-1", "finetune.utd_ratio must be > 0"),
    ("finetune.random_frames=-1", "finetune.random_frames must be >= 0"),
    ("finetune.batch_size=0", "finetune.batch_size must be >= 1"),
    ("finetune.buffer_size=0", "finetune.buffer_size must be >= 1"),
    ("finetune.eval_every=0", "finetune.eval_every must be >= 1"),
    ("eval.episodes=0", "eval.episodes must be >= 1"),
    ("dataset.collect_frames=0", "dataset.collect_frames must be >= 1"),
    ("seed=-1", "seed must be >= 0"),
    ("threads=-3", "threads must be >= 1 or null"),
    ("threads=0", "threads must be >= 1 or null"),
    ("algo.lr=-1", "algo.lr must be > 0"),
    ("algo.lr=0", "algo.lr must be > 0"),
    ("algo.tau=0", "algo.tau must be in \\(0, 1\\]"),
    ("algo.gamma=1.5", "algo.gamma must be in \\(0, 1\\]"),
    ("network.num_members=0", "algo.num_members must be >= 1"),
    ("finetune.frames_per_batch=300", "must divide the segment"),
    ("finetune.eval_every=300", "eval_every must be a multiple of finetune.frames_per_batch"),
]


def composed(*overrides):
    with initialize_config_dir(config_dir=str(REPO / "recipes" / "config"), version_base="1.3"):
        return OmegaConf.to_container(compose(config_name="esr_o2o", overrides=list(overrides)), resolve=True)


@pytest.mark.parametrize("override, message", REJECTED, ids=[override for override, _ in REJECTED])
def test_each_rejected_setting_names_itself_and_the_fix(override, message):
    with pytest.raises(ConfigError, match=message) as error:
        check_config(composed(override))
    assert "Fix:" in str(error.value) or "multiple" in str(error.value)


def test_the_defaults_of_every_scale_pass():
    for scale in ("demo", "small", "paper"):
        assert check_config(composed(f"scale={scale}")).name == "reacher"


def test_no_pretraining_steps_needs_a_pretrained_agent():
    with pytest.raises(ConfigError, match="pretrain.steps=0 skips pre-training.*pretrained="):
        check_learner(composed("pretrain.steps=0"), pretrains=True)
    check_learner(composed("pretrain.steps=0", "pretrained=x.pt"), pretrains=True)
    check_learner(composed("pretrain.steps=0", "algo=sac"), pretrains=False)  # SAC from scratch has no offline phase


@pytest.mark.parametrize(
    "algo, use",
    [("esr", "pre-trains on M_i's data"), ("rlpd", "fine-tunes on finetune.data=symmetric")],
)
def test_no_dataset_is_refused_to_a_learner_that_reads_offline_data(algo, use):
    with pytest.raises(ConfigError, match=f"dataset=none gives no offline data, but algo={algo} {use}. Fix:"):
        check_learner(composed("dataset=none", f"algo={algo}"), pretrains=algo == "esr")
    check_learner(composed("dataset=none", "algo=sac"), pretrains=False)


def test_a_rejected_setting_leaves_nothing_on_disk(tmp_path):
    run_dir = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "recipes/esr_o2o.py", f"run_dir={run_dir}", "seed=-1"],
        cwd=REPO,
        env={**os.environ, "MUJOCO_GL": "disable"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode != 0 and "seed must be >= 0" in result.stderr
    assert not run_dir.exists()
