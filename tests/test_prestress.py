"""The plane-stress centrifugal prestress (runtime.model.prestress): docs/physics.md.

The paper stiffens each spanwise fibre by the tension of that fibre alone
(``N_x = rho h Omega^2 int_x^a (R + s) ds``, ``N_y = N_xy = 0``).  The consistent
field solves the plate's plane-stress problem under the centrifugal load; these
tests check it against exact properties of that problem (equilibrium of every
cut, the mu = 0 solution, the clamp condition) and its effect on Table 1.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import runtime  # noqa: F401  (pins BLAS threads)
from runtime.model import prestress as P
from runtime.model.configuration import Configuration
from runtime.model.linear import linear_model
from runtime.scene.scene import load_scene
from runtime.vibration.modal import modal, modal_problem

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.xdist_group("test_prestress")


@pytest.mark.parametrize("sigma,delta", [(2.0, 0.0), (1.0, 0.5), (0.5, 2.0)])
def test_every_spanwise_cut_carries_the_centrifugal_load_outboard_of_it(sigma, delta):
    """Equilibrium of the part xi' > xi: int_0^1 Nbar_x(xi, zeta) dzeta =
    int_xi^1 (delta + s) ds exactly, for any mu (the field redistributes N_x
    across the width but cannot change its resultant)."""
    f = P.membrane_field(sigma, delta, 0.3)
    zq, wz = P.gauss01(40)
    xi = np.array([0.05, 0.3, 0.6, 0.9])
    Nx, _, Nxy = f.grid(xi, zq)
    np.testing.assert_allclose(Nx @ wz, P.fibrewise_field(xi, delta), rtol=2e-5, atol=1e-7)
    # the cut carries no net shear (N_y, N_xy vanish on the free long edges)
    np.testing.assert_allclose(Nxy @ wz, 0.0, atol=1e-6)


def test_free_edges_are_free_and_the_clamp_holds_the_lateral_strain():
    f = P.membrane_field(2.0, 0.0, 0.3)
    xi = np.linspace(0.1, 0.9, 9)
    for edge in (0.0, 1.0):
        assert np.max(np.abs(f.Ny(xi, edge))) < 2e-3
        assert np.max(np.abs(f.Nxy(xi, edge))) < 2e-3
    # at the clamp v = 0 along the edge, so eps_y = 0 and N_y = mu N_x there
    zeta = np.linspace(0.2, 0.8, 7)
    np.testing.assert_allclose(f.Ny(0.0, zeta), 0.3 * f.Nx(0.0, zeta), rtol=1e-8, atol=1e-10)
    # the tip is free of N_x
    assert np.max(np.abs(f.Nx(1.0, zeta))) < 2e-3


def test_without_poisson_coupling_the_field_is_the_papers():
    """mu = 0: the fibre-wise field is compatible, so it is the plane-stress solution
    (a cubic u, v = 0, inside every Ritz space); the stiffness matrices agree."""
    f = P.membrane_field(2.0, 0.5, 0.0)
    xi, zeta = np.linspace(0, 1, 11), np.linspace(0, 1, 7)
    Nx, Ny, Nxy = f.grid(xi, zeta)
    np.testing.assert_allclose(Nx, P.fibrewise_field(xi, 0.5)[:, None] * np.ones(zeta.size), atol=1e-9)
    assert np.max(np.abs(Ny)) < 1e-9 and np.max(np.abs(Nxy)) < 1e-9
    C = P.geometric_stiffness(4, 5, 2.0, 0.5, 0.0)
    np.testing.assert_allclose(C, P.fibrewise_stiffness(4, 5, 0.5), atol=1e-9 * np.abs(C).max())


def test_fibre_formula_reproduces_the_derived_centrifugal_stiffening():
    """The same contraction with the fibre-wise field gives the derived records'
    geometric stiffness: K2 + M = rho h a b Cbar (a check of the basis numbering and
    of the SI factor that geometric_stiffness_si uses)."""
    scene = load_scene(example="table1_modal")
    body = scene.body
    config = scene.configuration
    lm = linear_model(config, 4, 5, order="foac")
    a, b = body.a, body.b
    C = body.rho * body.h * a * b * P.fibrewise_stiffness(4, 5, config.hub.R / a)
    np.testing.assert_allclose(lm.K2 + lm.M, C, atol=1e-12 * np.abs(C).max())


def test_table1_gamma2_mode2_moves_by_a_tenth_of_a_percent():
    """The consistent field lowers Table 1's antisymmetric mode 2 at gamma = 2 from
    8.53797 to 8.52894 (converged field: 3e-10 relative); mode 1 hardly moves."""
    scene = load_scene(example="table1_modal")
    fibre = modal(scene)
    cons = modal(scene.replace({"modal.prestress": "plane_stress"}))
    i = int(np.flatnonzero(fibre.gamma == 2.0)[0])
    assert fibre.omega_sorted[i][1] == pytest.approx(8.53797, abs=5e-6)
    assert cons.omega_sorted[i][1] == pytest.approx(8.52894, abs=5e-6)
    assert abs(cons.omega_sorted[i][0] / fibre.omega_sorted[i][0] - 1) < 5e-4
    # at rest the prestress does nothing
    j = int(np.flatnonzero(fibre.gamma == 0.0)[0])
    np.testing.assert_allclose(cons.omega_sorted[j], fibre.omega_sorted[j], rtol=1e-12)
    assert "prestress" in cons.problem.__repr__()


def test_square_plate_at_gamma6_softens_its_torsion_mode_by_09_percent():
    p_f = modal_problem(5, 7, 1.0, 0.0, 0.3)
    p_c = modal_problem(5, 7, 1.0, 0.0, 0.3, prestress="plane_stress")
    w_f, w_c = np.sqrt(p_f.solve(6.0).lam[:5]), np.sqrt(p_c.solve(6.0).lam[:5])
    change = w_c / w_f - 1
    assert change[1] == pytest.approx(-0.00895, abs=5e-5)
    assert abs(change[0]) < 5e-4


def test_unknown_prestress_is_refused_by_name():
    with pytest.raises(ValueError, match="prestress"):
        modal_problem(3, 3, 1.0, 0.0, 0.3, prestress="membrane")
