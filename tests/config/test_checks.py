"""Every setting that cannot work stops the run at start-up, naming the setting, before anything is written:
a choice outside its values at composition (Hydra's message, naming the key and the choices), the rest
by the checks (:mod:`torchrl_esr.config.checks`), naming the setting and the fix."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException
from recipe_config import composed_cfg, settings

from torchrl_esr.errors import ConfigError
from torchrl_esr.train.loop import segment_frames
from torchrl_esr.train.task_checks import check_run

REPO = Path(__file__).resolve().parents[2]

REJECTED = [
    ("device=tpu", "device=tpu: the recipe trains on the CPU or on CUDA. Fix: device=cpu"),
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
    ("algo.alpha_init=0", "algo.alpha_init must be > 0"),
    ("algo.bc_coef=-1", "algo.bc_coef must be >= 0"),
    ("algo.optimism_beta=-0.5", "algo.optimism_beta must be >= 0"),
    ("algo.optimism_updates=0", "algo.optimism_updates must be >= 1 or null"),
    ("algo=iql algo.expectile=1.5", "algo.expectile must be in \\(0, 1\\)"),
    ("algo=iql algo.per_hparams.antmaze.expectile=0", "algo.per_hparams.antmaze.expectile must be in \\(0, 1\\)"),
    ("algo=iql algo.temperature=-1", "algo.temperature must be > 0"),
    ("algo=cql algo.min_q_weight=-1", "algo.min_q_weight must be >= 0"),
    ("algo=td3bc algo.policy_delay=0", "algo.policy_delay must be >= 1"),
    ("algo=proto algo.tau_on_end=-0.1", "algo.tau_on_end must be >= 0"),
    ("algo.target_entropy=high", "algo.target_entropy must be auto \\(-\\|A\\|\\), auto_half"),
    ("network.sf_cells=[256,0]", "network.sf_cells must be a list of layer widths, each >= 1"),
    ("network.actor_cells=[-4]", "network.actor_cells must be a list of layer widths"),
    ("env.reward_shift=nan", "env.reward_shift: NaN or infinite. Fix: give a finite number"),
    ("algo.lr=inf", "algo.lr: NaN or infinite"),
    ("dataset.level=mediumreplay", "dataset.level='mediumreplay' is not a level of the reacher datasets"),
    ("finetune.eval_every=300", "eval_every must be a multiple of finetune.frames_per_batch"),
]


# (override, the valid values as Hydra lists them): choices the schema's enums refuse at composition.
REJECTED_CHOICES = [
    ("algo.finetune_data=offline", "online, relabeled, symmetric"),
    ("finetune.data=offline", "auto, online, relabeled, symmetric"),
    ("algo.ensemble=fully", "full, shared_sr, vanilla, all_pairs"),
    ("algo.head=mlpx", "mlp, linear"),
    ("algo.feature=obs", "observation, next_observation, observation_action"),
    ("algo.target=mean", "independent, min"),
    ("algo.next_features_for_q=psi", "target, online"),
    ("algo.term_reduction=max", "sum, mean"),
    ("dataset.kind=hdf5", "project, utds, d4rl, minari, none"),
    ("logger.extra=mlflow", "tensorboard, wandb"),
    ("pretrained_normalization=both", "dataset, saved"),
]


@pytest.mark.parametrize("override, message", REJECTED, ids=[override for override, _ in REJECTED])
def test_each_rejected_setting_names_itself_and_the_fix(override, message):
    with pytest.raises(ConfigError, match=message) as error:
        check_run(settings(override))
    assert "Fix:" in str(error.value) or "multiple" in str(error.value)


@pytest.mark.parametrize("override, choices", REJECTED_CHOICES, ids=[override for override, _ in REJECTED_CHOICES])
def test_a_choice_outside_its_values_stops_the_composition_naming_the_key_and_the_choices(override, choices):
    key, value = override.split("=")
    with pytest.raises(ConfigCompositionException, match=f"override {override}") as error:
        composed_cfg(override)
    cause = str(error.value.__cause__)
    assert f"Invalid value '{value}', expected one of [{choices}]" in cause and f"full_key: {key}" in cause


def test_the_defaults_of_every_scale_pass():
    for scale in ("demo", "small", "paper"):
        assert check_run(settings(f"scale={scale}")).name == "reacher"


def _shipped(group: str) -> list[str]:
    return sorted(path.stem for path in (REPO / "recipes" / "config" / group).glob("*.yaml"))


def test_every_algo_config_passes_as_shipped():
    assert len(_shipped("algo")) >= 20
    for algo in _shipped("algo"):
        check_run(settings(f"algo={algo}"))


@pytest.mark.parametrize("scale", _shipped("scale"))
def test_every_env_passes_at_every_scale_and_its_segments_hold_whole_batches(scale):
    assert len(_shipped("env")) >= 15
    for env in _shipped("env"):
        run = settings(f"env={env}", f"scale={scale}")
        pair = check_run(run)
        fine = run.finetune
        segment = segment_frames(fine.segment_episodes, pair.episode_length, fine.frames_per_batch)
        assert segment % fine.frames_per_batch == 0
        assert segment % pair.episode_length == 0
        assert segment >= fine.segment_episodes * pair.episode_length
        if (fine.segment_episodes * pair.episode_length) % fine.frames_per_batch == 0:
            assert segment == fine.segment_episodes * pair.episode_length  # as configured


def test_a_segment_is_rounded_up_to_the_fewest_episodes_that_fill_whole_batches():
    assert segment_frames(2, 1000, 500) == 2000  # reacher, walker: as configured
    assert segment_frames(2, 700, 250) == 3500  # AntMaze umaze at demo scale: 5 episodes, 14 batches
    assert segment_frames(10, 250, 1000) == 3000  # Jaco at paper scale: 12 episodes, 3 batches
    assert segment_frames(1, 700, 250) == 3500
    assert segment_frames(6, 700, 250) == 7000  # 6 episodes round up to 10


def test_no_pretraining_steps_needs_a_pretrained_agent():
    with pytest.raises(ConfigError, match="pretrain.steps=0 skips pre-training.*pretrained="):
        check_run(settings("pretrain.steps=0"))
    check_run(settings("pretrain.steps=0", "pretrained=x.pt"))
    check_run(settings("pretrain.steps=0", "algo=sac"))  # SAC from scratch has no offline phase


@pytest.mark.parametrize(
    "algo, use",
    [("esr", "pre-trains on M_i's data"), ("rlpd", "fine-tunes on finetune.data=symmetric")],
)
def test_no_dataset_is_refused_to_a_learner_that_reads_offline_data(algo, use):
    with pytest.raises(ConfigError, match=f"dataset=none gives no offline data, but algo={algo} {use}. Fix:"):
        check_run(settings("dataset=none", f"algo={algo}"))
    check_run(settings("dataset=none", "algo=sac"))


@pytest.mark.parametrize(
    "override, message",
    [("seed=-1", "seed must be >= 0"), ("algo.head=mlpx", "Invalid value 'mlpx', expected one of [mlp, linear]")],
)
def test_a_rejected_setting_leaves_nothing_on_disk(tmp_path, override, message):
    run_dir = tmp_path / "run"
    result = subprocess.run(
        [sys.executable, "recipes/esr_o2o.py", f"run_dir={run_dir}", override],
        cwd=REPO,
        env={**os.environ, "MUJOCO_GL": "disable"},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode != 0 and message in result.stderr
    assert not run_dir.exists()


def test_a_warm_up_is_whole_batches_within_the_budget_of_a_policy_that_was_pre_trained():
    from recipe_config import settings as composed_settings

    from torchrl_esr.config.checks import check_config

    check_config(composed_settings("algo=esr_pex_warmup", "scale=small"))
    with pytest.raises(ConfigError, match="multiple of finetune.frames_per_batch"):
        check_config(composed_settings("algo=esr", "finetune.warmup_frames=100"))
    with pytest.raises(ConfigError, match="below finetune.frames"):
        check_config(composed_settings("algo=esr", "scale=small", "finetune.warmup_frames=8000"))
    with pytest.raises(ConfigError, match="reinit_actor"):
        check_config(composed_settings("algo=esr_plus", "finetune.warmup_frames=1000"))
