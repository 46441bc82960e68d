"""The kernel cache: where compiled kernel modules are kept between runs.

Location: ``$ROTPLATE_CACHE`` if set (a relative path is taken relative to the
working directory at the moment it is read, and used as an absolute path from
then on), else the user cache folder of the platform (``platformdirs``:
``$XDG_CACHE_HOME/rotplate``, by default ``~/.cache/rotplate`` on Linux).
An empty ``ROTPLATE_CACHE`` counts as unset.

A cache that cannot be used (a file, under a file, read-only, full) is never
a traceback: :func:`cache_dir` says why on one line and falls back to a
private temporary cache for this process (removed at exit), so a run still
works, only without keeping its kernels.  ``rotplate cache info`` and
``rotplate cache clear`` show and empty it.

Who owns what: a build works in a folder ``.build-<pid>-*`` of its process
and writes its results through files ``*.<pid>.part``, all under the lock
``<entry>.lock`` of the entry it builds (an ``flock`` the kernel releases when
the process dies).  An owner that is alive keeps its files: the stale-build
removal of :mod:`runtime.native.build` and :func:`clear_cache` take only what
a dead process left, and :func:`clear_cache` leaves an entry whose lock is
held (being built, or being linked against) for the next clear.
"""
from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..io.locks import FileLockTimeout, locked, process_alive
from ..plumbing import environment
from ..plumbing.errors import KernelBuildError

__all__ = ["ENV", "cache_dir", "configured_cache", "unusable_reason", "cache_info", "clear_cache",
           "Cleared", "owner_alive", "build_folder_prefix", "MODULE_PREFIX", "BUILD_PREFIX"]

ENV = "ROTPLATE_CACHE"
#: Every file the cache owns starts with this (modules, stamps, locks, kept cffi declarations) ...
MODULE_PREFIX = "_rotplate_"
#: ... or with this (the private folders and probes of a process: ``.build-<pid>-*``).
BUILD_PREFIX = ".build-"

_checked: dict[Path, str | None] = {}     # resolved path -> why it is unusable (None: usable)
_fallback: Path | None = None


def configured_cache() -> tuple[Path, str]:
    """(absolute path, where the setting came from) without touching the disk."""
    text = environment.cache_folder()
    if text is not None:
        return Path(os.path.abspath(text)), f"${ENV}"
    import platformdirs
    where = "$XDG_CACHE_HOME" if environment.value("XDG_CACHE_HOME") else "the user cache folder"
    return Path(platformdirs.user_cache_dir("rotplate", appauthor=False)), where


def unusable_reason(path: Path) -> str | None:
    """Why kernels cannot be kept in ``path`` (creating it if needed), else None."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        return "it exists and is not a directory"
    except NotADirectoryError:
        return "a part of the path is a file, not a directory"
    except OSError as e:
        return f"it cannot be created: {e.strerror or e}"
    if not path.is_dir():
        return "it is not a directory"
    try:
        fd, probe = tempfile.mkstemp(dir=path, prefix=f"{build_folder_prefix()}probe-")
        try:
            os.write(fd, b"\0" * 4096)
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as e:
        return f"it is not writable: {e.strerror or e}"
    return None


def cache_dir() -> Path:
    """The cache folder to use now (see the module docstring); falls back to a
    private temporary cache, with a one-line warning, when the configured one is
    unusable.  Raises KernelBuildError when no cache at all can be made."""
    path, where = configured_cache()
    if path not in _checked:
        _checked[path] = unusable_reason(path)
    why = _checked[path]
    if why is None:
        return path
    return _private_cache(f"kernel cache {path} (from {where}) is unusable: {why}")


def _private_cache(reason: str) -> Path:
    global _fallback
    if _fallback is None:
        try:
            _fallback = Path(tempfile.mkdtemp(prefix="rotplate-cache-"))
        except OSError as e:
            raise KernelBuildError(f"{reason}; and no temporary cache can be made either "
                                   f"({e.strerror or e}): set {ENV} to a writable folder") from None
        atexit.register(shutil.rmtree, _fallback, True)
        print(f"warning: {reason}; compiling into a private temporary cache for this run "
              f"(set {ENV} to a writable folder to keep kernels)", file=sys.stderr)
    return _fallback


@dataclass(frozen=True)
class CacheInfo:
    path: Path
    source: str
    problem: str | None
    modules: int
    bytes: int

    def text(self) -> str:
        state = "usable" if self.problem is None else f"UNUSABLE ({self.problem})"
        return (f"kernel cache: {self.path}\n  set by: {self.source}\n  state: {state}\n"
                f"  compiled modules: {self.modules} ({self.bytes / 1e6:.1f} MB)")


def build_folder_prefix() -> str:
    """Name prefix of this process's private build folders and probes: ``.build-<pid>-``."""
    return f"{BUILD_PREFIX}{os.getpid()}-"


def owner_alive(p: Path) -> bool:
    """Whether the process named in a build folder (``.build-<pid>-*``) or a partial
    file (``*.<pid>.part``) still runs; False when the name names no process."""
    name = p.name
    if name.startswith(BUILD_PREFIX):
        pid = name[len(BUILD_PREFIX):].split("-")[0]
    elif name.endswith(".part"):
        pid = name[:-len(".part")].rsplit(".", 1)[-1]
    else:
        return False
    return pid.isdigit() and process_alive(int(pid))


def _owned(path: Path) -> list[Path]:
    """Entries of the cache folder that belong to rotplate (never anything else)."""
    try:
        return [p for p in path.iterdir() if p.name.startswith((MODULE_PREFIX, BUILD_PREFIX))]
    except OSError:
        return []


def _size(p: Path) -> int:
    try:
        if p.is_dir() and not p.is_symlink():
            return sum(_size(c) for c in p.iterdir())
        return p.lstat().st_size
    except OSError:                     # gone meanwhile
        return 0


def cache_info() -> CacheInfo:
    """Where the cache is, who set it, whether it is usable, what it holds."""
    path, where = configured_cache()
    problem = unusable_reason(path) if path.exists() or not path.parent.exists() else None
    owned = _owned(path) if path.is_dir() else []
    modules = sum(1 for p in owned if p.suffix == ".so")
    return CacheInfo(path, where, problem, modules, sum(_size(p) for p in owned))


@dataclass(frozen=True)
class Cleared:
    """What :func:`clear_cache` did: ``removed`` entries of ``bytes`` in all, and
    ``kept`` entries that running processes own (builds in progress)."""

    removed: int
    bytes: int
    kept: int


def clear_cache() -> Cleared:
    """Remove every compiled kernel (and stamp, lock, build folder) from the cache,
    except what a running build owns (the module docstring); other files in the
    folder are left alone.  Raises KernelBuildError when the folder cannot be changed."""
    path, _ = configured_cache()
    try:
        return _clear(path)
    except OSError as e:
        raise KernelBuildError(f"cannot clear the kernel cache {path}: {e.strerror or e}") from None


def _clear(path: Path) -> Cleared:
    owned = _owned(path) if path.is_dir() else []
    groups: dict[str, list[Path]] = {}
    removed = size = kept = 0
    for p in owned:
        if p.name.startswith(BUILD_PREFIX):
            if owner_alive(p):
                kept += 1
            else:
                size += _remove(p)
                removed += 1
        else:
            groups.setdefault(p.name.split(".")[0], []).append(p)
    for key, entries in groups.items():
        lock = path / f"{key}.lock"
        try:
            with locked(lock, 0.0):     # removed while held: a waiter on it takes the next one
                size += sum(_remove(p) for p in entries if p != lock)
                lock.unlink(missing_ok=True)
        except FileLockTimeout:         # a build holds it: its files stay, whole
            kept += len(entries)
            continue
        removed += len(entries)
    return Cleared(removed, size, kept)


def _remove(p: Path) -> int:
    """Remove a file or folder of the cache; its size in bytes."""
    size = _size(p)
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    else:
        p.unlink(missing_ok=True)
    return size
