"""Independent numerical reference for the extended fields (setting angle, tip body, damping).

Shares nothing with ``derive/`` or ``runtime/``: the assumed modes come from
``numpy.polynomial.chebyshev``, the foreshortening from a Gauss quadrature
along each fibre, the inertial velocity from ``numpy.cross`` with the spin
vector ``Omega (0, cos beta, sin beta)`` (``numpy.cos`` of the angle), and the
energies from a tensor Gauss-Legendre quadrature (exact for these polynomial
degrees).  The definitions are the physical ones of docs/physics_extensions.md:

* plate: ``y`` and ``v_c`` measured from the centre line,
  ``r = (R + x + u_c, y + v_c, w)``, ``r' = dr/dt + omega x r``,
  ``T = J_oh Omega^2 / 2 + rho h / 2 int |r'|^2 dA + T_tip``;
* tip body at ``(a, 0)`` (the free edge's midpoint): ``T_tip = m_t/2 |r'(a, 0)|^2
  + I_t/2 |omega + d/dt (w_y, -w_x, 0)|^2`` at that point;
* ``R = c_K D/2 int (w_xx_t^2 + 2 mu w_xx_t w_yy_t + w_yy_t^2 + 2 (1 - mu) w_xy_t^2) dA
  + c_M rho h/2 int w_t^2 dA + c_M m_t/2 w_t^2 + c_M I_t/2 (w_x_t^2 + w_y_t^2)`` (tip values);
* beam: the same without ``y`` (``EI``, ``rhoA``), tip at ``x = L``.

``M`` follows by polarization of the quadratic form ``T(v)``, ``v = (Omega,
qd)``, ``C`` (``R = qd^T C qd / 2``) likewise, and ``Q = (tau, 0..) - Mdot v +
d(T - U)/dq - (0, C qd)`` with central differences exact for these degrees.
"""
from __future__ import annotations

import numpy as np
from numpy.polynomial import chebyshev as npcheb
from numpy.polynomial import legendre as nplegendre


def _directional(f, x, d, eps):
    """d/de f(x + e d) at e = 0, 7-point stencil (exact for degree <= 6)."""
    fm = [f(x + k * eps * d) for k in (-3, -2, -1, 1, 2, 3)]
    return (-fm[0] + 9 * fm[1] - 45 * fm[2] + 45 * fm[3] - 9 * fm[4] + fm[5]) / (60 * eps)


def _X(r0, u, der=0):
    """x basis xi^2 T_r(2 xi - 1) and its derivatives (in xi)."""
    c = npcheb.Chebyshev.basis(r0, domain=[0, 1])
    T0, T1, T2 = c(u), c.deriv(1)(u), c.deriv(2)(u)
    return (u ** 2 * T0, 2 * u * T0 + u ** 2 * T1, 2 * T0 + 4 * u * T1 + u ** 2 * T2)[der]


def _Y(s0, u, der=0):
    c = npcheb.Chebyshev.basis(s0, domain=[0, 1])
    return c.deriv(der)(u) if der else c(u)


class ExtendedReference:
    """Numerical T, U, R, M, C, Q of the extended plate (``beam=False``) or beam.

    plate: dict a, b, h, rho, E, mu (beam: L, rhoA, EI); hub: R, J_oh,
    setting_angle [deg]; tip: mass, inertia (or None); damping:
    stiffness_proportional, mass_proportional (or None)."""

    def __init__(self, Nx, Ny, body: dict, hub: dict, tip=None, damping=None, beam=False, n=16):
        self.beam, self.Nx, self.Ny, self.J = beam, Nx, Ny, Nx * Ny
        if beam:
            self.a, self.b = body["L"], 1.0
            self.rhoh, self.D, self.mu = body["rhoA"], body["EI"], 0.0
        else:
            self.a, self.b = body["a"], body["b"]
            self.rhoh, self.mu = body["rho"] * body["h"], body["mu"]
            self.D = body["E"] * body["h"] ** 3 / (12 * (1 - self.mu ** 2))
        self.R, self.Joh = hub.get("R", 0.0), hub.get("J_oh", 0.0)
        beta = np.radians(hub.get("setting_angle", 0.0))
        self.n_axis = np.array([0.0, np.cos(beta), np.sin(beta)])
        self.mt = tip["mass"] if tip else 0.0
        self.It = tip.get("inertia", 0.0) if tip else 0.0
        self.cK = damping.get("stiffness_proportional", 0.0) if damping else 0.0
        self.cM = damping.get("mass_proportional", 0.0) if damping else 0.0
        g, wg = nplegendre.leggauss(n)
        t, wt = (g + 1) / 2, wg / 2
        self.t, self.wt = t, wt
        xi = t
        zeta = t if not beam else np.array([0.5])
        self.wz = wt if not beam else np.array([1.0])
        self.xi, self.zeta = xi, zeta
        a, b = self.a, self.b
        xs = xi[:, None] * t[None, :]                     # fibre nodes in x: int_0^xi
        zs = 0.5 + (zeta[:, None] - 0.5) * t[None, :]      # fibre nodes in y: int_{1/2}^zeta
        P, PX, PY, PXX, PYY, PXY, FX, FY = ([] for _ in range(8))
        TIP, TIPX, TIPY, TIPFX = [], [], [], []
        for j in range(self.J):
            r0, s0 = divmod(j, Ny)
            Yv = _Y(s0, zeta) if not beam else np.ones(1)
            Yd = _Y(s0, zeta, 1) / b if not beam else np.zeros(1)
            Ydd = _Y(s0, zeta, 2) / b ** 2 if not beam else np.zeros(1)
            P.append(np.outer(_X(r0, xi), Yv))
            PX.append(np.outer(_X(r0, xi, 1) / a, Yv))
            PY.append(np.outer(_X(r0, xi), Yd))
            PXX.append(np.outer(_X(r0, xi, 2) / a ** 2, Yv))
            PYY.append(np.outer(_X(r0, xi), Ydd))
            PXY.append(np.outer(_X(r0, xi, 1) / a, Yd))
            FX.append(_X(r0, xs, 1)[:, :, None] / a * Yv[None, None, :])        # [ixi, it, iz]
            if not beam:
                FY.append(_X(r0, xi)[:, None, None] * (_Y(s0, zs, 1) / b)[None, :, :])  # [ixi, iz, it]
            y_tip = _Y(s0, np.array([0.5]))[0] if not beam else 1.0
            yd_tip = _Y(s0, np.array([0.5]), 1)[0] / b if not beam else 0.0
            TIP.append(_X(r0, np.array([1.0]))[0] * y_tip)
            TIPX.append(_X(r0, np.array([1.0]), 1)[0] / a * y_tip)
            TIPY.append(_X(r0, np.array([1.0]))[0] * yd_tip)
            TIPFX.append(_X(r0, t, 1) / a * y_tip)                             # fibre of the tip, x = a t
        self.P, self.PX, self.PY = map(np.array, (P, PX, PY))
        self.PXX, self.PYY, self.PXY, self.FX = map(np.array, (PXX, PYY, PXY, FX))
        self.FY = np.array(FY) if FY else None
        self.TIP, self.TIPX, self.TIPY, self.TIPFX = map(np.array, (TIP, TIPX, TIPY, TIPFX))

    # -- fields ------------------------------------------------------------
    def _fields(self, q, qd):
        c = lambda A, z: np.tensordot(z, A, axes=1)  # noqa: E731
        a, b = self.a, self.b
        w, wd = c(self.P, q), c(self.P, qd)
        Lx = (a * self.xi)[:, None]
        fx, fxd = c(self.FX, q), c(self.FX, qd)
        u = -0.5 * Lx * np.einsum("t,itk->ik", self.wt, fx ** 2)
        ud = -Lx * np.einsum("t,itk->ik", self.wt, fx * fxd)
        if self.beam:
            v = vd = np.zeros_like(w)
        else:
            Ly = (b * (self.zeta - 0.5))[None, :]
            fy, fyd = c(self.FY, q), c(self.FY, qd)
            v = -0.5 * Ly * np.einsum("t,ikt->ik", self.wt, fy ** 2)
            vd = -Ly * np.einsum("t,ikt->ik", self.wt, fy * fyd)
        return w, wd, u, ud, v, vd

    def _area(self, f):
        return self.a * self.b * np.einsum("i,k,ik->", self.wt, self.wz, f)

    def T(self, q, qd, Om):
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        w, wd, u, ud, v, vd = self._fields(q, qd)
        x = self.a * self.xi[:, None] + 0 * w
        y = (self.b * (self.zeta[None, :] - 0.5) + 0 * w) if not self.beam else 0 * w
        r = np.stack([self.R + x + u, y + v, w], axis=-1)
        rd = np.stack([ud, vd, wd], axis=-1)
        omega = Om * self.n_axis
        vel = rd + np.cross(np.broadcast_to(omega, r.shape), r)
        T = 0.5 * self.Joh * Om ** 2 + 0.5 * self.rhoh * self._area(np.sum(vel ** 2, axis=-1))
        # tip body at the free edge's midpoint (on the centre line: y = v_c = 0)
        wt_, wdt = self.TIP @ q, self.TIP @ qd
        fx, fxd = self.TIPFX.T @ q, self.TIPFX.T @ qd
        ut = -0.5 * self.a * np.sum(self.wt * fx ** 2)
        udt = -self.a * np.sum(self.wt * fx * fxd)
        rt = np.array([self.R + self.a + ut, 0.0, wt_])
        vt = np.array([udt, 0.0, wdt]) + np.cross(omega, rt)
        phid = np.array([self.TIPY @ qd, -(self.TIPX @ qd), 0.0])
        return T + 0.5 * self.mt * vt @ vt + 0.5 * self.It * np.sum((omega + phid) ** 2)

    def U(self, q):
        q = np.asarray(q, float)
        c = lambda A: np.tensordot(q, A, axes=1)  # noqa: E731
        wxx, wyy, wxy = c(self.PXX), c(self.PYY), c(self.PXY)
        mu = self.mu
        return 0.5 * self.D * self._area(wxx ** 2 + 2 * mu * wxx * wyy + wyy ** 2 + 2 * (1 - mu) * wxy ** 2)

    def Rdiss(self, qd):
        qd = np.asarray(qd, float)
        c = lambda A: np.tensordot(qd, A, axes=1)  # noqa: E731
        wxx, wyy, wxy, wd = c(self.PXX), c(self.PYY), c(self.PXY), c(self.P)
        mu = self.mu
        out = 0.5 * self.cK * self.D * self._area(wxx ** 2 + 2 * mu * wxx * wyy + wyy ** 2 + 2 * (1 - mu) * wxy ** 2)
        out += 0.5 * self.cM * self.rhoh * self._area(wd ** 2)
        out += 0.5 * self.cM * self.mt * (self.TIP @ qd) ** 2
        out += 0.5 * self.cM * self.It * ((self.TIPX @ qd) ** 2 + (self.TIPY @ qd) ** 2)
        return out

    # -- matrices and forces ----------------------------------------------
    def _Tv(self, q, v):
        return self.T(q, v[1:], v[0])

    def M(self, q):
        n = self.J + 1
        E = np.eye(n)
        t = [self._Tv(q, E[i]) for i in range(n)]
        out = np.empty((n, n))
        for i in range(n):
            out[i, i] = 2 * t[i]
            for k in range(i):
                out[i, k] = out[k, i] = self._Tv(q, E[i] + E[k]) - t[i] - t[k]
        return out

    def C(self):
        E = np.eye(self.J)
        r = [self.Rdiss(E[i]) for i in range(self.J)]
        out = np.empty((self.J, self.J))
        for i in range(self.J):
            out[i, i] = 2 * r[i]
            for k in range(i):
                out[i, k] = out[k, i] = self.Rdiss(E[i] + E[k]) - r[i] - r[k]
        return out

    def Q(self, q, qd, Om, tau):
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        v = np.concatenate([[Om], qd])
        n = self.J + 1
        E = np.eye(n)
        p = lambda qq: np.array([(self._Tv(qq, v + E[i]) - self._Tv(qq, v - E[i])) / 2  # noqa: E731
                                 for i in range(n)])
        eps = 1e-2 * max(1e-2, float(np.max(np.abs(q))))
        Mdv = _directional(p, q, qd, eps)
        L = lambda qq: self.T(qq, qd, Om) - self.U(qq)  # noqa: E731
        dL = np.array([_directional(L, q, e, eps) for e in np.eye(self.J)])
        return (np.concatenate([[tau], np.zeros(self.J)]) - Mdv + np.concatenate([[0.0], dL])
                - np.concatenate([[0.0], self.C() @ qd]))

    def hub_momentum(self, q, qd, Om):
        return float((self.M(q) @ np.concatenate([[Om], qd]))[0])
