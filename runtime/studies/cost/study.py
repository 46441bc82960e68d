"""What accuracy costs in time: a measured fidelity ladder for one scene.

``cost(scene) -> CostReport`` runs a time-domain scene over a ladder of
configurations - model order (``zero``, ``foac``, ``hoc``, ``exact``), assumed modes,
tolerance ``rtol`` and integrator - and compares every run with one
*reference* run (the highest fidelity of the ladder) on the scene's own output
grid ``np.linspace(0, t_end, n_out)``.  It reports, per configuration:

* ``peak_err``: relative error of the peak tip deflection ``max |w(a, b/2)|``;
* ``rms_err``: RMS of ``w_tip - w_tip_ref`` over the run, relative to the RMS
  of ``w_tip_ref``;
* ``peak_err_int``, ``rms_err_int``: the same against a tight run of the *same*
  model (order and modes): the integration error alone (a work-precision
  diagram of integrators must not be swamped by the mode-truncation error);
* ``energy_drift`` (free hub) and ``power_balance`` from the run's ``checks``;
* the median integration wall time (``wall``) and CPU time (``cpu``) of
  ``repeats`` runs, the right-hand-side evaluations, and for the explicit C
  methods ``h_omega``: mean step times the highest linearized frequency of
  the assumed modes (above ~1 the steps are set by stability, not by the
  tolerance);
* ``status``: ``ok``, ``diverged`` (with ``t_stop``: a diverging model is a
  result, shown, not dropped; a run whose tip passes ``DIVERGENCE_LENGTHS``
  body lengths counts as diverged there even if a SciPy integrator went on)
  or ``skipped`` (its estimated time exceeded the per-run ``budget``; the
  estimate is kept).

The reference (the richest order of the ladder, ``exact`` by default, at the
largest mode count of the ladder, ``ref_method``
at ``ref_rtol``) is checked by one more step up in modes (``Nx+1 x Ny+1``)
and one more step down in tolerance (``ref_rtol / 10``): their changes of the
result are the reference's *uncertainty*, printed next to the smallest error
reported.  The advice (``CostReport.cheapest``) counts a configuration as
meeting a tolerance only if ``error + uncertainty <= tolerance``, and
``cost(..., tolerance=...)`` re-runs the advised configuration to confirm it.

``cost_scaling(scene)`` measures the cost per model order versus ``J``: one C
right-hand-side evaluation, the coefficient-array setup (``build_model`` after
clearing the coefficient caches; the kernel itself was compiled before, so
the setup contains no compile) and the memory of the coefficient arrays.

Compiles: every kernel the ladder may run (each order at each mode count of
the ladder and of the scaling, the reference order one mode step up) is
compiled first, ``jobs`` at a time in the worker processes, before any pilot
or timed run (:func:`runtime.studies.execution.prepare_kernels`).  The compile
time is reported on its own (``CostReport.kernels``, the table, the JSON); no
run's time or pilot estimate contains a compile, so a ladder is the same on
an empty and on a warm kernel cache, up to timing noise.

Timing: ``jobs`` configurations run at a time, one per core (default
``min(2, cores)``; ``jobs=1`` times strictly one at a time); the report notes
it, the CPU steal of the machine during the ladder (a VM's lost time), and
``cpu_share`` (CPU time / wall time of a run: below ~0.9 the core was shared).
``clock="cpu"`` ranks and plots by integration CPU time instead of wall time,
the steadier measure on a busy machine.  Configurations whose first run is long are repeated
fewer times (at least once) so that a ladder stays within its ``budget``; the
CSV has the count for every row.

Files (``CostReport.write``): ``<prefix>.csv`` (all runs), ``<prefix>.json``
(summary, reference convergence, advice), ``<prefix>_scaling.csv`` and PNG
figures (``runtime.plots.cost``): work-precision diagrams, the mode ladder,
the stability floor of the explicit methods and the cost scaling.
"""
from __future__ import annotations

import dataclasses
import math
import os
import time

import numpy as np

from derive.effects import ORDERS

from ...scene.scene import Scene
from ...plumbing.signals import Interrupted, StopFlag, signal_name, stop_requests
from ...model.coefficients import coefficient_arrays
from ...native.kernels import build_model
from ..execution import prepare_kernels, run_tasks


from .report import (Advice, CostReport, Scaling, _cpu_ticks, _g, _run_key, _steal,  # noqa: F401
                          machine_info)
from .ladder import (ALL_METHODS, BEAM_MODES, C_METHODS, CSV_COLUMNS, EXPLICIT_METHODS, IMPLICIT_METHODS,  # noqa: F401
                     OUTPUTS, STABILITY, Config, Ladder, Run, _chain, _is_beam, _omega_max, timed_simulation,
                     configure, errors, mode_step, run_config)

__all__ = ["Config", "Ladder", "Run", "Advice", "CostReport", "Scaling", "cost", "cost_scaling", "run_config",
           "configure", "errors", "machine_info", "OUTPUTS", "EXPLICIT_METHODS", "IMPLICIT_METHODS"]


# ---------------------------------------------------------------------------
# The ladder
# ---------------------------------------------------------------------------


def cost(scene: Scene, tolerance: float | None = None, output: str = "peak", *, ladder: Ladder | None = None,
         quick: bool = False, repeats: int = 3, jobs: int | None = None, scaling: bool = True,
         scaling_modes=None, verify: bool = True, clock: str = "wall", log=None,
         stop: StopFlag | None = None) -> CostReport:
    """What accuracy costs in time: the fidelity ladder of a time scene (module docstring).

    Parameters
    ----------
    scene : Scene
        A ``kind = "time"`` scene starting from rest (its modes are changed).
    tolerance : float, optional
        A relative error to meet, in (0, 1): ``report.advice`` is then the
        cheapest configuration meeting it (error + reference uncertainty).
    output : {"peak", "rms"}
        The error measure: peak tip deflection, or the RMS of the tip history.
    ladder : Ladder, optional
        The configurations (default ``Ladder.default()``, or ``Ladder.quick()``).
    quick : bool
        The small ladder (1-2 minutes on the paper's scenes instead of 10-15).
    repeats : int
        Timed runs per configuration; the median is reported.
    jobs : int, optional
        Runs at a time, one per core (default ``min(2, cores)``; 1 times strictly
        one at a time).
    scaling : bool
        Also measure the cost per right-hand side against the mode count.
    scaling_modes : sequence of (int, int), optional
        The mode counts of that measurement.
    verify : bool
        Re-run the advised configuration to confirm its error.
    clock : {"wall", "cpu"}
        The time the advice and the figures use (integration CPU time is the
        steadier measure on a shared machine).
    log : callable, optional
        Receives one-line progress messages (e.g. ``print``).
    stop : StopFlag, optional
        A flag of the caller's to share: a stop signal (Ctrl-C, SIGTERM, SIGHUP)
        sets it and ends the ladder early (``report.stop_signal``).

    Returns
    -------
    CostReport
        Every run with its errors [relative] and times [s], the reference and its
        uncertainty, the advice, the kernels compiled before the first run
        (``kernels``); ``.write(folder)`` writes its files.

    Raises
    ------
    Interrupted
        A stop signal arrived before the reference run had finished: there is
        nothing to compare (the kernels compiled so far stay in the kernel cache).
    """
    if scene.kind != "time":
        raise ValueError(f"scene {scene.name!r} is a {scene.kind} scene: the cost ladder needs a time scene")
    if output not in OUTPUTS:
        raise ValueError(f"output must be one of {OUTPUTS}, not {output!r}")
    if clock not in ("wall", "cpu"):
        raise ValueError(f"clock must be 'wall' or 'cpu', not {clock!r}")
    ladder = (ladder or (Ladder.quick() if quick else Ladder.default())).for_scene(scene)
    if jobs is None:
        jobs = min(2, machine_info()["cores"])
    say = log or (lambda *_: None)
    t_start = time.perf_counter()
    machine = machine_info()
    ticks = _cpu_ticks()
    scaled_modes = _scaling_modes(scene, scaling_modes or ladder.scaling_modes) if scaling else None
    with stop_requests(stop) as stop:
        # every kernel first, in the workers: no pilot or timed run may contain a compile
        kernels = prepare_kernels(_kernel_scenes(scene, ladder, scaled_modes or ()), jobs, log=say, stop=stop)
        say(kernels.text())
        full = ladder
        try:
            ladder, notes, dropped = _choose_reference(scene, ladder, say, stop)
        except Interrupted as e:
            raise Interrupted(e.signum, "while choosing the reference (its pilot runs); nothing was measured "
                                        "and nothing written") from None
        runs, scaled, stopped = _run_ladder(scene, ladder, repeats, jobs, scaled_modes, say, stop, notes)
        runs += _dropped_runs(full, dropped)
        runs.sort(key=_run_key)
        machine["steal"] = _steal(ticks, _cpu_ticks())
        try:
            machine["load_average_1min_end"] = os.getloadavg()[0]
        except OSError:
            pass
        report = CostReport(scene, ladder, runs, repeats, jobs, machine, clock=clock, notes=notes,
                            stop_signal=stopped, kernels=kernels)
        _score(report)
        Om = report.reference.Omega_max if np.isfinite(report.reference.Omega_max) else 0.0
        for (nx, ny) in sorted({(r.config.Nx, r.config.Ny) for r in runs}, key=lambda m: m[0] * m[1]):
            report.omega_max[f"{nx}x{ny}"] = _omega_max(scene, Config("hoc", nx, ny, "dop853", 1e-3), Om)
        report.scaling = scaled
        if tolerance is not None:
            report.advice = report.cheapest(tolerance, output)
            if verify and not stop:
                _verify(report, stop)
        if stop and report.stop_signal is None:      # a stop signal while the ladder was finishing
            report.stop_signal = stop.signum
    report.elapsed = time.perf_counter() - t_start
    return report


def _run_ladder(scene: Scene, ladder: Ladder, repeats: int, jobs: int, scaling_modes, say,
                stop: StopFlag, notes: list) -> tuple[list[Run], Scaling | None, int | None]:
    """The reference chain, the same-model runs, the mode chains, the tolerance sweep
    (and the cost scaling), ``jobs`` at a time.  Returns (runs, scaling, the signal
    that stopped the ladder early or None).

    Raises :class:`Interrupted` when a stop signal arrives before the reference run finished."""
    budget, pilot = ladder.budget, ladder.pilot
    refs = ladder.reference_configs()
    tasks = [("ref", scene, cfg, role, repeats if role == "reference" else 1, budget, ladder.ref_limit)
             for role, cfg in refs.items()]
    tasks += [("one", scene, cfg, "model-ref", 1, None, 0) for cfg in ladder.model_ref_configs()]
    chains = ladder.mode_chains()
    sweep = [c for c in ladder.sweep_configs() if not any(c in ch for ch in chains)]
    tasks += [("chain", scene, ch, "ladder", repeats, budget, pilot) for ch in chains]
    tasks += [("one", scene, cfg, "ladder", repeats, budget, pilot) for cfg in sweep]
    if scaling_modes is not None:
        tasks.insert(3, ("scaling", scene, {"orders": ladder.orders, "modes": scaling_modes}, "", 0, None, 0))
    say(f"cost ladder of {scene.name}: {len(sweep) + sum(map(len, chains))} configurations and "
        f"{len(refs) + len(ladder.model_ref_configs())} reference runs, reference {refs['reference'].label}, "
        f"budget {budget:g} s per run, repeats {repeats}, jobs {jobs}")
    runs: list[Run] = []
    scaled = []
    total = sum(len(t[2]) if t[0] == "chain" else 1 for t in tasks if t[0] != "scaling")

    def take(out):
        if isinstance(out, Scaling):
            scaled.append(out)
            return
        for r in out:
            runs.append(r)
            say(f"  [{len(runs)}/{total}] {r.role:9s} {r.config.label:36s} {r.status:8s} "
                f"{_g(r.wall)} s" + (f"  ({r.message[:70]})" if r.status != "ok" else ""))

    stopped = None
    try:
        run_tasks(_task, tasks, jobs, on_result=lambda _, out: take(out), stop=stop)
    except Interrupted as e:
        stopped = e.signum
        if not any(r.role == "reference" for r in runs):
            raise Interrupted(stopped, "before the reference run of the cost ladder finished; "
                              "nothing to compare, nothing written") from None
        notes.append(f"stopped by {signal_name(stopped)} after {len(runs)} of {total} runs: the ladder "
                     "is incomplete (the runs shown are the ones that finished)")
        say(notes[-1])
    return runs, (scaled[0] if scaled else None), stopped


def _dropped_runs(full: Ladder, dropped: list) -> list[Run]:
    """The mode ladder above the reference: shown as skipped, not run."""
    out = []
    for m, est in dropped:
        for ch in full.mode_chains():
            for cfg in ch:
                if (cfg.Nx, cfg.Ny) == m:
                    out.append(Run(cfg, status="skipped", estimate=float("nan"),
                                   message=f"above the reference modes: a {full.reference_order} {m[0]}x{m[1]} "
                                           f"reference was estimated at {_g(est)} s > ref_budget "
                                           f"{full.ref_budget:g} s"))
    return out


def _verify(report: CostReport, stop: StopFlag) -> None:
    """Re-run the advice (:meth:`CostReport.verify`); a stop signal meanwhile leaves it unverified."""
    try:
        report.verify(report.advice, stop=stop)
    except Interrupted as e:
        report.notes.append(f"stopped by {signal_name(e.signum)} while re-running the advised configuration: "
                            "the advice is not verified")


def _scaling_modes(scene: Scene, modes) -> tuple:
    """The mode counts of the cost scaling (default: a beam's or a plate's range)."""
    if modes is not None:
        return tuple(tuple(m) for m in modes)
    if _is_beam(scene):
        return tuple((n, 1) for n in (2, 4, 6, 8, 12, 16))
    return ((1, 1), (2, 2), (3, 3), (3, 4), (4, 4), (5, 5), (6, 6), (7, 7), (8, 8))


def _kernel_scenes(scene: Scene, ladder: Ladder, scaling_modes) -> list[Scene]:
    """One scene per kernel the ladder may run: every order at every mode count of
    the ladder (and the sweep's), the reference order one mode step above each
    reference candidate, and the cost scaling's mode counts."""
    J = lambda m: m[0] * m[1]  # noqa: E731
    modes = set(ladder.modes) | {tuple(ladder.sweep_modes)} | set(scaling_modes)
    pairs = {(o, m) for o in ladder.orders for m in modes}
    ref = ladder.reference_order
    pairs |= {(ref, mode_step(m)) for m in set(ladder.modes) | {tuple(ladder.sweep_modes)}
              if J(m) >= J(ladder.sweep_modes)}
    return [configure(scene, Config(o, m[0], m[1], "dop853", ladder.ref_rtol)) for o, m in sorted(pairs)]


def _task(args):
    """Worker entry (module level: picklable for process pools)."""
    kind, scene, payload, role, repeats, budget, pilot = args
    if kind == "scaling":
        return cost_scaling(scene, **payload)
    if kind == "chain":
        return _chain(scene, payload, role, repeats, budget, pilot)
    if kind == "ref":       # no pilot, no skip; repeated while the repeats fit in the budget; pilot = time limit
        return [run_config(scene, payload, role=role, repeats=repeats, budget=None, pilot=0, repeat_budget=budget,
                           limit=pilot)]
    return [run_config(scene, payload, role=role, repeats=repeats, budget=budget, pilot=pilot)]


def _estimate(scene: Scene, cfg: Config, pilot: float, guard: float | None, stop: StopFlag) -> float:
    """Wall time of a full run estimated from a pilot over the first ``pilot`` of
    the interval (inf when the pilot is stopped by ``guard`` or does not finish)."""
    n_p = max(3, int(round((scene.time.n_out - 1) * pilot)) + 1)
    t_p = scene.time.t_end * (n_p - 1) / (scene.time.n_out - 1)
    timed = timed_simulation(configure(scene, cfg, t_end=t_p, n_out=n_p), guard=guard, stop=stop)
    res = timed.result
    if timed.over or res.status != "ok":
        return float("inf")
    return res.wall_time * scene.time.t_end / t_p


def _choose_reference(scene: Scene, ladder: Ladder, say, stop: StopFlag) -> tuple[Ladder, list[str], list]:
    """The reference's method (cheapest of ``ref_methods`` unless given) and
    modes (the largest of the ladder whose estimate fits ``ref_budget``).
    Returns the ladder with ``ref_method`` set and ``modes`` cut at the
    reference, notes, and the dropped modes with the estimate that dropped them."""
    if ladder.ref_method and not ladder.ref_budget:
        return ladder, [], []
    J = lambda m: m[0] * m[1]  # noqa: E731
    order = ladder.reference_order
    sweep = tuple(ladder.sweep_modes)
    cands = sorted({tuple(m) for m in ladder.modes if J(m) >= J(sweep)} | {sweep}, key=lambda m: (J(m), m),
                   reverse=True)
    methods = (ladder.ref_method,) if ladder.ref_method else ladder.ref_methods
    guard = 3 * ladder.ref_budget * ladder.pilot if ladder.ref_budget else None
    notes, chosen, best, est_chosen = [], cands[-1], methods[0], float("nan")
    estimates = {}
    for m in cands:
        ests = {meth: _estimate(scene, Config(order, m[0], m[1], meth, ladder.ref_rtol), ladder.pilot, guard, stop)
                for meth in methods}
        meth = min(ests, key=ests.get)
        estimates[m] = ests[meth]
        notes.append(f"reference candidate {order} {m[0]}x{m[1]} rtol {ladder.ref_rtol:g}: estimated "
                     + ", ".join(f"{k} {_g(v)} s" if math.isfinite(v) else
                                 f"{k} > {_g(guard / ladder.pilot) if guard else '?'} s (pilot stopped)"
                                 for k, v in ests.items()))
        say("  " + notes[-1])
        if not ladder.ref_budget or ests[meth] <= ladder.ref_budget or m == cands[-1]:
            chosen, best, est_chosen = m, meth, ests[meth]
            break
    notes.append(f"reference: {order} {chosen[0]}x{chosen[1]} {best} rtol {ladder.ref_rtol:g} "
                 f"(estimated {_g(est_chosen)} s" + (f", budget {ladder.ref_budget:g} s)" if ladder.ref_budget else ")"))
    dropped = [(tuple(m), estimates.get(tuple(m), float("nan"))) for m in ladder.modes if J(m) > J(chosen)]
    keep = tuple(m for m in ladder.modes if J(m) <= J(chosen))
    if tuple(chosen) not in {tuple(m) for m in keep}:
        keep = keep + (tuple(chosen),)
    return dataclasses.replace(ladder, modes=keep, ref_method=best), notes, dropped


def _score(report: CostReport) -> None:
    """Errors of every run against the reference, and against the same-model runs."""
    ref = report.reference
    if not ref.ok:
        raise RuntimeError(f"the reference run {ref.config.label} did not finish: {ref.status} {ref.message}")
    n = ref.tip.size
    model_refs = {(r.config.order, r.config.Nx, r.config.Ny): r for r in report.by_role("model-ref") if r.ok}
    same_model = {(report.ladder.reference_order,) + report.ladder.reference_modes: ref}
    for r in report.runs:
        if r.role == "reference":
            r.peak_err = r.rms_err = 0.0
        if not r.ok or r.tip is None or r.tip.size != n or r.role == "reference":
            continue
        r.peak_err, r.rms_err = errors(r.tip, ref.tip)
        key = (r.config.order, r.config.Nx, r.config.Ny)
        mref = model_refs.get(key) or same_model.get(key)
        if mref is not None and mref is not r and mref.tip.size == n and r.role != "model-ref":
            r.peak_err_int, r.rms_err_int = errors(r.tip, mref.tip)


# ---------------------------------------------------------------------------
# Cost scaling versus J
# ---------------------------------------------------------------------------


def _rhs_time(scene: Scene, model, target: float = 0.05) -> tuple[float, int]:
    """Seconds per C right-hand-side evaluation (the system_time_rhs loop)."""
    from ...transient.system import System
    s = System(scene, model)
    y = np.ascontiguousarray(s.initial_state() + 1e-3)
    d = np.empty_like(y)
    yp, dp = model.ffi.cast("const double *", y.ctypes.data), model.ffi.cast("double *", d.ctypes.data)
    n = 10
    while True:
        t = model.lib.system_time_rhs(s.ctx, 0.5, yp, dp, n)
        if t > target or n > 1 << 24:
            break
        n = int(n * min(100.0, max(2.0, 1.5 * target / max(t, 1e-9))))
    best = t / n
    for _ in range(2):
        best = min(best, model.lib.system_time_rhs(s.ctx, 0.5, yp, dp, n) / n)
    return best, n


def cost_scaling(scene: Scene, orders=ORDERS, modes=None) -> Scaling:
    """Right-hand-side time, coefficient setup time and memory versus J per order."""
    from derive import coefficients as DC

    modes = _scaling_modes(scene, modes)
    motion = "prescribed" if scene.motion.prescribed else "free"
    rows = []
    for order in orders:
        for nx, ny in modes:
            coefficient_arrays.cache_clear()
            for cached in (DC.exact, DC.dense, DC.factors):
                cached.cache_clear()
            t0 = time.perf_counter()
            model = build_model(scene.configuration, nx, ny, order=order, motion=motion)
            setup = time.perf_counter() - t0
            arrays = coefficient_arrays(model.variant.structure, model.tensors, nx, ny)
            nbytes = sum(a.nbytes for a in arrays.values() if isinstance(a, np.ndarray))
            sc = configure(scene, Config(order, nx, ny, "dop853", 1e-8))
            t_rhs, n = _rhs_time(sc, model)
            rows.append({"order": order, "Nx": nx, "Ny": ny, "J": nx * ny, "rhs_time": t_rhs, "rhs_evals": n,
                         "setup_time": setup, "coef_bytes": int(nbytes),
                         "n_arrays": sum(isinstance(a, np.ndarray) for a in arrays.values())})
    exps = {}
    for order in orders:
        sel = [r for r in rows if r["order"] == order and r["J"] >= 4]
        if len(sel) >= 2:
            J = np.log([r["J"] for r in sel])
            exps[order] = {k: float(np.polyfit(J, np.log([max(r[k], 1e-30) for r in sel]), 1)[0])
                           for k in ("rhs_time", "setup_time", "coef_bytes")}
    return Scaling(motion, rows, exps)
