"""The names a run's config refers to: data levels, dataset ids, fine-tuning data modes, ``dataset=none``.

Plain Python, so the recipe checks its config before torch is loaded.
"""

from __future__ import annotations

__all__ = ["FINETUNE_MODES", "LEVELS", "NO_DATASET", "SCRIPTED_LEVEL", "dataset_id"]

# What fine-tuning samples (docs/method.md section 2.5; torchrl_esr.data.buffers).
FINETUNE_MODES = ("online", "relabeled", "symmetric")
# The four UTDS levels of a DMC collection run, and Meta-World's one level (torchrl_esr.data.collect).
LEVELS = ("medium", "medium-replay", "expert", "replay")
SCRIPTED_LEVEL = "scripted"
NO_DATASET = "none"  # dataset.kind (and OfflineDataset.dataset_id) of a run without offline data


def dataset_id(family: str, task: str, level: str, version: int = 0, namespace: str = "esr") -> str:
    """The Minari id of a collected dataset, e.g. ``esr/reacher-top_left/expert-v0``.

    ``namespace`` keeps datasets collected with different budgets apart (the recipe's
    scales use ``esr-demo``, ``esr-small``, ``esr-medium`` and ``esr``).

    Examples:
        >>> dataset_id("reacher", "top_left", "medium-replay", namespace="esr-small")
        'esr-small/reacher-top_left/medium-replay-v0'
    """
    return f"{namespace}/{family}-{task}/{level}-v{version}"
