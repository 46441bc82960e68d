"""Contraction schemes of the generated kernels: tables and the choice of scheme.

Every variant (``generated/<s>_<variant>.c``) evaluates its records in two
exact schemes (``derive/codegen.py``, ``derive/quadrature.py``):

* ``legendre``: rank-3/4 arrays through their Legendre factorization, dense
  arrays record by record;
* ``quadrature``: the kernels at a tensor Gauss grid exact for every
  factored pairing, dense arrays fused per contraction pattern.

The variant's metadata carries, per scheme and function, its FMA count as an
expression in the sizes; :func:`choose` evaluates them for a mode count and
takes the cheaper scheme for the right-hand side (``ROTPLATE_SCHEME``
forces one).  :func:`tables` computes the quadrature tables from their
recipes: Gauss-Legendre nodes and weights, kernel factors at the nodes
(evaluated exactly in rational arithmetic, rounded once) and the fused dense
arrays ``sum_i c_i(params) A_i``.
"""
from __future__ import annotations

from fractions import Fraction
from functools import lru_cache

import numpy as np

from derive import coefficients as C
from derive import kernels as K
from derive.kernels import kernel_from_json

from ..model.equations import evaluate
from ..plumbing import environment

SCHEMES = ("legendre", "quadrature")
CODES = {"legendre": 0, "quadrature": 1}


def grid(data: dict, meta: dict, nx: int, ny: int) -> tuple[int, int]:
    """Gauss points per direction that integrate every factored pairing of the
    variant exactly (``n`` points are exact to degree ``2n - 1``)."""
    gx = gz = 1
    for name in meta["quadrature"]["tensors"]:
        t = data["tensors"][name]
        (fx, fz), (hx, hz) = (K.degrees(kernel_from_json(t[s]), nx, ny) for s in ("F", "G"))
        gx, gz = max(gx, (fx + hx) // 2 + 1), max(gz, (fz + hz) // 2 + 1)
    return gx, gz


@lru_cache(maxsize=None)
def gauss01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1.0) / 2.0, w / 2.0


def _exact(p, x: float) -> float:
    """Polynomial with rational coefficients at a float node, exactly, rounded once."""
    fx = Fraction(x)
    acc = Fraction(0)
    for c in reversed(p):
        acc = acc * fx + c
    return float(acc)


@lru_cache(maxsize=None)
def _factor_values(kernel_key: str, d: str, nx: int, ny: int, n: int) -> np.ndarray:
    """``[i..][k]``: the ``d`` factor of a kernel at the ``n`` Gauss nodes."""
    kernel = kernel_from_json(eval(kernel_key))  # noqa: S307 (repr of our own JSON lists)
    fx, fz = K.separable(kernel, nx, ny)
    fam, N = (fx, nx) if d == "x" else (fz, ny)
    rank = K.rank(kernel)
    nodes = gauss01(n)[0]
    out = np.zeros((N,) * rank + (n,))
    for idx, p in fam.items():
        out[idx] = [_exact(p, x) for x in nodes]
    out.setflags(write=False)
    return out


def _expand(v: np.ndarray, d: str, gx: int, gz: int) -> np.ndarray:
    """Repeat a 1-D table over the other direction: ``[i..][p]``, ``p = g gz + h``."""
    if d == "x":
        full = np.repeat(v[..., :, None], gz, axis=-1)
    else:
        full = np.repeat(v[..., None, :], gx, axis=-2)
    return full.reshape(v.shape[:-1] + (gx * gz,))


def tables(data: dict, meta: dict, nx: int, ny: int, values: dict, gx: int, gz: int) -> list[np.ndarray]:
    """Arrays of the variant's quadrature tables, in ``s->tab`` order."""
    out = []
    for rec in meta["quadrature"]["tables"]:
        kind = rec["kind"]
        if kind == "weights":
            (_, wx), (_, wz) = gauss01(gx), gauss01(gz)
            arr = np.outer(wx, wz).ravel()
        elif kind in ("factor", "full"):
            d = rec["dir"]
            v = _factor_values(repr(rec["kernel"]), d, nx, ny, gx if d == "x" else gz)
            arr = _expand(v, d, gx, gz) if rec["expand"] else v
        elif kind == "fused":
            arr = 0.0
            for tname, trans, coef in rec["terms"]:
                t = data["tensors"][tname]
                A = np.asarray(C.dense(kernel_from_json(t["F"]), kernel_from_json(t["G"]), nx, ny))
                arr = arr + evaluate(coef, values) * (A.T if trans else A)
            arr = np.atleast_1d(np.asarray(arr, dtype=float))
        else:
            raise ValueError(f"unknown table kind {kind!r}")
        out.append(np.ascontiguousarray(arr, dtype=float).ravel())
    return out


def sizes(data: dict, meta: dict, nx: int, ny: int) -> dict:
    """Size variables of the operation counts (``J, Nx, Ny, G, H, P`` and the
    Legendre term counts ``P_<t>, Px_<t>, Pz_<t>``)."""
    gx, gz = grid(data, meta, nx, ny)
    env = {"J": nx * ny, "Nx": nx, "Ny": ny, "G": gx, "H": gz, "P": gx * gz}
    for name, t in data["tensors"].items():
        if t["storage"] != "factors":
            continue
        (fx, fz), (hx, hz) = (K.degrees(kernel_from_json(t[s]), nx, ny) for s in ("F", "G"))
        px, pz = 1 + min(fx, hx), 1 + min(fz, hz)
        env.update({f"P_{name}": px * pz, f"Px_{name}": px, f"Pz_{name}": pz})
    return env


def operation_counts(data: dict, meta: dict, nx: int, ny: int) -> dict:
    """``{scheme: {function: FMAs}}`` of one variant at one mode count."""
    env = sizes(data, meta, nx, ny)
    return {sch: {fn: float(eval(expr, {"__builtins__": {}}, env))  # noqa: S307 (generated text)
                  for fn, expr in v["ops"].items()}
            for sch, v in meta["schemes"].items()}


def choose(data: dict, meta: dict, nx: int, ny: int, motion: str, scheme: str | None = None) -> str:
    """The scheme of a model: ``scheme`` if given, else ``$ROTPLATE_SCHEME``,
    else the one with the fewest FMAs in the right-hand side's kernel."""
    scheme = scheme or environment.scheme()
    if scheme is not None:
        if scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, not {scheme!r}")
        return scheme
    fn = "free_mass_forces" if motion == "free" else "prescribed_mass_forces"
    ops = operation_counts(data, meta, nx, ny)
    return min(SCHEMES, key=lambda s: (ops[s][fn], SCHEMES.index(s)))


def specialize(flag: bool | None = None) -> bool:
    """Whether to compile the quadrature kernels for the model's mode count:
    ``flag`` if given, else ``$ROTPLATE_SPECIALIZE`` (``0`` = no), else yes."""
    if flag is not None:
        return bool(flag)
    return environment.specialize()
