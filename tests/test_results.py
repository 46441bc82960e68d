"""Results that say how they were made, come out the same bit for bit, fit the
data tools, and can be changed one value at a time without a new file."""
from __future__ import annotations

import dataclasses
import importlib
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import runtime
import runtime.scene.reader
S = importlib.import_module("runtime.transient.simulate")    # the module (runtime.simulate is also the function)
I = importlib.import_module("runtime.transient.integrate")   # the integrators (their pause counts)
from runtime.scene.scene import load_scene, parse_assignments

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"time.t_end": 0.3, "modes.Nx": 2, "modes.Ny": 3}     # a short torque run, 6 modes


def _cli(*args, cwd=ROOT, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "runtime", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, **kw)


def _small(name="torque5_hoc.toml", **more):
    return load_scene(ROOT / "scenes" / name, changes={**SMALL, **more})


#: the module fixtures below are built once: these tests share one pytest-xdist worker
pytestmark = pytest.mark.xdist_group("test_results")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "res"
    sets = sum((["--set", f"{k}={v}"] for k, v in SMALL.items()), [])
    p = _cli("run", "scenes/torque5_hoc.toml", *sets, "--set", "output.netcdf=true", "--out", str(out), "--quiet")
    assert p.returncode == 0, p.stderr
    return out


# ---------------------------------------------------------------------------
# provenance


def test_output_folder_says_how_the_result_was_made(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    prov = s["rotplate"]
    assert prov["version"] == runtime.__version__
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert prov["source"]["commit"] == rev and isinstance(prov["source"]["dirty"], bool)
    assert prov["kernel"]["variant"] == "plate_hoc" and prov["kernel"]["module"].startswith("_rotplate_plate_hoc_free_")
    env = prov["environment"]
    assert env["numpy"] == np.__version__ and env["python"] == ".".join(map(str, sys.version_info[:3]))
    assert {"scipy", "cffi", "compiler"} <= set(env) and env["compiler"]
    assert prov["machine"]["cores"] >= 1 and prov["machine"]["cpu"]
    assert prov["command"].startswith("rotplate run scenes/torque5_hoc.toml --set time.t_end=0.3")
    params = s["parameters"]
    assert params["plate"] == {"a": 1.0, "b": 0.5, "h": 0.0025, "rho": 3000.0, "E": 70e9, "mu": 0.3}
    assert params["motion"]["tau0"] == 5.0 and params["modes"] == {"Nx": 2, "Ny": 3}
    assert "wall_time" not in s and "started_utc" not in json.dumps(s)   # times live in timing.json
    t = json.loads((run_dir / "timing.json").read_text())
    assert t["wall_time_s"] > 0 and t["started_utc"].endswith("Z")


def test_scene_toml_reproduces_the_result(run_dir, tmp_path):
    again = tmp_path / "again"
    p = _cli("run", str(run_dir / "scene.toml"), "--out", str(again), "--quiet")
    assert p.returncode == 0, p.stderr
    assert (again / "trajectory.npz").read_bytes() == (run_dir / "trajectory.npz").read_bytes()
    assert load_scene(run_dir / "scene.toml") == _small(**{"output.netcdf": True})


def test_result_carries_the_same_metadata():
    res = S.simulate(_small())
    assert res.provenance["kernel"]["variant"] == "plate_hoc"
    assert res.summary()["rotplate"] is res.provenance and res.summary()["parameters"]["modes"]["Ny"] == 3


# ---------------------------------------------------------------------------
# bit for bit


def _fingerprint(res):
    return (res.t.tobytes(), res.q.tobytes(), res.qd.tobytes(), res.Omega.tobytes(), res.nfev, res.nstep)


@pytest.mark.parametrize("method", ["dop853", "dopri5"])
def test_pauses_and_clock_never_change_a_run(method, monkeypatch):
    """The C integrator's pauses (progress, stop signals) follow step counts and
    resume exactly: any pause length, a slowed clock and the progress bar give
    the same bits and counts."""
    scene = _small("torque60_hoc.toml", **{"integrator.method": method, "time.t_end": 0.5})
    ref = _fingerprint(S.simulate(scene))
    for steps in (1, 3, 50):
        monkeypatch.setattr(I, "pause_steps", lambda J, n=steps: n)
        assert _fingerprint(S.simulate(scene)) == ref
    monkeypatch.undo()
    real = S.time.perf_counter
    monkeypatch.setattr(S.time, "perf_counter", lambda: 1000.0 * real())        # a very slow machine
    assert _fingerprint(S.simulate(scene, progress=True)) == ref


def test_same_scene_same_bytes_on_a_busy_machine(tmp_path):
    """Two runs of one scene through the command line, the second while every
    core is busy: identical files except timing.json."""
    sets = sum((["--set", f"{k}={v}"] for k, v in SMALL.items()), [])
    args = ["run", "scenes/torque60_hoc.toml", *sets, "--set", "time.t_end=0.6", "--out", str(tmp_path / "r"), "--quiet"]
    assert _cli(*args).returncode == 0
    first = {p.name: p.read_bytes() for p in (tmp_path / "r").iterdir()}
    burn = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(os.cpu_count() or 2)]
    try:
        assert _cli(*args).returncode == 0
    finally:
        for b in burn:
            b.kill()
    second = {p.name: p.read_bytes() for p in (tmp_path / "r").iterdir()}
    assert set(first) == set(second)
    differ = sorted(n for n in first if first[n] != second[n])
    assert differ == ["timing.json"]


@pytest.mark.parametrize("fmt,magic", [("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_figures_are_the_same_bytes_in_every_format(tmp_path, fmt, magic):
    """[output] format = png | svg | pdf: the figures of the same result written
    twice are the same bytes (no date, no software version, fixed SVG ids)."""
    from runtime.transient.output import write_result
    res = S.simulate(_small("torque5_hoc.toml", **{"output.format": fmt, "output.dpi": 100, "time.t_end": 2.2}))
    written = [write_result(res, tmp_path / k, csv=False) for k in ("a", "b")]
    figures = sorted(n for n in written[0] if n.endswith("." + fmt))
    assert figures == sorted(f"{n}.{fmt}" for n in ("tip", "energy", "free_phase")) and written[0] == written[1]
    for name in figures:
        a, b = ((tmp_path / k / name).read_bytes() for k in ("a", "b"))
        assert a == b and a.startswith(magic), name
        assert b"CreationDate" not in a and b"<dc:date>" not in a and b"Matplotlib v" not in a
    assert load_scene(tmp_path / "a" / "scene.toml").output.format == fmt


def _png_width(data: bytes) -> int:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(data[16:20], "big")


def test_write_result_honours_every_output_key(tmp_path):
    """write_result without arguments does what the scene's [output] says: dir, csv,
    netcdf, plots, format and dpi."""
    from runtime.transient.output import write_result
    assert set(runtime.scene.sections._SECTION_KEYS["output"]) == {"dir", "plots", "csv", "netcdf", "format", "dpi"}
    res = S.simulate(_small(**{"time.t_end": 0.1, "time.n_out": 21}))

    def written(**output):
        scene = res.scene.replace({f"output.{k}": v for k, v in output.items()})
        names = write_result(dataclasses.replace(res, scene=scene))
        assert sorted(names) == sorted(p.name for p in Path(output["dir"]).iterdir())
        return set(names)

    base = {"scene.toml", "summary.json", "timing.json", "trajectory.npz"}
    everything = written(dir=str(tmp_path / "all"), csv=True, netcdf=True, plots=True, format="png", dpi=80)
    assert everything == base | {"trajectory.csv", "trajectory.nc", "tip.png", "energy.png"}
    nothing = written(dir=str(tmp_path / "none"), csv=False, netcdf=False, plots=False)
    assert nothing == base and not (tmp_path / "none" / "trajectory.nc").exists()
    assert written(dir=str(tmp_path / "nc"), csv=False, netcdf=True, plots=False) == base | {"trajectory.nc"}
    with xr.open_dataset(tmp_path / "nc" / "trajectory.nc", engine="h5netcdf") as ds:
        assert ds["tip"].attrs["units"] == "m" and ds["time"].attrs["units"] == "s"
    svg = written(dir=str(tmp_path / "svg"), csv=False, plots=True, format="svg")
    assert svg == base | {"tip.svg", "energy.svg"}
    written(dir=str(tmp_path / "fine"), csv=False, plots=True, format="png", dpi=160)
    coarse, fine = (_png_width((tmp_path / k / "tip.png").read_bytes()) for k in ("all", "fine"))
    assert abs(fine - 2 * coarse) <= 2, (coarse, fine)
    # the arguments override the scene
    assert "trajectory.nc" not in write_result(dataclasses.replace(res, scene=res.scene.replace(
        {"output.netcdf": True})), tmp_path / "over", netcdf=False, plots=False)


def test_output_format_and_dpi_are_validated():
    with pytest.raises(runtime.SceneError, match=r"output.format = \"jpg\" is not a known figure format"):
        _small(**{"output.format": "jpg"})
    with pytest.raises(runtime.SceneError, match="output.dpi = 10 is out of range"):
        _small(**{"output.dpi": 10})
    assert "format" not in _small().to_dict()["output"]          # defaults are not written out


# ---------------------------------------------------------------------------
# tables


def test_csv_reads_with_pandas_as_is_and_numbers_modes_from_one(run_dir):
    df = pd.read_csv(run_dir / "trajectory.csv")
    data = np.load(run_dir / "trajectory.npz")
    assert list(df.columns[:4]) == ["t_s", "theta_rad", "Omega_rad_s", "tip_m"]
    assert [c for c in df.columns if c.startswith("q") and not c.startswith("qd")] == \
        [f"q{j}_m" for j in range(1, 7)]
    np.testing.assert_array_equal(df["q1_m"].to_numpy(), data["q"][:, 0])     # exact: repr round trip
    np.testing.assert_array_equal(df["qd6_m_s"].to_numpy(), data["qd"][:, 5])
    np.testing.assert_array_equal(df["tip_m"].to_numpy(), data["tip"])
    res = S.simulate(_small())
    assert res.to_dataframe().equals(df)


def test_xarray_and_netcdf_carry_units(run_dir):
    from runtime.io.columns import describe
    res = S.simulate(_small())
    ds = res.to_xarray()
    assert isinstance(ds, xr.Dataset) and ds["q"].dims == ("time", "mode")
    for name in [*ds.data_vars, *ds.coords]:                   # every variable and coordinate
        assert ds[name].attrs.get("units") and ds[name].attrs.get("long_name"), name
    assert ds["tip"].attrs["long_name"] == describe("tip_m").meaning
    assert list(ds["mode"].values) == [1, 2, 3, 4, 5, 6]
    assert list(ds["mode_r"].values) == [1, 1, 1, 2, 2, 2] and list(ds["mode_s"].values) == [1, 2, 3, 1, 2, 3]
    assert ds["tip"].attrs["units"] == "m" and ds["H"].attrs["units"] == "kg m^2/s"
    assert json.loads(ds.attrs["summary_json"])["status"] == "ok"
    disk = xr.open_dataset(run_dir / "trajectory.nc", engine="h5netcdf")
    np.testing.assert_array_equal(disk["q"].values, ds["q"].values)
    assert disk["Omega"].attrs["units"] == "rad/s"
    disk.close()


def test_modal_and_cost_csvs_read_as_is(tmp_path):
    p = _cli("modes", "scenes/table1_modal.toml", "--out", str(tmp_path / "m"))
    assert p.returncode == 0, p.stderr
    loci = pd.read_csv(tmp_path / "m" / "loci_sorted.csv")
    assert list(loci.columns[:2]) == ["gamma", "omega_1"] and loci["omega_1"].iloc[1] == pytest.approx(3.5028, abs=5e-5)


# ---------------------------------------------------------------------------
# one vocabulary of columns


def test_every_table_names_its_columns_from_the_vocabulary(run_dir):
    """trajectory.csv, the loci CSVs (of a dimensional scene too), a comparison's and a
    cost ladder's tables: every column is one of runtime.io.columns, with its unit in
    the name as the rule says."""
    from runtime.io.columns import COLUMNS, column_name, describe
    from runtime.studies.compare import Comparison
    from runtime.studies.cost.ladder import CSV_COLUMNS
    from runtime.studies.cost.report import SCALING_COLUMNS
    from runtime.vibration.modal import modal
    from runtime.vibration.output import loci_csv
    res = S.simulate(_small())
    trajectory = list(pd.read_csv(run_dir / "trajectory.csv").columns)
    assert [c for c in trajectory if c.startswith(("t_", "tip_"))] == ["t_s", "tip_m"]
    for name in res.series():
        c = describe(column_name(name, res.units[name]))
        assert c is not None and c.unit == res.units[name], name
    from runtime.scene.sweep import load_sweep
    dimensional = load_sweep(ROOT / "scenes" / "sweep_campbell.toml").base.replace(
        {"modal.Omega": [0.0, 100.0], "modes.Nx": 2, "modes.Ny": 2, "modal.n_freq": 2})
    m = modal(dimensional)
    loci = {tracked: loci_csv(m, tracked).decode().splitlines()[0].split(",") for tracked in (False, True)}
    assert loci[False] == ["gamma", "Omega_rad_s", "omega_1", "omega_2", "nu_1_rad_s", "nu_2_rad_s",
                           "nu_1_Hz", "nu_2_Hz", "parity_1", "parity_2"]
    table = pd.read_csv(io.StringIO(loci_csv(m, False).decode()))
    np.testing.assert_allclose(table["nu_2_Hz"], table["nu_2_rad_s"] / (2 * np.pi), rtol=1e-14)
    comparison = list(Comparison([res, res], ["a", "b"]).rows()[0])
    names = trajectory + loci[False] + loci[True] + comparison + list(CSV_COLUMNS) + list(SCALING_COLUMNS)
    unknown = [n for n in names if describe(n) is None]
    assert not unknown, unknown
    for n in names:                        # name_unit: a dimensional quantity ends in its unit
        unit = describe(n).unit
        if unit not in ("", "1", "bytes", "rpm"):
            assert n.endswith(column_name("", unit)), (n, unit)
    assert len(COLUMNS) == len(set(COLUMNS))


def test_the_vocabulary_is_documented():
    """docs/columns.md holds runtime.io.columns' table, and the module's docstring every name."""
    import runtime.io.columns as V
    assert V.markdown_table() in (ROOT / "docs" / "columns.md").read_text()
    assert all(name in V.__doc__ for name in V.COLUMNS)


# ---------------------------------------------------------------------------
# progress bars


def test_progress_bars_show_in_a_notebook_and_on_a_terminal_only(monkeypatch, capsys):
    """A Jupyter kernel gets the widget (ipywidgets importable) or the text bar, shown
    although its stderr is no terminal; elsewhere tqdm shows it only on a terminal (a
    pipe, a log, CI: none)."""
    import types
    P = importlib.import_module("runtime.plumbing.progress")
    assert P.bar_kind() == "terminal" and not P.in_notebook()            # pytest: no kernel
    bar = P.progress_bar(10, True, "it")
    assert bar.disable                                                   # stderr is captured: no terminal
    bar.close()
    assert type(P.progress_bar(10, False, "it")).__name__ == "_Null"
    # the detection: ipykernel loaded and the shell a ZMQInteractiveShell
    shells = {"ZMQInteractiveShell": type("ZMQInteractiveShell", (), {})(),
              "TerminalInteractiveShell": type("TerminalInteractiveShell", (), {})()}
    fake = types.ModuleType("IPython")
    monkeypatch.setitem(sys.modules, "IPython", fake)
    for loaded, shell, expected in ((False, "ZMQInteractiveShell", False), (True, "ZMQInteractiveShell", True),
                                    (True, "TerminalInteractiveShell", False), (True, None, False)):
        fake.get_ipython = lambda shell=shell: shells.get(shell)
        if loaded:
            monkeypatch.setitem(sys.modules, "ipykernel", types.ModuleType("ipykernel"))
        else:
            monkeypatch.delitem(sys.modules, "ipykernel", raising=False)
        assert P.in_notebook() is expected, (loaded, shell)
    # the decision
    monkeypatch.setattr(P, "in_notebook", lambda: True)
    monkeypatch.setattr(P, "_have_widgets", lambda: False)
    assert P.bar_kind() == "notebook-text"
    bar = P.progress_bar(10, True, "it", delay=0.0)
    assert not bar.disable and type(bar).__module__.startswith("tqdm")  # shown, though stderr is no terminal
    bar.update(5)
    bar.close()
    assert "0/10 [" in capsys.readouterr().err                           # drawn on stderr
    monkeypatch.setattr(P, "_have_widgets", lambda: True)
    assert P.bar_kind() == "widget"
    monkeypatch.setattr(P, "in_notebook", lambda: False)
    assert P.bar_kind() == "terminal"


# ---------------------------------------------------------------------------
# one value without a new file


def test_set_changes_a_value_validated_and_recorded(tmp_path):
    out = tmp_path / "r"
    p = _cli("run", "scenes/torque5_hoc.toml", "--set", "motion.tau0=7.5", "--set", "model.order=foac",
             "--set", "time.t_end=0.2", "--set", "modes.Nx=2", "--set", "modes.Ny=2", "--out", str(out), "--quiet")
    assert p.returncode == 0, p.stderr
    sc = load_scene(out / "scene.toml")
    assert sc.motion.tau0 == 7.5 and sc.order == "foac" and sc.modes.J == 4
    assert json.loads((out / "summary.json").read_text())["rotplate"]["kernel"]["variant"] == "plate_foac"


@pytest.mark.parametrize("assignment,needle", [
    ("integrator.rtol=-1", "integrator.rtol = -1 is out of range"),
    ("motion.tau0=abc", 'motion.tau0 = "abc" has the wrong type'),
    ("motion.taux=1", "motion.taux is not a known key of [motion]"),
    ("plate.mu=0.7", "plate.mu = 0.7 is out of range: Poisson ratio mu must be in (-1, 0.5)"),
    ("tau0=5", "tau0 is not a field: write it as section.key"),
    ("motion.tau0", "is not of the form section.key=value"),
])
def test_bad_set_is_one_line_exit_2_and_creates_nothing(tmp_path, assignment, needle):
    out = tmp_path / "never"
    p = _cli("run", "scenes/torque5_hoc.toml", "--set", assignment, "--out", str(out))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], p.stderr
    assert not out.exists()


def test_set_values_are_toml_or_bare_strings():
    assert parse_assignments(["a.b=30", "a.c=1e-6", "a.d=true", "a.e=[1, 2]", "a.f=foac", 'a.g="x y"']) == \
        {"a.b": 30, "a.c": 1e-6, "a.d": True, "a.e": [1, 2], "a.f": "foac", "a.g": "x y"}


def test_replace_validates_and_nothing_unvalidated_reaches_the_integrator():
    sc = _small()
    assert sc.replace({"motion.tau0": 30}).motion.tau0 == 30.0
    with pytest.raises(runtime.SceneError, match="integrator.rtol = -1"):
        sc.replace({"integrator.rtol": -1})
    bad = dataclasses.replace(sc, integrator=dataclasses.replace(sc.integrator, rtol=-1.0))
    with pytest.raises(runtime.SceneError, match="integrator.rtol"):
        S.simulate(bad)
    bad = dataclasses.replace(sc, time=dataclasses.replace(sc.time, t_end=-0.0025))
    with pytest.raises(runtime.SceneError, match="time.t_end"):
        S.simulate(bad)
    # a change of order or modes keeps a scene valid: default effects and zero initial states follow
    foac = sc.replace({"model.order": "foac", "modes.Nx": 3})
    assert foac.effects == runtime.scene.reader.default_effects("foac") and len(foac.motion.q0) == 9
