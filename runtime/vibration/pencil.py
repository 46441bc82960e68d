"""The free-vibration pencil of the spinning plate, assembled exactly (docs/physics.md section 3).

The linearized ``foac`` equations at constant spin give the symmetric pencil

    (KBbar + gamma^2 (Cbar - Mbar)) theta = omega^2 Mbar theta

(``runtime.model.linear.dimensionless_model`` builds the same matrices in floats).
This module assembles the pencil from the SAME derived records
(``generated/plate_equations.json``: the ``Mmn`` and ``Rm`` terms that are
linear in q) and the SAME exact coefficient integrals
(``derive.coefficients.exact``) as the time-domain kernels, but keeps every
coefficient array in its exact separable form ``A = Ax (x) Ay`` with rational
factors, and removes the ill-conditioned mass matrix BEFORE anything is
rounded:

    Mbar = Mx (x) My,   Mx = Ux^T Dx Ux  (exact rational LDL^T),  likewise My,
    T = Tx (x) Ty,      Tx = Ux^-1 Dx^-1/2          so  T^T Mbar T = I,
    T^T (Ax (x) Ay) T = (Tx^T Ax Tx) (x) (Ty^T Ay Ty)

Each 1-D factor ``Ux^-T Ax Ux^-1`` is computed in exact rationals, scaled by
``Dx^-1/2`` in 40-digit mpmath and rounded once.  The result is the standard
symmetric eigenproblem ``(A0 + gamma^2 A2) y = omega^2 y``, ``theta = T y``,
whose matrices are correct to a few ulps entrywise whatever the conditioning
of ``Mbar`` (cond 7e7 at 12 x 12).

That is not yet enough: the standard matrix is strongly graded (lam_max /
lam_1 = 3e7 at 12 x 12) and a dense eigensolver's error is ~ eps lam_max in
every eigenvalue, i.e. 1e-10 relative on omega_1^2, worse than the naive
``eigh(K, M)``.  :func:`lowest_eigenpairs` therefore takes the Cholesky
factor of A(gamma) (accurate for graded SPD matrices: the diagonally scaled
matrix has cond ~ 500) and computes the LARGEST eigenvalues of the inverse,
``1/lam``, whose relative error is ~ eps lam_k / lam_1: about 1e-15 for every
frequency reported.  docs/modal.md has the measured table (naive float
``eigh(K, M)``: 2.5e-11 at 12 x 12; ours: 2e-15, vs a 32-digit reference).

Sweeps over many spins (:meth:`StandardPencil.solve_many`, ``eigenvalues``)
use the same idea once per pencil instead of once per spin: with ``A0 = L L^T``
and ``L^-1 A2 L^-T = Q diag(dg) Q^T``, ``A(gamma)^-1 = U S^2 U^T`` (``U = L^-T Q``,
``S = (1 + gamma^2 dg)^-1/2``), so the ``1/lam`` are the eigenvalues of
``S (U^T U) S``, formed in ``m^2`` operations.  Per spin the C code
(``eigen_pencil_sweep`` in runtime/native/csrc/eigen.c) reduces it to
tridiagonal form, continues the wanted eigenvalues from the neighbouring spins
by Newton steps certified with Sturm counts, and takes the vectors from twisted
factorizations checked by their residuals; QL and the full eigensolver are
its fallbacks (tests/test_modal_fast.py holds it to LAPACK's eigh).

The problem also has an exact symmetry: reflection ``zeta -> 1 - zeta`` maps
``Y_s`` to ``(-1)^s Y_s``; no term couples even and odd ``s``, and ``T``
keeps the split.  The standard matrix is therefore block diagonal: symmetric
("bending-like", parity +1) and antisymmetric ("torsion-like", parity -1)
modes are solved separately, so modes of different parity cross exactly
instead of mixing numerically at their crossings.

Public API
----------
``modal_problem(Nx, Ny, sigma, delta, mu)``  -> :class:`ModalProblem` (cached)
``ModalProblem.solve(gamma, n)``             -> :class:`Spectrum` at one spin
``lowest_eigenpairs(A, k)``                  relative-accuracy eigenpairs of a stack of SPD matrices
``naive_eigenvalues`` / ``reference_eigenvalues`` : the float and the mpmath
solution of the same pencil, for the conditioning study.
``evaluate_w(theta, Nx, Ny, xi, zeta)``      a shape's deflection on a grid.

The sweep over spins, mode tracking and veering live in :mod:`runtime.vibration.modal`.
"""
from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import numpy as np

from derive import basis as B
from derive import coefficients as C
from derive.effects import effects_of_order
from derive.kernels import kernel_from_json

from ..native import build as _build
from ..model.equations import compiled_coefficient, equations
from ..plumbing.threads import worker_threads

__all__ = ["StandardPencil", "ModalProblem", "Spectrum", "modal_problem", "lowest_eigenpairs",
           "lowest_eigenpairs_numpy", "naive_eigenvalues", "reference_eigenvalues", "evaluate_w",
           "mode_parity_names", "STRUCTURE", "ORDER"]

#: Structure and model order of the linearized free-vibration problem (docs/physics.md section 3).
STRUCTURE = "plate"
ORDER = "foac"

# ---------------------------------------------------------------------------
# Exact assembly of the pencil from the derived records
# ---------------------------------------------------------------------------


def _linear_records(order: str = ORDER, structure: str = STRUCTURE):
    """The derived records of the linearized equations: mass terms (``Mmn``) and
    stiffness terms (``Rm``) with a rank-2 coefficient array over (m, n) or (m, q).
    The same selection as ``runtime.model.linear.linear_model``."""
    data = equations(structure)
    effects = set(effects_of_order(order))

    def linear(r):
        return r["effect"] in effects and r["tensor"] is not None and \
            sorted(r["slots"]) in (["m", "n"], ["m", "q"])

    mass = [r for r in data["records"]["Mmn"] if linear(r)]
    stiff = [r for r in data["records"]["Rm"] if linear(r)]
    return data, mass, stiff


def _exact_spin_polynomial(text: str, values: dict) -> dict[int, Fraction]:
    """A record coefficient as an exact polynomial in ``Omega`` (degree <= 2):
    the SymPy text of the record evaluated with Fractions at Omega = 0, 1, -1."""
    f = [Fraction(eval(compiled_coefficient(text), {"__builtins__": {}}, {**values, "Omega": Fraction(w)}))
         for w in (0, 1, -1)]
    c = {0: f[0], 1: (f[1] - f[2]) / 2, 2: (f[1] + f[2]) / 2 - f[0]}
    return {k: v for k, v in c.items() if v != 0}


def _dimensionless_values(sigma: Fraction, delta: Fraction, mu: Fraction) -> dict:
    """Parameter values that make the dimensional records dimensionless (as in
    ``runtime.model.linear.dimensionless_model``): a = 1, b = 1/sigma, rho h = D = 1,
    R = delta; every matrix is then multiplied by sigma (= 1/(rho h a b))."""
    return dict(a=Fraction(1), b=1 / sigma, h=Fraction(1), rho=Fraction(1), D=Fraction(1),
                mu=mu, R=delta, J_oh=Fraction(0))


def _add_stiffness_terms(terms: dict, poly: dict, scale, ax, ay, record) -> None:
    """Append the Omega^0 and Omega^2 parts of one stiffness record, ``scale`` times its
    exact spin polynomial ``poly``, to ``terms[0]`` and ``terms[2]`` (an odd power of Omega
    in a stiffness is a derivation error)."""
    if 1 in poly:
        raise AssertionError(f"stiffness term odd in Omega: {record}")
    for p in (0, 2):
        if p in poly:
            terms[p].append((poly[p] * scale, ax, ay))


def _plate_mass(terms: dict) -> tuple:
    """The plate's mass as its two exact factors ``(Mx, My)``: Mbar must be the single
    separable product psi_psi in ``terms["M"]``."""
    if len(terms["M"]) != 1:
        raise AssertionError("expected one plate mass term psi_psi")
    cM, Mx, My = terms["M"][0]
    return [[cM * v for v in row] for row in Mx], My


def _factor_matrices(tensor: dict, nx: int, ny: int, transpose: bool):
    """Exact separable factors (Ax, Ay) of a rank-2 coefficient array, as lists of
    Fraction rows: ``A[r Ny + s, r' Ny + s'] = Ax[r][r'] * Ay[s][s']``."""
    F, G = kernel_from_json(tensor["F"]), kernel_from_json(tensor["G"])
    e = C.exact(F, G, nx, ny)
    ax = [[e["x"][(i, j)] for j in range(nx)] for i in range(nx)]
    ay = [[e["z"][(i, j)] for j in range(ny)] for i in range(ny)]
    if transpose:
        ax = [list(r) for r in zip(*ax)]
        ay = [list(r) for r in zip(*ay)]
    return ax, ay


def _ldl(A):
    """Exact ``A = U^T D U`` (U unit upper triangular) of a rational SPD matrix;
    returns (U^-1, d) with Fractions."""
    n = len(A)
    L = [[Fraction(0)] * n for _ in range(n)]
    d = [Fraction(0)] * n
    for j in range(n):
        d[j] = A[j][j] - sum(L[j][k] ** 2 * d[k] for k in range(j))
        if d[j] <= 0:
            raise ArithmeticError("mass factor is not positive definite")
        L[j][j] = Fraction(1)
        for i in range(j + 1, n):
            L[i][j] = (A[i][j] - sum(L[i][k] * L[j][k] * d[k] for k in range(j))) / d[j]
    # inverse of the unit lower triangular L by forward substitution; U^-1 = (L^-1)^T
    Li = [[Fraction(0)] * n for _ in range(n)]
    for c in range(n):
        for i in range(n):
            s = Fraction(1 if i == c else 0) - sum(L[i][k] * Li[k][c] for k in range(c, i))
            Li[i][c] = s
    Ui = [list(r) for r in zip(*Li)]
    return Ui, d


def _congruence(Ui, A):
    """Exact ``Ui^T A Ui``."""
    n = len(A)
    AU = [[sum(A[i][k] * Ui[k][j] for k in range(j + 1)) for j in range(n)] for i in range(n)]
    return [[sum(Ui[k][i] * AU[k][j] for k in range(i + 1)) for j in range(n)] for i in range(n)]


def _scaled_float(A, d, dps: int = 40) -> np.ndarray:
    """``D^-1/2 A D^-1/2`` rounded once to float (mpmath with ``dps`` digits)."""
    import mpmath
    n = len(A)
    out = np.empty((n, n))
    with mpmath.workdps(dps):
        s = [1 / mpmath.sqrt(mpmath.mpf(x.numerator) / x.denominator) for x in d]
        for i in range(n):
            for j in range(n):
                a = A[i][j]
                out[i, j] = float(mpmath.mpf(a.numerator) / a.denominator * s[i] * s[j]) if a else 0.0
    return out


def _mass_orthonormalizers(Mx, My):
    """The exact ``M = U^T D U`` of both separable mass factors and the float
    transforms ``T = U^-1 D^-1/2`` that make them the identity
    (``theta = (Tx kron Ty) y``): returns ``(Uxi, dx, Uyi, dy, Tx, Ty)``."""
    Uxi, dx = _ldl(Mx)
    Uyi, dy = _ldl(My)
    Tx = _scaled_float(Uxi, [Fraction(1)] * len(Uxi)) * (1 / np.sqrt([float(v) for v in dx]))
    Ty = _scaled_float(Uyi, [Fraction(1)] * len(Uyi)) * (1 / np.sqrt([float(v) for v in dy]))
    return Uxi, dx, Uyi, dy, Tx, Ty


def _as_fraction(x) -> Fraction:
    return x if isinstance(x, Fraction) else Fraction(float(x))


_POOLS: dict[tuple[int, int], ThreadPoolExecutor] = {}
_POOLS_LOCK = threading.Lock()
_MIN_CHUNK = 64        # spins per thread below which splitting costs more than it saves
#: spins the native sweep solves as one continuation (the first from scratch): a
#: result depends only on the spins of its segment, so threads split at multiples
_SEGMENT = 128


def _segment_jobs(G: int, workers: int) -> list[tuple[int, int, int]]:
    """``(job, lo, hi)`` spans of ``G`` spins for ``workers`` threads, split at
    multiples of ``_SEGMENT`` (at least one job)."""
    nseg = -(-G // _SEGMENT)
    workers = max(1, min(workers, nseg))
    cuts = sorted({min(G, _SEGMENT * round(nseg * k / workers)) for k in range(workers + 1)} | {0, G})
    return [(k, lo, hi) for k, (lo, hi) in enumerate(zip(cuts[:-1], cuts[1:])) if hi > lo]


def _pool(workers: int) -> ThreadPoolExecutor:
    """The process's pool of ``workers`` solver threads.  Keyed by process id: a process
    forked from one that had a pool (a study's worker) inherits the executor but not its
    threads, and work submitted to it would wait forever."""
    key = (os.getpid(), workers)
    with _POOLS_LOCK:
        if key not in _POOLS:
            _POOLS[key] = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="rotplate-modal")
        return _POOLS[key]


@dataclass(frozen=True)
class Spectrum:
    """Eigenpairs at one spin, ascending: ``lam = omega^2`` (n,), ``Y`` (J, n) orthonormal
    eigenvectors in the M-orthonormal coordinates (``theta = T @ Y``), ``parity`` (n,):
    +1 symmetric / -1 antisymmetric about the centre line zeta = 1/2."""

    gamma: float
    lam: np.ndarray
    Y: np.ndarray
    parity: np.ndarray

    @property
    def omega(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.lam, 0.0))


class StandardPencil:
    """``(A0 + gamma^2 A2) y = omega^2 y``: symmetric J x J matrices and, optionally,
    a parity (+1 / -1) per coordinate.  When no entry couples coordinates of
    opposite parity the problem splits into two blocks solved separately (exact
    symmetry: opposite-parity modes then cross exactly instead of mixing
    numerically near their crossings).

    Attributes: ``A0``, ``A2`` (read-only), ``J``, ``parity`` (J,) or None,
    ``blocks`` (index arrays), ``block_parity`` (+1, -1, or 0 for one block
    without symmetry), ``indefinite`` (spins where A(gamma) was not positive
    definite and plain ``eigh`` was used)."""

    #: the centrifugal prestress of the geometric stiffness ("fibre": the paper's field)
    prestress = "fibre"

    def __init__(self, A0, A2, parity=None):
        self.A0 = np.array(A0, dtype=float)
        self.A2 = np.array(A2, dtype=float)
        self.J = self.A0.shape[0]
        self.parity = None if parity is None else np.asarray(parity, dtype=int)
        self.blocks = [np.arange(self.J)]
        self.block_parity = [0]
        if self.parity is not None:
            even, odd = np.flatnonzero(self.parity > 0), np.flatnonzero(self.parity < 0)
            decoupled = all(not np.any(A[np.ix_(even, odd)]) for A in (self.A0, self.A2))
            if decoupled and even.size and odd.size:
                self.blocks, self.block_parity = [even, odd], [1, -1]
        self._unblock = np.argsort(np.concatenate(self.blocks))
        self._block0 = [np.ascontiguousarray(self.A0[np.ix_(i, i)]) for i in self.blocks]
        self._block2 = [np.ascontiguousarray(self.A2[np.ix_(i, i)]) for i in self.blocks]
        self.indefinite: set[float] = set()
        self.A0.setflags(write=False)
        self.A2.setflags(write=False)

    def matrix(self, gamma: float) -> np.ndarray:
        """``A(gamma) = A0 + gamma^2 A2``: eigenvalues are ``omega^2``."""
        return self.A0 + gamma * gamma * self.A2

    def theta(self, Y: np.ndarray) -> np.ndarray:
        """Shapes in the problem's own coordinates (identity here; the plate
        problem maps to basis coefficients)."""
        return np.asarray(Y, dtype=float)

    # -- eigen solutions ---------------------------------------------------
    def solve_many(self, gammas, n: int, fix_signs: bool = True
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The ``n`` lowest eigenpairs at each spin: ``lam = omega^2`` (G, n) ascending,
        ``Y`` (G, J, n) orthonormal eigenvectors (``theta = T y``), ``parity`` (G, n).

        Solved per parity block and merged in ascending order, by the native sweep
        (:meth:`_sweep`: the spin-independent reduction ``A(gamma)^-1 = U S^2 U^T``,
        one Householder tridiagonalization per spin and block, certified Newton
        eigenvalues from the neighbouring spins, twisted-factorization vectors;
        ``runtime/native/csrc/eigen.c``), or where that is not available (``A0`` not
        positive definite, no C compiler) by :func:`lowest_eigenpairs` at every spin
        (Cholesky, then the largest eigenvalues of the inverse).  With ``fix_signs``
        each vector's largest coordinate is made positive.

        Long sweeps are split over :func:`runtime.plumbing.threads.worker_threads`
        threads (the C code is called through cffi, which releases the GIL) at
        multiples of the sweep's segment, with results bit-identical to one thread."""
        g = np.atleast_1d(np.asarray(gammas, dtype=float))
        if self._native_sweep() is not None and g.size and min(int(n), self.J) > 0:
            return self._sweep(g, n, vectors=True, fix_signs=fix_signs)
        workers = min(worker_threads(), g.size // _MIN_CHUNK)
        if workers <= 1:
            return self._solve_chunk(g, n, fix_signs)
        parts = _pool(workers).map(lambda c: self._solve_chunk(c, n, fix_signs), np.array_split(g, workers))
        return tuple(np.concatenate(p) for p in zip(*parts))

    # -- the native sweep ----------------------------------------------------
    def _native_sweep(self):
        """The spin-independent data of the native sweep, computed once: per parity
        block ``A0 = L L^T``, ``L^-1 A2 L^-T = Q diag(dg) Q^T``, ``U = L^-T Q`` and
        ``C = U^T U`` (accumulated in extended precision, rounded once), so that
        ``A(gamma)^-1 = U S^2 U^T`` with ``S = (1 + gamma^2 dg)^-1/2`` and the largest
        eigenvalues ``1/lam`` are those of ``S C S``.  None when ``A0`` is not
        positive definite or the C module is not available (then every spin is
        solved by :func:`lowest_eigenpairs`).  Computed once per pencil (it is
        immutable) and not pickled."""
        cached = getattr(self, "_native", 0)
        if cached == 0:
            cached = self._native = self._native_data()
        return cached

    def _native_data(self):
        mod = _eigen_module()
        if mod is None:
            return None
        ms, Cs, dgs, Us = [], [], [], []
        for b0, b2 in zip(self._block0, self._block2):
            m = b0.shape[0]
            try:
                L = np.linalg.cholesky(b0)
            except np.linalg.LinAlgError:
                return None
            Li = np.tril(np.linalg.solve(L, np.eye(m)))      # L^-1 (lower triangular), refined
            Ll, Lil = L.astype(np.longdouble), Li.astype(np.longdouble)    # once in extended precision
            Lil = Lil + Lil @ (np.eye(m, dtype=np.longdouble) - Ll @ Lil)
            Hl = Lil @ b2.astype(np.longdouble) @ Lil.T
            dg, Q = np.linalg.eigh(((Hl + Hl.T) / 2).astype(float))
            Ul = Lil.T @ Q.astype(np.longdouble)
            U = Ul.astype(float)
            Ul = U.astype(np.longdouble)
            Cl = Ul.T @ Ul
            # ordered by C's diagonal, ascending: B = S C S is then graded with its small
            # entries first, which the top-down Householder reduction in C meets first,
            # and the small eigenvalues mu keep their digits (lam_1..8 to ~2e-15 at
            # 12 x 12 against 32-digit references; ~2e-14 in the order of dg)
            o = np.argsort(np.diag(Cl).astype(float), kind="stable")
            Cl, U, dg = Cl[np.ix_(o, o)], U[:, o], dg[o]
            C = ((Cl + Cl.T) / 2).astype(float)
            if not (np.isfinite(C).all() and np.isfinite(U).all() and np.isfinite(dg).all()):
                return None
            ms.append(m)
            Cs.append(C.ravel())
            dgs.append(dg)
            Us.append(np.ascontiguousarray(U).ravel())
        arrays = (np.array(ms, dtype=np.intc), np.ascontiguousarray(np.concatenate(Cs)),
                  np.ascontiguousarray(np.concatenate(dgs)), np.ascontiguousarray(np.concatenate(Us)),
                  np.ascontiguousarray(np.concatenate(self.blocks), dtype=np.intc),
                  np.array(self.block_parity, dtype=np.intc))
        ffi = mod.ffi
        const = (len(ms),) + tuple(ffi.from_buffer("int[]" if a.dtype == np.intc else "double[]", a) for a in arrays)
        # (msz, C, dg, U, rows, bpar), then for the call: the module's ffi and lib and
        # eigen_pencil_sweep's arguments nb .. bpar (the cdata keep the arrays alive)
        return arrays + (ffi, mod.lib, const)

    def __getstate__(self):
        state = self.__dict__.copy()
        state.pop("_native", None)             # C pointers: rebuilt where it is used
        return state

    def _sweep(self, g: np.ndarray, n: int, vectors: bool = True, fix_signs: bool = True, mode: int = 0,
               stats: np.ndarray | None = None):
        """:meth:`solve_many` (``vectors``) or :meth:`eigenvalues` by the native sweep
        (``eigen_pencil_sweep`` in runtime/native/csrc/eigen.c, whose comment has
        the algorithm): ``(lam, Y or None, parity)``.  ``mode`` (tests): bit 0 never
        Newton (QL for every block), bit 1 never the twisted vectors (the full
        eigensolver).  ``stats``: 8 ints the C code accumulates its counts into.
        Spins where ``A(gamma)`` is not positive definite are solved by
        :meth:`_solve_chunk` (plain ``eigh``, recorded in ``indefinite``)."""
        g = np.ascontiguousarray(np.atleast_1d(np.asarray(g, dtype=float)))
        n = min(int(n), self.J)
        G, J = g.size, self.J
        lam = np.empty((G, n))
        Y = np.empty((G, J, n)) if vectors else None
        par = np.empty((G, n), dtype=np.intc)
        flags = np.zeros(G, dtype=np.intc)
        workers = worker_threads()
        st = np.zeros((max(workers, 1), 8), dtype=np.intc)
        ffi, lib, const = self._native_sweep()[-3:]
        g2 = g * g
        buf = ffi.from_buffer
        pg2, plam, ppar, pflags, pst = (buf("double[]", g2), buf("double[]", lam), buf("int[]", par),
                                        buf("int[]", flags), buf("int[]", st))
        pY = buf("double[]", Y) if vectors else ffi.NULL

        def run(job):
            k, lo, hi = job
            if lib.eigen_pencil_sweep(hi - lo, pg2 + lo, *const, J, n, _SEGMENT, int(bool(fix_signs)), int(mode),
                                      plam + lo * n, pY + lo * J * n if vectors else ffi.NULL, ppar + lo * n,
                                      pflags + lo, pst + 8 * k) != 0:
                raise MemoryError("eigen_pencil_sweep: out of memory")

        jobs = _segment_jobs(G, min(workers, G // _MIN_CHUNK))
        if len(jobs) == 1:
            run(jobs[0])
        else:
            list(_pool(len(jobs)).map(run, jobs))
        if stats is not None:
            stats += st.sum(axis=0)
        bad = np.flatnonzero(flags)
        if bad.size:                              # not positive definite (or QL failed): per spin
            lb, Yb, pb = self._solve_chunk(g[bad], n, fix_signs)
            lam[bad] = lb
            par[bad] = pb
            if vectors:
                Y[bad] = Yb
        return lam, Y, par.astype(int)

    def _solve_chunk(self, g: np.ndarray, n: int, fix_signs: bool):
        G, n = g.size, min(int(n), self.J)
        g2 = (g * g)[:, None, None]
        lams, vecs = [], []
        for b, idx in enumerate(self.blocks):
            k = min(n, idx.size)
            w, v, flags = lowest_eigenpairs(self._block0[b][None] + g2 * self._block2[b][None], k)
            if flags.any():
                self.indefinite.update(float(x) for x in g[flags])
            lams.append(w)
            vecs.append(_fix_signs(v, copy=False) if fix_signs else v)
        lam_all = np.concatenate(lams, axis=1)
        order = np.argsort(lam_all, axis=1, kind="stable")
        lam = np.take_along_axis(lam_all, order[:, :n], axis=1)
        rank = np.empty_like(order)                      # merged position of every block eigenpair
        np.put_along_axis(rank, order, np.arange(order.shape[1])[None, :], axis=1)
        Y = np.zeros((G, self.J, n + 1))                  # column n collects the pairs not kept
        par = np.zeros((G, n + 1), dtype=int)
        rows = np.arange(G)[:, None, None]
        off = 0
        for b, idx in enumerate(self.blocks):
            k = vecs[b].shape[2]
            pos = np.minimum(rank[:, off:off + k], n)     # (G, k)
            Y[rows, idx[None, :, None], pos[:, None, :]] = vecs[b]
            par[np.arange(G)[:, None], pos] = self.block_parity[b]
            off += k
        return lam, Y[:, :, :n], par[:, :n]

    def eigenvalues(self, gammas, n: int) -> np.ndarray:
        """The ``n`` lowest ``lam = omega^2`` at each spin (G, n), ascending, without
        eigenvectors (the eigenvalues of :meth:`solve_many`, bit for bit)."""
        g = np.atleast_1d(np.asarray(gammas, dtype=float))
        n = min(int(n), self.J)
        if self._native_sweep() is not None and g.size and n > 0:
            return self._sweep(g, n, vectors=False)[0]
        workers = min(worker_threads(), g.size // _MIN_CHUNK)

        def chunk(c):
            g2 = (c * c)[:, None, None]
            lam = [lowest_eigenpairs(b0[None] + g2 * b2[None], min(n, b0.shape[0]), vectors=False)[0]
                   for b0, b2 in zip(self._block0, self._block2)]
            return np.sort(np.concatenate(lam, axis=1), axis=1, kind="stable")[:, :n]
        if workers <= 1:
            return chunk(g)
        return np.concatenate(list(_pool(workers).map(chunk, np.array_split(g, workers))))

    def solve(self, gamma: float, n: int | None = None) -> Spectrum:
        """The ``n`` lowest eigenpairs at one spin (all when ``n`` is None)."""
        lam, Y, par = self.solve_many([float(gamma)], self.J if n is None else n)
        return Spectrum(float(gamma), lam[0], Y[0], par[0])

    def block_spectrum(self, gamma: float, block: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(lam, Y) of the ``n`` lowest modes of one parity block (ascending within the
        block), Y in full coordinates."""
        idx = self.blocks[block]
        k = min(int(n), idx.size)
        A = (self._block0[block] + gamma * gamma * self._block2[block])[None]
        w, v, _ = lowest_eigenpairs(A, k)
        Y = np.zeros((self.J, k))
        Y[idx] = v[0]
        return w[0], _fix_signs(Y)

    def block_of_parity(self, parity: int) -> int:
        """Index in ``blocks`` of the modes of a parity (+1 / -1; 0 = no symmetry)."""
        if len(self.blocks) == 1:
            return 0
        return 0 if parity > 0 else 1


class ModalProblem(StandardPencil):
    """The pencil of docs/physics.md section 3 in M-orthonormal coordinates (see the module doc).

    Attributes: ``Nx, Ny, J, sigma, delta, mu``; ``A0 = T^T KBbar T``,
    ``A2 = T^T (Cbar - Mbar) T`` (J x J floats, symmetric); ``Tx, Ty`` (upper
    triangular) with ``T = kron(Tx, Ty)``; ``parity`` (J,) of the coordinates;
    ``blocks``: index arrays of the parity blocks (see :class:`StandardPencil`,
    whose solvers it inherits).  Exact rational factors are kept in ``terms0`` /
    ``terms2``: lists of ``(coefficient, Ax, Ay)`` in the ORIGINAL basis.
    """

    #: the paper's arrangement: the spin axis along the plate's y axis
    setting_angle = 0.0

    def __init__(self, Nx: int, Ny: int, sigma=1.0, delta=0.0, mu=0.3, order: str = ORDER,
                 prestress: str = "fibre"):
        self.Nx, self.Ny, self.J = int(Nx), int(Ny), int(Nx) * int(Ny)
        self.sigma, self.delta, self.mu, self.order = float(sigma), float(delta), float(mu), order
        self.prestress = prestress
        s, dl, m = _as_fraction(sigma), _as_fraction(delta), _as_fraction(mu)
        data, mass, stiff = _linear_records(order)
        if prestress == "plane_stress":          # the consistent field replaces the fibre-wise stiffening
            stiff = [r for r in stiff if r["effect"] != "centrifugal_stiffening"]
        elif prestress != "fibre":
            raise ValueError(f"prestress must be 'fibre' or 'plane_stress', not {prestress!r}")
        values = _dimensionless_values(s, dl, m)
        terms = {"M": [], 0: [], 2: []}
        for dest, recs in (("M", mass), ("K", stiff)):
            for r in recs:
                poly = _exact_spin_polynomial(r["coef"], values)
                transpose = tuple(r["slots"]) not in (("m", "n"), ("m", "q"))
                ax, ay = _factor_matrices(data["tensors"][r["tensor"]], self.Nx, self.Ny, transpose)
                if dest == "M":
                    terms["M"].append((poly.get(0, Fraction(0)) * s, ax, ay))
                    continue
                _add_stiffness_terms(terms, poly, s, ax, ay, r)
        Mx, My = _plate_mass(terms)
        self.terms0, self.terms2, self.mass = terms[0], terms[2], (Mx, My)
        Uxi, dx, Uyi, dy, self.Tx, self.Ty = _mass_orthonormalizers(Mx, My)
        cache = {}

        def transformed(A, Ui, d):
            key = (id(A),)
            if key not in cache:
                cache[key] = _scaled_float(_congruence(Ui, A), d)
            return cache[key]

        def assemble(tlist):
            out = np.zeros((self.J, self.J))
            for c, ax, ay in tlist:
                out += float(c) * np.kron(transformed(ax, Uxi, dx), transformed(ay, Uyi, dy))
            return (out + out.T) / 2

        parity = np.array([1 if j % self.Ny % 2 == 0 else -1 for j in range(self.J)])
        A2 = assemble(self.terms2)
        if prestress == "plane_stress":          # T^T Cbar_cons T, in floats (the field is numerical)
            from ..model.prestress import geometric_stiffness
            T = np.kron(self.Tx, self.Ty)
            Cc = T.T @ geometric_stiffness(self.Nx, self.Ny, self.sigma, self.delta, self.mu) @ T
            A2 = A2 + (Cc + Cc.T) / 2
        super().__init__(assemble(self.terms0), A2, parity)

    @property
    def T(self) -> np.ndarray:
        """``theta = T y`` (J x J): the M-orthonormal coordinates in the basis."""
        return np.kron(self.Tx, self.Ty)

    def theta(self, Y: np.ndarray) -> np.ndarray:
        """Basis coefficients ``theta = T y``, M-normalized: ``theta^T Mbar theta = 1``.
        ``Y`` is one vector (J,), vectors as columns (J, n), or a stack of those
        (..., J, n), e.g. a whole sweep (spins, J, n): the coordinate axis is the
        last (one vector) or the second last."""
        Y = np.asarray(Y, dtype=float)
        if Y.ndim == 1:
            return np.einsum("ra,sb,ab->rs", self.Tx, self.Ty, Y.reshape(self.Nx, self.Ny)).ravel()
        if Y.shape[-2] != self.J:
            raise ValueError(f"expected {self.J} coordinates on axis -2, got shape {Y.shape}")
        Yr = Y.reshape(Y.shape[:-2] + (self.Nx, self.Ny, Y.shape[-1]))
        out = np.einsum("ra,sb,...abk->...rsk", self.Tx, self.Ty, Yr)
        return out.reshape(Y.shape)

    def __repr__(self) -> str:
        extra = f", prestress={self.prestress!r}" if self.prestress != "fibre" else ""
        return (f"ModalProblem(Nx={self.Nx}, Ny={self.Ny}, sigma={self.sigma}, delta={self.delta}, "
                f"mu={self.mu}{extra})")


def _lower_triangular_inverse(L: np.ndarray) -> np.ndarray:
    """Inverse of a stack of lower triangular matrices by forward substitution,
    vectorized over the stack (n row steps instead of one LAPACK call per matrix)."""
    n = L.shape[-1]
    X = np.zeros_like(L)
    for i in range(n):
        row = -np.matmul(L[:, i:i + 1, :i], X[:, :i, :])[:, 0, :] if i else \
            np.zeros((L.shape[0], n))
        row[:, i] += 1.0
        X[:, i, :] = row / L[:, i, i, None]
    return X


def lowest_eigenpairs(A: np.ndarray, k: int, vectors: bool = True):
    """:func:`lowest_eigenpairs_numpy`, computed in one C loop over the stack
    (``runtime/native/csrc/eigen.c``: the same Cholesky-inverse algorithm with a dense
    symmetric eigensolver written for these sizes, where LAPACK's per-call
    overhead dominates; QL of several spins interleaved; docs/modal.md section 8).  Returns (lam (G, k) ascending, V (G, m, k), flags (G,));
    with ``vectors=False`` V is None and the eigenvectors are not computed
    (the same eigenvalues, bit for bit)."""
    A = np.ascontiguousarray(A, dtype=float)
    G, m, _ = A.shape
    k = int(min(k, m))
    mod = _eigen_module()
    if G == 0 or k == 0 or mod is None:
        lam, V, flags = lowest_eigenpairs_numpy(A, k)
        return lam, (V if vectors else None), flags
    ffi, lib = mod.ffi, mod.lib
    lam = np.empty((G, k))
    V = np.empty((G, m, k)) if vectors else None
    flags = np.zeros(G, dtype=np.intc)
    if lib.eigen_lowest_pairs(G, m, k, ffi.cast("const double *", A.ctypes.data),
                              ffi.cast("double *", lam.ctypes.data),
                              ffi.cast("double *", V.ctypes.data) if vectors else ffi.NULL,
                              ffi.cast("int *", flags.ctypes.data)) != 0:
        raise MemoryError("eigen_lowest_pairs: out of memory")
    redo = flags != 0           # not positive definite, or QL did not converge: the NumPy path
    if redo.any():
        lr, Vr, bad = lowest_eigenpairs_numpy(A[redo], k)
        lam[redo] = lr
        if vectors:
            V[redo] = Vr
        flags[redo] = bad
    return lam, V, flags.astype(bool)


@lru_cache(maxsize=1)
def _eigen_module():
    """The compiled runtime/native/csrc/eigen.c (None without a C compiler: NumPy is used)."""
    from ..plumbing.errors import KernelBuildError
    try:
        return _build.build_csrc("eigen")
    except KernelBuildError:
        return None


def lowest_eigenpairs_numpy(A: np.ndarray, k: int):
    """The ``k`` lowest eigenpairs of a stack (G, m, m) of symmetric matrices with
    high RELATIVE accuracy when they are positive definite.

    A dense symmetric eigensolver makes an absolute error ~ eps ||A|| = eps lam_max
    in every eigenvalue: with lam_max / lam_1 = 3e7 (12 x 12 modes) the lowest
    omega^2 can lose up to 7 of their 16 digits (measured: 1.8e-10 relative).  Here ``A = L L^T`` (Cholesky, accurate
    for these graded matrices: the diagonally scaled A has cond ~ 500), and the
    LARGEST eigenvalues ``mu = 1/lam`` of ``A^-1 = L^-T L^-1`` are computed; their
    error is ~ eps mu_1, i.e. relative ~ eps lam_k / lam_1 for mode k.

    Returns (lam (G, k) ascending, V (G, m, k), flags (G,) True where A was not
    positive definite and plain ``eigh`` was used)."""
    G, m, _ = A.shape
    flags = np.zeros(G, dtype=bool)
    try:
        L = np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        L = np.empty_like(A)
        for i in range(G):
            try:
                L[i] = np.linalg.cholesky(A[i])
            except np.linalg.LinAlgError:
                flags[i] = True
                L[i] = np.eye(m)
    Li = _lower_triangular_inverse(L)
    Binv = np.matmul(np.swapaxes(Li, 1, 2), Li)
    mu, V = np.linalg.eigh(Binv)
    lam = 1.0 / mu[:, ::-1][:, :k]
    V = V[:, :, ::-1][:, :, :k]
    if flags.any():
        w, v = np.linalg.eigh(A[flags])
        lam[flags] = w[:, :k]
        V[flags] = v[:, :, :k]
    return lam, V, flags


def _fix_signs(Y: np.ndarray, copy: bool = True) -> np.ndarray:
    """Deterministic sign of each eigenvector: its largest-magnitude coordinate positive."""
    Y = np.array(Y, dtype=float, copy=True) if copy else Y
    idx = np.argmax(np.abs(Y), axis=-2)
    big = np.take_along_axis(Y, idx[..., None, :], axis=-2)
    Y *= np.where(big < 0, -1.0, 1.0)
    return Y


@lru_cache(maxsize=32)
def _problem_cached(Nx, Ny, sigma, delta, mu, order, prestress):
    return ModalProblem(Nx, Ny, sigma, delta, mu, order, prestress)


def modal_problem(Nx: int, Ny: int, sigma: float = 1.0, delta: float = 0.0, mu: float = 0.3,
                  order: str = ORDER, prestress: str = "fibre") -> ModalProblem:
    """Cached :class:`ModalProblem` (building is exact-rational: ~0.1 s at 5 x 7, ~1 s at 12 x 12;
    the plane-stress prestress adds its membrane solution, ~2 s once per geometry)."""
    return _problem_cached(int(Nx), int(Ny), float(sigma), float(delta), float(mu), order, prestress)


# ---------------------------------------------------------------------------
# The naive float solution and a high-precision reference (conditioning study)
# ---------------------------------------------------------------------------


def naive_eigenvalues(Nx: int, Ny: int, sigma: float, delta: float, mu: float, gamma: float,
                      n: int | None = None) -> np.ndarray:
    """``omega^2`` from the float matrices of ``runtime.model.linear.dimensionless_model`` by
    ``scipy.linalg.eigh(K, M)`` (Cholesky of the rounded, ill-conditioned Mbar)."""
    from ..model.linear import dimensionless_model
    lm = dimensionless_model(Nx, Ny, sigma, delta, mu)
    w = lm.eigenvalues(gamma)
    return w if n is None else w[:n]


def reference_eigenvalues(problem: ModalProblem, gamma, n: int, dps: int = 32) -> np.ndarray:
    """``omega^2`` to ~``dps`` digits: the exact rational congruences of the factors,
    assembled and diagonalized (per parity block) in mpmath.  Slow (tens of seconds at
    12 x 12); for the conditioning study, not for sweeps."""
    import mpmath
    p = problem
    g2 = Fraction(gamma) ** 2 if not isinstance(gamma, Fraction) else gamma ** 2
    with mpmath.workdps(dps + 10):
        Mx, My = p.mass
        Uxi, dx = _ldl(Mx)
        Uyi, dy = _ldl(My)
        sx = [1 / mpmath.sqrt(mpmath.mpf(v.numerator) / v.denominator) for v in dx]
        sy = [1 / mpmath.sqrt(mpmath.mpf(v.numerator) / v.denominator) for v in dy]
        terms = [(c, ax, ay) for c, ax, ay in p.terms0] + [(c * g2, ax, ay) for c, ax, ay in p.terms2]
        fx = [[[mpmath.mpf(v.numerator) / v.denominator * sx[i] * sx[j] for j, v in enumerate(row)]
               for i, row in enumerate(_congruence(Uxi, ax))] for _, ax, _ in terms]
        fy = [[[mpmath.mpf(v.numerator) / v.denominator * sy[i] * sy[j] for j, v in enumerate(row)]
               for i, row in enumerate(_congruence(Uyi, ay))] for _, _, ay in terms]
        cs = [mpmath.mpf(c.numerator) / c.denominator for c, _, _ in terms]
        lam = []
        for idx in p.blocks:
            m = len(idx)
            A = mpmath.matrix(m, m)
            for a, I in enumerate(idx):
                r, s = divmod(int(I), p.Ny)
                for b, Jj in enumerate(idx):
                    rr, ss = divmod(int(Jj), p.Ny)
                    A[a, b] = mpmath.fsum(c * fx[t][r][rr] * fy[t][s][ss] for t, c in enumerate(cs))
            ev = mpmath.eigsy(A, eigvals_only=True)
            lam.extend(float(v) for v in ev)
    return np.sort(np.array(lam))[:n]


# ---------------------------------------------------------------------------
# Mode shapes on the plate
# ---------------------------------------------------------------------------


@lru_cache(maxsize=64)
def _basis_polys(Nx: int, Ny: int):
    basis = B.ClampedChebyshevBasis()
    return basis.x_functions(Nx), basis.y_functions(Ny)


def evaluate_w(theta: np.ndarray, Nx: int, Ny: int, xi, zeta) -> np.ndarray:
    """Deflection ``w(xi, zeta) = sum_j theta_j psi_j(xi, zeta)`` on the grid
    ``xi`` x ``zeta`` (1-D arrays), shape (len(zeta), len(xi)) as for
    ``numpy.meshgrid(xi, zeta)`` (basis of ``derive.basis``, j = r Ny + s)."""
    xs, ys = _basis_polys(int(Nx), int(Ny))
    xi, zeta = np.asarray(xi, dtype=float), np.asarray(zeta, dtype=float)
    X = np.stack([B.evaluate(p, xi) for p in xs], axis=1)          # (nxi, Nx)
    Y = np.stack([B.evaluate(p, zeta) for p in ys], axis=1)        # (nzeta, Ny)
    Th = np.asarray(theta, dtype=float).reshape(Nx, Ny)
    return Y @ Th.T @ X.T


def mode_parity_names(parity: int) -> str:
    """+1: symmetric about zeta = 1/2 ("bending-like"), -1: antisymmetric ("torsion-like")."""
    return {1: "symmetric", -1: "antisymmetric"}.get(int(parity), "unknown")
