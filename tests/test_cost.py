"""the fidelity ladder machinery (runtime.cost) on a small ladder.

Wall times are not asserted (they depend on the machine); what is asserted
is the bookkeeping: errors on the common grid, their monotonicity in rtol, the
reference being the most accurate run, diverged runs reported as diverged,
budget skips, and the advice meeting its tolerance when re-run.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import runtime
from derive.effects import effects_of_order

C = importlib.import_module("runtime.studies.cost.study")     # the module (``runtime.studies.cost.study`` is also a function)
from runtime.transient.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]


def _short(name: str, t_end: float, n_out: int):
    sc = runtime.load_scene(ROOT / "scenes" / name)
    return dataclasses.replace(sc, time=dataclasses.replace(sc.time, t_end=t_end, n_out=n_out))


#: torque60 over its first 0.5 s: hoc stays bounded, foac diverges (at 0.14 s with 3x3 modes).
LADDER = C.Ladder(orders=("foac", "hoc"), methods=("dop853", "dopri5"), rtols=(1e-3, 1e-5, 1e-7, 1e-9),
                  sweep_modes=(3, 3), modes=((2, 2), (3, 3)), mode_methods=("dop853",), mode_rtols=(1e-5,),
                  ref_method="dop853", ref_rtol=1e-10, model_ref_rtol=1e-11, budget=10.0)
TOL = 0.05


#: the module fixtures below are built once: these tests share one pytest-xdist worker
pytestmark = pytest.mark.xdist_group("test_cost")


@pytest.fixture(scope="module")
def scene():
    return _short("torque60_hoc.toml", 0.5, 101)


@pytest.fixture(scope="module")
def report(scene):
    return C.cost(scene, tolerance=TOL, output="peak", ladder=LADDER, repeats=1, jobs=2, scaling=False)


def _sweep(report, order, method):
    nx, ny = LADDER.sweep_modes
    rs = [r for r in report.ladder_runs if (r.config.order, r.config.method, r.config.Nx, r.config.Ny)
          == (order, method, nx, ny)]
    return sorted(rs, key=lambda r: -r.config.rtol)


def test_every_configuration_is_reported(report):
    labels = {(r.config, r.role) for r in report.runs}
    for cfg in LADDER.sweep_configs() + [c for ch in LADDER.mode_chains() for c in ch]:
        assert (cfg, "ladder") in labels, cfg
    assert {r.role for r in report.runs} >= {"reference", "ref-modes", "ref-tol", "model-ref"}
    n = report.scene.time.n_out
    for r in report.runs:
        assert r.status in ("ok", "diverged", "skipped")
        if r.ok:      # the common output grid: every finished run has the scene's n_out samples
            assert r.tip.shape == (n,) and r.t_stop == pytest.approx(report.scene.time.t_end)
            assert r.wall > 0 and r.repeats == 1


def test_errors_monotone_in_rtol(report):
    """hoc at the reference's modes is converged in modes relative to itself:
    tightening rtol must not increase the error (up to the roundoff floor)."""
    floor = 1e-10
    for method in LADDER.methods:
        rs = _sweep(report, "hoc", method)
        assert [r.status for r in rs] == ["ok"] * len(LADDER.rtols)
        for attr in ("peak_err", "rms_err", "peak_err_int", "rms_err_int"):
            errs = [getattr(r, attr) for r in rs]
            assert all(np.isfinite(errs)), (method, attr, errs)
            for loose, tight in zip(errs, errs[1:]):
                assert tight <= 1.5 * loose + floor, (method, attr, errs)
            assert errs[-1] < 1e-3 * errs[0] + floor, (method, attr, errs)


def test_reference_is_most_accurate(report):
    ref = report.reference
    assert ref.ok and ref.peak_err == 0.0 and ref.rms_err == 0.0
    assert ref.config == C.Config("hoc", 3, 3, "dop853", 1e-10)
    conv = report.convergence()
    for output in C.OUTPUTS:
        c = conv[output]
        # rtol/10 changes the reference less than any error reported ...
        assert c["tolerance_converged"] is True, c
        assert c["tolerance_change"] < c["smallest_error"]
        # ... and one more mode step less than any error of a run with fewer modes
        assert c["modes_converged"] is True, c
        assert 0 < c["modes_change"] < c["smallest_error_fewer_modes"]
        assert c["uncertainty"] == pytest.approx(max(c["modes_change"], c["tolerance_change"]))
    for r in report.ladder_runs:
        if r.ok:
            assert r.peak_err >= conv["peak"]["tolerance_change"]


def test_diverging_configuration_is_reported_as_diverged(report):
    foac = [r for r in report.ladder_runs if r.config.order == "foac"]
    assert foac and all(r.status == "diverged" for r in foac)
    for r in foac:
        assert 0 < r.t_stop < report.scene.time.t_end
        assert math.isnan(r.peak_err) and r.message
        assert r.wall > 0          # it was run and timed up to the divergence
    assert min(r.t_stop for r in foac if r.config.Nx == 3) == pytest.approx(0.142, abs=0.01)
    rows = [row for row in report.rows() if row["order"] == "foac" and row["role"] == "ladder"]
    assert len(rows) == len(foac) and all(row["status"] == "diverged" for row in rows)
    assert "diverged at t = 0.142" in report.table()


def test_advice_meets_its_tolerance_when_rerun(report, scene):
    adv = report.advice
    assert adv is not None and adv.run is not None, adv.message
    assert adv.verified is True
    assert adv.error + adv.uncertainty <= TOL
    # cheapest: nothing that meets the tolerance is faster
    meets = [r for r in report.ladder_runs if r.ok and r.peak_err + adv.uncertainty <= TOL]
    assert adv.run.wall == min(r.wall for r in meets)
    assert adv.speedup == pytest.approx(report.reference.wall / adv.run.wall)
    # an independent re-run against the reference's trajectory
    res = simulate(C.configure(scene, adv.config))
    assert res.status == "ok"
    peak_err, _ = C.errors(res.tip, report.reference.tip)
    assert peak_err <= TOL
    # a tolerance below the reference's own uncertainty cannot be met
    none = report.cheapest(0.1 * adv.uncertainty, "rms")
    assert none.run is None and "uncertain" in none.message


def test_write_csv_json_figures(report, tmp_path):
    files = report.write(tmp_path)
    names = {p.name for p in files}
    assert {"cost.csv", "cost.json", "cost_wp_peak.png", "cost_wp_peak_int.png", "cost_nfev.png",
            "cost_modes_error.png", "cost_modes_time.png"} <= names
    import pandas as pd
    table = pd.read_csv(tmp_path / "cost.csv")                 # no options: one header line
    assert list(table.columns) == list(C.CSV_COLUMNS) and len(table) == len(report.runs)
    assert "repeats" in table.columns and (table["repeats"] >= 1).all()
    summary = json.loads((tmp_path / "cost.json").read_text())
    # the same values under the vocabulary's names in cost.csv and the runs' own keys in cost.json
    assert summary["columns"]["wall_time_s"]["json"] == "wall" and summary["columns"]["peak_tip_m"]["unit"] == "m"
    assert set(summary["columns"]) == set(C.CSV_COLUMNS)
    from runtime.studies.cost.ladder import RUN_COLUMNS
    for (_, row), rec in zip(table.iterrows(), summary["runs"]):
        for name, key in RUN_COLUMNS.items():
            if isinstance(rec[key], float):
                assert row[name] == rec[key] or (math.isnan(row[name]) and math.isnan(rec[key])), (name, key)
    assert summary["advice"]["verified"] is True
    assert summary["machine"]["cores"] >= 1 and summary["repeats"] == 1
    for p in files:
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # drawn again from the written cost.json alone: the same figures
    again = C.CostReport.from_files(tmp_path)
    assert len(again.runs) == len(report.runs) and again.reference.config == report.reference.config
    from runtime.plots import cost as cost_plots
    (tmp_path / "again").mkdir()
    redrawn = cost_plots.write_figures(again, tmp_path / "again")
    assert sorted(p.name for p in redrawn) == sorted(n for n in names if n.endswith(".png"))


def test_cost_tables_use_the_vocabulary_and_old_files_still_read(tmp_path):
    """cost.csv's and cost_scaling.csv's columns are runtime.io.columns names; a cost.json
    written with the runs' own keys (every version) and one named like cost.csv read alike."""
    from runtime.io.columns import describe
    from runtime.studies.cost.report import SCALING_COLUMNS
    run = C.Run(C.Config("hoc", 2, 2, "dop853", 1e-6), status="ok", t_stop=0.5, wall=0.25, walls=(0.25,),
                cpu=0.2, nfev=120, nstep=10, peak=0.01, t_peak=0.4)
    assert tuple(run.row()) == C.CSV_COLUMNS and all(describe(c) for c in (*C.CSV_COLUMNS, *SCALING_COLUMNS))
    row = run.row()
    assert (row["wall_time_s"], row["peak_tip_m"], row["t_peak_s"], row["rhs_evaluations"], row["steps"]) == \
        (0.25, 0.01, 0.4, 120, 10)
    assert run.record()["wall"] == 0.25 and run.record()["nfev"] == 120
    for name, rec in (("own", run.record()), ("csv", run.row())):
        folder = tmp_path / name
        folder.mkdir()
        data = {"scene": "s", "t_end": 0.5, "n_out": 11, "ladder": {}, "runs": [{**rec, "role": "reference"}]}
        (folder / "cost.json").write_text(json.dumps(data))
        back = C.CostReport.from_files(folder).runs[0]
        assert (back.wall, back.peak, back.t_peak, back.nfev, back.nstep) == (0.25, 0.01, 0.4, 120, 10), name


def test_budget_skips_and_prunes_the_chain(scene):
    chain = [C.Config("hoc", 2, 2, "dop853", 1e-6), C.Config("hoc", 3, 3, "dop853", 1e-6)]
    runs = C._chain(scene, chain, "ladder", repeats=1, budget=1e-6, pilot=0.1)
    assert [r.status for r in runs] == ["skipped", "skipped"]
    assert runs[0].estimate > 1e-6 and "budget" in runs[0].message
    assert "already over budget" in runs[1].message


def test_energy_drift_of_a_free_hub():
    """torque5 past the end of the pulse (t > 2 s): the free-hub energy drift is reported."""
    sc = _short("torque5_hoc.toml", 2.2, 111)
    r = C.run_config(sc, C.Config("hoc", 2, 2, "dop853", 1e-8), repeats=1)
    assert r.ok and 0 <= r.energy_drift < 1e-5 and np.isfinite(r.power_balance)


def test_configure_keeps_the_scene_consistent(scene):
    sc = C.configure(scene, C.Config("foac", 2, 3, "radau", 1e-6))
    assert sc.order == "foac" and sc.effects == effects_of_order("foac")
    assert (sc.modes.Nx, sc.modes.Ny) == (2, 3) and sc.motion.q0 == (0.0,) * 6 and sc.motion.qd0 == (0.0,) * 6
    assert sc.integrator.method == "radau" and sc.integrator.rtol == 1e-6
    assert sc.integrator.atol == pytest.approx(1e-6 * scene.integrator.atol / scene.integrator.rtol)
    bent = dataclasses.replace(scene, motion=dataclasses.replace(scene.motion, q0=(1e-3,) + (0.0,) * 11))
    with pytest.raises(ValueError, match="nonzero deflection"):
        C.configure(bent, C.Config("hoc", 2, 2, "dop853", 1e-6))


def test_cost_scaling_small():
    sc = _short("torque5_hoc.toml", 1.0, 11)
    s = C.cost_scaling(sc, orders=("foac", "hoc"), modes=[(1, 1), (2, 2), (3, 3)])
    assert len(s.rows) == 6 and s.motion == "free"
    for order in ("foac", "hoc"):
        rs = [r for r in s.rows if r["order"] == order]
        assert all(r["rhs_time"] > 0 and r["setup_time"] > 0 for r in rs)
        assert [r["coef_bytes"] for r in rs] == sorted(r["coef_bytes"] for r in rs)
    hoc, foac = ([r for r in s.rows if r["order"] == o and r["J"] == 9][0] for o in ("hoc", "foac"))
    assert hoc["coef_bytes"] > foac["coef_bytes"]
    assert "setup_time" in s.exponents["hoc"]
    assert s.to_csv().startswith("order,Nx,Ny,J,rhs_time_s,rhs_evaluations,setup_time_s,coef_bytes,n_arrays\n")


def test_cli_cost_writes_and_prints(report, tmp_path, monkeypatch, capsys):
    seen = {}

    def fake_cost(scene, tolerance=None, output="peak", quick=False, ladder=None, **kw):
        seen.update(scene=scene.name, tolerance=tolerance, output=output, quick=quick, ladder=ladder)
        return report
    monkeypatch.setattr(C, "cost", fake_cost)
    from runtime.cli.main import _parser
    from runtime.cli.studies import cmd_cost
    ns = argparse.Namespace(scene=str(ROOT / "scenes" / "torque60_hoc.toml"), example=None, changes=[],
                            out=str(tmp_path / "c"), tolerance=TOL, output="peak", quick=True, repeats=3, jobs=None,
                            orders=None)
    assert cmd_cost(ns) == 0
    out = capsys.readouterr().out
    assert seen == {"scene": "torque60_hoc", "tolerance": TOL, "output": "peak", "quick": True, "ladder": None}
    # --orders: the quick ladder of those orders, the richest (hoc) its reference
    ns = _parser().parse_args(["cost", str(ROOT / "scenes" / "torque60_hoc.toml"), "--quick", "--orders", "zero,hoc",
                               "--out", str(tmp_path / "c2")])
    assert cmd_cost(ns) == 0
    assert seen["ladder"] == dataclasses.replace(C.Ladder.quick(), orders=("zero", "hoc"))
    assert seen["ladder"].reference_order == "hoc"
    assert "advice: tolerance 0.05" in out and "diverged" in out
    assert (tmp_path / "c" / "cost.csv").exists() and (tmp_path / "c" / "cost.json").exists()


#: A ladder whose pilot guards (3 x budget, 3 x ref_budget x pilot: 1.5 s) are shorter than a
#: kernel compile but far longer than any of its runs: a compile inside a pilot would skip a
#: configuration or move the reference down the mode ladder.
COMPILE_PROBE = '''
import json, sys
import runtime
from runtime.studies.cost.ladder import Ladder
sc = runtime.load_scene("scenes/beam_kane_hoc.toml", changes={"time.t_end": 1.0, "time.n_out": 51})
ladder = Ladder(orders=("foac", "exact"), methods=("dop853",), rtols=(1e-5,), sweep_modes=(3, 1),
                modes=((2, 1), (3, 1), (4, 1)), mode_methods=("dop853",), mode_rtols=(1e-6,),
                ref_methods=("dop853",), ref_rtol=1e-8, ref_budget=10.0, budget=0.5, pilot=0.05)
rep = runtime.cost(sc, ladder=ladder, repeats=1, jobs=2, scaling=False, verify=False)
json.dump({"reference": rep.reference.config.label, "kernels": rep.kernels.as_dict(),
           "runs": sorted([r.role, r.config.label, r.status] for r in rep.runs),
           "notes": [n.split(":")[0] for n in rep.notes]}, sys.stdout)
'''


def test_the_ladder_is_the_same_on_an_empty_and_a_warm_kernel_cache(tmp_path):
    """Every kernel is compiled before the first pilot: on an empty cache the compile
    is reported on its own and the ladder (configurations, skips, reference) is the
    one a warm cache gives."""
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROTPLATE_CACHE=str(tmp_path / "cache"))

    def ladder():
        p = subprocess.run([sys.executable, "-c", COMPILE_PROBE], cwd=ROOT, env=env, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        return json.loads(p.stdout)

    empty, warm = ladder(), ladder()
    assert empty["kernels"]["compiled"] == empty["kernels"]["kernels"] >= 2
    assert warm["kernels"]["compiled"] == 0 and warm["kernels"]["kernels"] == empty["kernels"]["kernels"]
    assert empty["kernels"]["seconds"] > warm["kernels"]["seconds"]
    assert empty["reference"] == warm["reference"] == "exact 4x1 dop853 rtol=1e-08"
    assert empty["runs"] == warm["runs"] and all(status == "ok" for _, _, status in empty["runs"])
    assert empty["notes"] == warm["notes"]
