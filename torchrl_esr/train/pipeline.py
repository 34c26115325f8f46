"""The offline -> online pipeline: pre-train on M_i, switch, fine-tune on M_j.

:class:`OfflineToOnline` owns the order of a run and nothing else: it restores a
checkpoint, a pre-trained agent or a grid's shared pre-training
(:mod:`~torchrl_esr.runs.shared_pretraining`), runs :func:`~torchrl_esr.train.loop.pretrain`, makes
the switch (Algorithm 2's start: ``agent.start_finetuning()`` and the fine-tuning RNG
seed), writes ``pretrained.pt`` and runs :func:`~torchrl_esr.train.loop.finetune`. The
switch happens in one place, :meth:`OfflineToOnline._enter_online`, whether it is made
live or restored from a checkpoint of the online phase.

A run killed at any point and resumed ends equal to an uninterrupted one: every
checkpoint holds the agent, its optimisers, the online buffer, the global RNGs and the
:class:`~torchrl_esr.train.loop.Progress`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import torch
from torchrl.envs import EnvBase
from torchrl.record.loggers import Logger

from torchrl_esr.config.schema import FinetuneConfig, PretrainConfig, RunConfig
from torchrl_esr.runs.checkpoint import latest_checkpoint, load_checkpoint, read_progress, save_checkpoint
from torchrl_esr.runs.layout import RunLayout
from torchrl_esr.runs.shared_pretraining import SharedPretraining
from torchrl_esr.train.agent import Agent
from torchrl_esr.train.allocator import keep_freed_memory
from torchrl_esr.train.device import HOST, building_on
from torchrl_esr.train.loop import Evaluate, Progress, finetune, pretrain
from torchrl_esr.train.seeding import seed_everything
from torchrl_esr.train.stop import NEVER_STOP, StopRequest

__all__ = ["Buffers", "OfflineToOnline", "TaskEnvs", "online_random_frames"]

FINETUNE_SEED_OFFSET = 1  # fine-tuning reseeds with seed + 1, so pretrained=... repeats a run's online phase


def online_random_frames(settings: RunConfig) -> int:
    """Uniformly random actions for the first online env steps: the algorithm's ``random_frames``,
    else ``finetune.random_frames``."""
    own = settings.algo.random_frames
    return settings.finetune.random_frames if own is None else own


@dataclass
class Buffers:
    """The replay buffers of a run (see :func:`torchrl_esr.train.builders.make_buffers`)."""

    offline: object
    """pre-training batches: ``sample()``"""
    online: object
    """the transitions collected online (checkpointed)"""
    finetune: object
    """fine-tuning batches: ``extend(transitions)`` into ``online``, ``sample()`` (maybe mixed with offline data)"""


@dataclass(frozen=True)
class TaskEnvs:
    """The envs of a task pair, observations normalised like the offline data
    (see :func:`torchrl_esr.train.builders.make_task_envs`)."""

    make_online_env: Callable[[int], EnvBase]
    """``segment -> env`` of M_j for collection (rewards shifted like the training data)"""
    evaluate_offline: Evaluate
    """``(agent, step) -> metrics`` on M_i"""
    evaluate_online: Evaluate
    """``(agent, frames) -> metrics`` on M_j"""


@dataclass(kw_only=True)
class OfflineToOnline:
    """One run of ESR-O2O (or a baseline): pre-train, switch, fine-tune, with resume. Its parts are
    given by name.

    Args:
        agent: the learner.
        buffers: its replay buffers.
        envs: the collection env of M_j and the evaluations on M_i and M_j.
        pretraining: the ``pretrain`` section (budget and cadences of pre-training).
        finetuning: the ``finetune`` section (budget and cadences of fine-tuning).
        episode_length: the online env's episodes' length (segments hold whole episodes).
        random_frames: uniformly random actions for the first online env steps
            (:func:`online_random_frames`).
        warmup_frames: online env steps collected by the pre-trained policy before the first update
            (:func:`~torchrl_esr.config.checks.warmup_frames`; WSRL's warm-up).
        run_dir: the run folder (checkpoints go to ``run_dir/checkpoints``).
        seed: the run seed.
        save_pretrained: ``path -> None``, writes the pre-trained agent after the offline phase.
        load_pretrained: ``path -> None``, loads a pre-trained agent instead of pre-training.
        logger: a TorchRL logger (``None``: no logging).
        show_progress: tqdm bars.
        shared: a pre-training shared with the grid's runs that pre-train alike (``None``: own).
        process_started: ``time.perf_counter()`` when this process began the run (default: at
            construction); ``Progress.process_seconds`` adds this process's time since then to the
            time of the processes before a resume. Work lost after a killed process's last
            checkpoint is not counted: the total is what the run's results cost.
        device: the agent's and the buffers' device (the envs are on the CPU: ``torchrl_esr/train/device.py``).
    """

    agent: Agent
    buffers: Buffers
    envs: TaskEnvs
    pretraining: PretrainConfig
    finetuning: FinetuneConfig
    episode_length: int
    random_frames: int
    run_dir: Path
    seed: int
    save_pretrained: Callable[[Path], None]
    load_pretrained: Callable[[Path], None]
    logger: Logger | None = None
    show_progress: bool = True
    shared: SharedPretraining | None = None
    process_started: float = field(default_factory=time.perf_counter)
    warmup_frames: int = 0
    device: torch.device = HOST
    _earlier_seconds: float = field(default=0.0, init=False, repr=False)

    @property
    def pretrained_file(self) -> Path:
        return RunLayout(self.run_dir).pretrained_file

    def run(self, *, resume: bool, pretrained: str | Path | None = None, stop: StopRequest = NEVER_STOP) -> Progress:
        """Train to the end of the online budget; returns the final :class:`Progress`.

        ``resume``: continue from the newest checkpoint in ``run_dir`` if there is one.
        ``pretrained``: a ``pretrained.pt`` to fine-tune from instead of pre-training.
        """
        keep_freed_memory()  # no page faults for every update's activations (train/allocator.py)
        progress = self._restore() if resume else None
        if progress is not None:
            self._earlier_seconds = progress.process_seconds
            print(f"resuming {self.run_dir} from its checkpoint at {_position(progress)}", flush=True)
        elif pretrained:
            progress = Progress()
            self.load_pretrained(Path(pretrained))
            self._enter_online(progress, restored=False)
        elif not self.agent.pretrains:  # e.g. SAC from scratch: online on M_j only
            progress = Progress()
            self._enter_online(progress, restored=False)
        elif self.shared is not None:
            progress = self._shared_start(stop)
        else:
            progress = Progress()

        if progress.phase == "offline":
            self._pretrain(progress, stop)
        if progress.phase == "online":
            self._finetune(progress, stop)
        self._clock(progress)
        return progress

    def _shared_start(self, stop: StopRequest) -> Progress:
        """A fresh run's start with a shared pre-training: pre-train and publish it (the first
        run of its key), or wait for the run that does and fine-tune from what it published."""
        progress = Progress()
        with self.shared.claimed():
            published = self.shared.find()
            if published is None:
                self._pretrain(progress, stop)  # publishes
                return progress
        self.load_pretrained(published.pretrained_file)
        self.save_pretrained(self.pretrained_file)
        progress.offline_step = published.offline_step
        progress.offline_seconds = published.offline_seconds
        progress.offline_evals = published.offline_evals
        progress.pretrained_by = published.source
        self._enter_online(progress, restored=False)
        return progress

    def _pretrain(self, progress: Progress, stop: StopRequest) -> None:
        pretrain(
            self.agent,
            self.buffers.offline.sample,
            progress,
            self.pretraining,
            evaluate=self.envs.evaluate_offline,
            checkpoint=lambda: self._checkpoint(progress),
            logger=self.logger,
            show_progress=self.show_progress,
            stop=stop,
        )
        self.save_pretrained(self.pretrained_file)
        if self.shared is not None:
            self.shared.publish(
                self.pretrained_file,
                offline_step=progress.offline_step,
                offline_seconds=progress.offline_seconds,
                offline_evals=progress.offline_evals,
                source=self.run_dir,
            )
        self._enter_online(progress, restored=False)

    def _finetune(self, progress: Progress, stop: StopRequest) -> None:
        finetune(
            self.agent,
            self.envs.make_online_env,
            self.buffers.finetune,
            progress,
            self.finetuning,
            episode_length=self.episode_length,
            random_frames=self.random_frames,
            warmup_frames=self.warmup_frames,
            evaluate=self.envs.evaluate_online,
            checkpoint=lambda: self._checkpoint(progress),
            logger=self.logger,
            show_progress=self.show_progress,
            stop=stop,
            device=self.device,
        )

    def _enter_online(self, progress: Progress, *, restored: bool) -> None:
        """The switch: fine-tuning optimisers (psi frozen for ESR); a live switch also reseeds."""
        with building_on(self.device):  # a method that builds a loss at the switch (PEX, PROTO, Off2On)
            self.agent.start_finetuning()
        if not restored:
            progress.phase = "online"
            seed_everything(self.seed + FINETUNE_SEED_OFFSET)

    def _resumable(self) -> dict:
        return {
            "modules": self.agent.state_modules(),
            "optimizers": self.agent.state_optimizers(),
            "buffers": {"online": self.buffers.online},
        }

    def _clock(self, progress: Progress) -> None:
        progress.process_seconds = self._earlier_seconds + time.perf_counter() - self.process_started

    def _checkpoint(self, progress: Progress) -> None:
        self._clock(progress)
        save_checkpoint(self.run_dir, {**self._resumable(), "progress": progress.as_dict()})

    def _restore(self) -> Progress | None:
        """The newest checkpoint's progress, with everything it holds restored; ``None`` if there is none."""
        last = latest_checkpoint(self.run_dir)
        if last is None:
            return None
        saved = Progress(**read_progress(last))
        if saved.phase != "offline":
            self._enter_online(saved, restored=True)  # the checkpoint holds fine-tuning optimisers
        return Progress(**load_checkpoint(last, self._resumable(), verify=False))  # latest_checkpoint verified it


def _position(progress: Progress) -> str:
    """Where a checkpoint's run stands: ``offline step 100``, ``online frame 1000`` or ``the end``."""
    if progress.phase == "offline":
        return f"offline step {progress.offline_step}"
    return f"online frame {progress.online_frames}" if progress.phase == "online" else "the end"
