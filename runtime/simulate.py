"""Time-domain simulation of a scene.

``simulate(scene)`` builds the kernel variant the scene calls for (its model
order or effect set, and its motion: prescribed ``Omega(t)`` integrates only
``q``; a torque-driven or free hub integrates ``theta`` too), integrates, and
returns a :class:`runtime.result.Result` with named arrays, the physics
checks, a status and the run's provenance.

Integrators (``scene.integrator.method``):

* ``dopri5``, ``dop853``: the C integrator of ``runtime/csrc/ode.c`` calling
  the C right-hand side directly (no Python per step).  It pauses every few
  hundred steps (a count fixed by the mode number, never by the clock) so
  that progress is shown and a stop signal is noticed; a paused run resumes
  exactly, so the trajectory and the step and evaluation counts are the same
  bits however it was split, whatever the load of the machine;
* ``scipy-rk45``, ``scipy-dop853``, ``radau``, ``bdf``: SciPy's ``OdeSolver``
  classes (stepped as ``solve_ivp`` would, keeping the samples reached when a
  run fails or is interrupted) with the same C right-hand side called through
  cffi; the implicit ``radau``/``bdf`` get the analytic Jacobian generated from the derived
  residual Jacobian (``system_jacobian``).

Every method has the same budgets: at most ``integrator.max_steps`` step
attempts and, if set, ``integrator.max_wall_time`` seconds.

A run always ends as a result with one of the statuses of
:data:`runtime.result.STATUSES`: ``ok``; ``diverged`` when the model left its
domain (mass matrix no longer positive definite, tip deflection beyond
``DIVERGENCE_LENGTHS`` body lengths, non-finite state, a step collapse where
the mass matrix is singular or the deflection has left the model's validity);
``failed`` when the integrator could not go on although the model is fine;
``stopped`` when a budget ran out; ``interrupted`` by Ctrl-C, SIGTERM or
SIGHUP.  The trajectory up to that point is kept in every case.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .drive import Drive
from .model import Model, build_model
from .progress import progress_bar
from .provenance import provenance
from .result import UNITS, Result  # noqa: F401  (Result is public here too)
from .scene import Scene, validated
from .scene_sections import MIN_STEP_REL
from .signals import StopFlag, stop_requests

C_METHODS = {"dopri5": 0, "dop853": 1}
SCIPY_METHODS = {"scipy-rk45": "RK45", "scipy-dop853": "DOP853", "radau": "Radau", "bdf": "BDF"}

#: Physics checks are flagged when the relative residual exceeds this many rtol.
CHECK_FACTOR = 1e4

#: A run is stopped as diverged when |w_tip| exceeds this many body lengths:
#: no bounded motion gets there (the model is already outside its validity
#: beyond one length, which the ``deflection_validity`` check reports).
DIVERGENCE_LENGTHS = 10.0


# ode.h status codes
_OK, _RHS_FAILED, _NONFINITE, _STEP_COLLAPSE, _MAX_STEPS, _CHECK_FAILED, _BAD_INPUT, _NO_MEMORY, _PAUSED = range(9)


def _pause_steps(J: int) -> int:
    """Steps between two looks at progress and stop signals: about a tenth of a
    second of work at any mode count (an evaluation costs ~ J^2), fixed by J alone."""
    return int(min(4000, max(8, 4e5 / (J + 1) ** 2)))


# ---------------------------------------------------------------------------


def _model_for(scene: Scene) -> Model:
    motion = "prescribed" if scene.motion.prescribed else "free"
    return build_model(scene.body, scene.hub, scene.modes.Nx, scene.modes.Ny,
                       effects=scene.effects, motion=motion,
                       tip=getattr(scene, "tip", None), damping=getattr(scene, "damping", None))


class _System:
    """The C system context (``system_ctx``) of one scene."""

    def __init__(self, scene: Scene, model: Model):
        self.scene, self.model = scene, model
        ffi, lib = model.ffi, model.lib
        self.ffi, self.lib = ffi, lib
        self.drive = Drive(scene.motion, model.module)
        J = model.J
        self.J = J
        self.prescribed = scene.motion.prescribed
        self.n = 2 * J if self.prescribed else 2 * (J + 1)
        self._M = np.zeros((J + 1) ** 2)
        self._Q = np.zeros(J + 1)
        self._tip = np.ascontiguousarray(model.tip_shape())
        c = ffi.new("system_ctx *")
        lib.system_bind(c)
        c.model = model.struct
        c.J = J
        c.drive = self.drive.struct[0]
        c.M = ffi.cast("double *", self._M.ctypes.data)
        c.Q = ffi.cast("double *", self._Q.ctypes.data)
        c.tip = ffi.cast("const double *", self._tip.ctypes.data)
        c.max_tip = DIVERGENCE_LENGTHS * scene.body.length
        c.fail_pivot = -1
        self.ctx = c
        # the work of the hub torque and the energy damping takes out, integrated
        # with the motion (csrc/work.h): the state is [y, V, D]
        w = ffi.new("work_ctx *")
        lib.work_bind(w)
        w.system = c
        C = model.damping_matrix() if hasattr(model, "damping_matrix") else None
        self._C = np.ascontiguousarray(C, dtype=float) if C is not None and np.any(C) else None
        w.damping = ffi.cast("const double *", self._C.ctypes.data) if self._C is not None else ffi.NULL
        self.wctx = w
        self._dydt = np.zeros(self.n)
        self._dwdt = np.zeros(self.n + 2)
        if not self.prescribed:
            M = model.mass_matrix(self.initial_state()[1:J + 1])
            self._hub0 = M[0, 0] - M[0, 1:] @ np.linalg.solve(M[1:, 1:], M[1:, 0])

    def initial_state(self) -> np.ndarray:
        m = self.scene.motion
        J = self.J
        q0 = np.asarray(m.q0 or np.zeros(J), dtype=float)
        qd0 = np.asarray(m.qd0 or np.zeros(J), dtype=float)
        if self.prescribed:
            return np.concatenate([q0, qd0])
        return np.concatenate([[m.theta0], q0, [m.Omega0], qd0])

    def rhs(self, t: float, y: np.ndarray) -> tuple[int, np.ndarray]:
        y = np.ascontiguousarray(y, dtype=float)
        code = self.lib.system_rhs(self.ctx, float(t), self.ffi.cast("const double *", y.ctypes.data),
                                   self.ffi.cast("double *", self._dydt.ctypes.data))
        return code, self._dydt.copy()

    def rhs_with_work(self, t: float, y: np.ndarray) -> tuple[int, np.ndarray]:
        """``f(t, [y, V, D]) = [f(t, y), V', D']``: the state and the quadratures of
        ``csrc/work.h``: ``V' = tau Omega`` for a free hub, ``H Omegadot`` under a
        prescribed Omega(t) (:meth:`work` turns V into the work), and the
        dissipation ``D' = qd^T C qd`` of structural damping (0 without it)."""
        y = np.ascontiguousarray(y, dtype=float)
        code = self.lib.work_rhs(self.wctx, float(t), self.ffi.cast("const double *", y.ctypes.data),
                                 self.ffi.cast("double *", self._dwdt.ctypes.data))
        return code, self._dwdt.copy()

    def jacobian_with_work(self, t: float, y: np.ndarray) -> tuple[int, np.ndarray]:
        """Jacobian of :meth:`rhs_with_work`: the system's, and for a free hub the
        exact work row ``d(tau Omega)/dOmega = tau``; under a prescribed Omega(t) the
        work row is left 0 (V feeds back into nothing, so the Newton iterations of the
        implicit methods still converge; only V's own iterate lags one iteration)."""
        code, jac = self.jacobian(t, y[:self.n])
        full = np.zeros((self.n + 2, self.n + 2))
        full[:self.n, :self.n] = jac
        if not self.prescribed:
            value = self.drive(np.array([float(t)]))[0][0]
            full[self.n, self.J + 1] = value
        if self._C is not None:                         # d(qd^T C qd)/dqd
            v0 = self.n // 2
            full[self.n + 1, v0 + (0 if self.prescribed else 1):self.n] = \
                (self._C + self._C.T) @ y[v0 + (0 if self.prescribed else 1):self.n]
        return code, full

    def work(self, V: np.ndarray, Omega: np.ndarray, H: np.ndarray) -> np.ndarray:
        """The work ``W(t) = int_0^t tau Omega dt`` [J] from the quadrature V: ``V``
        itself for a free hub; ``Omega H - Omega(0) H(0) - V`` under a prescribed
        Omega(t) (``tau = dH/dt``, integrated by parts; ``csrc/work.h``)."""
        if not self.prescribed or V.size == 0:
            return np.array(V, dtype=float)
        return Omega * H - Omega[0] * H[0] - V

    def jacobian(self, t: float, y: np.ndarray) -> tuple[int, np.ndarray]:
        """Analytic Jacobian df/dy (n x n) from the derived residual Jacobian."""
        y = np.ascontiguousarray(y, dtype=float)
        jac = np.empty((self.n, self.n))
        code = self.lib.system_jacobian(self.ctx, float(t), self.ffi.cast("const double *", y.ctypes.data),
                                        self.ffi.cast("double *", jac.ctypes.data))
        return code, jac

    def split(self, Y: np.ndarray):
        """(theta-or-None, q, Omega-or-None, qd) columns of states ``Y``."""
        J = self.J
        if self.prescribed:
            return None, Y[:, :J], None, Y[:, J:]
        return Y[:, 0], Y[:, 1:J + 1], Y[:, J + 1], Y[:, J + 2:]

    def mass_diagnosis(self, y: np.ndarray) -> str | None:
        """Why the mass matrix at state ``y`` is (nearly) singular, or None if it is not."""
        q = y[:self.J] if self.prescribed else y[1:self.J + 1]
        M = self.model.mass_matrix(q)
        if not np.all(np.isfinite(M)):
            return None
        eig = np.linalg.eigvalsh(M)
        if eig[0] > 1e-9 * eig[-1]:
            return None
        text = f"mass matrix singular to working precision (min/max eigenvalue {eig[0] / eig[-1]:.2g})"
        if not self.prescribed:
            hub = M[0, 0] - M[0, 1:] @ np.linalg.solve(M[1:, 1:], M[1:, 0])
            text += f": the effective hub inertia fell to {hub:.3g} kg m^2 (from {self._hub0:.3g})"
        return text

    def ending(self, status: int, code: int, t: float, y: np.ndarray | None = None) -> tuple[str, str]:
        """(status word, message) of a run that stopped with an ode.h ``status``."""
        a = self.scene.body.length
        if status == _RHS_FAILED and code == 1:
            return "diverged", (f"mass matrix no longer positive definite at t = {t:.6g} s "
                                f"(pivot {self.ctx.fail_pivot}): the model has left its domain")
        if status == _CHECK_FAILED:
            return "diverged", (f"tip deflection grew beyond {DIVERGENCE_LENGTHS:g} body lengths "
                                f"(|w| > {DIVERGENCE_LENGTHS * a:g} m) at t = {t:.6g} s: the solution is unbounded")
        why = self.mass_diagnosis(y) if y is not None else None
        if why:
            return "diverged", f"{why} at t = {t:.6g} s: the model has left its domain"
        if status == _NONFINITE:
            return "diverged", f"state became non-finite at t = {t:.6g} s: the solution is unbounded"
        if status == _STEP_COLLAPSE:
            tip = self.tip_of(y) if y is not None else 0.0
            floor = MIN_STEP_REL * max(abs(t), self.scene.time.t_end)
            if abs(tip) > a:
                return "diverged", (f"step size collapsed below {floor:.2g} s at t = {t:.6g} s with the tip "
                                    f"deflection at {abs(tip):.3g} m, beyond the body length {a:g} m: "
                                    "the solution blows up there")
            return "failed", (f"step size collapsed below {floor:.2g} s at t = {t:.6g} s while the model "
                              "stayed in its domain: the problem is too stiff for an explicit method "
                              "there (try radau or bdf) or the drive is not smooth enough")
        if status == _MAX_STEPS:
            return "stopped", (f"step budget of {self.scene.integrator.max_steps} step attempts "
                               f"(integrator.max_steps) used up at t = {t:.6g} s")
        return "failed", f"integration failed at t = {t:.6g} s (status {status}, code {code})"

    def tip_of(self, y: np.ndarray) -> float:
        q = y[:self.J] if self.prescribed else y[1:self.J + 1]
        return float(q @ self._tip)


def _wall_budget_message(seconds: float, t: float) -> str:
    return f"wall-time budget of {seconds:g} s (integrator.max_wall_time) used up at t = {t:.6g} s"


def _interrupt_message(stop: StopFlag, t: float) -> str:
    return f"interrupted by {stop.name} at t = {t:.6g} s"


def _integrate_c(system: _System, t_out: np.ndarray, integ, progress: bool, stop: StopFlag):
    """C integration in exactly resumed pauses. Returns (t, Y, status, message, nfev, nstep);
    the last two columns of ``Y`` are the quadratures V and D (``csrc/work.h``)."""
    ffi, lib = system.ffi, system.lib
    n = system.n + 2                         # the motion, the work quadrature V and the dissipation D
    y = np.concatenate([system.initial_state(), [0.0, 0.0]])
    Y = np.empty((t_out.size, n))
    Y[0] = y
    fsal = np.zeros(n)
    opt = ffi.new("ode_options *")
    opt.method = C_METHODS[integ.method]
    opt.rtol, opt.atol, opt.h0, opt.max_step = integ.rtol, integ.atol, 0.0, integ.max_step
    opt.min_step_rel = MIN_STEP_REL
    opt.pause_steps = _pause_steps(system.J)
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
                status, message = system.ending(_MAX_STEPS, 0, t)
                break
            opt.max_steps = left
            rows = lib.work_integrate(system.wctx, t, yp, t_out.size - k,
                                        ffi.cast("const double *", t_out[k:].ctypes.data),
                                        ffi.cast("double *", Y[k:].ctypes.data), opt, st)
            k += max(int(rows), 0)
            bar.update(st.t - t)
            t = st.t
            opt.resume = 1
            if st.status not in (_OK, _PAUSED):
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


def _integrate_scipy(system: _System, t_out, integ, progress: bool, stop: StopFlag):
    """SciPy's OdeSolver (``SCIPY_METHODS``) stepped here rather than through
    ``solve_ivp``, so that a right-hand-side failure, a budget or a stop signal
    keeps every output sample reached so far (and the last accepted state).
    Output samples come from each step's dense output, as with ``solve_ivp(t_eval=)``.
    The quadratures (work V, dissipation D) are more states, as in the C path
    (SciPy's error norm cannot leave them out, so here they steer the steps too).
    Returns (t, Y, status, message, nfev, nstep); the last two columns of ``Y`` are V and D."""
    import scipy.integrate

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
                status, message = system.ending(_MAX_STEPS, 0, t_now)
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
        status, message = system.ending(_RHS_FAILED, failure["code"], failure["t"])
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


def simulate(scene: Scene, *, progress: bool = False, model: Model | None = None,
             command: str | None = None, stop: StopFlag | None = None) -> Result:
    """Integrate a time-domain scene; see the module docstring.

    ``scene`` is validated again (a scene edited with ``dataclasses.replace``
    cannot reach the integrator unchecked: ``runtime.SceneError``).
    ``command``: the command line recorded in the provenance (default ``sys.argv``).
    Ctrl-C, SIGTERM and SIGHUP end the run early with status ``interrupted``
    (``Result.stop_signal`` tells which) instead of raising; ``stop``: a
    :class:`runtime.signals.StopFlag` of the caller's to share (a flag already
    set stops the run at its first pause)."""
    if scene.kind != "time":
        raise ValueError(f"scene {scene.name!r} is a {scene.kind} scene; use runtime.modal")
    scene = validated(scene)
    model = model or _model_for(scene)
    system = _System(scene, model)
    integ = scene.integrator
    t_out = np.linspace(0.0, scene.time.t_end, scene.time.n_out)
    started, t0, c0 = time.time(), time.perf_counter(), time.process_time()
    run = _integrate_c if integ.method in C_METHODS else _integrate_scipy
    with stop_requests(stop) as stop:
        t, Y, status, message, nfev, nstep = run(system, t_out, integ, progress, stop)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        res, complete = _observables(system, t, Y[:, :-2], Y[:, -2], stop)
    _add_dissipation(res, model, Y[:res.t.size, -1])
    if not complete and status == "ok":
        status, message = "interrupted", (f"interrupted by {stop.name} while computing the energies; "
                                          f"kept t <= {res.t[-1]:.6g} s" if res.t.size else
                                          f"interrupted by {stop.name}")
    res.status, res.message, res.nfev, res.nstep = status, message, int(nfev), int(nstep)
    res.wall_time, res.cpu_time, res.started = wall, cpu, started
    res.stop_signal = stop.signum
    res.t_stop = float(res.t[-1]) if res.t.size else 0.0
    res.free_from = system.drive.free_from
    res.checks = physics_checks(res, system.drive.free_from, integ.rtol)
    res.checks["deflection_validity"] = _validity(res, scene.body.length)
    if integ.method in C_METHODS and res.nstep:
        res.diagnostics["stiffness"] = stiffness_diagnosis(model, res, integ.method)
    res.provenance = provenance(kernel=model.kernel_info(), command=command)
    return res


def _validity(res: Result, length: float) -> dict:
    """|w_tip| <= body length: beyond it the second-order foreshortening
    u_c = -1/2 int w_x^2 (and any model built on it) has left its validity."""
    peak, t_peak = res.peak_tip
    ok = bool(np.isfinite(peak) and peak <= length)
    msg = (f"tip deflection within the body length ({peak:.3g} m <= {length:g} m)" if ok else
           f"WARNING tip deflection {peak:.3g} m exceeds the body length {length:g} m at t = {t_peak:.4g} s: "
           "outside the validity of the foreshortening model")
    return {"value": peak / length, "bound": 1.0, "passed": ok, "message": msg}


#: Largest |h lambda| on the imaginary axis for which the explicit methods are
#: stable (the highest assumed mode is an undamped oscillation, lambda = i omega).
STABILITY_LIMIT = {"dopri5": 3.3, "dop853": 6.0}


def stiffness_diagnosis(model: Model, res: Result, method: str = "dop853") -> dict:
    """Is the explicit integrator's step set by stability rather than accuracy?

    Compares the mean accepted step ``h`` with the period of the highest
    assumed mode (linearized at q = 0 and the largest spin of the run): with
    ``h * omega_max`` above 1 the steps are within a small factor of the
    explicit stability limit (``STABILITY_LIMIT``, about 3.3 for DOPRI5 and 6
    for DOP853): the mode count, more than the tolerance, sets the number of
    steps.  Only that is measured here.  Whether an implicit method would be
    cheaper is not: its steps are longer but each costs a Jacobian, a
    factorization and Newton iterations in Python (``rotplate cost`` times
    both); the message says so instead of guessing.
    """
    from .linear import linear_model
    import scipy.linalg as sl

    lm = linear_model(model.body, model.hub, model.Nx, model.Ny, order="foac",
                      tip=getattr(model, "tip", None), damping=getattr(model, "damping", None))
    Om = float(np.max(np.abs(res.Omega))) if res.Omega.size else 0.0
    omega_max = float(np.sqrt(max(sl.eigh(lm.stiffness(Om), lm.M, eigvals_only=True)[-1], 0.0)))
    h = res.t_stop / res.nstep
    ratio = h * omega_max
    limit = STABILITY_LIMIT.get(method, STABILITY_LIMIT["dop853"])
    floor = res.t_stop * omega_max / limit          # fewest steps stability allows
    limited = ratio > 1.0
    if limited:
        msg = (f"explicit steps are near the stability limit of the highest assumed mode: mean step "
               f"{h:.3g} s x {omega_max:.4g} rad/s = {ratio:.2g} ({method} is stable up to about {limit:g}; "
               f"{res.nstep} steps where stability alone needs {floor:.0f}): the mode count, more than rtol, "
               "sets the cost, and fewer modes cost fewer steps; whether radau/bdf would be cheaper is "
               "not measured by a run (`rotplate cost` times them)")
    else:
        msg = f"explicit steps resolve the highest mode (h*omega = {ratio:.2g}): the tolerance sets the steps"
    return {"omega_max": omega_max, "mean_step": h, "h_omega_max": ratio, "stability_limit": limit,
            "stability_floor_steps": floor, "stability_limited": limited, "message": msg}


def _observables(system: _System, t: np.ndarray, Y: np.ndarray, V: np.ndarray,
                 stop: StopFlag) -> tuple[Result, bool]:
    """Energies, momentum, torque, work and tip deflection at the samples (``V``: the
    work quadrature the integrator carried along, :meth:`_System.work`); stops early
    (returning ``complete = False`` and the samples done) when a stop signal arrives
    while they are computed (one that stopped the integration does not cut them short)."""
    model, scene = system.model, system.scene
    theta, q, Omega, qd = system.split(Y)
    n = t.size
    value, rate, integral = system.drive(t) if n else (np.zeros(0),) * 3
    if system.prescribed:
        theta, Omega = integral + scene.motion.theta0, value
    tau = np.empty(n) if system.prescribed else value
    T, U, H = np.empty(n), np.empty(n), np.empty(n)
    done, seen = n, stop.count
    for k in range(n):
        if k % 256 == 0 and stop.count > seen:
            done = k
            break
        if system.prescribed:
            code, d = system.rhs(t[k], Y[k])
            tau[k] = model.hub_torque(q[k], qd[k], d[system.J:], value[k], rate[k]) if code == 0 else np.nan
        T[k] = model.kinetic_energy(q[k], qd[k], Omega[k])
        U[k] = model.strain_energy(q[k])
        H[k] = model.hub_momentum(q[k], qd[k], Omega[k])
    s = slice(0, done)
    power = tau[s] * Omega[s]
    res = Result(scene, "ok", "", t[s], theta[s], Omega[s], q[s], qd[s], tip=q[s] @ model.tip_shape(),
                 T=T[s], U=U[s], E=T[s] + U[s], H=H[s], tau=tau[s], power=power,
                 work=system.work(V[s], Omega[s], H[s]))
    return res, done == n


def _add_dissipation(res: Result, model: Model, D: np.ndarray) -> None:
    """Structural damping: the power ``2 R(qd) = qd^T C qd`` the Rayleigh function
    takes out of ``T + U`` at the samples (``Result.dissipation``) and its
    integral as the integrator carried it along (``Result.dissipated``,
    ``csrc/work.h``); nothing without damping."""
    C = model.damping_matrix() if hasattr(model, "damping_matrix") else None
    if C is None or not np.any(C):
        return
    res.dissipation = np.einsum("ki,ij,kj->k", res.qd, C, res.qd)
    res.dissipated = np.array(D, dtype=float)


def _dissipated(res: Result) -> np.ndarray:
    """Energy taken out by structural damping up to each output time (0 without it)."""
    d = getattr(res, "dissipated", None)
    return d if d is not None else np.zeros_like(res.E)


def _energy_decay_check(E: np.ndarray, free_from: float, bound: float) -> dict:
    """With damping and a free hub, ``T + U`` never increases: largest rise between
    output samples, relative to the largest ``E`` of the free phase."""
    rise = float(np.max(np.diff(E), initial=0.0))
    return _check(f"energy never increases while the hub turns freely with damping (t >= {free_from:g} s)",
                  _relative(max(rise, 0.0), np.max(np.abs(E))), bound)


def physics_checks(res: Result, free_from: float | None, rtol: float) -> dict:
    """Energy, momentum and power-balance checks of a computed trajectory.

    * power balance (always): ``E(t) - E(0) = W(t) - D(t)``, ``W = int_0^t tau
      Omega dt`` the work of the hub torque and ``D = int_0^t 2 R dt`` the
      energy structural damping took out (0 without it), both as the
      integrator carried them along (``res.work``, ``res.dissipated``: more
      states, integrated by the same steps as the motion, so the residual does
      not depend on the output grid); the largest residual over the samples
      relative to ``max(max |E|, max |W|, max |D|)``, a scale that does not
      vanish when no work is done (free rotation: the check is then the
      energy drift over the whole run);
    * while the hub turns freely (``t >= free_from``): relative drift of
      ``T + U`` (with damping: that ``T + U`` never increases) and of the hub
      angular momentum ``dT/dOmega``.

    A check fails when its residual exceeds ``CHECK_FACTOR * rtol``.
    """
    checks = {}
    if res.t.size < 2:
        return checks
    damped = getattr(res, "dissipated", None) is not None
    checks["power_balance"] = power_balance_check(res.t, res.E, res.work, rtol,
                                                  res.dissipated if damped else None)
    if free_from is not None and res.t[-1] > free_from:
        sel = res.t >= free_from - 1e-12
        E, H = res.E[sel], res.H[sel]
        bound = CHECK_FACTOR * rtol
        if not damped:
            checks["energy_drift"] = _check(f"energy drift while the hub turns freely (t >= {free_from:g} s)",
                                            _relative(np.max(np.abs(E - E[0])), np.max(np.abs(E))), bound)
        else:
            checks["energy_decay"] = _energy_decay_check(E, free_from, bound)
        # relative to the largest momentum of the run: a full sine pulse returns H to ~0
        checks["momentum_drift"] = _check(f"angular momentum drift while the hub turns freely (t >= {free_from:g} s)",
                                          _relative(np.max(np.abs(H - H[0])), np.max(np.abs(res.H))), bound)
    return checks


def power_balance_check(t: np.ndarray, E: np.ndarray, work: np.ndarray, rtol: float,
                        dissipated: np.ndarray | None = None) -> dict:
    """``E(t) - E(0) = W(t) - D(t)`` at the samples (``D``: energy taken out by
    damping, None: none): the largest residual relative to ``max(max |E|, max |W|,
    max |D|)``, judged against ``CHECK_FACTOR * rtol``."""
    D = np.zeros_like(E) if dissipated is None else np.asarray(dissipated)
    resid = np.max(np.abs(E - E[0] - work + D))
    scale = max(float(np.max(np.abs(E))), float(np.max(np.abs(work))), float(np.max(np.abs(D))))
    what = "power balance E(t) - E(0) = int tau Omega dt" + (" - int 2 R dt" if dissipated is not None else "")
    c = _check(what, _relative(resid, scale), CHECK_FACTOR * rtol)
    c["scale"] = scale
    return c


def _relative(change: float, scale: float) -> float:
    """``change / scale``; 0 when nothing changes at all (a plate at rest has no
    energy to drift), inf when something changes against a zero scale."""
    if change == 0.0:
        return 0.0
    return float(change / scale) if scale > 0.0 else math.inf


def _check(what: str, value: float, bound: float) -> dict:
    value = float(value)
    passed = bool(math.isfinite(value) and value <= bound)
    msg = f"{what}: relative residual {value:.3g} (bound {bound:.3g})"
    return {"value": value, "bound": bound, "passed": passed, "message": msg if passed else "WARNING " + msg}
