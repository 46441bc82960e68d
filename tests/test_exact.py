"""The exact order (derive/exact.py, docs/physics.md section 2.1) against independent evaluations and exact beams.

* the point-wise Lagrange expressions SymPy derives are the inertial
  acceleration of a point in rotating axes (written out independently here);
* the compiled kernels (mass matrix, forces, energies, hub momentum) equal an
  independent NumPy evaluation of the exact kinematics on a fine grid, the
  mass matrix as the Hessian of the kinetic energy in the velocities and the
  forces from Lagrange's equations by finite differences of that energy;
* in the small-deflection limit the exact order equals hoc, the difference
  falling as the square of the amplitude;
* Kane's spin-up beam peaks where a geometrically exact beam does (0.5738 m at
  6.76 s), converged in modes and tolerance; the paper's equivalent beam under
  the 60 N m pulse peaks at 0.283 m (hoc: 0.3136 m);
* energy, momentum and power balance hold to the same bounds as for hoc; a
  plate strip (Ny = 1, mu = 0) is the exact beam.
"""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

import runtime
from derive import exact as E
from derive.field import Omega, Omegadot, R
from runtime.model.configuration import Configuration
from runtime.model.parts import Beam, Hub, Plate

pytestmark = pytest.mark.xdist_group("test_exact")

BEAM = Beam(L=1.0, rhoA=3.75, EI=50.08)          # the paper's plate as a beam: EI = D b
PLATE = Plate(a=1.0, b=0.5, h=0.0025, rho=3000.0, E=70e9, mu=0.3)


# ---------------------------------------------------------------------------
# the derivation


def test_field_equations_are_the_inertial_acceleration_in_rotating_axes():
    """E_F / m = a_F with a = r'' + 2 w x r' + w' x r + w x (w x r), w = Omega j."""
    X, Z, Xd, Zd, Xdd, Zdd = E.X, E.Z, E.Xd, E.Zd, E.Xdd, E.Zdd
    w, wd = sp.Matrix([0, Omega, 0]), sp.Matrix([0, Omegadot, 0])
    r, rd, rdd = sp.Matrix([R + X, 0, Z]), sp.Matrix([Xd, 0, Zd]), sp.Matrix([Xdd, 0, Zdd])
    acc = rdd + 2 * w.cross(rd) + wd.cross(r) + w.cross(w.cross(r))
    total = {f: 0 for f in E.FIELDS}
    fdd = {"X": Xdd, "Z": Zdd}
    for ex in E.derive_exact()["effects"].values():
        for f in E.FIELDS:
            # Rq carries Mq Fdd0 (the part of Fdd without qdd): with Fdd itself
            # as the unknown, that part is already in Mq Fdd.
            rest = ex["Rq"][f].subs({E.Xdd0: 0, E.Zdd0: 0})
            total[f] += sum(ex["Mq"][f][g] * fdd[g] for g in E.FIELDS) + ex["Mq0"][f] * Omegadot + rest
    assert sp.simplify(total["X"] / E.m - acc[0]) == 0
    assert sp.simplify(total["Z"] / E.m - acc[2]) == 0


def test_field_integrands_are_the_chain_rule_of_the_tangent():
    ig = E.field_integrands()
    phi, phid = E.phi, E.phid
    assert sp.simplify(ig["X"]["Fd"] + sp.sin(phi) * phid) == 0
    assert sp.simplify(ig["Z"]["Fdd0"] + sp.sin(phi) * phid ** 2) == 0
    assert sp.simplify(ig["X"]["dF"] + sp.sin(phi)) == 0


# ---------------------------------------------------------------------------
# an independent evaluation of the exact kinematics


class ExactReference:
    """The exact beam/plate in NumPy, from the energies alone.

    The position fields are cumulative integrals on a fine uniform grid along the
    span (trapezoid, Richardson-extrapolated); across the width a 16-point Gauss
    rule (converged, unlike the kernel's, whose own width quadrature error this
    test bounds).  ``T`` adds the plate's lateral foreshortening inertia
    ``rho h/2 v_c_t^2``, ``v_c = -1/2 int_0^y w_eta^2`` with the linear
    deflection ``w = sum psi_j q_j`` (the hoc term the exact plate keeps).  ``T``
    is quadratic in ``v = (Omega, qd)``, so ``M`` follows exactly from
    polarization; ``Q`` from Lagrange's equations by central differences in ``q``.
    """

    def __init__(self, config: Configuration, Nx: int, Ny: int, n: int = 4001, n_width: int = 16):
        from derive import basis as B
        body, hub = config.body, config.hub
        self.hub = hub
        self.a = body.length
        self.plate = isinstance(body, Plate)
        self.m = body.rho * body.h if self.plate else body.rhoA
        basis = B.ClampedChebyshevBasis()
        self.xi = np.linspace(0.0, 1.0, n)
        zq, wz = np.polynomial.legendre.leggauss(n_width)
        self.zeta, self.wz = ((zq + 1) / 2, wz / 2) if self.plate else (np.array([0.5]), np.array([1.0]))
        xs, ys = basis.x_functions(Nx), basis.y_functions(Ny)
        X1 = np.stack([B.evaluate(B.deriv(p), self.xi) for p in xs]) / self.a
        Y = np.stack([B.evaluate(p, self.zeta) for p in ys])
        self.chi = np.einsum("rg,sh->rsgh", X1, Y).reshape(Nx * Ny, self.xi.size, self.zeta.size)
        self.width = body.b if self.plate else 1.0
        if self.plate:
            # w_y of the linear deflection on a fine uniform (x, y) grid, for v_c
            self.xc = np.linspace(0.0, 1.0, 401)
            self.zc = np.linspace(0.0, 1.0, 401)
            X0 = np.stack([B.evaluate(p, self.xc) for p in xs])
            Y1 = np.stack([B.evaluate(B.deriv(p), self.zc) for p in ys]) / body.b
            self.psi_y = np.einsum("rg,sh->rsgh", X0, Y1).reshape(Nx * Ny, self.xc.size, self.zc.size)
        self.kb = runtime.linear_model(Configuration(body, hub), Nx, Ny, order="zero").K0   # bending (exact curvature)

    @staticmethod
    def _cumint(f, length):
        """int_0^x f dx along axis 0 on [0, length] (trapezoid, Richardson from h and 2h),
        at every second grid point."""
        h = length / (f.shape[0] - 1)
        zero = np.zeros((1,) + f.shape[1:])
        fine = np.concatenate([zero, np.cumsum((f[1:] + f[:-1]) / 2 * h, axis=0)])
        coarse = np.concatenate([zero, np.cumsum((f[2::2] + f[:-2:2]) / 2 * 2 * h, axis=0)])
        return fine[::2] + (fine[::2] - coarse) / 3.0

    @staticmethod
    def _integral(f, length):
        """int_0^length f dx along axis 0 (Simpson)."""
        h = length / (f.shape[0] - 1)
        return h / 3 * (f[0] + 4 * f[1:-1:2].sum(axis=0) + 2 * f[2:-1:2].sum(axis=0) + f[-1])

    def kinetic(self, q, qd, Omega_):
        phi = np.tensordot(q, self.chi, 1)
        phid = np.tensordot(qd, self.chi, 1)
        X = self._cumint(np.cos(phi), self.a)
        Z = self._cumint(np.sin(phi), self.a)
        Xd = self._cumint(-np.sin(phi) * phid, self.a)
        Zd = self._cumint(np.cos(phi) * phid, self.a)
        vx, vz = Xd + Omega_ * Z, Zd - Omega_ * (self.hub.R + X)
        dens = 0.5 * self.m * (vx ** 2 + vz ** 2)
        T = 0.5 * self.hub.J_oh * Omega_ ** 2 + self.width * float(self._integral(dens, self.a) @ self.wz)
        if self.plate:
            wy, wyd = np.tensordot(q, self.psi_y, 1), np.tensordot(qd, self.psi_y, 1)
            b = self.width
            v_c_t = -self._cumint((wy * wyd).T, b)                       # (y, x) at every second y
            dens_c = 0.5 * self.m * v_c_t ** 2
            T += float(self._integral(self._integral(dens_c, b), self.a))
        return T

    def strain(self, q):
        return 0.5 * float(q @ self.kb @ q)

    def mass(self, q):
        """``M(q)`` (J+1)^2 by polarization of the quadratic form ``T(q, v)``."""
        J = q.size
        T = [self.kinetic(q, e[1:], e[0]) for e in np.eye(J + 1)]
        M = np.empty((J + 1, J + 1))
        for i in range(J + 1):
            M[i, i] = 2 * T[i]
            for k in range(i):
                e = np.zeros(J + 1)
                e[i] = e[k] = 1.0
                M[i, k] = M[k, i] = self.kinetic(q, e[1:], e[0]) - T[i] - T[k]
        return M

    def mass_and_forces(self, q, qd, Omega_, tau, h=1e-5):
        """Free hub: M (J+1)^2 and Q (J+1) of ``M vdot = Q``,
        ``Q = tau e_0 - (dM/dt) v + dT/dq - K q``."""
        J = q.size
        v = np.concatenate([[Omega_], qd])
        M = self.mass(q)
        dMv = np.zeros(J + 1)
        dTdq = np.empty(J)
        for k in range(J):
            e = np.zeros(J)
            e[k] = h
            dM = (self.mass(q + e) - self.mass(q - e)) / (2 * h)
            dMv += dM @ v * qd[k]
            dTdq[k] = 0.5 * v @ dM @ v
        Q = -dMv
        Q[1:] += dTdq - self.kb @ q
        Q[0] += tau
        return M, Q


@pytest.mark.parametrize("body,Nx,Ny", [(BEAM, 4, 1), (PLATE, 3, 2)])
def test_kernels_equal_an_independent_evaluation_of_the_exact_lagrangian(body, Nx, Ny):
    config = Configuration(body, Hub(R=0.3, J_oh=0.2))
    model = runtime.build_model(config, Nx, Ny, order="exact")
    ref = ExactReference(config, Nx, Ny)
    rng = np.random.default_rng(7)
    J = Nx * Ny
    q, qd = 0.05 * rng.normal(size=J), 0.3 * rng.normal(size=J)     # slopes of ~0.3 rad
    Om, tau = 2.5, 1.5
    M, Q = model.mass_and_forces(q, qd, Om, tau)
    Mr, Qr = ref.mass_and_forces(q, qd, Om, tau)
    assert np.max(np.abs(M - Mr)) <= 1e-7 * np.max(np.abs(Mr))
    # the stiffness and the torque are the same numbers on both sides: compare the
    # inertial forces against their own size (measured: 2e-8 beam, 3e-8 plate)
    inertial = Qr - np.concatenate([[tau], -ref.kb @ q])
    assert np.max(np.abs(Q - Qr)) <= 1e-6 * np.max(np.abs(inertial))
    assert model.kinetic_energy(q, qd, Om) == pytest.approx(ref.kinetic(q, qd, Om), rel=1e-9)
    assert model.strain_energy(q) == pytest.approx(ref.strain(q), rel=1e-12)
    # hub momentum dT/dOmega
    h = 1e-6
    H = (ref.kinetic(q, qd, Om + h) - ref.kinetic(q, qd, Om - h)) / (2 * h)
    assert model.hub_momentum(q, qd, Om) == pytest.approx(H, rel=1e-8)


def test_small_deflection_limit_is_hoc_to_the_square_of_the_amplitude():
    config = Configuration(PLATE, Hub(R=0.2, J_oh=0.1))
    ex = runtime.build_model(config, 3, 3, order="exact")
    ho = runtime.build_model(config, 3, 3, order="hoc")
    rng = np.random.default_rng(3)
    q0, qd0 = rng.normal(size=9), rng.normal(size=9)
    diffs = []
    for s in (1e-3, 1e-2):
        M1, Q1 = ex.mass_and_forces(s * q0, s * qd0, 4.0, 2.0)
        M2, Q2 = ho.mass_and_forces(s * q0, s * qd0, 4.0, 2.0)
        diffs.append(np.max(np.abs(M1 - M2)) / np.max(np.abs(M2)))
    assert diffs[0] < 1e-4 and 60 < diffs[1] / diffs[0] < 160          # ~ amplitude^2
    M1, Q1 = ex.mass_and_forces(np.zeros(9), np.zeros(9), 4.0, 2.0)
    M2, Q2 = ho.mass_and_forces(np.zeros(9), np.zeros(9), 4.0, 2.0)
    assert np.max(np.abs(M1 - M2)) < 1e-13 * np.max(np.abs(M2)) and np.max(np.abs(Q1 - Q2)) < 1e-13


# ---------------------------------------------------------------------------
# exact beams


def _kane(changes=None):
    scene = runtime.load_scene(example="beam_kane_hoc")
    ch = {"model.order": "exact", "integrator.rtol": 1e-10, "integrator.atol": 1e-12,
          "output.plots": False, "output.csv": False}
    ch.update(changes or {})
    return runtime.simulate(scene.replace(ch))


def test_kane_spin_up_peaks_where_a_geometrically_exact_beam_does():
    """Kane, Ryan & Banerjee 1987, Omega_s = 6 rad/s: a geometrically exact ANCF beam
    (exudyn 1.13.6, 32 cable elements, generalized-alpha, extrapolated to h -> 0 and
    EA -> infinity) lags by 0.573751 m at t = 6.7616 s; its raw value 0.573759 m.
    hoc overshoots by 0.37 %."""
    res = _kane()
    peak, t_peak = res.peak_tip
    assert res.status == "ok"
    assert peak == pytest.approx(0.573751, rel=2e-5) and t_peak == pytest.approx(6.7616, abs=2e-3)
    # converged in modes and tolerance
    assert _kane({"modes.Nx": 7}).peak_tip[0] == pytest.approx(peak, rel=2e-5)
    assert _kane({"integrator.rtol": 1e-8, "integrator.atol": 1e-10}).peak_tip[0] == pytest.approx(peak, rel=1e-5)
    assert res.checks["power_balance"]["passed"] and res.checks["model_error"]["value"] == 0.0


def _pulse(tau0, order="exact", changes=None):
    """The paper's equivalent beam under the torque pulse, to the first lobes of the
    response and half a second of the free hub after the pulse (the peaks of 5 to
    60 N m are before 1.6 s), sampled every 0.5 ms so
    that the sampled peak is the peak to 1e-6."""
    scene = runtime.load_scene(example="fig5_beam")
    ch = {"model.order": order, "beam.EI": 50.08, "motion.tau0": tau0, "modes.Nx": 6,
          "time.t_end": 2.5, "time.n_out": 5001,
          "integrator.rtol": 1e-10, "integrator.atol": 1e-12, "output.plots": False, "output.csv": False}
    ch.update(changes or {})
    return runtime.simulate(scene.replace(ch))


def test_large_deflection_pulse_of_the_papers_equivalent_beam():
    """60 N m: the ANCF beam (as above) peaks at 0.282771 m; with the massless hub the
    root jitters with the beam's pinned-free modes and the peak is good to about 1e-4
    in either code.  hoc overshoots it by about 11 %."""
    ex, ho = _pulse(60.0), _pulse(60.0, "hoc")
    assert ex.status == "ok" and ex.peak_tip[0] == pytest.approx(0.282771, rel=2e-4)     # measured 4e-5
    assert ho.peak_tip[0] / ex.peak_tip[0] - 1 == pytest.approx(0.109, abs=0.01)
    for c in ("power_balance", "energy_drift", "momentum_drift"):
        assert ex.checks[c]["value"] < 1e-8, (c, ex.checks[c])
    # hoc's run says how far it is from the truth, and which order is right there
    assert not ho.checks["model_error"]["passed"] and "order exact" in ho.checks["model_error"]["message"]


def test_heavy_hub_pulse_converges_to_the_ancf_beam():
    """J_oh = 0.1 kg m^2, 60 N m: the hub is no longer massless and both exact codes
    converge: the ANCF beam peaks at 0.279009 m (0.279014 before extrapolation), an
    independent inextensible-beam code with 10 modes at 0.279013 m, at 0.4337 s.
    hoc is 9.1 % above it (foac 2.8 %)."""
    ex = _pulse(60.0, changes={"hub.J_oh": 0.1})
    ho = _pulse(60.0, "hoc", changes={"hub.J_oh": 0.1})
    assert ex.peak_tip[0] == pytest.approx(0.279013, rel=2e-5)                          # measured 3e-6
    assert ex.peak_tip[1] == pytest.approx(0.4337, abs=2e-3)
    assert ho.peak_tip[0] / ex.peak_tip[0] - 1 == pytest.approx(0.0914, abs=0.003)


def test_small_pulse_exact_and_hoc_agree():
    """5 N m (tip/L 0.028): hoc is within 0.1 % of the exact beam, and its run does not warn."""
    ex, ho = _pulse(5.0), _pulse(5.0, "hoc")
    assert abs(ho.peak_tip[0] / ex.peak_tip[0] - 1) < 1e-3
    assert ho.checks["model_error"]["passed"]


def test_a_plate_strip_is_the_exact_beam():
    """Ny = 1 and mu = 0: D b = EI, rho h b = rhoA, the plate's exact equations are the beam's."""
    plate = Plate(a=1.0, b=0.5, h=0.0025, rho=3000.0, E=70e9, mu=0.0)
    beam = Beam(L=1.0, rhoA=plate.rho * plate.h * plate.b, EI=plate.D * plate.b)
    hub = Hub(R=0.1, J_oh=0.05)
    mp = runtime.build_model(Configuration(plate, hub), 4, 1, order="exact")
    mb = runtime.build_model(Configuration(beam, hub), 4, 1, order="exact")
    q, qd = np.array([0.1, -0.03, 0.01, 0.002]), np.array([0.5, 0.1, -0.2, 0.05])
    (Mp, Qp), (Mb, Qb) = mp.mass_and_forces(q, qd, 3.0, 1.0), mb.mass_and_forces(q, qd, 3.0, 1.0)
    assert np.max(np.abs(Mp - Mb)) < 1e-13 * np.max(np.abs(Mb)) and np.max(np.abs(Qp - Qb)) < 1e-12 * np.max(np.abs(Qb))
    assert mp.tip_deflection(q) == pytest.approx(mb.tip_deflection(q), rel=1e-14)


def test_implicit_methods_run_the_exact_order():
    """radau with the exact order's finite-difference Jacobian gives the explicit run's peak."""
    short = {"modes.Nx": 3, "time.t_end": 0.6, "time.n_out": 601, "hub.J_oh": 0.1}
    r = _pulse(20.0, changes=dict(short, **{"integrator.method": "radau", "integrator.rtol": 1e-8,
                                            "integrator.atol": 1e-10}))
    e = _pulse(20.0, changes=short)
    assert r.status == "ok" and r.peak_tip[0] == pytest.approx(e.peak_tip[0], rel=1e-5)


def test_prescribed_motion_hub_torque_balances_the_work():
    res = _kane({"modes.Nx": 4, "time.t_end": 8.0, "time.n_out": 801})
    assert res.checks["power_balance"]["passed"] and res.checks["power_balance"]["value"] < 1e-7
    assert np.all(np.isfinite(res.tau))


def test_the_quoted_model_error_law_is_the_measured_one():
    """MODEL_ERROR_LAW is docs/figures/model_error/law.json (written by
    docs/scripts/model_error_law.py), rounded outwards: the median c to 5 %, the
    range and the floor containing the measured ones."""
    import json
    from pathlib import Path
    from runtime.transient.checks import MODEL_ERROR_LAW
    law = json.loads((Path(__file__).resolve().parents[1] / "docs/figures/model_error/law.json").read_text())["law"]
    for order, quoted in MODEL_ERROR_LAW.items():
        m = law[order]["peak_error"]
        assert quoted.variable == {"peak_over_L": "deflection", "spin_ratio": "spin"}[m["variable"]]
        assert quoted.c == pytest.approx(m["median"], rel=0.05)
        assert quoted.lo <= m["min"] and m["max"] <= quoted.hi <= 1.1 * m["max"]
        assert m["floor"] <= quoted.floor <= 1.1 * m["floor"] + 1e-4
