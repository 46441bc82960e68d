"""The ensemble integrator: points of a study per second per core, K at a time
against one at a time.

Scene: the paper's torque pulse (``scenes/torque5_hoc.toml``: free hub,
hoc, DOP853, rtol 1e-8, atol 1e-10, 2001 output samples), its points the
torque amplitudes ``motion.tau0`` spread over 1 .. 8 N m.

* one at a time: the C fast path's bare integration call per point
  (``runtime.transient.integrate.integrate_c`` of the point's ``System``, the
  call ``runtime.simulate`` makes; model built once, thread CPU time);
* ensemble: ``runtime.native.ensemble.Ensemble.run`` of all the points with K
  lanes (the call ``runtime.transient.ensemble.simulate_many`` makes; thread CPU).

Every ensemble run is checked against the one-at-a-time run of each point
(``identical``: the same bits of every output sample; else the largest tip
difference relative to the peak).  Headline: 64 points at 3x4 modes over the
scene's 6 s; scaling: K = 1, 2, 4, 8, 16 at 2x2, 3x4 and 5x5 modes with 16
points over the first ``SCALING_T_END`` seconds.  BLAS is pinned to one thread.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from common import machine, table  # benchmarks/ on sys.path when run directly

HEADLINE = {"modes": (3, 4), "points": 64, "lanes": (4, 8, 16)}
SCALING = {"modes": ((2, 2), (3, 4), (5, 5)), "lanes": (1, 2, 4, 8, 16), "points": 16}
SCALING_T_END = 1.0


def _case(modes, points: int, t_end: float | None):
    from runtime.scene.scene import load_scene
    from runtime.transient.simulate import model_for
    from common import ROOT
    sc = load_scene(str(ROOT / "scenes" / "torque5_hoc.toml")).replace({"modes.Nx": modes[0], "modes.Ny": modes[1]})
    if t_end is not None:
        sc = sc.replace({"time.t_end": t_end, "time.n_out": int(round(2000 * t_end / 6.0)) + 1})
    scenes = [sc.replace({"motion.tau0": float(v)}) for v in np.linspace(1.0, 8.0, points)]
    return sc, scenes, model_for(sc)


def _one_at_a_time(scenes, model):
    from runtime.transient.integrate import integrate_c
    from runtime.transient.system import System
    t_out = np.linspace(0.0, scenes[0].time.t_end, scenes[0].time.n_out)
    out = []
    t0 = time.thread_time()
    for s in scenes:
        out.append(integrate_c(System(s, model), t_out, s.integrator, False, None))
    return time.thread_time() - t0, out


def _ensemble(scenes, model, lanes, refs):
    from runtime.native.ensemble import Ensemble
    from runtime.scene.sections import MIN_STEP_REL
    from runtime.transient.drive import Drive
    from runtime.transient.system import DIVERGENCE_LENGTHS, System
    ens = Ensemble(model, lanes)                      # compiled (cached) before the clock starts
    sc = scenes[0]
    i = sc.integrator
    t_out = np.linspace(0.0, sc.time.t_end, sc.time.n_out)
    y0 = np.array([System(s, model).initial_state() for s in scenes])
    drives = [Drive(s.motion, ens.module) for s in scenes]
    t0 = time.thread_time()
    out = ens.run(y0, [d.struct for d in drives], t_out, rtol=i.rtol, atol=i.atol, max_step=i.max_step,
                  min_step_rel=MIN_STEP_REL, max_steps=i.max_steps, max_tip=DIVERGENCE_LENGTHS * sc.body.length)
    cpu = time.thread_time() - t0
    identical, worst = True, 0.0
    tip = model.tip_shape()
    J = model.J
    for k, ref in enumerate(refs):
        Y, R = out["Y"][k], ref[1]
        identical &= Y.shape == R.shape and np.array_equal(Y[:, :-1], R[:, :-1])
        a, b = Y[:, 1:J + 1] @ tip, R[:, 1:J + 1] @ tip
        worst = max(worst, float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    same_counts = all(int(out["nfev"][k]) == int(r[4]) and int(out["nstep"][k]) == int(r[5]) for k, r in enumerate(refs))
    return {"lanes": ens.lanes, "cpu": cpu, "identical": bool(identical), "tip_rel_diff": worst,
            "same_counts": same_counts, "utilization": out["lane_evals"] / (out["batches"] * ens.lanes)}


def _measure(modes, points, lanes_list, t_end):
    sc, scenes, model = _case(modes, points, t_end)
    for k in lanes_list:                               # compile before any clock
        from runtime.native.ensemble import Ensemble
        Ensemble(model, k)
    base, refs = _one_at_a_time(scenes, model)
    rows = [_ensemble(scenes, model, k, refs) for k in lanes_list]
    for r in rows:
        r["speedup"] = base / r["cpu"]
    print(f"ensemble: {modes[0]}x{modes[1]} done", file=sys.stderr, flush=True)
    return {"modes": list(modes), "points": points, "t_end": sc.time.t_end, "scheme": model.scheme,
            "baseline_cpu": base, "rows": rows}


def run(headline: dict | None = None, scaling: dict | None = None) -> dict:
    """Measure the headline case and the scaling table (see the module docstring).

    Returns
    -------
    dict
        ``headline``: the 64-point case; ``scaling``: one entry per mode count; each with the
        one-at-a-time CPU seconds and per K: CPU seconds, speedup, lane utilization, whether
        every point's samples are the same bits, the largest tip difference relative to the peak.
    """
    from runtime.plumbing.threads import limit_blas_threads
    limit_blas_threads(1)
    h = dict(HEADLINE, **(headline or {}))
    s = dict(SCALING, **(scaling or {}))
    res = {"headline": _measure(h["modes"], h["points"], h["lanes"], None),
           "scaling": [_measure(m, s["points"], s["lanes"], s.get("t_end", SCALING_T_END)) for m in s["modes"]]}
    res["machine"] = machine()
    return res


def markdown(res: dict) -> str:
    """The benchmark's section of ``docs/benchmarks.md`` from the results of :func:`run`."""
    h = res["headline"]
    out = ["## The ensemble integrator", "",
           f"{h['points']} points of the torque pulse (`scenes/torque5_hoc.toml`, tau0 = 1 .. 8 N m) at "
           f"{h['modes'][0]}x{h['modes'][1]} modes over {h['t_end']:g} s, thread CPU seconds, one at a time "
           f"(the bare C integration call of `runtime.simulate`: {h['baseline_cpu']:.2f} s, "
           f"{h['points'] / h['baseline_cpu']:.2f} points/s) against the ensemble integrator with K lanes. "
           f"{res['machine']}.", ""]
    rows = [[r["lanes"], f"{r['cpu']:.2f}", f"{h['points'] / r['cpu']:.2f}", f"**{r['speedup']:.2f}x**",
             f"{r['utilization']:.2f}", "yes" if r["identical"] else f"no ({r['tip_rel_diff']:.1e})",
             "yes" if r["same_counts"] else "no"] for r in h["rows"]]
    out.append(table(["K", "CPU [s]", "points/s", "vs one at a time", "lane use", "same bits", "same counts"], rows))
    out += ["", f"Scaling: {res['scaling'][0]['points']} points over the first {res['scaling'][0]['t_end']:g} s; "
            "gain = one-at-a-time CPU / ensemble CPU (lane use in brackets).", ""]
    ks = [r["lanes"] for r in res["scaling"][0]["rows"]]
    rows = []
    for c in res["scaling"]:
        rows.append([f"{c['modes'][0]}x{c['modes'][1]}", c["scheme"], f"{c['baseline_cpu']:.2f}"]
                    + [f"{r['speedup']:.2f}x ({r['utilization']:.2f})" + ("" if r["identical"] else " *")
                       for r in c["rows"]])
    out.append(table(["modes", "one-at-a-time scheme", "one at a time [s]"] + [f"K = {k}" for k in ks], rows))
    out += ["", "\\* not the same bits as the one-at-a-time run (its model uses another contraction scheme "
            "or mass solve): within the tolerance, see `tip_rel_diff` in the results."]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    import json
    r = run()
    print(markdown(r))
    print(json.dumps(r, indent=1), file=sys.stderr)
