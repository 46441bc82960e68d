"""The centrifugal prestress of the linearized plate: the paper's fibre-wise field, or a consistent plane-stress one.

The paper (docs/physics.md section 3) stiffens the spinning plate with a
*fibre-wise* membrane force: every fibre along x carries the centrifugal load
of the material beyond it,

    N_x(x) = rho h Omega^2 int_x^a (R + s) ds,   N_y = N_xy = 0,

which gives the dimensionless geometric stiffness

    Cbar_ij = int int (delta + xi) Hbar_ij dxi dzeta,  Hbar_ij = int_0^xi psi_i,e psi_j,e de
            = int int Nbar_fib(xi) psi_i,xi psi_j,xi dxi dzeta,
    Nbar_fib(xi) = int_xi^1 (delta + s) ds = delta (1 - xi) + (1 - xi^2) / 2.

This module gives, as an option of the modal and linearized analyses
(``[modal] prestress = "plane_stress"``, ``linear_model(..., prestress=)``), the
*consistent* prestress: the plane-stress membrane state of the clamped plate
under the centrifugal body force.  The clamped root restrains the Poisson
contraction, so ``N_y`` and ``N_xy`` appear near it and ``N_x`` is redistributed
across the width; with ``mu = 0`` the consistent field is the fibre-wise one
exactly.  docs/physics.md section 3 gives the differences it makes.

Membrane problem (dimensional)
------------------------------
Body force per unit area ``f_x = rho h Omega^2 (R + x)``, ``f_y = 0`` (the spin
axis is y).  Plane stress with membrane stiffness ``A = E h / (1 - mu^2)``:

    N_x  = A (u_x + mu v_y),   N_y = A (v_y + mu u_x),   N_xy = A (1 - mu)/2 (u_y + v_x)
    N_x,x + N_xy,y + f_x = 0,  N_xy,x + N_y,y = 0         on 0 < x < a, 0 < y < b
    u = v = 0 on x = 0 (clamped root),  traction free on x = a, y = 0, y = b.

Normalization
-------------
With ``xi = x/a``, ``eta = y/a = zeta/sigma`` (``zeta = y/b``), ``u = U ubar``,
``U = rho h Omega^2 a^3 / A = rho Omega^2 a^3 (1 - mu^2) / E``, the forces are

    N_x = rho h Omega^2 a^2 Nbar_x(xi, zeta),   likewise N_y, N_xy,
    Nbar_x = ubar_xi + mu sigma vbar_zeta,  Nbar_y = sigma vbar_zeta + mu ubar_xi,
    Nbar_xy = (1 - mu)/2 (sigma ubar_zeta + vbar_xi),

and (ubar, vbar) minimize the dimensionless potential energy (per unit
dxi dzeta; the constant factor 1/sigma of d eta is dropped)

    Pi = 1/2 int int [ubar_xi^2 + 2 mu sigma ubar_xi vbar_zeta + sigma^2 vbar_zeta^2
                      + (1 - mu)/2 (sigma ubar_zeta + vbar_xi)^2] dxi dzeta
         - int int (delta + xi) ubar dxi dzeta.

So ``Nbar`` depends on sigma, delta and mu only (not on E, h, rho or Omega);
the fibre-wise field is ``Nbar_x = Nbar_fib(xi)`` in the same units.

Geometric stiffness
-------------------
The membrane work of the prestress on the deflection, ``1/2 int int
[N_x w_x^2 + 2 N_xy w_x w_y + N_y w_y^2] dA``, with ``w = sum psi_j q_j``,
``w_x = psi_xi / a``, ``w_y = psi_zeta / b = sigma psi_zeta / a``,
``dA = a b dxi dzeta``, is ``1/2 Omega^2 rho h a b q^T Cbar_cons q`` with

    Cbar_cons_ij = int int [Nbar_x psi_i,xi psi_j,xi
                            + sigma Nbar_xy (psi_i,xi psi_j,zeta + psi_i,zeta psi_j,xi)
                            + sigma^2 Nbar_y psi_i,zeta psi_j,zeta] dxi dzeta.

It replaces ``Cbar`` in ``(KBbar + gamma^2 (Cbar - Mbar)) theta = omega^2 Mbar
theta`` (the spin softening ``-Mbar`` is kept).  In SI units the
``centrifugal_stiffening`` records give ``C_SI = rho h a b Cbar``, so the
consistent replacement is ``C_SI = rho h a b Cbar_cons`` [kg]
(:func:`geometric_stiffness_si`).

Numerical method
----------------
The problem is symmetric about the centre line: u is even and v odd in
zeta - 1/2, so it is solved on the half plate 0 <= zeta <= 1/2 (v = 0 on the
centre line, u free there) and reflected.  Ritz space for each of u, v: the
tensor product of 1-D spaces (:class:`Space1D`) of continuous piecewise
polynomials of degree ``p`` (hierarchic basis: vertex hats and integrated
Legendre bubbles) on *geometric* meshes of ``L`` elements,

    xi:   0, q^(L-1), ..., q, 1                 (u = v = 0 at xi = 0)
    zeta: 0, q^(L-1)/2, ..., q/2, 1/2           (graded towards the free edge),

so the mesh is refined geometrically towards the root corners (an anisotropic
tensor-product geometric mesh).  Defaults p = 10, L = 8, q = 0.25 (12880
unknowns, ~2 s).  ``L = 1`` is the plain global-polynomial (p-version) Ritz.
1-D integrals are exact composite Gauss-Legendre sums, the 2-D matrices their
Kronecker products (sparse), solved by a diagonally scaled sparse LU, then
polished by LU-preconditioned conjugate gradients with the operator applied in
extended precision through its Kronecker factors (1-2 iterations).  What
roundoff remains (~1e-10 in Nbar at the defaults, measured at mu = 0 where
the exact answer is known) is the conditioning of the discrete problem itself.

Why the geometric mesh: the root corners (clamped edge meeting a free edge)
carry a stress singularity ``r^(lambda - 1)`` for mu != 0 (lambda = 0.7583 at
mu = 0.3, plane stress: :func:`corner_exponent`).  Global polynomials then
converge only algebraically (frequency error ~ n^-3, RESULTS.md); on the
geometric mesh the convergence in p is exponential (1e-9 relative in the
frequencies at p = 10).  Very deep grading (q^(L-1) < 1e-7) should be avoided:
the aspect ratio of the thin edge elements then spoils the conditioning
(roundoff 1e-7 ... 7e-6 at q = 0.15, L = 12).  For mu = 0 the exact solution is the
fibre-wise field itself (a cubic u, v = 0), which every space with p >= 3
reproduces to rounding.

The Ritz field is piecewise polynomial on the meshes, so ``Cbar_cons`` is
integrated EXACTLY (to rounding) by composite Gauss-Legendre quadrature of
sufficient order on the same meshes.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.polynomial.chebyshev as _cheb
import numpy.polynomial.legendre as _leg

from .configuration import PRESTRESSES  # noqa: F401  (re-exported: the fields this module adds to)

__all__ = ["PRESTRESSES", "MembraneField", "membrane_field", "fibrewise_field", "geometric_stiffness",
           "fibrewise_stiffness", "geometric_stiffness_si", "plate_basis", "gauss01",
           "corner_exponent", "Space1D", "geometric_breaks",
           "DEFAULT_DEGREE", "DEFAULT_LAYERS", "DEFAULT_GRADING"]


#: default in-plane Ritz space: degree, geometric layers and grading factor
#: (RESULTS.md: frequencies converged to ~1e-9 relative at these values)
DEFAULT_DEGREE = 10
DEFAULT_LAYERS = 8
DEFAULT_GRADING = 0.25


# ---------------------------------------------------------------------------
# 1-D tools
# ---------------------------------------------------------------------------


@lru_cache(maxsize=None)
def gauss01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] (exact for degree <= 2n - 1)."""
    t, w = _leg.leggauss(int(n))
    return (t + 1.0) / 2.0, w / 2.0


def _legendre_table(n: int, x: np.ndarray) -> np.ndarray:
    """``P_k(2x - 1)``, k = 0..n-1, as an array (n, len(x)) (three-term recurrence)."""
    t = 2.0 * np.asarray(x, dtype=float) - 1.0
    out = np.empty((max(n, 2), t.size))
    out[0] = 1.0
    out[1] = t
    for k in range(1, n - 1):
        out[k + 1] = ((2 * k + 1) * t * out[k] - k * out[k - 1]) / (k + 1)
    return out[:n]


def plate_basis(Nx: int, Ny: int, xi: np.ndarray, zeta: np.ndarray, second: bool = False):
    """The assumed-mode basis at points: ``X_r = xi^2 T_{r-1}(2xi-1)``, ``Y_s = T_{s-1}(2zeta-1)``.

    Returns ``(X, dX, Y, dY)`` (and ``d2X, d2Y`` when ``second``), arrays (Nx, len(xi))
    and (Ny, len(zeta)): ``psi_j = X_r(xi) Y_s(zeta)``, ``j = (r-1) Ny + s`` (0-based
    ``j = r0 Ny + s0``), derivatives with respect to xi and zeta (Clenshaw evaluation of
    the Chebyshev series, no power basis)."""
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    zeta = np.atleast_1d(np.asarray(zeta, dtype=float))
    tx, tz = 2 * xi - 1, 2 * zeta - 1

    def cheb(n, t):
        c = np.zeros(n + 1)
        c[n] = 1.0
        d1 = _cheb.chebder(c)
        d2 = _cheb.chebder(c, 2)
        return (_cheb.chebval(t, c), _cheb.chebval(t, d1) if n else 0 * t,
                _cheb.chebval(t, d2) if n > 1 else 0 * t)

    X, dX, d2X = (np.empty((Nx, xi.size)) for _ in range(3))
    for r in range(Nx):
        T, T1, T2 = cheb(r, tx)                   # derivatives in t = 2 xi - 1
        X[r] = xi ** 2 * T
        dX[r] = 2 * xi * T + 2 * xi ** 2 * T1
        d2X[r] = 2 * T + 8 * xi * T1 + 4 * xi ** 2 * T2
    Y, dY, d2Y = (np.empty((Ny, zeta.size)) for _ in range(3))
    for s in range(Ny):
        T, T1, T2 = cheb(s, tz)
        Y[s], dY[s], d2Y[s] = T, 2 * T1, 4 * T2
    return (X, dX, Y, dY, d2X, d2Y) if second else (X, dX, Y, dY)


# ---------------------------------------------------------------------------
# 1-D hierarchic spaces (global polynomials or a geometric mesh)
# ---------------------------------------------------------------------------


class Space1D:
    """Continuous piecewise polynomials of degree ``p`` on the mesh ``breaks`` (hierarchic
    basis: vertex hats and, per element, the integrated Legendre bubbles
    ``(P_k(t) - P_{k-2}(t)) / sqrt(2 (2k - 1))``, k = 2..p, t the local coordinate).
    ``clamp_left`` / ``clamp_right`` drop the hat of the first / last vertex (the
    functions then vanish there).  One element is the global polynomial space."""

    def __init__(self, breaks, p: int, clamp_left: bool = False, clamp_right: bool = False):
        self.breaks = np.asarray(breaks, dtype=float)
        if self.breaks.ndim != 1 or self.breaks.size < 2 or np.any(np.diff(self.breaks) <= 0):
            raise ValueError("breaks must increase")
        if p < 1:
            raise ValueError("degree must be >= 1")
        self.p = int(p)
        self.ne = self.breaks.size - 1
        nv = self.breaks.size
        keep = np.ones(nv, dtype=bool)
        keep[0] &= not clamp_left
        keep[-1] &= not clamp_right
        self._vertex = -np.ones(nv, dtype=int)
        self._vertex[keep] = np.arange(keep.sum())
        self.ndof = int(keep.sum()) + self.ne * (self.p - 1)

    def _bubble(self, e: int, k: int) -> int:
        return self.ndof - self.ne * (self.p - 1) + e * (self.p - 1) + (k - 2)

    def eval(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Values and x-derivatives of all basis functions, two arrays (ndof, len(x)).
        At an interior break the derivative is that of the element to the right."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        e = np.clip(np.searchsorted(self.breaks, x, side="right") - 1, 0, self.ne - 1)
        xa, xb = self.breaks[e], self.breaks[e + 1]
        t = 2.0 * (x - xa) / (xb - xa) - 1.0
        jac = 2.0 / (xb - xa)
        P = _legendre_table(self.p + 1, (t + 1.0) / 2.0)        # P_k(t), k = 0..p
        f = np.zeros((self.ndof, x.size))
        d = np.zeros((self.ndof, x.size))
        cols = np.arange(x.size)
        for side, (val, der) in enumerate((((1 - t) / 2, -0.5 * jac), ((1 + t) / 2, 0.5 * jac))):
            dof = self._vertex[e + side]
            ok = dof >= 0
            f[dof[ok], cols[ok]] += val[ok]
            d[dof[ok], cols[ok]] += (der * np.ones_like(t))[ok]
        for k in range(2, self.p + 1):
            dof = self._bubble(0, k) + e * (self.p - 1)
            f[dof, cols] = (P[k] - P[k - 2]) / np.sqrt(2.0 * (2 * k - 1))
            d[dof, cols] = np.sqrt((2 * k - 1) / 2.0) * P[k - 1] * jac
        return f, d

    def quadrature(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Composite Gauss-Legendre rule, ``m`` points per element (exact for piecewise
        polynomials of degree <= 2m - 1 on this mesh)."""
        t, w = gauss01(m)
        h = np.diff(self.breaks)
        return ((self.breaks[:-1, None] + h[:, None] * t[None]).ravel(),
                (h[:, None] * w[None]).ravel())


def geometric_breaks(length: float, layers: int, grading: float) -> np.ndarray:
    """``0, length q^(L-1), ..., length q, length``: ``L`` elements refined geometrically
    towards 0 (q = grading); ``L = 1`` is one element."""
    L = int(layers)
    if L < 1:
        raise ValueError("layers must be >= 1")
    return length * np.concatenate([[0.0], grading ** np.arange(L - 1, -1, -1.0)])


# ---------------------------------------------------------------------------
# The membrane field
# ---------------------------------------------------------------------------


@dataclass
class MembraneField:
    """Ritz solution of the plane-stress problem (module docstring), dimensionless.

    ``Nx(xi, zeta)``, ``Ny(...)``, ``Nxy(...)``: the membrane forces per unit
    ``rho h Omega^2 a^2`` at points (xi and zeta broadcast against each other);
    ``grid(xi, zeta)``: all three on a tensor grid (len(xi), len(zeta));
    ``displacements(xi, zeta)``: ``(ubar, vbar)`` on a grid, per unit
    ``rho Omega^2 a^3 (1 - mu^2) / E``.
    The solution is computed on the half plate ``zeta <= 1/2`` (u even, v odd about
    the centre line) and reflected.  ``energy`` is the potential energy Pi of the
    whole plate at the minimum (``= -1/2`` the load work; it decreases monotonically
    as the space grows: a convergence measure).  ``layers``, ``degree``, ``grading``
    describe the space; ``n_unknowns`` its size.
    """

    sigma: float
    delta: float
    mu: float
    degree: int
    layers: int
    grading: float
    sx: Space1D
    su: Space1D
    sv: Space1D
    cu: np.ndarray        # (sx.ndof, su.ndof)
    cv: np.ndarray        # (sx.ndof, sv.ndof)
    energy: float

    @property
    def n_unknowns(self) -> int:
        return self.cu.size + self.cv.size

    def _parts(self, xi, zeta, outer: bool):
        """u, v and derivatives; tensor grid when ``outer``, else pointwise (same shape)."""
        zeta = np.asarray(zeta, dtype=float)
        sign = np.where(zeta > 0.5, -1.0, 1.0)
        zh = np.where(zeta > 0.5, 1.0 - zeta, zeta)
        fx, dfx = self.sx.eval(xi)
        fu, dfu = self.su.eval(zh.ravel())
        fv, dfv = self.sv.eval(zh.ravel())
        if outer:
            pair = lambda A, c, B: A.T @ c @ B  # noqa: E731
            sg = sign.ravel()[None, :]
        else:
            pair = lambda A, c, B: np.einsum("kp,kl,lp->p", A, c, B)  # noqa: E731
            sg = sign.ravel()
        u = pair(fx, self.cu, fu)
        u_x = pair(dfx, self.cu, fu)
        u_z = pair(fx, self.cu, dfu) * sg           # u even: u_zeta odd
        v = pair(fx, self.cv, fv) * sg              # v odd
        v_x = pair(dfx, self.cv, fv) * sg
        v_z = pair(fx, self.cv, dfv)                # v_zeta even
        return u, v, u_x, u_z, v_x, v_z

    def _forces(self, parts):
        s, m = self.sigma, self.mu
        _, _, u_x, u_z, v_x, v_z = parts
        return (u_x + m * s * v_z, s * v_z + m * u_x, 0.5 * (1 - m) * (s * u_z + v_x))

    def grid(self, xi, zeta):
        """``(Nbar_x, Nbar_y, Nbar_xy)`` on the tensor grid xi x zeta, each (len(xi), len(zeta))."""
        return self._forces(self._parts(np.atleast_1d(xi), np.atleast_1d(zeta), True))

    def displacements(self, xi, zeta):
        """``(ubar, vbar)`` on the tensor grid xi x zeta."""
        u, v, *_ = self._parts(np.atleast_1d(xi), np.atleast_1d(zeta), True)
        return u, v

    def _pointwise(self, xi, zeta, which: int):
        xi, zeta = np.broadcast_arrays(np.asarray(xi, dtype=float), np.asarray(zeta, dtype=float))
        out = self._forces(self._parts(xi.ravel(), zeta.ravel(), False))[which]
        return out.reshape(xi.shape)

    def Nx(self, xi, zeta):
        """``Nbar_x = N_x / (rho h Omega^2 a^2)`` at points (broadcast)."""
        return self._pointwise(xi, zeta, 0)

    def Ny(self, xi, zeta):
        """``Nbar_y = N_y / (rho h Omega^2 a^2)`` at points (broadcast)."""
        return self._pointwise(xi, zeta, 1)

    def Nxy(self, xi, zeta):
        """``Nbar_xy = N_xy / (rho h Omega^2 a^2)`` at points (broadcast)."""
        return self._pointwise(xi, zeta, 2)

    def quadrature(self, m: int):
        """Composite Gauss rules ``(xq, wq, zq, wz)`` on the field's meshes, the zeta one
        over the whole width (half mesh and its mirror image), ``m`` points per element."""
        xq, wq = self.sx.quadrature(m)
        zh, wh = self.su.quadrature(m)
        return xq, wq, np.concatenate([zh, 1.0 - zh[::-1]]), np.concatenate([wh, wh[::-1]])


def fibrewise_field(xi, delta: float):
    """The paper's ``Nbar_x(xi) = int_xi^1 (delta + s) ds = delta (1 - xi) + (1 - xi^2)/2``."""
    xi = np.asarray(xi, dtype=float)
    return delta * (1 - xi) + 0.5 * (1 - xi ** 2)


def _gram(A, B, w):
    return (A * w) @ B.T


@lru_cache(maxsize=64)
def _membrane_cached(sigma, delta, mu, degree, layers, grading, maxit=12):
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    s, m, d, p = sigma, mu, delta, degree
    sx = Space1D(geometric_breaks(1.0, layers, grading), p, clamp_left=True)
    zb = geometric_breaks(0.5, layers, grading)
    su = Space1D(zb, p)                              # u even: free at zeta = 0 and 1/2
    sv = Space1D(zb, p, clamp_right=True)            # v odd: v = 0 on the centre line
    nq = p + 2
    xq, wx = sx.quadrature(nq)
    zq, wz = su.quadrature(nq)
    fx, dfx = sx.eval(xq)
    fu, dfu = su.eval(zq)
    fv, dfv = sv.eval(zq)
    G = dict(Xdd=_gram(dfx, dfx, wx), Xd0=_gram(dfx, fx, wx), X00=_gram(fx, fx, wx),
             Uzz=_gram(fu, fu, wz), Udd=_gram(dfu, dfu, wz), Vzz=_gram(fv, fv, wz),
             Vdd=_gram(dfv, dfv, wz), UdV=_gram(fu, dfv, wz), dUV=_gram(dfu, fv, wz))
    S = {k: sp.csr_matrix(v) for k, v in G.items()}
    g = 0.5 * (1 - m)
    Kuu = sp.kron(S["Xdd"], S["Uzz"]) + g * s * s * sp.kron(S["X00"], S["Udd"])
    Kvv = s * s * sp.kron(S["X00"], S["Vdd"]) + g * sp.kron(S["Xdd"], S["Vzz"])
    Kuv = m * s * sp.kron(S["Xd0"], S["UdV"]) + g * s * sp.kron(S["Xd0"].T, S["dUV"])
    K = sp.bmat([[Kuu, Kuv], [Kuv.T, Kvv]], format="csc")
    Fu = np.outer((fx * wx) @ (d + xq), fu @ wz)
    F = np.concatenate([Fu.ravel(), np.zeros(Kvv.shape[0])])
    sc = 1.0 / np.sqrt(K.diagonal())
    Dg = sp.diags(sc)
    lu = spla.splu((Dg @ K @ Dg).tocsc())
    c = lu.solve(F * sc) * sc
    # Polish in extended precision: the operator is applied through its Kronecker
    # factors, (A kron B) vec(C) = A C B^T (the assembled K rounds sums of terms of very
    # different size on the thin edge elements; the factors do not).
    L = {k: v.astype(np.longdouble) for k, v in G.items()}
    nx_, nu_z, nv_z = sx.ndof, su.ndof, sv.ndof
    Fl = np.concatenate([Fu.astype(np.longdouble).ravel(), np.zeros(nx_ * nv_z, np.longdouble)])

    def apply(cl):
        Cu = cl[:nx_ * nu_z].reshape(nx_, nu_z)
        Cv = cl[nx_ * nu_z:].reshape(nx_, nv_z)
        ru = (L["Xdd"] @ Cu @ L["Uzz"] + g * s * s * (L["X00"] @ Cu @ L["Udd"])
              + m * s * (L["Xd0"] @ Cv @ L["UdV"].T) + g * s * (L["Xd0"].T @ Cv @ L["dUV"].T))
        rv = (s * s * (L["X00"] @ Cv @ L["Vdd"]) + g * (L["Xdd"] @ Cv @ L["Vzz"])
              + m * s * (L["Xd0"].T @ Cu @ L["UdV"]) + g * s * (L["Xd0"] @ Cu @ L["dUV"]))
        return np.concatenate([ru.ravel(), rv.ravel()])

    def prec(r):
        return (lu.solve(np.asarray(r, dtype=float) * sc) * sc).astype(np.longdouble)

    # preconditioned conjugate gradients on the extended-precision operator, started
    # from the LU solution (plain refinement stalls: the rounded assembled K is wrong
    # in a few directions, which CG removes in a few iterations)
    cl = c.astype(np.longdouble)
    r = Fl - apply(cl)
    z = prec(r)
    d_ = z.copy()
    rz = r @ z
    fnorm = np.abs(Fl).max()
    for _ in range(maxit):
        if np.abs(r).max() <= 1e-17 * fnorm:
            break
        Ad = apply(d_)
        alpha = rz / (d_ @ Ad)
        cl = cl + alpha * d_
        r = r - alpha * Ad
        z = prec(r)
        rz_new = r @ z
        d_ = z + (rz_new / rz) * d_
        rz = rz_new
    c = np.asarray(cl, dtype=float)
    nu_ = sx.ndof * su.ndof
    cu = c[:nu_].reshape(sx.ndof, su.ndof)
    cv = c[nu_:].reshape(sx.ndof, sv.ndof)
    energy = 2 * (-0.5 * float(F @ c))               # whole plate (the half, twice)
    return MembraneField(sigma, delta, mu, p, layers, grading, sx, su, sv, cu, cv, energy)


def membrane_field(sigma: float, delta: float, mu: float, n_inplane: int = DEFAULT_DEGREE,
                   layers: int = DEFAULT_LAYERS, grading: float = DEFAULT_GRADING) -> MembraneField:
    """Plane-stress membrane state of the clamped plate under the centrifugal load.

    sigma = a/b, delta = R/a, mu Poisson's ratio.  The Ritz space for each of u, v is
    the tensor product of continuous piecewise polynomials of degree ``n_inplane`` on
    geometric meshes of ``layers`` elements graded by
    ``grading`` towards the clamped edge xi = 0 and the free edges zeta = 0, 1 (so
    towards the singular root corners); ``layers = 1`` is the plain global-polynomial
    (p-version) Ritz.  Returns a :class:`MembraneField` whose ``Nx, Ny, Nxy`` give
    ``N / (rho h Omega^2 a^2)``.  Cached per arguments."""
    return _membrane_cached(float(sigma), float(delta), float(mu), int(n_inplane), int(layers),
                            float(grading))


# ---------------------------------------------------------------------------
# Geometric stiffness in the assumed-mode basis
# ---------------------------------------------------------------------------


def _contract(W, A, B, C, D):
    """``sum_{a,b} W[a,b] A[r,a] B[r',a] C[s,b] D[s',b]`` as a (J, J) matrix, j = r Ny + s."""
    T = np.einsum("ab,ra,ka,sb,lb->rskl", W, A, B, C, D, optimize=True)
    nx, ny = A.shape[0], C.shape[0]
    return T.reshape(nx * ny, nx * ny)


def geometric_stiffness(Nx: int, Ny: int, sigma: float, delta: float, mu: float,
                        n_inplane: int = DEFAULT_DEGREE, field: MembraneField | None = None,
                        n_quad: int | None = None, **field_options) -> np.ndarray:
    """Dimensionless consistent geometric stiffness ``Cbar_cons`` (J x J, J = Nx Ny).

        Cbar_cons_ij = int_0^1 int_0^1 [Nbar_x psi_i,xi psi_j,xi
                        + sigma Nbar_xy (psi_i,xi psi_j,zeta + psi_i,zeta psi_j,xi)
                        + sigma^2 Nbar_y psi_i,zeta psi_j,zeta] dxi dzeta

    in the assumed-mode basis and numbering (``psi_j = X_r Y_s``, ``j = r0 Ny + s0``);
    it replaces ``Cbar`` in ``K2 = Cbar - Mbar`` of the dimensionless pencil
    (the spin softening ``-Mbar`` is kept).
    ``Nbar`` is the Ritz field of :func:`membrane_field` (``n_inplane`` and
    ``field_options`` are passed to it) unless ``field`` is given.  The integrand is
    a piecewise polynomial on the field's meshes; composite Gauss-Legendre with
    ``n_quad`` points per element (default: enough to be exact) integrates it to
    rounding.  Symmetric."""
    f = field if field is not None else membrane_field(sigma, delta, mu, n_inplane, **field_options)
    if (f.sigma, f.delta, f.mu) != (float(sigma), float(delta), float(mu)):
        raise ValueError("field was solved for another geometry")
    if n_quad is None:   # degree <= p + 2 Nx + 2 in xi, <= p + 2 Ny in zeta
        n_quad = (f.degree + 2 * max(Nx, Ny) + 3) // 2 + 1
    xq, wx, zq, wz = f.quadrature(n_quad)
    Nxx, Nyy, Nxy = f.grid(xq, zq)
    W = np.outer(wx, wz)
    X, dX, _, _ = plate_basis(Nx, 1, xq, xq[:1])
    _, _, Y, dY = plate_basis(1, Ny, zq[:1], zq)
    s = float(sigma)
    Kx = _contract(W * Nxx, dX, dX, Y, Y)
    Kxy = _contract(W * Nxy, dX, X, Y, dY)          # psi_i,xi psi_j,zeta
    Ky = _contract(W * Nyy, X, X, dY, dY)
    K = Kx + s * (Kxy + Kxy.T) + s * s * Ky
    return 0.5 * (K + K.T)


def fibrewise_stiffness(Nx: int, Ny: int, delta: float, n_quad: int | None = None) -> np.ndarray:
    """The paper's ``Cbar = int int Nbar_fib(xi) psi_i,xi psi_j,xi`` by Gauss quadrature
    (equals the derived ``centrifugal_stiffening`` array to rounding: a check)."""
    n_quad = n_quad or Nx + Ny + 4
    xq, wq = gauss01(n_quad)
    X, dX, Y, dY = plate_basis(Nx, Ny, xq, xq)
    W = np.outer(wq * fibrewise_field(xq, delta), wq)
    return _contract(W, dX, dX, Y, Y)


def geometric_stiffness_si(a: float, b: float, h: float, rho: float, E: float, mu: float,
                           R: float, Nx: int, Ny: int, n_inplane: int = DEFAULT_DEGREE,
                           **field_options) -> np.ndarray:
    """SI matrix [kg] of the consistent geometric stiffness, replacing the
    ``centrifugal_stiffening`` part ``C`` of ``K2 = C - M`` of
    :func:`runtime.model.linear.linear_model` (generalized coordinates ``q_j`` in
    metres):

        C_cons = rho h a b Cbar_cons(sigma = a/b, delta = R/a, mu)

    the geometric stiffness at spin Omega is ``Omega^2 C_cons`` [N/m].  E does not
    enter: the membrane forces of this body-force problem with displacement and
    traction boundary conditions depend on mu but not on the elastic modulus."""
    del E
    return rho * h * a * b * geometric_stiffness(Nx, Ny, a / b, R / a, mu, n_inplane,
                                                 **field_options)


# ---------------------------------------------------------------------------
# Corner singularity exponent (Williams): clamped edge meeting a free edge at 90 deg
# ---------------------------------------------------------------------------


def corner_exponent(mu: float, angle: float = np.pi / 2, plane_stress: bool = True,
                    bracket=(0.5, 1.2)) -> float:
    """Smallest real Williams exponent lambda of a wedge of opening ``angle`` with one
    clamped and one free edge (displacements ~ r^lambda, stresses ~ r^(lambda - 1)).

    Solves the 4 x 4 boundary determinant of the Kolosov-Muskhelishvili field
    ``phi = A z^lambda``, ``psi = B z^lambda`` (u = v = 0 on theta = 0, zero traction on
    theta = angle) for real lambda in ``bracket``; kappa = (3 - mu)/(1 + mu) in plane
    stress.  For a right angle this is the root of
    ``kappa^2 + 1 + 2 kappa cos(lambda pi) = 4 lambda^2``: lambda = 1 at mu = 0 (no
    singularity), 0.8762 at mu = 0.1, 0.7583 at mu = 0.3."""
    from scipy.optimize import brentq
    kappa = (3 - mu) / (1 + mu) if plane_stress else 3 - 4 * mu

    def det(lam):
        cols = []
        for A, B in ((1, 0), (1j, 0), (0, 1), (0, 1j)):
            # displacement on theta = 0 (z = 1): 2G(u + iv) = kappa phi - z conj(phi') - conj(psi)
            z = 1.0 + 0j
            phi, dphi = A * z ** lam, A * lam * z ** (lam - 1)
            psi = B * z ** lam
            disp = kappa * phi - z * np.conj(dphi) - np.conj(psi)
            # traction on theta = angle: sigma_tt + i sigma_rt = phi' + conj(phi') + (conj(z) phi'' + psi') e^{2 i t}
            z = np.exp(1j * angle)
            dphi = A * lam * z ** (lam - 1)
            ddphi = A * lam * (lam - 1) * z ** (lam - 2)
            dpsi = B * lam * z ** (lam - 1)
            trac = dphi + np.conj(dphi) + (np.conj(z) * ddphi + dpsi) * np.exp(2j * angle)
            cols.append([disp.real, disp.imag, trac.real, trac.imag])
        return np.linalg.det(np.array(cols).T)

    grid = np.linspace(bracket[0], bracket[1], 401)
    vals = [det(x) for x in grid]
    for i in range(len(grid) - 1):
        if vals[i] == 0:
            return float(grid[i])
        if vals[i] * vals[i + 1] < 0:
            return float(brentq(det, grid[i], grid[i + 1], xtol=1e-14))
    raise ValueError("no real exponent in the bracket (complex pair?)")
