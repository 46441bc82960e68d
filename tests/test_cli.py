"""Command line: results on disk, exit codes, nothing lost on bad input,
divergence or Ctrl-C."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def _cli(*args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "runtime", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, **kw)


def test_run_writes_results_and_summary(tmp_path):
    out = tmp_path / "spin"
    p = _cli("run", "scenes/spinup_foac.toml", "--out", str(out), "--quiet")
    assert p.returncode == 0, p.stderr
    assert "peak tip deflection" in p.stdout
    names = {f.name for f in out.iterdir()}
    assert {"trajectory.npz", "trajectory.csv", "summary.json", "tip.png", "energy.png"} <= names
    assert not [n for n in names if n.startswith(".")]          # no temporary files left
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and abs(summary["peak_tip_deflection"] - 0.0514) < 0.003
    data = np.load(out / "trajectory.npz")
    assert data["q"].shape == (2001, 12) and data["tip"].max() == summary["peak_tip_deflection"] or \
        abs(np.abs(data["tip"]).max() - summary["peak_tip_deflection"]) < 1e-12


def test_bad_scene_is_one_line_exit_2_and_creates_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    text = (ROOT / "scenes" / "spinup_hoc.toml").read_text().replace("mu  = 0.3", "mu  = 0.7")
    bad.write_text(text)
    out = tmp_path / "never"
    p = _cli("run", str(bad), "--out", str(out))
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "plate.mu" in lines[0] and "(-1, 0.5)" in lines[0]
    assert "Traceback" not in p.stderr and not out.exists()


def test_missing_file_and_wrong_kind(tmp_path):
    p = _cli("run", "scenes/nope.toml")
    assert p.returncode == 2 and "no such scene file" in p.stderr
    p = _cli("run", "scenes/table1_modal.toml", "--out", str(tmp_path / "x"))
    assert p.returncode == 2 and "scene.kind" in p.stderr and "use `modes`" in p.stderr
    p = _cli("cost", "scenes/fig6_veering.toml", "--out", str(tmp_path / "y"))
    assert p.returncode == 2 and "`cost` needs a time scene" in p.stderr
    p = _cli("modes", "scenes/spinup_hoc.toml", "--out", str(tmp_path / "z"))
    assert p.returncode == 2 and "`modes` needs a modal scene; use `run`" in p.stderr
    assert not any((tmp_path / d).exists() for d in "xyz")


@pytest.mark.parametrize("option,value", [("--jobs", "0"), ("--jobs", "two"), ("--repeats", "-1")])
def test_cost_options_are_validated(tmp_path, option, value):
    out = tmp_path / "c"
    p = _cli("cost", "scenes/torque5_hoc.toml", option, value, "--out", str(out))
    assert p.returncode == 2 and option in p.stderr and "integer >= 1" in p.stderr
    assert not out.exists()


def test_diverged_run_is_a_result(tmp_path):
    out = tmp_path / "zero"
    p = _cli("run", "scenes/spinup_zero.toml", "--out", str(out), "--quiet")
    assert p.returncode == 0 and "diverged" in p.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "diverged" and "unbounded" in summary["message"]
    assert 1.0 < summary["t_stop"] < 5.0
    assert np.load(out / "trajectory.npz")["t"][-1] == summary["t_stop"]


def test_explain_lists_only_the_effects_the_scene_uses():
    p = _cli("explain", "scenes/spinup_foac.toml")
    assert p.returncode == 0
    assert "spinup: the hub speed Omega(t) is prescribed, no hub equation" in p.stdout
    assert "centrifugal_stiffening" in p.stdout
    assert "not generated, compiled or evaluated: foreshortening_coriolis" in p.stdout
    assert "HX_HX" not in p.stdout
    torque = _cli("explain", "scenes/torque60_hoc.toml").stdout
    assert "torque_pulse: a torque drives the hub, its equation is integrated" in torque and "free" not in torque


@pytest.mark.parametrize("method", ["dop853", "scipy-dop853"])
def test_ctrl_c_keeps_the_trajectory_so_far(tmp_path, method):
    long = tmp_path / "long.toml"
    # long enough to be still running when interrupted (the fast path runs 600 s of it in seconds)
    text = (ROOT / "scenes" / "torque60_hoc.toml").read_text().replace("t_end = 6.0", "t_end = 60000.0")
    assert 'method = "dop853"' in text
    long.write_text(text.replace('method = "dop853"', f'method = "{method}"'))
    out = tmp_path / "long"
    _cli("explain", str(long))                               # make sure nothing else is slow
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "runtime", "run", str(long), "--out", str(out), "--quiet"],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(8.0)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGINT, stderr     # the shell's convention
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and "SIGINT" in summary["message"]
    assert 0.0 < summary["t_stop"] < 60000.0
    data = np.load(out / "trajectory.npz")
    assert data["t"][-1] == summary["t_stop"] and np.all(np.isfinite(data["q"]))


def test_compare_labels_distinct_runs_distinctly(tmp_path):
    """Runs of one scene with different values are told apart by the values that differ;
    the same scene twice by its run number; the table of the comparison is comparison.csv."""
    import pandas as pd
    import runtime
    from runtime.studies.compare import compare_scenes
    base = runtime.load_scene(ROOT / "scenes" / "torque5_hoc.toml", changes={
        "time.t_end": 0.05, "time.n_out": 11, "modes.Nx": 2, "modes.Ny": 2, "output.plots": False})
    runs = [base.replace({"motion.tau0": 5.0}), base.replace({"motion.tau0": 7.5}),
            base.replace({"motion.tau0": 7.5, "integrator.rtol": 1e-6}), base.replace({"modes.Nx": 3})]
    labels = compare_scenes(runs).labels
    assert len(set(labels)) == len(labels), labels
    same = "torque5_hoc: plate hoc, 2x2 modes; "
    assert labels[:3] == [same + "integrator.rtol = 1e-08, motion.tau0 = 5",
                          same + "integrator.rtol = 1e-08, motion.tau0 = 7.5",
                          same + "integrator.rtol = 1e-06, motion.tau0 = 7.5"]
    assert labels[3] == "torque5_hoc: plate hoc, 3x2 modes"        # distinct already: as it was
    sets = ["--set", "time.t_end=0.05", "--set", "time.n_out=11", "--set", "modes.Nx=2", "--set", "modes.Ny=2",
            "--set", "output.plots=false"]
    p = _cli("compare", "scenes/torque5_hoc.toml", "scenes/torque5_hoc.toml", *sets, "--out", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert [r["label"] for r in s["runs"]] == ["torque5_hoc: plate hoc, 2x2 modes (run 1)",
                                               "torque5_hoc: plate hoc, 2x2 modes (run 2)"]
    table = pd.read_csv(tmp_path / "c" / "comparison.csv")
    assert list(table["label"]) == [r["label"] for r in s["runs"]]
    assert {"peak_tip_m", "t_peak_s", "t_stop_s", "peak_ratio", "max_tip_difference_m"} <= set(table.columns)
    assert table["peak_tip_m"].iloc[0] == s["runs"][0]["peak_tip_deflection"] and table["peak_ratio"].iloc[1] == 1.0
