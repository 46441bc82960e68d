"""Integrator drivers of a time-domain run: the C integrator and SciPy's.

* :func:`integrate_c`: ``dopri5`` and ``dop853`` of ``csrc/ode.c`` calling the C
  right-hand side directly (no Python per step), in exactly resumed pauses
  (:func:`pause_steps`, a count fixed by the mode number, never by the clock)
  so that progress is shown and a stop signal is noticed;
* :func:`integrate_scipy`: SciPy's ``OdeSolver`` classes (``SCIPY_METHODS``)
  stepped as ``solve_ivp`` would, with the same C right-hand side; the implicit
  ``radau``/``bdf`` get the analytic Jacobian.

Both return ``(t, Y, status, message, nfev, nstep)`` with the work and
dissipation quadratures as the last two columns of ``Y``, keep every sample
reached (and the last accepted state) when a run ends early, and honour the
same budgets (``integrator.max_steps``, ``integrator.max_wall_time``).
"""
from __future__ import annotations

import time

import numpy as np

from ..plumbing.progress import progress_bar
from ..plumbing.signals import StopFlag
from ..scene.sections import MIN_STEP_REL
from .system import System

__all__ = ["integrate_c", "integrate_scipy", "pause_steps", "C_METHODS", "SCIPY_METHODS", "EXPLICIT_STABILITY"]

#: The C integrator's methods (their ``enum ode_method`` names in ``csrc/ode.h``).
C_METHODS = {"dopri5": "ODE_DOPRI5", "dop853": "ODE_DOP853"}
#: SciPy's integrators by scene name.
SCIPY_METHODS = {"scipy-rk45": "RK45", "scipy-dop853": "DOP853", "radau": "Radau", "bdf": "BDF"}
#: The explicit methods' right-hand-side evaluations per step and the largest
#: ``|h lambda|`` on the imaginary axis for which they are stable (the highest
#: assumed mode is an undamped oscillation, ``lambda = i omega``).
EXPLICIT_STABILITY = {"dop853": (12, 6.0), "scipy-dop853": (12, 6.0), "dopri5": (6, 3.3), "scipy-rk45": (6, 3.3)}


def pause_steps(J: int) -> int:
    """Steps between two looks at progress and stop signals: about a tenth of a
    second of work at any mode count (an evaluation costs ~ J^2), fixed by J alone."""
    return int(min(4000, max(8, 4e5 / (J + 1) ** 2)))


def _wall_budget_message(seconds: float, t: float) -> str:
    return f"wall-time budget of {seconds:g} s (integrator.max_wall_time) used up at t = {t:.6g} s"


def _interrupt_message(stop: StopFlag, t: float) -> str:
    return f"interrupted by {stop.name} at t = {t:.6g} s"


def integrate_c(system: System, t_out: np.ndarray, integ, progress: bool, stop: StopFlag):
    """C integration in exactly resumed pauses. Returns (t, Y, status, message, nfev, nstep);
    the last two columns of ``Y`` are the quadratures V and D (``csrc/work.h``)."""
    ffi, lib = system.ffi, system.lib
    n = system.n + 2                         # the motion, the work quadrature V and the dissipation D
    y = np.concatenate([system.initial_state(), [0.0, 0.0]])
    Y = np.empty((t_out.size, n))
    Y[0] = y
    fsal = np.zeros(n)
    opt = ffi.new("ode_options *")
    opt.method = getattr(lib, C_METHODS[integ.method])
    opt.rtol, opt.atol, opt.h0, opt.max_step = integ.rtol, integ.atol, 0.0, integ.max_step
    opt.min_step_rel = MIN_STEP_REL
    opt.pause_steps = pause_steps(system.J)
    opt.fsal = ffi.cast("double *", fsal.ctypes.data)
    st = ffi.new("ode_stats *")
    k, t = 1, float(t_out[0])
    status, message = "ok", ""
    t_wall = time.perf_counter()
    bar = _progress(t_out[-1], progress)
    yp = ffi.cast("double *", y.ctypes.data)
    try:
        while k < t_out.size:
            left = integ.max_steps - st.nstep
            if left <= 0:
                status, message = system.ending(lib.ODE_MAX_STEPS, 0, t)
                break
            opt.max_steps = left
            rows = lib.work_integrate(system.wctx, t, yp, t_out.size - k,
                                        ffi.cast("const double *", t_out[k:].ctypes.data),
                                        ffi.cast("double *", Y[k:].ctypes.data), opt, st)
            k += max(int(rows), 0)
            bar.update(st.t - t)
            t = st.t
            opt.resume = 1
            if st.status not in (lib.ODE_OK, lib.ODE_PAUSED):
                status, message = system.ending(st.status, st.code, st.t, y)
                break
            if stop:
                status, message = "interrupted", _interrupt_message(stop, t)
                break
            if integ.max_wall_time and time.perf_counter() - t_wall > integ.max_wall_time and k < t_out.size:
                status, message = "stopped", _wall_budget_message(integ.max_wall_time, t)
                break
    finally:
        bar.close()
    if status != "ok" and st.t > t_out[k - 1]:          # keep the last accepted state too
        return (np.concatenate([t_out[:k], [st.t]]), np.vstack([Y[:k], y[None, :]]), status, message,
                st.nfev, st.nstep)
    return t_out[:k], Y[:k], status, message, st.nfev, st.nstep


def integrate_scipy(system: System, t_out, integ, progress: bool, stop: StopFlag):
    """SciPy's OdeSolver (``SCIPY_METHODS``) stepped here rather than through
    ``solve_ivp``, so that a right-hand-side failure, a budget or a stop signal
    keeps every output sample reached so far (and the last accepted state).
    Output samples come from each step's dense output, as with ``solve_ivp(t_eval=)``.
    The quadratures (work V, dissipation D) are more states, as in the C path
    (SciPy's error norm cannot leave them out, so here they steer the steps too).
    Returns (t, Y, status, message, nfev, nstep); the last two columns of ``Y`` are V and D."""
    import scipy.integrate

    lib = system.lib
    nfev = [0]
    failure = {}

    class _Stop(Exception):
        pass

    def f(t, y):
        nfev[0] += 1
        code, d = system.rhs_with_work(t, y)
        if code:
            failure.update(t=t, code=code)
            raise _Stop
        return d

    def jac(t, y):
        code, J = system.jacobian_with_work(t, y)
        if code:
            failure.update(t=t, code=code)
            raise _Stop
        return J

    y0 = np.concatenate([system.initial_state(), [0.0, 0.0]])    # the motion, V and D
    implicit = {"jac": jac} if integ.method in ("radau", "bdf") else {}
    ts, Ys = [float(t_out[0])], [y0]
    last = None                      # last accepted (t, y) beyond the last output sample
    status, message, nstep, k = "ok", "", 0, 1
    t_now = float(t_out[0])
    t_wall = time.perf_counter()
    bar = _progress(t_out[-1], progress)
    try:
        solver = getattr(scipy.integrate, SCIPY_METHODS[integ.method])(
            f, float(t_out[0]), y0, float(t_out[-1]), rtol=integ.rtol, atol=integ.atol,
            max_step=integ.max_step or np.inf, **implicit)
        while solver.status == "running":
            if nstep >= integ.max_steps:
                status, message = system.ending(lib.ODE_MAX_STEPS, 0, t_now)
                break
            if integ.max_wall_time and time.perf_counter() - t_wall > integ.max_wall_time:
                status, message = "stopped", _wall_budget_message(integ.max_wall_time, t_now)
                break
            if stop:
                status, message = "interrupted", _interrupt_message(stop, t_now)
                break
            t_prev = solver.t
            msg = solver.step()
            if solver.status == "failed":
                y = np.asarray(solver.y)
                why = system.mass_diagnosis(y)
                tip = system.tip_of(y)
                status = "diverged" if why or abs(tip) > system.scene.body.length else "failed"
                message = f"{SCIPY_METHODS[integ.method]} stopped at t = {solver.t:.6g} s: {msg}"
                message += f"; {why}" if why else ""
                break
            nstep += 1
            t_now = solver.t
            bar.update(solver.t - t_prev)
            j = int(np.searchsorted(t_out, solver.t, side="right"))
            if j > k:
                rows = solver.dense_output()(t_out[k:j]).T
                ts.extend(t_out[k:j].tolist())
                Ys.extend(rows)
                k = j
            last = (solver.t, np.array(solver.y)) if solver.t > ts[-1] else None
    except _Stop:
        status, message = system.ending(lib.ODE_RHS_FAILED, failure["code"], failure["t"])
    finally:
        bar.close()
    n = min(len(ts), len(Ys))
    ts, Ys = ts[:n], Ys[:n]
    if status != "ok" and last is not None and last[0] > ts[-1]:   # keep the last accepted state too
        ts.append(float(last[0]))
        Ys.append(last[1])
    return np.asarray(ts), np.vstack(Ys), status, message, nfev[0], nstep


def _progress(total: float, enabled: bool):
    """Progress over simulated time (a terminal only, runs longer than a few seconds)."""
    return progress_bar(float(total), enabled, "s(sim)",
                        "{l_bar}{bar}| {n:.3g}/{total:.3g} s [{elapsed}<{remaining}]")
