"""One lock mechanism for run state: an exclusive ``fcntl.flock`` on a file holding its holder's pid.

A run folder's ``.lock`` (:class:`RunLock`, refused at once when held) makes two processes never
run in one folder; a grid's shared pre-training (:mod:`torchrl_esr.runs.shared_pretraining`) and
a project dataset's collection (:func:`torchrl_esr.data.project.collection_lock`) wait for their
holder instead (``timeout``). :func:`lock_is_held` tells a report whether a run without a summary
is running or stopped.
``flock`` locks die with their process, so a killed run never leaves a stale lock behind; the
pid in the file is only there to name the holder in a refusal (and to judge liveness on a
file system without ``flock``).
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from collections.abc import Callable
from pathlib import Path

from torchrl_esr.errors import ConfigError

__all__ = ["RunLock", "lock_is_held"]


class RunLock:
    """An exclusive lock on ``path``, taken at construction; a context manager that releases it.

    A lock another process holds is refused at once (``timeout=0``, the default), waited for
    (``timeout=None``: until its holder releases it or dies), or waited for up to ``timeout``
    seconds, polling every ``poll`` seconds; ``on_wait`` (given the holder's pid) is called before
    the wait, for the caller to say why it waits. A refusal, or a wait that times out, raises
    :class:`ConfigError` with ``refusal`` (a format string of ``pid``, the holder's, and ``path``).
    ``release(remove=True)`` also deletes the file (for a folder about to be removed).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        refusal: str = "Another process (pid {pid}) holds {path}.",
        timeout: float | None = 0,
        poll: float = 0.5,
        on_wait: Callable[[str], object] = lambda holder: None,
    ):
        self.path = Path(path)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            _acquire(fd, timeout, poll, on_wait)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            waited = f"Gave up after waiting {timeout:g} s: " if timeout else ""
            raise ConfigError(waited + refusal.format(pid=holder, path=self.path)) from None
        except BaseException:
            os.close(fd)
            raise
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._fd: int | None = fd

    def __enter__(self) -> RunLock:
        return self

    def __exit__(self, *exc_info) -> None:
        self.release()

    def release(self, *, remove: bool = False) -> None:
        """Release the lock (once; later calls do nothing)."""
        if self._fd is None:
            return
        if remove:
            self.path.unlink(missing_ok=True)
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None


def _acquire(fd: int, timeout: float | None, poll: float, on_wait: Callable[[str], object]) -> None:
    """``flock`` ``fd`` (``on_wait(holder)`` before waiting); raises :class:`BlockingIOError` if it is still
    held after ``timeout`` seconds."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return
    except BlockingIOError:
        if timeout == 0:
            raise
    on_wait(_holder(fd))
    if timeout is None:
        fcntl.flock(fd, fcntl.LOCK_EX)  # blocks until the holder releases it (or dies)
        return
    deadline = time.monotonic() + timeout
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            left = deadline - time.monotonic()
            if left <= 0:
                raise
            time.sleep(min(poll, left))


def _holder(fd: int) -> str:
    """The pid a held lock file records (``unknown`` before its holder has written it)."""
    return os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"


def _pid_alive(lock: Path) -> bool:
    """Whether the process whose id ``lock`` holds exists (on this host)."""
    try:
        match = re.search(r"\d+", lock.read_text())
    except (OSError, UnicodeDecodeError):
        return False
    if match is None:
        return False
    try:
        os.kill(int(match.group()), 0)  # signal 0: only checks that the process exists
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # it exists, under another user
    return True


def lock_is_held(lock: str | Path) -> bool:
    """Whether a process holds ``lock`` (a :class:`RunLock`), or, where the file system has no
    ``flock``, whether the process whose pid it holds is alive."""
    lock = Path(lock)
    if not lock.exists():
        return False
    try:
        with lock.open("a") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(handle, fcntl.LOCK_UN)
    except BlockingIOError:
        return True
    except OSError:
        return _pid_alive(lock)  # no flock on this file system: trust the pid
    return False
