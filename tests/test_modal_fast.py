"""The native modal sweep (StandardPencil.solve_many / eigenvalues by
``eigen_pencil_sweep`` in runtime/native/csrc/eigen.c): certified Newton
eigenvalues continued from the neighbouring spins, twisted-factorization
eigenvectors, and the fallbacks behind them (QL for all values, the full
Householder + QL eigensolver for the vectors).

The fast path is checked against LAPACK's eigh on the same matrices, at random
spins and through a veering (two close eigenvalues of the same parity), with
the statistics of the C code showing that the fast path (not a fallback) is
what was checked; the forced fallbacks must give the same eigenpairs; and
pencils built to defeat the fast path (exactly degenerate, a veering a few
1e-4 wide) must still come out right.
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import scipy.linalg as sla

import runtime  # noqa: F401  (pins BLAS threads)
from runtime.vibration.modal import StandardPencil, modal_problem, reference_eigenvalues, spin_analysis

# stats of eigen_pencil_sweep: spins, Newton blocks, QL blocks, Newton failures,
# full-eigensolver vector blocks, Newton passes, selections that needed all values
SPINS, NEWTON, QL, NEWTON_FAILED, FULL_VECTORS = 0, 1, 2, 3, 4


def _native(p):
    if p._native_sweep() is None:
        pytest.skip("the native sweep is not available (no C compiler)")


def _block_eigh(p, g, n):
    """The n lowest eigenpairs of A(g) by LAPACK eigh, per parity block (the
    matrix is block diagonal: per block, modes of different parity that cross
    are not mixed), merged ascending, vectors in full coordinates."""
    lam, vec = [], []
    for idx, b0, b2 in zip(p.blocks, p._block0, p._block2):
        w, v = sla.eigh(b0 + g * g * b2)
        V = np.zeros((p.J, w.size))
        V[idx] = v
        lam.append(w)
        vec.append(V)
    lam, vec = np.concatenate(lam), np.concatenate(vec, axis=1)
    o = np.argsort(lam, kind="stable")[:n]
    return lam[o], vec[:, o]


def _mac(Y, lam, V, w):
    """MAC of each of our vectors with eigh's vector of the same eigenvalue: at an
    exact crossing of modes of opposite parity the two eigenvalues agree to the
    last bits and either order is right, so the best match among eigh's vectors
    whose eigenvalue agrees to 1e-12 counts."""
    M = (Y.T @ V) ** 2
    same = np.abs(lam[:, None] - w[None, :]) <= 1e-12 * lam[:, None]
    return np.where(same, M, 0.0).max(axis=1)


def _events(p):
    r = spin_analysis(p, np.linspace(0.0, 16.0, 321), 12)
    mild = [e for e in r.events if e.kind == "mild" and not e.crossing]
    assert mild, "expected a mild veering of same-parity modes in the 5 x 7, delta = 2 sweep"
    crossings = [e.gamma for e in r.events if e.crossing]
    return min(mild, key=lambda e: e.rel_gap), crossings


def test_fast_path_is_eigh_at_random_spins_and_through_a_veering():
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    _native(p)
    ev, crossings = _events(p)
    rng = np.random.default_rng(20240611)
    near = ev.gamma + 0.5 * ev.exchange_width * np.linspace(-1.0, 1.0, 81)
    G = np.unique(np.concatenate([rng.uniform(0.0, 16.0, 240), near, crossings]))
    n = 12
    st = np.zeros(8, dtype=np.intc)
    lam, Y, par = p._sweep(G, n, stats=st)
    # the fast path did the work: Newton for nearly every block, no vector fallback
    assert st[SPINS] == G.size
    assert st[NEWTON] > 0.9 * 2 * G.size and st[FULL_VECTORS] == 0
    k = ev.modes[0] - 1                                 # the veering pair: sorted modes k, k + 1
    gaps = []
    for i, g in enumerate(G):
        A = p.matrix(g)
        w, V = _block_eigh(p, g, n)                     # eigh per parity block (errs ~ 2e-13 here)
        np.testing.assert_allclose(lam[i], w, rtol=1e-12, atol=0)
        # eigh of the whole J x J matrix errs by up to ~ eps lam_max / lam_k ~ 6e-12 on these
        np.testing.assert_allclose(lam[i], sla.eigh(A, eigvals_only=True)[:n], rtol=2e-11, atol=0)
        mac = _mac(Y[i], lam[i], V, w)
        assert mac.min() > 1 - 1e-10, (g, mac.min())
        assert np.abs(Y[i].T @ Y[i] - np.eye(n)).max() < 1e-12
        assert np.abs(A @ Y[i] - Y[i] * lam[i]).max() < 1e-10 * lam[i].max()
        gaps.append((lam[i, k + 1] - lam[i, k]) / lam[i, k])
    # the veering is really sampled: a close pair whose shapes exchange across it
    inside = (G >= near[0]) & (G <= near[-1])
    assert min(np.array(gaps)[inside]) < 2.2 * ev.rel_gap < 0.1        # rel_gap is in omega: x2 in lam
    i0, i1 = np.flatnonzero(inside)[[0, -1]]
    assert (Y[i0][:, k] @ Y[i1][:, k]) ** 2 < 0.5
    # and against 32 digits (mpmath, exact rational assembly): ours keeps ~1e-15
    for i in (0, int(np.argmin(np.where(inside, gaps, np.inf))), G.size - 1):
        ref = reference_eigenvalues(p, Fraction(float(G[i])), n, dps=30)
        assert np.abs(lam[i] / ref - 1).max() < 1e-14


def test_fast_path_values_keep_the_relative_accuracy_of_the_inverse_solver():
    """The eigenvalues agree with the per-spin Cholesky-inverse solver (relative
    accuracy ~ eps lam_k / lam_1, far below eigh's ~ eps lam_max / lam_k)."""
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    _native(p)
    G = np.linspace(0.0, 16.0, 401)
    lam = p.eigenvalues(G, 12)
    ref = p._solve_chunk(G, 12, False)[0]
    assert np.abs(lam / ref - 1).max() < 1e-13


def test_forced_fallbacks_give_the_same_eigenpairs():
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    _native(p)
    G = np.linspace(0.0, 16.0, 161)
    fast = p._sweep(G, 10)
    for mode in (1, 2, 3):
        st = np.zeros(8, dtype=np.intc)
        lam, Y, par = p._sweep(G, 10, mode=mode, stats=st)
        if mode & 1:
            assert st[NEWTON] == 0 and st[QL] == 2 * G.size
        if mode & 2:
            assert st[FULL_VECTORS] == 2 * G.size
        np.testing.assert_allclose(lam, fast[0], rtol=1e-13, atol=0)
        np.testing.assert_array_equal(par, fast[2])
        assert (np.einsum("gjk,gjk->gk", Y, fast[1]) ** 2).min() > 1 - 1e-12


def test_eigenvalues_are_the_pairs_values_bit_for_bit():
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    _native(p)
    G = np.linspace(0.0, 16.0, 257)
    np.testing.assert_array_equal(p.eigenvalues(G, 9), p.solve_many(G, 9)[0])


def test_single_spin_all_modes():
    """One spin (solved from scratch), all J pairs: the blocks' 20 vectors exceed
    the lanes of the twisted path and come from the full eigensolver."""
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    _native(p)
    for g in (0.0, 3.7, 16.0):
        s = p.solve(g)
        w, V = _block_eigh(p, g, p.J)
        np.testing.assert_allclose(s.lam[:8], w[:8], rtol=1e-12, atol=0)
        np.testing.assert_allclose(s.lam, w, rtol=1e-9, atol=0)  # top: 1/mu to ~ eps lam_max / lam_1
        assert (np.einsum("jk,jk->k", s.Y, V) ** 2).min() > 1 - 1e-10
        assert np.abs(s.Y.T @ s.Y - np.eye(p.J)).max() < 1e-10


def _check_pencil(pen, G, n, rtol=1e-12):
    st = np.zeros(8, dtype=np.intc)
    lam, Y, par = pen._sweep(G, n, stats=st)
    for i, g in enumerate(G):
        A = pen.matrix(g)
        w = np.linalg.eigvalsh(A)[:n]
        np.testing.assert_allclose(lam[i], w, rtol=rtol, atol=1e-14 * np.abs(w).max())
        assert np.abs(Y[i].T @ Y[i] - np.eye(n)).max() < 1e-12
        assert np.abs(A @ Y[i] - Y[i] * lam[i]).max() < 1e-12 * np.abs(A).max()
    return lam, Y, st


def test_degenerate_pencil_falls_back_and_stays_orthonormal():
    """Exactly repeated eigenvalues inside a block at every spin: a twisted
    vector has no gap to certify it, so the block's vectors come from the full
    eigensolver, and the values of the pair are certified together."""
    A0 = np.diag([1.0, 1.0, 2.0, 3.0, 3.0, 4.0, 6.0])
    A2 = np.diag([0.1, 0.1, 0.05, 0.2, 0.2, 0.0, 0.3])
    pen = StandardPencil(A0, A2)
    _native(pen)
    G = np.linspace(0.0, 3.0, 97)
    lam, Y, st = _check_pencil(pen, G, 6)
    assert st[FULL_VECTORS] > 0


def test_narrow_veering_inside_a_block():
    """Two modes of one block pass at a relative gap of 2e-4 (a veering much
    narrower than the spin step): eigenpairs as eigh's at every spin, shapes
    exchanged across it."""
    rng = np.random.default_rng(3)
    m = 9
    Q, _ = np.linalg.qr(rng.normal(size=(m, m)))
    c = 1e-4
    D0 = np.diag(np.r_[1.0, 2.0, np.linspace(4.0, 12.0, m - 2)])
    D0[0, 1] = D0[1, 0] = c
    D2 = np.diag(np.r_[1.0, 0.0, rng.uniform(0.0, 0.2, m - 2)])
    pen = StandardPencil(Q @ D0 @ Q.T, Q @ D2 @ Q.T)
    _native(pen)
    G = np.linspace(0.5, 1.5, 201)                    # the crossing of 1 + g^2 and 2 is at g = 1
    lam, Y, st = _check_pencil(pen, G, 4)
    w = np.linalg.eigh(pen.matrix(1.0))
    assert (lam[100, 1] - lam[100, 0]) / lam[100, 0] < 3e-4
    for i in (0, 100, 200):
        V = np.linalg.eigh(pen.matrix(G[i]))[1][:, :4]
        assert (np.einsum("jk,jk->k", Y[i], V) ** 2).min() > 1 - 1e-10
    assert (Y[0][:, 0] @ Y[-1][:, 1]) ** 2 > 0.99      # the two shapes exchanged
    assert w[0][0] > 0


def test_random_pencils_with_parity_and_irregular_spins():
    """Random SPD pencils with two parity blocks of unequal size, spins in an
    irregular (refinement-like) order: eigh's eigenpairs."""
    rng = np.random.default_rng(11)
    for J in (5, 13, 26):
        M = rng.normal(size=(J, J))
        A0 = M @ M.T + J * np.eye(J)
        A2 = rng.normal(size=(J, J))
        A2 = 0.02 * (A2 + A2.T) + 0.5 * np.eye(J)
        parity = np.where(rng.uniform(size=J) < 0.6, 1, -1)
        mask = parity[:, None] == parity[None, :]
        pen = StandardPencil(A0 * mask, A2 * mask, parity)
        _native(pen)
        G = np.r_[np.linspace(0.0, 4.0, 90), rng.uniform(0.0, 4.0, 30), [2.0, 2.0]]
        n = min(8, J)
        lam, Y, st = _check_pencil(pen, G, n)
        assert st[SPINS] == G.size
