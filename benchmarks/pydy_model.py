"""The same Lagrangian in sympy.physics.mechanics, compiled by PyDy (benchmark baseline).

What a capable user of the standard tools would write: the kinetic and strain
energies of the plate (``tests/reference_lagrangian.py`` expands them exactly
from the displacement field, sharing nothing with ``derive/``) as the
Lagrangian of ``LagrangesMethod`` in the coordinates ``(theta, q_0 .. q_J-1)``
with the hub torque as a force on the hub frame, then PyDy's
``generate_ode_function(..., generator="cython")`` in the minimal-mass-matrix
form (``M(q) u' = F(q, u, tau)``, ``q' = u``).

Building takes minutes (``hoc`` 3x3 about 2-3 min, 3x4 about 10-15 min on the
2-core VM), so the result is cached under ``benchmarks/.cache/pydy/<key>``
(gitignored; the key hashes the reference Lagrangian's source, the mode
count, the order and the PyDy/SymPy/Cython versions): the generated C and
Cython sources, the compiled extension and ``build.json`` with the build
times.  A cached model is rebuilt into PyDy's own right-hand side wrapper
(``CythonODEFunctionGenerator``) with its compiled ``eval``: the wrapper's
code path (eval, then ``numpy.linalg.solve``) is PyDy's.

PyDy is a benchmark-only dependency (the ``bench`` extra): nothing in
``derive/`` or ``runtime/`` imports this module.

    python benchmarks/pydy_model.py 3 3      # build (or load) and time one model
"""
from __future__ import annotations

import glob
import hashlib
import importlib.util
import json
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CACHE = Path(os.environ.get("ROTPLATE_BENCH_CACHE", ROOT / "benchmarks" / ".cache")) / "pydy"
PARAMS = ("a", "b", "h", "rho", "E", "mu", "R", "Joh")


def _versions() -> dict:
    import Cython
    import pydy
    import sympy
    return {"pydy": pydy.__version__, "sympy": sympy.__version__, "cython": Cython.__version__}


def cache_key(nx: int, ny: int, order: str) -> str:
    """Hash of what the build depends on: the reference Lagrangian, the model
    construction below, the mode count, the order and the tool versions."""
    import inspect
    src = (ROOT / "tests" / "reference_lagrangian.py").read_bytes() + inspect.getsource(_symbolic).encode()
    h = hashlib.sha256(src)
    h.update(json.dumps([nx, ny, order, _versions(), sys.version]).encode())
    return f"{order}_{nx}x{ny}_{h.hexdigest()[:12]}"


def _symbolic(nx: int, ny: int, order: str):
    """LagrangesMethod of the plate: (M, F, coordinates, speeds, constants, tau, seconds)."""
    import sympy as sp
    import sympy.physics.mechanics as me
    sys.path.insert(0, str(ROOT / "tests"))
    from reference_lagrangian import as_sympy, symbolic_model

    t0 = time.perf_counter()
    sm = symbolic_model(nx, ny, order)
    J = nx * ny
    t_sym = time.perf_counter() - t0
    t = me.dynamicsymbols._t
    theta = me.dynamicsymbols("theta")
    qs = list(me.dynamicsymbols(f"q0:{J}"))
    tau = me.dynamicsymbols("tau")
    subs = {sp.Symbol("Om"): theta.diff(t)}
    for j in range(J):
        subs[sp.Symbol(f"q{j}")] = qs[j]
        subs[sp.Symbol(f"qd{j}")] = qs[j].diff(t)
    L = (as_sympy(sm.T) - as_sympy(sm.U)).xreplace(subs)
    N = me.ReferenceFrame("N")
    A = N.orientnew("A", "Axis", [theta, N.y])
    coords = [theta] + qs
    lm = me.LagrangesMethod(L, coords, forcelist=[(A, tau * N.y)], frame=N)
    lm.form_lagranges_equations()
    speeds = list(me.dynamicsymbols(f"u0:{J + 1}"))
    to_u = {c.diff(t): u for c, u in zip(coords, speeds)}
    M = lm.mass_matrix.xreplace(to_u)
    F = lm.forcing.xreplace(to_u)
    constants = [sp.Symbol(p) for p in PARAMS]
    return M, F, coords, speeds, constants, tau, {"expand_lagrangian_s": t_sym,
                                                   "lagranges_method_s": time.perf_counter() - t0 - t_sym}


@dataclass
class PydyModel:
    """A compiled PyDy model: ``rhs(x, t, r, p)`` (PyDy's wrapper), ``evaluate``
    (its compiled M, F, q' kernel through the Cython ``eval``), the C source
    of the kernel for a C-loop harness, and the build record."""

    nx: int
    ny: int
    order: str
    rhs: object
    eval: object
    c_source: Path
    build: dict

    @property
    def J(self) -> int:
        return self.nx * self.ny


def _import_eval(directory: Path):
    so = sorted(glob.glob(str(directory / "rotplate_pydy_*.so")))
    if not so:
        raise FileNotFoundError(directory)
    name = Path(so[0]).name.split(".")[0]
    spec = importlib.util.spec_from_file_location(name, so[0])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.eval


def _wrapper(J: int, eval_fn):
    """PyDy's own rhs wrapper around a compiled ``eval`` (minimal mass matrix,
    one specified, numpy solver): CythonODEFunctionGenerator with its
    compilation step returning the cached extension."""
    import sympy as sp
    import sympy.physics.mechanics as me
    from pydy.codegen.ode_function_generators import CythonODEFunctionGenerator

    coords = [me.dynamicsymbols("theta")] + list(me.dynamicsymbols(f"q0:{J}"))
    speeds = list(me.dynamicsymbols(f"u0:{J + 1}"))
    tau = me.dynamicsymbols("tau")
    constants = [sp.Symbol(p) for p in PARAMS]
    n = J + 1
    # The symbolic matrices only fix shapes here: the compiled eval holds the equations.
    M = sp.eye(n) + sp.zeros(n, n) * coords[0]
    F = sp.Matrix([tau * 0 + s for s in speeds])

    class Cached(CythonODEFunctionGenerator):
        def _cythonize(self, outputs, inputs):
            return eval_fn

    g = Cached(F, coords, speeds, constants, mass_matrix=M, coordinate_derivatives=sp.Matrix(speeds),
               specifieds=[tau])
    return g.generate()


def build(nx: int, ny: int, order: str = "hoc", verbose: bool = True) -> PydyModel:
    """The cached PyDy model, built on first use (minutes)."""
    key = cache_key(nx, ny, order)
    d = CACHE / key
    record = d / "build.json"
    if not record.exists():
        import sympy as sp
        from pydy.codegen.ode_function_generators import generate_ode_function
        if verbose:
            print(f"pydy: building {order} {nx}x{ny} (minutes; cached in {d})", file=sys.stderr, flush=True)
        tmp = d.with_name(d.name + ".part")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        M, F, coords, speeds, constants, tau, times = _symbolic(nx, ny, order)
        t0 = time.perf_counter()
        generate_ode_function(F, coords, speeds, constants, mass_matrix=M,
                              coordinate_derivatives=sp.Matrix(speeds), specifieds=[tau],
                              generator="cython", tmp_dir=str(tmp), prefix=f"rotplate_pydy_{key.split('_')[-1]}")
        times["generate_and_compile_s"] = time.perf_counter() - t0
        times["total_s"] = sum(times.values())
        info = {"key": key, "nx": nx, "ny": ny, "order": order, "versions": _versions(),
                "date": time.strftime("%Y-%m-%d %H:%M"), "load_average": os.getloadavg()[0],
                "seconds": times}
        (tmp / "build.json").write_text(json.dumps(info, indent=1))
        shutil.rmtree(d, ignore_errors=True)
        os.replace(tmp, d)
        if verbose:
            print(f"pydy: built {order} {nx}x{ny} in {times['total_s']:.0f} s", file=sys.stderr, flush=True)
    info = json.loads(record.read_text())
    eval_fn = _import_eval(d)
    c_src = sorted(d.glob("rotplate_pydy_*_c.c"))[0]
    return PydyModel(nx, ny, order, _wrapper(nx * ny, eval_fn), eval_fn, c_src, info)


_TIMER = r"""
#include <time.h>
#include "%(header)s"
double pydy_cpu_eval(long n, double *q, double *u, double *r, double *p, double *M, double *F, double *qd)
{
    struct timespec a, b;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    for (long k = 0; k < n; ++k) evaluate(q, u, r, p, M, F, qd);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    return (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec);
}
"""


def c_timer(model: PydyModel):
    """PyDy's compiled ``evaluate`` (M, F, q') in a C loop, built with the same
    compiler flags as the project's kernels: ``lib.pydy_cpu_eval(n, q, u, r, p,
    M, F, qd)`` returns the thread CPU seconds of ``n`` calls."""
    import cffi
    from runtime.native.build import CFLAGS

    d = model.c_source.parent
    name = f"_pydy_timer_{d.name.split('_')[-1]}_{hashlib.sha256(' '.join(CFLAGS).encode()).hexdigest()[:8]}"
    so = sorted(d.glob(f"{name}*.so"))
    if not so:
        ffi = cffi.FFI()
        ffi.cdef("double pydy_cpu_eval(long n, double *q, double *u, double *r, double *p, "
                 "double *M, double *F, double *qd);")
        header = model.c_source.name[:-2] + ".h"
        ffi.set_source(name, _TIMER % {"header": header}, sources=[str(model.c_source)],
                       include_dirs=[str(d)], extra_compile_args=list(CFLAGS), libraries=["m"])
        built = ffi.compile(tmpdir=str(d / "timer-build"))
        shutil.copy(built, d)
        so = sorted(d.glob(f"{name}*.so"))
    spec = importlib.util.spec_from_file_location(name, so[0])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def constants(plate, hub) -> np.ndarray:
    return np.array([plate.a, plate.b, plate.h, plate.rho, plate.E, plate.mu, hub.R, hub.J_oh])


if __name__ == "__main__":
    nx, ny = int(sys.argv[1]), int(sys.argv[2])
    m = build(nx, ny, sys.argv[3] if len(sys.argv) > 3 else "hoc")
    print(json.dumps(m.build, indent=1))
