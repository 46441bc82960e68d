"""How a result was made: package version and commit, kernel, software, machine, command.

Everything here is a function of the installation, the machine and the
command line, never of the clock or the load, so that the same scene run
twice on the same machine writes the same bytes.  What does change from run
to run (wall time, start time, load average) is kept apart by
:func:`timing`.
"""
from __future__ import annotations

import os
import platform
import shlex
import shutil
import socket
import subprocess
import sys
import sysconfig
import time
from functools import lru_cache
from pathlib import Path

from .._version import __version__
from ..plumbing import environment as _env
from ..plumbing.threads import usable_cores

__all__ = ["package_version", "source_revision", "compiler", "machine", "environment",
           "command_line", "provenance", "timing"]

_CHECKOUT = Path(__file__).resolve().parents[2]


def package_version() -> str:
    return __version__


@lru_cache(maxsize=1)
def source_revision() -> dict | None:
    """``{"commit": sha, "dirty": bool}`` when the package runs from a git checkout, else None."""
    if not (_CHECKOUT / ".git").exists() or shutil.which("git") is None:
        return None
    try:
        def git(*args):
            return subprocess.run(["git", "-C", str(_CHECKOUT), *args], capture_output=True, text=True,
                                  timeout=10, check=True).stdout.strip()
        # one process for both (porcelain v2 heads its list of changes with "# branch.oid <sha>")
        lines = git("status", "--porcelain=v2", "--branch", "--untracked-files=no").splitlines()
        oids = [line.split()[2] for line in lines if line.startswith("# branch.oid ")]
        if oids and oids[0] != "(initial)":
            commit = oids[0]
            dirty = any(not line.startswith("# ") for line in lines)
        else:                         # no commit yet, or a git without porcelain v2
            commit = git("rev-parse", "HEAD")
            dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": dirty}


@lru_cache(maxsize=1)
def compiler() -> str:
    """First line of ``$CC --version`` (the compiler the kernels are built with)."""
    cc = _env.compiler() or (sysconfig.get_config_var("CC") or "cc")
    exe = cc.split()[0]
    if shutil.which(exe) is None:
        return f"{exe} (not found)"
    try:
        out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return exe
    return (out.splitlines() or [exe])[0].strip()


@lru_cache(maxsize=1)
def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what the platform says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    """Host name, CPU model, usable cores, operating system."""
    return {"hostname": socket.gethostname(), "cpu": cpu_model(), "cores": usable_cores(),
            "platform": platform.platform(), "arch": platform.machine()}


def environment() -> dict:
    """Versions of the software a result depends on."""
    import cffi
    import numpy
    return {"python": platform.python_version(), "implementation": platform.python_implementation(),
            "numpy": numpy.__version__, "scipy": _scipy_version(), "cffi": cffi.__version__,
            "compiler": compiler()}


@lru_cache(maxsize=1)
def _scipy_version() -> str:
    """SciPy's version: ``scipy.__version__`` once SciPy is imported, else the version
    in the name of its installed ``scipy-<version>.dist-info`` folder beside the package
    (the wheel format's rule), so that a run that needs no SciPy does not import it
    (~10 ms; importlib.metadata would cost more than that) for its version."""
    if "scipy" not in sys.modules:
        import importlib.util
        spec = importlib.util.find_spec("scipy")
        if spec is not None and spec.origin:
            found = sorted(Path(spec.origin).parent.parent.glob("scipy-*.dist-info"))
            if len(found) == 1:
                return found[0].name[len("scipy-"):-len(".dist-info")]
    import scipy
    return scipy.__version__


def command_line(argv=None) -> str:
    """The command as a user would type it again (``rotplate run ...``)."""
    argv = list(sys.argv if argv is None else argv)
    if argv and (Path(argv[0]).name in ("rotplate", "__main__.py") or argv[0] == "-m"):
        argv = ["rotplate"] + argv[1:]
    return shlex.join(argv)


def provenance(kernel: dict | None = None, command: str | None = None) -> dict:
    """The ``rotplate`` block of every result: version, source revision, kernel,
    software, machine, command line."""
    out = {"version": package_version(), "source": source_revision(), "kernel": kernel,
           "environment": environment(), "machine": machine(),
           "command": command_line() if command is None else command}
    return out


def timing(wall_time: float, started: float, cpu_time: float | None = None) -> dict:
    """What differs between two runs of the same scene: times and load."""
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {"started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)),
            "wall_time_s": wall_time, "cpu_time_s": cpu_time, "load_average": load}
