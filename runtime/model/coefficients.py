"""The exact coefficient arrays of the derived equations, in floats.

Every term of the derived equations (``runtime.model.equations``) contracts a
coefficient array: the pairing integral ``int int F_I G_J`` of two mode-indexed
fields of ``derive.kernels`` over the unit square.  The basis is polynomial,
so ``derive.coefficients`` computes each array exactly in rationals; here they
are rounded once into the layout the compiled kernels read.

Shapes: ``J = Nx Ny`` modes; dense arrays (rank <= 2) are ``J^rank`` doubles,
row-major; the factored rank-3/4 arrays are given by their Legendre factors.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from derive import basis as B
from derive import coefficients as C
from derive.kernels import kernel_from_json

from .equations import equations, evaluate

__all__ = ["coefficient_arrays", "damping_matrix", "tip_shape"]


@lru_cache(maxsize=64)
def coefficient_arrays(structure: str, tensors: tuple[str, ...], nx: int, ny: int) -> dict:
    """Float arrays of the named coefficient arrays, as the C struct wants them.

    Parameters
    ----------
    structure : str
        Derived structure (``plate``, ``beam``, ``plate_ext``, ``beam_ext``).
    tensors : tuple of str
        Names of the coefficient arrays (``generated/<structure>_equations.json``).
    nx, ny : int
        Mode counts along x and y.

    Returns
    -------
    dict
        Dense arrays (rank <= 2, ``J^rank`` doubles) by name; factored arrays as
        ``P_<name>``, ``Px_<name>``, ``Pz_<name>`` (term counts), ``<name>_norm``,
        ``<name>_F`` (dense factor), ``<name>_Fx``, ``<name>_Fz`` (separable
        factors), and the same for ``G`` when the sides differ.
    """
    data = equations(structure)
    out = {}
    for name in tensors:
        t = data["tensors"][name]
        F, G = kernel_from_json(t["F"]), kernel_from_json(t["G"])
        if t["storage"] == "dense":
            out[name] = np.ascontiguousarray(C.dense(F, G, nx, ny), dtype=float)
            continue
        f = C.factors(F, G, nx, ny)
        out[f"P_{name}"], out[f"Px_{name}"], out[f"Pz_{name}"] = int(f["norm"].size), f["px"], f["pz"]
        out[f"{name}_norm"] = f["norm"]
        for side in ("F",) if t["same_sides"] else ("F", "G"):
            for part in ("", "x", "z"):
                out[f"{name}_{side}{part}"] = np.ascontiguousarray(f[side + part])
    return out


def damping_matrix(structure: str, effects, values: dict, Nx: int, Ny: int) -> np.ndarray:
    """``C`` (J x J) of the Rayleigh dissipation ``R = 1/2 qd^T C qd`` from the derived
    ``Rdiss`` records of ``effects`` (zero without damping effects); the generalized
    damping forces are ``-C qd`` [N]."""
    data = equations(structure)
    recs = [r for r in data["records"].get("Rdiss", []) if r["effect"] in set(effects)]
    J = Nx * Ny
    out = np.zeros((J, J))
    arrays = coefficient_arrays(structure, tuple(sorted({r["tensor"] for r in recs})), Nx, Ny)
    for r in recs:                       # R = sum coef * A[qd, qd]
        A = arrays[r["tensor"]]
        out += evaluate(r["coef"], values) * (A + A.T)
    return out


def tip_shape(nx: int, ny: int, xi: float = 1.0, zeta: float = 0.5) -> np.ndarray:
    """The assumed modes at one point of the body: ``w(xi, zeta) = tip_shape @ q`` [m].

    Parameters
    ----------
    nx, ny : int
        Mode counts along x and y (``J = nx ny``).
    xi, zeta : float
        The point as fractions of the length and the width (default: the tip
        midpoint ``x = a, y = b/2``).

    Returns
    -------
    numpy.ndarray
        ``psi_j(xi, zeta)``, shape (J,), ``j = r ny + s`` (0-based).
    """
    basis = B.ClampedChebyshevBasis()
    X = [B.evaluate(p, xi) for p in basis.x_functions(nx)]
    Y = [B.evaluate(p, zeta) for p in basis.y_functions(ny)]
    return np.array([X[r] * Y[s] for r in range(nx) for s in range(ny)])
