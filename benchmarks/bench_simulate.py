"""End to end: the paper's torque pulse (``scenes/torque60_hoc.toml``, 3x4
modes, hoc, 6 s) at rtol = 1e-10, atol = 1e-12, DOP853 everywhere, the same
2001 output samples; CPU time of the calling thread.

* ours: ``runtime.simulate`` (the C DOP853 and right-hand side);
* ours under SciPy: our C right-hand side through SciPy's DOP853 stepper;
* PyDy: PyDy's generated right-hand side (``benchmarks/pydy_model.py``)
  under ``solve_ivp(method="DOP853", t_eval=...)``.  PyDy's function
  returns one preallocated array on every call and ``solve_ivp`` keeps
  references to earlier results (DOP853's dense output evaluates extra
  stages), so the baseline returns a copy; the run without the copy is
  reported too;
* NumPy: ``benchmarks/numpy_fast.py`` under the same ``solve_ivp``.
"""
from __future__ import annotations

import dataclasses
import statistics
import sys
import time

import numpy as np
from common import ROOT, table

import runtime
from runtime.transient.simulate import simulate

RTOL, ATOL = 1e-10, 1e-12


def _scene(method="dop853"):
    sc = runtime.load_scene(ROOT / "scenes" / "torque60_hoc.toml")
    return dataclasses.replace(sc, integrator=dataclasses.replace(sc.integrator, method=method, rtol=RTOL,
                                                                  atol=ATOL))


def _ours(method="dop853"):
    sc = _scene(method)
    t0 = time.thread_time()
    r = simulate(sc)
    return {"cpu_s": time.thread_time() - t0, "nfev": int(r.nfev), "peak": float(r.peak_tip[0]),
            "status": r.status}


def _solve_ivp(rhs_factory):
    from scipy.integrate import solve_ivp
    sc = _scene()
    J = sc.modes.Nx * sc.modes.Ny
    tau0, T = sc.motion.tau0, sc.motion.T
    f = rhs_factory(sc, lambda t: tau0 * np.sin(2 * np.pi * t / T) if t <= T else 0.0)
    te = np.linspace(0.0, sc.time.t_end, sc.time.n_out)
    t0 = time.thread_time()
    sol = solve_ivp(f, (0.0, sc.time.t_end), np.zeros(2 * (J + 1)), method="DOP853", rtol=RTOL, atol=ATOL,
                    t_eval=te)
    cpu = time.thread_time() - t0
    tip = runtime.tip_shape(sc.modes.Nx, sc.modes.Ny)
    return {"cpu_s": cpu, "nfev": int(sol.nfev), "peak": float(np.abs(sol.y[1:J + 1].T @ tip).max()),
            "status": "ok" if sol.success else sol.message}


def _pydy_factory(copy: bool):
    def make(sc, tau):
        from pydy_model import build, constants
        pm = build(sc.modes.Nx, sc.modes.Ny, "hoc")
        p, r = constants(sc.plate, sc.hub), np.zeros(1)

        def f(t, x):
            r[0] = tau(t)
            out = pm.rhs(x, t, r, p)
            return out.copy() if copy else out
        return f
    return make


def _numpy_factory(sc, tau):
    from numpy_fast import FastNumpyModel
    nm = FastNumpyModel(sc.configuration, sc.modes.Nx, sc.modes.Ny, "hoc")
    J = nm.J

    def f(t, y):
        return np.concatenate([y[J + 1:], nm.accelerations(y[1:J + 1], y[J + 2:], y[J + 1], tau(t))])
    return f


def run(pydy: bool = True) -> dict:
    _ours()                                           # build + warm up
    rounds = {"ours": [], "ours_scipy": [], "pydy": []}
    for _ in range(3):
        rounds["ours"].append(_ours())
        if pydy:
            rounds["pydy"].append(_solve_ivp(_pydy_factory(True)))
        print("simulate: round done", file=sys.stderr, flush=True)
    rounds["ours_scipy"].append(_ours("scipy-dop853"))
    rounds["numpy"] = [_solve_ivp(_numpy_factory)]
    if pydy:
        rounds["pydy_no_copy"] = [_solve_ivp(_pydy_factory(False))]
    out = {"rtol": RTOL, "atol": ATOL, "scene": "scenes/torque60_hoc.toml", "runs": {}}
    for name, rs in rounds.items():
        if not rs:
            continue
        out["runs"][name] = {"cpu_s": statistics.median(r["cpu_s"] for r in rs), "nfev": rs[-1]["nfev"],
                             "peak": rs[-1]["peak"], "status": rs[-1]["status"], "rounds": rs}
    return out


NAMES = {"ours": "ours: runtime.simulate (C DOP853 + C rhs)",
         "ours_scipy": "our C rhs under SciPy's DOP853 stepper",
         "pydy": "PyDy rhs under solve_ivp(DOP853), result copied",
         "pydy_no_copy": "PyDy rhs under solve_ivp(DOP853), PyDy's returned array as is",
         "numpy": "NumPy (pre-contracted, BLAS) rhs under solve_ivp(DOP853)"}


def markdown(res: dict) -> str:
    runs = res["runs"]
    ref = runs["ours"]
    rows = []
    for name, r in runs.items():
        rows.append([NAMES[name], f"{r['cpu_s']:.2f}", r["nfev"], f"{r['peak']:.12f}",
                     f"{abs(r['peak'] - ref['peak']):.1e}", f"**{r['cpu_s'] / ref['cpu_s']:.1f}x**",
                     len(r["rounds"])])
    return "\n".join([
        "## Time-domain simulation", "",
        f"Scene `{res['scene']}` (3x4 modes, `hoc`, 6 s, 2001 output samples), rtol = {res['rtol']:g}, "
        f"atol = {res['atol']:g}, DOP853 in every row; CPU time of the calling thread, median of the rounds. "
        "Peak = largest |w(a, b/2)| over the output samples.", "",
        table(["integration", "CPU [s]", "RHS evals", "peak tip [m]", "|peak - ours|", "slower than ours",
               "rounds"], rows), "",
        "PyDy's generated right-hand side returns the same preallocated array on every call; "
        "`solve_ivp` keeps references to earlier results (DOP853's dense output evaluates extra stages), "
        "so without a copy the steps are computed from overwritten derivatives (last PyDy row).", ""])


if __name__ == "__main__":
    r = run()
    print(markdown(r))
