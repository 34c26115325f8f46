"""Keep freed memory in the process: glibc's allocator, tuned for a training loop.

A gradient update allocates and frees the same few megabytes every step (activations of
``[n, B, 256]`` are 1-2 MB each). glibc hands blocks above its mmap threshold (128 KB at first)
straight to the kernel and returns the top of the heap above its trim threshold, so each step
page-faults its activations back in: about 1,400 minor faults per ``small``-size ESR update on
this project's CPU machines, 20% of its process time (``benchmarks/update_throughput.py``
applies this to every configuration it times). PyTorch's CPU allocator has no cache of its own;
raising both thresholds keeps the blocks in the heap for the next step.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

__all__ = ["keep_freed_memory"]

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # mallopt parameters, from glibc's malloc.h
MMAP_THRESHOLD = 256 << 20  # blocks up to 256 MB come from the heap
TRIM_THRESHOLD = 1 << 30  # the heap keeps up to 1 GB free at its top


@functools.cache
def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds for this process; ``False`` where libc is not glibc."""
    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError, TypeError):  # not glibc (macOS, musl without mallopt): nothing to tune
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
