"""Many time-domain runs at once: the ensemble integrator (``runtime/native/csrc/ensemble.c``).

``simulate_many(scenes, lanes=K)`` runs a list of time scenes and returns one
:class:`runtime.transient.result.Result` per scene, in order, like
``[simulate(s) for s in scenes]``.  Scenes that share a model (configuration,
modes, effect set), a free hub, DOP853 and the same integrator settings and
output grid are grouped; each group runs in the ensemble integrator, K points
at a time (:class:`runtime.native.ensemble.Ensemble`: the lanes have their own
step size control, a failing lane stops alone, one lane-batched kernel call per
stage for all lanes, a finished lane takes the next point).  A lane's run is
the same arithmetic as its one-point run with the same kernel, so its
trajectory, status and counts are those of ``simulate`` bit for bit and never
depend on K or on the other points; a model whose one-point run takes
another path (the block solve of zero and foac) runs one at a time, so that
the guarantee holds for every scene.

Everything else (prescribed motion, the exact order, DOPRI5 and SciPy's
methods) runs one at a time through :func:`runtime.transient.simulate.simulate`;
:func:`plan` says which scenes go where and why.  Not covered in the ensemble:
``integrator.max_wall_time`` (a budget per point; the batch has one clock) and
progress bars; a stop signal ends every unfinished point as ``interrupted``.
"""
from __future__ import annotations

import time

import numpy as np

from ..io.provenance import provenance
from ..native.ensemble import Ensemble, supported
from ..plumbing.signals import StopFlag, stop_requests
from ..scene.scene import Scene, validated
from ..scene.sections import MIN_STEP_REL
from .checks import stiffness_diagnosis
from .drive import Drive
from .observables import add_dissipation, observables
from .simulate import check_run_size, finish_result, model_for, simulate
from .system import DIVERGENCE_LENGTHS, System

__all__ = ["simulate_many", "plan"]


def _group_key(scene: Scene):
    i = scene.integrator
    return (scene.configuration, scene.modes.Nx, scene.modes.Ny, frozenset(scene.effects),
            i.method, i.rtol, i.atol, i.max_step, i.max_steps, scene.time.t_end, scene.time.n_out)


def plan(scenes, models: dict | None = None) -> tuple[dict, dict]:
    """``({group key: [scene index, ...]}, {scene index: why it runs alone})``."""
    groups, alone = {}, {}
    models = {} if models is None else models
    for k, scene in enumerate(scenes):
        if scene.motion.prescribed:
            alone[k] = "the prescribed motion has no lane kernel (only the free hub)"
            continue
        if scene.integrator.method != "dop853":
            alone[k] = f"the ensemble integrator is DOP853 only, not {scene.integrator.method}"
            continue
        key = _group_key(scene)
        if key not in models:
            models[key] = model_for(scene)
        why = supported(models[key], scene.integrator.method)
        if why:
            alone[k] = why
            continue
        groups.setdefault(key, []).append(k)
    return groups, alone


def simulate_many(scenes, lanes: int = 8, *, stop: StopFlag | None = None, command: str | None = None,
                  pause: int = 2000) -> list:
    """Integrate many time scenes, K lanes at a time (see the module docstring).

    Parameters
    ----------
    scenes : sequence of Scene
        ``kind = "time"`` scenes, each validated as :func:`simulate` does.
    lanes : int
        Lanes K of the ensemble integrator (rounded up to a power of two, at most 32).
    stop : StopFlag, optional
        Shared stop flag: unfinished points end as ``interrupted``.
    command : str or sequence of str, optional
        The command line recorded in the provenance: one for every scene, or one per scene.
    pause : int
        About this many step attempts per lane between two looks at the stop flag.

    Returns
    -------
    list of Result
        One per scene, in order: status, message, trajectory, checks, counts as
        :func:`simulate` gives them; ``Result.diagnostics["ensemble"]`` says how
        the point ran (lanes, lane, or why it ran alone).
    """
    scenes = list(scenes)
    for s in scenes:
        if s.kind != "time":
            raise ValueError(f"scene {s.name!r} is a {s.kind} scene; use runtime.vibration.modal")
    scenes = [validated(s) for s in scenes]
    commands = list(command) if isinstance(command, (list, tuple)) else [command] * len(scenes)
    if len(commands) != len(scenes):
        raise ValueError(f"{len(commands)} commands for {len(scenes)} scenes")
    for s in scenes:
        check_run_size(s)
    models: dict = {}
    groups, alone = plan(scenes, models)
    results: list = [None] * len(scenes)
    with stop_requests(stop) as stop:
        for key, members in groups.items():
            model = models[key]
            for k, res in zip(members, _run_group([scenes[k] for k in members], model, lanes, stop,
                                                     [commands[k] for k in members], pause)):
                results[k] = res
        for k, why in alone.items():
            res = simulate(scenes[k], stop=stop, command=commands[k],
                           model=models.get(_group_key(scenes[k])) if not scenes[k].motion.prescribed else None)
            res.diagnostics["ensemble"] = {"lanes": 1, "alone": why}
            results[k] = res
    return results


def _run_group(scenes, model, lanes, stop, commands, pause):
    ens = Ensemble(model, lanes)
    first = scenes[0]
    integ = first.integrator
    t_out = np.linspace(0.0, first.time.t_end, first.time.n_out)
    systems = [System(s, model) for s in scenes]
    y0 = np.array([sy.initial_state() for sy in systems])
    drives = [Drive(s.motion, ens.module) for s in scenes]
    started, t0, c0 = time.time(), time.perf_counter(), time.process_time()
    out = ens.run(y0, [d.struct for d in drives], t_out, rtol=integ.rtol, atol=integ.atol,
                  max_step=integ.max_step, min_step_rel=MIN_STEP_REL, max_steps=integ.max_steps,
                  max_tip=DIVERGENCE_LENGTHS * first.body.length, pause=pause, stop=stop)
    wall, cpu = (time.perf_counter() - t0) / len(scenes), (time.process_time() - c0) / len(scenes)
    lib = model.lib
    results = []
    for k, (scene, system) in enumerate(zip(scenes, systems)):
        rows, st, code, t_stop = int(out["rows"][k]), int(out["status"][k]), int(out["code"][k]), float(out["t"][k])
        Y = out["Y"][k, :rows]
        t = t_out[:rows]
        y_last = out["y_last"][k]
        if st == lib.ODE_OK and rows < t_out.size:
            status, message = "interrupted", f"interrupted by {stop.name} at t = {t_stop:.6g} s"
        elif st == lib.ODE_OK:
            status, message = "ok", ""
        else:
            system.ctx.fail_pivot = int(out["fail_pivot"][k])
            status, message = system.ending(st, code, t_stop, y_last[:system.n])
        if status != "ok" and rows and t_stop > t[-1]:         # keep the last accepted state too
            t, Y = np.concatenate([t, [t_stop]]), np.vstack([Y, y_last[None, :]])
        res, complete = observables(system, t, Y[:, :-2], Y[:, -2], stop)
        add_dissipation(res, model, Y[:res.t.size, -1])
        res.status, res.message, res.nfev, res.nstep = status, message, int(out["nfev"][k]), int(out["nstep"][k])
        res.wall_time, res.cpu_time, res.started = wall, cpu, started
        finish_result(res, scene, model, system, stop)
        if res.nstep:
            res.diagnostics["stiffness"] = stiffness_diagnosis(model, res, integ.method)
        res.diagnostics["ensemble"] = {"lanes": ens.lanes, "lane": int(out["lane"][k]), "points": len(scenes),
                                       "batches": out["batches"], "naccept": int(out["naccept"][k]),
                                       "nreject": int(out["nreject"][k])}
        res.provenance = provenance(kernel=dict(model.kernel_info(), ensemble=f"{ens.lanes} lanes"),
                                    command=commands[k])
        results.append(res)
    return results
