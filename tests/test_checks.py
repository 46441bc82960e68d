"""Checks one can trust: the power balance is judged from the work the
integrator carried along (not from a rule on the output grid), against a scale
that does not vanish in free rotation; advice after a run says what it is
based on; the cost ladder states the CPU share it ran with and withholds
speed-ups below MIN_CPU_SHARE; its progress counter counts runs."""
from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.scene.scene import load_scene, scene_from_dict

S = importlib.import_module("runtime.transient.simulate")
from runtime.scene.sections import MIN_STEP_REL  # noqa: E402
from runtime.transient.checks import power_balance_check  # noqa: E402
from runtime.transient.system import System  # noqa: E402
C = importlib.import_module("runtime.studies.cost.study")
from runtime.studies.cost.report import MIN_CPU_SHARE, Advice, CostReport, measured_method_costs  # noqa: E402
from runtime.studies.cost.ladder import Config, Ladder, Run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _scene(name, **changes):
    return load_scene(ROOT / "scenes" / f"{name}.toml", changes=changes)


def _simpson_work(t, power):
    """The old check's integral: Simpson's rule on the output grid."""
    from scipy.integrate import cumulative_simpson
    return cumulative_simpson(power, x=t, initial=0.0)


def _residual(res, work):
    scale = max(np.max(np.abs(res.E)), np.max(np.abs(work)))
    return np.max(np.abs(res.E - res.E[0] - work)) / scale


# ---------------------------------------------------------------------------
# power balance


@pytest.mark.parametrize("name", ["torque5_foac", "spinup_foac"])
def test_power_balance_does_not_depend_on_the_output_grid(name):
    """The same run sampled 61 or 3001 times: the residual is the same to a small
    factor (the steps do not depend on the grid), and tiny; the old integral
    (Simpson on the samples) is ~1e5 times worse on the coarse grid."""
    coarse = S.simulate(_scene(name, **{"time.n_out": 61}))
    fine = S.simulate(_scene(name, **{"time.n_out": 3001}))
    assert coarse.nstep == fine.nstep and coarse.status == fine.status == "ok"
    a, b = coarse.checks["power_balance"]["value"], fine.checks["power_balance"]["value"]
    assert a < 1e-9 and b < 1e-9, (a, b)
    assert max(a, b) <= 3 * max(min(a, b), 1e-15)
    assert coarse.checks["power_balance"]["passed"] and fine.checks["power_balance"]["passed"]
    # the work at a common time is the integrator's, whatever the grid
    assert coarse.work[-1] == pytest.approx(fine.work[-1], rel=1e-12, abs=1e-12 * np.max(np.abs(fine.E)))
    old = _residual(coarse, _simpson_work(coarse.t, coarse.power))
    assert old > 1e4 * a


def test_damped_balance_does_not_depend_on_the_output_grid():
    """Structural damping: the dissipated energy D is integrated with the motion as
    well, so E - E(0) = W - D holds to the same residual on a coarse and a fine grid."""
    runs = [S.simulate(_scene("torque5_tip_damped_hoc", **{"time.t_end": 2.5, "time.n_out": n}))
            for n in (26, 2501)]
    for r in runs:
        assert r.dissipated is not None and r.checks["power_balance"]["passed"]
        assert r.checks["power_balance"]["value"] < 1e-10 and "2 R" in r.checks["power_balance"]["message"]
    coarse, fine = runs
    assert coarse.dissipated[-1] == pytest.approx(fine.dissipated[-1], rel=1e-12) and coarse.dissipated[-1] > 0


def test_a_wrong_work_integral_fails_the_check():
    """The check is sharp: a work 1 % off, a work of the wrong sign, and the
    old grid quadrature on a coarse grid of the 60 N m pulse all fail it."""
    res = S.simulate(_scene("torque60_hoc", **{"time.t_end": 2.5, "time.n_out": 126}))
    rtol = res.scene.integrator.rtol
    assert res.checks["power_balance"]["passed"] and res.checks["power_balance"]["value"] < 1e-10
    for wrong in (1.01 * res.work, -res.work, _simpson_work(res.t, res.power)):
        c = power_balance_check(res.t, res.E, wrong, rtol)
        assert not c["passed"] and c["message"].startswith("WARNING"), c


def test_prescribed_work_is_the_drive_torque_times_speed():
    """Under a prescribed speed the work comes from H Omegadot by parts; it is the
    integral of tau Omega with tau from the hub row (dense grid, Simpson's rule
    converged there) and it balances the energy."""
    res = S.simulate(_scene("spinup_hoc", **{"time.t_end": 5.5, "time.n_out": 11001}))
    W_grid = _simpson_work(res.t, res.power)
    assert np.max(np.abs(res.work - W_grid)) < 1e-7 * np.max(np.abs(res.E))
    assert res.checks["power_balance"]["value"] < 1e-10
    # past T = 5 s the speed is constant, H Omegadot = 0 is not evaluated, yet the drive
    # still works against the plate's vibration: W follows E there too
    after = res.t >= 5.0
    assert np.ptp(res.work[after]) > 1e-3 and np.max(np.abs((res.E - res.E[0] - res.work)[after])) < 1e-9 * res.E.max()


@pytest.mark.parametrize("method", ["scipy-dop853", "radau"])
def test_scipy_paths_carry_the_same_work(method):
    base = _scene("torque5_foac", **{"time.t_end": 2.5, "time.n_out": 126})
    c = S.simulate(base)
    s = S.simulate(base.replace({"integrator.method": method, "integrator.rtol": 1e-8}))
    assert s.status == "ok" and s.checks["power_balance"]["passed"]
    assert s.checks["power_balance"]["value"] < 1e-7
    assert np.max(np.abs(s.work - c.work)) < 1e-6 * np.max(np.abs(c.E))


def test_work_state_leaves_the_motion_bit_identical():
    """The quadrature does not steer the steps (ode_options.n_err): integrating the
    system alone (system_integrate) gives the same bits and step counts."""
    scene = _scene("torque60_hoc", **{"time.t_end": 0.3, "time.n_out": 31})
    res = S.simulate(scene)
    system = System(scene, S.model_for(scene))
    ffi, lib = system.ffi, system.lib
    y = system.initial_state()
    t_out = np.linspace(0.0, 0.3, 31)
    Y = np.empty((31, system.n))
    opt = ffi.new("ode_options *")
    opt.method, opt.rtol, opt.atol = 1, scene.integrator.rtol, scene.integrator.atol
    opt.min_step_rel = MIN_STEP_REL
    st = ffi.new("ode_stats *")
    rows = lib.system_integrate(system.ctx, 0.0, ffi.cast("double *", y.ctypes.data), 30,
                                ffi.cast("const double *", t_out[1:].ctypes.data),
                                ffi.cast("double *", Y[1:].ctypes.data), opt, st)
    Y[0] = system.initial_state()
    assert rows == 30 and st.nstep == res.nstep
    _, q, Omega, qd = system.split(Y)
    assert np.array_equal(q, res.q) and np.array_equal(qd, res.qd) and np.array_equal(Omega, res.Omega)


def _free_scene(tmp_path=None):
    d = {"scene": {"name": "free_rotation"},
         "plate": {"a": 1.0, "b": 0.5, "h": 0.0025, "rho": 3000.0, "E": 70e9, "mu": 0.3},
         "modes": {"Nx": 2, "Ny": 2}, "model": {"order": "hoc"},
         "motion": {"type": "free", "Omega0": 5.0, "q0": [0.01, 0.0, 0.0, 0.0]},
         "time": {"t_end": 0.5, "n_out": 501}}
    return d


def test_free_rotation_does_not_warn(tmp_path):
    """No torque, so no work: the residual is the energy drift relative to the
    energy itself (the old scale, the energy change, was ~0: residual ~1)."""
    import tomli_w
    path = tmp_path / "free.toml"
    path.write_text(tomli_w.dumps(_free_scene()))
    res = S.simulate(load_scene(path))
    pb = res.checks["power_balance"]
    assert pb["passed"] and pb["value"] < 1e-8 and np.all(res.work == 0.0)
    assert pb["value"] == pytest.approx(res.checks["energy_drift"]["value"], rel=1e-9)
    p = subprocess.run([sys.executable, "-m", "runtime", "run", str(path), "--out", str(tmp_path / "o"), "--quiet"],
                       cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "WARNING" not in p.stdout and "power balance" in p.stdout
    assert (tmp_path / "o" / "free_phase.png").exists()


def test_a_plate_at_rest_passes():
    d = _free_scene()
    d["motion"] = {"type": "free"}
    res = S.simulate(scene_from_dict(d))
    assert res.checks["power_balance"]["value"] == 0.0 and res.checks["power_balance"]["passed"]


# ---------------------------------------------------------------------------
# advice after a run


def test_stiffness_note_says_what_it_is_based_on():
    res = S.simulate(_scene("torque60_hoc", **{"time.t_end": 0.5, "time.n_out": 51}))
    d = res.diagnostics["stiffness"]
    assert d["stability_limited"] and d["h_omega_max"] > 1.0 and d["stability_limit"] == 6.0
    assert d["stability_floor_steps"] == pytest.approx(0.5 * d["omega_max"] / 6.0)
    msg = d["message"]
    assert "may be cheaper" not in msg and "not measured" in msg and "rotplate cost" in msg
    assert f"{d['omega_max']:.4g} rad/s" in msg


def _cost_json(path, scene, share, walls):
    runs = [{"role": "ladder", "order": scene.order, "Nx": scene.modes.Nx, "Ny": scene.modes.Ny,
             "method": m, "rtol": r, "status": "ok", "wall": w, "cpu_share": share} for m, r, w in walls]
    runs.append({"role": "ladder", "order": scene.order, "Nx": 2, "Ny": 2, "method": "radau", "rtol": 1e-3,
                 "status": "ok", "wall": 1e-6, "cpu_share": share})       # other modes: not quoted
    path.write_text(json.dumps({"scene": scene.name, "t_end": scene.time.t_end, "runs": runs}))
    return path


def test_measured_costs_are_quoted_from_a_written_ladder(tmp_path):
    sc = _scene("torque60_hoc")
    walls = [("dop853", 1e-3, 1.5), ("dop853", 1e-8, 4.0), ("radau", 1e-3, 30.0), ("bdf", 1e-3, 45.0)]
    text = measured_method_costs(sc, _cost_json(tmp_path / "cost.json", sc, 0.99, walls))
    assert "dop853 rtol 0.001 1.5 s" in text and "radau rtol 0.001 30 s" in text and "20x slower" in text
    assert "not reliable" not in text
    busy = measured_method_costs(sc, _cost_json(tmp_path / "busy.json", sc, 0.3, walls))
    assert "CPU share of 0.30" in busy and "not reliable" in busy
    assert measured_method_costs(_scene("torque5_hoc"), tmp_path / "cost.json") is None     # another scene
    assert measured_method_costs(sc, tmp_path / "missing.json") is None


# ---------------------------------------------------------------------------
# cost ladder: CPU share and progress


def _report(share):
    ref = Run(Config("hoc", 3, 3, "dop853", 1e-8), role="reference", wall=10.0, cpu_share=share)
    fast = Run(Config("hoc", 2, 2, "dop853", 1e-3), wall=0.1, cpu_share=share, peak_err=1e-3, rms_err=1e-3)
    ref.peak_err = ref.rms_err = 0.0
    scene = _scene("torque60_hoc")
    return CostReport(scene, Ladder(), [ref, fast], 1, 1, {"cpu": "x", "cores": 2})


def test_low_cpu_share_warns_and_withholds_speedups():
    busy = _report(0.28)
    assert busy.cpu_share == pytest.approx(0.28) and busy.timing_warning.startswith("WARNING")
    adv = busy.cheapest(1e-2)
    assert adv.run is not None and not adv.timing_reliable
    assert "faster" not in adv.text() and "speed-up not stated" in adv.text() and "0.28" in adv.text()
    assert adv.as_dict()["speedup"] is None and adv.as_dict()["speedup_withheld"]
    assert busy.summary()["timing_warning"] and busy.summary()["cpu_share"] == pytest.approx(0.28)
    assert "WARNING" in busy.table()
    idle = _report(0.99)
    assert idle.timing_warning == "" and "100x faster" in idle.cheapest(1e-2).text()
    assert MIN_CPU_SHARE == 0.8
    assert Advice(1e-2, "peak", None, idle.reference, 0.0).timing_reliable       # unmeasured: no claim withheld


def test_progress_counts_every_run_once(capsys):
    sc = _scene("torque60_hoc", **{"time.t_end": 0.2, "time.n_out": 41})
    lad = Ladder(orders=("hoc",), methods=("dop853",), rtols=(1e-4, 1e-6), sweep_modes=(2, 2), modes=((2, 2),),
                 mode_methods=("dop853",), mode_rtols=(1e-4,), ref_method="dop853", ref_rtol=1e-8,
                 ref_budget=None, budget=30.0)
    lines = []
    rep = C.cost(sc, ladder=lad, repeats=1, jobs=1, scaling=False, log=lines.append)
    import re
    head = next(s for s in lines if re.search(r"\d+ configurations and \d+ reference runs", s))
    n_cfg, n_ref = map(int, re.search(r"(\d+) configurations and (\d+) reference runs", head).groups())
    counts = [tuple(map(int, m.groups())) for m in (re.search(r"\[(\d+)/(\d+)\]", s) for s in lines) if m]
    total = n_cfg + n_ref
    assert [k for k, _ in counts] == list(range(1, total + 1)) and {t for _, t in counts} == {total}
    assert len(rep.runs) == total and np.isfinite(rep.cpu_share) and 0 < rep.cpu_share <= 1.5
