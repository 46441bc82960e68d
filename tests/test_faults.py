"""Nothing is lost when the world around a run goes wrong: every fault class
through the real command line, with real signals to real child processes.

Full disks and read-only folders are real tmpfs mounts where this process may
mount (root in a container); elsewhere the same cases run with a
fault-injecting write (an ``ENOSPC`` raised by the writer, installed through
``sitecustomize`` in the child) or, for read-only, permission bits."""
from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]

#: a run of a few milliseconds; no figures (drawing them is most of a tiny run's time) except
#: where a test needs the whole file set
TINY = ["--set", "modes.Nx=2", "--set", "modes.Ny=2", "--set", "time.t_end=0.05", "--set", "output.plots=false",
        "--quiet"]
PLOTS = ["--set", "output.plots=true"]
#: an effect set that is no model order: its kernel is rendered and compiled on first use
CUSTOM = ('model.effects=["hub_inertia", "rigid_body_inertia", "deflection_inertia", "rigid_elastic_coupling", '
          '"bending_stiffness", "centrifugal_stiffening"]')

INJECT = '''
import os, time, errno
_slow = float(os.environ.get("ROTPLATE_TEST_SLOW_WRITE", "0") or 0)
_full = os.environ.get("ROTPLATE_TEST_ENOSPC")
_obs = float(os.environ.get("ROTPLATE_TEST_SLOW_OBSERVABLES", "0") or 0)
if _slow or _full:
    import runtime.io.outdir as _o
    _orig = _o.ResultDir.write_bytes
    def _write(self, name, data, _orig=_orig):
        if _slow:
            print(f"writing {name}", flush=True)
            time.sleep(_slow)
        if _full and len(data) > int(_full):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.staging / name))
        return _orig(self, name, data)
    _o.ResultDir.write_bytes = _write
_cache_full = os.environ.get("ROTPLATE_TEST_ENOSPC_UNDER")
if _cache_full:
    import pathlib
    _wt = pathlib.Path.write_text
    def _write_text(self, *a, _wt=_wt, **k):
        if str(self).startswith(_cache_full):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))
        return _wt(self, *a, **k)
    pathlib.Path.write_text = _write_text
if _obs:
    import runtime.native.kernels as _m
    _se = _m.Model.strain_energy
    def _strain(self, q, _se=_se):
        time.sleep(_obs)
        return _se(self, q)
    _m.Model.strain_energy = _strain
'''


@pytest.fixture(scope="module")
def inject(tmp_path_factory):
    d = tmp_path_factory.mktemp("inject")
    (d / "sitecustomize.py").write_text(INJECT)
    return d


def _env(inject=None, **extra):
    path = [str(ROOT)] + ([str(inject)] if inject else [])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path), **{k: str(v) for k, v in extra.items()})
    return env


def _cli(*args, cwd=ROOT, inject=None, env=None, timeout=300, **extra):
    env = env or _env(inject, **extra)
    return subprocess.run([sys.executable, "-m", "runtime", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _start(*args, inject=None, **extra):
    return subprocess.Popen([sys.executable, "-m", "runtime", *args], cwd=ROOT, env=_env(inject, **extra),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _one_line_exit(p, code, *needles):
    assert p.returncode == code, (p.returncode, p.stdout, p.stderr)
    assert "Traceback" not in p.stderr, p.stderr
    lines = [ln for ln in p.stderr.strip().splitlines() if not ln.startswith("rotplate: compiling")]
    assert len(lines) == 1, p.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def _strict(path: Path):
    """Strict JSON: NaN/Infinity are not JSON."""
    def no(x):
        raise ValueError(f"{path.name} holds {x}")
    return json.loads(path.read_text(), parse_constant=no)


def _consistent(out: Path, tau0: float | None = None):
    """One run's files: scene, summary and trajectory agree."""
    from runtime.scene.scene import load_scene
    sc = load_scene(out / "scene.toml")
    s = _strict(out / "summary.json")
    data = np.load(out / "trajectory.npz")
    assert s["parameters"] == sc.to_dict()
    assert float(data["t"][-1]) == s["t_stop"] and s["rhs_evaluations"] > 0
    if tau0 is not None:
        assert sc.motion.tau0 == tau0
    t = data["t"]
    tau_model = np.where(t <= sc.motion.T, sc.motion.tau0 * np.sin(2 * np.pi * t / sc.motion.T), 0.0)
    np.testing.assert_allclose(data["tau"], tau_model, rtol=0, atol=1e-12 * sc.motion.tau0)
    if (out / "trajectory.csv").exists():
        import pandas as pd
        np.testing.assert_array_equal(pd.read_csv(out / "trajectory.csv")["tip_m"].to_numpy(), data["tip"])
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def _no_staging(parent: Path):
    return not [p for p in parent.iterdir() if ".tmp-" in p.name or ".old-" in p.name]


# ---------------------------------------------------------------------------
# mounts


def _can_mount() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0 and subprocess.run(
        ["which", "mount"], capture_output=True).returncode == 0


@pytest.fixture
def tmpfs(tmp_path):
    """``make(size, ro=False) -> Path``: a real tmpfs mount, or None where mounting is not allowed."""
    mounts = []

    def make(size: str, ro: bool = False, fill=None):
        d = tmp_path / f"mnt{len(mounts)}"
        d.mkdir()
        if not _can_mount() or subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)],
                                              capture_output=True).returncode != 0:
            return None
        mounts.append(d)
        if fill:
            fill(d)
        if ro:
            subprocess.run(["mount", "-o", "remount,ro", str(d)], check=True)
        return d
    yield make
    for d in reversed(mounts):
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def _read_only_dir(tmpfs, tmp_path, fill=None) -> Path:
    d = tmpfs("1m", ro=True, fill=fill)
    if d is not None:
        return d
    if os.geteuid() == 0:
        pytest.skip("root without mount rights: permission bits do not bind root and no read-only "
                    "file system can be mounted here")
    d = tmp_path / "ro"
    d.mkdir()
    if fill:
        fill(d)
    d.chmod(stat.S_IRUSR | stat.S_IXUSR)
    return d


# ---------------------------------------------------------------------------
# 1. checked before the work: one line, exit 2, nothing created


@pytest.mark.parametrize("case", ["file", "under-file", "too-long", "nul", "dangling-link", "foreign"])
def test_bad_out_is_refused_before_any_work(tmp_path, case):
    f = tmp_path / "afile"
    f.write_text("x")
    args = {"file": ["--out", str(f)],
            "under-file": ["--out", str(f / "sub")],
            "too-long": ["--out", str(tmp_path / ("d" * 200) / ("e" * 200)) * 12],
            "nul": ["--set", 'output.dir="a\\u0000b"'],
            "dangling-link": ["--out", str(tmp_path / "link")],
            "foreign": ["--out", str(tmp_path / "mine")]}[case]
    if case == "dangling-link":
        (tmp_path / "link").symlink_to(tmp_path / "nowhere")
    if case == "foreign":
        (tmp_path / "mine").mkdir()
        (tmp_path / "mine" / "thesis.tex").write_text("precious")
    before = sorted(p.name for p in tmp_path.iterdir())
    t0 = time.perf_counter()
    p = _cli("run", "scenes/torque5_hoc.toml", *TINY, *args)
    needle = {"file": "exists and is not a directory", "under-file": "is a file, not a directory",
              "too-long": "more than the system's limit", "nul": "NUL character",
              "dangling-link": "which does not exist", "foreign": "that rotplate did not write"}[case]
    _one_line_exit(p, 2, needle)
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert "compiling" not in p.stderr and time.perf_counter() - t0 < 30
    if case == "foreign":
        assert (tmp_path / "mine" / "thesis.tex").read_text() == "precious"


def test_read_only_out_is_refused_before_any_work(tmpfs, tmp_path):
    ro = _read_only_dir(tmpfs, tmp_path)
    p = _cli("run", "scenes/torque5_hoc.toml", *TINY, "--out", str(ro / "res"))
    _one_line_exit(p, 2, "not writable")


def test_cost_checks_out_and_tolerance_before_the_ladder(tmp_path):
    f = tmp_path / "afile"
    f.write_text("x")
    p = _cli("cost", "scenes/torque5_hoc.toml", "--quick", "--out", str(f))
    _one_line_exit(p, 2, "--out", "exists and is not a directory")
    for bad in ("nan", "-1", "2", "abc"):
        p = _cli("cost", "scenes/torque5_hoc.toml", "--quick", "--tolerance", bad, "--out", str(tmp_path / "c"))
        _one_line_exit(p, 2, "--tolerance")
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("assignment,needle", [
    ("plate.E=" + "1" * 400, "plate.E = <an integer of 400 digits> is out of range"),
    ("plate.E=" + "1" * 5000, "plate.E cannot be read: Exceeds the limit"),
    ("motion.q0=" + "[" * 400 + "]" * 400, "motion.q0"),
    ("integrator.max_step=1e-300", "integrator.max_step = 1e-300 is below the smallest step"),
    ("integrator.max_step=1e-9", "more than the step budget"),
])
def test_extreme_values_are_clear_errors(tmp_path, assignment, needle):
    p = _cli("run", "scenes/torque5_hoc.toml", *TINY, "--set", assignment, "--out", str(tmp_path / "x"))
    _one_line_exit(p, 2, needle)
    assert not (tmp_path / "x").exists()


def test_extreme_values_in_a_scene_file_are_clear_errors(tmp_path):
    text = (ROOT / "scenes" / "torque5_hoc.toml").read_text()
    for old, new, needle in (("E   = 70e9", "E   = " + "7" * 5000, "invalid TOML"),
                             ("E   = 70e9", "E   = " + "7" * 400, "plate.E = <an integer of 400 digits>"),
                             ("tau0   = 5.0", "tau0 = " + "[" * 2000 + "]" * 2000, "invalid TOML")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text.replace(old, new))
        _one_line_exit(_cli("run", str(bad), "--out", str(tmp_path / "x")), 2, needle)
    assert not (tmp_path / "x").exists()


def test_extreme_modal_spin_is_a_clear_error(tmp_path):
    p = _cli("modes", "scenes/table1_modal.toml", "--set", "modal.gamma=[0.0, 1e200]", "--out", str(tmp_path / "m"))
    _one_line_exit(p, 2, "modal.gamma[1] = 1e+200 is out of range", "1e+06")
    p = _cli("modes", "scenes/table1_modal.toml", "--set", "modal.gamma=[0.0, 1e6]", "--out", str(tmp_path / "m"))
    assert p.returncode == 0, p.stderr                # the largest accepted spin runs to a result


# ---------------------------------------------------------------------------
# 2. one consistent run per folder


def test_rerun_leaves_no_stale_file_of_an_earlier_run(tmp_path):
    out = tmp_path / "r"
    assert _cli("run", "scenes/torque5_hoc.toml", *TINY, "--out", str(out)).returncode == 0
    assert (out / "trajectory.csv").exists()
    p = _cli("run", "scenes/torque5_hoc.toml", *TINY, "--set", "output.csv=false", "--set", "output.plots=false",
             "--set", "motion.tau0=6.0", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["scene.toml", "summary.json", "timing.json", "trajectory.npz"]
    _consistent(out, tau0=6.0)
    assert _no_staging(tmp_path)


def test_full_disk_keeps_the_previous_result(tmpfs, tmp_path, inject):
    disk = tmpfs("700k")
    out = (disk or tmp_path) / "r"
    small = ["--set", "time.n_out=11", "--set", "output.plots=false"]
    assert _cli("run", "scenes/torque5_hoc.toml", *TINY, *small, "--out", str(out)).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    big = ["--set", "time.n_out=40001", "--set", "motion.tau0=7.0"]
    extra = {} if disk else {"ROTPLATE_TEST_ENOSPC": 100_000}
    p = _cli("run", "scenes/torque5_hoc.toml", *TINY, *big, "--out", str(out), inject=inject, **extra)
    line = _one_line_exit(p, 74, "No space left on device", "the previous result there is unchanged")
    assert str(out) in line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert _no_staging(out.parent)


def test_killed_writer_leaves_the_old_result_and_its_staging_is_cleaned(tmp_path, inject):
    out = tmp_path / "r"
    assert _cli("run", "scenes/torque5_hoc.toml", *TINY, "--out", str(out)).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    proc = _start("run", "scenes/torque5_hoc.toml", *TINY, "--set", "motion.tau0=9.0", "--out", str(out),
                  inject=inject, ROTPLATE_TEST_SLOW_WRITE=0.5)
    for line in proc.stdout:
        if line.startswith("writing summary.json"):
            break
    time.sleep(0.2)
    proc.kill()                                           # kill -9 in the middle of writing
    proc.wait(30)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not _no_staging(tmp_path)                      # a hidden staging folder was left ...
    assert _cli("run", "scenes/torque5_hoc.toml", *TINY, "--set", "motion.tau0=8.0", "--out", str(out)).returncode == 0
    assert _no_staging(tmp_path)                          # ... and the next writer removed it
    _consistent(out, tau0=8.0)


def test_concurrent_runs_into_one_folder_never_interleave(tmp_path, inject):
    out = tmp_path / "r"
    procs = [_start("run", "scenes/torque5_hoc.toml", *TINY, "--set", f"motion.tau0={tau}", "--out", str(out),
                    inject=inject, ROTPLATE_TEST_SLOW_WRITE=0.05) for tau in (3.0, 4.0, 5.0)]
    for pr in procs:
        pr.communicate(timeout=120)
        assert pr.returncode == 0
    from runtime.scene.scene import load_scene
    tau0 = load_scene(out / "scene.toml").motion.tau0
    assert tau0 in (3.0, 4.0, 5.0)
    _consistent(out, tau0=tau0)
    assert _no_staging(tmp_path)


def test_a_stuck_lock_holder_is_reported_and_the_result_kept(tmp_path):
    out = tmp_path / "r"
    holder = subprocess.Popen([sys.executable, "-c", "import fcntl, sys, time; f = open(sys.argv[1], 'w'); "
                               "fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(120)",
                               str(tmp_path / ".r.lock")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        p = _cli("run", "scenes/torque5_hoc.toml", *TINY, "--out", str(out), ROTPLATE_LOCK_TIMEOUT=1)
        line = _one_line_exit(p, 75, f"process {holder.pid} has held the lock", "this result is kept in")
        kept = Path(line.rsplit("kept in ", 1)[1])
        assert kept.parent == tmp_path and kept.name.startswith("r.")
        _consistent(kept)
        assert not out.exists()
    finally:
        holder.kill()


@pytest.mark.parametrize("umask,file_mode,dir_mode", [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700)])
def test_result_files_honour_the_umask(tmp_path, umask, file_mode, dir_mode):
    out = tmp_path / "r"
    p = subprocess.run([sys.executable, "-c", f"import os, sys, runtime.__main__ as m; os.umask({umask}); "
                        "sys.exit(m.main(sys.argv[1:]))", "run", "scenes/torque5_hoc.toml", *TINY, "--out", str(out)],
                       cwd=ROOT, env=_env(), capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert stat.S_IMODE(out.stat().st_mode) == dir_mode
    assert {stat.S_IMODE(f.stat().st_mode) for f in out.iterdir()} == {file_mode}


# ---------------------------------------------------------------------------
# 3. signals at every stage


def _long_scene(tmp_path, method="dop853") -> Path:
    text = (ROOT / "scenes" / "torque60_hoc.toml").read_text().replace("t_end = 6.0", "t_end = 600.0")
    path = tmp_path / "long.toml"
    path.write_text(text.replace('method = "dop853"', f'method = "{method}"'))
    return path


@pytest.mark.parametrize("sig,method", [(signal.SIGINT, "radau"), (signal.SIGTERM, "dop853"),
                                        (signal.SIGHUP, "dopri5")])
def test_signal_during_integration_keeps_the_trajectory(tmp_path, sig, method):
    out = tmp_path / "long"
    proc = _start("run", str(_long_scene(tmp_path, method)), "--out", str(out), "--quiet")
    time.sleep(6.0)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig and "Traceback" not in stderr, stderr
    s = _strict(out / "summary.json")
    assert s["status"] == "interrupted" and signal.Signals(sig).name in s["message"]
    t_stop = s["t_stop"]
    assert 0.0 < t_stop < 600.0 and f"t = {t_stop:.6g} s" in s["message"]
    _consistent(out)


def test_signal_while_computing_the_energies_keeps_what_was_done(tmp_path, inject):
    out = tmp_path / "r"
    proc = _start("run", "scenes/torque5_hoc.toml", *TINY, "--set", "time.n_out=4001", "--out", str(out),
                  inject=inject, ROTPLATE_TEST_SLOW_OBSERVABLES=0.002)
    time.sleep(4.0)                                       # integration takes ~1 s, the energies ~8 s
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "Traceback" not in stderr, stderr
    s = _strict(out / "summary.json")
    assert s["status"] == "interrupted" and "while computing the energies" in s["message"]
    assert 0.0 < s["t_stop"] < 0.05
    _consistent(out)


def test_signal_while_writing_completes_the_set(tmp_path, inject):
    out = tmp_path / "r"
    proc = _start("run", "scenes/torque5_hoc.toml", *TINY, *PLOTS, "--out", str(out), inject=inject,
                  ROTPLATE_TEST_SLOW_WRITE=0.3)
    for line in proc.stdout:
        if line.startswith("writing summary.json"):
            break
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr
    assert "while writing the results (the set was completed first)" in stderr
    assert _strict(out / "summary.json")["status"] == "ok"
    assert {p.name for p in out.iterdir()} == {"scene.toml", "summary.json", "timing.json", "trajectory.npz",
                                              "trajectory.csv", "tip.png", "energy.png"}
    _consistent(out)


def test_signal_while_compiling_a_kernel_is_one_line(tmp_path):
    cache = tmp_path / "fresh-cache"
    out = tmp_path / "r"
    args = ["run", "scenes/torque5_foac.toml", *TINY, "--set", CUSTOM, "--out", str(out)]
    proc = _start(*args, ROTPLATE_CACHE=cache)
    for line in proc.stderr:
        if "compiling kernel" in line:
            break
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143 and "Traceback" not in stderr, stderr
    assert "stopped by SIGTERM before any result was computed" in stderr
    assert not out.exists()
    assert not list(cache.glob(".build-*")) and not list(cache.glob("*.so"))
    p = _cli(*args, ROTPLATE_CACHE=cache)                      # and the next run builds it
    assert p.returncode == 0, p.stderr


# ---------------------------------------------------------------------------
# 4. the kernel cache from any path, garbage in it, unusable


def test_relative_and_empty_cache_settings_work(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    scene = str(ROOT / "scenes" / "torque5_foac.toml")
    p = _cli("run", scene, *TINY, "--out", "r1", cwd=work, ROTPLATE_CACHE="kc")
    assert p.returncode == 0, p.stderr
    assert list((work / "kc").glob("_rotplate_*.so"))
    env = _env(ROTPLATE_CACHE="", XDG_CACHE_HOME=str(tmp_path / "xdg"))
    p = _cli("run", scene, *TINY, "--out", "r2", cwd=work, env=env)
    assert p.returncode == 0, p.stderr
    assert list((tmp_path / "xdg" / "rotplate").glob("_rotplate_*.so"))
    info = _cli("cache", "info", env=env)
    assert str(tmp_path / "xdg" / "rotplate") in info.stdout and "usable" in info.stdout
    cleared = _cli("cache", "clear", env=env)
    assert cleared.returncode == 0 and not list((tmp_path / "xdg" / "rotplate").glob("_rotplate_*"))


@pytest.mark.parametrize("case", ["file", "under-file", "read-only"])
def test_unusable_cache_warns_and_runs_on_a_private_one(tmp_path, tmpfs, case):
    f = tmp_path / "afile"
    f.write_text("x")
    cache = {"file": f, "under-file": f / "cache"}.get(case)
    if case == "read-only":
        cache = _read_only_dir(tmpfs, tmp_path) / "cache"
    p = _cli("run", "scenes/torque5_foac.toml", *TINY, "--out", str(tmp_path / "r"), ROTPLATE_CACHE=cache)
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    warn = [ln for ln in p.stderr.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and "is unusable" in warn[0] and "private temporary cache" in warn[0]
    assert _strict(tmp_path / "r" / "summary.json")["status"] == "ok"


def test_cache_on_a_full_disk_is_one_line_exit_1(tmpfs, tmp_path, inject):
    disk = tmpfs("64k")                          # the kernel sources alone are larger
    cache = (disk or tmp_path) / "c"
    extra = {} if disk else {"ROTPLATE_TEST_ENOSPC_UNDER": cache}
    p = _cli("run", "scenes/torque5_foac.toml", *TINY, "--set", CUSTOM, "--out", str(tmp_path / "r"),
             ROTPLATE_CACHE=cache, inject=inject, **extra)
    _one_line_exit(p, 1, "No space left on device", str(cache))
    assert not (tmp_path / "r").exists() and not list(cache.glob(".build-*"))


def test_garbage_module_with_a_matching_stamp_is_rebuilt(tmp_path):
    cache = tmp_path / "c"
    args = ["run", "scenes/torque5_foac.toml", *TINY, "--out", str(tmp_path / "r")]
    assert _cli(*args, ROTPLATE_CACHE=cache).returncode == 0
    import hashlib
    lib = next(cache.glob("_rotplate_plate_foac_free_*.so"))
    lib.write_bytes(b"not an ELF file at all")
    stamp = lib.with_name(lib.name.split(".")[0] + ".json")
    stamp.write_text(json.dumps({"module": lib.name.split(".")[0],
                                 "sha256": hashlib.sha256(lib.read_bytes()).hexdigest()}))
    p = _cli(*args, ROTPLATE_CACHE=cache)
    assert p.returncode == 0 and "compiling kernel" in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert lib.read_bytes()[:4] == b"\x7fELF"


# ---------------------------------------------------------------------------
# 5. every accepted value runs to a result; 6. words that mean what they say


def test_free_hub_at_rest_is_strict_json_and_quiet(tmp_path):
    out = tmp_path / "r"
    p = _cli("run", "scenes/torque5_hoc.toml", *TINY, "--set", "motion.type=free", "--set", "motion.tau0=",
             "--set", "motion.T=", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "Warning" not in p.stderr and "RuntimeWarning" not in p.stderr
    s = _strict(out / "summary.json")
    assert s["checks"]["energy_drift"]["value"] == 0.0 and s["checks"]["momentum_drift"]["value"] == 0.0
    for name in ("summary.json", "timing.json"):
        _strict(out / name)


@pytest.mark.parametrize("method", ["radau", "bdf", "scipy-rk45", "dop853"])
def test_step_budget_stops_every_method_with_the_number(tmp_path, method):
    out = tmp_path / "r"
    p = _cli("run", "scenes/torque5_hoc.toml", *TINY, "--set", f"integrator.method={method}",
             "--set", "integrator.max_steps=20", "--out", str(out), timeout=120)
    assert p.returncode == 0, p.stderr
    s = _strict(out / "summary.json")
    assert s["status"] == "stopped" and "step budget of 20" in s["message"] and "integrator.max_steps" in s["message"]
    assert "diverged" not in p.stdout and s["steps"] <= 20


def test_wall_time_budget_stops_a_long_run(tmp_path):
    out = tmp_path / "r"
    t0 = time.perf_counter()
    p = _cli("run", str(_long_scene(tmp_path, "radau")), "--set", "integrator.max_wall_time=2", "--out", str(out),
             "--quiet", timeout=120)
    assert p.returncode == 0, p.stderr
    s = _strict(out / "summary.json")
    assert s["status"] == "stopped" and "wall-time budget of 2 s" in s["message"]
    assert time.perf_counter() - t0 < 60


def test_a_very_short_run_is_ok_not_diverged(tmp_path):
    out = tmp_path / "r"
    p = _cli("run", "scenes/torque5_hoc.toml", *TINY, "--set", "time.t_end=1e-15", "--out", str(out))
    assert p.returncode == 0, p.stderr
    s = _strict(out / "summary.json")
    assert s["status"] == "ok" and s["t_stop"] == 1e-15


def test_strict_json_in_modal_and_cost_results(tmp_path):
    p = _cli("modes", "scenes/table1_modal.toml", "--out", str(tmp_path / "m"))
    assert p.returncode == 0, p.stderr
    for name in ("summary.json", "events.json"):
        _strict(tmp_path / "m" / name)


def test_cache_clear_leaves_live_builds_alone(tmp_path):
    """A build in progress elsewhere (a held kernel lock, a build folder of a live process)
    keeps its files through ``rotplate cache clear``; everything else of rotplate's goes,
    and a user's own file in the folder stays."""
    cache = tmp_path / "kc"
    cache.mkdir()
    for key in ("_rotplate_busy", "_rotplate_idle"):
        (cache / f"{key}.so").write_bytes(b"\0" * 1000)
        (cache / f"{key}.stamp").write_text("x")
    (cache / "notes.txt").write_text("mine")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from runtime.io.locks import locked\n"
         f"with locked({str(cache / '_rotplate_busy.lock')!r}, 5):\n"
         "    print('held', flush=True); time.sleep(60)"],
        cwd=ROOT, env=_env(), stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        (cache / f".build-{holder.pid}-abc").mkdir()          # a live process's build folder
        (cache / ".build-999999999-abc").mkdir()                # a dead one's
        p = _cli("cache", "clear", ROTPLATE_CACHE=cache)
        assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
        assert "kept 4 entries that a running build is using" in p.stdout, p.stdout
        left = sorted(x.name for x in cache.iterdir())
        assert left == [f".build-{holder.pid}-abc", "_rotplate_busy.lock", "_rotplate_busy.so",
                        "_rotplate_busy.stamp", "notes.txt"], left
    finally:
        holder.kill()
        holder.wait()
    p = _cli("cache", "clear", ROTPLATE_CACHE=cache)         # the build has ended: now it goes too
    assert p.returncode == 0 and sorted(x.name for x in cache.iterdir()) == ["notes.txt"], p.stdout
