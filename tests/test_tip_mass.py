"""Tip body: a rigid mass (and moment of inertia) at the free edge's midpoint.

Its kinetic energy is the field evaluated at that point (derive/field.py:
``_tip_bodies``): ``m_t/2 |r'(a, b/2)|^2 + I_t/2 |omega + d/dt (w_y, -w_x, 0)|^2``.
Checks:

* the non-rotating beam with a tip mass against the classical frequency
  equation ``1 + cos L cosh L + r L (cos L sinh L - sin L cosh L) = 0``
  (r = tip mass / beam mass), first five roots;
* the rotating beam with tip mass and rotary inertia, at several setting angles
  and hub radii, against a Hermite finite-element model written here (tension
  from the beam's and the tip's centrifugal force, softening cos^2 beta);
* the plate with one mode across the width and a tip mass is that beam;
* energy and angular momentum conserved in free rotation (hoc, set plate).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl
from scipy.optimize import brentq

from derive.effects import EFFECTS
from runtime.model.configuration import Configuration
from runtime.model.linear import linear_model
from runtime.model.parts import Beam, Hub, Plate, Tip, setting_axis
from runtime.scene.scene import load_scene
from runtime.transient.simulate import simulate

SCENES = Path(__file__).resolve().parents[1] / "scenes"


def tip_mass_equation(L, r):
    """Clamped-free Euler-Bernoulli beam with a tip mass r * (beam mass), L = beta_n L."""
    return 1 + np.cos(L) * np.cosh(L) + r * L * (np.cos(L) * np.sinh(L) - np.sin(L) * np.cosh(L))


def tip_mass_roots(r, n=5):
    xs = np.linspace(0.05, 18.0, 18000)
    v = tip_mass_equation(xs, r)
    out = [brentq(tip_mass_equation, xs[i], xs[i + 1], args=(r,), xtol=1e-15)
           for i in range(xs.size - 1) if v[i] * v[i + 1] < 0]
    return np.array(out[:n])


def test_the_frequency_equation_gives_the_cantilever_without_a_tip():
    assert tip_mass_roots(0.0, 4) == pytest.approx([1.8751041, 4.6940911, 7.8547574, 10.9955407], rel=1e-7)


@pytest.mark.parametrize("r", [0.2, 1.0, 5.0])
def test_nonrotating_beam_with_tip_mass_against_the_frequency_equation(r):
    """omega_k = L_k^2 (dimensionless, T* = sqrt(rhoA L^4 / EI)) for the first five
    roots, 12 modes: agreement better than 1e-5 (measured <= 1e-6)."""
    lm = linear_model(Configuration(Beam(L=1.0, rhoA=1.0, EI=1.0), Hub(), Tip(mass=r)), 12, 1)
    w = np.sqrt(sl.eigh(lm.K0, lm.M, eigvals_only=True)[:5])
    lam = tip_mass_roots(r)
    assert np.all(np.abs(w / lam ** 2 - 1) < 1e-5), (w, lam ** 2)
    # a heavier tip lowers every frequency (the tip is a mass, not a stiffness)
    w0 = np.sqrt(sl.eigh(*(lambda m: (m.K0, m.M))(linear_model(Configuration(Beam(1.0, 1.0, 1.0), Hub()), 12, 1)),
                         eigvals_only=True)[:5])
    assert np.all(w < w0)


def hermite_fe_tip(L, rhoA, EI, R, m, I, cb2, ne=60):
    """Clamped-free Hermite-cubic beam with a tip mass m (on the tip's w) and rotary
    inertia I (on the tip's slope): stiffness K, mass M (beam + tip), and per
    Omega^2 the tension stiffness G (N(x) = rhoA [R (L - x) + (L^2 - x^2)/2] + m (R + L))
    and the softening S = cos^2(beta) (beam mass + m at the tip)."""
    h = L / ne
    n = 2 * (ne + 1)
    K, M, G = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    ke = EI / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                 [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    me = rhoA * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                    [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    xg, wg = np.polynomial.legendre.leggauss(6)
    for e in range(ne):
        ge = np.zeros((4, 4))
        for xq, wq in zip(xg, wg):
            s = (xq + 1) / 2
            x = (e + s) * h
            dN = np.array([(6 * s * s - 6 * s) / h, 1 - 4 * s + 3 * s * s, (6 * s - 6 * s * s) / h, 3 * s * s - 2 * s])
            tension = rhoA * (R * (L - x) + (L * L - x * x) / 2) + m * (R + L)
            ge += wq * h / 2 * tension * np.outer(dN, dN)
        i = slice(2 * e, 2 * e + 4)
        K[i, i] += ke
        M[i, i] += me
        G[i, i] += ge
    S = cb2 * M.copy()
    M[-2, -2] += m
    M[-1, -1] += I
    S[-2, -2] += cb2 * m
    return K[2:, 2:], M[2:, 2:], G[2:, 2:], S[2:, 2:]


@pytest.mark.parametrize("beta,R", [(0.0, 0.0), (45.0, 0.5), (90.0, 0.5), (90.0, 0.0)])
def test_rotating_beam_with_tip_body_against_finite_elements(beta, R):
    """First four frequencies of the rotating beam with a tip mass (half the beam's
    mass) and rotary inertia, model (10 modes) against 60 Hermite elements, at
    gamma = 0..10: agreement better than 2e-6."""
    m, I = 0.5, 0.01
    lm = linear_model(Configuration(Beam(L=1.0, rhoA=1.0, EI=1.0), Hub(R=R, setting_angle=beta), Tip(m, I)), 10, 1)
    cb2 = setting_axis(beta)[0] ** 2
    K, M, G, S = hermite_fe_tip(1.0, 1.0, 1.0, R, m, I, cb2)
    for g in (0.0, 2.0, 5.0, 10.0):
        ev = sl.eigh(lm.stiffness(g), lm.M, eigvals_only=True)[:4]
        ref = sl.eigh(K + g * g * (G - S), M, eigvals_only=True)[:4]
        assert np.all(ref > 0)
        assert np.sqrt(ev) == pytest.approx(np.sqrt(ref), rel=2e-6), (beta, R, g)


def test_plate_with_one_mode_across_the_width_is_the_beam_with_a_tip():
    """Ny = 1: the plate is the beam of EI = D b, rhoA = rho h b; the tip at
    (a, b/2) is the beam's tip (mass and rotary inertia), at every setting angle
    without the in-width terms (which need w to vary across the width)."""
    p = Plate(a=1.0, b=0.4, h=0.01, rho=2000.0, E=2e9, mu=0.0)
    beam = Beam(L=1.0, rhoA=p.rho * p.h * p.b, EI=p.D * p.b)
    tip = Tip(mass=0.3, inertia=0.004)
    for beta in (0.0, 60.0):
        hub = Hub(R=0.2, setting_angle=beta)
        eff = [e for e in Configuration(p, hub, tip).resolve("foac").effects
               if EFFECTS[e].family != "setting_angle"]
        lp = linear_model(Configuration(p, hub, tip), 6, 1, effects=eff)
        lb = linear_model(Configuration(beam, hub, tip), 6, 1)
        for A, B in ((lp.M, lb.M), (lp.K0, lb.K0), (lp.K2, lb.K2)):
            assert np.max(np.abs(A - B)) <= 1e-13 * np.max(np.abs(B))


def test_free_rotation_with_a_tip_body_conserves_energy_and_momentum():
    """hoc plate set at 30 degrees with tip mass and inertia: torque pulse, then free:
    T + U and dT/dOmega constant (the runtime checks, rtol 1e-10)."""
    s = load_scene(SCENES / "torque5_hoc.toml")
    s = replace(s, hub=Hub(setting_angle=30.0), tip=Tip(mass=0.4, inertia=2e-3),
                motion=replace(s.motion, Omega0=1.0), time=replace(s.time, t_end=4.0, n_out=801),
                integrator=replace(s.integrator, rtol=1e-10, atol=1e-12))
    s = replace(s, effects=Configuration(s.body, s.hub, s.tip).resolve("hoc").effects)
    assert {"tip_inertia", "tip_rotary_inertia", "tip_foreshortening", "tip_foreshortening_coriolis"} <= set(s.effects)
    r = simulate(s)
    assert r.status == "ok"
    for name in ("power_balance", "energy_drift", "momentum_drift"):
        assert r.checks[name]["passed"], r.checks[name]["message"]
    free = r.t >= 2.0
    assert np.ptp(r.E[free]) / r.E[free][0] < 1e-7
    assert np.ptp(r.H[free]) / np.max(np.abs(r.H)) < 1e-9
    # the tip mass makes the response different from the bare plate's
    bare = simulate(replace(s, tip=None, effects=Configuration(s.body, s.hub).resolve("hoc").effects))
    assert abs(r.peak_tip[0] - bare.peak_tip[0]) > 0.05 * bare.peak_tip[0]
