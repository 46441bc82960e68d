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
attempts and, if set, ``integrator.max_wall_time`` seconds.  Before anything
is compiled or integrated, the memory the results will take is estimated
(:func:`run_footprint`); a run that would need more than
:data:`MAX_RESULT_MEMORY` is refused with a SceneError naming the fields
that size it (``time.n_out``, ``modes.Nx``, ``modes.Ny``, the output files).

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
from dataclasses import dataclass

import numpy as np

from ..io.provenance import provenance
from ..native.kernels import Model, build_model
from ..plumbing.errors import NO_VALUE, SceneError
from ..plumbing.signals import StopFlag, stop_requests
from ..scene.scene import Scene, validated
from .checks import MODEL_ERROR_INVALID, model_error, physics_checks, stiffness_diagnosis
from .integrate import C_METHODS, integrate_c, integrate_scipy
from .observables import add_dissipation, observables
from .result import Result
from .system import System

__all__ = ["simulate", "model_for", "finish_result", "run_footprint", "check_run_size", "check_memory", "Footprint",
           "MAX_RESULT_MEMORY"]

#: Largest memory [bytes] the results of one run (or one modal sweep) may need, as
#: estimated before it starts: beyond it a machine is likely to run out of memory
#: long after the work began.
MAX_RESULT_MEMORY = 4 * 2 ** 30

#: Bytes per output sample and value of the result files (measured): trajectory.npz
#: (float64), trajectory.csv (shortest round-trip text; in memory: the Python
#: floats, the rows and the text), trajectory.nc; memory counts what is held until written.
_NPZ_BYTES, _NPZ_MEMORY = 8, 12
_CSV_BYTES, _CSV_MEMORY = 23, 110
_NC_BYTES, _NC_MEMORY = 8, 24


@dataclass(frozen=True)
class Footprint:
    """What the results of a run or sweep take: ``memory`` [bytes] at the peak
    (the arrays, and the files while they are made) and ``files`` [bytes] written."""

    memory: float
    files: float


def run_footprint(scene: Scene, files: bool = False) -> Footprint:
    """Estimated memory (and, with ``files``, the result files of ``scene.output``) of a
    time scene's run: per output sample the integrator's states (twice for SciPy's
    methods), about 40 series of the energies and checks, the richer basis of
    ``check_modes``, and the files' bytes.  An upper estimate: the peaks measured
    are 0.5 to 0.9 of it, the files 0.75 to 0.95."""
    n_out = scene.time.n_out
    memory = n_out * _integration_bytes(scene, scene.modes.J)
    if scene.check_modes:
        memory += n_out * _integration_bytes(scene, (scene.modes.Nx + 1) * scene.modes.Ny)
    written = 0.0
    if files:
        values = n_out * (2 * scene.modes.J + 13)      # t, 12 series, q and qd, the damping's two
        o = scene.output
        kinds = [(_NPZ_BYTES, _NPZ_MEMORY)] + [(b, m) for on, b, m in ((o.csv, _CSV_BYTES, _CSV_MEMORY),
                                                                       (o.netcdf, _NC_BYTES, _NC_MEMORY)) if on]
        written = values * sum(b for b, _ in kinds)
        memory += values * sum(m for _, m in kinds)
    return Footprint(float(memory), float(written))


def _integration_bytes(scene: Scene, J: int) -> int:
    """Bytes per output sample of the integration and the observables."""
    n = 2 * J + (2 if scene.motion.prescribed else 4)  # the states and the two quadratures
    per_sample = 8 * n + 320
    if scene.integrator.method not in C_METHODS:       # rows collected one by one, then stacked
        per_sample += 8 * n + 120
    return per_sample


def check_memory(footprint: Footprint, scene: Scene, field: str, what: str, reduce: str, value=NO_VALUE) -> None:
    """Refuse (SceneError naming ``field`` of ``scene``) results estimated above MAX_RESULT_MEMORY:
    ``what`` says what is too large, ``reduce`` which fields make it smaller."""
    if footprint.memory <= MAX_RESULT_MEMORY:
        return
    files = f" and write about {_gib(footprint.files)} of files" if footprint.files else ""
    raise SceneError(f"{what} would need about {_gib(footprint.memory)} of memory{files}, more than the "
                     f"{_gib(MAX_RESULT_MEMORY)} the results of one run or sweep may take: {reduce}",
                     field, scene.source, value)


def _gib(n: float) -> str:
    return f"{n / 2 ** 30:.3g} GiB"


def check_run_size(scene: Scene, files: bool = False) -> None:
    """:func:`check_memory` of a time scene's run (and its files)."""
    m = scene.modes
    csv = " (with trajectory.csv)" if files and scene.output.csv else ""
    check_memory(run_footprint(scene, files), scene, "time.n_out",
                 f"is too many output samples for {m.Nx}x{m.Ny} modes: the results{csv}",
                 "reduce time.n_out or the modes (modes.Nx, modes.Ny)"
                 + (", or set output.csv = false" if csv else ""), scene.time.n_out)


def richer_modes(scene: Scene) -> tuple[int, int] | None:
    """The next richer basis of a scene: one more mode along the span (the
    deflection the tip reports varies most along it), or None at the limit."""
    from ..scene.sections import MAX_MODES
    nx = scene.modes.Nx + 1
    return (nx, scene.modes.Ny) if nx <= MAX_MODES else None


def _first_frequency(model: Model) -> float:
    """The body's first natural frequency at rest [rad/s] (its linear model)."""
    from ..model.linear import linear_model
    lm = linear_model(model.configuration, model.Nx, model.Ny, order="zero")
    return float(lm.frequencies(0.0)[0])


def _percent(x: float) -> str:
    """A relative change as a percentage with two significant digits."""
    return f"{100 * x:.2g} %"


def mode_truncation(scene: Scene, res: Result, stop: StopFlag | None = None) -> dict:
    """The run again with the next richer basis (:func:`richer_modes`): how much the peak
    tip deflection and the tip history change, relative to the peak.  A lower bound of
    the truncation error (the change of one step); fails above 1 %."""
    bound = 0.01
    modes = richer_modes(scene)
    m = scene.motion
    if modes is None or any(m.q0) or any(m.qd0) or res.t.size < 2:
        why = ("the basis is at its limit" if modes is None else "the run starts from a deflected state tied to "
               "its modes" if any(m.q0) or any(m.qd0) else "the run has no trajectory")
        return {"value": float("nan"), "bound": bound, "passed": True, "message": f"mode truncation: not checked ({why})"}
    changes = {"modes.Nx": modes[0], "model.check_modes": None}
    if scene.beam is None:
        changes["modes.Ny"] = modes[1]
    rich = simulate(scene.replace(changes), stop=stop)
    n = min(rich.t.size, res.t.size)
    peak = res.peak_tip[0]
    d_peak = abs(rich.peak_tip[0] - peak) / peak if peak > 0 else float("nan")
    d_hist = float(np.max(np.abs(rich.tip[:n] - res.tip[:n]))) / peak if peak > 0 and n else float("nan")
    passed = bool(rich.status in ("ok", "invalid") and np.isfinite(d_peak) and d_peak <= bound)
    where = f"{scene.modes.Nx}x{scene.modes.Ny} to {modes[0]}x{modes[1]} modes"
    if rich.status not in ("ok", "invalid"):
        msg = f"WARNING mode truncation: the richer basis ({where}) ended as {rich.status}: {rich.message}"
    else:
        msg = (f"mode truncation: the peak changes by {_percent(d_peak)} from {where} (the tip history by up to "
               f"{_percent(d_hist)} of the peak)")
        if not passed:
            msg = f"WARNING {msg}: more than {bound:.0%}; the basis is not converged for this result"
    return {"value": float(d_peak), "bound": bound, "passed": passed, "history": d_hist,
            "modes": list(modes), "richer_peak": float(rich.peak_tip[0]), "message": msg}


def model_for(scene: Scene) -> Model:
    """The compiled model a time scene runs: its configuration, modes, effects and
    motion (``prescribed`` when ``Omega(t)`` is given, else ``free``)."""
    motion = "prescribed" if scene.motion.prescribed else "free"
    return build_model(scene.configuration, scene.modes.Nx, scene.modes.Ny,
                       effects=scene.effects, motion=motion)


def _check_model(model: Model, scene: Scene) -> None:
    """A model given to :func:`simulate` is one of the scene's: the same configuration,
    modes, effects and motion (its structure and scheme may differ)."""
    if not isinstance(model, Model):
        raise TypeError(f"model must be a runtime.Model, got {type(model).__name__}")
    motion = "prescribed" if scene.motion.prescribed else "free"
    theirs = (model.configuration, model.Nx, model.Ny, frozenset(model.effects), model.motion)
    ours = (scene.configuration, scene.modes.Nx, scene.modes.Ny, frozenset(scene.effects), motion)
    names = ("configuration (body, hub, tip, damping)", "Nx", "Ny", "effects", "motion")
    wrong = [n for n, a, b in zip(names, theirs, ours) if a != b]
    if wrong:
        raise ValueError(f"the model was built for another {', '.join(wrong)} than the scene {scene.name!r} "
                         "runs: build it with runtime.build_model for this scene (or leave model out)")


def finish_result(res: Result, scene: Scene, model: Model, system: System, stop: StopFlag) -> None:
    """What every integrated run gets after its integration (``res`` holds its
    trajectory, status, counts and times): its stop signal and stop time, the
    physics checks, the order's model error (a run far outside its order's
    validity becomes ``invalid``) and, if the scene asks, its mode truncation.
    Shared by :func:`simulate` and the ensemble integrator's points."""
    res.stop_signal = stop.signum
    res.t_stop = float(res.t[-1]) if res.t.size else 0.0
    res.free_from = system.drive.free_from
    res.checks = physics_checks(res, system.drive.free_from, scene.integrator.rtol)
    families = model.configuration.families
    omega_1 = _first_frequency(model) if scene.order == "zero" and not families else None
    err = res.checks["model_error"] = model_error(res, scene.order, scene.body.length, omega_1, families)
    if res.status == "ok" and err["value"] > MODEL_ERROR_INVALID:
        res.status = "invalid"
        res.message = (f"the estimated model error of the peak is {err['value']:.0%} (order {scene.order}, "
                       f"peak {res.peak_tip[0]:.3g} m = {err['peak_over_length']:.2g} body lengths): far "
                       "outside the order's validity; order exact is right here")
    if scene.check_modes:
        res.checks["mode_truncation"] = mode_truncation(scene, res, stop)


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
        The scene is not a valid time scene, or its results would need more than
        :data:`MAX_RESULT_MEMORY` (the message names the fields to reduce).
    ValueError
        ``model`` was built for another configuration, mode count, effect set or motion.
    KernelBuildError
        Its kernels cannot be compiled.
    """
    if scene.kind != "time":
        raise ValueError(f"scene {scene.name!r} is a {scene.kind} scene; use runtime.vibration.modal")
    scene = validated(scene)
    check_run_size(scene)
    if model is not None:
        _check_model(model, scene)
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
    finish_result(res, scene, model, system, stop)
    if integ.method in C_METHODS and res.nstep:
        res.diagnostics["stiffness"] = stiffness_diagnosis(model, res, integ.method)
    res.provenance = provenance(kernel=model.kernel_info(), command=command)
    return res
