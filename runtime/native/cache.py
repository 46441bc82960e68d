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
"""
from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..plumbing import environment
from ..plumbing.errors import KernelBuildError

__all__ = ["ENV", "cache_dir", "configured_cache", "unusable_reason", "cache_info", "clear_cache",
           "MODULE_PREFIX"]

ENV = "ROTPLATE_CACHE"
#: Every file the cache owns starts with this (modules, stamps, locks, build folders).
MODULE_PREFIX = "_rotplate_"
_BUILD_PREFIX = ".build-"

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
        fd, probe = tempfile.mkstemp(dir=path, prefix=f"{_BUILD_PREFIX}probe-")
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


def _owned(path: Path) -> list[Path]:
    """Entries of the cache folder that belong to rotplate (never anything else)."""
    try:
        return [p for p in path.iterdir() if p.name.startswith((MODULE_PREFIX, _BUILD_PREFIX))]
    except OSError:
        return []


def _size(p: Path) -> int:
    if p.is_dir() and not p.is_symlink():
        return sum(_size(c) for c in p.iterdir())
    try:
        return p.lstat().st_size
    except OSError:
        return 0


def cache_info() -> CacheInfo:
    """Where the cache is, who set it, whether it is usable, what it holds."""
    path, where = configured_cache()
    problem = unusable_reason(path) if path.exists() or not path.parent.exists() else None
    owned = _owned(path) if path.is_dir() else []
    modules = sum(1 for p in owned if p.suffix == ".so")
    return CacheInfo(path, where, problem, modules, sum(_size(p) for p in owned))


def clear_cache() -> tuple[int, int]:
    """Remove every compiled kernel (and stamp, lock, build folder) from the cache;
    other files in the folder are left alone.  Returns (entries, bytes) removed."""
    path, _ = configured_cache()
    owned = _owned(path) if path.is_dir() else []
    n = size = 0
    for p in owned:
        size += _size(p)
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        n += 1
    return n, size
