"""One lock mechanism for run state: an exclusive ``fcntl.flock`` on a file holding its holder's pid.

A run folder's ``.lock`` (:class:`RunLock`) makes two processes never run in one folder, and
:func:`lock_is_held` tells a report whether a run without a summary is running or stopped.
``flock`` locks die with their process, so a killed run never leaves a stale lock behind; the
pid in the file is only there to name the holder in a refusal (and to judge liveness on a
file system without ``flock``).
"""

from __future__ import annotations

import fcntl
import os
import re
from pathlib import Path

from torchrl_esr.errors import ConfigError

__all__ = ["RunLock", "lock_is_held"]


class RunLock:
    """An exclusive, non-blocking lock on ``path``, taken at construction.

    Raises :class:`ConfigError` with ``refusal`` (a format string of ``pid``, the holder's) when
    another process holds it. ``release(remove=True)`` also deletes the file (for a folder about
    to be removed).
    """

    def __init__(self, path: str | Path, *, refusal: str = "Another process (pid {pid}) holds {path}."):
        self.path = Path(path)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise ConfigError(refusal.format(pid=holder, path=self.path)) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self._fd: int | None = fd

    def release(self, *, remove: bool = False) -> None:
        """Release the lock (once; later calls do nothing)."""
        if self._fd is None:
            return
        if remove:
            self.path.unlink(missing_ok=True)
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None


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
