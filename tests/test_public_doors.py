"""Every public door checks what comes through it, as a scene file would be checked.

* the parts (``runtime.Plate``, ``Beam``, ``Hub``, ``Tip``, ``Damping``) refuse when
  they are made what the scene files' sections refuse, with the same one-line
  message; ``runtime.build_model`` has the scenes' mode limit; ``runtime.modal`` and
  ``runtime.simulate`` check a scene again (one edited with ``dataclasses.replace``);
* results too large for any machine are refused before any work, naming the
  fields that size them; the estimates bound what the work really takes;
* a scene path that is no scene file (a device, a huge file, a loop of links,
  a directory, a socket) is one line and exit 2 through the command line;
* one compiled model serves several threads at once, bit for bit as one at a time.
"""
from __future__ import annotations

import dataclasses
import math
import os
import socket
import subprocess
import sys
import threading
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.model.configuration import MAX_MODES, Configuration

ROOT = Path(__file__).resolve().parents[1]
PLATE = dict(a=1.0, b=0.5, h=0.0025, rho=3000.0, E=70e9, mu=0.3)


def _cli(*args, cwd=ROOT, timeout=120):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "runtime", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def _one_line_exit_2(p, *needles) -> str:
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    assert "Traceback" not in p.stderr and "compiling" not in p.stderr, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def _after_source(err: Exception) -> str:
    """The message without the source it names (``runtime.Plate: `` or ``<dict>: ``)."""
    return str(err).split(": ", 1)[1]


# ---------------------------------------------------------------------------
# the parts, build_model, modal, simulate

#: part, its scene (whose section the value goes into), field, a value scene files refuse
PART_CASES = [
    ("Plate", "torque5_hoc", "a", float("nan")),
    ("Plate", "torque5_hoc", "h", -0.001),
    ("Plate", "torque5_hoc", "rho", -1.0),
    ("Plate", "torque5_hoc", "mu", 0.7),
    ("Plate", "torque5_hoc", "E", float("inf")),
    ("Plate", "torque5_hoc", "b", "0.5"),
    ("Beam", "beam_kane_hoc", "EI", 0.0),
    ("Beam", "beam_kane_hoc", "L", 10 ** 400),
    ("Hub", "torque5_hoc", "R", -0.1),
    ("Hub", "torque5_hoc", "J_oh", float("nan")),
    ("Hub", "torque5_hoc", "setting_angle", 400.0),
    ("Tip", "torque5_tip_damped_hoc", "mass", 0.0),
    ("Tip", "torque5_tip_damped_hoc", "inertia", -1.0),
    ("Damping", "torque5_tip_damped_hoc", "stiffness_proportional", -1e-3),
    ("Damping", "torque5_tip_damped_hoc", "mass_proportional", True),
]


@pytest.mark.parametrize("part,example,key,bad", PART_CASES, ids=[f"{c[0]}.{c[2]}" for c in PART_CASES])
def test_parts_refuse_what_the_scene_files_refuse(part, example, key, bad):
    """Made through the API, a part refuses a value its scene section refuses, with the
    same line (field, value, accepted range); only the source differs."""
    d = runtime.load_scene(example=example).to_dict()
    section = part.lower()
    d[section][key] = bad
    with pytest.raises(runtime.SceneError) as from_file:
        runtime.scene_from_dict(d)
    good = {k: v for k, v in d[section].items() if k != key}
    with pytest.raises(runtime.SceneError) as from_api:
        getattr(runtime, part)(**good, **{key: bad})
    assert from_api.value.field == f"{section}.{key}" and str(from_api.value).startswith(f"runtime.{part}: ")
    assert _after_source(from_api.value) == _after_source(from_file.value)


def test_parts_keep_good_values_as_floats():
    """Integers and NumPy numbers are numbers too; a part holds floats, equal to the scene's."""
    plate = runtime.Plate(**{**PLATE, "a": 1, "rho": np.float32(3000.0), "E": np.int64(70_000_000_000)})
    assert all(type(getattr(plate, k)) is float for k in PLATE)
    assert plate == runtime.load_scene(example="torque5_hoc").plate
    assert runtime.Hub(setting_angle=90).setting_angle == 90.0
    with pytest.raises(TypeError, match="body must be a runtime.Plate or runtime.Beam, got dict"):
        Configuration(PLATE)
    with pytest.raises(TypeError, match="tip must be a runtime.Tip or None, got Damping"):
        Configuration(plate, runtime.Hub(), runtime.Damping())


def test_build_model_has_the_scene_mode_limit():
    """40 x 40 modes: refused at once with the [modes] section's line, not minutes of setup."""
    from runtime.scene.sections import MAX_MODES as SCENE_MAX_MODES
    assert MAX_MODES == SCENE_MAX_MODES
    config = Configuration(runtime.Plate(**PLATE))
    d = runtime.load_scene(example="torque5_hoc").to_dict()
    d["modes"]["Nx"] = 40
    with pytest.raises(runtime.SceneError) as from_file:
        runtime.scene_from_dict(d)
    t0 = time.perf_counter()
    with pytest.raises(runtime.SceneError) as from_api:
        runtime.build_model(config, Nx=40, Ny=40)
    assert time.perf_counter() - t0 < 1.0
    assert _after_source(from_api.value) == _after_source(from_file.value)
    assert "modes.Nx = 40 is out of range" in str(from_api.value) and f"1..{MAX_MODES}" in str(from_api.value)
    with pytest.raises(runtime.SceneError, match=r"modes.Ny = 0 is out of range"):
        runtime.Model(config, 2, 0, config.resolve("zero").effects, "free")
    with pytest.raises(runtime.SceneError, match=r"modes.Nx = 2.0 has the wrong type.*write 2, not 2.0"):
        runtime.build_model(config, 2.0, 2)
    beam = Configuration(runtime.Beam(L=1.0, rhoA=1.0, EI=1.0))
    with pytest.raises(runtime.SceneError, match=r"modes.Ny = 2 is not allowed with a \[beam\]"):
        runtime.build_model(beam, 3, 2)
    with pytest.raises(ValueError, match="'bending_stifness' is not a known effect; did you mean 'bending_stiffness'"):
        runtime.build_model(config, 2, 2, effects=["hub_inertia", "bending_stifness"])


@pytest.mark.parametrize("gamma,needle", [((0.0, float("nan")), "modal.gamma[1] = nan is not finite"),
                                          ((0.0, 1e300), "modal.gamma[1] = 1e+300 is out of range")])
def test_modal_checks_a_replaced_scene_again(gamma, needle):
    scene = runtime.load_scene(example="table1_modal")
    bad = dataclasses.replace(scene, modal=dataclasses.replace(scene.modal, gamma=gamma))
    with pytest.raises(runtime.SceneError) as err:
        runtime.modal(bad)
    assert needle in str(err.value) and "[0, 1e+06]" in str(err.value)
    many = dataclasses.replace(scene, modes=dataclasses.replace(scene.modes, Nx=40, Ny=40))
    with pytest.raises(runtime.SceneError, match="modes.Nx = 40 is out of range"):
        runtime.modal(many)


def test_simulate_checks_a_replaced_scene_and_its_model():
    scene = runtime.load_scene(example="torque5_hoc").replace(
        {"modes.Nx": 2, "modes.Ny": 2, "time.t_end": 0.05, "output.plots": False})
    with pytest.raises(runtime.SceneError, match=r"time.t_end = nan is not finite: end time t_end \[s\] must be > 0"):
        runtime.simulate(dataclasses.replace(scene, time=dataclasses.replace(scene.time, t_end=math.nan)))
    other = runtime.build_model(scene.configuration, 2, 1)
    with pytest.raises(ValueError, match="the model was built for another Ny than the scene"):
        runtime.simulate(scene, model=other)
    assert runtime.simulate(scene, model=runtime.build_model(scene.configuration, 2, 2)).status == "ok"


# ---------------------------------------------------------------------------
# sizes


@pytest.mark.parametrize("case", ["modal", "time"])
def test_results_beyond_the_memory_bound_are_refused_before_any_work(tmp_path, case):
    out = tmp_path / "out"
    if case == "modal":      # 10^5 spins of 12 x 12 modes, every frequency: tens of GiB
        p = _cli("modes", "scenes/fig6_veering.toml", "--set", "modes.Nx=12", "--set", "modes.Ny=12",
                 "--set", "modal.gamma=", "--set", "modal.gamma_range=[0.0, 16.0, 100000]",
                 "--set", "modal.n_freq=144", "--out", str(out))
        line = _one_line_exit_2(p, "modal.gamma has 100000 spins", "modal.n_freq", "modes.Nx", "GiB of memory",
                                "more than the 4 GiB")
    else:                    # 10^6 samples of 12 x 12 modes, as CSV too
        p = _cli("run", "scenes/torque5_hoc.toml", "--set", "modes.Nx=12", "--set", "modes.Ny=12",
                 "--set", "time.n_out=1000000", "--out", str(out))
        line = _one_line_exit_2(p, "time.n_out = 1000000", "modes.Nx", "output.csv = false", "GiB of files",
                                "more than the 4 GiB")
    assert float(line.split("about ")[1].split(" GiB")[0]) > 10
    assert not out.exists()


def test_the_api_refuses_the_same_sizes():
    big = runtime.load_scene(example="fig6_veering").replace(
        {"modes.Nx": 12, "modes.Ny": 12, "modal.gamma": None, "modal.gamma_range": [0.0, 16.0, 100000],
         "modal.n_freq": 144})
    with pytest.raises(runtime.SceneError, match="modal.gamma has 100000 spins"):
        runtime.modal(big)
    # the run alone (no files): 10^6 samples of 12 x 12 modes, collected row by row by SciPy's Radau
    long = runtime.load_scene(example="torque5_hoc").replace(
        {"modes.Nx": 12, "modes.Ny": 12, "time.n_out": 1000000, "integrator.method": "radau"})
    with pytest.raises(runtime.SceneError, match="time.n_out = 1000000 is too many output samples"):
        runtime.simulate(long)


def test_every_shipped_scene_is_far_below_the_bound():
    from runtime.transient.simulate import MAX_RESULT_MEMORY, run_footprint
    from runtime.vibration.modal import sweep_footprint
    for name in runtime.example_scenes():
        try:
            scene = runtime.load_scene(example=name)
        except runtime.SceneError:            # a sweep: its points are scenes like these
            continue
        fp = run_footprint(scene, files=True) if scene.kind == "time" else sweep_footprint(scene, files=True)
        assert fp.memory < MAX_RESULT_MEMORY / 100, name


def test_the_estimates_bound_what_the_work_takes():
    """Python's allocation peak of a sweep, and of a run with its files, stays below the
    estimate, and the estimate is not more than 2.5 times the peak."""
    from runtime.transient.output import result_files
    from runtime.transient.simulate import run_footprint
    from runtime.vibration.modal import sweep_footprint
    base = runtime.load_scene(example="fig6_veering").replace({"modes.Nx": 6, "modes.Ny": 6, "modal.n_freq": 36})
    runtime.modal(base.replace({"modal.gamma": [0.0, 1.0]}))           # the pencil and the eigensolver, once
    sweep = base.replace({"modal.gamma": None, "modal.gamma_range": [0.0, 16.0, 1500]})
    tracemalloc.start()
    try:
        runtime.modal(sweep)
        peak_sweep = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        run = runtime.load_scene(example="torque5_hoc").replace(
            {"modes.Nx": 2, "modes.Ny": 2, "time.t_end": 0.05, "time.n_out": 5001, "output.plots": False})
        res = runtime.simulate(run)
        files = result_files(res, plots=False)
        peak_run = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    for peak, estimate in ((peak_sweep, sweep_footprint(sweep).memory), (peak_run, run_footprint(run, True).memory)):
        assert peak < estimate < 2.5 * peak, (peak, estimate)
    written = sum(len(b) for b in files.values())
    assert written < run_footprint(run, True).files < 1.5 * written


# ---------------------------------------------------------------------------
# scene paths that are no scene file


def _socket(path: Path):
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(path))
    return s


@pytest.mark.parametrize("case", ["dev-zero", "dev-urandom", "sparse-1GB", "link-loop", "dangling-link",
                                  "directory", "socket", "no-permission"])
def test_a_path_that_is_no_scene_file_is_one_line(tmp_path, case):
    path = tmp_path / "s.toml"
    keep = None
    if case in ("dev-zero", "dev-urandom"):
        path = Path("/dev/zero" if case == "dev-zero" else "/dev/urandom")
    elif case == "sparse-1GB":
        with open(path, "wb") as f:
            f.truncate(2 ** 30)
    elif case == "link-loop":
        path.symlink_to(path)
    elif case == "dangling-link":
        path.symlink_to(tmp_path / "gone.toml")
    elif case == "directory":
        path.mkdir()
    elif case == "socket":
        keep = _socket(path)
    else:
        if os.geteuid() == 0:
            pytest.skip("permission bits do not bind root (the socket case is unreadable for root too)")
        path.write_text("[scene]\n")
        path.chmod(0)
    needle = {"dev-zero": "is not a scene file: it is a character device that gives more than the 8 MiB",
              "dev-urandom": "is not a scene file: it is a character device that gives more than the 8 MiB",
              "sparse-1GB": "is too large for a scene file: 1,024.0 MiB, more than the 8 MiB",
              "link-loop": "is a symbolic link that leads back to itself",
              "dangling-link": f"is a symbolic link to '{tmp_path / 'gone.toml'}', which does not exist",
              "directory": "is a directory, not a scene file",
              "socket": "cannot be read: No such device or address",
              "no-permission": "cannot be read: Permission denied"}[case]
    t0 = time.perf_counter()
    try:
        p = _cli("run", str(path), "--out", str(tmp_path / "out"))
    finally:
        if keep is not None:
            keep.close()
    line = _one_line_exit_2(p, f"{path}: {needle}")
    assert "did you mean" not in line and not (tmp_path / "out").exists()
    assert time.perf_counter() - t0 < 10


# ---------------------------------------------------------------------------
# one model, several threads


def test_one_model_serves_two_threads_bit_for_bit():
    """Two threads each run a scene on one model, three times (the C integrator runs
    without the GIL): every result is the serial run's, bit for bit."""
    base = runtime.load_scene(example="torque5_hoc").replace(
        {"modes.Nx": 3, "modes.Ny": 4, "time.t_end": 0.2, "output.plots": False})
    scenes = {"5 N m": base, "7 N m": base.replace({"motion.tau0": 7.0})}
    model = runtime.build_model(base.configuration, 3, 4)
    serial = {k: runtime.simulate(s, model=model) for k, s in scenes.items()}
    runs, errors = {k: [] for k in scenes}, []

    def work(key):
        try:
            runs[key].extend(runtime.simulate(scenes[key], model=model) for _ in range(3))
        except Exception as e:  # noqa: BLE001 (reported below, with the thread's scene)
            errors.append((key, e))
    threads = [threading.Thread(target=work, args=(k,)) for k in scenes]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for key, results in runs.items():
        assert len(results) == 3
        for r in results:
            assert r.status == "ok" and r.nfev == serial[key].nfev
            for name in ("t", "q", "qd", "tip", "T", "U", "tau"):
                assert np.array_equal(getattr(r, name), getattr(serial[key], name)), (key, name)
    assert not np.array_equal(serial["5 N m"].q, serial["7 N m"].q)
