"""ESR-O2O end to end: offline pre-training on M_i's dataset, then online fine-tuning on M_j.

    python recipes/esr_o2o.py                                   # built-in default: reacher pair, demo scale
    python recipes/esr_o2o.py env=quadruped scale=small
    python recipes/esr_o2o.py env=walker_run_jump algo=esr_n4 finetune.data=relabeled
    python recipes/esr_o2o.py run_dir=runs/x resume=true        # continue a killed run
    python recipes/esr_o2o.py pretrained=runs/x/pretrained.pt   # fine-tune only
    python recipes/esr_o2o.py -m experiment=reward_gap hydra/launcher=local   # a grid, one folder per point

Writes to the run folder: config.yaml, overrides.yaml, logs/ (CSV metrics), checkpoints/,
pretrained.pt, learning_curve.png and summary.json.
"""

import time
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from torchrl_esr.report import plot_learning_curve
from torchrl_esr.third_party import quiet_console
from torchrl_esr.train import GracefulStop, OfflineToOnline, Schedule, open_run, pretrained_io, run_dataset
from torchrl_esr.train.builders import (
    make_agent,
    make_buffers,
    make_logger,
    make_task_envs,
    normalized,
    offline_dataset,
)
from torchrl_esr.train.config import check_config, check_learner
from torchrl_esr.train.seeding import seed_everything, set_threads
from torchrl_esr.train.shared_pretraining import SharedPretraining
from torchrl_esr.train.summary import run_summary


@hydra.main(config_path="config", config_name="esr_o2o", version_base="1.3")
def main(cfg: DictConfig) -> None:
    started = time.perf_counter()
    quiet_console()
    config = OmegaConf.to_container(cfg, resolve=True)
    with open_run(config) as run, GracefulStop() as stop:
        pair = check_config(config)  # a failed check leaves no run folder behind
        if run.finished:
            return print(f"already finished: {run.summary_file}")
        set_threads(run.threads)

        # Create the offline dataset of M_i, normalised by its own statistics (or a pre-training's)
        dataset = run_dataset(offline_dataset(config["dataset"], pair), config)
        train_data = normalized(dataset, cfg.env.reward_shift)
        seed_everything(cfg.seed)  # after the data: a run that collected them goes on like one that read them

        # Create the environments of M_i and M_j (normalised like the data) and their evaluators
        envs = make_task_envs(
            pair, dataset, episodes=cfg.eval.episodes, seed=cfg.seed, reward_shift=cfg.env.reward_shift
        )

        # Create the agent (loss, optimiser, target updates) and its replay buffers
        agent = make_agent(config["algo"], config["network"], pair, compile=cfg.compile)
        check_learner(config, pretrains=agent.pretrains)
        buffers = make_buffers(agent, train_data, pair, config)
        pretrained = pretrained_io(agent, dataset, config)
        if cfg.pretrained and not run.resuming:
            pretrained.check(Path(cfg.pretrained))  # a pretrained.pt that does not fit is refused here

        # Create the logger and record the run
        logger = make_logger(config["logger"], run.path, config=config)
        run.begin()

        # Pre-train on M_i, switch, fine-tune on M_j (evaluating, checkpointing, resumable)
        trainer = OfflineToOnline(
            agent, buffers, envs.make_online_env, envs.evaluate_offline, envs.evaluate_online,
            Schedule.from_config(config, pair), run.path, cfg.seed, pretrained.save, pretrained.load,
            logger=logger, show_progress=cfg.progress, shared=SharedPretraining.for_run(config, run.threads),
            process_started=started,
        )  # fmt: skip
        progress = trainer.run(resume=run.resuming, pretrained=cfg.pretrained, stop=stop)

        # Report: summary.json and the learning curve
        run.write_summary(run_summary(config, pair, dataset, progress))
        title = f"{cfg.algo.name} on {pair.name} (seed {cfg.seed})"
        plot_learning_curve(
            run.log_dir, run.plot_file, title=title, offline_task=f"{pair.offline_task} (M_i)",
            online_task=f"{pair.online_task} (M_j)",
        )  # fmt: skip
        print(f"done: {run.summary_file}, {run.plot_file}")


if __name__ == "__main__":
    main()
