"""What the exact order costs: its right-hand side against hoc's, and its runs
against a geometrically exact peer tool (exudyn) at the same accuracy.

Per right-hand side (thread CPU time per call, ``system_cpu_rhs`` in a C loop
as in ``bench_kernels.py``; contenders interleaved, 3 rounds, medians):

* ``exact``: the exact order's full right-hand side (mass matrix and forces on
  its Gauss grid along the span, Cholesky solve of the mass matrix);
* ``hoc``: the polynomial high-order model at the same modes and the same state,
  as built by default (the model the exact order replaces).

Cases: the paper's plate (a = 1, b = 0.5, h = 0.0025 m, rho = 3000 kg/m^3,
E = 70 GPa, mu = 0.3, R = 0, J_oh = 0; free hub under the torque pulse of
``torque60_hoc``) at 3x4, 5x5 and 8x8 modes; Kane's beam (L = 10 m,
rhoA = 1.2 kg/m, EI = 1.4e4 N m^2; prescribed spin-up of ``beam_kane_hoc``) at
Nx = 5 and 10.  The state is deflected to tip/L = 0.2 (hoc's polynomial tip;
the exact tip Z(L) is a little less), with velocities, a spinning hub and the
drive on.

End to end (the integration alone: ``Result.wall_time`` / ``cpu_time``, and the
same clocks around exudyn's ``SolveDynamic``; contenders interleaved, 5 rounds,
medians), two cases:

* (a) Kane's spin-up (``beam_kane_hoc`` with the exact order, 20 s);
* (b) the 60 N m torque pulse on the paper's equivalent beam (``fig5_beam``
  with EI = D b of the paper's plate, hub J_oh = 0.1 kg m^2, 6 s).

Contenders per case:

* rotplate exact: ``runtime.simulate``, DOP853, rtol 1e-8, atol 1e-10 (the
  scenes' settings; explicit steps are bound by stability here, not by the
  tolerance), Nx = 5 in (a) (the scene's; 4 modes would reach -3.6e-6 too) and
  Nx = 6 in (b) (the fewest within the target: 5 modes are -1e-4 off);
* exudyn (benchmark-only dependency, imported on first use; its rows are left
  out when it is not installed): the geometrically exact planar beam of
  ``ObjectANCFCable2D`` elements clamped to a rigid hub, exudyn's implicit
  generalized-alpha at a fixed step (:func:`_exudyn_run`), at the cheapest
  element count and step found to reach the same 1e-5 (see ``EXUDYN``); the
  next coarser element count and the next larger step are run once to show
  that they miss it;
* rotplate hoc at the same modes: what the exact order's accuracy costs.

The peak of every run is max |Z(L)| (the tip's transverse coordinate in the hub
frame) refined by a parabola through the three samples around the sampled
maximum, the same rule for both tools; its error is relative to the reference
values in ``REFERENCE``.
"""
from __future__ import annotations

import contextlib
import functools
import importlib.util
import io
import math
import statistics
import sys
import time
import warnings

import numpy as np
from common import interleaved, table, us

import runtime
from runtime.transient.system import System

PLATE = runtime.Plate(a=1.0, b=0.5, h=0.0025, rho=3000.0, E=70e9, mu=0.3)

#: per right-hand side: (label, shipped scene, Nx, Ny, time of the state [s])
RHS_CASES = [("plate", "torque60_hoc", 3, 4, 0.5), ("plate", "torque60_hoc", 5, 5, 0.5),
             ("plate", "torque60_hoc", 8, 8, 0.5), ("Kane beam", "beam_kane_hoc", 5, 1, 7.5),
             ("Kane beam", "beam_kane_hoc", 10, 1, 7.5)]
#: the state's deflection: hoc's polynomial tip over the body length
TIP_OVER_LENGTH = 0.2
#: the free hub's angle [rad] and speed [rad/s] in the plate's state
HUB_THETA, HUB_OMEGA = 0.1, 2.0

#: end to end: the scenes, the exact order's mode count, and the reference peak
#: (max |Z(L)| [m], its time [s]) of the geometrically exact inextensible beam
CASES = {
    "kane": {"title": "(a) Kane spin-up", "example": "beam_kane_hoc", "changes": {}, "Nx": 5},
    "pulse": {"title": "(b) 60 N m pulse, J_oh = 0.1", "example": "fig5_beam", "Nx": 6,
              "changes": {"beam.EI": PLATE.D * PLATE.b, "motion.tau0": 60.0, "hub.J_oh": 0.1}},
}
#: Published reference results (not timings) of the exact order's validation
#: study (RESULTS.md of the study, sections 1, 4.1 and 6; tests/test_exact.py
#: quotes them): an independent NumPy/numba implementation of the same
#: inextensible equations converged in modes (J = 5..10, 2J + 6 Gauss nodes,
#: DOP853 rtol 1e-10), cross-checked by exudyn 1.13.6 (32 ANCF cable elements,
#: extrapolated to h -> 0 and EA -> infinity: 0.573751 m; 0.279009 m, raw 0.279014 m).
REFERENCE = {"kane": (0.5737507, 6.7616), "pulse": (0.279013, 0.4337)}
TARGET = 1e-5

#: exudyn settings per case: elements, step [s], axial stiffness EA / (EI / L^2);
#: the chosen setting, then a coarser mesh and a larger step (run once).  Found
#: by a convergence study (peak error relative to REFERENCE, reduced integration):
#: (a) h = 1e-3, ea = 3e6: 12 / 16 / 20 / 24 elements -4.0e-5 / +4e-7 / +7.5e-6 /
#: +9.2e-6; 16 elements at h = 1.25e-3 / 1e-3 / 5e-4: +3.8e-6 / +4e-7 / -4.0e-6;
#: ea = 1e6 is +1.5e-5 .. +1.9e-5 at 16..32 elements (the cable's axial stretch), 1e7
#: locks at 16 elements (-2.4e-5).  (b) ea = 1e6, h = 5e-4: 20 / 24 / 32 elements
#: -2.1e-5 / -8.1e-6 / -2.2e-6; 24 elements at h = 7.5e-4 / 5e-4 / 2.5e-4:
#: -1.7e-5 / -8.1e-6 / -4.7e-6; ea = 3e6 and 1e7 lock (-2.4e-5, -6.8e-5 at 24).
#: In the same study: modified Newton (exudyn's default) halves the time of full
#: Newton for the same peaks to 1e-9, the sparse LU beats the dense one by 1.3x,
#: the fast module saves 11 %, and the pulse's Python torque function costs
#: nothing measurable (a constant load runs as fast).
EXUDYN = {
    "kane": [{"elements": 16, "step": 1.25e-3, "axial": 3e6}, {"elements": 12, "step": 1.25e-3, "axial": 3e6},
             {"elements": 16, "step": 2e-3, "axial": 3e6}],
    "pulse": [{"elements": 24, "step": 5e-4, "axial": 1e6}, {"elements": 20, "step": 5e-4, "axial": 1e6},
              {"elements": 24, "step": 7.5e-4, "axial": 1e6}],
}
RHS_ROUNDS, RUN_ROUNDS = 3, 5


# -- per right-hand side ------------------------------------------------------
def _scene(example: str, order: str, nx: int, ny: int):
    """A shipped scene at ``nx x ny`` modes and ``order``, started from rest."""
    changes = {"model.order": order, "modes.Nx": nx, "motion.q0": None, "motion.qd0": None}
    if ny > 1:
        changes.update({"modes.Ny": ny, "model.check_modes": None})
    return runtime.load_scene(example=example).replace(changes)


def _model(scene):
    """The compiled model ``runtime.simulate`` runs for a time scene."""
    return runtime.build_model(scene.configuration, scene.modes.Nx, scene.modes.Ny, effects=scene.effects,
                               motion="prescribed" if scene.motion.prescribed else "free")


def _deflected_state(nx: int, ny: int, length: float) -> tuple[np.ndarray, np.ndarray]:
    """``(q, qd)``: mostly the first mode with some of every other, scaled so
    that the polynomial tip deflection is ``TIP_OVER_LENGTH`` body lengths;
    velocities of a tenth of that per second in random directions."""
    J = nx * ny
    rng = np.random.default_rng(0)
    shape = np.zeros(J)
    shape[0] = 1.0
    shape += 0.1 * rng.normal(size=J) / np.arange(1, J + 1)
    q = TIP_OVER_LENGTH * length * shape / (runtime.tip_shape(nx, ny) @ shape)
    return q, 0.1 * np.abs(q).max() * rng.normal(size=J)


class _Rhs:
    """C-loop timer of one scene's full right-hand side at one state (the
    approach of ``bench_kernels._C``): ``system_rhs`` once to check the result is
    finite, then ``system_cpu_rhs`` for about 50 ms per measurement."""

    def __init__(self, scene, q, qd, t: float):
        self.model = _model(scene)
        self.sys = System(scene, self.model)
        y = np.r_[q, qd] if self.sys.prescribed else np.r_[HUB_THETA, q, HUB_OMEGA, qd]
        self.y = np.ascontiguousarray(y)
        self.d = np.empty_like(self.y)
        self.t = t
        ffi, lib = self.model.ffi, self.model.lib
        self.yp, self.dp = ffi.cast("const double *", self.y.ctypes.data), ffi.cast("double *", self.d.ctypes.data)
        if lib.system_rhs(self.sys.ctx, t, self.yp, self.dp) != 0 or not np.all(np.isfinite(self.d)):
            raise RuntimeError(f"{scene.order}: right-hand side not finite at the benchmark state")
        self.accelerations = self.d[self.d.size // 2:].copy()
        self.tip = float(self.model.tip_deflection(q))
        self.n = max(50, int(0.05 / max(self(200), 1e-9)))

    def __call__(self, n: int | None = None) -> float:
        n = n or self.n
        return self.model.lib.system_cpu_rhs(self.sys.ctx, self.t, self.yp, self.dp, n) / n


def _rhs_cases() -> list[dict]:
    out = []
    for body, example, nx, ny, t in RHS_CASES:
        hoc_scene = _scene(example, "hoc", nx, ny)
        q, qd = _deflected_state(nx, ny, hoc_scene.body.length)
        exact, hoc = _Rhs(_scene(example, "exact", nx, ny), q, qd, t), _Rhs(hoc_scene, q, qd, t)
        a_e, a_h = exact.accelerations, hoc.accelerations
        out.append({"body": body, "nx": nx, "ny": ny, "J": nx * ny, "motion": hoc_scene.motion.type,
                    "length": hoc_scene.body.length, "tip_exact": exact.tip, "tip_hoc": hoc.tip,
                    "exact_grid": list(exact.model.exact_grid),
                    "accel_rel_diff": float(np.abs(a_e - a_h).max() / np.abs(a_h).max()),
                    "times": interleaved({"exact": exact, "hoc": hoc}, rounds=RHS_ROUNDS)})
        print(f"exact: rhs {body} {nx}x{ny} done", file=sys.stderr, flush=True)
    return out


# -- end to end -----------------------------------------------------------------
def _peak(t: np.ndarray, z: np.ndarray) -> tuple[float, float]:
    """``(max |z|, its time)`` refined by the parabola through the three samples
    around the sampled maximum (uniform samples)."""
    a = np.abs(z)
    k = int(np.argmax(a))
    if not 0 < k < a.size - 1:
        return float(a[k]), float(t[k])
    curvature = a[k - 1] - 2.0 * a[k] + a[k + 1]
    shift = 0.5 * (a[k - 1] - a[k + 1]) / curvature
    return float(a[k] - 0.25 * (a[k - 1] - a[k + 1]) * shift), float(t[k] + shift * (t[k + 1] - t[k]))


def _case_scene(case: str, order: str):
    c = CASES[case]
    return runtime.load_scene(example=c["example"]).replace(
        {**c["changes"], "model.order": order, "modes.Nx": c["Nx"], "output.plots": False, "output.csv": False})


def _rotplate_runner(scene):
    """A zero-argument run of ``runtime.simulate`` on a model built once."""
    model = _model(scene)

    def run() -> dict:
        r = runtime.simulate(scene, model=model)
        peak, t_peak = _peak(r.t, r.tip)
        return {"wall_s": r.wall_time, "cpu_s": r.cpu_time, "work": int(r.nfev), "peak": peak,
                "t_peak": t_peak, "ok": r.status == "ok"}
    return run


def _import_exudyn():
    """exudyn's fast module (AVX2, no range checks: what its documentation
    recommends for speed), its import notice and deprecation warnings silenced."""
    if "exudyn" not in sys.modules:
        sys.exudynFast = True
    with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
        warnings.simplefilter("ignore", DeprecationWarning)
        import exudyn
        import exudyn.itemInterface
    return exudyn, exudyn.itemInterface


def _exudyn_run(scene, elements: int, step: float, axial: float) -> dict:
    """The scene's beam and drive in exudyn, integrated; its peak of |Z(L)|.

    Parameters
    ----------
    scene : Scene
        A beam scene (``spinup`` or ``torque_pulse`` motion).
    elements : int
        ``ObjectANCFCable2D`` elements along the beam (reduced-order integration:
        Gauss order 7 for the axial, 3 for the bending virtual work).
    step : float
        Fixed step of exudyn's implicit generalized-alpha [s] (spectral radius
        0.9, modified Newton, sparse LU, one thread: exudyn's defaults but the
        sparse solver and the step).
    axial : float
        Axial stiffness in units of ``EI / L^2`` (the cable is extensible; the
        exact order is its inextensible limit).

    Returns
    -------
    dict
        ``wall_s``, ``cpu_s`` of ``SolveDynamic``, ``work`` (steps), ``peak`` [m],
        ``t_peak`` [s], ``ok``.

    The model (x-y plane, rotation about +z): a rigid hub ``NodeRigidBody2D``
    with inertia J_oh (0 allowed: the clamp makes the system regular), its x, y
    held; the cable's first node clamped to the hub at (R, 0) by an
    ``ObjectJointGeneric`` (x, y and rotation about z, as exudyn's
    ``ANCFrotatingCable2D`` example); the spin-up as a coordinate constraint on
    the hub angle with a prescribed offset, the pulse as a ``LoadTorqueVector``
    on the hub.  The rotating-frame tip coordinate with rotplate's sign (lag
    positive) is ``Z = sin(theta) x_tip - cos(theta) y_tip``, sampled every step.
    """
    exu, items = _import_exudyn()
    beam, hub, motion = scene.body, scene.hub, scene.motion
    mbs = exu.SystemContainer().AddSystem()
    ground = mbs.AddMarker(items.MarkerNodeCoordinate(nodeNumber=mbs.AddNode(items.NodePointGround()), coordinate=0))
    hub_node = mbs.AddNode(items.NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, 0.0]))
    hub_body = mbs.AddObject(items.ObjectRigidBody2D(mass=1.0, inertia=hub.J_oh, nodeNumber=hub_node))

    def hub_coordinate(k):
        return mbs.AddMarker(items.MarkerNodeCoordinate(nodeNumber=hub_node, coordinate=k))
    for k in (0, 1):
        mbs.AddObject(items.ObjectConnectorCoordinate(markerNumbers=[ground, hub_coordinate(k)]))
    length = beam.L / elements
    axial_stiffness = axial * beam.EI / beam.L ** 2
    nodes = [mbs.AddNode(items.NodePoint2DSlope1(referenceCoordinates=[hub.R + i * length, 0.0, 1.0, 0.0]))
             for i in range(elements + 1)]
    for i in range(elements):
        mbs.AddObject(items.ObjectANCFCable2D(length=length, massPerLength=beam.rhoA, bendingStiffness=beam.EI,
                                              axialStiffness=axial_stiffness, nodeNumbers=[nodes[i], nodes[i + 1]],
                                              useReducedOrderIntegration=1))
    clamp = [mbs.AddMarker(items.MarkerNodeRigid(nodeNumber=nodes[0])),
             mbs.AddMarker(items.MarkerBodyRigid(bodyNumber=hub_body, localPosition=[hub.R, 0.0, 0.0]))]
    mbs.AddObject(items.ObjectJointGeneric(markerNumbers=clamp, constrainedAxes=[1, 1, 0, 0, 0, 1]))
    if motion.type == "spinup":
        Omega_s, T = motion.Omega_s, motion.T

        def hub_angle(mbs, t, item, offset):
            if t <= T:
                return Omega_s * (t * t / (2 * T) - T / (4 * math.pi ** 2) * (1 - math.cos(2 * math.pi * t / T)))
            return Omega_s * (T / 2 + (t - T))
        mbs.AddObject(items.ObjectConnectorCoordinate(markerNumbers=[ground, hub_coordinate(2)],
                                                      offsetUserFunction=hub_angle))
    elif motion.type == "torque_pulse":
        tau0, T = motion.tau0, motion.T

        def torque(mbs, t, load):
            return [0.0, 0.0, tau0 * math.sin(2 * math.pi * t / T) if t <= T else 0.0]
        centre = mbs.AddMarker(items.MarkerBodyRigid(bodyNumber=hub_body, localPosition=[0.0, 0.0, 0.0]))
        mbs.AddLoad(items.LoadTorqueVector(markerNumber=centre, loadVectorUserFunction=torque))
    else:
        raise ValueError(f"no exudyn model of motion {motion.type!r}")
    tip_sensor = mbs.AddSensor(items.SensorNode(nodeNumber=nodes[-1], storeInternal=True,
                                                outputVariableType=exu.OutputVariableType.Position))
    hub_sensor = mbs.AddSensor(items.SensorNode(nodeNumber=hub_node, storeInternal=True,
                                                outputVariableType=exu.OutputVariableType.Coordinates))
    mbs.Assemble()

    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.endTime = scene.time.t_end
    ti.numberOfSteps = int(round(scene.time.t_end / step))
    ti.adaptiveStep = False
    ti.verboseMode = 0
    ti.generalizedAlpha.spectralRadius = 0.9
    ti.newton.useModifiedNewton = True
    ti.newton.relativeTolerance = 1e-8
    # a residual per coordinate [N]: the axial forces round at ~1e-15 EA, so a fixed tolerance stalls
    ti.newton.absoluteTolerance = max(1e-8, 1e-13 * axial_stiffness)
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = 0.999 * step
    ss.show.statistics = False
    ss.show.computationTime = False
    ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    t0, c0 = time.perf_counter(), time.process_time()
    ok = mbs.SolveDynamic(ss)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    tip, hub_q = mbs.GetSensorStoredData(tip_sensor), mbs.GetSensorStoredData(hub_sensor)
    theta = hub_q[:, 3]
    peak, t_peak = _peak(tip[:, 0], np.sin(theta) * tip[:, 1] - np.cos(theta) * tip[:, 2])
    return {"wall_s": wall, "cpu_s": cpu, "work": int(ti.numberOfSteps), "peak": peak, "t_peak": t_peak,
            "ok": bool(ok)}


class _Recorded:
    """A run as an ``interleaved`` contender: returns its wall time, keeps its result."""

    def __init__(self, run):
        self.run, self.results = run, []

    def __call__(self) -> float:
        self.results.append(self.run())
        return self.results[-1]["wall_s"]


def _summary(results: list[dict], reference: float) -> dict:
    last = results[-1]
    return {"wall_s": statistics.median(r["wall_s"] for r in results),
            "cpu_s": statistics.median(r["cpu_s"] for r in results), "work": last["work"],
            "peak": last["peak"], "t_peak": last["t_peak"], "error": last["peak"] / reference - 1.0,
            "ok": all(r["ok"] for r in results), "rounds": results}


def _end_to_end(have_exudyn: bool) -> dict:
    runs = {}
    for case in CASES:
        runs[(case, "exact")] = _Recorded(_rotplate_runner(_case_scene(case, "exact")))
        if have_exudyn:
            runs[(case, "exudyn")] = _Recorded(functools.partial(_exudyn_run, _case_scene(case, "exact"),
                                                                 **EXUDYN[case][0]))
        runs[(case, "hoc")] = _Recorded(_rotplate_runner(_case_scene(case, "hoc")))
    interleaved({f"{c}/{who}": r for (c, who), r in runs.items()}, rounds=RUN_ROUNDS)
    out = {}
    for case, c in CASES.items():
        ref = REFERENCE[case][0]
        rows = {"rotplate exact": {**_summary(runs[(case, "exact")].results, ref), "setting": f"Nx = {c['Nx']}"}}
        if have_exudyn:
            for k, s in enumerate(EXUDYN[case]):
                results = runs[(case, "exudyn")].results if k == 0 else [_exudyn_run(_case_scene(case, "exact"), **s)]
                name = "exudyn" if k == 0 else ("exudyn, coarser mesh" if k == 1 else "exudyn, larger step")
                rows[name] = {**_summary(results, ref), "setting": s}
        rows["rotplate hoc"] = {**_summary(runs[(case, "hoc")].results, ref), "setting": f"Nx = {c['Nx']}"}
        out[case] = {"reference": list(REFERENCE[case]), "rows": rows}
        print(f"exact: end to end {case} done", file=sys.stderr, flush=True)
    return out


def run() -> dict:
    """Measure both parts.

    Returns
    -------
    dict
        ``rhs``: per case the times of both orders (``interleaved`` medians and
        rounds), the state's tips and the exact grid; ``cases``: per end-to-end
        case the reference and one row per contender (median wall and CPU
        seconds, work, peak, error, every run); whether exudyn ran, its version.
    """
    have_exudyn = importlib.util.find_spec("exudyn") is not None
    res = {"rhs": _rhs_cases(), "exudyn": have_exudyn, "target": TARGET, "rhs_rounds": RHS_ROUNDS,
           "run_rounds": RUN_ROUNDS}
    if have_exudyn:
        res["exudyn_version"] = _import_exudyn()[0].__version__
    res["cases"] = _end_to_end(have_exudyn)
    return res


# -- report -----------------------------------------------------------------------
def _setting(row: dict) -> str:
    s = row["setting"]
    if isinstance(s, str):
        return s
    return f"{s['elements']} elements, h = {s['step']:g} s, EA = {s['axial']:g} EI/L^2"


def markdown(res: dict) -> str:
    """The benchmark's section of ``docs/benchmarks.md`` from the results of :func:`run`."""
    out = ["## The exact order", "", "### Per right-hand side", "",
           "Thread CPU time per call of the full right-hand side (mass matrix + forces + solve) in a C "
           f"loop, median of {res['rhs_rounds']} interleaved rounds, at one state deflected to tip/L = 0.2 "
           "(hoc's polynomial tip; Z(L)/L is the exact tip) with velocities and the drive on: the plate "
           "under the free-hub torque pulse, Kane's beam under its prescribed spin-up. *hoc* is the "
           "polynomial model at the same modes as built by default; *exact grid* is the exact order's grid "
           "(elements x Gauss nodes along the span, x nodes across). The last column only shows that the "
           "two models differ at this deflection, as they should (the plate's massless free hub amplifies "
           "the difference).", ""]
    rows = []
    for c in res["rhs"]:
        t = {k: v["median"] for k, v in c["times"].items()}
        e, n, h = c["exact_grid"]
        rows.append([c["body"], f"{c['nx']}x{c['ny']}", c["J"], f"{e} x {n} x {h}",
                     f"{c['tip_exact'] / c['length']:.3f}", us(t["exact"]), us(t["hoc"]),
                     f"**{t['exact'] / t['hoc']:.2f}x**", f"{c['accel_rel_diff']:.1e}"])
    out.append(table(["body", "modes", "J", "exact grid", "exact Z(L)/L", "exact rhs [us]", "hoc rhs [us]",
                      "exact / hoc", "accelerations, exact vs hoc (max. rel. diff.)"], rows))
    out += ["", "### End to end", "",
            "The integration alone (`Result.wall_time` / `cpu_time`; the same clocks around exudyn's "
            f"`SolveDynamic`), median of {res['run_rounds']} interleaved rounds (the coarser exudyn "
            "settings: one run). Peak = max |Z(L)| of the samples (rotplate: the scene's 2001; exudyn: "
            "every step), refined by a parabola through the three samples around it; error relative to the "
            "reference peak of the geometrically exact inextensible beam (an independent implementation "
            "converged in modes, cross-checked by exudyn's 32-element ANCF beam extrapolated to h -> 0, "
            "EA -> infinity; for (b) exudyn's own estimates span 0.279009 .. 0.279014 m, so errors below "
            f"about 1.5e-5 are within the reference's uncertainty there). Target: |error| < {res['target']:g}.",
            ""]
    if not res["exudyn"]:
        out += ["exudyn is not installed (`pip install -e .[bench]`): its rows are missing.", ""]
    rows = []
    for case, c in res["cases"].items():
        base = c["rows"]["rotplate exact"]
        ref, t_ref = c["reference"]
        title = f"{CASES[case]['title']} (ref. {ref} m at {t_ref} s)"
        for name, r in c["rows"].items():
            work = f"{r['work']} {'RHS' if name.startswith('rotplate') else 'steps'}"
            rows.append([title if name == "rotplate exact" else "", name + ("" if r["ok"] else " (failed)"),
                         _setting(r), f"{r['wall_s']:.2f}", f"{r['cpu_s']:.2f}", work, f"{r['peak']:.6f}",
                         f"{r['t_peak']:.4f}", f"{r['error']:+.1e}", f"**{r['wall_s'] / base['wall_s']:.1f}x**",
                         f"{r['cpu_s'] / base['cpu_s']:.1f}x", len(r["rounds"])])
    out.append(table(["case", "contender", "setting", "wall [s]", "CPU [s]", "work", "peak [m]", "t_peak [s]",
                      "error", "wall / rotplate exact", "CPU / rotplate exact", "runs"], rows))
    if res["exudyn"]:
        out += ["", f"exudyn {res['exudyn_version']}: `ObjectANCFCable2D` elements (reduced-order "
                "integration) clamped to a rigid hub by a generic joint, implicit generalized-alpha (spectral "
                "radius 0.9) at a fixed step, modified Newton, sparse LU, its fast module, one thread; the "
                "spin-up as a prescribed hub-angle constraint, the pulse as a hub torque (Python user "
                "functions). The cable is extensible: EA in units of EI/L^2 is chosen large enough that the "
                "stretch moves the peak by less than the target and small enough that the coarse meshes do "
                "not lock. The chosen setting is the cheapest of a convergence study whose refinements stay "
                "within the target; the coarser rows show the next cheaper mesh and step missing it."]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    import json
    r = run()
    print(json.dumps(r, indent=1, default=float))
    print(markdown(r))
