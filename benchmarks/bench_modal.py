"""Modal sweep: 1601 spins gamma in [0, 16] (Fig. 6 case: square plate,
delta = 2, 5 x 7 modes), the 8 lowest frequencies; CPU time of the whole
process (every thread counts), contenders interleaved, 5 rounds, medians.

Baselines: ``scipy.linalg.eigh(K(gamma), M, subset_by_index=[0, 7])`` per
spin with the matrices built once (``K(gamma) = K0 + gamma^2 K2``), with
the 8 eigenvectors and eigenvalues only; and the loop that rebuilds the
matrices at every spin (for reference).  Ours: ``ModalProblem.solve_many``
(the same 8 eigenpairs), ``ModalProblem.eigenvalues`` (values only), and
the full ``spin_analysis`` (adaptive refinement + MAC tracking, and with veering
events).  Then the accuracy of the lowest eight omega^2 against 32-digit
mpmath at higher mode counts.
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
    problem.solve_many(GAMMA, N)                                  # warm up (C build)
    contenders = {
        "eigh_vectors": lambda: process_time(lambda: _eigh_loop(lm, True)),
        "eigh_values": lambda: process_time(lambda: _eigh_loop(lm, False)),
        "eigh_rebuilt": lambda: process_time(_rebuilt_loop),
        "ours_pairs": _one_thread(lambda: problem.solve_many(GAMMA, N)),
        "ours_values": _one_thread(lambda: problem.eigenvalues(GAMMA, N)),
        "ours_sweep": _one_thread(lambda: spin_analysis(problem, GAMMA, N, detect=False)),
        "ours_sweep_events": _one_thread(lambda: spin_analysis(problem, GAMMA, N)),
        "eigh_vectors_wall": lambda: _wall(lambda: _eigh_loop(lm, True)),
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
    return {"spins": int(GAMMA.size), "modes": [NX, NY], "n": N, "threads": worker_threads(), "times": times,
            "agree_pairs": float(np.abs(np.sqrt(lam) / w_ref - 1).max()),
            "agree_values": float(np.abs(w_vals / w_ref - 1).max()),
            "agree_sweep": float(np.abs(r.omega_sorted / w_ref - 1).max()),
            "refined": int(r.refined.gamma.size), "events": len(r.events), "accuracy": acc}


def markdown(res: dict) -> str:
    t = {k: v["median"] for k, v in res["times"].items()}
    base_v, base_w = t["eigh_vectors"], t["eigh_values"]
    rows = [
        ["`eigh(K(gamma), M)` loop, matrices built once, 8 eigenpairs (baseline)", f"{base_v:.3f}", "1.0x", ""],
        ["`eigh(K(gamma), M)` loop, matrices built once, 8 eigenvalues only (baseline)", f"{base_w:.3f}", "", "1.0x"],
        ["`eigh` loop rebuilding the matrices at every spin", f"{t['eigh_rebuilt']:.3f}",
         f"{base_v / t['eigh_rebuilt']:.2f}x", ""],
        ["ours: `solve_many`, the same 8 eigenpairs", f"{t['ours_pairs']:.3f}", f"**{base_v / t['ours_pairs']:.1f}x**", ""],
        ["ours: `eigenvalues`, 8 eigenvalues only", f"{t['ours_values']:.3f}", "", f"**{base_w / t['ours_values']:.1f}x**"],
        ["ours: `spin_analysis` (pairs + adaptive refinement + MAC tracking)", f"{t['ours_sweep']:.3f}",
         f"**{base_v / t['ours_sweep']:.1f}x**", ""],
        ["ours: `spin_analysis` + veering events and chains", f"{t['ours_sweep_events']:.3f}",
         f"{base_v / t['ours_sweep_events']:.1f}x", ""],
    ]
    wall = (f"Wall time, the solver on its default {res['threads']} threads: `spin_analysis` (pairs + refinement "
            f"+ tracking) {t['ours_sweep_wall_threads']:.3f} s against {t['eigh_vectors_wall']:.3f} s for the eigh "
            f"loop with eigenpairs ({t['eigh_vectors_wall'] / t['ours_sweep_wall_threads']:.1f}x).")
    acc = [[a["modes"], f"{a['gamma']:g}", f"{a['naive']:.1e}", f"{a['plain']:.1e}", f"{a['ours']:.1e}"]
           for a in res["accuracy"]]
    return "\n".join([
        "## Modal sweep", "",
        f"{res['spins']} spins gamma in [0, 16], {res['modes'][0]} x {res['modes'][1]} modes, sigma = 1, "
        f"delta = 2, mu = 0.3, the {res['n']} lowest frequencies. Process CPU time (all threads; ours uses "
        f"{res['threads']} threads by default; its CPU-time rows run on one), median of "
        f"{len(next(iter(res['times'].values()))['rounds'])} interleaved rounds.", "",
        table(["method", "CPU [s]", "vs eigh, pairs", "vs eigh, values"], rows), "", wall, "",
        f"Largest relative difference of the {res['n']} x {res['spins']} frequencies from the eigh loop: "
        f"pairs {res['agree_pairs']:.1e}, values only {res['agree_values']:.1e}, sweep {res['agree_sweep']:.1e}; "
        f"refined grid {res['refined']} points; {res['events']} events.", "",
        "### Accuracy of the lowest eight omega^2 (relative error vs 32-digit mpmath)", "",
        table(["modes", "gamma", "naive eigh(K, M)", "exact T, plain eigh", "exact T + Cholesky-inverse (ours)"],
              acc), ""])


if __name__ == "__main__":
    print(markdown(run()))
