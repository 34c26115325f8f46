"""Seeds and thread counts of a training process (torch is imported when first needed)."""

from __future__ import annotations

import os
import random

__all__ = ["job_threads", "seed_everything", "set_threads"]


def seed_everything(seed: int) -> None:
    """Seed Python's, NumPy's and torch's global generators."""
    import numpy as np
    import torch

    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def job_threads(threads: int | None, launcher: dict | None = None) -> int | None:
    """Intra-op threads for this job: ``threads`` if set, else the CPUs its scheduler gave it.

    In order: ``threads``; ``SLURM_CPUS_PER_TASK``; the Hydra launcher's ``cpus_per_task``
    (submitit) or the machine's CPUs shared among its ``n_jobs`` parallel jobs (joblib);
    ``None`` (PyTorch's default) outside a scheduler.

    Examples:
        >>> job_threads(3)
        3
        >>> job_threads(None, {"n_jobs": 2}) == max(1, (os.cpu_count() or 1) // 2)
        True
    """
    if threads:
        return threads
    if os.environ.get("SLURM_CPUS_PER_TASK"):
        return int(os.environ["SLURM_CPUS_PER_TASK"])
    launcher = launcher or {}
    if launcher.get("cpus_per_task"):
        return int(launcher["cpus_per_task"])
    if launcher.get("n_jobs"):
        return max(1, (os.cpu_count() or 1) // int(launcher["n_jobs"]))
    return None


def set_threads(threads: int | None) -> None:
    """Use ``threads`` intra-op threads (``None``: PyTorch's default)."""
    if threads:
        import torch

        torch.set_num_threads(threads)
