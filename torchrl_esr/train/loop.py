"""The two phases of offline-to-online training: pre-train on a buffer, fine-tune with a collector.

Both phases are resumable. Their state lives in a :class:`Progress` that every checkpoint
stores; a phase called with a restored ``Progress`` continues where it stopped. The online
phase runs in segments of whole episodes, each with a fresh
:class:`~torchrl_esr.train.rollout.LeanCollector` (the transitions of TorchRL's ``Collector``)
whose env is seeded from the segment index, so a run resumed at a segment boundary collects
exactly the transitions an uninterrupted run would have.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import torch
from torchrl.envs import EnvBase
from torchrl.record.loggers import Logger
from tqdm.auto import tqdm

from torchrl_esr.config.schema import FinetuneConfig, PretrainConfig
from torchrl_esr.train.agent import Agent, as_metrics
from torchrl_esr.train.device import HOST, on_device, to_device
from torchrl_esr.train.rollout import LeanCollector
from torchrl_esr.train.stop import NEVER_STOP, StopRequest

Evaluate = Callable[[Agent, int], dict[str, float]]  # (agent, step) -> metrics
Checkpoint = Callable[[], None]


@dataclass
class Progress:
    """Where a run stands; saved with every checkpoint as JSON."""

    phase: str = "offline"  # "offline" (until the switch), "online" or "done"
    offline_step: int = 0
    online_frames: int = 0
    offline_seconds: float = 0.0
    online_seconds: float = 0.0
    process_seconds: float = 0.0  # the run's processes until this state, summed over resumes
    pretrained_by: str | None = None  # the run folder whose shared pre-training this run fine-tunes
    offline_evals: list = field(default_factory=list)  # [[step, {metric: value}], ...]
    online_evals: list = field(default_factory=list)  # [[frames, {metric: value}], ...]

    def as_dict(self) -> dict:
        return asdict(self)


def _bar(total: int, initial: int, desc: str, unit: str, show: bool) -> tqdm:
    """A progress bar; redrawn every 10 s instead of 10 times a second when not on a terminal."""
    interval = 0.1 if sys.stderr.isatty() else 10.0
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, disable=not show, mininterval=interval)


def _log(logger: Logger | None, prefix: str, values: dict[str, float], step: int) -> None:
    if logger is not None:
        for name, value in values.items():
            logger.log_scalar(f"{prefix}/{name}", value, step=step)


def _report_eval(phase: str, step: int, metrics: dict[str, float], show_progress: bool) -> None:
    """Without progress bars, one console line per evaluation: phase, step and return (and score)."""
    if not show_progress:
        score = f", score {metrics['score']:.0f}" if "score" in metrics else ""
        unit = "step" if phase == "offline" else "frame"
        print(f"eval {phase} {unit} {step}: return {metrics['return']:.1f}{score}", flush=True)


def _postfix(metrics: dict[str, float], last_eval: dict[str, float] | None) -> dict[str, str]:
    # a loss of exactly 0 is one this phase does not train (ESR's frozen psi online): not shown
    shown = {k: f"{metrics[k]:.3g}" for k in ("loss_sr", "loss_qvalue", "loss_actor") if metrics.get(k)}
    if last_eval:
        shown["eval"] = f"{last_eval['return']:.1f}"
    return shown


def pretrain(
    agent: Agent,
    sample: Callable[[], object],
    progress: Progress,
    settings: PretrainConfig,
    *,
    evaluate: Evaluate,
    checkpoint: Checkpoint,
    logger: Logger | None = None,
    show_progress: bool = True,
    stop: StopRequest = NEVER_STOP,
) -> None:
    """Offline pre-training (Algorithm 1): ``settings.steps`` gradient updates on batches from ``sample``.

    Evaluates every ``settings.eval_every`` steps (and at the end), logs losses every
    ``settings.log_every``, checkpoints every ``settings.checkpoint_every`` and at the end of the
    phase. A ``stop`` request (SIGTERM / SIGUSR2) is honoured after the next step, once it is
    checkpointed. The phase stays ``"offline"``: the switch to fine-tuning is the caller's.
    """
    steps = settings.steps
    bar = _bar(steps, progress.offline_step, "offline pre-training", "step", show_progress)
    last_eval = progress.offline_evals[-1][1] if progress.offline_evals else None
    started = time.perf_counter() - progress.offline_seconds
    while progress.offline_step < steps:
        step = progress.offline_step + 1
        logged = step % settings.log_every == 0
        metrics = agent.update(sample(), diagnostics=logged)  # the hot path reads nothing back between logs
        progress.offline_step = step
        if logged:
            metrics = as_metrics(metrics)
            _log(logger, "offline", metrics, step)
            bar.set_postfix(_postfix(metrics, last_eval), refresh=False)
        if step % settings.eval_every == 0 or step == steps:
            last_eval = evaluate(agent, step)
            progress.offline_evals.append([step, last_eval])
            _report_eval("offline", step, last_eval, show_progress)
            _log(logger, "offline", {f"eval_{k}": v for k, v in last_eval.items()}, step)
        bar.update(1)
        if step % settings.checkpoint_every == 0 or step == steps or stop.requested:
            progress.offline_seconds = time.perf_counter() - started
            checkpoint()
            stop.honour()
    bar.close()


def finetune(
    agent: Agent,
    make_env: Callable[[int], EnvBase],
    buffer,
    progress: Progress,
    settings: FinetuneConfig,
    *,
    episode_length: int,
    random_frames: int,
    warmup_frames: int = 0,
    evaluate: Evaluate,
    checkpoint: Checkpoint,
    logger: Logger | None = None,
    show_progress: bool = True,
    stop: StopRequest = NEVER_STOP,
    device: torch.device = HOST,
) -> None:
    """Online fine-tuning (Algorithm 2): collect with ``agent.policy``, store, update.

    Checkpoints are written at segment ends only (a fresh collector per segment makes
    them exact resume points). A ``stop`` request ends the run after the current batch
    without a new checkpoint: the resumed run repeats the unfinished segment exactly.

    Args:
        make_env: ``segment index -> env`` (seeded from the index).
        buffer: has ``extend(transitions)`` and ``sample()``.
        settings: the ``finetune`` section: the online budget (``frames``), the collector's
            ``frames_per_batch``, ``utd_ratio`` gradient updates per collected frame, no update
            while the buffer holds fewer than ``batch_size``, an evaluation every ``eval_every``
            frames and at the end, checkpoints at the ends of segments of ``segment_episodes``
            episodes (:func:`segment_frames`); with ``eval_at_switch``, an evaluation at frame 0 too.
        episode_length: the env's episodes' length.
        random_frames: uniformly random actions for the first frames (0 for pre-trained agents).
        warmup_frames: the first frames are collected by ``agent.warmup_policy`` (the pre-trained policy)
            and no update is made before they are in (WSRL's warm-up; whole collector batches); the
            update-to-data ratio counts the frames after them.
        evaluate: ``(agent, frames) -> metrics``.
        device: the learner's (its policies act there, its buffer lives there; the env is on the CPU,
            ``torchrl_esr/train/device.py``).
    """
    frames, frames_per_batch, utd_ratio = settings.frames, settings.frames_per_batch, settings.utd_ratio
    batch_size, eval_every = settings.batch_size, settings.eval_every
    segment = segment_frames(settings.segment_episodes, episode_length, frames_per_batch)
    bar = _bar(frames, progress.online_frames, "online fine-tuning", "frame", show_progress)
    if settings.eval_at_switch and not progress.online_evals:  # frame 0: the pre-trained agent on M_j
        _evaluate_online(agent, evaluate, progress, logger, show_progress)
    last_eval = progress.online_evals[-1][1] if progress.online_evals else None
    started = time.perf_counter() - progress.online_seconds
    pending_updates, metrics = 0.0, {}
    while progress.online_frames < frames:
        index = progress.online_frames // segment
        collector = LeanCollector(make_env(index), on_device(agent.policy, device), frames_per_batch)
        batches = -(-min(segment, frames - progress.online_frames) // frames_per_batch)  # whole batches
        for _ in range(batches):
            warming = progress.online_frames < warmup_frames
            transitions = collector.next_batch(
                random=progress.online_frames < random_frames,
                policy=on_device(agent.warmup_policy, device) if warming else None,
            )
            buffer.extend(to_device(transitions, device))  # the batch's one crossing; logged below from the host
            progress.online_frames += transitions.numel()
            _log_episodes(logger, transitions, progress.online_frames)
            if not warming:
                pending_updates += utd_ratio * transitions.numel()
            if len(buffer) >= batch_size and pending_updates >= 1:
                while pending_updates >= 1:
                    pending_updates -= 1  # the round's last update reports its losses
                    values = agent.update(buffer.sample(), diagnostics=pending_updates < 1)
                metrics = as_metrics(values)
                _log(logger, "online", metrics, progress.online_frames)
            if progress.online_frames % eval_every == 0 or progress.online_frames == frames:
                last_eval = _evaluate_online(agent, evaluate, progress, logger, show_progress)
            bar.update(transitions.numel())
            bar.set_postfix(_postfix(metrics, last_eval), refresh=False)
            if stop.requested:
                break
        collector.close()
        pending_updates = 0.0
        stop.honour()  # mid-segment: the last segment's checkpoint is where an exact resume starts
        progress.online_seconds = time.perf_counter() - started
        if progress.online_frames >= frames:
            progress.phase = "done"
        checkpoint()
    bar.close()


def _evaluate_online(agent: Agent, evaluate: Evaluate, progress: Progress, logger, show_progress: bool) -> dict:
    """Evaluate at the current frame: recorded in ``progress``, printed and logged."""
    frames = progress.online_frames
    metrics = evaluate(agent, frames)
    progress.online_evals.append([frames, metrics])
    _report_eval("online", frames, metrics, show_progress)
    _log(logger, "online", {f"eval_{k}": v for k, v in metrics.items()}, frames)
    return metrics


def segment_frames(episodes: int, episode_length: int, frames_per_batch: int) -> int:
    """Env steps of a collector segment: the fewest whole episodes, at least ``episodes``, that
    are also whole collector batches (TorchRL's collectors likewise round ``total_frames`` up to
    whole batches).

    Examples:
        >>> segment_frames(2, 1000, 500)  # reacher at small scale: 2 episodes
        2000
        >>> segment_frames(2, 700, 500)  # AntMaze umaze: 5 episodes of 700 steps are 7 batches
        3500
    """
    fewest = frames_per_batch // math.gcd(episode_length, frames_per_batch)  # episodes that fill whole batches
    return -(-episodes // fewest) * fewest * episode_length  # episodes rounded up to a multiple of fewest


def _log_episodes(logger: Logger | None, transitions, frames: int) -> None:
    """Log the mean return of the training episodes that ended in ``transitions`` (from ``RewardSum``)."""
    done = transitions["next", "done"].squeeze(-1)
    if logger is not None and done.any() and ("next", "episode_reward") in transitions.keys(True):
        logger.log_scalar("online/train_return", transitions["next", "episode_reward"][done].mean().item(), step=frames)
