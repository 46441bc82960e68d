"""Setting angle beta: the spin axis (0, cos beta, sin beta) in plate axes.

beta = 0 is the paper's arrangement (deflection in the plane of rotation:
chordwise); beta = 90 degrees puts the plate in the plane of rotation
(deflection along the spin axis: flapwise).  Everything follows from the same
derivation (docs/physics_extensions.md); what is checked here:

* without the in-width centrifugal term the linear model obeys
  omega_flap^2 = omega_chord^2 + gamma^2 exactly, for every mode;
* Table 1 of the paper at beta = 90 against the flapwise results it lists
  (Ref. [13], Zhao, Tian & Hu 2011, absolute nodal coordinates);
* the in-width term is the propeller-moment stiffening of twist: for modes
  linear across the width it adds exactly Omega^2 M (omega^2 + Omega^2);
* the beam at beta = 90 against the flapwise rotating-beam table of test_beam.py;
* frequencies vary continuously (and monotonically) with beta, even in beta;
* the zero model, divergent in the spin-up at beta = 0, stays bounded at 90;
* the sign of beta: the centrifugal twisting moment turns the plate toward the
  plane of rotation (beta -> 90), and the response of a plate symmetric about
  its centre line stays symmetric.
"""
from __future__ import annotations

from dataclasses import replace
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl

from runtime.model.configuration import Configuration
from runtime.model.linear import linear_model
from runtime.model.parts import Beam, Hub, Plate, setting_axis
from runtime.vibration.modal import modal
from runtime.model.coefficients import tip_shape
from runtime.native.kernels import build_model
from runtime.vibration.pencil import modal_problem
from runtime.vibration.pencil_ext import ExtendedModalProblem
from runtime.scene.scene import load_scene
from runtime.transient.simulate import simulate
from test_beam import FLAPWISE_DELTA0, WRIGHT_BIR_DELTA0

SCENES = Path(__file__).resolve().parents[1] / "scenes"

#: Table 1 of Fang & Zhang 2016, column Ref. [13] (Zhao, Tian & Hu 2011): flapwise
#: frequencies of the square plate, delta = 0, mu = 0.3.
REF13 = {1.0: (3.6391, 8.5711, 21.469, 27.194, 31.068), 2.0: (4.1007, 8.7552, 21.877, 27.284, 31.379)}
#: the same table's chordwise column (the paper's own values, docs/physics.md section 4)
TABLE1 = {1.0: (3.5028, 8.5201, 21.419, 27.213, 31.076), 2.0: (3.5842, 8.5380, 21.767, 27.245, 31.348)}

UNIT = Plate(a=1.0, b=1.0, h=1.0, rho=1.0, E=12.0 * (1 - 0.3 ** 2), mu=0.3)   # T* = 1


def _effects(beta, drop=(), plate=UNIT, order="foac"):
    eff = Configuration(plate, Hub(setting_angle=beta)).resolve(order, extended=True).effects
    return tuple(e for e in eff if e not in drop)


def _pencil(beta, drop=(), Nx=5, Ny=7, sigma=1.0, delta=0.0):
    cb, sb = setting_axis(beta)
    return ExtendedModalProblem(Nx, Ny, sigma, delta, 0.3, effects=_effects(beta, drop),
                                extension={"cb": Fraction(cb), "sb": Fraction(sb)}, setting_angle=beta)


@pytest.mark.parametrize("sigma,delta", [(1.0, 0.0), (2.0, 2.0)])
def test_flap_is_chord_plus_gamma_squared_without_the_in_width_term(sigma, delta):
    """K_flap = K_chord + Omega^2 M when the only spin terms are the centrifugal
    stiffening (beta-independent) and the softening cos(beta)^2 M: every
    eigenvalue shifts by exactly gamma^2."""
    flap = _pencil(90.0, drop=("width_centrifugal_stiffening",), Nx=4, Ny=5, sigma=sigma, delta=delta)
    chord = modal_problem(4, 5, sigma, delta, 0.3)
    # in the M-orthonormal coordinates: A2_flap = A2_chord + I, A0 unchanged
    assert np.max(np.abs(flap.A2 - chord.A2 - np.eye(20))) < 1e-13 * np.max(np.abs(chord.A2))
    assert np.max(np.abs(flap.A0 - chord.A0)) < 1e-13 * np.max(np.abs(chord.A0))
    for g in (0.5, 1.0, 2.0, 5.0, 12.0):
        lf, lc = flap.solve(g, 8).lam, chord.solve(g, 8).lam
        assert np.max(np.abs(lf - (lc + g * g)) / lf) < 1e-12, g
    # and the flapwise model itself (beta = 90, in-width term dropped) is no softening:
    assert "spin_softening" not in _effects(90.0)


def test_table1_at_90_degrees_against_the_flapwise_results_of_ref13():
    """The paper's Table 1 case at beta = 90: within 0.3 % of the flapwise values
    it lists (Ref. [13]) for the model without the in-width term (max 0.16 %), and
    for the bending-like modes 1 and 3 of the full model; the full model's twisting
    modes lie above: mode 2 by Delta omega^2 = gamma^2 (the propeller moment)."""
    bare = _pencil(90.0, drop=("width_centrifugal_stiffening",))
    full = _pencil(90.0)
    for g, ref in REF13.items():
        ref = np.array(ref)
        wb, sf = bare.solve(g, 5).omega, full.solve(g, 5)
        assert np.max(np.abs(wb / ref - 1)) < 3e-3, (g, wb / ref - 1)
        assert np.max(np.abs(wb / ref - 1)) < 1.7e-3
        wf = sf.omega
        assert list(sf.parity) == [1, -1, 1, 1, -1]
        assert np.all(np.abs(wf[[0, 2]] / ref[[0, 2]] - 1) < 3e-3), (g, wf / ref - 1)
        assert (wf[1] ** 2 - wb[1] ** 2) / g ** 2 == pytest.approx(1.0, abs=0.01)
        assert np.all(wf >= wb - 1e-12)                 # the in-width term only stiffens
    # the paper's chordwise column is the beta = 0 end of the same model
    chord = _pencil(0.0)
    for g, ref in TABLE1.items():
        assert chord.solve(g, 5).omega == pytest.approx(ref, abs=6e-4)


def test_in_width_term_adds_omega_squared_to_rigid_twist():
    """Modes linear across the width (w = phi(x) y: a rigid twist of each section)
    shorten by v_c = -phi^2 y / 2, and the centrifugal field across the width
    restores them with exactly rho h Omega^2 int y^2 phi^2: the in-width stiffness
    on those modes equals the mass matrix (the classical omega_t^2 = omega_t0^2 +
    Omega^2 of a thin blade in the plane of rotation)."""
    p = Plate(a=0.9, b=0.4, h=0.002, rho=2800.0, E=70e9, mu=0.3)
    hub = Hub(R=0.3, setting_angle=90.0)
    full = linear_model(Configuration(p, hub), 4, 2, extended=True)
    bare = linear_model(Configuration(p, hub), 4, 2, effects=_effects(90.0, ("width_centrifugal_stiffening",), p),
                        extended=True)
    odd = [j for j in range(8) if j % 2 == 1]                  # s = 1: Y = 2 zeta - 1
    dK = (full.K2 - bare.K2)[np.ix_(odd, odd)]
    assert np.max(np.abs(dK - full.M[np.ix_(odd, odd)])) < 1e-13 * np.max(np.abs(full.M))
    assert np.max(np.abs((full.K2 - bare.K2)[np.ix_(odd, [0, 2, 4, 6])])) == 0.0   # parity kept
    # at a general angle the in-width term scales with sin(beta)^2
    h30 = Hub(R=0.3, setting_angle=30.0)
    f30 = linear_model(Configuration(p, h30), 4, 2, extended=True)
    b30 = linear_model(Configuration(p, h30), 4, 2, effects=_effects(30.0, ("width_centrifugal_stiffening",), p),
                       extended=True)
    assert np.max(np.abs((f30.K2 - b30.K2) - 0.25 * (full.K2 - bare.K2))) < 1e-13 * np.max(np.abs(full.M))


def test_beam_at_90_degrees_is_the_flapwise_rotating_beam():
    """The beam at beta = 90 against the published flapwise table (Wright et al. 1982
    via Bir 2009, 3 decimals) and its 4-decimal transcription (test_beam.py)."""
    lm = linear_model(Configuration(Beam(L=1.0, rhoA=1.0, EI=1.0), Hub(setting_angle=90.0)), 8, 1)
    assert Configuration(Beam(1.0, 1.0, 1.0), Hub(setting_angle=90.0)).structure() == "beam_ext"
    for g, ref in WRIGHT_BIR_DELTA0.items():
        w = np.sqrt(sl.eigh(lm.stiffness(g), lm.M, eigvals_only=True)[:3])
        assert np.all(np.abs(w - np.array(ref)) <= 1.0e-3), (g, w, ref)
    for g, ref in FLAPWISE_DELTA0.items():
        w = np.sqrt(sl.eigh(lm.stiffness(g), lm.M, eigvals_only=True)[:3])
        assert w == pytest.approx(ref, rel=1e-4), g


def test_frequencies_vary_continuously_with_beta():
    """At gamma = 3 over beta = 0..90 in 1 degree steps: the linear model depends on
    cos^2 and sin^2 only, and d K / d(sin^2 beta) = Omega^2 (M + C^Y) is positive
    semi-definite, so every frequency rises monotonically from the chordwise to the
    flapwise value, smoothly (second differences small), and is even in beta."""
    p, g = UNIT, 3.0
    betas = np.arange(0.0, 90.5, 1.0)

    def freqs(beta):
        lm = linear_model(Configuration(p, Hub(setting_angle=float(beta))), 4, 4, extended=True)
        return np.sqrt(sl.eigh(lm.stiffness(g), lm.M, eigvals_only=True)[:8])

    W = np.array([freqs(b) for b in betas])
    assert np.all(np.diff(W, axis=0) >= -1e-12)
    d1 = np.abs(np.diff(W, axis=0))
    assert np.max(d1) < 0.012 * np.max(W)                 # no jump per degree
    assert np.max(np.abs(np.diff(W, 2, axis=0))) < 0.1 * np.max(d1) + 1e-12
    chord = modal_problem(4, 4, 1.0, 0.0, 0.3).solve(g, 8).omega
    assert W[0] == pytest.approx(chord, rel=1e-12)
    # even in beta, and symmetric about 90 degrees: beta -> -beta leaves cos^2 and sin^2
    # unchanged to the bit, 180 - beta to rounding (cos(143 deg) is -cos(37 deg) only to
    # 1 ulp), so the pencils agree to rounding and the frequencies to the solver's accuracy
    # for the lowest modes of this pencil (about 1e-12 relative).
    assert np.array_equal(freqs(-37.0), freqs(37.0))
    lm, lm_mirror = (linear_model(Configuration(p, Hub(setting_angle=b)), 4, 4, extended=True)
                     for b in (37.0, 143.0))
    K, K_mirror = lm.stiffness(g), lm_mirror.stiffness(g)
    assert np.array_equal(lm.M, lm_mirror.M)
    assert np.abs(K_mirror - K).max() <= 8 * np.finfo(float).eps * np.abs(K).max()
    assert freqs(180.0 - 37.0) == pytest.approx(freqs(37.0), rel=1e-11)


def test_zero_model_diverges_at_0_and_stays_bounded_at_90_degrees():
    """The paper's spin-up with a small initial deflection: at beta = 0 the zero
    model loses its stiffness once gamma passes the first frequency (Kane et al.);
    at 90 degrees its spin softening vanishes and the deflection stays a free
    vibration of the initial amplitude."""
    flap = load_scene(SCENES / "spinup_flapwise_zero.toml")
    assert "spin_softening" not in flap.effects and flap.hub.setting_angle == 90.0
    chord = replace(flap, hub=replace(flap.hub, setting_angle=0.0))
    assert "spin_softening" in chord.effects or Configuration(chord.body, chord.hub).structure() == "plate"
    chord = replace(chord, effects=load_scene(SCENES / "spinup_zero.toml").effects)
    rc, rf = simulate(chord), simulate(flap)
    assert rc.status == "diverged" and rc.t_stop < 6.0, rc.message
    assert rf.status == "ok" and rf.t[-1] == 10.0
    a0 = abs(rf.tip[0])
    assert a0 == pytest.approx(0.01) and rf.peak_tip[0] <= 1.0001 * a0
    assert np.min(rf.tip) < -0.99 * a0                       # still oscillating at full amplitude


def test_centrifugal_twist_turns_the_plate_toward_the_plane_of_rotation():
    """Sign of beta (docs/physics_extensions.md): the +y edge (y = +b/2) of a plate
    set at 0 < beta < 90 leads; the centrifugal (propeller) moment twists each
    section toward the plane of rotation, i.e. toward beta = 90: a rotation by
    -phi about x, so the +y edge deflects along -z.  The static twist under
    constant spin (foac: K q = Omega^2 F2) has that sign, is odd in beta and
    vanishes at 0 and 90 degrees."""
    p = Plate(a=1.0, b=0.5, h=0.0025, rho=3000.0, E=70e9, mu=0.3)
    Om = 10.0

    def edges(beta):
        lm = linear_model(Configuration(p, Hub(setting_angle=beta)), 3, 4, extended=True)
        if lm.F2 is None:
            return 0.0, 0.0
        q = np.linalg.solve(lm.stiffness(Om), Om ** 2 * lm.F2)
        return tip_shape(3, 4, 1.0, 1.0) @ q, tip_shape(3, 4, 1.0, 0.0) @ q   # y = +b/2, -b/2

    up, down = edges(45.0)
    assert up < 0 < down and up == pytest.approx(-down, rel=1e-12)
    twist = (down - up) / p.b                                  # rad, toward the plane of rotation
    assert 1e-4 < twist < 0.2
    assert edges(-45.0) == pytest.approx((-up, -down), rel=1e-12)
    assert edges(0.0) == edges(90.0) == (0.0, 0.0)


def test_symmetric_plate_responds_symmetrically():
    """y and v_c measured from the centre line.  At beta = 0 the spin axis lies in the
    plate's plane of symmetry: a symmetric load gives a symmetric response (the
    antisymmetric coordinates stay exactly 0 through the 60 N m torque pulse).
    The paper's v_c from the edge y = 0 breaks this: its G^Y term lets the pulse
    excite the antisymmetric modes (2e-6 m); every stated result is unchanged
    (peak 0.320 m)."""
    base = load_scene(SCENES / "torque60_hoc.toml")
    odd = [j for j in range(12) if j % 4 % 2 == 1]
    config = Configuration(base.body, base.hub)
    ext_model = build_model(config, 3, 4, motion="free", extended=True,
                            effects=config.resolve("hoc", extended=True).effects)
    assert set(ext_model.effects) == set(base.effects)
    r_edge, r_centre = simulate(base), simulate(base, model=ext_model)
    assert np.max(np.abs(r_edge.q[:, odd])) > 1e-6
    # zero up to rounding: the quadrature scheme's Gauss points are mirror images only to
    # rounding, so the antisymmetric parts cancel to ~1e-16 m instead of exactly (edge: 2e-6 m)
    assert np.max(np.abs(r_centre.q[:, odd])) < 1e-13
    assert r_centre.peak_tip[0] == pytest.approx(r_edge.peak_tip[0], abs=1e-5)
    assert round(r_centre.peak_tip[0], 3) == round(r_edge.peak_tip[0], 3) == 0.320
    assert np.max(np.abs(r_centre.tip - r_edge.tip)) < 5e-5


@pytest.mark.parametrize("beta", [30.0, 90.0])
def test_mirror_image_of_a_motion_is_the_motion_at_minus_beta(beta):
    """Reflecting the plate about its centre line (y -> -y) turns the spin vector
    Omega (0, cos beta, sin beta), a pseudovector, into Omega (0, cos beta, -sin beta):
    the mirror image of a motion at beta is the motion at -beta.  From a symmetric
    start under the same torque pulse, the hoc responses at +beta and -beta have the
    same symmetric and opposite antisymmetric coordinates (at beta != 0 the in-plane
    Coriolis and Euler forces act across the width and do excite the antisymmetric
    modes: the response itself is not symmetric)."""
    q0 = tuple(0.02 if j in (0, 2, 4) else 0.0 for j in range(12))
    s = load_scene(SCENES / "torque5_hoc.toml")
    s = replace(s, motion=replace(s.motion, q0=q0, Omega0=1.0), time=replace(s.time, t_end=2.0, n_out=201),
                integrator=replace(s.integrator, rtol=1e-10, atol=1e-12))
    runs = []
    for b in (beta, -beta):
        sb = replace(s, hub=Hub(setting_angle=b))
        runs.append(simulate(replace(sb, effects=Configuration(sb.body, sb.hub).resolve("hoc").effects)))
    odd = [j for j in range(12) if j % 4 % 2 == 1]
    even = [j for j in range(12) if j % 4 % 2 == 0]
    p, m = runs
    assert p.status == m.status == "ok"
    a_odd = np.max(np.abs(p.q[:, odd]))
    assert a_odd > 1e-6                                               # excited...
    assert np.max(np.abs(p.q[:, odd] + m.q[:, odd])) < 1e-6 * a_odd   # ...as mirror images
    assert np.max(np.abs(p.q[:, even] - m.q[:, even])) < 1e-10
    assert np.max(np.abs(p.Omega - m.Omega)) < 1e-10


@pytest.mark.parametrize("beta", [30.0, 90.0])
def test_free_rotation_conserves_energy_and_momentum_at_a_setting_angle(beta):
    """hoc plate set at beta, torque pulse then free hub: the power balance holds and
    T + U and dT/dOmega are constant in the free phase (runtime checks)."""
    s = load_scene(SCENES / "torque5_hoc.toml")
    s = replace(s, hub=Hub(setting_angle=beta), integrator=replace(s.integrator, rtol=1e-10, atol=1e-12),
                motion=replace(s.motion, Omega0=1.0, q0=(0.01,) + (0.0,) * 11), time=replace(s.time, t_end=4.0))
    s = replace(s, effects=Configuration(s.body, s.hub).resolve("hoc").effects)
    r = simulate(s)
    assert r.status == "ok"
    for name in ("power_balance", "energy_drift", "momentum_drift"):
        assert r.checks[name]["passed"], r.checks[name]["message"]
    free = r.t >= 2.0
    assert np.ptp(r.E[free]) / r.E[free][0] < 1e-7
    assert np.ptp(r.H[free]) / np.max(np.abs(r.H)) < 1e-9


def test_modal_scene_at_90_degrees():
    """The shipped scene: the flapwise Table 1 through ``rotplate modes``' path."""
    res = modal(load_scene(SCENES / "table1_flapwise_modal.toml"))
    full = _pencil(90.0)
    for k, g in enumerate((0.0, 1.0, 2.0)):
        assert res.omega_sorted[k] == pytest.approx(full.solve(g, 5).omega, rel=1e-13)
    assert res.omega_sorted[0] == pytest.approx(modal_problem(5, 7).solve(0.0, 5).omega, rel=1e-12)


def test_beam_spin_up_at_a_setting_angle_follows_its_quasi_static_lag():
    """Kane's beam spin-up (foac, docs/beam.md) with the beam set at 60 degrees: the
    in-plane component of the deflection is what the hub's angular acceleration
    drives, so the load is cos(beta) times the chordwise one and the softening
    cos^2(beta) times; the tip follows the quasi-static equilibrium of the
    independent finite-element model with those factors (within 3 % at the peak,
    as at beta = 0 in test_beam.py); less than cos(beta) times the chordwise lag,
    which the larger chordwise softening amplifies (measured 0.41)."""
    from test_beam import KANE, hermite_fe, kane_speed
    beta = 60.0
    cb = setting_axis(beta)[0]
    s = load_scene(SCENES / "beam_kane_foac.toml")
    s = replace(s, hub=Hub(setting_angle=beta))
    s = replace(s, effects=Configuration(s.body, s.hub).resolve("foac").effects)
    r = simulate(s)
    assert r.status == "ok" and all(c["passed"] for c in r.checks.values()), r.warnings
    K, M, G, F = hermite_fe(KANE["L"], 1.2, 1.4e4, 0.0, ne=40)
    W, T = KANE["Omega_s"], KANE["T"]
    t_qs = np.linspace(0.0, T, 301)
    qs = []
    for tk in t_qs:
        alpha = W / T * (1 - np.cos(2 * np.pi * tk / T))
        qs.append(np.linalg.solve(K + kane_speed(tk) ** 2 * (G - cb ** 2 * M), cb * alpha * F)[-2])
    qs = np.array(qs)
    assert r.peak_tip[0] == pytest.approx(np.max(qs), rel=0.03)
    chord = simulate(load_scene(SCENES / "beam_kane_foac.toml"))
    assert 0.35 < r.peak_tip[0] / chord.peak_tip[0] < cb
