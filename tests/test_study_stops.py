"""Stop signals during the studies, through the real command line with real signals:
``rotplate paper`` and ``rotplate cost`` stop within seconds with ``128 + N`` and one
line saying what was kept, at the stages that take time: the first kernel compile
(an empty kernel cache) and the runs.  A Ctrl-C is sent as a terminal sends it, to
the whole foreground process group (the command runs in a session of its own);
``kill`` sends SIGTERM to the command alone.  Nothing may stay behind: every
process that carries the test's mark in its environment (the command, its
workers, the compilers they run) must be gone after the command exits."""
from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: seconds from the signal to the command's exit (the workers are killed, not waited for)
EXIT_WITHIN = 3.0
#: a cost ladder of a few seconds: the quick ladder on the beam benchmark over its first 0.5 s
BEAM_COST = ["cost", "scenes/beam_kane_hoc.toml", "--quick", "--repeats", "1",
             "--set", "time.t_end=0.5", "--set", "time.n_out=26"]


class Command:
    """``python -m runtime ARGS`` in a session of its own, its stderr read line by line."""

    def __init__(self, *args, **env):
        self.mark = uuid.uuid4().hex
        full = dict(os.environ, PYTHONPATH=str(ROOT), ROTPLATE_TEST_MARK=self.mark,
                    **{k: str(v) for k, v in env.items()})
        self.proc = subprocess.Popen([sys.executable, "-m", "runtime", *args], cwd=ROOT, env=full, text=True,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
        self.lines: queue.Queue = queue.Queue()
        self.stderr: list[str] = []
        self.stdout: list[str] = []
        self.readers = [threading.Thread(target=self._read_stderr, daemon=True),
                        threading.Thread(target=lambda: self.stdout.extend(self.proc.stdout), daemon=True)]
        for r in self.readers:
            r.start()

    def _read_stderr(self):
        for line in self.proc.stderr:
            self.stderr.append(line)
            self.lines.put(line)
        self.lines.put(None)

    def wait_for(self, text: str, timeout: float = 120.0) -> str:
        """The first stderr line (from now) containing ``text``."""
        end = time.monotonic() + timeout
        while True:
            line = self.lines.get(timeout=max(0.0, end - time.monotonic()))
            assert line is not None, f"exited before printing {text!r}:\n{''.join(self.stderr)}"
            if text in line:
                return line

    def ctrl_c(self, times: int = 1) -> float:
        """SIGINT to the whole process group, as a terminal sends it; returns the time."""
        t = time.monotonic()
        for _ in range(times):
            os.killpg(self.proc.pid, signal.SIGINT)
            time.sleep(0.02)
        return t

    def kill(self, signum: int) -> float:
        """A signal to the command alone, as ``kill PID`` sends it."""
        t = time.monotonic()
        self.proc.send_signal(signum)
        return t

    def finish(self, since: float) -> tuple[int, str, str, float]:
        """(exit status, stdout, stderr, seconds from ``since`` to the exit)."""
        rc = self.proc.wait(timeout=60)
        took = time.monotonic() - since
        for r in self.readers:
            r.join(timeout=5)
        return rc, "".join(self.stdout), "".join(self.stderr), took

    def left_behind(self) -> list[str]:
        """Live processes (zombies are already gone) that carry this command's mark."""
        deadline = time.monotonic() + 2.0
        while True:
            alive = [f"{pid}: {cmd}" for pid, cmd in _marked(self.mark)]
            if not alive or time.monotonic() > deadline:
                return alive
            time.sleep(0.1)


def _marked(mark: str):
    needle = f"ROTPLATE_TEST_MARK={mark}".encode()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if needle not in (d / "environ").read_bytes().split(b"\0"):
                continue
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")[:120]
        except OSError:
            continue
        if state != "Z":
            yield int(d.name), cmd


def test_ctrl_c_during_the_first_compile_of_paper(tmp_path):
    """Twice Ctrl-C while the workers compile the first kernels of an empty cache: one
    line, 130, within seconds; the workers and their compilers are gone."""
    out = tmp_path / "paper"
    cmd = Command("paper", "--quick", "--out", str(out), ROTPLATE_CACHE=tmp_path / "empty-cache")
    cmd.wait_for("compiling")
    time.sleep(0.3)
    rc, stdout, stderr, took = cmd.finish(cmd.ctrl_c(times=2))
    assert rc == 130, stderr
    assert took < EXIT_WITHIN, took
    assert "Traceback" not in stderr and stderr.count("stopped by SIGINT") == 1, stderr
    assert "stopped by SIGINT while compiling the kernels" in stderr and "nothing was run" in stderr
    assert not out.exists()
    assert cmd.left_behind() == []


def test_sigterm_during_the_runs_of_paper(tmp_path):
    """``kill`` while the scenes run in the workers: 143 within seconds, what had
    finished is named, nothing was written and nothing stays behind."""
    out = tmp_path / "paper"
    cmd = Command("paper", "--quick", "--out", str(out))
    cmd.wait_for("kernels: ")
    cmd.wait_for(": ok, ")                     # a first run has finished; the others are running
    rc, stdout, stderr, took = cmd.finish(cmd.kill(signal.SIGTERM))
    assert rc == 143, stderr
    assert took < EXIT_WITHIN, took
    assert "Traceback" not in stderr, stderr
    assert "rotplate paper: stopped by SIGTERM after" in stderr and "nothing was written" in stderr
    assert not out.exists()
    assert cmd.left_behind() == []


def test_sigterm_during_the_first_compile_of_cost(tmp_path):
    cache = tmp_path / "empty-cache"
    cmd = Command(*BEAM_COST, "--out", str(tmp_path / "c"), ROTPLATE_CACHE=cache)
    cmd.wait_for("compiling")
    time.sleep(0.3)
    rc, stdout, stderr, took = cmd.finish(cmd.kill(signal.SIGTERM))
    assert rc == 143 and took < EXIT_WITHIN, (rc, took, stderr)
    assert "Traceback" not in stderr and "stopped by SIGTERM while compiling the kernels" in stderr, stderr
    assert not (tmp_path / "c").exists()
    assert cmd.left_behind() == []


def test_ctrl_c_during_the_runs_of_cost_keeps_what_finished(tmp_path):
    """After the reference run: the ladder so far is written as one set, marked
    interrupted, and the command exits 130."""
    out = tmp_path / "c"
    cmd = Command(*BEAM_COST, "--out", str(out))
    cmd.wait_for("] reference ")
    rc, stdout, stderr, took = cmd.finish(cmd.ctrl_c(times=2))
    assert rc == 130, stderr
    assert took < 3 * EXIT_WITHIN, took          # it writes the ladder so far (tables, figures) first
    assert "Traceback" not in stderr, stderr
    assert "the ladder is incomplete; the runs that finished are in" in stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    ladder = json.loads((out / "cost.json").read_text())
    assert any(r["role"] == "reference" and r["status"] == "ok" for r in ladder["runs"])
    assert any(n.startswith("stopped by SIGINT after") for n in ladder["notes"])
    assert ladder["kernels"]["kernels"] >= 4
    assert cmd.left_behind() == []


def test_a_late_second_stop_signal_changes_nothing():
    """A command that is ending because of a stop (here counted by a flag, as the
    studies count it) ignores a later one: it neither interrupts the cleanup (no
    second ``Interrupted``, whose line would say nothing was computed) nor, once the
    command's block is left, becomes a ``KeyboardInterrupt`` at the exit (a cold CI
    run ended with -2 instead of 130 when the second Ctrl-C came late)."""
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signal handlers are installed from the main thread only")
    from runtime.plumbing.signals import Interrupted, StopFlag, raise_on_stop, stop_requests
    before = signal.getsignal(signal.SIGINT)
    try:
        with raise_on_stop():
            with stop_requests(StopFlag()) as flag:
                signal.raise_signal(signal.SIGINT)
            assert flag and flag.signum == signal.SIGINT
            signal.raise_signal(signal.SIGINT)                # ignored: no Interrupted here
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        signal.raise_signal(signal.SIGINT)                    # after the block: no KeyboardInterrupt
    finally:
        signal.signal(signal.SIGINT, before)
    # without a stop the block restores the handlers it found, and its first stop raises
    with pytest.raises(Interrupted):
        with raise_on_stop():
            assert signal.getsignal(signal.SIGINT) != before
            signal.raise_signal(signal.SIGINT)
    signal.signal(signal.SIGINT, before)
    with raise_on_stop():
        pass
    assert signal.getsignal(signal.SIGINT) == before
