"""The environment variables rotplate reads: all of them, here, and nowhere else.

=========================  ====================================================
``ROTPLATE_CACHE``         folder of the compiled-kernel cache (default: the user
                           cache folder, ``~/.cache/rotplate`` on Linux)
``ROTPLATE_LOCK_TIMEOUT``  seconds to wait for a lock another process holds
                           (default: 600 for a kernel build, 60 for a result folder)
``ROTPLATE_THREADS``       BLAS/OpenMP threads the command line and the study
                           workers pin (default 1: the linear algebra is small)
``ROTPLATE_WORKERS``       threads for a stack of small eigenproblems (a modal
                           sweep; default: the usable cores)
``ROTPLATE_SCHEME``        force a contraction scheme of the kernels:
                           ``legendre`` or ``quadrature`` (default: fewer operations)
``ROTPLATE_SPECIALIZE``    ``0``: compile size-generic kernels instead of one per
                           mode count (faster to compile, slower to run)
``CC``                     the C compiler (default: the one Python was built with)
=========================  ====================================================

(``XDG_CACHE_HOME`` moves the user cache folder, as for every program; rotplate
reads it only to say where its cache came from.)

An empty value counts as unset.  A value that cannot be used is an error that
names the variable (:class:`EnvironmentSettingError`, a ``ValueError``).
"""
from __future__ import annotations

import os

__all__ = ["VARIABLES", "EnvironmentSettingError", "value", "cache_folder", "lock_timeout", "threads",
           "workers", "scheme", "specialize", "compiler"]

VARIABLES = ("ROTPLATE_CACHE", "ROTPLATE_LOCK_TIMEOUT", "ROTPLATE_THREADS", "ROTPLATE_WORKERS",
             "ROTPLATE_SCHEME", "ROTPLATE_SPECIALIZE", "CC")
SCHEMES = ("legendre", "quadrature")


class EnvironmentSettingError(ValueError):
    """An environment variable holds a value rotplate cannot use."""


def value(name: str) -> str | None:
    """The stripped text of a variable, or None when it is unset or empty."""
    text = os.environ.get(name, "").strip()
    return text or None


def cache_folder() -> str | None:
    """``ROTPLATE_CACHE`` (``~`` expanded, taken as given otherwise), or None: the user cache folder."""
    text = os.environ.get("ROTPLATE_CACHE", "")
    return os.path.expanduser(text) if text.strip() else None


def lock_timeout(default: float) -> float:
    """``ROTPLATE_LOCK_TIMEOUT`` seconds if set and a number, else ``default``."""
    text = value("ROTPLATE_LOCK_TIMEOUT")
    try:
        return float(text) if text else default
    except ValueError:
        return default


def _positive_int(name: str) -> int | None:
    text = value(name)
    if text is None:
        return None
    try:
        n = int(text)
    except ValueError:
        raise EnvironmentSettingError(f"{name} must be an integer >= 1, got {text!r}") from None
    if n < 1:
        raise EnvironmentSettingError(f"{name} must be an integer >= 1, got {n}")
    return n


def threads() -> int | None:
    """``ROTPLATE_THREADS``, or None (one thread)."""
    return _positive_int("ROTPLATE_THREADS")


def workers() -> int | None:
    """``ROTPLATE_WORKERS``, or None (the usable cores)."""
    return _positive_int("ROTPLATE_WORKERS")


def scheme() -> str | None:
    """``ROTPLATE_SCHEME`` (``legendre`` or ``quadrature``), or None: the cheaper scheme."""
    text = value("ROTPLATE_SCHEME")
    if text is not None and text not in SCHEMES:
        raise EnvironmentSettingError(f"ROTPLATE_SCHEME must be one of {SCHEMES}, not {text!r}")
    return text


def specialize() -> bool:
    """``ROTPLATE_SPECIALIZE``: False for ``0``, ``no`` or ``false``; else True."""
    return (value("ROTPLATE_SPECIALIZE") or "1").lower() not in ("0", "no", "false")


def compiler() -> str | None:
    """``CC``, or None: the compiler Python was built with."""
    return value("CC")
