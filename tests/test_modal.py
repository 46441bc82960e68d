"""Modal analysis (runtime.modal): docs/physics.md section 3 and Table 1 (docs/physics.md section 4).

The pencil (KBbar + gamma^2 (Cbar - Mbar)) theta = omega^2 Mbar theta is built
from the derived records with exact rational integrals and solved in
M-orthonormal coordinates; these tests check it against the float model of
runtime.linear, against a 32-digit reference, against the paper, and against
physics limits (Rayleigh-Ritz bounds, beam and strip limits, SI units).
"""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

import runtime  # noqa: F401  (pins BLAS threads)

ROOT = Path(__file__).resolve().parents[1]
from runtime.model.coefficients import tip_shape
from runtime.model.configuration import Configuration
from runtime.model.linear import dimensionless_model, linear_model
from runtime.vibration.modal import (ModalProblem, StandardPencil, convergence_table, evaluate_w,
                           lowest_eigenpairs, lowest_eigenpairs_numpy, modal, modal_dimensional,
                           modal_problem, spin_analysis, naive_eigenvalues, reference_eigenvalues)
from runtime.vibration.output import write_modal_outputs
from runtime.native.build import build_csrc
from runtime.scene.scene import load_scene, scene_from_dict

REPO = Path(__file__).resolve().parents[1]

# Fang & Zhang 2016, Table 1 ("Article" columns), as printed
TABLE1 = {1.0: ("3.5028", "8.5201", "21.419", "27.213", "31.076"),
          2.0: ("3.5842", "8.5380", "21.767", "27.245", "31.348")}


def _printed(x: float, like: str) -> str:
    return f"{x:.{len(like.split('.')[1])}f}"


# ---------------------------------------------------------------------------
# Table 1 and the shipped scene
# ---------------------------------------------------------------------------


def test_table1_every_printed_digit():
    r = modal(load_scene(REPO / "scenes" / "table1_modal.toml"))
    assert (r.problem.Nx, r.problem.Ny, r.problem.delta) == (5, 7, 0.0)
    for g, row in TABLE1.items():
        i = int(np.flatnonzero(r.gamma == g)[0])
        got = tuple(_printed(w, s) for w, s in zip(r.omega_sorted[i], row))
        assert got == row, (g, got)
        # no veering among the first five below gamma = 2: MAC-tracked = sorted
        np.testing.assert_array_equal(r.omega_tracked[i], r.omega_sorted[i])
    assert r.events == []


def test_same_pencil_as_linear_model():
    """The exact standard form is a congruence of runtime.linear's float matrices
    (the same derived records): T^T M T = I, T^T K0 T = A0, T^T K2 T = A2."""
    for args in ((5, 7, 1.0, 2.0, 0.3), (4, 5, 2.5, 0.5, 0.25), (3, 6, 0.4, 0.0, 0.3)):
        p = modal_problem(*args)
        lm = dimensionless_model(*args)
        T = p.T
        np.testing.assert_allclose(T.T @ lm.M @ T, np.eye(p.J), atol=1e-10)
        for A, K in ((p.A0, lm.K0), (p.A2, lm.K2)):
            np.testing.assert_allclose(T.T @ K @ T, A, atol=1e-9 * np.abs(A).max())
        for g in (0.0, 3.0, 11.0):
            w = sla.eigh(lm.K0 + g * g * lm.K2, lm.M, eigvals_only=True)
            np.testing.assert_allclose(p.solve(g).lam, w, rtol=1e-10)


def test_symmetry_blocks_are_exact():
    """No term couples even and odd y-modes (reflection zeta -> 1 - zeta): the
    off-block entries are exactly zero and the problem splits."""
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    even, odd = p.blocks
    assert list(even) == [j for j in range(35) if j % 7 % 2 == 0]
    assert not np.any(p.A0[np.ix_(even, odd)]) and not np.any(p.A2[np.ix_(even, odd)])
    s = p.solve(14.0, 8)
    # each eigenvector lives in one block; parity is +1 (bending-like) or -1
    for k in range(8):
        inside = even if s.parity[k] > 0 else odd
        assert np.allclose(np.linalg.norm(s.Y[inside, k]), 1.0)


# ---------------------------------------------------------------------------
# Conditioning: exact M-orthonormalization and relative accuracy
# ---------------------------------------------------------------------------


def test_high_precision_reference_10x10():
    """Against a 32-digit mpmath solution of the exact rational pencil, ours keeps
    every digit; the naive float eigh(K, M) loses about four."""
    p = modal_problem(10, 10, 1.0, 2.0, 0.3)
    ref = reference_eigenvalues(p, Fraction(0), 8)
    ours = p.solve(0.0, 8).lam
    naive = naive_eigenvalues(10, 10, 1.0, 2.0, 0.3, 0.0, 8)
    err_ours = np.abs(ours / ref - 1).max()
    err_naive = np.abs(naive / ref - 1).max()
    assert err_ours < 1e-14
    assert err_naive > 100 * err_ours


def test_lowest_eigenpairs_graded_matrix():
    """A graded SPD matrix (eigenvalues 1 .. 1e12): the inverse-Cholesky solver keeps
    relative accuracy where a dense eigh only has absolute accuracy eps * lam_max."""
    rng = np.random.default_rng(1)
    m = 12
    Q, _ = np.linalg.qr(rng.normal(size=(m, m)))
    D = np.diag(np.logspace(0, 6, m))
    S = D @ (np.eye(m) + 0.3 * (Q @ np.diag(rng.uniform(-1, 1, m)) @ Q.T)) @ D  # DAD, A ok
    S = (S + S.T) / 2
    import mpmath
    with mpmath.workdps(40):
        ref = sorted(float(x) for x in mpmath.eigsy(mpmath.matrix(S.tolist()), eigvals_only=True))
    lam, V, flags = lowest_eigenpairs(S[None], 4)
    assert not flags.any()
    assert np.abs(lam[0] / ref[:4] - 1).max() < 1e-13
    np.testing.assert_allclose(V[0].T @ V[0], np.eye(4), atol=1e-12)


def _c_eigensolver(A):
    mod = build_csrc("eigen")
    Z, d = np.array(A, dtype=float), np.empty(len(A))
    rc = mod.lib.eigen_symmetric(len(A), mod.ffi.cast("double *", Z.ctypes.data),
                                 mod.ffi.cast("double *", d.ctypes.data))
    return rc, d, Z.T                      # columns: eigenvectors


@pytest.mark.parametrize("case", ["random", "clustered", "diagonal", "zero", "graded"])
@pytest.mark.parametrize("m", [1, 2, 3, 8, 20, 40])
def test_c_eigensolver_against_lapack(case, m):
    """runtime/native/csrc/eigen.c (Householder + implicit QL) against LAPACK: the
    eigenvalues to eps ||A||, residuals and orthonormality to rounding, for
    random, repeated (exactly degenerate), diagonal, zero and graded matrices."""
    rng = np.random.default_rng(m)
    Q, _ = np.linalg.qr(rng.normal(size=(m, m)))
    w = {"random": rng.normal(size=m), "clustered": np.repeat([1.0, 2.0, -3.0], m)[:m],
         "diagonal": rng.normal(size=m), "zero": np.zeros(m),
         "graded": np.logspace(0, 8, m)}[case]
    A = np.diag(w) if case in ("diagonal", "zero") else (Q * w) @ Q.T
    A = (A + A.T) / 2
    rc, d, V = _c_eigensolver(A)
    scale = max(np.abs(A).max(), 1e-300)
    assert rc == 0
    np.testing.assert_allclose(np.sort(d), np.linalg.eigvalsh(A), rtol=0, atol=20 * m * 2.2e-16 * scale)
    assert np.abs(A @ V - V * d).max() <= 20 * m * 2.2e-16 * scale
    assert np.abs(V.T @ V - np.eye(m)).max() <= 20 * m * 2.2e-16


def test_c_lowest_eigenpairs_against_the_numpy_path():
    """The C loop and the NumPy path of the same algorithm agree on the modal
    blocks: eigenvalues to their relative accuracy, shapes to rounding."""
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    g2 = (np.linspace(0.0, 16.0, 101) ** 2)[:, None, None]
    for b0, b2 in zip(p._block0, p._block2):
        A = b0[None] + g2 * b2[None]
        lam, V, flags = lowest_eigenpairs(A, 8)
        lam_n, V_n, flags_n = lowest_eigenpairs_numpy(A, 8)
        assert not flags.any() and not flags_n.any()
        assert np.abs(lam / lam_n - 1).max() < 1e-12
        assert np.abs(np.abs(np.einsum("gik,gik->gk", V, V_n)) - 1).max() < 1e-10


def test_c_eigenvalues_only_are_the_eigenpairs_values_bit_for_bit():
    """Without vectors the C solver skips the accumulation of Q and the QL
    rotations of the vectors; the arithmetic on (d, e) is the same, so the
    eigenvalues must be identical to the last bit, not only close."""
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    g2 = (np.linspace(0.0, 16.0, 41) ** 2)[:, None, None]
    for b0, b2 in zip(p._block0, p._block2):
        A = b0[None] + g2 * b2[None]
        lam, V, _ = lowest_eigenpairs(A, 8)
        lam_only, none, _ = lowest_eigenpairs(A, 8, vectors=False)
        assert none is None and V is not None
        np.testing.assert_array_equal(lam_only, lam)


def test_threaded_sweep_is_the_one_thread_sweep(monkeypatch):
    """Long sweeps split their spins over threads: the eigenpairs must be
    bit-identical to the one-thread solve, across chunk boundaries and with a
    spin where A(gamma) is not positive definite (the eigh fallback)."""
    p = StandardPencil(np.diag([1.0, 2.0, 3.0, 4.0]), np.diag([0.0, -0.05, 0.0, -0.02]),
                       parity=[1, -1, 1, -1])
    g = np.linspace(0.0, 9.0, 401)                    # lam_2 = 2 - 0.05 g^2 < 0 beyond g = 6.32
    monkeypatch.setenv("ROTPLATE_WORKERS", "1")
    serial = p.solve_many(g, 3)
    monkeypatch.setenv("ROTPLATE_WORKERS", "3")
    threaded = p.solve_many(g, 3)
    for a, b in zip(threaded, serial):
        assert a.shape == b.shape and np.array_equal(a, b)
    assert any(x > 6.33 for x in p.indefinite) and not any(x < 6.32 for x in p.indefinite)
    lam = np.sort(np.stack([np.ones_like(g), 2 - 0.05 * g * g, 3 + 0 * g, 4 - 0.02 * g * g], 1), 1)[:, :3]
    np.testing.assert_allclose(threaded[0], lam, rtol=1e-13, atol=1e-13)
    q = modal_problem(5, 7, 1.0, 2.0, 0.3)
    G = np.linspace(0.0, 16.0, 301)
    monkeypatch.setenv("ROTPLATE_WORKERS", "1")
    one = q.solve_many(G, 12)
    monkeypatch.setenv("ROTPLATE_WORKERS", "2")
    two = q.solve_many(G, 12)
    assert all(np.array_equal(a, b) for a, b in zip(one, two))


def test_12x12_converged_and_clean():
    """10x10 and 12x12 agree to 0.1 % on the first eight frequencies; every
    eigenvalue at 12x12 is positive and finite (no spurious modes); nested bases
    give Rayleigh-Ritz upper bounds, so 12x12 <= 11x11 <= 10x10."""
    p10, p11, p12 = (modal_problem(n, n, 1.0, 2.0, 0.3) for n in (10, 11, 12))
    for g in (0.0, 8.0, 16.0):
        w10, w11, w12 = (p.solve(g, 8).omega for p in (p10, p11, p12))
        assert np.abs(w12 / w10 - 1).max() < 1e-3
        assert np.all(w12 <= w11 * (1 + 1e-13)) and np.all(w11 <= w10 * (1 + 1e-13))
        lam = p12.solve(g).lam
        assert lam.size == 144 and np.all(np.isfinite(lam)) and lam.min() > 10.0
    assert not p12.indefinite


def test_rayleigh_ritz_monotone_convergence():
    """omega_i decreases monotonically as modes are added (nested bases), in the
    square table (n x n) and along Nx or Ny alone."""
    for sizes in ([(n, n) for n in range(3, 10)], [(nx, 5) for nx in range(3, 9)],
                  [(5, ny) for ny in range(4, 10)]):
        rows = convergence_table(sizes, 1.0, 2.0, 0.3, 8.0, n=6)
        W = np.array([r[2][:6] for r in rows if r[2].size >= 6])
        assert np.all(np.diff(W, axis=0) <= 1e-12 * W[1:])


# ---------------------------------------------------------------------------
# Rectangular plates and SI input
# ---------------------------------------------------------------------------


def test_aspect_ratio_limits():
    """sigma = a/b: a wide plate (sigma -> 0) bends cylindrically, omega_1 -> 3.5160
    (clamped-free strip with stiffness D); a narrow one (sigma -> oo) tends to the
    beam, omega_1 -> 3.5160 sqrt(1 - mu^2) = 3.354; in between omega_1 falls
    monotonically.  Without the sigma factors of KBbar this would not hold."""
    s = [0.1, 0.5, 1.0, 2.0, 4.0, 10.0]
    w1 = [modal_problem(5, 5, x, 0.0, 0.3).solve(0.0, 1).omega[0] for x in s]
    assert abs(w1[0] - 3.5160) < 2e-3
    assert np.all(np.diff(w1) < 0)
    assert 3.354 < w1[-1] < 3.42


def test_dimensional_scene():
    """Plate in SI and Omega in rad/s: gamma = Omega T*, T* = sqrt(rho h a^4 / D);
    nu = omega / T* equals the dimensional linear model's frequencies."""
    d = {"scene": {"name": "dim", "kind": "modal"},
         "plate": {"a": 1.0, "b": 0.5, "h": 0.0025, "rho": 3000.0, "E": 70e9, "mu": 0.3},
         "hub": {"R": 0.2}, "modes": {"Nx": 4, "Ny": 5},
         "modal": {"Omega": [0.0, 10.0, 20.0, 40.0], "n_freq": 6}}
    sc = scene_from_dict(d)
    r = modal(sc)
    T = np.sqrt(3000.0 * 0.0025 / (70e9 * 0.0025 ** 3 / (12 * (1 - 0.09))))
    assert r.T_star == pytest.approx(T, rel=1e-14)
    np.testing.assert_allclose(r.gamma, np.array([0.0, 10.0, 20.0, 40.0]) * T, rtol=1e-14)
    assert (r.problem.sigma, r.problem.delta) == (2.0, 0.2)
    lm = linear_model(Configuration(sc.plate, sc.hub), 4, 5)
    for i, Om in enumerate(sc.modal.Omega):
        nu = np.sqrt(sla.eigh(lm.K0 + Om ** 2 * lm.K2, lm.M, eigvals_only=True)[:6])
        np.testing.assert_allclose(r.dimensional(r.omega_sorted[i]), nu, rtol=1e-9)
    r2 = modal_dimensional(sc.plate, sc.hub, [10.0, 20.0], 4, 5, n_freq=6)
    np.testing.assert_allclose(r2.omega_sorted, r.omega_sorted[1:3], rtol=1e-13)


# ---------------------------------------------------------------------------
# Shapes and outputs
# ---------------------------------------------------------------------------


def test_mode_shapes_evaluate_like_the_basis():
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    s = p.solve(5.0, 6)
    theta = p.theta(s.Y)
    M = dimensionless_model(5, 7, 1.0, 2.0, 0.3).M
    np.testing.assert_allclose(theta.T @ M @ theta, np.eye(6), atol=1e-10)   # M-normalized
    w_tip = evaluate_w(theta[:, 0], 5, 7, [1.0], [0.5])[0, 0]
    assert w_tip == pytest.approx(tip_shape(5, 7) @ theta[:, 0], rel=1e-10)
    # antisymmetric modes vanish on the centre line zeta = 1/2, symmetric ones are even
    xi = np.linspace(0, 1, 9)
    for k in range(6):
        W = evaluate_w(theta[:, k], 5, 7, xi, [0.3, 0.5, 0.7])
        if s.parity[k] < 0:
            assert np.abs(W[1]).max() < 1e-10 * np.abs(W).max()
            np.testing.assert_allclose(W[0], -W[2], atol=1e-10 * np.abs(W).max())
        else:
            np.testing.assert_allclose(W[0], W[2], atol=1e-10 * np.abs(W).max())


def test_nodal_lines_of_a_torsion_mode():
    """The first antisymmetric mode (mode 2 of the square plate) has a nodal line
    along the centre line zeta = 1/2, from the clamp to the tip."""
    p = modal_problem(5, 7, 1.0, 0.0, 0.3)
    r = spin_analysis(p, [0.0, 1.0], 3, detect=False)
    assert r.parity_sorted[0, 1] == -1
    lines = r.nodal_lines(2, 0.5)
    centre = [ln for ln in lines if np.allclose(ln[:, 1], 0.5, atol=1e-6)]
    assert centre and np.ptp(centre[0][:, 0]) > 0.98


def test_track_sorted_and_results_api():
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    g = np.linspace(0.0, 4.0, 41)
    rs = spin_analysis(p, g, 8, track="sorted")
    rm = spin_analysis(p, g, 8, track="mac")
    np.testing.assert_array_equal(rs.frequencies, rs.omega_sorted)
    np.testing.assert_array_equal(rm.frequencies, rm.omega_tracked)
    # the 7-8 crossing near gamma = 2.72: tracked loci pass through it
    assert rm.tracked_index[0, 7] == 7 and rm.tracked_index[-1, 7] == 6
    assert rm.track_quality.min() > 0.9
    assert rm.shapes().shape == (41, 35, 8)
    with pytest.raises(ValueError):
        spin_analysis(p, [1.0, 0.5], 4)


def test_write_outputs(tmp_path):
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    r = spin_analysis(p, np.round(np.linspace(12.0, 16.0, 41), 10), 6, name="tail")
    out = write_modal_outputs(r, tmp_path / "o", nodal={4: [14.4, 14.5]})
    names = {"summary.json", "loci_sorted.csv", "loci_tracked.csv", "events.json", "loci.png",
             "loci_tracked.png", "nodal_mode4.png", "nodal_overlay_mode4.png"}
    assert names <= set(out)
    files = sorted(x.name for x in (tmp_path / "o").iterdir())
    assert not [f for f in files if f.startswith(".")]          # no temporaries left
    rows = list(csv.reader(open(tmp_path / "o" / "loci_sorted.csv")))
    assert rows[0][:3] == ["gamma", "omega_1", "omega_2"] and len(rows) == 42
    assert float(rows[1][1]) == pytest.approx(r.omega_sorted[0, 0], rel=1e-11)
    tr = list(csv.DictReader(open(tmp_path / "o" / "loci_tracked.csv")))
    assert {"sorted_index_1", "parity_1", "step_mac_1"} <= set(tr[0])
    ev = json.loads((tmp_path / "o" / "events.json").read_text())
    kinds = {tuple(e["modes"]): (e["kind"], e["crossing"]) for e in ev["events"]}
    assert kinds[(4, 5)] == ("abrupt", True) and kinds[(5, 6)] == ("mild", False)
    assert ev["model"]["Nx"] == 5 and ev["criterion"]["REL_GAP_ABRUPT"] == 0.01
    assert (tmp_path / "o" / "loci.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    only = write_modal_outputs(r, tmp_path / "p", plots=False, csv=False)
    assert set(only) == {"summary.json", "events.json"}
    again = write_modal_outputs(r, tmp_path / "o", plots=False)        # one set: no stale PNGs
    assert sorted(x.name for x in (tmp_path / "o").iterdir()) == sorted(again)


def test_a_modal_result_prints_a_short_summary():
    """repr(ModalResult): name, spins (and Omega of a dimensional sweep), model, the range
    of the first and last frequency, the events, where the scene writes; a few lines,
    no arrays; the notebook form is the same, escaped."""
    p = modal_problem(5, 7, 1.0, 2.0, 0.3)
    r = spin_analysis(p, np.round(np.linspace(12.0, 16.0, 41), 10), 6, name="tail")
    text = repr(r)
    lines = text.splitlines()
    assert lines[0] == "<ModalResult tail: 41 spins, gamma 12 .. 16"
    assert lines[1] == "  foac model, 5x7 modes, sigma 1, delta 2, mu 0.3"
    assert lines[2].startswith(f"  6 frequencies (mac tracking): omega_1 {r.omega_sorted[0, 0]:.4g} -> "
                               f"{r.omega_sorted[-1, 0]:.4g}, omega_6 ")
    assert lines[3] == "  2 veering events (1 abrupt, 1 mild, 1 exact crossing), 1 chain>"
    assert len(text) < 400 and "array" not in text and "[[" not in text
    r.notes.append("a <note> & more")
    html = r._repr_html_()
    assert "&lt;note&gt; &amp; more" in html and "<note>" not in html and html.startswith("<div><b>tail: 41 spins")
    from runtime.scene.sweep import load_sweep
    scene = load_sweep(Path(__file__).resolve().parents[1] / "scenes" / "sweep_campbell.toml").base.replace(
        {"modal.Omega": [0.0, 50.0, 100.0], "modes.Nx": 2, "modes.Ny": 2, "modal.n_freq": 2})
    m = runtime.modal(scene)
    text = repr(m)
    hz = m.dimensional(m.omega_sorted[[0, -1], 0]) / (2 * np.pi)
    assert "(Omega 0 .. 100 rad/s)" in text and f"T* = {m.T_star:.4g} s" in text
    assert f"(f_1 {hz[0]:.4g} -> {hz[1]:.4g} Hz)" in text
    assert text.endswith(f"output folder {scene.output.dir} (the scene's output.dir)>") and len(text.splitlines()) == 5


def test_standard_pencil_without_symmetry():
    p = StandardPencil([[2.0, 1.0], [1.0, 3.0]], [[1.0, 0.0], [0.0, 0.0]])
    assert len(p.blocks) == 1 and p.block_parity == [0]
    s = p.solve(1.0)
    np.testing.assert_allclose(s.lam, np.linalg.eigvalsh([[3.0, 1.0], [1.0, 3.0]]), rtol=1e-14)
    assert isinstance(modal_problem(3, 3), ModalProblem)


def test_sweep_shapes_are_the_per_spin_shapes():
    """ModalResult.shapes() maps every spin's eigenvectors with the problem's T
    (a (spins, J, n) stack is not reshaped across spins): equal to the shapes
    solved at each spin alone, M-normalized."""
    p = modal_problem(4, 5, 1.0, 2.0, 0.3)
    g = np.linspace(0.0, 6.0, 13)
    r = spin_analysis(p, g, 6, track="sorted", detect=False)
    S = r.shapes()
    assert S.shape == (13, 20, 6)
    M = dimensionless_model(4, 5, 1.0, 2.0, 0.3).M
    for i, gi in enumerate(g):
        per_spin = p.theta(p.solve(gi, 6).Y)
        sign = np.sign((S[i] * per_spin).sum(axis=0))          # a shape's sign is a convention
        np.testing.assert_allclose(S[i] * sign, per_spin, atol=1e-9 * np.abs(per_spin).max())
        np.testing.assert_allclose(S[i].T @ M @ S[i], np.eye(6), atol=1e-9)
    one = p.theta(p.solve(2.0, 3).Y[:, 1])
    assert one.shape == (20,)


FORKED = '''
import os
import runtime
from runtime.vibration.modal import modal
scene = runtime.load_scene(example="fig6_veering")        # 161 spins: split over the threads
modal(scene)                                             # this process now has a pool of solver threads
pid = os.fork()
if pid == 0:                                             # a study's worker is such a fork
    modal(scene)
    os._exit(0)
os._exit(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
'''


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_process_solves_with_threads_of_its_own():
    """A process forked after the parent used the threaded solver (the cost and paper
    workers are forks) inherits the executor but not its threads: it must make its own
    instead of waiting forever for threads that do not exist."""
    env = dict(os.environ, ROTPLATE_WORKERS="2", PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-c", FORKED], env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
