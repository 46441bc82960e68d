"""Mode-indexed kernel fields and their exact, separable evaluation.

A *kernel* is a field on the unit square that carries mode indices, e.g. the
basis ``psi_i(xi, zeta)`` (one index) or the foreshortening kernel
``HX_ij(xi, zeta) = int_0^xi psi_i,e psi_j,e de`` (two indices).  The
derivation (``derive.field``) builds kernels from the basis with four
operations, and this module evaluates them exactly for a given basis and mode
count.  Kernels are plain nested tuples, so they hash, compare and serialize:

    ("psi",)                  basis psi_i                       rank 1
    ("d", var, K)             d K / d var, var in {"xi", "zeta"}  rank of K
    ("mul", K1, K2)           K1_I K2_J (indices concatenated)  rank r1 + r2
    ("rint", var, K)          int_0^var K d var                 rank of K
    ("mono", px, pz)          xi^px zeta^pz (a weight)          rank 0
    ("rint_from", var, c, K)  int_c^var K d var (c a rational    rank of K
                              written as text, e.g. "1/2")
    ("at", var, c, K)         K with var = c: a kernel constant  rank of K
                              in var (a field at a point)

Every operation preserves separability in ``xi`` and ``zeta``, so a kernel is
stored as two families of 1-D polynomials: ``fx[r_1..r_k]`` and
``fz[s_1..s_k]`` with ``K_{j_1..j_k} = fx[r..] * fz[s..]`` and
``j = r * Ny + s``.
"""
from __future__ import annotations

from fractions import Fraction
from functools import lru_cache
from itertools import product

from . import basis as B

PSI = ("psi",)


def kernel_to_json(k) -> list:
    """A kernel as nested lists (JSON has no tuples)."""
    return [kernel_to_json(x) if isinstance(x, tuple) else x for x in k]


def kernel_from_json(k) -> tuple:
    """Inverse of :func:`kernel_to_json`."""
    return tuple(kernel_from_json(x) if isinstance(x, list) else x for x in k)


def d(var: str, k: tuple) -> tuple:
    return ("d", var, k)


def mul(k1: tuple, k2: tuple) -> tuple:
    return ("mul", k1, k2)


def rint(var: str, k: tuple) -> tuple:
    return ("rint", var, k)


def mono(px: int = 0, pz: int = 0) -> tuple:
    return ("mono", px, pz)


def rint_from(var: str, origin, k: tuple) -> tuple:
    """``int_origin^var k d var`` (``origin`` a rational, kept as text)."""
    return ("rint_from", var, str(Fraction(origin)), k)


def at(var: str, value, k: tuple) -> tuple:
    """``k`` evaluated at ``var = value`` (``value`` a rational, kept as text)."""
    return ("at", var, str(Fraction(value)), k)


def rank(k: tuple) -> int:
    """Number of mode indices a kernel carries."""
    tag = k[0]
    if tag == "psi":
        return 1
    if tag == "mono":
        return 0
    if tag in ("d", "rint"):
        return rank(k[2])
    if tag in ("rint_from", "at"):
        return rank(k[3])
    if tag == "mul":
        return rank(k[1]) + rank(k[2])
    raise ValueError(f"unknown kernel node {k!r}")


def name(k: tuple) -> str:
    """Readable, C-identifier-safe name, e.g. ``rint_xi_(d_xi_psi*d_xi_psi)``."""
    tag = k[0]
    if tag == "psi":
        return "psi"
    if tag == "mono":
        px, pz = k[1], k[2]
        parts = ([f"xi{px}" if px > 1 else "xi"] if px else []) + \
                ([f"zeta{pz}" if pz > 1 else "zeta"] if pz else [])
        return "*".join(parts) or "one"
    if tag == "d":
        return f"d_{k[1]}_{name(k[2])}"
    if tag == "rint":
        return f"rint_{k[1]}({name(k[2])})"
    if tag in ("rint_from", "at"):
        return f"{tag}_{k[1]}{k[2].replace('/', '_')}({name(k[3])})"
    if tag == "mul":
        return f"({name(k[1])}*{name(k[2])})"
    raise ValueError(f"unknown kernel node {k!r}")


def symmetries(k: tuple) -> list[tuple[int, ...]]:
    """Index permutations ``p`` with ``K_{I[p]} == K_I`` for every basis.

    Found structurally: a product of two identical kernels is symmetric under
    swapping their index blocks; derivatives and running integrals inherit
    the symmetry of their argument.
    """
    tag = k[0]
    r = rank(k)
    ident = tuple(range(r))
    if tag in ("psi", "mono"):
        return [ident]
    if tag in ("d", "rint"):
        return symmetries(k[2])
    if tag in ("rint_from", "at"):
        return symmetries(k[3])
    if tag == "mul":
        r1 = rank(k[1])
        s1, s2 = symmetries(k[1]), symmetries(k[2])
        group = [tuple(p1) + tuple(r1 + i for i in p2) for p1 in s1 for p2 in s2]
        if k[1] == k[2]:
            swap = tuple(range(r1, r)) + tuple(range(r1))
            group += [tuple(swap[i] for i in p) for p in group]
        return sorted(set(group))
    raise ValueError(f"unknown kernel node {k!r}")


@lru_cache(maxsize=None)
def separable(k: tuple, nx: int, nz: int, basis=B.ClampedChebyshevBasis()):
    """Exact separable form of kernel ``k`` for an ``nx`` x ``nz`` basis.

    Returns ``(fx, fz)``: dicts from index tuples (over x-mode numbers
    ``r0`` and y-mode numbers ``s0`` respectively) to exact polynomials.
    """
    tag = k[0]
    if tag == "psi":
        xs, zs = basis.x_functions(nx), basis.y_functions(nz)
        return ({(r,): xs[r] for r in range(nx)}, {(s,): zs[s] for s in range(nz)})
    if tag == "mono":
        return ({(): B.poly([0] * k[1] + [1])}, {(): B.poly([0] * k[2] + [1])})
    if tag in ("d", "rint"):
        op = B.deriv if tag == "d" else B.running_integral
        fx, fz = separable(k[2], nx, nz, basis)
        if k[1] == "xi":
            return ({i: op(p) for i, p in fx.items()}, fz)
        if k[1] == "zeta":
            return (fx, {i: op(p) for i, p in fz.items()})
        raise ValueError(f"unknown variable {k[1]!r} in kernel {k!r}")
    if tag in ("rint_from", "at"):
        c = Fraction(k[2])
        if tag == "at":
            def op(p):
                return B.poly([B.value(p, c)])
        else:
            def op(p):
                q = B.running_integral(p)
                return B.add(q, B.poly([-B.value(q, c)]))
        fx, fz = separable(k[3], nx, nz, basis)
        if k[1] == "xi":
            return ({i: op(p) for i, p in fx.items()}, fz)
        if k[1] == "zeta":
            return (fx, {i: op(p) for i, p in fz.items()})
        raise ValueError(f"unknown variable {k[1]!r} in kernel {k!r}")
    if tag == "mul":
        ax, az = separable(k[1], nx, nz, basis)
        bx, bz = separable(k[2], nx, nz, basis)
        return ({i + j: B.mul(p, q) for (i, p), (j, q) in product(ax.items(), bx.items())},
                {i + j: B.mul(p, q) for (i, p), (j, q) in product(az.items(), bz.items())})
    raise ValueError(f"unknown kernel node {k!r}")


def degrees(k: tuple, nx: int, nz: int) -> tuple[int, int]:
    """Highest polynomial degree of the kernel in xi and in zeta."""
    fx, fz = separable(k, nx, nz)
    return (max((B.degree(p) for p in fx.values()), default=0),
            max((B.degree(p) for p in fz.values()), default=0))
