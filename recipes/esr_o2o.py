"""ESR-O2O end to end: offline pre-training on M_i's dataset, then online fine-tuning on M_j.

    python recipes/esr_o2o.py                                   # built-in default: reacher pair, demo scale
    python recipes/esr_o2o.py env=quadruped scale=small dataset.collect_if_missing=true   # collects its dataset first
    python recipes/esr_o2o.py env=walker_run_jump algo=esr_n4 finetune.data=relabeled
    python recipes/esr_o2o.py run_dir=runs/x resume=true        # continue a killed run, with its own settings
    python recipes/esr_o2o.py pretrained=runs/x/pretrained.pt   # fine-tune only
    python recipes/esr_o2o.py -m experiment=reward_gap hydra/launcher=local   # a grid, one folder per point

Writes to the run folder: config.yaml, overrides.yaml, logs/ (CSV metrics), checkpoints/,
pretrained.pt, learning_curve.png and summary.json. A setting or dataset to fix stops the run
before anything is written, with its message alone (exit status 2), Hydra's own mistakes too
(``HYDRA_FULL_ERROR=1``: Hydra's full output). Ctrl-C or SIGTERM checkpoints, then stops (Ctrl-C
twice: at once); every stop of a begun run prints its folder and the command that resumes it.
``--help`` lists the settings with their values and descriptions; ``--cfg job`` the whole config.
"""

from __future__ import annotations

import functools
import time
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING

import hydra
from omegaconf import DictConfig

from torchrl_esr.config import (  # also registers the schema with Hydra
    check_config,
    check_pretrained_file,
    check_seeds,
    plain_config,
)
from torchrl_esr.third_party import quiet_console
from torchrl_esr.train import GracefulStop
from torchrl_esr.train.command import StopNotice, check_group_choices, recipe_help, run_command, typed_settings
from torchrl_esr.train.run import exit_on_user_error, open_run, open_seed_runs, run_threads
from torchrl_esr.train.stop import StopRequest

if TYPE_CHECKING:
    from torchrl_esr.config.schema import RunConfig
    from torchrl_esr.envs.pairs import TaskPair

SCRIPT = "recipes/esr_o2o.py"


@hydra.main(config_path="config", config_name="esr_o2o", version_base="1.3")
@exit_on_user_error  # a setting or dataset to fix: its message alone, exit status 2
def main(cfg: DictConfig) -> None:
    started = time.perf_counter()
    quiet_console()
    check_group_choices()  # an optional group's unknown option (experiment=...), which Hydra composes without
    asked = plain_config(cfg)
    threads = run_threads(asked)  # the command line's threads=, else the CPUs the launcher gave this job
    if asked.get("seeds"):
        return train_seeds(asked, threads, started)
    with open_run(asked) as run, StopNotice(run) as notice:
        checked = checked_settings(run)
        if checked is None:
            return print(f"already finished: {run.summary_file}")
        with GracefulStop(on_stop=notice) as stop:
            train(run, *checked, threads=threads, started=started, stop=stop)


def train_seeds(asked: dict, threads: int | None, started: float) -> None:
    """``seeds=[...]``: one ordinary run per seed in ``<run folder>/seed=<s>``, trained in one process, their
    ESR updates fused on CUDA (``torchrl_esr/train/packing.py``); every check of every seed before any trains."""
    from torchrl_esr.train.device import resolve_device
    from torchrl_esr.train.packing import Lockstep, PackMember, PackStop, SeedStopped, fuses_updates, make_updates

    check_seeds(asked["seeds"])
    with ExitStack() as stack:
        pack = open_seed_runs(asked)
        for run in pack.runs:
            stack.callback(run.close)
        notice = stack.enter_context(StopNotice(pack))
        unfinished = []
        for run in pack.runs:
            checked = checked_settings(run)
            if checked is None:
                print(f"already finished: {run.summary_file}")
            else:
                unfinished.append((run, checked))
        fuse = fuses_updates(resolve_device(asked["device"]))  # on CUDA (device=cuda without CUDA stops here)
        lockstep = Lockstep(functools.partial(make_updates, fuse=fuse))
        with GracefulStop(on_stop=notice) as stop:
            bodies = [
                functools.partial(
                    train, run, *checked, threads=threads, started=started, stop=PackStop(stop),
                    learner=lambda agent: PackMember(agent, lockstep),
                )
                for run, checked in unfinished
            ]  # fmt: skip
            try:
                lockstep.run(bodies)
            except SeedStopped:
                stop.honour()  # every seed checkpointed: the signal goes on as in a single run


def checked_settings(run) -> tuple[RunConfig, TaskPair] | None:
    """The run's typed settings and task pair once every check that needs no training stack has passed
    (``None``: the run has finished)."""
    settings = typed_settings(run.config)  # a resumed run goes on with its own settings (config.yaml)
    check_config(settings)  # the settings alone, before torch loads; a failed check leaves no run folder behind
    from torchrl_esr.train.task_checks import check_task

    pair = check_task(settings)  # what needs the task pair (its names) and what the method needs
    if settings.pretrained and not run.resuming:
        check_pretrained_file(settings.pretrained)  # before the data are read; its fit: once the learner is built
    return None if run.finished else (settings, pair)


def train(
    run,
    settings: RunConfig,
    pair: TaskPair,
    *,
    threads: int | None,
    started: float,
    stop: StopRequest,
    learner=lambda agent: agent,
) -> None:
    """Pre-train, switch and fine-tune the run, then write its summary and learning curve. ``learner``
    wraps the agent (a pack's :class:`~torchrl_esr.train.packing.PackMember`)."""
    # the training stack loads here, once the settings are known to be valid
    from torchrl_esr.config.checks import warmup_frames
    from torchrl_esr.report import plot_learning_curve
    from torchrl_esr.train import OfflineToOnline, online_random_frames, pretrained_io, run_dataset
    from torchrl_esr.train.builders import (
        make_agent,
        make_buffers,
        make_logger,
        make_task_envs,
        normalized,
        offline_dataset,
    )
    from torchrl_esr.train.device import resolve_device
    from torchrl_esr.train.pretraining_identity import shared_pretraining
    from torchrl_esr.train.seeding import seed_everything, set_threads
    from torchrl_esr.train.summary import run_summary

    config = run.config
    set_threads(threads)
    device = resolve_device(settings.device)  # device=cuda without CUDA stops here, before anything is written

    # Create the offline dataset of M_i, normalised by its own statistics (or a pre-training's)
    dataset = run_dataset(offline_dataset(settings.dataset, pair, progress=settings.progress), settings)
    train_data = normalized(dataset, settings.env.reward_shift)
    seed_everything(settings.seed)  # after the data: a run that collected them goes on like one that read them

    # Create the environments of M_i and M_j (normalised like the data) and their evaluators
    envs = make_task_envs(
        pair,
        dataset,
        episodes=settings.eval.episodes,
        seed=settings.seed,
        reward_shift=settings.env.reward_shift,
        device=device,
    )

    # Create the agent (loss, optimiser, target updates) and its replay buffers
    agent = learner(make_agent(settings.algo, settings.network, pair, compile=settings.compile, device=device))
    buffers = make_buffers(agent, train_data, pair, settings, device=device)
    pretrained = pretrained_io(agent, dataset, config)
    if settings.pretrained and not run.resuming:
        pretrained.check(Path(settings.pretrained))  # a pretrained.pt that does not fit is refused here

    # Create the logger and record the run
    logger = make_logger(settings, run.path, config=config)
    run.begin()

    # Pre-train on M_i, switch, fine-tune on M_j (evaluating, checkpointing, resumable). Ctrl-C / SIGTERM /
    # SIGUSR2 from here on: a checkpoint, the resume command, then exit (before: the process ends at once, as
    # a dataset's collection keeps no checkpoint and writes its datasets in one rename at its end)
    trainer = OfflineToOnline(
        agent=agent,
        buffers=buffers,
        envs=envs,
        pretraining=settings.pretrain,
        finetuning=settings.finetune,
        episode_length=pair.episode_length,
        random_frames=online_random_frames(settings),
        warmup_frames=warmup_frames(settings),
        run_dir=run.path,
        seed=settings.seed,
        save_pretrained=pretrained.save,
        load_pretrained=pretrained.load,
        logger=logger,
        show_progress=settings.progress,
        shared=shared_pretraining(config, threads, str(device)),  # auto: the device it resolved to
        process_started=started,
        device=device,
    )
    progress = trainer.run(resume=run.resuming, pretrained=settings.pretrained, stop=stop)

    # Report: summary.json and the learning curve
    run.write_summary(run_summary(settings, pair, dataset, progress))
    plot_learning_curve(
        run.log_dir,
        run.plot_file,
        title=f"{settings.algo.name} on {pair.name} (seed {settings.seed})",
        offline_task=f"{pair.offline_task} (M_i)",
        online_task=f"{pair.online_task} (M_j)",
    )
    print(f"done: {run.summary_file}, {run.plot_file}")


if __name__ == "__main__":
    run_command(main, script=SCRIPT, help=recipe_help(Path(__file__).parent / "config", "esr_o2o", script=SCRIPT))
