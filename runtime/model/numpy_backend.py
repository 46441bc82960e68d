"""The derived equations evaluated straightforwardly with NumPy ``einsum``.

The same records as the C kernels (``generated/<s>_equations.json``), each
contracted with its dense coefficient array (rank-4 arrays are stored in full,
``J^4`` doubles).  This is the baseline the benchmarks compare the C kernels
against, and the right-hand side of the "SciPy + NumPy" reference integration;
it is not used on the fast path.
"""
from __future__ import annotations

import numpy as np

from derive import coefficients as C
from derive.effects import effects_of_order
from derive.kernels import kernel_from_json

from .configuration import Configuration
from .equations import equations, evaluate

_LETTERS = "abcdefgh"


class NumpyModel:
    """Free-hub equations ``M(q) vdot = Q`` of an effect set, in NumPy."""

    def __init__(self, configuration: Configuration, Nx: int, Ny: int, order: str = "hoc", effects=None):
        data = equations(configuration.structure())
        self.J = Nx * Ny
        effects = set(effects if effects is not None else effects_of_order(order))
        self.values = configuration.values()
        self.records = {d: [r for r in recs if r["effect"] in effects] for d, recs in data["records"].items()}
        names = {r["tensor"] for recs in self.records.values() for r in recs if r["tensor"]}
        self.arrays = {}
        for name in names:
            t = data["tensors"][name]
            self.arrays[name] = np.asarray(C.dense(kernel_from_json(t["F"]), kernel_from_json(t["G"]), Nx, Ny))
        self._plans = {}

    def _term(self, rec: dict, env: dict, vecs: dict):
        """Value of one record: scalar, vector (free m or n) or matrix (m, n)."""
        c = evaluate(rec["coef"], env)
        if rec["tensor"] is None:
            return c
        slots = rec["slots"]
        key = (rec["tensor"], tuple(slots))
        if key not in self._plans:
            idx = _LETTERS[:len(slots)]
            ops = [idx] + [i for i, s in zip(idx, slots) if s not in ("m", "n")]
            out = "".join(i for i, s in zip(idx, slots) if s == "m") + \
                  "".join(i for i, s in zip(idx, slots) if s == "n")
            self._plans[key] = ",".join(ops) + "->" + out
        operands = [self.arrays[rec["tensor"]]] + [vecs[s] for s in slots if s not in ("m", "n")]
        return c * np.einsum(self._plans[key], *operands, optimize=False)

    def _sum(self, dest: str, env, vecs, shape):
        out = np.zeros(shape)
        for rec in self.records.get(dest, []):
            out = out + self._term(rec, env, vecs)
        return out

    def mass_and_forces(self, q, qd, Omega: float, tau: float):
        J = self.J
        env = dict(self.values, Omega=Omega)
        vecs = {"q": q, "qd": qd}
        M = np.empty((J + 1, J + 1))
        M[0, 0] = self._sum("M00", env, vecs, ())
        M[0, 1:] = M[1:, 0] = self._sum("M0n", env, vecs, (J,))
        M[1:, 1:] = self._sum("Mmn", env, vecs, (J, J))
        Q = np.empty(J + 1)
        Q[0] = tau - self._sum("R0", env, vecs, ())
        Q[1:] = -self._sum("Rm", env, vecs, (J,))
        return M, Q

    def accelerations(self, q, qd, Omega: float, tau: float) -> np.ndarray:
        M, Q = self.mass_and_forces(q, qd, Omega, tau)
        return np.linalg.solve(M, Q)
