"""Kernels: one mass matrix + forces evaluation and one full right-hand side
(assembly + solve), called from C in a loop, thread CPU time; contenders
interleaved, 3 rounds, medians.

Contenders per (order, modes):

* ``today``: the Legendre scheme, size-generic module, Cholesky of the whole
  mass matrix at every call (what the project ran before the quadrature
  scheme; still built from the same generated source);
* ``ours``: the model as built by default (scheme chosen by operation count,
  compiled for the mode count, constant mass block factored once);
* ``PyDy``: the same Lagrangian through sympy.physics.mechanics and PyDy's
  Cython code generator (``benchmarks/pydy_model.py``): its compiled
  ``evaluate`` (M, F) in the same kind of C loop, compiled with our flags;
  its Python ``eval`` and its full right-hand side wrapper for reference;
* ``NumPy``: ``benchmarks/numpy_fast.py`` (pre-contracted arrays, BLAS,
  ``cho_solve``).
"""
from __future__ import annotations

import dataclasses
import subprocess
import sys
import tempfile
import time

import numpy as np
from common import ROOT, fma_peak, interleaved, table, thread_time, us

import runtime
from runtime.model.configuration import Configuration
from runtime.model.equations import equations, variant_metadata
from runtime.native import schemes as S
from runtime.transient.system import System

PLATE = runtime.Plate(a=1.0, b=0.5, h=0.0025, rho=3000.0, E=70e9, mu=0.3)
HUB = runtime.Hub()
CONFIG = Configuration(PLATE, HUB)
CASES = [("hoc", 3, 3), ("hoc", 3, 4), ("hoc", 5, 7), ("hoc", 8, 8), ("foac", 3, 4), ("foac", 8, 8)]
PYDY_SIZES = [(3, 3), (3, 4)]


def _derive_time() -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "derive", tmp], cwd=ROOT, check=True, capture_output=True)
        return time.perf_counter() - t0


def _state(J: int, order: str):
    """A state inside every model's domain: small deflections (foac loses its
    effective hub inertia for large ones), spinning hub."""
    rng = np.random.default_rng(0)
    scale = 1e-5 if order != "hoc" else 1e-3
    q, qd = rng.normal(size=J) * scale, rng.normal(size=J) * scale * 10
    return q, qd, 2.0, 3.0


class _C:
    """C-loop timers of one model: kernel alone and full right-hand side."""

    def __init__(self, m, order):
        sc = runtime.load_scene(ROOT / "scenes" / "torque60_hoc.toml")
        sc = dataclasses.replace(sc, modes=dataclasses.replace(sc.modes, Nx=m.Nx, Ny=m.Ny),
                                 motion=dataclasses.replace(sc.motion, q0=(), qd0=()))
        self.sys = System(sc, m)
        q, qd, Om, _ = _state(m.J, order)
        self.y = np.ascontiguousarray(np.r_[0.1, q, Om, qd])
        self.d = np.empty_like(self.y)
        self.m = m
        ffi = m.ffi
        self.yp, self.dp = ffi.cast("const double *", self.y.ctypes.data), ffi.cast("double *", self.d.ctypes.data)
        if m.lib.system_rhs(self.sys.ctx, 0.5, self.yp, self.dp) != 0:
            raise RuntimeError("benchmark state outside the model's domain")
        t = self.rhs(200)
        self.n = max(50, int(0.05 / max(t, 1e-9)))      # ~50 ms per measurement

    def kernel(self, n=None):
        n = n or self.n
        return self.m.lib.system_cpu_mass_forces(self.sys.ctx, 0.5, self.yp, n) / n

    def rhs(self, n=None):
        n = n or self.n
        return self.m.lib.system_cpu_rhs(self.sys.ctx, 0.5, self.yp, self.dp, n) / n


def _pydy_contenders(nx, ny, order):
    from pydy_model import build, c_timer, constants
    t0 = time.perf_counter()
    pm = build(nx, ny, order)
    load = time.perf_counter() - t0
    lib = c_timer(pm).lib
    J = nx * ny
    q, qd, Om, tau = _state(J, order)
    x = np.r_[0.1, q, Om, qd]
    qv, uv = np.ascontiguousarray(x[:J + 1]), np.ascontiguousarray(x[J + 1:])
    r, p = np.array([tau]), constants(PLATE, HUB)
    M, F, qdot = np.empty((J + 1) ** 2), np.empty(J + 1), np.empty(J + 1)
    import cffi
    ffi = cffi.FFI()
    dp = lambda a: ffi.cast("double *", a.ctypes.data)  # noqa: E731
    args = [dp(a) for a in (qv, uv, r, p, M, F, qdot)]
    t = lib.pydy_cpu_eval(100, *args) / 100
    n = max(50, int(0.05 / t))
    ev = pm.eval
    return pm, load, {
        "pydy_evaluate_c": lambda: lib.pydy_cpu_eval(n, *args) / n,
        "pydy_eval_python": lambda: thread_time(lambda: ev(qv, uv, r, p, M, F, qdot), n // 4 + 1),
        "pydy_rhs_python": lambda: thread_time(lambda: pm.rhs(x, 0.0, r, p), n // 8 + 1),
    }


def _pydy_check(pm, m, order):
    """PyDy's accelerations against ours at the benchmark state (relative)."""
    from pydy_model import constants
    J = m.J
    q, qd, Om, tau = _state(J, order)
    xd = pm.rhs(np.r_[0.1, q, Om, qd], 0.0, np.array([tau]), constants(PLATE, HUB))
    M, Q = m.mass_and_forces(q, qd, Om, tau)
    a = np.linalg.solve(M, Q)
    return float(np.abs(xd[J + 1:] - a).max() / np.abs(a).max())


def run(pydy: bool = True) -> dict:
    from numpy_fast import FastNumpyModel
    res = {"derive_s": _derive_time(), "cases": [], "pydy_builds": {}}
    res["peak"] = fma_peak()
    data = equations("plate")
    for order, nx, ny in CASES:
        t0 = time.perf_counter()
        ours = runtime.build_model(CONFIG, nx, ny, order=order)
        setup = time.perf_counter() - t0
        today = runtime.build_model(CONFIG, nx, ny, order=order, scheme="legendre", solver="cholesky")
        generic = runtime.build_model(CONFIG, nx, ny, order=order, scheme=ours.scheme, specialize=False)
        c_ours, c_today, c_gen = _C(ours, order), _C(today, order), _C(generic, order)
        nm = FastNumpyModel(CONFIG, nx, ny, order)
        q, qd, Om, tau = _state(nx * ny, order)
        nn = max(3, int(0.05 / max(thread_time(lambda: nm.accelerations(q, qd, Om, tau), 3), 1e-9)))
        contenders = {
            "today_kernel": c_today.kernel, "today_rhs": c_today.rhs,
            "ours_kernel": c_ours.kernel, "ours_rhs": c_ours.rhs,
            "generic_kernel": c_gen.kernel, "generic_rhs": c_gen.rhs,
            "numpy_rhs": lambda: thread_time(lambda: nm.accelerations(q, qd, Om, tau), nn),
        }
        case = {"order": order, "nx": nx, "ny": ny, "J": nx * ny, "scheme": ours.scheme,
                "specialized": ours.specialized, "solver": ours.solver, "setup_s": setup}
        if pydy and order == "hoc" and (nx, ny) in PYDY_SIZES:
            pm, load, extra = _pydy_contenders(nx, ny, order)
            contenders.update(extra)
            case["pydy_build"] = pm.build
            case["pydy_load_s"] = load
            case["pydy_accel_rel_diff"] = _pydy_check(pm, ours, order)
        meta = variant_metadata("plate", ours.effects)
        case["ops"] = S.operation_counts(data, meta, nx, ny)
        case["grid"] = list(S.grid(data, meta, nx, ny))
        case["ops_terms"] = _ops_breakdown(meta, S.sizes(data, meta, nx, ny), ours.scheme)
        case["times"] = interleaved(contenders, rounds=3)
        res["cases"].append(case)
        print(f"kernels: {order} {nx}x{ny} done", file=sys.stderr, flush=True)
    return res


def _ops_breakdown(meta, env, scheme) -> dict:
    """FMA counts of the right-hand side kernel by kind of step (from the
    generated cost terms): which part of the operation count is where."""
    fn = "free_mass_forces"
    kinds = {"fields at the points (keeps, contractions)": ("Nx*Nx*P", "Ny*Ny*P", "Nx*P", "Ny*P", "Nx*Ny*H",
                                                          "Nx*Ny*G", "(Nx*Ny*Ny + Nx*Nx*Ny)*P"),
             "mass-matrix Kronecker sums": ("J*J*H", "J*J*G"),
             "dense fused arrays": ("J*J", "J"),
             "vector pairings": ("J*H", "J*G", "J*P"),
             "point-wise weights and products": ("P", "2*P")}
    out = {}
    for term in meta["schemes"][scheme]["ops"][fn].split(" + "):
        v = float(eval(term, {"__builtins__": {}}, env))  # noqa: S307 (generated text)
        base = term.split("/")[0]
        for name, keys in kinds.items():
            if base in keys or any(base == f"{d}*{k}" for k in keys for d in range(2, 9)):
                out[name] = out.get(name, 0.0) + v
                break
        else:
            out["other"] = out.get("other", 0.0) + v
    return out


def markdown(res: dict) -> str:
    peak = res["peak"]["fma_per_s"]
    out = ["## Kernels", "",
           f"`python -m derive` (derive + codegen of all variants, any mode count): **{res['derive_s']:.1f} s**. "
           "Times are thread CPU time per call in a C loop (median of 3 interleaved rounds); "
           "*kernel* = mass matrix + forces, *rhs* = kernel + solve (what the integrator calls). "
           "*today* = Legendre scheme, size-generic module, Cholesky of the whole mass matrix per call; "
           "*ours* = the default build (scheme by operation count, compiled for the mode count, "
           "constant mass block factored once).", ""]
    rows = []
    for c in res["cases"]:
        t = {k: v["median"] for k, v in c["times"].items()}
        py = t.get("pydy_evaluate_c")
        rows.append([c["order"], f"{c['nx']}x{c['ny']}", c["scheme"] + (" (compiled for size)" if c["specialized"] else ""),
                     us(t["today_kernel"]), us(t["today_rhs"]), us(t["ours_kernel"]), us(t["ours_rhs"]),
                     f"**{t['today_rhs'] / t['ours_rhs']:.1f}x**",
                     us(py) if py else "", f"**{py / t['ours_rhs']:.2f}x**" if py else "",
                     us(t["numpy_rhs"]), f"{t['numpy_rhs'] / t['ours_rhs']:.0f}x"])
    out.append(table(["order", "modes", "scheme", "today kernel [us]", "today rhs [us]", "ours kernel [us]",
                      "ours rhs [us]", "rhs vs today", "PyDy M,F (C loop) [us]", "PyDy M,F / ours rhs",
                      "NumPy rhs [us]", "NumPy / ours"], rows))
    out += ["", "PyDy (same Lagrangian, `LagrangesMethod`, `generate_ode_function(generator=\"cython\")`, "
            "minimal mass-matrix form; build cached under `benchmarks/.cache/pydy`):", ""]
    prow = []
    for c in res["cases"]:
        if "pydy_build" not in c:
            continue
        t = {k: v["median"] for k, v in c["times"].items()}
        b = c["pydy_build"]["seconds"]
        prow.append([f"{c['order']} {c['nx']}x{c['ny']}", f"{b['expand_lagrangian_s'] + b['lagranges_method_s']:.0f}",
                     f"{b['generate_and_compile_s']:.0f}", f"{b['total_s']:.0f}", c["pydy_build"]["date"],
                     us(t["pydy_evaluate_c"]), us(t["pydy_eval_python"]), us(t["pydy_rhs_python"]),
                     f"{c['pydy_accel_rel_diff']:.1e}"])
    out.append(table(["model", "Lagrangian + LagrangesMethod [s]", "codegen + compile [s]", "build total [s]",
                      "built", "evaluate, C loop [us]", "eval via Cython [us]", "rhs (PyDy wrapper) [us]",
                      "accelerations vs ours (rel.)"], prow))
    out += ["", "### The floor", "",
            f"Measured FMA peak of one core: **{peak / 1e9:.1f} GFMA/s** "
            f"({res['peak']['note']}). Operation counts are the FMAs of the generated code "
            "(the cost terms codegen emits per scheme and function, `generated/<variant>.json`).", ""]
    muladd = res["peak"].get("muladd_per_s")
    if muladd:
        contracted = muladd > 0.75 * peak
        out += [f"The same multiply-adds written as the kernels write them (`a * x + y`) and compiled with the "
                f"kernels' flags run at **{muladd / 1e9:.1f} G/s**, {100 * muladd / peak:.0f} % of the FMA peak: "
                + ("the kernels lose nothing here by how their multiply-adds are compiled." if contracted else
                   "the flags keep multiplies and adds separate (GCC contracts `a * b + c` into an FMA only "
                   "outside ISO C mode or with `-ffp-contract=fast`, and the kernels are built with `-std=c99`), "
                   f"so a kernel can reach at most about {100 * muladd / peak:.0f} % of the FMA peak with these "
                   "flags. Allowing contraction is the next step to measure; it changes results in the last bits."), ""]
    frows = []
    for c in res["cases"]:
        t = {k: v["median"] for k, v in c["times"].items()}
        ops = c["ops"]
        o_ours = ops[c["scheme"]]["free_mass_forces"]
        o_leg = ops["legendre"]["free_mass_forces"]
        grid = f"{c['grid'][0]}x{c['grid'][1]}" if c["grid"] != [1, 1] else "(no factored arrays)"
        frows.append([c["order"], f"{c['nx']}x{c['ny']}", grid,
                      f"{o_leg:,.0f}", f"{100 * o_leg / (t['today_kernel'] * peak):.1f} %",
                      f"{o_ours:,.0f}", f"{100 * o_ours / (t['ours_kernel'] * peak):.1f} %",
                      f"{100 * (t['ours_rhs'] - t['ours_kernel']) / t['ours_rhs']:.0f} %"])
    out.append(table(["order", "modes", "Gauss grid", "FMAs, Legendre", "of peak (today)", "FMAs, ours",
                      "of peak (ours)", "solve share of ours rhs"], frows))
    out += ["", "Where the FMAs of our right-hand-side kernel are (operation count by kind of step):", ""]
    kinds = sorted({k for c in res["cases"] for k in c["ops_terms"]})
    brows = []
    for c in res["cases"]:
        tot = sum(c["ops_terms"].values()) or 1.0
        brows.append([f"{c['order']} {c['nx']}x{c['ny']}"] +
                     [f"{100 * c['ops_terms'].get(k, 0.0) / tot:.0f} %" for k in kinds])
    out.append(table(["model"] + kinds, brows))
    hoc = [c for c in res["cases"] if c["order"] == "hoc"]
    foac = [c for c in res["cases"] if c["order"] == "foac"]
    red = [c["ops"]["legendre"]["free_mass_forces"] / c["ops"][c["scheme"]]["free_mass_forces"] for c in hoc]
    eff = [100 * c["ops"][c["scheme"]]["free_mass_forces"] / (c["times"]["ours_kernel"]["median"] * peak) for c in hoc]
    out += ["", "Reading the floor:", "",
            f"* **hoc**: the quadrature scheme needs {min(red):.1f}-{max(red):.1f}x fewer FMAs than the Legendre "
            "factorization over these mode counts, because the running-integral kernels are outer products in the "
            "direction they do not integrate (`HX` in zeta, `HY` in xi): the quartic mass term becomes a sum of "
            "Kronecker products over one direction's Gauss points instead of a rank-P update. The kernel runs "
            f"at {min(eff):.1f}-{max(eff):.1f} % of the FMA peak: its loops run over the Gauss points of one "
            "direction (tens) and the modes of one direction (a few), so the vector units are mostly partly "
            "filled and the many small steps are latency-bound. Most of the operations are the fields at the "
            "points (the `q` and `qd` contractions of `HX`, `HY`, `psi`). From 8 Gauss points on, their sums run "
            "side by side in registers, and the Kronecker sums make one pass per block over an outer-product "
            "table formed once per call; what is left at 5x7 and above is bound by loads, stores and the "
            "scattered writes into M (the Kronecker sums with their writes about a quarter of the kernel, the "
            "keeps about a tenth) more than by multiply-adds. Contracting `q` and `qd` in one pass over each "
            "table was tried and was not faster once the tables fit in the L1 cache; the symmetry of `hx_rr'` "
            "in the keeps is not used yet.",
            "* **foac**: only dense arrays, fused per contraction pattern and power of Omega into one matrix "
            "each at model build (the stiffness `K_B + Omega^2 (C - M)` is two matrix-vector products); the "
            "modal mass block is constant and factored once, so the solve is a block elimination on the hub "
            "row (`J^2`) instead of a Cholesky factorization (`(J+1)^3/6`). What is left is a handful of "
            "`J x J` matrix-vector products, memory-bound at these sizes."
            + (f" At {foac[-1]['nx']}x{foac[-1]['ny']} the solve is "
               f"{100 * (foac[-1]['times']['ours_rhs']['median'] - foac[-1]['times']['ours_kernel']['median']) / foac[-1]['times']['ours_rhs']['median']:.0f} % "
               "of the right-hand side." if foac else ""),
            "* **the solve** (hoc): a Cholesky factorization of the `(J+1) x (J+1)` mass matrix per call, "
            "latency-bound at small J (one square root and one division per pivot in a dependent chain)."]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    import json
    r = run()
    print(json.dumps(r, indent=1, default=float))
    print(markdown(r))
