"""The derived equations in NumPy as a capable user would write them for speed
(benchmark baseline; ``runtime.model.numpy_backend`` is the plain einsum reference).

Everything that does not depend on the state is done once at build:

* the records are grouped by destination, contraction pattern and power of
  the run-time scalars, and each group's arrays are summed with their
  coefficients (``sum_i c_i A_i``): one array per group;
* rank-3/4 groups are pre-contracted into one matrix over the output index
  pair(s) and the Kronecker product of the contracted vectors, so a group is
  one BLAS matrix-vector product ``A @ kron(v1, v2, ..)`` per call
  (``J^4`` doubles per quartic group), or, where that matrix would be larger
  than the Legendre form costs (``J^4 > 8 P J^2``), contracted through the
  factorization with batched matmuls;
* the Cholesky solve is ``scipy.linalg.cho_factor`` / ``cho_solve``.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from derive import coefficients as C
from derive.effects import effects_of_order
from derive.kernels import kernel_from_json

from runtime.model.equations import equations, evaluate

LABEL_ORDER = {"q": 0, "qd": 1, "qdd": 2}


class FastNumpyModel:
    """Free-hub ``M(q) vdot = Q`` of a model order, pre-contracted for NumPy/BLAS;
    ``configuration``: a :class:`runtime.model.configuration.Configuration` of the
    paper's structures (no extension parts)."""

    def __init__(self, configuration, Nx: int, Ny: int, order: str = "hoc"):
        data = equations(configuration.structure())
        self.J = Nx * Ny
        effects = set(effects_of_order(order))
        values = configuration.values()
        self.groups = {}            # (dest, outs, vecs, powers) -> dense pre-contracted array
        self.factored = {}          # the same key -> list of (coef, F, G, norm, f_slots, g_slots)
        self.const = {}
        for dest in ("M00", "M0n", "Mmn", "R0", "Rm"):
            for r in data["records"].get(dest, []):
                if r["effect"] not in effects:
                    continue
                for term in r["terms"]:
                    c = evaluate(term["coef"], values)
                    powers = tuple(term["powers"])
                    if r["tensor"] is None:
                        self.const[(dest, powers)] = self.const.get((dest, powers), 0.0) + c
                        continue
                    self._add(data, dest, r, c, powers, Nx, Ny)
        self._plan()

    def _plan(self):
        """Stack the dense groups by the vector pair they are first contracted
        with (``kron(v1, v2)``): one BLAS matrix-vector product per pair per call;
        the remaining contraction (a third and fourth vector) is a small matvec."""
        J = self.J
        stacks, self.post = {}, []
        for (dest, nout, vecs, powers), A in self.groups.items():
            ncon = len(vecs)
            if ncon >= 2:
                pair, rest = vecs[-2:], vecs[:-2]
                mat = A.reshape(-1, J * J)
            else:
                pair, rest, mat = vecs, (), A
            if ncon == 0:
                self.post.append((dest, nout, None, 0, (), powers[0], A))
                continue
            rows = stacks.setdefault(pair, [])
            start = sum(m.shape[0] if m.ndim == 2 else 1 for m in rows)
            rows.append(mat if mat.ndim == 2 else mat[None])
            size = mat.shape[0] if mat.ndim == 2 else 1
            self.post.append((dest, nout, pair, start, rest, powers[0], size))
        self.stacks = {pair: np.ascontiguousarray(np.vstack(rows)) for pair, rows in stacks.items()}

    def _add(self, data, dest, r, c, powers, Nx, Ny):
        t = data["tensors"][r["tensor"]]
        slots = list(r["slots"])
        outs = [i for i, s in enumerate(slots) if s in ("m", "n")]
        outs.sort(key=lambda i: slots[i])                  # m before n
        cons = sorted((i for i, s in enumerate(slots) if s not in ("m", "n")),
                      key=lambda i: LABEL_ORDER[slots[i]])
        vecs = tuple(slots[i] for i in cons)
        key = (dest, len(outs), vecs, powers)
        F, G = kernel_from_json(t["F"]), kernel_from_json(t["G"])
        J = Nx * Ny
        rank = len(slots)
        P = 1
        if t["storage"] == "factors":
            f = C.factors(F, G, Nx, Ny)
            P = f["norm"].size
        if rank <= 2 or J ** rank <= 8 * P * J * J:
            A = np.asarray(C.dense(F, G, Nx, Ny)).transpose(outs + cons).reshape(
                (J,) * len(outs) + (J ** len(cons),) if cons else (J,) * len(outs))
            self.groups[key] = self.groups.get(key, 0.0) + c * A
        else:
            self.factored.setdefault(key, []).append((c, f, t["rank_F"], slots))

    @staticmethod
    def _kron(vs):
        out = vs[0]
        for v in vs[1:]:
            out = np.multiply.outer(out, v).ravel()
        return out

    @staticmethod
    def _side(arr, labels, vec):
        """One side of a factored array contracted with its vectors: (P,), (P, J)
        or (P, J, J), and its free labels."""
        free = [l for l in labels if l in ("m", "n")]
        if len(labels) == 1:
            return (arr if free else arr @ vec[labels[0]]), free
        a, b = labels
        if not free:
            return (arr @ vec[b]) @ vec[a] if arr.ndim == 2 else np.einsum("bi,i->b", arr @ vec[b], vec[a]), free
        if len(free) == 2:
            return arr, free
        return (arr @ vec[b] if a in ("m", "n") else vec[a] @ arr), free

    def _factored_term(self, c, f, rF, slots, vec):
        """``c sum_b n_b F_b[..] G_b[..]`` through batched matmuls (large J)."""
        x, fx = self._side(f["F"], slots[:rF], vec)
        y, fy = self._side(f["G"] if "G" in f else f["F"], slots[rF:], vec)
        n = f["norm"]
        if not fx and not fy:
            return c * np.dot(n * x, y)
        if len(fx) == 1 and len(fy) == 1:
            rows, cols = (x, y) if fx[0] == "m" else (y, x)
            return c * (rows.T * n) @ cols
        s, v, fv = (x, y, fy) if not fx else (y, x, fx)
        out = c * np.tensordot(n * s, v, axes=1)
        return out.T if fv == ["n", "m"] else out

    def mass_and_forces(self, q, qd, Omega: float, tau: float):
        J = self.J
        vec = {"q": q, "qd": qd}
        out = {}
        for pair, A in self.stacks.items():
            x = vec[pair[0]] if len(pair) == 1 else np.multiply.outer(vec[pair[0]], vec[pair[1]]).ravel()
            out[pair] = A @ x
        acc = {"M00": 0.0, "R0": 0.0, "M0n": np.zeros(J), "Rm": np.zeros(J), "Mmn": np.zeros((J, J))}
        for (dest, powers), c in self.const.items():
            acc[dest] += c * Omega ** powers[0]
        for dest, nout, pair, start, rest, k, size in self.post:
            s = Omega ** k if k else 1.0
            if pair is None:
                acc[dest] += s * size
                continue
            r = out[pair][start:start + size]
            if rest:                                        # contract the first vectors
                r = r.reshape(J ** nout, J ** len(rest)) if nout else r.reshape(1, -1)
                v = vec[rest[0]] if len(rest) == 1 else np.multiply.outer(vec[rest[0]], vec[rest[1]]).ravel()
                r = r @ v
            if nout == 0:
                acc[dest] += s * float(r[0])
            elif nout == 2:
                acc[dest] += s * r.reshape(J, J)
            else:
                acc[dest] += s * r
        for (dest, nout, vecs, powers), terms in self.factored.items():
            s = Omega ** powers[0]
            for c, f, rF, slots in terms:
                acc[dest] += s * self._factored_term(c, f, rF, slots, vec)
        M = np.empty((J + 1, J + 1))
        M[0, 0] = acc["M00"]
        M[0, 1:] = M[1:, 0] = acc["M0n"]
        M[1:, 1:] = acc["Mmn"]
        Q = np.empty(J + 1)
        Q[0] = tau - acc["R0"]
        Q[1:] = -acc["Rm"]
        return M, Q

    def accelerations(self, q, qd, Omega: float, tau: float) -> np.ndarray:
        M, Q = self.mass_and_forces(q, qd, Omega, tau)
        return sla.cho_solve(sla.cho_factor(M, check_finite=False), Q, check_finite=False)
