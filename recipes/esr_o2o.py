"""ESR-O2O end to end: offline pre-training on M_i's dataset, then online fine-tuning on M_j.

    python recipes/esr_o2o.py                                   # built-in default: reacher pair, demo scale
    python recipes/esr_o2o.py env=quadruped scale=small
    python recipes/esr_o2o.py env=walker_run_jump algo=esr_n4 finetune.data=relabeled
    python recipes/esr_o2o.py run_dir=runs/x resume=true        # continue a killed run
    python recipes/esr_o2o.py pretrained=runs/x/pretrained.pt   # fine-tune only

Writes to ``run_dir``: config.yaml, logs/ (CSV metrics), checkpoints/, pretrained.pt,
learning_curve.png and summary.json.
"""

import time

import hydra
from omegaconf import DictConfig, OmegaConf

from torchrl_esr.data import make_finetune_buffer, make_offline_buffer, make_online_buffer
from torchrl_esr.report import plot_learning_curve
from torchrl_esr.train.builders import (
    check_config,
    env_factory,
    evaluator,
    make_agent,
    make_logger,
    normalized,
    offline_dataset,
    resolve_finetune_data,
    seed_everything,
    set_threads,
)
from torchrl_esr.train.checkpoint import latest_checkpoint, load_checkpoint, read_progress, save_checkpoint
from torchrl_esr.train.loop import Progress, finetune, pretrain
from torchrl_esr.train.run_dir import RunDirectory, load_pretrained, save_pretrained
from torchrl_esr.train.summary import run_summary


@hydra.main(config_path="config", config_name="esr_o2o", version_base="1.3")
def main(cfg: DictConfig) -> None:
    config = OmegaConf.to_container(cfg, resolve=True)
    pair = check_config(config)
    run = RunDirectory(cfg.run_dir, config, resume=cfg.resume)
    set_threads(cfg.threads)
    seed_everything(cfg.seed)
    started = time.perf_counter()

    # Data of M_i, normalised by its own statistics; envs see the same normalisation.
    dataset = offline_dataset(config["dataset"], pair, cfg.seed)
    train_data = normalized(dataset, cfg.env.reward_shift)
    offline_env = env_factory(pair, pair.offline_task, dataset, device=cfg.device)
    online_env = env_factory(pair, pair.online_task, dataset, device=cfg.device)
    online_train_env = env_factory(
        pair, pair.online_task, dataset, reward_shift=cfg.env.reward_shift, device=cfg.device
    )
    evaluate_offline = evaluator(
        offline_env, episodes=cfg.eval.episodes, max_steps=pair.episode_length, seed=cfg.seed + 10_000
    )
    evaluate_online = evaluator(
        online_env, episodes=cfg.eval.episodes, max_steps=pair.episode_length, seed=cfg.seed + 20_000
    )

    # Learner and buffers.
    agent = make_agent(config["algo"], config["network"], pair, compile=cfg.compile)
    offline_buffer = make_offline_buffer(train_data, cfg.pretrain.batch_size, device=cfg.device)
    online_buffer = make_online_buffer(cfg.finetune.buffer_size, cfg.finetune.batch_size, device=cfg.device)
    data_mode = resolve_finetune_data(cfg.finetune.data, pair, cfg.algo.get("finetune_data"))
    finetune_buffer = make_finetune_buffer(
        data_mode,
        online_buffer,
        train_data,
        batch_size=cfg.finetune.batch_size,
        relabel=(pair.family, pair.online_task) if data_mode == "relabeled" else None,
    )
    offline_buffer, finetune_buffer = agent.prepare_buffers(train_data, offline_buffer, finetune_buffer)
    logger = make_logger(config["logger"], run.path)
    identity = {
        "env": pair.name,
        "algo": {k: v for k, v in config["algo"].items() if k not in ("lr",)},
        "network": config["network"],
    }

    progress = Progress()

    def checkpoint() -> None:
        save_checkpoint(run.path, {**resumable(), "progress": progress.as_dict()})

    def resumable() -> dict:
        return {
            "modules": agent.state_modules(),
            "optimizers": agent.state_optimizers(),
            "buffers": {"online": online_buffer},
        }

    last = latest_checkpoint(run.path) if cfg.resume else None
    if last is not None:
        if Progress(**read_progress(last)).online_frames > 0:
            agent.start_finetuning()  # the checkpoint holds the fine-tuning optimiser
        progress = Progress(**load_checkpoint(last, resumable()))
    elif cfg.pretrained:
        load_pretrained(cfg.pretrained, agent.state_modules(), identity=identity)
        progress.phase = "online"

    if progress.phase == "offline" and not agent.pretrains:
        progress.phase = "online"  # e.g. SAC from scratch: online on M_j only
    if progress.phase == "offline":
        pretrain(
            agent,
            offline_buffer.sample,
            progress,
            steps=cfg.pretrain.steps,
            evaluate=evaluate_offline,
            eval_every=cfg.pretrain.eval_every,
            log_every=cfg.pretrain.log_every,
            checkpoint=checkpoint,
            checkpoint_every=cfg.pretrain.checkpoint_every,
            logger=logger,
            show_progress=cfg.progress,
        )
    if agent.pretrains and not cfg.pretrained and progress.online_frames == 0 and not run.pretrained_file.exists():
        save_pretrained(
            run.pretrained_file,
            agent.state_modules(),
            identity=identity,
            obs_mean=dataset.obs_mean,
            obs_std=dataset.obs_std,
        )

    if progress.phase == "online":
        if progress.online_frames == 0:
            agent.start_finetuning()
            seed_everything(cfg.seed + 1)  # fine-tuning from pretrained.pt repeats this run's exactly
        finetune(
            agent,
            online_train_env,
            finetune_buffer,
            progress,
            frames=cfg.finetune.frames,
            segment_frames=cfg.finetune.segment_episodes * pair.episode_length,
            frames_per_batch=cfg.finetune.frames_per_batch,
            updates_per_frame=cfg.finetune.updates_per_frame,
            random_frames=cfg.algo.get("random_frames") or cfg.finetune.random_frames,
            batch_size=cfg.finetune.batch_size,
            evaluate=evaluate_online,
            eval_every=cfg.finetune.eval_every,
            checkpoint=checkpoint,
            logger=logger,
            show_progress=cfg.progress,
        )

    run.write_summary(run_summary(config, pair, dataset, progress, time.perf_counter() - started))
    plot_learning_curve(
        run.log_dir,
        run.plot_file,
        title=f"{cfg.algo.name} on {pair.name} (seed {cfg.seed})",
        offline_task=f"{pair.offline_task} (M_i)",
        online_task=f"{pair.online_task} (M_j)",
    )
    print(f"done: {run.summary_file}, {run.plot_file}")


if __name__ == "__main__":
    main()
