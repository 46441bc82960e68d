"""Process startup: what a command costs before and around its work, whole
processes timed from outside (wall: ``time.perf_counter`` around the child;
CPU: user + system of the child and the processes it waited for, from
``os.wait4``), median of ``ROUNDS`` rounds, every contender once per round in
turn (interleaved).

Commands (the same Python, ``sys.executable``; the package chosen by
``PYTHONPATH``):

* ``python -c pass``: the interpreter alone (the baseline of the ratios);
* ``python -c "import runtime"``: the package's import (its names load on
  first use);
* ``rotplate --version``: the command line's parser (the console script of
  this environment, ``python -m runtime`` where there is none);
* ``rotplate run --example torque5_hoc`` at 2x2 modes without plots or CSV
  (``SMALL_RUN``): a small cached run, the kernel loaded from the kernel cache.

Versions: this checkout, and ``PREVIOUS`` (the commit before the lazy
imports) checked out by ``git worktree`` into a temporary folder, run with
the same interpreter and the same kernel cache (its kernel modules have the
same names, so the warm-up run of either version leaves it cached).

Bytecode, two settings:

* *cached*: ``PYTHONPYCACHEPREFIX`` set to a private folder, warmed by one
  run of each command first: every module loads from bytecode, as in an
  installed package;
* *none*: ``PYTHONDONTWRITEBYTECODE=1``: the checkout's modules are compiled
  from source at every start (a checkout without ``__pycache__``, which is
  how this repository's tooling runs it; installed packages keep their
  bytecode).  The previous version's worktree is fresh, so it never has any;
  whether this checkout holds ``__pycache__`` is stated in the results.
"""
from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common import ROOT, table

#: the commit the lazy imports are measured against
PREVIOUS = "a8daa2a"
ROUNDS = 7
SMALL_RUN = ["run", "--example", "torque5_hoc", "--set", "modes.Nx=2", "--set", "modes.Ny=2",
             "--set", "output.plots=false", "--set", "output.csv=false"]
COMMANDS = ("python -c pass", "import runtime", "rotplate --version", "rotplate run (small, cached)")
SETTINGS = ("cached", "none")


def _rotplate() -> list[str]:
    script = Path(sys.executable).parent / "rotplate"
    return [str(script)] if script.exists() else [sys.executable, "-m", "runtime"]


def _argv(command: str, out: Path) -> list[str]:
    if command == "python -c pass":
        return [sys.executable, "-c", "pass"]
    if command == "import runtime":
        return [sys.executable, "-c", "import runtime"]
    if command == "rotplate --version":
        return _rotplate() + ["--version"]
    return _rotplate() + SMALL_RUN + ["--out", str(out)]


def _env(root: Path, setting: str, pycache: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPYCACHEPREFIX", "PYTHONDONTWRITEBYTECODE")}
    env["PYTHONPATH"] = str(root)
    if setting == "cached":
        env["PYTHONPYCACHEPREFIX"] = str(pycache)
    else:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _time(argv: list[str], env: dict, cwd: Path) -> tuple[float, float]:
    """(wall, CPU) seconds of one process; CPU includes the processes it waited for (git, ...)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, env=env, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE)
    err = p.stderr.read()
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    p.stderr.close()
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} exited {p.returncode}: {err.decode(errors='replace')[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime


def _check_version(root: Path, env: dict, cwd: Path) -> str:
    """The file of the package a child imports (PYTHONPATH must win over an installed copy)."""
    out = subprocess.run([sys.executable, "-c", "import runtime; print(runtime.__file__)"], env=env, cwd=cwd,
                         capture_output=True, text=True, check=True).stdout.strip()
    if not Path(out).resolve().is_relative_to(root.resolve()):
        raise RuntimeError(f"PYTHONPATH={root} imports {out}, not that checkout's runtime")
    return out


def _worktree(tmp: Path) -> Path | None:
    """The previous version checked out under ``tmp`` (None when git or the commit is missing)."""
    where = tmp / "previous"
    try:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(where), PREVIOUS],
                       capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return where


def _remove_worktree(where: Path) -> None:
    subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(where)], capture_output=True)
    subprocess.run(["git", "-C", str(ROOT), "worktree", "prune"], capture_output=True)


def run(rounds: int = ROUNDS) -> dict:
    """Time every command of both versions in both bytecode settings.

    Returns
    -------
    dict
        ``times``: ``{setting: {version: {command: {"wall": median, "cpu": median,
        "rounds": [[wall, cpu], ...]}}}}``; the versions' commits, the rounds, whether
        this checkout holds bytecode of its own (``__pycache__``).
    """
    tmp = Path(tempfile.mkdtemp(prefix="rotplate-bench-startup-"))
    previous = _worktree(tmp)
    try:
        roots = {"current": ROOT} | ({"previous": previous} if previous else {})
        commits = {"current": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                             capture_output=True, text=True).stdout.strip() + " + working tree",
                   "previous": PREVIOUS if previous else None}
        work = tmp / "work"
        work.mkdir()
        pycache = tmp / "pycache"
        samples = {s: {v: {c: [] for c in COMMANDS if v == "current" or c != "python -c pass"} for v in roots}
                   for s in SETTINGS}
        n = 0
        for setting in SETTINGS:                       # warm-up: bytecode, the kernel in the cache
            for version, root in roots.items():
                env = _env(root, setting, pycache)
                _check_version(root, env, work)
                for command in samples[setting][version]:
                    n += 1
                    _time(_argv(command, work / f"out{n}"), env, work)
        for _ in range(rounds):
            for setting in SETTINGS:
                for command in COMMANDS:
                    for version, root in roots.items():
                        if command not in samples[setting][version]:
                            continue
                        n += 1
                        samples[setting][version][command].append(
                            _time(_argv(command, work / f"out{n}"), _env(root, setting, pycache), work))
        times = {s: {v: {c: {"wall": statistics.median(w for w, _ in r), "cpu": statistics.median(u for _, u in r),
                             "rounds": r} for c, r in cs.items()} for v, cs in vs.items()} for s, vs in samples.items()}
    finally:
        if previous:
            _remove_worktree(previous)
        shutil.rmtree(tmp, ignore_errors=True)
    return {"times": times, "commits": commits, "rounds": rounds, "small_run": " ".join(["rotplate"] + SMALL_RUN),
            "checkout_pycache": any((ROOT / "runtime").rglob("__pycache__"))}


def markdown(res: dict) -> str:
    out = ["## Process startup", "",
           "Whole processes, timed from outside: wall time around the child, CPU = user + system time of "
           "the child and the processes it waited for (`os.wait4`), median of "
           f"{res['rounds']} interleaved rounds. *current* is {res['commits']['current']}, *previous* "
           f"{res['commits']['previous'] or '(not available: no git worktree)'}, both run by the same "
           "interpreter (`PYTHONPATH`) with the same kernel cache. The small run is "
           f"`{res['small_run']} --out DIR` (a fresh folder each time), its kernel cached. Ratios: to "
           "`python -c pass` in the same setting, and current / previous.", ""]
    notes = {"cached": "Bytecode cached (a private `PYTHONPYCACHEPREFIX`, warmed): as an installed package runs.",
             "none": "No bytecode (`PYTHONDONTWRITEBYTECODE=1`): the checkout's modules compiled from source at "
                     "every start" + (" (this checkout holds `__pycache__` folders, which it then uses)"
                                      if res["checkout_pycache"] else "") + "."}
    for setting, versions in res["times"].items():
        cur, prev = versions["current"], versions.get("previous")
        base = cur["python -c pass"]
        rows = []
        for command, t in cur.items():
            p = prev.get(command) if prev else None
            row = [f"`{command}`", f"{t['wall'] * 1e3:.0f}", f"{t['cpu'] * 1e3:.0f}",
                   f"{t['wall'] / base['wall']:.1f}x", f"{t['cpu'] / base['cpu']:.1f}x"]
            if p:
                row += [f"{p['wall'] * 1e3:.0f}", f"{p['cpu'] * 1e3:.0f}", f"{p['wall'] / base['wall']:.1f}x",
                        f"**{t['wall'] / p['wall']:.2f}x**", f"**{t['cpu'] / p['cpu']:.2f}x**"]
            else:
                row += [""] * 5
            rows.append(row)
        out += [f"### {notes[setting]}", "",
                table(["command", "current wall [ms]", "current CPU [ms]", "wall / pass", "CPU / pass",
                       "previous wall [ms]", "previous CPU [ms]", "previous wall / pass", "wall current / previous",
                       "CPU current / previous"], rows), ""]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    print(markdown(run()))
