"""Generated kernels against the independent brute-force reference.

Two groups of tests live here:

* ``test_reference_selfcheck_*``: checks of the reference itself
  (``reference_lagrangian.py``), which need no project code: exact structure
  (symmetry, quadratic form, linearity in the accelerations, order
  truncations, the velocity of paper eq. 7), closed-form values for single
  modes, a purely numerical Gauss-quadrature re-computation of T, U, M and Q
  that shares no code with the symbolic reference, and the power balance
  ``d(T+U)/dt = tau Omega`` and ``d/dt dT/dOmega = tau`` along the reference
  equations of motion.  Run only these with ``-k selfcheck``.  (``-k
  reference`` selects the whole module, because pytest matches ``-k``
  against the module name too.)
* ``test_kernel_*``: ``runtime.build_model`` kernels against the reference
  at random states, 1e-12 norm-relative, over bases x orders x motions x
  parameter sets.  They fail (not skip) while ``runtime`` cannot be imported.
"""
from __future__ import annotations

import functools
import os
import sys

import numpy as np
import pytest
from numpy.polynomial import chebyshev as npcheb
from numpy.polynomial import legendre as nplegendre

_HERE = os.path.dirname(os.path.abspath(__file__))
_ROOT = os.path.dirname(_HERE)
for _p in (_HERE, _ROOT):
    if _p not in sys.path:
        sys.path.insert(0, _p)

from reference_lagrangian import (  # noqa: E402
    ORDERS,
    as_sympy,
    plate_integral,
    reference_model,
    symbolic_model,
    time_derivative,
    truncate_state_degree,
)

# --------------------------------------------------------------------------
# configuration
# --------------------------------------------------------------------------
# The four bases of the brief plus three cheap extra ones: (1, 3) is the
# smallest basis with w_yy != 0 (exercises mu w_xx w_yy and w_yy^2, which
# vanish identically for Ny <= 2), (3, 1) a cubic T_2 factor in x, (2, 3)
# a basis with Nx != Ny, both > 1 (index-order mix-ups).
BASES = [(1, 1), (2, 1), (1, 2), (2, 2), (1, 3), (3, 1), (2, 3)]
MOTIONS = ("free", "prescribed")

PARAMSETS = {
    # paper case (docs/physics.md section 4): a = 1 hides every power-of-a error ...
    "paper": (dict(a=1.0, b=0.5, h=0.0025, rho=3000.0, E=70e9, mu=0.3),
              dict(R=0.0, J_oh=0.0)),
    # ... so the second set changes every parameter, with a hub offset and inertia.
    "hub": (dict(a=0.8, b=1.3, h=0.003, rho=2700.0, E=69e9, mu=0.33),
            dict(R=0.3, J_oh=0.7)),
}

RTOL = 1e-12
ZERO_FLOOR = 1e-15          # absolute tolerance used only where the reference is exactly 0


def assert_rel_close(actual, expected, rtol=RTOL, what=""):
    """|actual - expected| <= rtol * max|expected| elementwise over the array."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    assert np.all(np.isfinite(actual)), f"{what}: non-finite values {actual}"
    scale = float(np.max(np.abs(expected))) if expected.size else 0.0
    tol = rtol * scale if scale > 0.0 else ZERO_FLOOR
    err = float(np.max(np.abs(actual - expected))) if expected.size else 0.0
    assert err <= tol, (f"{what}: max abs error {err:.3e} > tol {tol:.3e} "
                        f"(rel {err / scale if scale else float('inf'):.3e})\n"
                        f"actual=\n{actual}\nexpected=\n{expected}")


def random_states(J, seed, n_small=3, n_large=1):
    """Deterministic random states: q ~ 0.05 m, qd ~ 0.5 m/s, Omega ~ 5 rad/s,
    tau ~ 3 N m, Omegadot ~ 2 rad/s^2, qdd ~ 5 m/s^2; plus large-deflection ones (q ~ 0.3 m)."""
    rng = np.random.default_rng(1000 * J + seed)
    out = []
    for k in range(n_small + n_large):
        qs = 0.05 if k < n_small else 0.3
        out.append(dict(q=qs * rng.standard_normal(J), qd=0.5 * rng.standard_normal(J),
                        Omega=5.0 * rng.uniform(-1.0, 1.0), tau=3.0 * rng.standard_normal(),
                        Omegadot=2.0 * rng.standard_normal(), qdd=5.0 * rng.standard_normal(J)))
    return out


def _case_id(val):
    if isinstance(val, tuple):
        return f"{val[0]}x{val[1]}"
    return str(val)


def ref(Nx, Ny, order, motion, pset):
    plate, hub = PARAMSETS[pset]
    return reference_model(Nx, Ny, order, motion, plate, hub)


# ==========================================================================
# self-checks of the reference (no project code involved)
# ==========================================================================
ALL_SMALL = [(b, o) for b in BASES for o in ORDERS]


@pytest.mark.parametrize("basis,order", ALL_SMALL, ids=lambda v: _case_id(v))
def test_reference_selfcheck_exact_structure(basis, order):
    """Exact (ring-level) identities: M symmetric, EOM linear in the
    accelerations, T = 1/2 v^T M v (T homogeneous quadratic in v),
    M = Hessian of T, p_hub = (M v)_0, and U does not depend on velocities."""
    sm = symbolic_model(*basis, order)
    J = sm.J
    vels = [sm.Om] + sm.qd
    accs = [sm.Omd] + sm.qdd
    for i in range(J + 1):
        for k in range(J + 1):
            assert sm.M[i][k] == sm.M[k][i]
            assert sm.M[i][k] == sm.T.diff(vels[i]).diff(vels[k])
            for gacc in accs:           # M does not depend on accelerations
                assert sm.M[i][k].diff(gacc) == 0
    quad = sum((vels[i] * sm.M[i][k] * vels[k] for i in range(J + 1) for k in range(J + 1)),
               sm.ring.zero)
    assert sm.T == quad / 2
    assert sm.p_hub == sum((sm.M[0][k] * vels[k] for k in range(J + 1)), sm.ring.zero)
    for e, Qi in zip(sm.eom, sm.Q):
        lin = sum((e.diff(gacc) * gacc for gacc in accs), sm.ring.zero)
        assert e == lin - Qi            # EOM = M acc - Q exactly: linear in accelerations
    for gv in vels + accs:
        assert sm.U.diff(gv) == 0
    # cyclic hub angle: neither T nor U depends on theta (it is not even a generator)
    assert "theta" not in sm.extra["names"]


@pytest.mark.parametrize("basis", BASES, ids=_case_id)
def test_reference_selfcheck_velocity_is_spec_eq7(basis):
    """The reference builds r' as d/dt r + (Omega j) x r; check it is paper eq. 7."""
    sm = symbolic_model(*basis, "hoc")
    R, x = sm.gens["R"], sm.gens["x"]
    ud, vd, wd = (time_derivative(sm, f) for f in (sm.u_c, sm.v_c, sm.w))
    expected = (ud + sm.Om * sm.w, vd, wd - sm.Om * (R + x + sm.u_c))
    for got, exp in zip(sm.velocity, expected):
        assert got == exp
    # u_c, v_c are the foreshortening of paper eq. 3: d u_c/dx = -1/2 w_x^2, u_c(0) = 0
    assert sm.u_c.diff(x) == -(sm.w.diff(x) ** 2) / 2
    assert sm.v_c.diff(sm.gens["y"]) == -(sm.w.diff(sm.gens["y"]) ** 2) / 2


@pytest.mark.parametrize("basis", BASES, ids=_case_id)
def test_reference_selfcheck_order_truncations(basis):
    """T_foac is T_hoc truncated at second order in the deformation (q, qd),
    T_foac - T_zero = rho h Omega^2 int (R + x) u_c, U identical for all orders,
    and the three orders share the same rigid part."""
    hoc, foac, zero = (symbolic_model(*basis, o) for o in ("hoc", "foac", "zero"))
    # the three rings are built identically, so elements are comparable via dicts
    assert hoc.extra["names"] == foac.extra["names"] == zero.extra["names"]
    t2 = truncate_state_degree(hoc, hoc.T, 2)
    assert dict(t2.items()) == dict(foac.T.items())
    g = foac.gens
    diff = foac.T - foac.ring.from_dict(dict(zero.T.items()))
    expected = g["rho"] * g["h"] * foac.Om ** 2 * plate_integral(foac, (g["R"] + g["x"]) * foac.u_c)
    assert diff == expected
    assert dict(hoc.U.items()) == dict(foac.U.items()) == dict(zero.U.items())


def test_reference_selfcheck_basis_is_chebyshev():
    """Basis functions against sympy's own chebyshevt, and the clamped edge."""
    import sympy as sp
    sm = symbolic_model(2, 3, "zero")
    xs, ys, a, b = sp.symbols("x y a b")
    for j, p in enumerate(sm.extra["psi"]):
        r0, s0 = divmod(j, sm.Ny)
        expected = (xs / a) ** 2 * sp.chebyshevt(r0, 2 * xs / a - 1) * sp.chebyshevt(s0, 2 * ys / b - 1)
        assert sp.expand(as_sympy(p) - expected) == 0
        assert p.evaluate(sm.gens["x"], 0) == 0                  # w(0, y) = 0
        assert p.diff(sm.gens["x"]).evaluate(sm.gens["x"], 0) == 0  # dw/dx(0, y) = 0


def _D(plate):
    return plate["E"] * plate["h"] ** 3 / (12.0 * (1.0 - plate["mu"] ** 2))


@pytest.mark.parametrize("pset", PARAMSETS)
@pytest.mark.parametrize("order", ORDERS)
def test_reference_selfcheck_single_mode_closed_forms(order, pset):
    """1x1 by hand: rigid hub inertia, coupling, modal mass, bending energy and
    the linearized spin stiffness of docs/physics.md section 3 (KB + gamma^2 (C - M) with
    Mbar = 1/5, Cbar = delta/3 + 4/15, KBbar = 4; C = 0 for the zero order)."""
    plate, hub = PARAMSETS[pset]
    a, b, h, rho = plate["a"], plate["b"], plate["h"], plate["rho"]
    R, Joh = hub["R"], hub["J_oh"]
    D = _D(plate)
    m = ref(1, 1, order, "free", pset)
    M0 = m.mass_matrix(np.zeros(1))
    expected = np.array([[Joh + rho * h * b * ((R + a) ** 3 - R ** 3) / 3.0,
                          -rho * h * b * (R * a / 3.0 + a ** 2 / 4.0)],
                         [-rho * h * b * (R * a / 3.0 + a ** 2 / 4.0), rho * h * a * b / 5.0]])
    assert_rel_close(M0, expected, what="M(q=0)")
    q = np.array([0.037])
    assert_rel_close(m.strain_energy(q), 2.0 * D * b * q[0] ** 2 / a ** 3, what="U")
    Om = 4.3
    eps = 1e-6
    k_num = -(m.generalized_forces(np.array([eps]), np.zeros(1), Om, 0.0)[1]
              - m.generalized_forces(np.array([-eps]), np.zeros(1), Om, 0.0)[1]) / (2 * eps)
    Cbar = 0.0 if order == "zero" else (R / a) / 3.0 + 4.0 / 15.0
    k_exp = 4.0 * D * b / a ** 3 + Om ** 2 * rho * h * a * b * (Cbar - 1.0 / 5.0)
    assert_rel_close(k_num, k_exp, rtol=1e-9, what="linear stiffness")
    # the rigid hub: kinetic energy of the undeformed plate spinning
    assert_rel_close(m.kinetic_energy(np.zeros(1), np.zeros(1), Om), 0.5 * M0[0, 0] * Om ** 2,
                     what="rigid T")


@pytest.mark.parametrize("pset", PARAMSETS)
def test_reference_selfcheck_strain_energy_twist_and_poisson(pset):
    """Closed-form U for the single modes (x/a)^2 T_1(2y/b-1) (twist term) and
    (x/a)^2 T_2(2y/b-1) (w_yy, mu w_xx w_yy and twist terms)."""
    plate, _ = PARAMSETS[pset]
    a, b, mu = plate["a"], plate["b"], plate["mu"]
    D = _D(plate)
    qv = 0.021
    m12 = ref(1, 2, "hoc", "free", pset)
    assert_rel_close(m12.strain_energy(np.array([0.0, qv])),
                     D * qv ** 2 * (2 * b / (3 * a ** 3) + 16 * (1 - mu) / (3 * a * b)), what="U 1x2")
    m13 = ref(1, 3, "hoc", "free", pset)
    U13 = 0.5 * D * qv ** 2 * (28 * b / (15 * a ** 3) - 64 * mu / (9 * a * b)
                               + 256 * a / (5 * b ** 3) + 512 * (1 - mu) / (9 * a * b))
    assert_rel_close(m13.strain_energy(np.array([0.0, 0.0, qv])), U13, what="U 1x3")


# ---- numerical re-computation by Gauss quadrature (no symbolic code at all)
class QuadraturePlate:
    """T and U by tensor Gauss-Legendre quadrature (exact for these polynomial
    degrees), u_c, v_c and their rates by a second quadrature along each fibre,
    modes from numpy.polynomial.chebyshev.  M and Q follow numerically:
    M by polarization of the quadratic form T(v), Q = (tau, 0..) - Mdot v
    + dT/dq - dU/dq with central differences (stencils exact for these degrees)."""

    def __init__(self, Nx, Ny, order, plate, hub, n=16):
        self.Nx, self.Ny, self.order, self.J = Nx, Ny, order, Nx * Ny
        self.a, self.b, self.h, self.rho = plate["a"], plate["b"], plate["h"], plate["rho"]
        self.mu, self.D = plate["mu"], _D(plate)
        self.R, self.Joh = hub["R"], hub["J_oh"]
        g, wg = nplegendre.leggauss(n)
        t, wt = (g + 1) / 2, wg / 2                     # on [0, 1]
        self.t, self.wt = t, wt
        xi, zeta = t, t
        # fibre nodes: s = xi * t for the running integrals int_0^xi
        self.xi, self.zeta = xi, zeta
        self.xs = xi[:, None] * t[None, :]              # (n_xi, n_t)
        self.zs = zeta[:, None] * t[None, :]

        def X(r0, u, der=0):
            c = npcheb.Chebyshev.basis(r0, domain=[0, 1])
            T0, T1, T2 = c(u), c.deriv(1)(u), c.deriv(2)(u)
            if der == 0:
                return u ** 2 * T0
            if der == 1:
                return 2 * u * T0 + u ** 2 * T1
            return 2 * T0 + 4 * u * T1 + u ** 2 * T2

        def Y(s0, u, der=0):
            c = npcheb.Chebyshev.basis(s0, domain=[0, 1])
            return c.deriv(der)(u) if der else c(u)

        # mode values on the grids, precomputed once (physical derivatives)
        a, b = self.a, self.b
        phi, pxx, pyy, pxy, fx, fy = [], [], [], [], [], []
        for j in range(self.J):
            r0, s0 = divmod(j, Ny)
            Xv, Yv = X(r0, xi), Y(s0, zeta)
            phi.append(np.outer(Xv, Yv))
            pxx.append(np.outer(X(r0, xi, 2), Yv) / a ** 2)
            pyy.append(np.outer(Xv, Y(s0, zeta, 2)) / b ** 2)
            pxy.append(np.outer(X(r0, xi, 1), Y(s0, zeta, 1)) / (a * b))
            # fibre integrands: dphi/dx at (x s, y) -> [ixi, it, izeta]; dphi/dy at (x, y s) -> [ixi, izeta, it]
            fx.append(X(r0, self.xs, 1)[:, :, None] * Yv[None, None, :] / a)
            fy.append(Xv[:, None, None] * Y(s0, self.zs, 1)[None, :, :] / b)
        self.PHI, self.PXX, self.PYY, self.PXY = map(np.array, (phi, pxx, pyy, pxy))
        self.FX, self.FY = np.array(fx), np.array(fy)

    def _fields(self, q, qd):
        """w, w', u_c, v_c, u_c', v_c', w_xx, w_yy, w_xy on the (xi, zeta) grid."""
        a, b = self.a, self.b
        c = lambda A, z: np.tensordot(z, A, axes=1)  # noqa: E731
        w, wdot = c(self.PHI, q), c(self.PHI, qd)
        wxx, wyy, wxy = c(self.PXX, q), c(self.PYY, q), c(self.PXY, q)
        wx_f, wxd_f, wy_f, wyd_f = c(self.FX, q), c(self.FX, qd), c(self.FY, q), c(self.FY, qd)
        # int_0^x f ds = x * sum_t wt f(x t)   (x = a xi), likewise in y
        Lx = (a * self.xi)[:, None]
        Ly = (b * self.zeta)[None, :]
        u = -0.5 * Lx * np.einsum("t,itk->ik", self.wt, wx_f ** 2)
        ud = -Lx * np.einsum("t,itk->ik", self.wt, wx_f * wxd_f)
        v = -0.5 * Ly * np.einsum("t,ikt->ik", self.wt, wy_f ** 2)
        vd = -Ly * np.einsum("t,ikt->ik", self.wt, wy_f * wyd_f)
        return w, wdot, u, v, ud, vd, wxx, wyy, wxy

    def _area(self, f):
        return self.a * self.b * np.einsum("i,k,ik->", self.wt, self.wt, f)

    def T(self, q, qd, Om):
        w, wdot, u, v, ud, vd, *_ = self._fields(np.asarray(q, float), np.asarray(qd, float))
        Rx = self.R + self.a * self.xi[:, None]
        if self.order == "hoc":
            f = (ud + Om * w) ** 2 + vd ** 2 + (wdot - Om * (Rx + u)) ** 2
        elif self.order == "foac":
            f = Om ** 2 * w ** 2 + wdot ** 2 - 2 * Om * Rx * wdot + Om ** 2 * Rx ** 2 + 2 * Om ** 2 * Rx * u
        else:
            f = (Om * w) ** 2 + (wdot - Om * Rx) ** 2
        return 0.5 * self.Joh * Om ** 2 + 0.5 * self.rho * self.h * self._area(f)

    def U(self, q):
        q = np.asarray(q, float)
        *_, wxx, wyy, wxy = self._fields(q, np.zeros_like(q))
        mu = self.mu
        return 0.5 * self.D * self._area(wxx ** 2 + 2 * mu * wxx * wyy + wyy ** 2
                                         + 2 * (1 - mu) * wxy ** 2)

    def _Tv(self, q, v):
        return self.T(q, v[1:], v[0])

    def M(self, q):
        n = self.J + 1
        E = np.eye(n)
        t = [self._Tv(q, E[i]) for i in range(n)]
        Mm = np.empty((n, n))
        for i in range(n):
            Mm[i, i] = 2 * t[i]
            for k in range(i):
                Mm[i, k] = Mm[k, i] = self._Tv(q, E[i] + E[k]) - t[i] - t[k]
        return Mm

    def Q(self, q, qd, Om, tau):
        q = np.asarray(q, float); qd = np.asarray(qd, float)
        v = np.concatenate([[Om], qd])
        n = self.J + 1
        E = np.eye(n)
        # M(q) v = dT/dv: central difference, exact for the quadratic form T(v)
        p = lambda qq: np.array([(self._Tv(qq, v + E[i]) - self._Tv(qq, v - E[i])) / 2  # noqa: E731
                                 for i in range(n)])
        eps = 1e-2 * max(1e-2, float(np.max(np.abs(q))))
        Mdv = _directional(p, q, qd, eps)           # Mdot v = sum_k dM/dq_k qd_k v
        L = lambda qq: self.T(qq, qd, Om) - self.U(qq)  # noqa: E731
        dL = np.array([_directional(L, q, e, eps) for e in np.eye(self.J)])
        return np.concatenate([[tau], np.zeros(self.J)]) - Mdv + np.concatenate([[0.0], dL])


def _directional(f, x, d, eps):
    """d/de f(x + e d) at e = 0 by the 7-point central stencil, exact for
    polynomials of degree <= 6 (T, U, dT/dOmega are of degree <= 6 in the state)."""
    fm = [f(x + k * eps * d) for k in (-3, -2, -1, 1, 2, 3)]
    return (-fm[0] + 9 * fm[1] - 45 * fm[2] + 45 * fm[3] - 9 * fm[4] + fm[5]) / (60 * eps)


@pytest.mark.parametrize("pset", PARAMSETS)
@pytest.mark.parametrize("basis,order", ALL_SMALL, ids=lambda v: _case_id(v))
def test_reference_selfcheck_against_quadrature(basis, order, pset):
    """Exact symbolic reference vs a purely numerical Gauss-quadrature model."""
    plate, hub = PARAMSETS[pset]
    num = QuadraturePlate(*basis, order, plate, hub)
    m = ref(*basis, order, "free", pset)
    for s in random_states(basis[0] * basis[1], seed=7, n_small=2, n_large=1):
        q, qd, Om, tau = s["q"], s["qd"], s["Omega"], s["tau"]
        assert_rel_close(m.kinetic_energy(q, qd, Om), num.T(q, qd, Om), rtol=1e-13, what="T")
        assert_rel_close(m.strain_energy(q), num.U(q), rtol=1e-13, what="U")
        assert_rel_close(m.mass_matrix(q), num.M(q), rtol=1e-12, what="M")
        assert_rel_close(m.hub_momentum(q, qd, Om), (num.M(q) @ np.r_[Om, qd])[0],
                         rtol=1e-12, what="p_hub")
        assert_rel_close(m.generalized_forces(q, qd, Om, tau), num.Q(q, qd, Om, tau),
                         rtol=1e-10, what="Q (finite differences)")




@pytest.mark.parametrize("pset", PARAMSETS)
@pytest.mark.parametrize("motion", MOTIONS)
@pytest.mark.parametrize("basis,order", ALL_SMALL, ids=lambda v: _case_id(v))
def test_reference_selfcheck_power_balance(basis, order, motion, pset):
    """Along the reference equations of motion, d(T+U)/dt = tau Omega and
    d/dt (dT/dOmega) = tau (theta cyclic); prescribed: tau = hub_torque.
    Also: the prescribed rows are the free rows with Omegadot moved right."""
    J = basis[0] * basis[1]
    m = ref(*basis, order, motion, pset)
    mf = ref(*basis, order, "free", pset)
    for s in random_states(J, seed=11, n_small=3, n_large=0):
        q, qd, Om = s["q"], s["qd"], s["Omega"]
        if motion == "free":
            tau = s["tau"]
            acc = m.accelerations(q, qd, Om, tau)
            Omd, qdd = acc[0], acc[1:]
        else:
            Omd = s["Omegadot"]
            qdd = m.accelerations(q, qd, Om, Omd)
            tau = m.hub_torque(q, qd, qdd, Om, Omd)
            # consistency with the free model (formulas of the brief)
            Mf = mf.mass_matrix(q)
            Qf0 = mf.generalized_forces(q, qd, Om, 0.0)
            assert_rel_close(m.mass_matrix(q), Mf[1:, 1:], what="M22")
            assert_rel_close(m.generalized_forces(q, qd, Om, Omd), Qf0[1:] - Mf[1:, 0] * Omd,
                             what="Q2 - M21 Omegadot")
            assert_rel_close(tau, Mf[0, 0] * Omd + Mf[0, 1:] @ qdd - Qf0[0], what="hub torque")
        state = np.concatenate([q, qd, [Om]])
        rate = np.concatenate([qd, qdd, [Omd]])
        split = lambda z: (z[:J], z[J:2 * J], z[2 * J])  # noqa: E731
        Tf = lambda z: m.kinetic_energy(*split(z))  # noqa: E731
        Uf = lambda z: m.strain_energy(z[:J])  # noqa: E731
        pf = lambda z: m.hub_momentum(*split(z))  # noqa: E731
        eps = 1e-2 * np.linalg.norm(state) / np.linalg.norm(rate)
        dT, dU, dp = (_directional(f, state, rate, eps) for f in (Tf, Uf, pf))
        scale = abs(dT) + abs(dU) + abs(tau * Om)
        assert abs(dT + dU - tau * Om) <= 1e-8 * scale, (dT, dU, tau * Om)
        assert abs(dp - tau) <= 1e-8 * (abs(dp) + abs(tau) + 1e-300), (dp, tau)


def test_reference_selfcheck_hoc_mass_positive_definite():
    """The hoc mass matrix is a Gram matrix (T >= 0): positive definite even at large deflection."""
    for basis in BASES:
        m = ref(*basis, "hoc", "free", "hub")
        for s in random_states(basis[0] * basis[1], seed=3, n_small=1, n_large=2):
            assert np.all(np.linalg.eigvalsh(m.mass_matrix(s["q"])) > 0)


# ==========================================================================
# generated kernels against the reference
# ==========================================================================
@functools.lru_cache(maxsize=None)
def kernel_model(Nx, Ny, order, motion, pset):
    import runtime  # a failure here is a test failure, not a skip
    from runtime.model.configuration import Configuration
    plate, hub = PARAMSETS[pset]
    return runtime.build_model(Configuration(runtime.Plate(**plate), runtime.Hub(**hub)),
                               Nx=Nx, Ny=Ny, order=order, motion=motion)


KERNEL_CASES = [(b, o, mo, ps) for b in BASES for o in ORDERS for mo in MOTIONS for ps in PARAMSETS]
# the paper's production basis (docs/physics.md section 4), derivation ~25 s for hoc;
# free hub only (the prescribed rows are the free q rows at every smaller basis above)
# one worker takes every 3x4 case, so that each 3x4 reference is derived once (per-process cache)
SLOW_MARKS = (pytest.mark.slow, pytest.mark.xdist_group("kernels_vs_reference_3x4"))
SLOW_CASES = [pytest.param((3, 4), o, "free", "paper", marks=SLOW_MARKS) for o in ORDERS]
kernel_params = pytest.mark.parametrize("basis,order,motion,pset", KERNEL_CASES + SLOW_CASES,
                                        ids=lambda v: _case_id(v))


def _pair(basis, order, motion, pset):
    return kernel_model(*basis, order, motion, pset), ref(*basis, order, motion, pset)


@kernel_params
def test_kernel_mode_count(basis, order, motion, pset):
    k, r = _pair(basis, order, motion, pset)
    assert k.J == r.J == basis[0] * basis[1]


@kernel_params
def test_kernel_mass_matrix(basis, order, motion, pset):
    k, r = _pair(basis, order, motion, pset)
    for s in random_states(r.J, seed=1):
        assert_rel_close(k.mass_matrix(s["q"].copy()), r.mass_matrix(s["q"]), what="M")


@kernel_params
def test_kernel_generalized_forces(basis, order, motion, pset):
    k, r = _pair(basis, order, motion, pset)
    for s in random_states(r.J, seed=2):
        last = s["tau"] if motion == "free" else s["Omegadot"]
        assert_rel_close(k.generalized_forces(s["q"].copy(), s["qd"].copy(), s["Omega"], last),
                         r.generalized_forces(s["q"], s["qd"], s["Omega"], last),
                         what=f"Q ({'tau' if motion == 'free' else 'Omegadot'}={last:.3f})")


@kernel_params
def test_kernel_energies(basis, order, motion, pset):
    k, r = _pair(basis, order, motion, pset)
    for s in random_states(r.J, seed=3):
        assert_rel_close(k.kinetic_energy(s["q"].copy(), s["qd"].copy(), s["Omega"]),
                         r.kinetic_energy(s["q"], s["qd"], s["Omega"]), what="T")
        assert_rel_close(k.strain_energy(s["q"].copy()), r.strain_energy(s["q"]), what="U")


@kernel_params
def test_kernel_hub_momentum(basis, order, motion, pset):
    k, r = _pair(basis, order, motion, pset)
    for s in random_states(r.J, seed=4):
        assert_rel_close(k.hub_momentum(s["q"].copy(), s["qd"].copy(), s["Omega"]),
                         r.hub_momentum(s["q"], s["qd"], s["Omega"]), what="dT/dOmega")


@pytest.mark.parametrize("basis,order,pset",
                         [(b, o, ps) for b in BASES for o in ORDERS for ps in PARAMSETS]
                         + [pytest.param((3, 4), o, "paper", marks=SLOW_MARKS) for o in ORDERS],
                         ids=lambda v: _case_id(v))
def test_kernel_hub_torque(basis, order, pset):
    k, r = _pair(basis, order, "prescribed", pset)
    for s in random_states(r.J, seed=5):
        q, qd, Om, Omd = s["q"], s["qd"], s["Omega"], s["Omegadot"]
        # at an arbitrary qdd and at the qdd of the reference equations of motion
        for qdd in (s["qdd"], r.accelerations(q, qd, Om, Omd)):
            assert_rel_close(k.hub_torque(q.copy(), qd.copy(), qdd.copy(), Om, Omd),
                             r.hub_torque(q, qd, qdd, Om, Omd), what="hub torque")
