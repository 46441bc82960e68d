"""High-order beam model and the plate-versus-beam comparison (docs/physics.md section 4).

The beam is the second displacement field of the same derivation
(``derive/field.py: beam()``): ``r = (R + x + u_c, 0, w)`` in the rotating
frame, ``u_c = -1/2 int_0^x w_x^2``, strain energy ``EI/2 w_xx^2``, the
plate's x basis.  It deflects IN the plane of rotation (chordwise / lead-lag),
so the spin softening ``Omega^2 w^2`` is present.

Three groups of physics checks:

1. Kane, Ryan & Banerjee (1987) spin-up benchmark: ``zero`` diverges,
   ``foac`` and ``hoc`` stay bounded and agree, the tip lags the rotation by
   about 0.57 m (magnitude justified below).
2. Fang & Zhang (2016) Fig. 5: the ``hoc`` plate against the ``hoc`` beam of
   the same length, mass per length and bending stiffness: the plate's peak is
   slightly smaller (mu = 0.3); with mu = 0 the responses are equal.
3. Modal analysis of the rotating cantilever beam (in-plane frequencies
   against published values and an independent finite-element solution).

Independent reference used below: a Hermite-cubic finite-element solution of
the linearized strong form ``EI w'''' - (N(x) w')' - rhoA Omega^2 w + rhoA
w_tt = rhoA alpha (R + x)`` with the centrifugal tension ``N(x) = rhoA
Omega^2 [R (L - x) + (L^2 - x^2)/2]`` (no code shared with derive/ or runtime/).
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl
from scipy.optimize import brentq

from derive.effects import effects_of_order
from runtime.native import build as build
from runtime.studies.compare import (beam_chordwise_frequencies, beam_scene_for, compare_plate_beam,
                             equivalent_beam)
from runtime.model.coefficients import tip_shape
from runtime.native.kernels import build_model
from runtime.scene.scene import load_scene
from runtime.transient.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"

#: Kernel variants this module uses (structure, order, motion).  A cold build of
#: the hoc variants takes ~10 s each, so they are compiled two at a time.
VARIANTS = (("plate", "hoc", "free"), ("beam", "foac", "prescribed"), ("beam", "zero", "prescribed"),
            ("beam", "hoc", "free"), ("beam", "hoc", "prescribed"))


#: the module fixtures below are built once: these tests share one pytest-xdist worker
pytestmark = pytest.mark.xdist_group("test_beam")


@pytest.fixture(scope="module", autouse=True)
def _kernels():
    """Compile (first use only) this module's kernels on both cores: half in a helper
    process, half here.  The cache's file locks make this safe; if the helper fails,
    the variants are simply built on first use."""
    code = "; ".join(["from runtime.native import build as build", "from derive.effects import effects_of_order"] +
                     [f"build.build({s!r}, effects_of_order({o!r}), {m!r})" for s, o, m in VARIANTS[3:]])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    helper = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for s, o, m in VARIANTS[:3]:
            build.build(s, effects_of_order(o), m)
    finally:
        helper.wait()

#: Euler-Bernoulli cantilever: first root of 1 + cos(b) cosh(b) = 0, squared.
BETA1_SQ = 3.5160152


# ---------------------------------------------------------------------------
# Independent reference: Hermite cubic finite elements of the strong form
# ---------------------------------------------------------------------------


def hermite_fe(L: float, rhoA: float, EI: float, R: float, ne: int = 60):
    """Clamped-free beam: bending stiffness K, mass M, tension stiffness G per
    Omega^2 and the load F per unit angular acceleration (rhoA (R + x)), with
    the root's two DOFs removed; DOF order (w, w') per node, tip w last but one."""
    h = L / ne
    n = 2 * (ne + 1)
    K, M, G, F = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)
    ke = EI / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                 [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    me = rhoA * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                    [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    xg, wg = np.polynomial.legendre.leggauss(6)
    for e in range(ne):
        ge, fe = np.zeros((4, 4)), np.zeros(4)
        for xq, wq in zip(xg, wg):
            s = (xq + 1) / 2
            x = (e + s) * h
            N = np.array([1 - 3 * s * s + 2 * s ** 3, h * (s - 2 * s * s + s ** 3),
                          3 * s * s - 2 * s ** 3, h * (s ** 3 - s * s)])
            dN = np.array([(6 * s * s - 6 * s) / h, 1 - 4 * s + 3 * s * s,
                           (6 * s - 6 * s * s) / h, 3 * s * s - 2 * s])
            tension = rhoA * (R * (L - x) + (L * L - x * x) / 2)
            ge += wq * h / 2 * tension * np.outer(dN, dN)
            fe += wq * h / 2 * rhoA * (R + x) * N
        i = slice(2 * e, 2 * e + 4)
        K[i, i] += ke
        M[i, i] += me
        G[i, i] += ge
        F[i] += fe
    return K[2:, 2:], M[2:, 2:], G[2:, 2:], F[2:]


def fe_chordwise(delta: float, gamma: float, n: int = 3) -> np.ndarray:
    """Dimensionless in-plane frequencies from the FE reference (L = rhoA = EI = 1)."""
    K, M, G, _ = hermite_fe(1.0, 1.0, 1.0, delta)
    return np.sqrt(sl.eigh(K + gamma ** 2 * (G - M), M, eigvals_only=True)[:n])


# ---------------------------------------------------------------------------
# 1. Kane, Ryan & Banerjee (1987) spin-up
# ---------------------------------------------------------------------------

KANE = {"L": 10.0, "E": 70e9, "rho": 3000.0, "A": 4e-4, "I": 2e-7, "Omega_s": 6.0, "T": 15.0}


@pytest.fixture(scope="module")
def kane():
    return {order: simulate(load_scene(SCENES / f"beam_kane_{order}.toml"))
            for order in ("zero", "foac", "hoc")}


def kane_speed(t):
    W, T = KANE["Omega_s"], KANE["T"]
    return W * (t / T - math.sin(2 * math.pi * t / T) / (2 * math.pi)) if t <= T else W


def kane_quasi_static_tip(t: np.ndarray) -> np.ndarray:
    """Tip deflection [m] of the FE reference in quasi-static equilibrium with the
    angular acceleration alpha(t) at the speed Omega(t) (stiffening and softening kept)."""
    K, M, G, F = hermite_fe(KANE["L"], 1.2, 1.4e4, 0.0, ne=40)
    W, T = KANE["Omega_s"], KANE["T"]
    out = []
    for tk in t:
        alpha = W / T * (1 - math.cos(2 * math.pi * tk / T)) if tk <= T else 0.0
        out.append(np.linalg.solve(K + kane_speed(tk) ** 2 * (G - M), alpha * F)[-2])
    return np.array(out)


def test_kane_scenes_are_the_benchmark():
    """The shipped scenes are Kane et al.'s beam (E, rho, A, I) and spin-up profile,
    with Omega_s above the first natural frequency (about 3.8 rad/s)."""
    for order in ("zero", "foac", "hoc"):
        s = load_scene(SCENES / f"beam_kane_{order}.toml")
        b = s.beam
        assert s.plate is None and s.order == order and (s.modes.Nx, s.modes.Ny) == (5, 1)
        assert b.L == KANE["L"] and s.hub.R == 0.0
        assert b.rhoA == pytest.approx(KANE["rho"] * KANE["A"], rel=1e-12)
        assert b.EI == pytest.approx(KANE["E"] * KANE["I"], rel=1e-12)
        assert (s.motion.type, s.motion.Omega_s, s.motion.T) == ("spinup", 6.0, 15.0)
        omega1 = BETA1_SQ * math.sqrt(b.EI / (b.rhoA * b.L ** 4))
        assert omega1 == pytest.approx(3.798, abs=1e-3) and s.motion.Omega_s > omega1


def test_kane_zero_order_diverges_after_omega_passes_the_first_frequency(kane):
    """Zero-order model: spin softening without dynamic stiffening, so the first
    chordwise frequency sqrt(omega1^2 - Omega^2) vanishes when Omega(t) = omega1
    (t = 8.51 s); the deflection then grows without bound (Kane et al. 1987)."""
    r = kane["zero"]
    omega1 = BETA1_SQ * math.sqrt(1.4e4 / (1.2 * 10.0 ** 4))
    t_cross = brentq(lambda t: kane_speed(t) - omega1, 0.0, KANE["T"])
    assert t_cross == pytest.approx(8.51, abs=0.01)
    assert r.status == "diverged", r.message
    assert t_cross < r.t_stop < KANE["T"], (r.t_stop, r.message)
    # far beyond the body length: no bounded response to this load gets there (the
    # static bound is 0.63 m, test_kane_peak_and_steady_deflection)
    assert r.peak_tip[0] > KANE["L"], r.message
    assert r.t.size > 100 and r.t[-1] == pytest.approx(r.t_stop)   # trajectory kept


def test_kane_first_order_and_high_order_stay_bounded_and_agree(kane):
    foac, hoc = kane["foac"], kane["hoc"]
    for r in (foac, hoc):
        assert r.status == "ok", r.message
        assert r.t[-1] == 20.0 and np.all(np.isfinite(r.tip))
        assert all(c["passed"] for c in r.checks.values()), r.warnings
    assert np.max(np.abs(hoc.tip - foac.tip)) < 0.01          # m, vs a 0.57 m peak
    assert hoc.peak_tip[0] == pytest.approx(foac.peak_tip[0], rel=0.01)
    assert hoc.peak_tip[1] == pytest.approx(foac.peak_tip[1], abs=0.1)


def test_kane_tip_lags_behind_the_rotation(kane):
    """Direction: in the rotating frame a material point moves with velocity
    -Omega (R + x) k (paper eq. 7, z component), so lagging behind the rotation
    is w > 0.  The kinetic-energy kernel confirms the sign: a deflection rate
    along +psi (w_t > 0) moves the beam against its rigid motion and lowers T.
    During the spin-up (alpha >= 0 throughout) the tip lags: w > 0."""
    s = load_scene(SCENES / "beam_kane_hoc.toml")
    model = build_model(s.configuration, s.modes.Nx, 1, effects=s.effects, motion="prescribed")
    psi = np.zeros(5)
    psi[0] = 1.0
    q0 = np.zeros(5)
    assert model.kinetic_energy(q0, +0.1 * psi, 3.0) < model.kinetic_energy(q0, -0.1 * psi, 3.0)
    for order in ("foac", "hoc"):
        r = kane[order]
        during = (r.t >= 1.0) & (r.t <= 14.0)
        assert np.all(r.tip[during] > 0.0), order
        assert np.max(r.tip) == pytest.approx(r.peak_tip[0])    # the peak is a lag


def test_kane_peak_and_steady_deflection(kane):
    """Magnitude of the lag.

    Published values: Kane, Ryan & Banerjee 1987 (J. Guidance Control Dyn.
    10(2):139-151, the tip-deflection figures for Omega_s = 6 rad/s, T = 15 s)
    and the many papers reproducing the case (Cai, Hong & Yang 2005; Yoo, Ryan &
    Scott 1995; Chen, Zhang & Hong 2013).  No published NUMBER for the tip
    deflection could be retrieved (searched twice: the paper corpora hold only
    abstracts and first pages; the one open code found with this benchmark,
    github.com/luizpancini/AeroBeams.jl test/examples/spinupRobotArm.jl, checks
    only the hub angle against the analytic profile and its tip against its
    own stored output), so no figure-read number is asserted.
    What is asserted instead, and why:

    * an upper bound in closed form: the static cantilever under the largest
      inertial load of the spin-up, q(x) = rhoA alpha_max x with alpha_max =
      2 Omega_s / T = 0.8 rad/s^2 at t = T/2, deflects 11 q0 L^4 / (120 EI)
      = 0.6286 m at the tip (q0 = rhoA alpha_max L); centrifugal stiffening only
      lowers it, and the slow ramp (T = 15 s against a first period of 1.65 s)
      adds little dynamic overshoot;
    * the quasi-static equilibrium with stiffening and softening from the
      independent FE reference: peak 0.5685 m at t = 6.94 s; the dynamic hoc and
      foac peaks must lie within 3 % of it, before t = T/2 (stiffening grows);
    * after the spin-up (constant Omega, no load) the beam vibrates about w = 0
      with a residual amplitude of a few millimetres.
    """
    rhoA, EI, L = 1.2, 1.4e4, 10.0
    bound = 11 * rhoA * (2 * KANE["Omega_s"] / KANE["T"]) * L ** 5 / (120 * EI)
    assert bound == pytest.approx(0.6286, abs=1e-4)
    t_qs = np.linspace(0.0, KANE["T"], 751)
    qs = kane_quasi_static_tip(t_qs)
    k = int(np.argmax(qs))
    assert qs[k] == pytest.approx(0.5685, abs=5e-4) and t_qs[k] == pytest.approx(6.94, abs=0.05)
    for order in ("foac", "hoc"):
        r = kane[order]
        peak, t_peak = r.peak_tip
        assert peak < bound
        assert peak == pytest.approx(qs[k], rel=0.03), order
        assert 6.0 < t_peak < KANE["T"] / 2, order
        spin = r.t <= KANE["T"]
        assert np.max(np.abs(r.tip[spin] - np.interp(r.t[spin], t_qs, qs))) < 0.02  # m
        after = r.t > KANE["T"]
        assert np.max(np.abs(r.tip[after])) < 0.01 and abs(np.mean(r.tip[after])) < 0.002


# ---------------------------------------------------------------------------
# 2. Plate versus beam (Fang & Zhang 2016, Fig. 5)
# ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def fig5(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig5")
    plate_scene = load_scene(SCENES / "fig5_plate.toml")
    beam_scene = load_scene(SCENES / "fig5_beam.toml")
    cmp = compare_plate_beam(plate_scene, beam_scene, out / "fig5.png")
    p0 = replace(plate_scene, plate=replace(plate_scene.plate, mu=0.0))
    cmp0 = compare_plate_beam(p0, beam_scene, out / "fig5_mu0.png", beam_result=cmp.beam)
    wide = simulate(beam_scene_for(plate_scene, equivalent_beam(plate_scene.plate, "wide")))
    return cmp, cmp0, wide


def test_fig5_scenes_describe_the_same_body():
    """Beam of the plate's length, mass per length rho h b and stiffness E b h^3 / 12,
    same x basis, hub and torque pulse (the docs/physics.md section 4 plate, tau0 = 60 N m)."""
    ps, bs = load_scene(SCENES / "fig5_plate.toml"), load_scene(SCENES / "fig5_beam.toml")
    p, b = ps.plate, bs.beam
    assert (p.a, p.b, p.h, p.rho, p.E, p.mu) == (1.0, 0.5, 0.0025, 3000.0, 70e9, 0.3)
    assert (ps.modes.Nx, ps.modes.Ny, bs.modes.Nx, bs.modes.Ny) == (3, 4, 3, 1)
    assert ps.order == bs.order == "hoc" and ps.hub == bs.hub and ps.hub.J_oh == 0.0
    assert b.L == p.a and b.rhoA == pytest.approx(p.rho * p.h * p.b, rel=1e-15)
    assert b.EI == pytest.approx(p.E * p.b * p.h ** 3 / 12, rel=1e-14)
    assert b.mass == pytest.approx(p.mass, rel=1e-15)
    assert (ps.motion.type, ps.motion.tau0, ps.motion.T, ps.time.t_end) == \
        ("torque_pulse", 60.0, 2.0, 6.0)
    derived = beam_scene_for(ps)
    assert (derived.beam, derived.modes, derived.motion, derived.time, derived.integrator,
            derived.effects) == (bs.beam, bs.modes, bs.motion, bs.time, bs.integrator, bs.effects)
    assert "foreshortening_inertia_y" in ps.effects and "foreshortening_inertia_y" not in bs.effects
    # with mu = 0 the beam's E b h^3 / 12 is the plate's D b
    p0 = replace(p, mu=0.0)
    assert equivalent_beam(p0, "narrow").EI == pytest.approx(equivalent_beam(p0, "wide").EI)


def test_fig5_plate_peak_is_slightly_smaller_than_the_beams(fig5):
    """Fig. 5 (mu = 0.3): plate peak 0.320 m, beam peak 0.349 m (ratio 0.919).
    docs/physics.md section 4 quotes about 0.31 m for the hoc plate."""
    cmp, _, _ = fig5
    assert cmp.plate.status == cmp.beam.status == "ok"
    (pp, _), (pb, _) = cmp.peak_plate, cmp.peak_beam
    assert pp == pytest.approx(0.31, rel=0.05) and pb == pytest.approx(0.349, abs=0.005)
    assert 0.85 < cmp.ratio < 0.97
    # the two histories follow each other (same pulse, same mass): within 0.05 m
    assert cmp.max_difference < 0.06
    assert cmp.png.exists() and cmp.png.stat().st_size > 20_000


def test_fig5_plate_lies_between_the_narrow_and_the_wide_beam(fig5):
    """Why the plate is stiffer: a beam of stiffness E b h^3/12 may curl
    anticlastically, a plate of width b >> h may not; its strip stiffness is
    D b = E b h^3 / (12 (1 - mu^2)), 1.099 times more.  The plate's peak lies
    between the wide-beam (D b) and the narrow-beam (E b h^3/12) peaks, close
    to the wide one: over a 0.5 m wide, 2.5 mm thick plate the anticlastic
    curl is confined to the free edges (tip edge vs midpoint < 1 mm)."""
    cmp, _, wide = fig5
    assert wide.status == "ok"
    assert wide.peak_tip[0] < cmp.peak_plate[0] < cmp.peak_beam[0]
    assert cmp.peak_plate[0] - wide.peak_tip[0] < 0.25 * (cmp.peak_beam[0] - wide.peak_tip[0])
    edge = cmp.plate.q @ tip_shape(3, 4, 1.0, 0.0)
    assert 1e-5 < np.max(np.abs(edge - cmp.plate.tip)) < 1e-3


def test_fig5_with_mu_zero_the_plate_is_the_beam(fig5):
    """mu = 0: the load (hub rotation) is uniform across the width and nothing
    couples the y modes, so the plate deflects as a beam of EI = D b = E b h^3/12:
    the two time histories agree to integration tolerance (rtol 1e-8)."""
    _, cmp0, _ = fig5
    assert cmp0.plate.status == "ok" and cmp0.plate.scene.plate.mu == 0.0
    assert cmp0.max_difference < 1e-7                       # m, against a 0.35 m peak
    assert cmp0.ratio == pytest.approx(1.0, abs=1e-6)
    y_modes = [j for j in range(12) if j % 4 != 0]           # s > 1: depend on y
    assert np.max(np.abs(cmp0.plate.q[:, y_modes])) < 1e-12
    assert np.allclose(cmp0.plate.Omega, cmp0.beam.Omega, rtol=0, atol=1e-6)


# ---------------------------------------------------------------------------
# 3. Modal analysis of the rotating cantilever beam (in the plane of rotation)
# ---------------------------------------------------------------------------

#: Uniform cantilever at rest: (beta_n L)^2, as tabulated in "Flapwise bending
#: vibration analysis of functionally graded rotating double-tapered beams",
#: Int. J. Mech. Mater. Eng. 2015 (doi 10.1186/s40712-015-0040-0), Table 1, row
#: tau_h = tau_b = 0 (comparison values of Ozdemir Ozgumus & Kaya).
STATIONARY = (3.51602, 22.0345, 61.6972)

#: Flapwise frequencies of the rotating uniform cantilever, hub ratio delta = 0,
#: published to 3 decimals: Wright, Smith, Thresher & Wang (1982), "Vibration
#: modes of centrifugally stiffened beams", J. Appl. Mech. 49:197-202, as
#: tabulated in Bir (2009), "Blades and Towers Modal Analysis Code (BModes):
#: verification of blade modal analysis capability", AIAA 2009-1035, Table 3a
#: (analytical column).  Retrieved from the transcription in the pyBmodes test
#: suite (github.com/SMI-Lab-Inha/pybmodes, tests/fem/test_rotating_uniform_blade.py).
#: gamma: (omega_1, omega_2, omega_3), both made dimensionless with sqrt(EI / rhoA L^4).
WRIGHT_BIR_DELTA0 = {
    0: (3.516, 22.035, 61.697), 1: (3.682, 22.181, 61.842), 2: (4.137, 22.615, 62.273),
    3: (4.797, 23.320, 62.985), 4: (5.585, 24.273, 63.967), 5: (6.450, 25.446, 65.205),
    6: (7.360, 26.809, 66.684), 7: (8.300, 28.334, 68.386), 8: (9.257, 29.995, 70.293),
    9: (10.226, 31.771, 72.387), 10: (11.202, 33.640, 74.649), 11: (12.184, 35.589, 77.064),
    12: (13.170, 37.603, 79.615),
}

#: First flapwise frequency to 4 decimals, delta = 0: Hamza-Cherif & Houmat,
#: "Natural frequencies of rotating cantilever flexible beams by using the
#: p-version of the finite element method", 24th ICAS congress, Table 2
#: (transcribed in the test suite of github.com/octave-user/mboct-fem-pkg).
HAMZA_CHERIF_DELTA0 = {2: 4.1373, 4: 5.5850, 6: 7.3603, 8: 9.2568, 10: 11.2023}

#: The same table to 4 decimals as commonly reproduced (e.g. Banerjee 2000, JSV
#: 233:857).  Written down from memory, NOT from a retrieved copy: it is only
#: used after the test below has checked it against the two retrieved
#: publications above (rounding to their printed digits) and the FE solution.
FLAPWISE_DELTA0 = {
    0: (3.5160, 22.0345, 61.6972), 1: (3.6816, 22.1810, 61.8418), 2: (4.1373, 22.6149, 62.2732),
    3: (4.7973, 23.3203, 62.9850), 4: (5.5850, 24.2733, 63.9668), 6: (7.3604, 26.8091, 66.6840),
    8: (9.2568, 29.9954, 70.2930), 10: (11.2023, 33.6404, 74.6493),
    12: (13.1702, 37.6031, 79.6145),
}


def test_the_four_digit_table_agrees_with_the_publications():
    for g, row in FLAPWISE_DELTA0.items():
        assert np.round(row, 3) == pytest.approx(WRIGHT_BIR_DELTA0[g], abs=1.1e-3), g
        if g in HAMZA_CHERIF_DELTA0:
            assert row[0] == pytest.approx(HAMZA_CHERIF_DELTA0[g], abs=1.1e-4), g


def test_stationary_frequencies_match_the_published_cantilever():
    for delta in (0.0, 1.0):
        w = beam_chordwise_frequencies([0.0], delta)[0]
        assert w == pytest.approx(STATIONARY, rel=2e-5)


def test_reference_fe_reproduces_the_published_flapwise_table():
    """Guards the quoted table and the FE: flapwise = chordwise without the
    softening term (K + gamma^2 G)."""
    K, M, G, _ = hermite_fe(1.0, 1.0, 1.0, 0.0)
    for g, ref in FLAPWISE_DELTA0.items():
        w = np.sqrt(sl.eigh(K + g * g * G, M, eigvals_only=True)[:3])
        assert w == pytest.approx(ref, rel=3e-5), g


def test_in_plane_frequencies_hub_ratio_0_against_published_values():
    """The beam deflects in the plane of rotation: its spin term is Cbar - Mbar
    (stiffening minus softening), so omega_chord^2 = omega_flap^2 - gamma^2
    exactly for this inextensible model; the published flapwise table gives
    the chordwise targets (e.g. gamma = 12: 5.4271, 35.637, 78.705).
    (Published CHORDWISE tables, e.g. Hamza-Cherif & Houmat's, are lower: they
    keep axial stretching at a finite slenderness, 70; this model is its
    inextensible limit.)"""
    published = sorted(WRIGHT_BIR_DELTA0)
    w = beam_chordwise_frequencies(published, 0.0)
    for k, g in enumerate(published):
        target = np.sqrt(np.array(WRIGHT_BIR_DELTA0[g]) ** 2 - g * g)
        # one unit of the printed 3rd decimal of omega_flap, carried through the sqrt
        # (not half: the printed 22.035 is itself rounded from 22.0345)
        tol = 1.0e-3 * np.array(WRIGHT_BIR_DELTA0[g]) / target
        assert np.all(np.abs(w[k] - target) <= tol), (g, w[k], target)
    gammas = sorted(FLAPWISE_DELTA0)
    w = beam_chordwise_frequencies(gammas, 0.0)
    for k, g in enumerate(gammas):
        target = np.sqrt(np.array(FLAPWISE_DELTA0[g]) ** 2 - g * g)
        assert w[k] == pytest.approx(target, rel=1e-4), g
        assert np.all(w[k] < np.array(FLAPWISE_DELTA0[g]) + 1e-4)   # softening: below flapwise
    assert w[-1] == pytest.approx((5.4271, 35.637, 78.705), rel=1e-4)


@pytest.mark.parametrize("delta", [0.0, 1.0])
def test_in_plane_frequencies_against_the_independent_fe(delta):
    gammas = [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]
    w = beam_chordwise_frequencies(gammas, delta)
    for k, g in enumerate(gammas):
        assert w[k] == pytest.approx(fe_chordwise(delta, g), rel=5e-5), (delta, g)
    # a hub of radius L stiffens: delta = 1 at gamma = 12 is 15.65 against 5.43
    assert np.all(np.diff(w[:, 0]) > 0)
    if delta == 1.0:
        assert w[-1] == pytest.approx((15.6507, 49.6407, 97.794), rel=1e-4)


def test_the_modal_model_is_converged_in_Nx():
    a, b = beam_chordwise_frequencies([12.0], 1.0, Nx=8)[0], beam_chordwise_frequencies([12.0], 1.0, Nx=10)[0]
    assert a == pytest.approx(b, rel=1e-5)
