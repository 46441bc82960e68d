"""Modal sweep: 1601 spins gamma in [0, 16] (Fig. 6 case: square plate,
delta = 2, 5 x 7 modes), the 8 lowest frequencies; CPU time of the whole
process (every thread counts), contenders interleaved, 5 rounds, medians.

Baselines, per spin with the matrices built once (``K(gamma) = K0 +
gamma^2 K2``), each with the 8 eigenvectors and with eigenvalues only:
``scipy.linalg.eigh(K(gamma), M, subset_by_index=[0, 7])``; and the
stronger loop a capable user writes when M does not change: ``M = L L^T``
once, ``S0 = L^-1 K0 L^-T`` and ``S2 = L^-1 K2 L^-T`` once, then
``eigh(S0 + gamma^2 S2, subset_by_index=[0, 7], driver=...)`` per spin
(``check_finite=False, overwrite_a=True``; drivers ``evr`` and ``evx``; its
vectors left in the reduced coordinates, as ours are).  The ratios are
against the FASTEST of these eigh loops.  For reference: the same reduced
loop calling LAPACK's ``dsyevr`` wrapper directly (no ``eigh`` front end),
and the loop that rebuilds the matrices at every spin.  Ours:
``ModalProblem.solve_many`` (the same 8 eigenpairs),
``ModalProblem.eigenvalues`` (values only), and the full ``spin_analysis``
(adaptive refinement + MAC tracking, and with veering events).  Then the
accuracy of the lowest eight omega^2 against 32-digit mpmath at higher mode
counts.
"""
from __future__ import annotations

import contextlib
import os
import time
from fractions import Fraction

import numpy as np
import scipy.linalg as sla
from common import interleaved, process_time, table

import runtime  # noqa: F401  (pins BLAS threads to 1)
from runtime.model.linear import dimensionless_model
from runtime.vibration.modal import modal_problem, spin_analysis, naive_eigenvalues, reference_eigenvalues
from runtime.plumbing.threads import worker_threads

NX, NY, SIGMA, DELTA, MU = 5, 7, 1.0, 2.0, 0.3
GAMMA = np.linspace(0.0, 16.0, 1601)
N = 8
ROUNDS = 5          # the sweep's calls are short (tens of ms): more rounds for a stable median


def _eigh_loop(lm, vectors: bool):
    w_out = []
    for g in GAMMA:
        r = sla.eigh(lm.K0 + g * g * lm.K2, lm.M, subset_by_index=[0, N - 1], eigvals_only=not vectors)
        w_out.append(r[0] if vectors else r)
    return np.sqrt(np.array(w_out))


def _reduced(lm):
    """The standard form of the pencil, once: ``M = L L^T``, ``S = L^-1 K L^-T``."""
    L = np.linalg.cholesky(lm.M)
    Li = sla.solve_triangular(L, np.eye(L.shape[0]), lower=True)
    S0, S2 = Li @ lm.K0 @ Li.T, Li @ lm.K2 @ Li.T
    return (S0 + S0.T) / 2, (S2 + S2.T) / 2


def _eigh_reduced_loop(red, driver: str, vectors: bool):
    S0, S2 = red
    w_out = []
    for g in GAMMA:
        r = sla.eigh(S0 + g * g * S2, subset_by_index=[0, N - 1], eigvals_only=not vectors, driver=driver,
                     check_finite=False, overwrite_a=True)
        w_out.append(r[0] if vectors else r)
    return np.sqrt(np.array(w_out))


_SYEVR = sla.get_lapack_funcs("syevr", dtype=np.float64)


def _syevr_reduced_loop(red):
    S0, S2 = red
    w_out = []
    for g in GAMMA:
        w, v, *_ = _SYEVR(S0 + g * g * S2, compute_v=1, range="I", il=1, iu=N, overwrite_a=1)
        w_out.append(w[:N])
    return np.sqrt(np.array(w_out))


def _rebuilt_loop():
    w_out = []
    for g in GAMMA:
        lm = dimensionless_model(NX, NY, SIGMA, DELTA, MU)
        w = sla.eigh(lm.K0 + g * g * lm.K2, lm.M, subset_by_index=[0, N - 1])[0]
        w_out.append(w)
    return np.sqrt(np.array(w_out))


@contextlib.contextmanager
def _workers(n: int):
    """The modal solver on ``n`` threads inside the block."""
    old = os.environ.get("ROTPLATE_WORKERS")
    os.environ["ROTPLATE_WORKERS"] = str(n)
    try:
        yield
    finally:
        if old is None:
            del os.environ["ROTPLATE_WORKERS"]
        else:
            os.environ["ROTPLATE_WORKERS"] = old


def _one_thread(fn):
    """Process CPU time of ``fn`` with the solver on one thread: the CPU-time
    comparison (threads only add CPU time, and on a shared VM their
    contention adds more)."""
    def timed():
        with _workers(1):
            return process_time(fn)
    return timed


def _wall(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def run() -> dict:
    problem = modal_problem(NX, NY, SIGMA, DELTA, MU)
    lm = dimensionless_model(NX, NY, SIGMA, DELTA, MU)
    red = _reduced(lm)
    problem.solve_many(GAMMA, N)                                  # warm up (C build)
    contenders = {
        "eigh_vectors": lambda: process_time(lambda: _eigh_loop(lm, True)),
        "eigh_values": lambda: process_time(lambda: _eigh_loop(lm, False)),
        "eigh_reduced_evr_vectors": lambda: process_time(lambda: _eigh_reduced_loop(red, "evr", True)),
        "eigh_reduced_evx_vectors": lambda: process_time(lambda: _eigh_reduced_loop(red, "evx", True)),
        "eigh_reduced_evr_values": lambda: process_time(lambda: _eigh_reduced_loop(red, "evr", False)),
        "eigh_reduced_evx_values": lambda: process_time(lambda: _eigh_reduced_loop(red, "evx", False)),
        "syevr_reduced_vectors": lambda: process_time(lambda: _syevr_reduced_loop(red)),
        "eigh_rebuilt": lambda: process_time(_rebuilt_loop),
        "ours_pairs": _one_thread(lambda: problem.solve_many(GAMMA, N)),
        "ours_values": _one_thread(lambda: problem.eigenvalues(GAMMA, N)),
        "ours_sweep": _one_thread(lambda: spin_analysis(problem, GAMMA, N, detect=False)),
        "ours_sweep_events": _one_thread(lambda: spin_analysis(problem, GAMMA, N)),
        "eigh_vectors_wall": lambda: _wall(lambda: _eigh_loop(lm, True)),
        "eigh_reduced_wall": lambda: _wall(lambda: _eigh_reduced_loop(red, "evx", True)),
        "ours_sweep_wall_threads": lambda: _wall(lambda: spin_analysis(problem, GAMMA, N, detect=False)),
    }
    times = interleaved(contenders, rounds=ROUNDS)
    w_ref = _eigh_loop(lm, True)
    lam, _, _ = problem.solve_many(GAMMA, N)
    w_vals = np.sqrt(problem.eigenvalues(GAMMA, N))
    r = spin_analysis(problem, GAMMA, N)
    acc = []
    for nx, ny in ((5, 7), (10, 10), (12, 12)):
        p = modal_problem(nx, ny, SIGMA, DELTA, MU)
        for g in (0.0, 16.0):
            ref = reference_eigenvalues(p, Fraction(g), N)
            acc.append({"modes": f"{nx} x {ny}", "gamma": g,
                        "naive": float(np.abs(naive_eigenvalues(nx, ny, SIGMA, DELTA, MU, g, N) / ref - 1).max()),
                        "plain": float(np.abs(np.linalg.eigvalsh(p.matrix(g))[:N] / ref - 1).max()),
                        "ours": float(np.abs(p.solve(g, N).lam / ref - 1).max())})
    w_red = _eigh_reduced_loop(red, "evr", True)
    return {"spins": int(GAMMA.size), "modes": [NX, NY], "n": N, "threads": worker_threads(), "times": times,
            "agree_pairs": float(np.abs(np.sqrt(lam) / w_ref - 1).max()),
            "agree_pairs_reduced": float(np.abs(np.sqrt(lam) / w_red - 1).max()),
            "agree_baselines": float(np.abs(w_red / w_ref - 1).max()),
            "agree_values": float(np.abs(w_vals / w_ref - 1).max()),
            "agree_sweep": float(np.abs(r.omega_sorted / w_ref - 1).max()),
            "refined": int(r.refined.gamma.size), "events": len(r.events), "accuracy": acc}


def markdown(res: dict) -> str:
    t = {k: v["median"] for k, v in res["times"].items()}
    pairs = {"eigh_vectors": "`eigh(K(gamma), M)`", "eigh_reduced_evr_vectors": "`eigh(S(gamma), driver='evr')`",
             "eigh_reduced_evx_vectors": "`eigh(S(gamma), driver='evx')`"}
    values = {k.replace("vectors", "values"): v for k, v in pairs.items()}
    best_v = min((k for k in pairs if k in t), key=t.get)
    best_w = min((k for k in values if k in t), key=t.get)
    base_v, base_w = t[best_v], t[best_w]
    rows = []
    for k, label in pairs.items():
        if k in t:
            rows.append([f"{label} loop, 8 eigenpairs" + (" (**baseline**: the fastest eigh)" if k == best_v else ""),
                         f"{t[k]:.3f}", f"{base_v / t[k]:.2f}x", ""])
    for k, label in values.items():
        if k in t:
            rows.append([f"{label} loop, 8 eigenvalues only" + (" (**baseline**)" if k == best_w else ""),
                         f"{t[k]:.3f}", "", f"{base_w / t[k]:.2f}x"])
    if "syevr_reduced_vectors" in t:
        rows.append(["reference: the reduced loop calling LAPACK `dsyevr` directly (no `eigh` front end), "
                     "8 eigenpairs", f"{t['syevr_reduced_vectors']:.3f}", f"{base_v / t['syevr_reduced_vectors']:.2f}x",
                     ""])
    rows += [
        ["`eigh(K(gamma), M)` loop rebuilding the matrices at every spin", f"{t['eigh_rebuilt']:.3f}",
         f"{base_v / t['eigh_rebuilt']:.2f}x", ""],
        ["ours: `solve_many`, the same 8 eigenpairs", f"{t['ours_pairs']:.3f}", f"**{base_v / t['ours_pairs']:.1f}x**", ""],
        ["ours: `eigenvalues`, 8 eigenvalues only", f"{t['ours_values']:.3f}", "", f"**{base_w / t['ours_values']:.1f}x**"],
        ["ours: `spin_analysis` (pairs + adaptive refinement + MAC tracking)", f"{t['ours_sweep']:.3f}",
         f"**{base_v / t['ours_sweep']:.1f}x**", ""],
        ["ours: `spin_analysis` + veering events and chains", f"{t['ours_sweep_events']:.3f}",
         f"{base_v / t['ours_sweep_events']:.1f}x", ""],
    ]
    if "syevr_reduced_vectors" in t:
        note = (f"The strongest loop measured is the direct `dsyevr` one (a capable user may write it; "
                f"no `eigh` front end): against it `spin_analysis` is "
                f"{t['syevr_reduced_vectors'] / t['ours_sweep']:.1f}x and `solve_many` "
                f"{t['syevr_reduced_vectors'] / t['ours_pairs']:.1f}x less CPU.")
    else:
        note = ""
    wall_base = min(t["eigh_vectors_wall"], t.get("eigh_reduced_wall", np.inf))
    wall = (f"Wall time, the solver on its default {res['threads']} threads: `spin_analysis` (pairs + refinement "
            f"+ tracking) {t['ours_sweep_wall_threads']:.3f} s against {wall_base:.3f} s for the faster eigh "
            f"loop with eigenpairs ({wall_base / t['ours_sweep_wall_threads']:.1f}x).")
    acc = [[a["modes"], f"{a['gamma']:g}", f"{a['naive']:.1e}", f"{a['plain']:.1e}", f"{a['ours']:.1e}"]
           for a in res["accuracy"]]
    return "\n".join([
        "## Modal sweep", "",
        f"{res['spins']} spins gamma in [0, 16], {res['modes'][0]} x {res['modes'][1]} modes, sigma = 1, "
        f"delta = 2, mu = 0.3, the {res['n']} lowest frequencies. Process CPU time (all threads; ours uses "
        f"{res['threads']} threads by default; its CPU-time rows run on one), median of "
        f"{len(next(iter(res['times'].values()))['rounds'])} interleaved rounds.", "",
        table(["method", "CPU [s]", "vs the fastest eigh, pairs", "vs the fastest eigh, values"], rows), "",
        note, "", wall, "",
        f"Largest relative difference of the {res['n']} x {res['spins']} frequencies from the eigh loop: "
        f"pairs {res['agree_pairs']:.1e}, values only {res['agree_values']:.1e}, sweep {res['agree_sweep']:.1e} "
        f"(pairs against the reduced eigh loop {res.get('agree_pairs_reduced', float('nan')):.1e}; the two eigh "
        f"loops differ by {res.get('agree_baselines', float('nan')):.1e}); "
        f"refined grid {res['refined']} points; {res['events']} events.", "",
        "### Accuracy of the lowest eight omega^2 (relative error vs 32-digit mpmath)", "",
        table(["modes", "gamma", "naive eigh(K, M)", "exact T, plain eigh", "exact T + inverse (ours: the native sweep)"],
              acc), ""])


if __name__ == "__main__":
    print(markdown(run()))
