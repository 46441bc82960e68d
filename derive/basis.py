"""Exact polynomial assumed-mode bases (docs/physics.md section 1, paper eqs. 4-6).

The plate's assumed modes are separable, ``psi_j(xi, zeta) = X_r(xi) Y_s(zeta)``
on the unit square (``xi = x/a``, ``zeta = y/b``), with the clamped-edge
factor ``xi^2`` in ``X_r`` and Chebyshev polynomials mapped to ``[0, 1]``:

    X_r(xi)   = xi^2 T_{r-1}(2 xi - 1),   r = 1..Nx
    Y_s(zeta) = T_{s-1}(2 zeta - 1),      s = 1..Ny
    j = (r - 1) Ny + s                    (0-based: j = r0 * Ny + s0)

The paper's ``phi_j = x^2 P_r(x) P_s(y)`` is ``a^2 psi_j``: the same span, so
the same model; the project's generalized coordinates ``q_j`` are therefore in
metres (``w = sum_j psi_j q_j``), which keeps tolerances meaningful.

Polynomials are tuples of :class:`fractions.Fraction` coefficients in
ascending powers, so every integral of products of basis functions is exact.
No SymPy is needed here: the runtime imports this module.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

Poly = tuple  # tuple[Fraction, ...], ascending powers, no trailing zeros


def poly(coeffs) -> Poly:
    """Normalized polynomial from an iterable of rational coefficients."""
    c = [Fraction(x) for x in coeffs]
    while c and c[-1] == 0:
        c.pop()
    return tuple(c)


ZERO: Poly = ()
ONE: Poly = (Fraction(1),)
X: Poly = (Fraction(0), Fraction(1))


def add(p: Poly, q: Poly) -> Poly:
    n = max(len(p), len(q))
    return poly((p[i] if i < len(p) else 0) + (q[i] if i < len(q) else 0) for i in range(n))


def scale(p: Poly, s) -> Poly:
    return poly(s * c for c in p)


def mul(p: Poly, q: Poly) -> Poly:
    if not p or not q:
        return ZERO
    out = [Fraction(0)] * (len(p) + len(q) - 1)
    for i, pi in enumerate(p):
        if pi:
            for j, qj in enumerate(q):
                out[i + j] += pi * qj
    return poly(out)


def deriv(p: Poly) -> Poly:
    return poly(i * p[i] for i in range(1, len(p)))


def running_integral(p: Poly) -> Poly:
    """``int_0^x p(s) ds``."""
    return poly([Fraction(0)] + [c / (i + 1) for i, c in enumerate(p)])


def integral01(p: Poly) -> Fraction:
    """``int_0^1 p(x) dx``, exact."""
    return sum((c / (i + 1) for i, c in enumerate(p)), Fraction(0))


def value(p: Poly, x: Fraction) -> Fraction:
    """Exact value ``p(x)`` at a rational point."""
    out = Fraction(0)
    for c in reversed(p):
        out = out * x + c
    return out


def degree(p: Poly) -> int:
    return len(p) - 1


def evaluate(p: Poly, x):
    """Horner evaluation; works on floats and numpy arrays."""
    out = 0.0 * x
    for c in reversed(p):
        out = out * x + float(c)
    return out


@lru_cache(maxsize=None)
def chebyshev_01(n: int) -> Poly:
    """``T_n(2x - 1)``: Chebyshev polynomial of the first kind mapped to [0, 1]."""
    if n == 0:
        return ONE
    t = (Fraction(-1), Fraction(2))  # 2x - 1
    prev, cur = ONE, t
    for _ in range(n - 1):
        prev, cur = cur, add(scale(mul(t, cur), 2), scale(prev, -1))
    return cur


@lru_cache(maxsize=None)
def legendre_01(n: int) -> Poly:
    """Shifted Legendre polynomial ``P_n(2x - 1)``; ``int_0^1 P_m P_n = delta_mn/(2n+1)``."""
    if n == 0:
        return ONE
    t = (Fraction(-1), Fraction(2))
    prev, cur = ONE, t
    for k in range(1, n):
        # (k+1) P_{k+1} = (2k+1) t P_k - k P_{k-1}
        prev, cur = cur, scale(add(scale(mul(t, cur), 2 * k + 1), scale(prev, -k)), Fraction(1, k + 1))
    return cur


def legendre_coefficients(p: Poly, n_terms: int) -> tuple[Fraction, ...]:
    """Exact coefficients ``c_k`` of ``p = sum_k c_k P_k(2x-1)`` for ``k < n_terms``.

    With ``n_terms > degree(p)`` the expansion is complete; fewer terms give
    the exact orthogonal projection, which is all a pairing ``int p g`` with a
    polynomial ``g`` of degree ``< n_terms`` needs.
    """
    return tuple((2 * k + 1) * integral01(mul(p, legendre_01(k))) for k in range(n_terms))


@dataclass(frozen=True)
class ClampedChebyshevBasis:
    """The paper's basis: ``xi^p T_{r-1}(2 xi - 1)`` along x (p = clamp power, 2 for a
    clamped edge), plain mapped Chebyshev along y.  Another basis is another class
    with the same two methods."""

    clamp_power: int = 2

    def x_functions(self, nx: int) -> tuple[Poly, ...]:
        """``X_r``, r = 1..nx, on [0, 1] in xi."""
        xp = poly([0] * self.clamp_power + [1])
        return tuple(mul(xp, chebyshev_01(r)) for r in range(nx))

    def y_functions(self, ny: int) -> tuple[Poly, ...]:
        """``Y_s``, s = 1..ny, on [0, 1] in zeta."""
        return tuple(chebyshev_01(s) for s in range(ny))


def mode_index(r0: int, s0: int, ny: int) -> int:
    """0-based mode number of the 0-based pair (r0, s0): ``j = r0 * Ny + s0``."""
    return r0 * ny + s0
