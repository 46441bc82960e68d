"""Time-domain simulation of a scene.

``simulate(scene)`` builds the kernel variant the scene calls for (its model
order or effect set, and its motion: prescribed ``Omega(t)`` integrates only
``q``; a torque-driven or free hub integrates ``theta`` too), integrates, and
returns a :class:`runtime.transient.result.Result` with named arrays, the physics
checks, a status and the run's provenance.

Integrators (``scene.integrator.method``):

* ``dopri5``, ``dop853``: the C integrator of ``runtime/native/csrc/ode.c`` calling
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
:data:`runtime.transient.result.STATUSES`: ``ok``; ``diverged`` when the model left its
domain (mass matrix no longer positive definite, tip deflection beyond
``DIVERGENCE_LENGTHS`` body lengths, non-finite state, a step collapse where
the mass matrix is singular or the deflection has left the model's validity);
``failed`` when the integrator could not go on although the model is fine;
``stopped`` when a budget ran out; ``interrupted`` by Ctrl-C, SIGTERM or
SIGHUP.  The trajectory up to that point is kept in every case.
"""
from __future__ import annotations

import time

import numpy as np

from ..io.provenance import provenance
from ..native.kernels import Model, build_model
from ..plumbing.signals import StopFlag, stop_requests
from ..scene.scene import Scene, validated
from .checks import physics_checks, stiffness_diagnosis, validity
from .integrate import C_METHODS, integrate_c, integrate_scipy
from .observables import add_dissipation, observables
from .result import Result
from .system import System

__all__ = ["simulate", "model_for"]


def model_for(scene: Scene) -> Model:
    """The compiled model a time scene runs: its configuration, modes, effects and
    motion (``prescribed`` when ``Omega(t)`` is given, else ``free``)."""
    motion = "prescribed" if scene.motion.prescribed else "free"
    return build_model(scene.configuration, scene.modes.Nx, scene.modes.Ny,
                       effects=scene.effects, motion=motion)


def simulate(scene: Scene, *, progress: bool = False, model: Model | None = None,
             command: str | None = None, stop: StopFlag | None = None) -> Result:
    """Integrate a time-domain scene (see the module docstring).

    Parameters
    ----------
    scene : Scene
        A ``kind = "time"`` scene; validated again (a scene edited with
        ``dataclasses.replace`` cannot reach the integrator unchecked).
    progress : bool
        A progress bar over simulated time (on a terminal, runs of a few seconds).
    model : Model, optional
        The compiled model to run (default :func:`model_for` the scene); one
        model serves many runs of the same configuration, modes and effects.
    command : str, optional
        The command line recorded in the provenance (default ``sys.argv``).
    stop : StopFlag, optional
        A :class:`runtime.plumbing.signals.StopFlag` of the caller's to share (a
        flag already set stops the run at its first pause).

    Returns
    -------
    Result
        The trajectory (``t`` [s], ``theta`` [rad], ``Omega`` [rad/s], ``q`` (n, J)
        [m], ``qd`` (n, J) [m/s], ``tip`` [m], energies [J], ...), its physics
        checks, status (``ok``, ``diverged``, ``failed``, ``stopped``,
        ``interrupted``), counts and provenance.  A run always ends as a result:
        Ctrl-C, SIGTERM and SIGHUP end it early with status ``interrupted``
        (``Result.stop_signal`` tells which) instead of raising.

    Raises
    ------
    SceneError
        The scene is not a valid time scene.
    KernelBuildError
        Its kernels cannot be compiled.
    """
    if scene.kind != "time":
        raise ValueError(f"scene {scene.name!r} is a {scene.kind} scene; use runtime.vibration.modal")
    scene = validated(scene)
    model = model or model_for(scene)
    system = System(scene, model)
    integ = scene.integrator
    t_out = np.linspace(0.0, scene.time.t_end, scene.time.n_out)
    started, t0, c0 = time.time(), time.perf_counter(), time.process_time()
    run = integrate_c if integ.method in C_METHODS else integrate_scipy
    with stop_requests(stop) as stop:
        t, Y, status, message, nfev, nstep = run(system, t_out, integ, progress, stop)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        res, complete = observables(system, t, Y[:, :-2], Y[:, -2], stop)
    add_dissipation(res, model, Y[:res.t.size, -1])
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
    res.checks["deflection_validity"] = validity(res, scene.body.length)
    if integ.method in C_METHODS and res.nstep:
        res.diagnostics["stiffness"] = stiffness_diagnosis(model, res, integ.method)
    res.provenance = provenance(kernel=model.kernel_info(), command=command)
    return res
