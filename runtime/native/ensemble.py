"""The ensemble integrator: DOP853 for K points of one model at once (``csrc/ensemble.c``).

One extension module per (variant, mode count, lane count K): the lane-batched
kernel ``generated/<prefix>_lanes.c`` (rendered from the derived equations for
a custom effect set, ``derive.codegen.render_lanes``) with the lane contractions
``generated/contract_lanes.h``, compiled for the model's mode count and for K
lanes (``-DENSEMBLE_LANES=K``), and ``csrc/ensemble.c``, linked with the
runtime C; cached like the kernel variants (:mod:`runtime.native.build`).

:class:`Ensemble` binds it to a :class:`runtime.native.kernels.Model` (the same
configuration, modes and effect set: the lanes share the model's parameters and
quadrature tables) and runs a queue of points, each with its own initial state
and drive law, K at a time, a finished lane taking the next point.  The lanes
go through their steps independently (one may reject while its neighbour
evaluates its dense output) and meet only in the kernel calls: W lanes per
call (W = the SIMD width, :func:`simd_width`), every one an evaluation its
point's one-point run makes.

Covered: the free hub (torque-driven or free rotation) of the polynomial
structures (orders zero, foac, hoc and custom effect sets), DOP853.  The
exact order, the prescribed motion and DOPRI5 have no lane kernel:
:func:`supported` says why, and the caller runs those points one at a time.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..model.equations import equations, variant_id, variant_metadata
from ..plumbing.resources import csrc_dir, generated_dir
from . import build as _build
from . import schemes as _schemes

__all__ = ["Ensemble", "supported", "LANES", "lane_count"]

#: Lane counts the module is compiled for (a power of two: a GCC vector of K doubles).
LANES = (1, 2, 4, 8, 16, 32)
_CORE = ("ode", "linalg", "system", "work")


@lru_cache(maxsize=None)
def simd_width() -> int:
    """Doubles per SIMD register of this CPU (the kernel's block of lanes): 8 with
    AVX-512, 4 with AVX, else 2."""
    try:
        flags = open("/proc/cpuinfo").read()
    except OSError:
        return 2
    return 8 if " avx512f" in flags else 4 if " avx" in flags else 2


def lane_count(lanes: int) -> int:
    """The compiled lane count for a requested one: the next power of two, at most 32."""
    lanes = int(lanes)
    if lanes < 1:
        raise ValueError(f"lanes must be at least 1, not {lanes}")
    return next((k for k in LANES if k >= lanes), LANES[-1])


def supported(model, method: str = "dop853") -> str | None:
    """None if the ensemble integrator runs this model and method, else why not (one line)."""
    if model.motion != "free":
        return "the prescribed motion has no lane kernel (only the free hub)"
    if "exact" in variant_metadata(model.structure, model.effects):
        return "the exact order has no lane kernel"
    if method != "dop853":
        return f"the ensemble integrator is DOP853 only, not {method}"
    if model.scheme != "quadrature" or model.solver != "cholesky":
        # the lanes evaluate the quadrature scheme and solve by Cholesky: a one-point model
        # that does otherwise would give the same run only to rounding, and a point's
        # bytes must not depend on how it was run
        return (f"its one-point model uses the {model.scheme} scheme and a {model.solver} solve: the lanes "
                "would equal it only to rounding")
    return None


def _sources(structure: str, effects: tuple[str, ...]) -> tuple[str, dict[str, str]]:
    prefix = f"{structure}_{variant_id(structure, effects)}"
    path = generated_dir() / f"{prefix}_lanes.c"
    if path.exists():
        kernel = path.read_text()
    else:  # a custom effect set: rendered from the derived equations (jinja2 only)
        from derive import codegen
        kernel = codegen.render_lanes(equations(structure), effects)[f"{prefix}_lanes.c"]
    files = {f"{prefix}_lanes.c": kernel,
             "contract_lanes.h": (generated_dir() / "contract_lanes.h").read_text(),
             f"{structure}_model.h": (generated_dir() / f"{structure}_model.h").read_text(),
             "ensemble.h": (csrc_dir() / "ensemble.h").read_text(),
             "ensemble.c": (csrc_dir() / "ensemble.c").read_text()}
    files.update({f"{n}{ext}": (csrc_dir() / f"{n}{ext}").read_text() for n in _CORE for ext in (".h", ".c")})
    return prefix, files


@lru_cache(maxsize=None)
def _module(structure: str, effects: tuple[str, ...], sizes: tuple[int, ...], lanes: int):
    prefix, files = _sources(structure, effects)
    from derive import codegen  # jinja2 only: the struct's declaration for cffi
    struct = codegen.render_cdef(equations(structure), [], ("free",))
    cdef = "\n".join([struct, _build._cdef_of_header(files["ode.h"]), _build._cdef_of_header(files["system.h"]),
                      _build._cdef_of_header(files["ensemble.h"]), "void ensemble_bind(ensemble_ctx *e);"])
    glue = "\n".join([
        '#include "ensemble.h"', f'#include "{structure}_model.h"',
        f"size_t {prefix}_lanes_work_size(const {structure}_model *s);",
        f"void {prefix}_lanes_free_mass_forces(const {structure}_model *s, double *work, const double *q, "
        "const double *qd, const double *Omega, const double *tau, double *M, double *Q);",
        "static void mf(const void *s, double *w, const double *q, const double *qd, const double *Om, "
        f"const double *tau, double *M, double *Q) {{ {prefix}_lanes_free_mass_forces((const {structure}_model *)s, "
        "w, q, qd, Om, tau, M, Q); }",
        "void ensemble_bind(ensemble_ctx *e) { e->mass_forces = mf; "
        f"e->work_per_lane = {prefix}_lanes_work_size((const {structure}_model *)e->model); }}", ""])
    defines = [f"-DENSEMBLE_BATCH={lanes}", f"-DENSEMBLE_LANES={min(lanes, simd_width())}"] + [f"-DROTPLATE_{k}={int(v)}" for k, v in zip(("NX", "NY", "NQX", "NQZ"), sizes)]
    modname = f"{_build.MODULE_PREFIX}{prefix}_lanes{lanes}_{_build._digest(cdef, glue, defines, files)}"
    return _build._load_or_build(modname, files, cdef, glue, defines)


class Ensemble:
    """The ensemble integrator of one model with K lanes (see the module docstring).

    Parameters
    ----------
    model : Model
        A free-hub model of a polynomial structure (:func:`supported`).
    lanes : int
        Lanes K (rounded up to a power of two, :func:`lane_count`).
    """

    def __init__(self, model, lanes: int = 8):
        why = supported(model)
        if why:
            raise ValueError(f"no ensemble integrator for this model: {why}")
        self.model = model
        self.lanes = lane_count(lanes)
        data = equations(model.structure)
        meta = variant_metadata(model.structure, model.effects)
        gx, gz = _schemes.grid(data, meta, model.Nx, model.Ny)
        self.module = _module(model.structure, tuple(model.effects), (model.Nx, model.Ny, gx, gz), self.lanes)
        self.ffi, self.lib = self.module.ffi, self.module.lib
        if int(self.lib.ensemble_lanes()) != self.lanes:
            raise RuntimeError("ensemble module compiled for another lane count")
        self._keep = []
        s = self.ffi.new(f"{model.structure}_model *")
        s.J, s.Nx, s.Ny = model.J, model.Nx, model.Ny
        for p in data["params"]:
            setattr(s, p, model.values[p])
        s.scheme = _schemes.CODES["quadrature"]
        s.nqx, s.nqz = gx, gz
        self._tables = [np.ascontiguousarray(t, dtype=float)
                        for t in _schemes.tables(data, meta, model.Nx, model.Ny, model.values, gx, gz)]
        tab = self.ffi.new("const double *[]", max(1, len(self._tables)))
        for k, arr in enumerate(self._tables):
            tab[k] = self.ffi.cast("const double *", arr.ctypes.data)
        s.tab = tab
        self._keep += [tab]
        self.struct = s
        self._tip = np.ascontiguousarray(model.tip_shape(), dtype=float)
        C = model.damping_matrix()
        self._C = np.ascontiguousarray(C, dtype=float) if np.any(C) else None

    def run(self, y0: np.ndarray, drives: list, t_out: np.ndarray, *, rtol: float, atol: float,
            max_step: float = 0.0, min_step_rel: float = 1e-14, max_steps: int = 100000,
            max_tip: float = 0.0, pause: int = 2000, stop=None) -> dict:
        """Integrate the points through the shared output times, K at a time.

        Parameters
        ----------
        y0 : ndarray
            Initial states, (P, 2J + 2): ``[theta, q, Omega, qd]`` per point.
        drives : list
            P hub torque laws, ``motion`` structs of this module
            (e.g. ``Drive(m, ensemble.module).struct``).
        t_out : ndarray
            Output times, non-decreasing; ``t_out[0]`` is the start.
        rtol, atol, max_step, min_step_rel : float
            DOP853's tolerances and step limits, shared by the points (``ode_options``).
        max_steps : int
            Step attempts per point.
        max_tip : float
            Bound on the tip deflection [m] (the divergence check); <= 0: none.
        pause : int
            About this many step attempts per lane between two looks at ``stop``.
        stop : object, optional
            Truthy: stop at the next look (the unfinished points keep their rows so far).

        Returns
        -------
        dict
            Per point: ``Y`` (P, n_out, 2J + 4; the last two columns the work and
            dissipation quadratures), ``rows``, ``status`` (``enum ode_status``), ``code``,
            ``fail_pivot``, ``nfev``, ``nstep``, ``naccept``, ``nreject``, ``t``, ``h``,
            ``y_last``, ``lane``; and ``batches`` (iterations, each an evaluation of every
            lane), ``lane_evals`` (the evaluations that counted for a point), ``complete``
            (False when stopped).
        """
        ffi, lib = self.ffi, self.lib
        J = self.model.J
        y0 = np.ascontiguousarray(y0, dtype=float)
        P = y0.shape[0]
        if y0.shape != (P, 2 * J + 2) or len(drives) != P:
            raise ValueError(f"expected {P} drives and initial states of shape (P, {2 * J + 2}), got {y0.shape}")
        t_out = np.ascontiguousarray(t_out, dtype=float)
        n2 = 2 * J + 4
        out = {"Y": np.zeros((P, t_out.size, n2)), "y_last": np.zeros((P, n2))}
        for name, dt in (("rows", "long"), ("nfev", "long"), ("nstep", "long"), ("naccept", "long"),
                         ("nreject", "long"), ("status", "int"), ("code", "int"), ("fail_pivot", "int"),
                         ("lane", "int"), ("t", "double"), ("h", "double")):
            out[name] = np.zeros(P, dtype={"long": np.int64 if ffi.sizeof("long") == 8 else np.int32,
                                           "int": np.intc, "double": float}[dt])
        motions = ffi.new("motion[]", max(1, P))
        for k, d in enumerate(drives):
            motions[k] = d[0] if ffi.typeof(d).kind == "pointer" else d
        e = ffi.new("ensemble_ctx *")
        e.model = self.struct
        e.J = J
        lib.ensemble_bind(e)
        e.tip = ffi.cast("const double *", self._tip.ctypes.data)
        e.max_tip = float(max_tip)
        e.damping = ffi.cast("const double *", self._C.ctypes.data) if self._C is not None else ffi.NULL
        e.rtol, e.atol, e.max_step, e.min_step_rel = float(rtol), float(atol), float(max_step), float(min_step_rel)
        e.max_steps = int(max_steps)
        e.n_out = t_out.size
        e.t_out = ffi.cast("const double *", t_out.ctypes.data)
        e.n_points = P
        e.y0 = ffi.cast("const double *", y0.ctypes.data)
        e.drives = motions
        e.y_out = ffi.cast("double *", out["Y"].ctypes.data)
        e.y_last = ffi.cast("double *", out["y_last"].ctypes.data)
        for name, field, ct in (("rows", "rows", "long *"), ("nfev", "nfev", "long *"), ("nstep", "nstep", "long *"),
                                ("naccept", "naccept", "long *"), ("nreject", "nreject", "long *"),
                                ("status", "status", "int *"), ("code", "code", "int *"),
                                ("fail_pivot", "fail_pivot", "int *"), ("lane", "lane_of", "int *"),
                                ("t", "t_reached", "double *"), ("h", "h_last", "double *")):
            setattr(e, field, ffi.cast(ct, out[name].ctypes.data))
        code = lib.ensemble_start(e)
        if code:
            raise RuntimeError(f"ensemble_start failed (status {code})")
        complete = True
        try:
            while not lib.ensemble_advance(e, int(pause)):
                if stop:
                    complete = False
                    break
        finally:
            lib.ensemble_free(e)
        out.update(batches=int(e.batches), lane_evals=int(e.lane_evals), complete=complete)
        return out
