"""Evaluate a finished run's final agent again, on as many episodes as asked, without training.

A run's evaluations are few episodes each (``eval.episodes``); where returns are close to
all-or-nothing (quadruped starts at a random orientation) their mean says little.
:func:`evaluate_run` rebuilds what ``recipes/esr_o2o.py`` built from the run folder's
``config.yaml`` (its dataset's normalisation, the task's envs, the agent), loads the agent the
run ended with (the online phase: its newest checkpoint, which must be the run's end; the
offline phase: its ``pretrained.pt``) and evaluates it with the run's own evaluator on
``episodes`` episodes seeded apart from every evaluation the run made
(:data:`REEVALUATION_SEED_OFFSET`). Nothing is written to the run folder.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import yaml

from torchrl_esr.errors import ConfigError
from torchrl_esr.runs.layout import RunLayout

__all__ = ["PHASES", "REEVALUATION_SEED_OFFSET", "evaluate_run"]

PHASES = ("online", "offline")
# The episodes' seed is the run seed plus this. The run's own evaluations are seeded seed + 10_000 + step
# offline and seed + 20_000 + frames online (train/builders.py, make_task_envs): below 10_000_000 for any
# budget under ten million steps or frames, so these episodes are none the run was evaluated on.
REEVALUATION_SEED_OFFSET = 10_000_000


def evaluate_run(
    run_dir: str | Path, *, episodes: int, phase: str = "online", eval_seed: int | None = None, threads: int = 1
) -> dict:
    """Evaluate the final agent of the finished run in ``run_dir`` on ``episodes`` episodes.

    Args:
        run_dir: a run folder with a ``summary.json`` (read only).
        episodes: evaluation episodes.
        phase: ``"online"``: the agent the run ended with, on M_j (the online task);
            ``"offline"``: the pre-trained agent (``pretrained.pt``), on M_i.
        eval_seed: the episodes' seed (default: the run seed + :data:`REEVALUATION_SEED_OFFSET`); the
            run's own final online evaluation was seeded ``seed + 20_000 + frames``.
        threads: intra-op threads.

    Returns:
        A JSON-able dict: ``run_dir``, ``phase``, ``task``, ``episodes``, ``eval_seed``, ``agent`` (the
        file loaded), ``step`` and ``frames`` (the gradient steps and online frames that agent was
        trained for), ``return`` (mean), ``return_std``, ``returns`` (each episode's), ``success`` and
        ``score`` where the env reports success, and ``logged_return`` with ``logged_episodes``: the
        run's own final evaluation of that phase.

    Raises:
        ConfigError: ``run_dir`` is not a finished run, its final checkpoint is not the run's end,
            or it holds no agent of ``phase``; the message names the folder and the fix.
        DatasetError: the run's offline dataset (its normalisation statistics) cannot be read.
    """
    if phase not in PHASES:
        raise ValueError(f"phase must be one of {PHASES}, got {phase!r}.")
    if episodes < 1:
        raise ConfigError(f"episodes={episodes}: evaluate at least one episode.")
    layout = RunLayout(run_dir)
    _check_finished(layout)
    from torchrl_esr.config import run_settings
    from torchrl_esr.train.task_checks import check_task

    config = yaml.safe_load(layout.config_file.read_text())
    settings = run_settings(config)
    pair = check_task(settings)
    last, progress = _final_checkpoint(layout, settings.finetune.frames)
    from torchrl_esr.train.builders import make_agent, offline_dataset, task_evaluator
    from torchrl_esr.train.run import run_dataset
    from torchrl_esr.train.seeding import seed_everything, set_threads

    # Rebuild as recipes/esr_o2o.py builds: the dataset's normalisation, then the agent, loaded as the run ended
    set_threads(threads)
    # never collect: the run read this dataset, and a missing one is refused naming the command that makes it
    data_settings = dataclasses.replace(settings.dataset, collect_if_missing=False)
    dataset = run_dataset(offline_dataset(data_settings, pair, progress=False), settings)
    seed_everything(settings.seed)
    agent = make_agent(settings.algo, settings.network, pair)  # uncompiled: it takes no gradient step
    loaded = _load_agent(agent, phase, last, layout, dataset, config)

    # Evaluate it with the run's evaluator of the phase's task, on episodes of the seed asked for
    task = pair.online_task if phase == "online" else pair.offline_task
    seed = settings.seed + REEVALUATION_SEED_OFFSET if eval_seed is None else eval_seed
    result = task_evaluator(pair, task, dataset, episodes=episodes, seed=seed).per_episode(agent, 0)
    logged = progress[f"{phase}_evals"][-1][1] if progress[f"{phase}_evals"] else {}
    return {
        "run_dir": str(layout.path),
        "phase": phase,
        "task": task,
        "episodes": episodes,
        "eval_seed": seed,
        "agent": str(loaded),
        "step": progress["offline_step"],
        "frames": progress["online_frames"] if phase == "online" else 0,
        **result.metrics(),
        "returns": result.returns,
        **({"successes": result.successes} if result.successes is not None else {}),
        "logged_return": logged.get("return"),
        "logged_episodes": settings.eval.episodes,
    }


def _check_finished(layout: RunLayout) -> None:
    """Refuse a folder that holds no finished run."""
    if not layout.config_file.is_file():
        raise ConfigError(
            f"{layout.path} holds no run (no {layout.config_file.name}). Fix: point RUN_DIR at the folder of a run "
            "that recipes/esr_o2o.py wrote (one grid point's folder in a sweep)."
        )
    if not layout.summary_file.is_file():
        raise ConfigError(
            f"{layout.path} holds no finished run (no {layout.summary_file.name}: it was stopped or is still "
            "training). Fix: finish it first (the same command with resume=true), or point RUN_DIR at a finished run."
        )


def _final_checkpoint(layout: RunLayout, frames: int) -> tuple[Path, dict]:
    """The run's newest checkpoint (verified) and its progress, once checked to be the run's end (``frames`` online)."""
    from torchrl_esr.runs.checkpoint import CheckpointError, latest_checkpoint, read_progress

    try:
        last = latest_checkpoint(layout.path)
    except CheckpointError as error:
        raise ConfigError(str(error)) from error
    if last is None:
        raise ConfigError(
            f"{layout.path} holds no checkpoint (nothing in {layout.checkpoint_dir}), so not the agent it ended "
            "with. Fix: point RUN_DIR at a run folder with its checkpoints (an archive's pack keeps none)."
        )
    progress = read_progress(last)
    if progress["phase"] != "done" or progress["online_frames"] != frames:
        raise ConfigError(
            f"The newest checkpoint of {layout.path}, {last.name}, is not the run's end: it holds phase "
            f"{progress['phase']!r} at {progress['offline_step']} gradient steps and {progress['online_frames']} "
            f"online frames, where the run ends with phase 'done' at finetune.frames={frames}. Fix: finish the run "
            "(the same command with resume=true), or delete the checkpoints written after its end."
        )
    return last, progress


def _load_agent(agent, phase: str, last: Path, layout: RunLayout, dataset, config: dict) -> Path:
    """Load ``agent``'s modules as the run ended ``phase`` (online: from its final checkpoint ``last``);
    returns the file loaded."""
    from torchrl_esr.runs.checkpoint import load_checkpoint

    if phase == "offline":
        if not layout.pretrained_file.exists():
            given = (
                f" (it fine-tuned pretrained={config['pretrained']}: evaluate that run's)"
                if config.get("pretrained")
                else ""
            )
            raise ConfigError(
                f"{layout.path} holds no {layout.pretrained_file.name}{given}, so no pre-trained agent to evaluate. "
                "Fix: --phase online, or a run that pre-trained."
            )
        from torchrl_esr.train.run import pretrained_io

        pretrained_io(agent, dataset, config).load(layout.pretrained_file)
        return layout.pretrained_file
    agent.start_finetuning()  # the fine-tuning modules an online checkpoint holds (pipeline's _enter_online)
    load_checkpoint(last, {"modules": agent.state_modules()}, restore_rng=False, verify=False)  # verified
    return last
