"""Independent brute-force reference for the rotating-plate equations of motion.

This module is the *check* on the project's tensor-form derivation
(``derive/``) and its generated C kernels (``runtime/``).  It deliberately
shares nothing with them: no import from ``derive`` or ``runtime``, no
coefficient arrays, no index notation.  Everything is done the long way:

1. The assumed modes are written out as explicit polynomials in the
   *physical* coordinates ``x, y`` (``psi_j(x/a, y/b)``, Chebyshev factors
   built from the three-term recurrence), and the deflection is the explicit
   sum ``w = sum_j psi_j q_j``.
2. ``u_c``, ``v_c`` are obtained by integrating ``(dw/dx)^2`` and
   ``(dw/dy)^2`` in the physical variable (paper eq. 3).
3. The position of a mid-surface point in the rotating frame,
   ``r = (R + x + u_c, y + v_c, w)``, is differentiated in time and the
   frame rotation ``Omega j x r`` is added, which gives the inertial velocity
   (and is checked against the printed paper eq. 7 in the tests).
4. ``T`` and ``U`` are integrated exactly over ``[0, a] x [0, b]`` monomial by
   monomial.
5. Lagrange's equations of the second kind are formed literally,
   ``d/dt(dL/dv_i) - dL/dc_i = Q_i^nc`` with ``L = T - U``, coordinates
   ``c = (theta, q_0..q_{J-1})``, velocities ``v = (Omega, qd_0..)``, and
   ``Q^nc = (tau, 0, .., 0)``; the total time derivative is the explicit chain
   rule over ``q, qd, Omega``.  The mass matrix is the coefficient of the
   accelerations and ``Q`` is what is left (moved to the right-hand side).

All algebra is done in an exact sparse polynomial ring over the rationals
(``sympy.polys.rings``), with every physical parameter a ring generator
(``1/a`` and ``1/b`` are the extra generators ``ia``, ``ib``), so the
derivation is exact and symbolic in all parameters (measured: all of
1x1, 2x1, 1x2, 2x2 x zero/foac/hoc in about 0.1 s; 2x3 hoc 0.4 s, 3x3 hoc
3 s, the paper's 3x4 hoc about 25 s).  Numerical evaluation expands each
polynomial into (exponent matrix, float coefficients) once and evaluates it
with numpy.

Public entry points
-------------------
``symbolic_model(Nx, Ny, order)``
    the exact ring polynomials (cached), for inspection and self-tests.
``reference_model(Nx, Ny, order, motion, plate, hub)``
    numeric callables with the same method names as the runtime models:
    ``mass_matrix(q)``, ``generalized_forces(q, qd, Omega, tau_or_Omegadot)``,
    ``hub_torque(q, qd, qdd, Omega, Omegadot)`` (prescribed),
    ``kinetic_energy(q, qd, Omega)``, ``strain_energy(q)``,
    ``hub_momentum(q, qd, Omega)``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from sympy import QQ, Symbol
from sympy.polys.rings import xring

ORDERS = ("zero", "foac", "hoc")
MOTIONS = ("free", "prescribed")
PARAM_NAMES = ("a", "b", "h", "rho", "E", "mu", "R", "J_oh")

# Ring generators that are parameters (everything except x, y and the state).
_PARAM_GENS = ("ia", "ib", "a", "b", "R", "mu", "rho", "h", "Joh", "D")


# --------------------------------------------------------------------------
# exact symbolic derivation
# --------------------------------------------------------------------------
@dataclass
class SymbolicModel:
    """Exact polynomials of one (Nx, Ny, order) model, in ring ``ring``."""

    Nx: int
    Ny: int
    order: str
    ring: object
    gens: dict                      # name -> ring generator
    q: list
    qd: list
    qdd: list
    Om: object
    Omd: object
    w: object                       # deflection w(x, y) (ring element)
    u_c: object
    v_c: object
    velocity: tuple                 # inertial velocity components in rotating axes
    T: object
    U: object
    eom: list                       # EOM_i = d/dt dL/dv_i - dL/dc_i (i = 0 hub)
    M: list                         # (J+1) x (J+1) list of ring elements
    Q: list                         # J+1 ring elements WITHOUT tau (tau adds to Q[0])
    p_hub: object                   # dT/dOmega
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def J(self):
        return self.Nx * self.Ny


def _chebyshev(n, z, one):
    """T_n(z) by the three-term recurrence (z a ring element)."""
    t_prev, t = one, z
    if n == 0:
        return one
    for _ in range(n - 1):
        t_prev, t = t, 2 * z * t - t_prev
    return t


def _antiderivative(p, var_index):
    """int_0^var p d(var) for a polynomial p (exact, term by term)."""
    R = p.ring
    out = {}
    for monom, c in p.items():
        m = list(monom)
        k = m[var_index]
        m[var_index] = k + 1
        out[tuple(m)] = c / (k + 1)
    return R.from_dict(out) if out else R.zero


def _plate_integral(p, ix, iy, i_a, i_b, ia_inv, ib_inv):
    """int_0^a int_0^b p dy dx, exact: x^m y^n -> a^(m+1) b^(n+1) / ((m+1)(n+1)).

    ``a * ia`` and ``b * ib`` pairs are cancelled so results stay reduced.
    """
    R = p.ring
    out = {}
    for monom, c in p.items():
        m = list(monom)
        ex, ey = m[ix], m[iy]
        m[ix] = 0
        m[iy] = 0
        m[i_a] += ex + 1
        m[i_b] += ey + 1
        k = min(m[i_a], m[ia_inv])
        m[i_a] -= k
        m[ia_inv] -= k
        k = min(m[i_b], m[ib_inv])
        m[i_b] -= k
        m[ib_inv] -= k
        key = tuple(m)
        out[key] = out.get(key, QQ(0)) + c / ((ex + 1) * (ey + 1))
    out = {k: v for k, v in out.items() if v}
    return R.from_dict(out) if out else R.zero


@lru_cache(maxsize=None)
def symbolic_model(Nx: int, Ny: int, order: str) -> SymbolicModel:
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
    t0 = time.perf_counter()
    J = Nx * Ny
    names = (["x", "y"] + list(_PARAM_GENS) + ["Om", "Omd"]
             + [f"q{j}" for j in range(J)] + [f"qd{j}" for j in range(J)]
             + [f"qdd{j}" for j in range(J)])
    ring, gl = xring(",".join(names), QQ)
    g = dict(zip(names, gl))
    idx = {n: i for i, n in enumerate(names)}
    x, y, ia, ib, a, b = g["x"], g["y"], g["ia"], g["ib"], g["a"], g["b"]
    R, mu, rho, h, Joh, D = g["R"], g["mu"], g["rho"], g["h"], g["Joh"], g["D"]
    Om, Omd = g["Om"], g["Omd"]
    q = [g[f"q{j}"] for j in range(J)]
    qd = [g[f"qd{j}"] for j in range(J)]
    qdd = [g[f"qdd{j}"] for j in range(J)]
    one = ring.one

    # ---- assumed modes, physical coordinates: X_r(x/a) Y_s(y/b)
    X = [(x * ia) ** 2 * _chebyshev(r0, 2 * x * ia - 1, one) for r0 in range(Nx)]
    Y = [_chebyshev(s0, 2 * y * ib - 1, one) for s0 in range(Ny)]
    psi = [X[r0] * Y[s0] for r0 in range(Nx) for s0 in range(Ny)]  # j = r0*Ny + s0
    w = sum((psi[j] * q[j] for j in range(J)), ring.zero)

    def ddt(f):
        """Total time derivative (theta is cyclic: nothing depends on it)."""
        out = ring.zero
        for j in range(J):
            out += f.diff(q[j]) * qd[j] + f.diff(qd[j]) * qdd[j]
        out += f.diff(Om) * Omd
        return out

    w_x = w.diff(x)
    w_y = w.diff(y)
    u_c = -QQ(1, 2) * _antiderivative(w_x ** 2, idx["x"])
    v_c = -QQ(1, 2) * _antiderivative(w_y ** 2, idx["y"])

    # ---- velocity of a mid-surface point, components on the rotating axes
    if order == "hoc":
        rx, ry, rz = R + x + u_c, y + v_c, w
    else:                       # zero; (foac is built term by term below)
        rx, ry, rz = R + x, y + ring.zero, w
    # omega = Omega j ;  omega x r = Omega (r_z, 0, -r_x)
    vel = (ddt(rx) + Om * rz, ddt(ry), ddt(rz) - Om * rx)
    if order == "foac":
        wd = ddt(w)
        integrand = (Om ** 2 * w ** 2 + wd ** 2 - 2 * Om * (R + x) * wd
                     + Om ** 2 * (R + x) ** 2 + 2 * Om ** 2 * (R + x) * u_c)
    else:
        integrand = vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2

    def plate_int(p):
        return _plate_integral(p, idx["x"], idx["y"],
                               idx["a"], idx["b"], idx["ia"], idx["ib"])

    T = QQ(1, 2) * Joh * Om ** 2 + QQ(1, 2) * rho * h * plate_int(integrand)

    w_xx, w_yy, w_xy = w_x.diff(x), w_y.diff(y), w_x.diff(y)
    U = QQ(1, 2) * D * plate_int(w_xx ** 2 + 2 * mu * w_xx * w_yy + w_yy ** 2
                                 + 2 * (1 - mu) * w_xy ** 2)

    # ---- Lagrange's equations of the second kind
    L = T - U
    vels = [Om] + qd
    accs = [Omd] + qdd
    coords_grad = [ring.zero] + [L.diff(q[j]) for j in range(J)]   # dL/dtheta = 0
    eom = [ddt(L.diff(vels[i])) - coords_grad[i] for i in range(J + 1)]
    M = [[e.diff(acc) for acc in accs] for e in eom]
    Q = [-_subs_zero(e, accs) for e in eom]     # right-hand side without tau
    p_hub = T.diff(Om)

    return SymbolicModel(Nx=Nx, Ny=Ny, order=order, ring=ring, gens=g, q=q, qd=qd,
                         qdd=qdd, Om=Om, Omd=Omd, w=w, u_c=u_c, v_c=v_c,
                         velocity=vel, T=T, U=U, eom=eom, M=M, Q=Q, p_hub=p_hub,
                         seconds=time.perf_counter() - t0,
                         extra={"psi": psi, "names": names, "index": idx})


def plate_integral(sm: SymbolicModel, p):
    """int_0^a int_0^b p dy dx for a ring element of ``sm``'s ring."""
    idx = sm.extra["index"]
    return _plate_integral(p, idx["x"], idx["y"], idx["a"], idx["b"], idx["ia"], idx["ib"])


def time_derivative(sm: SymbolicModel, p):
    """Total time derivative d/dt along (q, qd, Omega) of a ring element of ``sm``."""
    out = sm.ring.zero
    for j in range(sm.J):
        out += p.diff(sm.q[j]) * sm.qd[j] + p.diff(sm.qd[j]) * sm.qdd[j]
    return out + p.diff(sm.Om) * sm.Omd


def _subs_zero(p, gens):
    """p with the given generators set to zero (drop every term containing one)."""
    R = p.ring
    ids = [R.gens.index(gg) for gg in gens]
    out = {m: c for m, c in p.items() if all(m[i] == 0 for i in ids)}
    return R.from_dict(out) if out else R.zero


def truncate_state_degree(sm: SymbolicModel, p, max_degree: int):
    """Terms of p whose total degree in the deformation variables (q, qd, qdd) is <= max_degree."""
    R = p.ring
    ids = [R.gens.index(gg) for gg in sm.q + sm.qd + sm.qdd]
    out = {m: c for m, c in p.items() if sum(m[i] for i in ids) <= max_degree}
    return R.from_dict(out) if out else R.zero


# --------------------------------------------------------------------------
# numeric evaluation
# --------------------------------------------------------------------------
class _NumPoly:
    """A list of ring polynomials compiled to (exponent matrix, float coeffs)."""

    def __init__(self, polys, ngens):
        self.shape = len(polys)
        exps, coefs, rows = [], [], []
        for k, p in enumerate(polys):
            for monom, c in p.items():
                exps.append(monom)
                coefs.append(float(c))
                rows.append(k)
        self.exps = np.array(exps, dtype=np.int64).reshape(-1, ngens)
        self.coefs = np.array(coefs, dtype=float)
        self.rows = np.array(rows, dtype=np.int64)
        # only generators that actually occur are powered
        self.used = np.nonzero(self.exps.sum(axis=0))[0] if len(exps) else np.array([], int)

    def __call__(self, vals):
        if self.exps.shape[0] == 0:
            return np.zeros(self.shape)
        v = vals[self.used]
        e = self.exps[:, self.used]
        terms = self.coefs * np.prod(v[None, :] ** e, axis=1)
        out = np.zeros(self.shape)
        np.add.at(out, self.rows, terms)
        return out


def _param(obj, name, alt=None):
    if isinstance(obj, dict):
        if name in obj:
            return float(obj[name])
        return float(obj[alt])
    if hasattr(obj, name):
        return float(getattr(obj, name))
    return float(getattr(obj, alt))


class ReferenceModel:
    """Numeric reference with the runtime model's method names."""

    def __init__(self, sm: SymbolicModel, motion: str, plate, hub):
        if motion not in MOTIONS:
            raise ValueError(f"motion must be one of {MOTIONS}, got {motion!r}")
        self.sym = sm
        self.motion = motion
        self.J = sm.J
        self.Nx, self.Ny, self.order = sm.Nx, sm.Ny, sm.order
        a, b = _param(plate, "a"), _param(plate, "b")
        hh, rho = _param(plate, "h"), _param(plate, "rho")
        E, mu = _param(plate, "E"), _param(plate, "mu")
        R, Joh = _param(hub, "R"), _param(hub, "J_oh", "Joh")
        self.params = dict(a=a, b=b, h=hh, rho=rho, E=E, mu=mu, R=R, J_oh=Joh)
        D = E * hh ** 3 / (12.0 * (1.0 - mu ** 2))
        names = sm.extra["names"]
        self._names = names
        self._idx = sm.extra["index"]
        base = np.zeros(len(names))
        for n, v in dict(ia=1.0 / a, ib=1.0 / b, a=a, b=b, R=R, mu=mu, rho=rho, h=hh,
                         Joh=Joh, D=D).items():
            base[self._idx[n]] = v
        self._base = base
        ng = len(names)
        J = self.J
        self._T = _NumPoly([sm.T], ng)
        self._U = _NumPoly([sm.U], ng)
        self._p = _NumPoly([sm.p_hub], ng)
        if motion == "free":
            self._M = _NumPoly([m for row in sm.M for m in row], ng)
            self._Q = _NumPoly(sm.Q, ng)
        else:
            self._M = _NumPoly([sm.M[i][k] for i in range(1, J + 1) for k in range(1, J + 1)], ng)
            # q rows with qdd = 0 but Omegadot kept: Q2 - M21 * Omegadot
            self._F = _NumPoly([-_subs_zero(sm.eom[i], sm.qdd) for i in range(1, J + 1)], ng)
            self._tau = _NumPoly([sm.eom[0]], ng)   # d/dt dT/dOmega (theta cyclic)

    # -- state packing
    def _vals(self, q=None, qd=None, qdd=None, Omega=0.0, Omegadot=0.0):
        v = self._base.copy()
        J = self.J
        for arr, pre in ((q, "q"), (qd, "qd"), (qdd, "qdd")):
            if arr is not None:
                arr = np.asarray(arr, dtype=float).reshape(J)
                for j in range(J):
                    v[self._idx[f"{pre}{j}"]] = arr[j]
        v[self._idx["Om"]] = float(Omega)
        v[self._idx["Omd"]] = float(Omegadot)
        return v

    def mass_matrix(self, q):
        n = self.J + 1 if self.motion == "free" else self.J
        return self._M(self._vals(q=q)).reshape(n, n)

    def generalized_forces(self, q, qd, Omega, tau_or_Omegadot):
        if self.motion == "free":
            out = self._Q(self._vals(q=q, qd=qd, Omega=Omega))
            out[0] += float(tau_or_Omegadot)
            return out
        return self._F(self._vals(q=q, qd=qd, Omega=Omega, Omegadot=tau_or_Omegadot))

    def hub_torque(self, q, qd, qdd, Omega, Omegadot):
        if self.motion != "prescribed":
            raise ValueError("hub_torque is defined for prescribed motion only")
        return float(self._tau(self._vals(q=q, qd=qd, qdd=qdd, Omega=Omega,
                                          Omegadot=Omegadot))[0])

    def kinetic_energy(self, q, qd, Omega):
        return float(self._T(self._vals(q=q, qd=qd, Omega=Omega))[0])

    def strain_energy(self, q):
        return float(self._U(self._vals(q=q))[0])

    def hub_momentum(self, q, qd, Omega):
        return float(self._p(self._vals(q=q, qd=qd, Omega=Omega))[0])

    # -- convenience: accelerations from the reference equations of motion
    def accelerations(self, q, qd, Omega, tau_or_Omegadot):
        """free: (Omegadot, qdd) for torque tau; prescribed: qdd for the given Omegadot."""
        return np.linalg.solve(self.mass_matrix(q),
                               self.generalized_forces(q, qd, Omega, tau_or_Omegadot))


def _key(obj, names):
    return tuple(_param(obj, n, "Joh" if n == "J_oh" else None) for n in names)


@lru_cache(maxsize=None)
def _reference_cached(Nx, Ny, order, motion, plate_key, hub_key):
    plate = dict(zip(("a", "b", "h", "rho", "E", "mu"), plate_key))
    hub = dict(zip(("R", "J_oh"), hub_key))
    return ReferenceModel(symbolic_model(Nx, Ny, order), motion, plate, hub)


def reference_model(Nx: int, Ny: int, order: str, motion: str, plate, hub) -> ReferenceModel:
    """Numeric reference model.

    ``plate``: mapping or object with a, b, h, rho, E, mu; ``hub``: with R, J_oh.
    Derivations are cached per (Nx, Ny, order); numeric models per parameters.
    """
    return _reference_cached(int(Nx), int(Ny), order, motion,
                             _key(plate, ("a", "b", "h", "rho", "E", "mu")),
                             _key(hub, ("R", "J_oh")))


def as_sympy(p, **values):
    """Ring element -> SymPy expression (ia -> 1/a, ib -> 1/b, D -> E h^3/(12(1-mu^2)))."""
    e = p.as_expr()
    a, b, E, h, mu = (Symbol(n) for n in ("a", "b", "E", "h", "mu"))
    e = e.subs({Symbol("ia"): 1 / a, Symbol("ib"): 1 / b,
                Symbol("D"): E * h ** 3 / (12 * (1 - mu ** 2))})
    if values:
        e = e.subs({Symbol(k): v for k, v in values.items()})
    return e


if __name__ == "__main__":   # timing report
    total = 0.0
    for (nx, ny) in ((1, 1), (2, 1), (1, 2), (2, 2)):
        for order in ORDERS:
            t = time.perf_counter()
            sm = symbolic_model(nx, ny, order)
            dt = time.perf_counter() - t
            total += dt
            nterms = sum(len(e) for e in sm.Q)
            print(f"{nx}x{ny} {order:5s}: {dt:7.3f} s  (Q terms: {nterms})")
    print(f"total {total:.2f} s")
