"""Exclusive file locks with a timeout that names the process holding them.

``with locked(path, timeout):`` takes an exclusive lock (``filelock``: an
``flock`` on Linux, released by the kernel if the holder dies), waiting at
most ``timeout`` seconds; a holder that keeps it longer is reported, not
waited for forever.
"""
from __future__ import annotations

import contextlib
import os
from pathlib import Path

import filelock

from ..plumbing import environment

__all__ = ["locked", "FileLockTimeout", "lock_holder", "lock_timeout", "process_alive"]


def lock_timeout(default: float) -> float:
    """``$ROTPLATE_LOCK_TIMEOUT`` seconds if set (and a number), else ``default``."""
    return environment.lock_timeout(default)


def process_alive(pid: int) -> bool:
    """Whether a process with this id exists (so the file it left is not stale)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class FileLockTimeout(RuntimeError):
    """Another process held the lock for longer than the timeout."""


def lock_holder(path: Path) -> int | None:
    """Process id holding an flock on ``path`` (Linux ``/proc/locks``), if known."""
    try:
        st = os.stat(path)
        with open("/proc/locks") as f:
            lines = f.read().splitlines()
    except OSError:
        return None
    want = f"{os.major(st.st_dev):02x}:{os.minor(st.st_dev):02x}:{st.st_ino}"
    for line in lines:
        parts = line.split()
        # "1: FLOCK  ADVISORY  WRITE 1234 08:01:5678 0 EOF" (blocked waiters have "->")
        if "->" in parts or len(parts) < 6:
            continue
        if parts[5] == want and parts[4].isdigit() and int(parts[4]) != os.getpid():
            return int(parts[4])
    return None


@contextlib.contextmanager
def locked(path, timeout: float):
    """Hold an exclusive lock on ``path`` (created if needed) for the block."""
    path = Path(path)
    lock = filelock.FileLock(str(path), timeout=max(float(timeout), 0.0))
    try:
        lock.acquire()
    except filelock.Timeout:
        pid = lock_holder(path)
        who = f"process {pid}" if pid else "another process"
        raise FileLockTimeout(f"{who} has held the lock {path} for more than {timeout:g} s; "
                              "if it is stuck, stop it and try again") from None
    try:
        yield
    finally:
        lock.release()
