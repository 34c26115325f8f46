"""The ``summary.json`` of a run: scores on M_i and M_j, budgets, wall time and speed."""

from __future__ import annotations

import platform

import torch

from torchrl_esr.config.schema import RunConfig
from torchrl_esr.data import OfflineDataset
from torchrl_esr.envs import TaskPair
from torchrl_esr.train.loop import Progress


def _rate(count: int, seconds: float) -> float | None:
    return count / seconds if seconds > 0 else None


def _final(evals: list) -> tuple[dict | None, float | None, float | None]:
    """The last evaluation's metrics, its return, and its success rate (None where the env has none).

    Return and success are reported side by side: the paper's Meta-World table reports returns,
    its AntMaze table success-based scores.
    """
    if not evals:
        return None, None, None
    metrics = evals[-1][1]
    return metrics, metrics["return"], metrics.get("success")


def run_summary(settings: RunConfig, pair: TaskPair, dataset: OfflineDataset, progress: Progress) -> dict:
    """Everything a results table needs from one run (scores are evaluation means)."""
    offline_final, offline_return, offline_success = _final(progress.offline_evals)
    online_final, online_return, online_success = _final(progress.online_evals)
    return {
        "env": pair.name,
        "algo": settings.algo.name,
        "seed": settings.seed,
        "scale": settings.scale_name,
        "finetune_data": settings.finetune.data.name,
        "dataset": {"id": dataset.dataset_id, "source": dataset.source, "transitions": len(dataset)},
        "offline": {
            "task": pair.offline_task,
            "gradient_steps": progress.offline_step,
            "score": offline_final,
            "return": offline_return,
            "success": offline_success,
            "evals": progress.offline_evals,
            "seconds": progress.offline_seconds,
            "steps_per_second": _rate(progress.offline_step, progress.offline_seconds),
            "pretrained_by": progress.pretrained_by,  # a shared pre-training's run folder (None: this run's)
        },
        "online": {
            "task": pair.online_task,
            "frames": progress.online_frames,
            "score": online_final,
            "return": online_return,
            "success": online_success,
            "evals": progress.online_evals,
            "seconds": progress.online_seconds,
            "frames_per_second": _rate(progress.online_frames, progress.online_seconds),
        },
        "process_seconds": progress.process_seconds,  # summed over resumes
        # float results depend on these: the same run on a CPU with other vector instructions differs
        "machine": {
            "cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "processor": platform.processor() or platform.machine(),
            "threads": torch.get_num_threads(),
        },
    }
