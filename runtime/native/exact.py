"""The exact order's quadrature: the grid of its point-wise terms and the tables the kernels read.

The exact kinematics (``derive/exact.py``) integrates the unit tangent along
each fibre: its terms are running integrals along the span of functions of the
section angle, which are not polynomials.  They are evaluated on a composite
Gauss grid along the span, ``xe`` elements of ``xn`` Gauss-Legendre nodes,
where each element's running integral is the exact integral of the
polynomial through its nodes (spectrally accurate for these smooth
integrands), and ``xh`` Gauss nodes across the width.

:func:`grid` chooses the sizes for a mode count (the integrands carry the
modes' polynomials of degree ``Nx + 1`` inside ``cos`` and ``sin``);
:func:`tables` computes the tables of ``templates/exact.c.j2`` (``s->xtab``).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from derive import basis as B

__all__ = ["ExactGrid", "grid", "tables", "tip_nodes"]


class ExactGrid(tuple):
    """``(xe, xn, xh)``: elements and nodes per element along the span, nodes across."""

    @property
    def xe(self) -> int:
        return self[0]

    @property
    def xn(self) -> int:
        return self[1]

    @property
    def xh(self) -> int:
        return self[2]

    @property
    def xg(self) -> int:
        return self[0] * self[1]


def grid(nx: int, ny: int, structure: str) -> ExactGrid:
    """The grid of a mode count: one element of ``2 nx + 6`` Gauss nodes along the
    span, ``ny + 2`` nodes across a plate (one for a beam).

    The integrands are entire functions of the section angle, a polynomial of
    degree ``nx + 1`` along the span, so one element converges spectrally: at a
    tip deflection of half the length (a smooth, physical shape) ``2 nx + 6``
    nodes give M and Q to 1e-11 .. 1e-13 of a 128-node grid for nx = 3 .. 10,
    where composite grids of 8-node elements with as many or more nodes give
    1e-8 at nx >= 8, and ``2 nx + 4`` nodes about 1e-10."""
    return ExactGrid((1, 2 * nx + 6, 1 if structure.startswith("beam") else ny + 2))


@lru_cache(maxsize=None)
def _element(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes ``t`` and weights ``w`` on [0, 1] and the integration matrix
    ``S[i][j] = int_0^{t_i} l_j(t) dt`` of the Lagrange polynomials on the nodes."""
    x, w = np.polynomial.legendre.leggauss(n)
    t, w = (x + 1.0) / 2.0, w / 2.0
    V = np.polynomial.legendre.legvander(x, n - 1)          # P_k(x_j)
    C = np.linalg.inv(V)                                      # l_j = sum_k C[k, j] P_k
    S = np.empty((n, n))
    for j in range(n):
        antider = np.polynomial.legendre.legint(C[:, j], lbnd=-1.0)
        S[:, j] = np.polynomial.legendre.legval(x, antider) / 2.0   # d(xi) = dx / 2
    return t, w, S


def _nodes(g: ExactGrid) -> tuple[np.ndarray, np.ndarray]:
    """Span nodes ``xi`` (xg,) and weights in xi (xg,) of the composite grid."""
    t, w, _ = _element(g.xn)
    he = 1.0 / g.xe
    xi = np.concatenate([(e + t) * he for e in range(g.xe)])
    return xi, np.tile(w * he, g.xe)


def tables(nx: int, ny: int, values: dict, g: ExactGrid, structure: str) -> list[np.ndarray]:
    """The tables ``[W, S, w, XP, YZ, he]`` of ``s->xtab`` (``templates/exact.c.j2``):
    weights times the area element [m^2 or m] at ``p = h xg + g``, the element
    integration matrix and Gauss weights (per unit element length), ``X_r'(xi)/a``
    at the span nodes [1/m] (Nx x xg), ``Y_s(zeta)`` at the width nodes (Ny x xh)
    and the element length [m]."""
    a = float(values["a"])
    xi, wx = _nodes(g)
    if structure.startswith("beam"):
        zeta, wz, area = np.array([0.5]), np.array([1.0]), a
    else:
        z, wzz = np.polynomial.legendre.leggauss(g.xh)
        zeta, wz, area = (z + 1.0) / 2.0, wzz / 2.0, a * float(values["b"])
    basis = B.ClampedChebyshevBasis()
    XP = np.stack([B.evaluate(B.deriv(p), xi) for p in basis.x_functions(nx)]) / a     # (Nx, G) [1/m]
    YZ = np.stack([B.evaluate(p, zeta) for p in basis.y_functions(ny)])                  # (Ny, H)
    W = (np.outer(wz, wx) * area).ravel()                                                # p = h G + g
    _, w, S = _element(g.xn)
    return [np.ascontiguousarray(W), np.ascontiguousarray(S.ravel()), np.ascontiguousarray(w),
            np.ascontiguousarray(XP), np.ascontiguousarray(YZ), np.array([a / g.xe])]


def tip_nodes(nx: int, ny: int, values: dict, g: ExactGrid, zeta: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """``(chi (J, G), w (G,))`` along the fibre at ``zeta`` (default the centre line):
    the tip's deflection is ``Z(a) = sum_g w_g sin(chi_g . q)`` [m]."""
    a = float(values["a"])
    xi, wx = _nodes(g)
    basis = B.ClampedChebyshevBasis()
    X1 = np.stack([B.evaluate(B.deriv(p), xi) for p in basis.x_functions(nx)]) / a
    Y = np.array([B.evaluate(p, zeta) for p in basis.y_functions(ny)])
    chi = np.einsum("rg,s->rsg", X1, Y).reshape(nx * ny, g.xg)
    return chi, wx * a
