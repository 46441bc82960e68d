"""Output folders that always hold one consistent run.

A command's results are written into a private staging folder beside the
destination (``.<name>.tmp-<pid>-*``) and swapped in as a whole under a lock
(``renameat2(RENAME_EXCHANGE)`` where the system has it, so the destination
never disappears), then the previous result is removed.  Consequences:

* a reader sees the old set or the new set, never a mix, and no stale file of
  an earlier run (e.g. a CSV that this run does not write) survives;
* two runs writing the same folder do not interleave: each swaps in its whole
  set, the last one wins; a holder of the lock that does not let go within
  ``ROTPLATE_LOCK_TIMEOUT`` seconds (default 60) is reported, and the new
  result is kept beside the destination instead of being lost;
* a failure while writing (full disk, permissions, a signal) removes the
  staging folder and leaves the previous result untouched; staging folders
  left by a killed process are removed by the next writer of that folder;
* files and folders get the permissions the umask allows, as any file a
  user creates.

:func:`output_problem` checks a destination before any work is done, so a
bad ``--out`` is a one-line error and not a lost simulation.  It refuses to
replace an existing folder that holds files rotplate did not write.
"""
from __future__ import annotations

import ctypes
import errno
import os
import shutil
import tempfile
from pathlib import Path

from .locks import FileLockTimeout, lock_timeout, locked, process_alive

__all__ = ["OutputError", "ResultDir", "output_problem", "path_problem", "MARKER"]

#: Every result folder holds this file; a folder without it is not replaced.
MARKER = "summary.json"
#: Seconds a writer waits for another writer of the same result folder (a swap takes milliseconds).
RESULT_LOCK_TIMEOUT = 60.0
_PATH_MAX = 4096
_NAME_MAX = 255


class OutputError(OSError):
    """Results could not be written (the previous ones, if any, are unchanged).
    ``exit_status``: 74 (I/O error) or 75 (lock held too long)."""

    def __init__(self, message: str, exit_status: int = 74):
        super().__init__(message)
        self.message, self.exit_status = message, exit_status

    def __str__(self) -> str:
        return self.message


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def path_problem(path) -> str | None:
    """Why ``path`` cannot be a folder this process creates and writes, else None
    (creates nothing: checks the folder if it exists, else its nearest existing parent)."""
    text = os.fspath(path)
    if "\0" in text:
        return "contains a NUL character, which no file name may hold"
    if not text.strip():
        return "is empty: give a directory path"
    full = os.path.abspath(text)
    size = len(os.fsencode(full))
    if size >= _PATH_MAX:
        return f"is {size} bytes long as an absolute path, more than the system's limit of {_PATH_MAX - 1}"
    for part in Path(full).parts:
        if len(os.fsencode(part)) > _NAME_MAX:
            return (f"has a component of {len(os.fsencode(part))} bytes, more than the limit of "
                    f"{_NAME_MAX} for one file name")
    p = Path(full)
    if p.is_symlink() and not p.exists():
        return f"is a symbolic link to {os.readlink(p)}, which does not exist"
    if p.exists():
        if not p.is_dir():
            return "exists and is not a directory: choose a directory path for outputs"
        if not os.access(p, os.W_OK | os.X_OK) or not os.access(p.parent, os.W_OK | os.X_OK):
            return "is not writable: choose a directory you can write to"
        return None
    parent = p.parent
    while not parent.exists() and parent != parent.parent:
        if parent.is_symlink():
            return f"cannot be created: {parent} is a symbolic link to a missing target"
        parent = parent.parent
    if not parent.is_dir():
        return f"cannot be created: {parent} is a file, not a directory; choose a directory path for outputs"
    if not os.access(parent, os.W_OK | os.X_OK):
        return (f"cannot be created: its nearest existing parent {parent} is not writable; "
                "choose a directory you can write to")
    return None


def output_problem(path, marker: str | tuple[str, ...] = MARKER) -> str | None:
    """:func:`path_problem`, and an existing non-empty folder must be an earlier
    result (holding ``marker``, or one of several): a folder of other files is never replaced."""
    why = path_problem(path)
    if why:
        return why
    p = Path(os.path.abspath(os.fspath(path)))
    if p.is_dir():
        try:
            entries = [e for e in p.iterdir()]
        except OSError as e:
            return f"cannot be read: {e.strerror or e}"
        markers = (marker,) if isinstance(marker, str) else tuple(marker)
        if entries and not any((p / m).is_file() for m in markers):
            return (f"exists and holds {len(entries)} entr{'y' if len(entries) == 1 else 'ies'} that rotplate "
                    f"did not write (no {' or '.join(markers)}): choose a new or empty folder, or an earlier "
                    "rotplate output folder")
    return None


def _renameat2_exchange():
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int

    def exchange(a: Path, b: Path) -> bool:
        at_fdcwd, rename_exchange = -100, 2
        if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
            return True
        if ctypes.get_errno() in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
            return False              # not supported by this file system: fall back
        raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()), str(b))
    return exchange


_EXCHANGE = _renameat2_exchange()


def _why(e: OSError) -> str:
    return e.strerror or str(e)


class ResultDir:
    """One transaction on an output folder::

        with ResultDir(out) as rd:          # staging folder made beside ``out``
            rd.write_text("summary.json", ...)
            rd.path("tip.png")              # a path inside the staging folder
        # on leaving without an error: swapped in as a whole

    Any exception inside the block (or in the swap) removes the staging folder
    and leaves ``out`` as it was; an ``OSError`` becomes :class:`OutputError`
    with one line that says what happened to the previous result.
    """

    def __init__(self, path, marker: str = MARKER):
        self.dest = Path(os.path.realpath(os.fspath(path)))
        self.marker = marker
        self.staging: Path | None = None
        self.written: list[str] = []

    # -- staging -------------------------------------------------------------
    def __enter__(self) -> "ResultDir":
        try:
            self.dest.parent.mkdir(parents=True, exist_ok=True)
            self.staging = Path(tempfile.mkdtemp(dir=self.dest.parent,
                                                 prefix=f".{self.dest.name}.tmp-{os.getpid()}-"))
        except OSError as e:
            raise OutputError(f"cannot write results to {self.dest}: {_why(e)}") from None
        return self

    def path(self, name: str) -> Path:
        """Where to write ``name`` (inside the staging folder); recorded as written."""
        self.written.append(name)
        return self.staging / name

    def write_bytes(self, name: str, data: bytes) -> Path:
        p = self.path(name)
        with open(p, "wb") as f:
            f.write(data)
        return p

    def write_text(self, name: str, text: str) -> Path:
        return self.write_bytes(name, text.encode())

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            try:
                self._commit()
                return False
            except OSError as e:
                self._discard()
                if isinstance(e, OutputError):
                    raise
                raise OutputError(self._failure(e)) from None
        self._discard()
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(self._failure(exc)) from None
        return False

    def _failure(self, e: OSError) -> str:
        before = ("the previous result there is unchanged" if (self.dest / self.marker).exists()
                  else "nothing was written there")
        return f"cannot write results to {self.dest}: {_why(e)}; {before}"

    def _discard(self) -> None:
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            self.staging = None

    # -- swap ----------------------------------------------------------------
    def _commit(self) -> None:
        mode = 0o777 & ~_umask()
        os.chmod(self.staging, mode)
        lock = self.dest.parent / f".{self.dest.name}.lock"
        try:
            with locked(lock, lock_timeout(RESULT_LOCK_TIMEOUT)):
                self._remove_stale()
                self._swap()
        except FileLockTimeout as e:
            kept = self.dest.with_name(f"{self.dest.name}.{os.getpid()}")
            os.rename(self.staging, kept)
            self.staging = None
            raise OutputError(f"cannot replace {self.dest}: {e}; this result is kept in {kept}",
                              exit_status=75) from None

    def _swap(self) -> None:
        dest, new = self.dest, self.staging
        if not dest.exists() and not dest.is_symlink():
            os.rename(new, dest)
            self.staging = None
            return
        if _EXCHANGE is not None and _EXCHANGE(new, dest):
            old = new                                   # it now holds the previous result
        else:
            old = dest.with_name(f".{dest.name}.old-{os.getpid()}")
            os.rename(dest, old)
            os.rename(new, dest)
        self.staging = None
        shutil.rmtree(old, ignore_errors=True)

    def _remove_stale(self) -> None:
        """Staging folders of processes that are gone (killed while writing)."""
        for p in self.dest.parent.glob(f".{self.dest.name}.tmp-*"):
            pid = p.name[len(self.dest.name) + 6:].split("-")[0]
            if p != self.staging and pid.isdigit() and not process_alive(int(pid)):
                shutil.rmtree(p, ignore_errors=True)
        for p in self.dest.parent.glob(f".{self.dest.name}.old-*"):
            pid = p.name.rsplit("-", 1)[-1]
            if pid.isdigit() and not process_alive(int(pid)):
                shutil.rmtree(p, ignore_errors=True)
