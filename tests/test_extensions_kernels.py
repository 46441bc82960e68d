"""Generated kernels of the extended fields against the independent numerical reference.

``reference_extended.py`` evaluates the extended plate and beam from their
physical definitions (numpy Chebyshev modes, Gauss quadrature, ``numpy.cross``
for the spin, finite differences for Lagrange's equations) and shares no code
with derive/ or runtime/.  Every extension term (setting angle, tip body,
damping) of every order is compared, at random states, for both motions: a
sign or factor error in any derived term fails here.

Also here: at beta = 0 the extended structure IS the paper's model except for
the origin of ``v_c`` (centre line instead of the edge y = 0), which only the
quartic ``G^Y`` term sees.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

from derive.effects import FAMILIES, effects_of_order
from reference_extended import ExtendedReference
from runtime.model.configuration import Configuration
from runtime.model.parts import Beam, Damping, Hub, Plate, Tip
from runtime.native.kernels import build_model

PLATE = dict(a=0.8, b=0.45, h=0.003, rho=2700.0, E=69e9, mu=0.33)
BEAM = dict(L=1.3, rhoA=2.1, EI=31.0)
HUB = dict(R=0.3, J_oh=0.7)
TIP = dict(mass=0.37, inertia=2.3e-3)
DAMP = dict(stiffness_proportional=3e-3, mass_proportional=0.4)
ALL = effects_of_order("hoc", FAMILIES)


def _states(J, seed, n=3):
    rng = np.random.default_rng(seed + 17 * J)
    return [dict(q=(0.05 if k < n - 1 else 0.25) * rng.standard_normal(J), qd=0.5 * rng.standard_normal(J),
                 Omega=5.0 * rng.uniform(-1, 1), tau=3.0 * rng.standard_normal(),
                 Omegadot=2.0 * rng.standard_normal()) for k in range(n)]


def _close(actual, expected, rtol, what):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    err = float(np.max(np.abs(actual - expected)))
    assert err <= rtol * scale, f"{what}: error {err:.3e} vs scale {scale:.3e}"


@functools.lru_cache(maxsize=None)
def _pair(kind, Nx, Ny, beta, motion):
    hub = dict(HUB, setting_angle=beta)
    if kind == "plate":
        body = Plate(**PLATE)
        ref = ExtendedReference(Nx, Ny, PLATE, hub, TIP, DAMP)
    else:
        body = Beam(**BEAM)
        ref = ExtendedReference(Nx, 1, BEAM, hub, TIP, DAMP, beam=True)
    model = build_model(Configuration(body, Hub(**hub), Tip(**TIP), Damping(**DAMP)), Nx, Ny, effects=ALL,
                        motion=motion)
    return model, ref


CASES = [("plate", 2, 2, 37.0), ("plate", 2, 3, 37.0), ("plate", 3, 2, -61.0), ("plate", 1, 3, 90.0),
         ("beam", 3, 1, 37.0), ("beam", 4, 1, 90.0)]


@pytest.mark.parametrize("kind,Nx,Ny,beta", CASES)
def test_free_hub_kernels_against_the_reference(kind, Nx, Ny, beta):
    """T, U, R, M(q), Q(q, qd, Omega, tau) and dT/dOmega of the extended kernels
    (all families, hoc) equal the numerical reference."""
    model, ref = _pair(kind, Nx, Ny, beta, "free")
    assert model.structure == f"{kind}_ext"
    for s in _states(model.J, 1):
        q, qd, Om, tau = s["q"], s["qd"], s["Omega"], s["tau"]
        _close(model.kinetic_energy(q, qd, Om), ref.T(q, qd, Om), 1e-12, "T")
        _close(model.strain_energy(q), ref.U(q), 1e-12, "U")
        _close(model.dissipation(qd), ref.Rdiss(qd), 1e-12, "R")
        _close(model.damping_matrix(), ref.C(), 1e-12, "C")
        _close(model.mass_matrix(q), ref.M(q), 1e-12, "M")
        _close(model.hub_momentum(q, qd, Om), ref.hub_momentum(q, qd, Om), 1e-12, "dT/dOmega")
        _close(model.generalized_forces(q, qd, Om, tau), ref.Q(q, qd, Om, tau), 1e-9, "Q")


@pytest.mark.parametrize("kind,Nx,Ny,beta", [CASES[1]])
def test_prescribed_kernels_are_the_free_rows(kind, Nx, Ny, beta):
    """Prescribed Omega(t): M22 and Q2 - M21 Omegadot of the reference; the hub
    torque is the theta row."""
    model, ref = _pair(kind, Nx, Ny, beta, "prescribed")
    for s in _states(model.J, 2):
        q, qd, Om, Omd = s["q"], s["qd"], s["Omega"], s["Omegadot"]
        M, Q0 = ref.M(q), ref.Q(q, qd, Om, 0.0)
        _close(model.mass_matrix(q), M[1:, 1:], 1e-12, "M22")
        _close(model.generalized_forces(q, qd, Om, Omd), Q0[1:] - M[1:, 0] * Omd, 1e-9, "Q2 - M21 Omegadot")
        qdd = np.linalg.solve(M[1:, 1:], Q0[1:] - M[1:, 0] * Omd)
        _close(model.hub_torque(q, qd, qdd, Om, Omd), M[0, 0] * Omd + M[0, 1:] @ qdd - Q0[0], 1e-9,
               "hub torque")


def test_without_extensions_the_paper_structure_is_used():
    m = build_model(Configuration(Plate(**PLATE), Hub(**HUB)), 2, 2, order="hoc")
    assert m.structure == "plate" and m.variant.prefix == "plate_hoc"
    m = build_model(Configuration(Beam(**BEAM), Hub(**HUB), None, Damping()), 3, 1, order="foac")
    assert m.structure == "beam" and m.variant.prefix == "beam_foac"


@pytest.mark.parametrize("motion", ["free"])
def test_extended_structure_at_zero_angle_is_the_paper_model(motion):
    """beta = 0, no tip, no damping: the extended kernels equal the paper's bit for bit
    once G^Y is left out: the only difference is where v_c is measured from
    (centre line vs the edge y = 0), and only the lateral foreshortening's kinetic
    energy v_c_t^2 sees it (at beta = 0 the centrifugal field has no component
    across the width)."""
    p, hub = Plate(**PLATE), Hub(**HUB)
    eff = [e for e in effects_of_order("hoc") if e != "foreshortening_inertia_y"]
    base = build_model(Configuration(p, hub), 2, 3, effects=eff, motion=motion)
    ext = build_model(Configuration(p, hub), 2, 3, effects=eff, motion=motion, extended=True)
    assert (base.structure, ext.structure) == ("plate", "plate_ext")
    for s in _states(6, 3):
        last = s["tau"] if motion == "free" else s["Omegadot"]
        for a, b in zip(base.mass_and_forces(s["q"], s["qd"], s["Omega"], last),
                        ext.mass_and_forces(s["q"], s["qd"], s["Omega"], last)):
            assert np.array_equal(a, b)
        assert base.kinetic_energy(s["q"], s["qd"], s["Omega"]) == ext.kinetic_energy(s["q"], s["qd"], s["Omega"])
