"""Which runs share a pre-training, and what a pretrained.pt is checked against."""

from pathlib import Path

from hydra import compose, initialize_config_dir

from torchrl_esr.config import plain_config
from torchrl_esr.train.pretraining_identity import pretraining_env_settings, pretraining_key, shared_pretraining

CONFIG_DIR = str(Path(__file__).resolve().parents[2] / "recipes" / "config")


def composed(*overrides: str) -> dict:
    with initialize_config_dir(config_dir=CONFIG_DIR, version_base="1.3"):
        cfg = compose("esr_o2o", overrides=["scale=small", *overrides])
    return plain_config(cfg)


def test_runs_that_differ_only_online_share_a_key_and_others_do_not():
    base = pretraining_key(composed("algo=esr"), threads=1)
    for online_only in (
        "algo=esr_alpha_reset", "algo=esr_optimistic", "algo=esr_reinit", "algo=esr_relabeled",
        "algo=esr_relabeled_explore", "algo=esr_sr_online", "finetune.frames=999", "finetune.eval_every=500",
        "resume=true", "run_dir=elsewhere", "shared_pretraining=somewhere", "logger.extra=tensorboard",
        "env=reacher_tl_tr",  # another M_j from the same M_i (top_left)
    ):  # fmt: skip
        assert pretraining_key(composed(online_only), threads=1) == base, online_only
    for offline in (
        "seed=1", "algo.lr=1e-3", "network.num_members=4", "pretrain.steps=10", "pretrain.batch_size=64",
        "env=reacher_bl_br", "env.bc_coef=0.5", "algo=esr_vanilla", "algo=esr_author", "dataset.level=replay",
        "eval.episodes=7",
    ):  # fmt: skip
        assert pretraining_key(composed(offline), threads=1) != base, offline
    assert pretraining_key(composed("algo=esr"), threads=2) != base


def test_pretraining_sees_the_offline_side_of_a_pair():
    names = ("reacher", "reacher_tl_tr", "reacher_bl_br")
    reacher, same_offline, other_offline = (pretraining_env_settings(composed(f"env={name}")["env"]) for name in names)
    assert reacher == same_offline
    assert reacher["family"] == "reacher" and reacher["offline_task"] == "top_left" and "name" not in reacher
    assert other_offline["offline_task"] == "bottom_left"
    assert pretraining_env_settings(composed("env=reacher", "env.reward_shift=-1")["env"])["reward_shift"] == -1


def test_a_share_is_folder_and_key_and_only_where_asked():
    config = composed("shared_pretraining=/tmp/shared")
    share = shared_pretraining(config, threads=1)
    assert share.folder.parent.as_posix() == "/tmp/shared" and share.folder.name == pretraining_key(config, 1)
    assert shared_pretraining(composed(), threads=1) is None
    assert shared_pretraining(composed("shared_pretraining=/tmp/s", "pretrained=p.pt"), threads=1) is None


def test_device_auto_shares_with_the_device_it_resolved_to_and_no_other():
    config = composed("shared_pretraining=/tmp/shared", "device=auto")
    cpu = composed("shared_pretraining=/tmp/shared", "device=cpu")
    assert shared_pretraining(config, 1, "cpu").folder == shared_pretraining(cpu, 1, "cpu").folder
    assert shared_pretraining(config, 1, "cuda:0").folder != shared_pretraining(config, 1, "cpu").folder
    assert pretraining_key(cpu, 1, "cpu") == pretraining_key(cpu, 1)  # stored runs' keys (device=cpu) unchanged
