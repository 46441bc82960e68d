"""Stop signals (Ctrl-C, ``kill``, a closed terminal) that never lose a result.

SIGINT, SIGTERM and SIGHUP are handled alike, in two ways:

* :func:`stop_requests` turns them into a flag for the duration of a block
  (the integration, the observables, the writing of results): the work
  notices the flag at its next step, keeps what it has computed and ends
  with status ``interrupted``;
* :func:`raise_on_stop` (installed by the command line for the whole command)
  turns them into :class:`Interrupted` anywhere else (kernel compilation,
  loading), so that ``finally`` blocks clean up and the command ends with one
  line and the conventional exit status ``128 + signal number``.

Once a stop signal has reached the command (either way), the command is ending
because of it: later ones (a second Ctrl-C) are ignored outside the blocks
that count them, and after the command's block too, so that they can neither
interrupt its cleanup nor turn the exit into a ``KeyboardInterrupt``.

Both only act in the main thread; elsewhere (a worker thread) the blocks run
unchanged.
"""
from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["STOP_SIGNALS", "Interrupted", "StopFlag", "stop_requests", "raise_on_stop",
           "signal_name", "exit_status"]

STOP_SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP"))
                     if s is not None)


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


def exit_status(signum: int) -> int:
    """The shell's convention for a process ended by a signal."""
    return 128 + int(signum)


class Interrupted(BaseException):
    """A stop signal arrived outside a block that keeps partial results.
    (A BaseException, like KeyboardInterrupt: ``except Exception`` does not swallow it.)"""

    def __init__(self, signum: int, during: str = ""):
        self.signum, self.during = int(signum), during
        super().__init__(f"stopped by {signal_name(signum)}" + (f" {during}" if during else ""))


class StopFlag:
    """Set by a stop signal inside :func:`stop_requests`; ``bool(flag)`` tells,
    ``signum`` is the first signal, ``count`` how many arrived (a stage that
    starts after the first one can stop at the next)."""

    def __init__(self):
        self.signum: int | None = None
        self.count = 0

    def __bool__(self) -> bool:
        return self.signum is not None

    def set(self, signum: int) -> None:
        self.count += 1
        if self.signum is None:
            self.signum = int(signum)
        if _command is not None:
            _command.stopped = True

    @property
    def name(self) -> str:
        return signal_name(self.signum) if self.signum is not None else ""


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def stop_requests(flag: StopFlag | None = None):
    """Within the block, a stop signal sets the yielded :class:`StopFlag`
    instead of interrupting; the previous handlers come back afterwards."""
    flag = StopFlag() if flag is None else flag
    if not _main_thread():
        yield flag
        return
    old = {s: signal.signal(s, lambda signum, frame: flag.set(signum)) for s in STOP_SIGNALS}
    try:
        yield flag
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class _Command:
    """The :func:`raise_on_stop` block running in the main thread: ``stopped`` once a
    stop signal has reached it (raised, or counted by a :class:`StopFlag` inside)."""

    def __init__(self):
        self.stopped = False


#: The innermost :func:`raise_on_stop` block of the main thread, if any.
_command: _Command | None = None


@contextlib.contextmanager
def raise_on_stop():
    """Within the block, the first stop signal raises :class:`Interrupted`; once one
    has arrived, the later ones are ignored, within the block and after it (the
    previous handlers come back only when no stop arrived)."""
    global _command
    if not _main_thread():
        yield
        return
    command, outer = _Command(), _command

    def handler(signum, frame):
        if command.stopped:               # the command is already ending because of a stop
            return
        command.stopped = True
        raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    _command = command
    try:
        yield
    finally:
        _command = outer
        for s, h in old.items():
            signal.signal(s, signal.SIG_IGN if command.stopped else h)
