"""A sweep where the world around it goes wrong, through the real command line and
real processes: folders of other files, limits, scheduler addresses that are
no scheduler, Ctrl-C on a local cluster, and the library called from a plain
script, a guarded script, code read from standard input and a Jupyter kernel."""
from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--set", "modes.Nx=2", "--set", "modes.Ny=2", "--set", "time.t_end=0.05", "--quiet"]


def _sweep_file(tmp_path, values="3.0, 6.0", field="motion.tau0") -> Path:
    path = tmp_path / "s.toml"
    path.write_text(f'[scene]\nname = "s"\nkind = "sweep"\n\n[sweep]\nbase = "{ROOT / "scenes" / "torque5_hoc.toml"}"\n'
                    f'\n[[sweep.axis]]\nfield = "{field}"\nvalues = [{values}]\n\n[output]\nplots = false\n')
    return path


def _env(**extra):
    path = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    return dict(os.environ, PYTHONPATH=path, **extra)


def _cli(*args, cwd=ROOT, timeout=120, **extra):
    return subprocess.run([sys.executable, "-m", "runtime", *args], cwd=cwd, env=_env(**extra), capture_output=True,
                          text=True, timeout=timeout)


def _one_line_exit_2(p, *needles) -> str:
    assert p.returncode == 2 and "Traceback" not in p.stderr, (p.returncode, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def _listing(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ---------------------------------------------------------------------------
# the output folder


def test_a_folder_that_is_no_sweeps_is_never_written_into(tmp_path):
    sweep = _sweep_file(tmp_path)
    mine = tmp_path / "mine"                             # the user's own files, a scene.toml among them
    mine.mkdir()
    (mine / "scene.toml").write_text("# my scene\n")
    (mine / "notes.txt").write_text("thesis notes\n")
    added = tmp_path / "added"                           # an earlier sweep's folder with a file added to it
    added.mkdir()
    (added / "summary.json").write_text('{"kind": "sweep", "figures": []}\n')
    (added / "draft.md").write_text("mine\n")
    for folder, needle in ((mine, "holds 2 entries that rotplate did not write"),
                           (added, "holds 1 entry that rotplate did not write (draft.md)")):
        before = _listing(folder)
        _one_line_exit_2(_cli("sweep", str(sweep), "--out", str(folder), *TINY), f"--out {folder}", needle)
        assert _listing(folder) == before
    assert sorted(os.listdir(tmp_path)) == ["added", "mine", "s.toml"]      # no lock, no staging folder


@pytest.mark.parametrize("args,needle", [
    (["--max-points", "20000000"], "--max-points 20000000 is out of range: a sweep may have 1 to 10000000 points"),
    (["--scheduler", "not an address"], "--scheduler 'not an address' is not a Dask scheduler address"),
    (["--scheduler", "tcp://"], "--scheduler 'tcp://' is not a Dask scheduler address: expected tcp://HOST:PORT"),
    (["--scheduler", "bogus://127.0.0.1:1"], "--scheduler 'bogus://127.0.0.1:1' has the scheme 'bogus'"),
])
def test_bad_options_are_one_line_before_any_work(tmp_path, args, needle):
    t0 = time.perf_counter()
    _one_line_exit_2(_cli("sweep", str(_sweep_file(tmp_path)), "--out", str(tmp_path / "out"), *args), needle)
    assert time.perf_counter() - t0 < 10 and not (tmp_path / "out").exists()


def test_addresses_are_checked_for_their_form():
    from runtime.studies.sweep import dashboard_address_problem, scheduler_address_problem
    for good in ("tcp://10.0.0.5:8786", "tls://sched.example:8786", "127.0.0.1:8786", "tcp://[::1]:8786"):
        assert scheduler_address_problem(good) is None, good
    assert "the port 70000: a port is 1 to 65535" in scheduler_address_problem("tcp://127.0.0.1:70000")
    assert "is not a Dask scheduler address" in scheduler_address_problem("tcp://host")
    for good in ("127.0.0.1:0", ":8787", "0.0.0.0:8787"):
        assert dashboard_address_problem(good) is None, good
    assert "is not a dashboard address" in dashboard_address_problem("everywhere")


def test_a_server_that_is_no_dask_scheduler_is_given_up_on_within_the_connect_timeout(tmp_path):
    server = subprocess.Popen([sys.executable, "-u", "-m", "http.server", "0", "--bind", "127.0.0.1"],
                              cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port = int(server.stdout.readline().split(" port ")[1].split()[0])    # "Serving HTTP on ... port N (...)"
        t0 = time.perf_counter()
        p = _cli("sweep", str(_sweep_file(tmp_path)), "--out", str(tmp_path / "out"), "--scheduler",
                 f"127.0.0.1:{port}", DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="1s")
        assert time.perf_counter() - t0 < 10
    finally:
        server.terminate()
        server.wait(10)
    _one_line_exit_2(p, f"--scheduler 127.0.0.1:{port}: cannot connect: no Dask scheduler answered within 1 s")
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------
# a local cluster


def _marked(mark: str) -> list[int]:
    """Processes whose environment holds ``mark`` (the sweep's and its workers')."""
    found = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and mark.encode() in (d / "environ").read_bytes():
                found.append(int(d.name))
        except OSError:
            pass
    return found


def test_ctrl_c_on_a_local_cluster_is_handled_once_by_the_driver(tmp_path):
    mark = f"ROTPLATE_TEST_SWEEP_{os.getpid()}_{time.time_ns()}"
    out = tmp_path / "out"
    sweep = _sweep_file(tmp_path, "0.05, 300.0, 400.0, 500.0", field="time.t_end")     # one quick point, then long ones
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "sweep", str(sweep), "--out", str(out), "--workers", "64",
                             "--set", "modes.Nx=2", "--set", "modes.Ny=2"], cwd=ROOT, env=_env(ROTPLATE_TEST_MARK=mark),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 60
    while not list(out.glob("points/[0-9a-f]*/summary.json")) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    cores = len(os.sched_getaffinity(0))
    assert len([pid for pid in _marked(mark) if pid != proc.pid]) >= 1 + cores    # `dask worker` and its workers
    os.killpg(proc.pid, signal.SIGINT)                    # what a terminal's Ctrl-C does: the whole group
    t0 = time.time()
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and time.time() - t0 < 10, (proc.returncode, stderr)
    assert "Traceback" not in stderr + stdout and "Warning" not in stderr, stderr
    lines = stderr.strip().splitlines()
    cores = len(os.sched_getaffinity(0))
    assert lines[:3] == [f"sweep s: 4 points -> {out.resolve()}",
                         f"note: 64 worker processes asked for, but this machine runs {cores} at a time (usable "
                         f"cores): starting {cores}",
                         f"starting a local Dask cluster of {cores} worker process{'es' if cores > 1 else ''}"]
    if importlib.util.find_spec("bokeh") is None:         # no dashboard runs, and none is announced
        assert len(lines) == 3, stderr
    else:
        assert len(lines) == 4 and lines[3].startswith("dask dashboard: http://127.0.0.1:")
    assert _marked(mark) == []                            # the workers were stopped by the driver
    table = pd.read_csv(out / "points.csv")
    assert table["status"].iloc[0] == "ok" and set(table["status"]) <= {"ok", "pending"}
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"


SCRIPT = '''import runtime
from runtime.scene.sweep import load_sweep
sw = load_sweep({sweep!r}, changes={{"modes.Nx": 2, "modes.Ny": 2, "time.t_end": 0.05}})
res = runtime.sweep(sw, out={out!r}, workers=1)
print(res.status, res.computed)
'''


def test_the_library_runs_from_a_plain_script_a_guarded_script_and_code_from_standard_input(tmp_path):
    sweep = str(_sweep_file(tmp_path))
    plain = tmp_path / "plain.py"
    plain.write_text(SCRIPT.format(sweep=sweep, out=str(tmp_path / "plain")))
    guarded = tmp_path / "guarded.py"
    guarded.write_text("if __name__ == '__main__':\n" + "".join(
        f"    {line}\n" for line in SCRIPT.format(sweep=sweep, out=str(tmp_path / "guarded")).splitlines()))
    with contextlib.ExitStack() as stack:
        with contextlib.suppress(OSError):       # Dask's usual dashboard port taken (if it is not already)
            stack.enter_context(socket.create_server(("127.0.0.1", 8787)))
        runs = {name: subprocess.Popen([sys.executable, *args], cwd=tmp_path, env=_env(), stdin=subprocess.PIPE,
                                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                for name, args in (("plain", [str(plain)]), ("guarded", [str(guarded)]), ("stdin", ["-"]))}
        results = {name: p.communicate(SCRIPT.format(sweep=sweep, out=str(tmp_path / "stdin")) if name == "stdin"
                                       else None, timeout=120) for name, p in runs.items()}
    for name, (stdout, stderr) in results.items():
        assert runs[name].returncode == 0 and stdout.strip() == "complete 2", (name, stdout, stderr)
        assert "Traceback" not in stderr and stderr.strip() == "", (name, stderr)
        table = pd.read_csv(tmp_path / name / "points.csv")
        assert table["status"].tolist() == ["ok", "ok"]


def test_the_library_runs_in_a_jupyter_kernel(tmp_path):
    """The same code in a Jupyter kernel (what a notebook cell runs): the sweep completes,
    nothing is printed on the cell's error stream, and a progress bar is allowed."""
    manager = pytest.importorskip("jupyter_client.manager")
    pytest.importorskip("ipykernel")
    sweep = str(_sweep_file(tmp_path))
    km, kc = manager.start_new_kernel(kernel_name="python3", cwd=str(tmp_path), env=_env())
    streams: dict[str, list[str]] = {"stdout": [], "stderr": []}
    errors: list[str] = []

    def output(msg):
        kind, content = msg["header"]["msg_type"], msg["content"]
        if kind == "stream":
            streams[content["name"]].append(content["text"])
        elif kind == "error":
            errors.append("\n".join(content["traceback"]))

    try:
        reply = kc.execute_interactive(SCRIPT.format(sweep=sweep, out=str(tmp_path / "nb")), timeout=180,
                                       output_hook=output)
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
    assert reply["content"]["status"] == "ok" and not errors, errors
    assert "".join(streams["stdout"]).strip() == "complete 2", streams
    assert "Traceback" not in "".join(streams["stderr"]) and "Warning" not in "".join(streams["stderr"]), streams
    assert pd.read_csv(tmp_path / "nb" / "points.csv")["status"].tolist() == ["ok", "ok"]


@pytest.mark.skipif(importlib.util.find_spec("bokeh") is None, reason="the dashboard needs bokeh")
def test_the_dashboard_listens_on_this_machine_and_the_printed_link_works(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "sweep", str(_sweep_file(tmp_path, "1.0, 2.0")),
                             "--out", str(tmp_path / "out"), "--workers", "1", "--set", "modes.Nx=2",
                             "--set", "modes.Ny=2", "--set", "time.t_end=100.0"], cwd=ROOT, env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        link = None
        for line in proc.stderr:
            if line.startswith("dask dashboard: "):
                link = line.split(": ", 1)[1].strip()
                break
        assert link and link.startswith("http://127.0.0.1:"), link
        with urllib.request.urlopen(link, timeout=10) as reply:
            assert reply.status == 200 and b"bokeh" in reply.read().lower()
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 130
