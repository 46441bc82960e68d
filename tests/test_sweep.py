"""Parameter studies on Dask: every point validated before the work, results equal
to the same points run one by one, resumed after the driver is killed, a dead
worker retried once then recorded, a real scheduler and worker as processes."""
from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import runtime
from runtime.scene.scene import load_scene
from runtime.scene.sweep import SweepScene, load_sweep, point_id

distributed = pytest.importorskip("distributed")
SW = importlib.import_module("runtime.studies.sweep")
S = importlib.import_module("runtime.transient.simulate")

ROOT = Path(__file__).resolve().parents[1]
TINY_BASE = {"modes.Nx": 2, "modes.Ny": 2, "time.t_end": 0.2, "output.plots": False}


def _sweep_file(tmp_path, axes: str, base="torque5_hoc.toml", extra="", name="s") -> Path:
    text = f'''[scene]
name = "{name}"
kind = "sweep"

[sweep]
base = "{ROOT / "scenes" / base}"
{extra}
{axes}
[output]
plots = false
'''
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


AXES = '''[[sweep.axis]]
field = "motion.tau0"
values = [3.0, 6.0, 12.0]

[[sweep.axis]]
field = "model.order"
values = ["zero", "hoc"]
'''


def _cli(*args, cwd=ROOT, timeout=600):
    return subprocess.run([sys.executable, "-m", "runtime", *args], cwd=cwd, capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=timeout)


#: the module fixtures below are built once: these tests share one pytest-xdist worker
pytestmark = pytest.mark.xdist_group("test_sweep")


@pytest.fixture(scope="module")
def client():
    """A real dask.distributed LocalCluster with two worker processes (one failure allowed)."""
    import dask
    from distributed import Client, LocalCluster
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                               silence_logs=40)
        c = Client(cluster)
    yield c
    c.close()
    cluster.close()


# ---------------------------------------------------------------------------
# the sweep scene


def test_points_are_the_grid_of_the_axes_validated(tmp_path):
    sw = load_sweep(_sweep_file(tmp_path, AXES), changes=TINY_BASE)
    assert isinstance(sw, SweepScene) and sw.shape == (3, 2) and len(sw.points) == 6
    assert [p.changes for p in sw.points[:3]] == [{"motion.tau0": 3.0, "model.order": "zero"},
                                                  {"motion.tau0": 3.0, "model.order": "hoc"},
                                                  {"motion.tau0": 6.0, "model.order": "zero"}]
    for p in sw.points:
        assert p.scene.motion.tau0 == p.changes["motion.tau0"] and p.scene.order == p.changes["model.order"]
        assert p.scene.modes.J == 4 and p.id == point_id(p.scene)
    assert len({p.id for p in sw.points}) == 6
    z = load_sweep(_sweep_file(tmp_path, AXES.replace('["zero", "hoc"]', '["zero", "hoc", "foac"]'),
                               extra='mode = "zip"'), changes=TINY_BASE)
    assert [p.changes["model.order"] for p in z.points] == ["zero", "hoc", "foac"]
    r = load_sweep(_sweep_file(tmp_path, '[[sweep.axis]]\nfield = "hub.J_oh"\nrange = {start = 0.01, stop = 1.0, '
                               'num = 3, log = true}\n'), changes=TINY_BASE)
    np.testing.assert_allclose(r.axes[0].values, [0.01, 0.1, 1.0], rtol=1e-15)


SEVEN_AXES = "".join(f'[[sweep.axis]]\nfield = "{f}"\nrange = {{start = {a}, stop = {b}, num = 10}}\n'
                     for f, a, b in [("motion.tau0", 1.0, 10.0), ("hub.J_oh", 0.0, 0.9), ("hub.R", 0.0, 0.09),
                                     ("plate.rho", 2000.0, 2900.0), ("plate.E", 6e10, 7e10),
                                     ("plate.h", 0.002, 0.003), ("motion.T", 1.0, 1.9)])
ONE_AXIS = '[[sweep.axis]]\nfield = "motion.tau0"\nvalues = [{}]\n'


def test_the_point_count_is_known_before_any_value_and_points_are_built_when_asked_for(tmp_path):
    huge = ('[[sweep.axis]]\nfield = "motion.tau0"\nrange = {start = 1.0, stop = 2.0, num = 1000000}\n'
            '[[sweep.axis]]\nfield = "hub.J_oh"\nrange = {start = 0.0, stop = 1.0, num = 1000000}\n')
    t0 = time.perf_counter()
    with pytest.raises(runtime.SceneError, match="makes 1000000000000 points, more than the limit of 1000:"):
        load_sweep(_sweep_file(tmp_path, huge))
    with pytest.raises(runtime.SceneError, match="more than the limit of 10000000: 10000000 is the most"):
        load_sweep(_sweep_file(tmp_path, huge), max_points=10 ** 7)
    assert time.perf_counter() - t0 < 0.5
    t0 = time.perf_counter()
    sw = load_sweep(_sweep_file(tmp_path, SEVEN_AXES, extra="max_points = 10000000"), changes=TINY_BASE)
    assert time.perf_counter() - t0 < 1.0 and len(sw.points) == 10 ** 7 and sw.shape == (10,) * 7
    last = sw.points[-1]
    assert last.index == 10 ** 7 - 1 and last.changes == {a.field: a.values[-1] for a in sw.axes}
    assert last.scene.plate.rho == 2900.0 and last.scene.motion.T == 1.9
    assert [sw.points.changes(1234567)[a.field] for a in sw.axes] == [a.values[k] for a, k in
                                                                      zip(sw.axes, range(1, 8))]
    with pytest.raises(runtime.SceneError, match="max_points = 20000000 is out of range"):
        load_sweep(_sweep_file(tmp_path, AXES), max_points=2 * 10 ** 7)


def _rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def test_a_sweep_of_ten_million_points_runs_in_memory_bounded_by_what_is_in_flight(tmp_path, client):
    from runtime.plumbing.signals import StopFlag
    sw = load_sweep(_sweep_file(tmp_path, SEVEN_AXES, extra="max_points = 10000000"),
                    changes={**TINY_BASE, "time.t_end": 0.02})
    out, flag = tmp_path / "out", StopFlag()

    def stopper():                 # a stop signal once a few points are saved
        deadline = time.time() + 60
        while time.time() < deadline and len(list((out / "points").glob("[0-9a-f]*"))) < 3:
            time.sleep(0.02)
        flag.set(signal.SIGINT)

    rss = _rss_mb()
    t = threading.Thread(target=stopper, daemon=True)
    t0 = time.perf_counter()
    t.start()
    res = runtime.sweep(sw, client, out=out, stop=flag)
    t.join(5)
    assert time.perf_counter() - t0 < 30 and _rss_mb() - rss < 300
    assert res.status == "interrupted" and res.stop_signal == signal.SIGINT and res.computed >= 3
    table = pd.read_csv(out / "points.csv")
    assert len(table) == res.listed < 1000 and table["point"].tolist() == list(range(len(table)))
    assert set(table["status"]) <= {"ok", "pending"} and (table["status"] == "ok").sum() == res.computed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["points"] == 10 ** 7 and summary["status"] == "interrupted"


def test_a_rerun_with_other_output_settings_recomputes_and_the_saved_scene_resumes_its_folder(tmp_path, client):
    path = _sweep_file(tmp_path, ONE_AXIS.format("3.0, 6.0"))
    tiny = {**TINY_BASE, "time.t_end": 0.05}
    out = tmp_path / "out"
    first = runtime.sweep(load_sweep(path, changes=tiny), client, out=out)
    assert first.computed == 2 and not list(out.glob("points/*/trajectory.csv"))
    csv_on = load_sweep(path, changes={**tiny, "output.point_csv": True})
    again = runtime.sweep(csv_on, client, out=out)
    assert again.status == "complete" and again.computed == 2 and again.done_before == 0
    folders = [d for d in (out / "points").iterdir() if not d.name.startswith(".")]
    assert sorted(d.name for d in folders) == sorted(p.id for p in csv_on.points)      # the old ones removed
    for d in folders:
        assert (d / "trajectory.csv").exists() and load_scene(d / "scene.toml").output.csv is True
    run = folders[0]                                   # a point's folder is a `rotplate run` result
    assert {"trajectory.npz", "timing.json", "summary.json"} <= {f.name for f in run.iterdir()}
    refused = _cli("sweep", str(path), "--out", str(run))
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1, refused.stderr
    assert f"--out {run} holds a result that is not a sweep's" in refused.stderr
    saved = load_sweep(out / "scene.toml")
    assert saved.point_csv is True and saved.out_dir == out.resolve()
    assert runtime.sweep(saved, client).computed == 0                                   # what matches is reused
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    p = _cli("sweep", str(out / "scene.toml"), "--quiet", cwd=elsewhere)            # resumes out/, no cluster
    assert p.returncode == 0 and "0 computed now, 2 done before" in p.stdout, p.stderr
    assert "starting a local Dask cluster" not in p.stderr and list(elsewhere.iterdir()) == []


def test_the_scheduler_killed_mid_sweep_ends_in_one_line_and_a_rerun_resumes(tmp_path, client):
    address_file = tmp_path / "address"
    code = ("import os, sys, time\nfrom distributed import LocalCluster\n"
            "c = LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address='127.0.0.1:0', host='127.0.0.1', "
            "silence_logs=50)\nopen(sys.argv[1] + '.tmp', 'w').write(c.scheduler_address)\n"
            "os.replace(sys.argv[1] + '.tmp', sys.argv[1])\ntime.sleep(600)\n")
    sched = subprocess.Popen([sys.executable, "-c", code, str(address_file)], start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    out = tmp_path / "out"
    try:
        deadline = time.time() + 60
        while not address_file.exists() and time.time() < deadline:
            time.sleep(0.05)
        path = _sweep_file(tmp_path, ONE_AXIS.format("1.0, 2.0, 3.0, 4.0, 5.0, 6.0"))
        proc = subprocess.Popen([sys.executable, "-m", "runtime", "sweep", str(path), "--out", str(out), "--quiet",
                                 "--scheduler", address_file.read_text(), "--set", "modes.Nx=2", "--set", "modes.Ny=2",
                                 "--set", "time.t_end=20.0"], cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        while not list(out.glob("points/[0-9a-f]*/summary.json")) and time.time() < deadline:
            time.sleep(0.02)
    finally:
        os.killpg(sched.pid, signal.SIGKILL)
        sched.wait(30)
    t0 = time.time()
    _, err = proc.communicate(timeout=60)
    assert time.time() - t0 < 15 and proc.returncode == 69 and "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 2 and lines[1].startswith("error: lost the connection to the Dask scheduler at tcp://")
    assert "run the sweep again to resume" in lines[1]
    saved = len(list(out.glob("points/[0-9a-f]*")))
    table = pd.read_csv(out / "points.csv")
    assert 1 <= saved < 6 and (table["status"] == "ok").sum() == saved
    assert json.loads((out / "summary.json").read_text())["status"] == "incomplete"
    res = runtime.sweep(load_sweep(out / "scene.toml"), client)          # resumes where it was written
    assert res.status == "complete" and res.done_before == saved and res.computed == 6 - saved


@pytest.mark.parametrize("axes,extra,needle", [
    ('[[sweep.axis]]\nfield = "motion.taux"\nvalues = [1.0]\n', "",
     "sweep.axis[0].values[0] = 1.0 is rejected by motion.taux: motion.taux is not a known key of [motion]"),
    ('[[sweep.axis]]\nfield = "hub.J_oh"\nvalues = [0.1, -0.2]\n', "",
     "sweep.axis[0].values[1] = -0.2 is rejected by hub.J_oh: hub.J_oh = -0.2 is out of range"),
    ('[[sweep.axis]]\nfield = "motion.tau0"\nvalues = []\n', "", "sweep.axis[0].values = [] is empty"),
    ('[[sweep.axis]]\nfield = "motion.tau0"\nrange = {start = 1.0, stop = 2.0, num = 2000}\n', "",
     "sweep.axis makes 2000 points, more than the limit of 1000"),
    (AXES, 'mode = "zip"', 'sweep.mode = "zip" is "zip" but the axes have 3, 2 values'),
    ('[[sweep.axis]]\nfield = "tau0"\nvalues = [1.0]\n', "", "sweep.axis[0].field = \"tau0\" is not a field"),
    ('[[sweep.axis]]\nfield = "motion.tau0"\nvalues = [1.0, 1.0]\n', "", "gives the same scene twice"),
])
def test_bad_sweep_is_one_line_exit_2_and_creates_nothing(tmp_path, axes, extra, needle):
    out = tmp_path / "never"
    p = _cli("sweep", str(_sweep_file(tmp_path, axes, extra=extra)), "--out", str(out))
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], lines
    assert not out.exists()


def test_a_sweep_result_prints_a_short_summary(tmp_path):
    """repr(SweepResult) is a few lines (name, status and counts, the axes by their ends,
    what was computed, the folder), never the points; the notebook form is the same,
    escaped."""
    sw = load_sweep(_sweep_file(tmp_path, '[[sweep.axis]]\nfield = "motion.tau0"\n'
                                          'range = {start = 1.0, stop = 2.0, num = 1200}\n'), max_points=1200)
    res = SW.SweepResult(sw, tmp_path / "out", status="incomplete", computed=1000, done_before=2, listed=1200,
                         counts={"ok": 1001, "diverged": 1, "pending": 198}, figures=["response.png"],
                         notes=["note: <one> & two"])
    text = repr(res)
    lines = text.splitlines()
    assert lines[0] == "<SweepResult s: incomplete - 1200 points: 1001 ok, 1 diverged, 198 pending"
    assert lines[1] == "  grid over motion.tau0 (1200 values: 1 .. 2)"
    assert lines[2] == "  1000 computed now, 2 done before"
    assert lines[3] == f"  {tmp_path / 'out'}: points.csv (1200 rows), points/, response.png"
    assert len(lines) == 5 and len(text) < 600 and text.endswith("two>")
    html = res._repr_html_()
    assert "&lt;one&gt; &amp; two" in html and "<one>" not in html and "1200 values: 1 .. 2" in html


def test_max_points_raises_the_limit_and_loading_a_sweep_as_a_scene_says_what_to_do(tmp_path):
    many = _sweep_file(tmp_path, '[[sweep.axis]]\nfield = "motion.tau0"\nrange = {start = 1.0, stop = 2.0, num = 1200}\n')
    assert len(load_sweep(many, max_points=1200).points) == 1200
    with pytest.raises(runtime.SceneError, match="is a sweep scene: run it with `rotplate sweep`"):
        load_scene(many)


# ---------------------------------------------------------------------------
# running


def test_results_equal_the_points_run_one_by_one(tmp_path, client):
    sw = load_sweep(_sweep_file(tmp_path, AXES), changes=TINY_BASE)
    res = runtime.sweep(sw, client, out=tmp_path / "out")
    assert res.status == "complete" and res.computed == 6
    table = pd.read_csv(tmp_path / "out" / "points.csv")
    assert list(table.columns[:4]) == ["motion.tau0", "model.order", "status", "message"]
    assert {"peak_tip_m", "t_peak_s", "t_stop_s", "rhs_evaluations", "steps", "wall_time_s",
            "power_balance"} <= set(table.columns)
    for p, (_, row) in zip(sw.points, table.iterrows()):
        alone = S.simulate(p.scene)
        assert row["peak_tip_m"] == alone.peak_tip[0] and row["rhs_evaluations"] == alone.nfev
        assert (row["t_peak_s"], row["t_stop_s"], row["steps"]) == (alone.peak_tip[1], alone.t_stop, alone.nstep)
        data = np.load(tmp_path / "out" / "points" / p.id / "trajectory.npz")
        np.testing.assert_array_equal(data["q"], alone.q)
        assert load_scene(tmp_path / "out" / "points" / p.id / "scene.toml") == p.scene
        # hoc points ran in the ensemble integrator (bit for bit the run above), zero's alone
        how = json.loads((tmp_path / "out" / "points" / p.id / "summary.json").read_text())["diagnostics"]["ensemble"]
        assert how == {"lanes": 4} if p.scene.order == "hoc" else ("block solve" in how["alone"]), how
    ds = res.to_xarray()
    assert ds["peak_tip_m"].dims == ("motion.tau0", "model.order")
    assert float(ds["peak_tip_m"].sel({"motion.tau0": 6.0, "model.order": "hoc"})) == \
        table.query("`motion.tau0` == 6.0 and `model.order` == 'hoc'")["peak_tip_m"].item()
    for name in [*ds.data_vars, *ds.coords]:              # units and long names on everything
        assert "units" in ds[name].attrs and ds[name].attrs["long_name"], name
    assert ds["peak_tip_m"].attrs["units"] == "m" and ds["t_stop_s"].attrs["units"] == "s"
    assert ds["motion.tau0"].attrs["units"] == "N m" and ds["rhs_evaluations"].attrs["units"] == "1"
    text = repr(res)
    assert text.startswith("<SweepResult s: complete - 6 points: 6 ok") and len(text.splitlines()) <= 6
    assert "grid over motion.tau0 (3 values: 3, 6, 12); model.order (2 values: zero, hoc)" in text
    assert "6 computed now, 0 done before" in text and str(tmp_path / "out") in text
    assert res.to_dataframe().shape[0] == 6
    again = runtime.sweep(sw, client, out=tmp_path / "out")        # nothing left to do
    assert again.computed == 0
    assert pd.read_csv(tmp_path / "out" / "points.csv").equals(table)


def test_diverged_points_are_results(tmp_path, client):
    axes = '[[sweep.axis]]\nfield = "model.order"\nvalues = ["foac", "hoc"]\n'
    sw = load_sweep(_sweep_file(tmp_path, axes, base="torque60_hoc.toml"),
                    changes={"modes.Nx": 2, "modes.Ny": 2, "time.t_end": 0.5, "output.plots": False})
    res = runtime.sweep(sw, client, out=tmp_path / "out")
    by = {r["model.order"]: r for r in res.rows}
    assert by["foac"]["status"] == "diverged" and by["hoc"]["status"] == "ok"
    assert res.status == "complete" and (tmp_path / "out" / "points" / by["foac"]["id"] / "trajectory.npz").exists()


def test_a_worker_that_dies_is_retried_once_then_the_point_is_failed(tmp_path, client):
    # the middle point must still be running when the worker is killed twice (the C fast path runs
    # 600 s of this 2x2 model within the killer's waits)
    axes = '[[sweep.axis]]\nfield = "time.t_end"\nvalues = [0.1, 60000.0, 0.2]\n'
    sw = load_sweep(_sweep_file(tmp_path, axes), changes={"modes.Nx": 2, "modes.Ny": 2, "output.plots": False})
    long_key = f"rotplate-points-{sw.points[1].id}-"      # a task of time points, here one each
    kills = []

    def killer():
        deadline = time.time() + 300
        while len(kills) < 2 and time.time() < deadline:
            where = [w for w, keys in client.processing().items() if any(str(k).startswith(long_key) for k in keys)]
            if where:
                pid = client.run(os.getpid, workers=where)[where[0]]
                time.sleep(1.0)
                os.kill(pid, signal.SIGKILL)
                kills.append(pid)
                time.sleep(3.0)
            time.sleep(0.2)

    t = threading.Thread(target=killer, daemon=True)
    t.start()
    res = runtime.sweep(sw, client, out=tmp_path / "out")
    t.join(10)
    assert len(kills) == 2
    status = [r["status"] for r in res.rows]
    assert status == ["ok", "failed", "ok"] and res.status == "incomplete"
    assert "worker died twice" in res.rows[1]["message"]
    assert not (tmp_path / "out" / "points" / sw.points[1].id).exists()
    client.wait_for_workers(2, timeout=60)


def test_resume_after_the_driver_is_killed(tmp_path):
    axes = '[[sweep.axis]]\nfield = "motion.tau0"\nvalues = [2.0, 3.0, 4.0, 5.0, 6.0, 7.0]\n'
    path = _sweep_file(tmp_path, axes)
    sets = ["--set", "modes.Nx=3", "--set", "modes.Ny=3", "--set", "time.t_end=2.0", "--set", "output.plots=false"]
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "sweep", str(path), *sets, "--out", str(out),
                             "--workers", "1", "--quiet"], cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline:
        done = [d for d in (out / "points").glob("*") if (d / "summary.json").exists()] if (out / "points").exists() else []
        if len(done) >= 2:
            break
        time.sleep(0.2)
    proc.kill()                                                   # kill -9 of the driver
    proc.communicate(timeout=60)
    saved = {d.name for d in (out / "points").iterdir() if not d.name.startswith(".")}
    assert 2 <= len(saved) < 6
    p = _cli("sweep", str(path), *sets, "--out", str(out), "--workers", "2", "--quiet")
    assert p.returncode == 0, p.stderr
    assert f"{6 - len(saved)} computed now, {len(saved)} done before" in p.stdout
    resumed = pd.read_csv(out / "points.csv")
    full = tmp_path / "full"
    assert _cli("sweep", str(path), *sets, "--out", str(full), "--workers", "2", "--quiet").returncode == 0
    straight = pd.read_csv(full / "points.csv")
    assert resumed.drop(columns="wall_time_s").equals(straight.drop(columns="wall_time_s"))
    assert (resumed["status"] == "ok").all()


def test_sweep_on_a_scheduler_and_worker_started_as_processes(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    dask = str(Path(sys.executable).with_name("dask"))
    sched_file = tmp_path / "scheduler.json"
    sched = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                              "--scheduler-file", str(sched_file)], env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    worker = None
    try:
        deadline = time.time() + 60
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = subprocess.Popen([dask, "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                                   "--nworkers", "2", "--no-dashboard"], env=env, cwd=tmp_path,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        path = _sweep_file(tmp_path, AXES)
        sets = ["--set", "modes.Nx=2", "--set", "modes.Ny=2", "--set", "time.t_end=0.2"]
        p = _cli("sweep", str(path), *sets, "--scheduler", address, "--out", str(tmp_path / "out"), "--quiet")
        assert p.returncode == 0, p.stderr
        table = pd.read_csv(tmp_path / "out" / "points.csv")
        assert len(table) == 6 and (table["status"] == "ok").all()
        bad = _cli("sweep", str(path), "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "x"))
        assert bad.returncode == 2 and "--scheduler tcp://127.0.0.1:1: cannot connect" in bad.stderr
    finally:
        for proc in (worker, sched):
            if proc is not None:
                proc.terminate()
                proc.wait(30)


# ---------------------------------------------------------------------------
# pictures and modal sweeps


def test_a_modal_sweep_over_spin_gives_the_modal_frequencies_and_a_campbell_diagram(tmp_path, client):
    sw = load_sweep(ROOT / "scenes" / "sweep_campbell.toml",
                    changes={"sweep.axis": [{"field": "modal.Omega", "values": [0.0, 50.0, 100.0]}],
                             "modes.Nx": 3, "modes.Ny": 4})
    res = runtime.sweep(sw, client, out=tmp_path / "out")
    assert res.status == "complete" and (tmp_path / "out" / "campbell.png").exists()
    crossings = (tmp_path / "out" / "campbell_crossings.csv").read_text()
    assert crossings.startswith("speed_rpm,nu_Hz,mode,family,engine_order\n")
    table = pd.read_csv(tmp_path / "out" / "points.csv")
    alone = runtime.modal(sw.points[1].scene)                         # the same point, run alone
    assert sw.points[1].scene.modal.Omega == (50.0,)
    nu = alone.dimensional(alone.omega_sorted[0]) / (2 * np.pi)
    np.testing.assert_allclose(table.loc[1, [f"nu_{k}_Hz" for k in range(1, 9)]].to_numpy(float), nu, rtol=1e-12)
    ds = res.to_xarray()
    assert ds["nu_1_Hz"].attrs["units"] == "Hz" and ds["modal.Omega"].attrs["units"] == "rad/s"
    assert table["modal.Omega"].tolist() == [0.0, 50.0, 100.0]


def test_a_modal_sweep_over_the_hub_ratio_gives_a_veering_map(tmp_path, client):
    sw = load_sweep(_sweep_file(tmp_path, '[[sweep.axis]]\nfield = "modal.delta"\nvalues = [0.0, 2.0]\n',
                                base="fig6_veering.toml", name="v"),
                    changes={"modal.gamma_range": [0.0, 16.0, 81], "output.plots": True})
    res = runtime.sweep(sw, client, out=tmp_path / "out")
    assert res.status == "complete" and (tmp_path / "out" / "veering_map.png").exists()
    for p, row in zip(sw.points, res.rows):
        alone = runtime.modal(p.scene)
        assert row["events"] == len(alone.events) and row["n_spins"] == 81
        for e in alone.events:
            assert f"{e.modes[0]}-{e.modes[1]} {e.kind}" in row["event_list"]
    assert res.rows[1]["events"] >= 3                 # delta = 2: the paper's Fig. 6 events


@pytest.mark.parametrize("name", ["sweep_validity_map", "sweep_campbell", "sweep_kane_divergence"])
def test_shipped_sweeps_load_and_round_trip(name, tmp_path):
    from runtime.scene.sweep import sweep_from_dict
    sw = load_sweep(ROOT / "scenes" / f"{name}.toml")
    assert sw.name == name and len(sw.points) > 10
    (tmp_path / "s.toml").write_text(sw.to_toml())
    again = load_sweep(tmp_path / "s.toml")                    # self-contained: the base is inline
    assert again == sw and [p.id for p in again.points] == [p.id for p in sw.points]
    assert sweep_from_dict(sw.to_dict()) == sw
