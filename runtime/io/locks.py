"""Exclusive file locks with a timeout that names the process holding them.

``with locked(path, timeout):`` takes an exclusive lock (an ``flock``,
released by the kernel if the holder dies; ``filelock`` where the file system
has no flock), waiting at most ``timeout`` seconds; a holder that keeps it
longer is reported, not waited for forever.
"""
from __future__ import annotations

import contextlib
import errno
import os
import time
from pathlib import Path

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
    timeout = max(float(timeout), 0.0)
    try:
        fd = _flock(path, timeout)
    except _Timeout:
        pid = lock_holder(path)
        who = f"process {pid}" if pid else "another process"
        raise FileLockTimeout(f"{who} has held the lock {path} for more than {timeout:g} s; "
                              "if it is stuck, stop it and try again") from None
    if fd is None:                    # no flock on this file system: filelock's fallback
        with _filelock(path, timeout):
            yield
        return
    try:
        yield
    finally:
        os.close(fd)                  # releases the flock


class _Timeout(Exception):
    pass


#: flock's answers for a lock another open file holds
_HELD = (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES)
#: seconds between attempts (filelock's default)
_POLL = 0.05


def _flock(path: Path, timeout: float) -> int | None:
    """The descriptor of ``path`` holding an exclusive ``flock``, taken within
    ``timeout`` seconds (else :class:`_Timeout`); None where the file system has
    no flock.  The lock filelock takes on Linux, without its ~25 ms of imports.
    The file stays in place on release (waiters share its inode); a file removed
    or replaced while it was awaited (``rotplate cache clear``) is locked afresh."""
    import fcntl

    deadline = time.monotonic() + timeout
    while True:
        created = False
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
            created = True
        except FileExistsError:
            try:
                fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW)
            except FileNotFoundError:         # removed since: create it again
                continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            st = os.fstat(fd)
            os.close(fd)
            if e.errno not in _HELD:          # e.g. ENOSYS, ENOLCK: leave the path as it was
                if created:
                    with contextlib.suppress(OSError):
                        if os.path.samestat(os.lstat(path), st):
                            os.unlink(path)
                return None
            left = deadline - time.monotonic()
            if left <= 0:
                raise _Timeout() from None
            time.sleep(min(_POLL, left))
            continue
        try:
            if os.path.samestat(os.fstat(fd), os.stat(path)):
                return fd
        except OSError:                       # removed while awaited
            pass
        os.close(fd)


@contextlib.contextmanager
def _filelock(path: Path, timeout: float):
    """The lock through ``filelock`` (its soft lock where the file system has no flock)."""
    import filelock

    lock = filelock.FileLock(str(path), timeout=timeout)
    try:
        lock.acquire()
    except filelock.Timeout:
        raise _Timeout() from None
    try:
        yield
    finally:
        lock.release()
