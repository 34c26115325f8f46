"""The run-state layer: a run folder's layout, its lock and the sealed files in it.

Storing a run knows nothing of how it learns: nothing here imports ``train`` or ``objectives``.
"""

from torchrl_esr.runs.layout import RunLayout
from torchrl_esr.runs.lock import RunLock, lock_is_held

__all__ = ["RunLayout", "RunLock", "lock_is_held"]
