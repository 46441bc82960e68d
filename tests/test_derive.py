"""derive/: generated code is reproducible, coefficient arrays are exact,
the derivation has the structure of docs/physics.md section 2."""
from __future__ import annotations

import filecmp
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial import chebyshev as Ch
from numpy.polynomial.legendre import leggauss

from derive import coefficients as C
from derive import kernels as K
from derive.kernels import kernel_from_json

ROOT = Path(__file__).resolve().parent.parent
EQS = json.loads((ROOT / "generated" / "plate_equations.json").read_text())


def test_generated_is_what_make_derive_writes(tmp_path):
    """`make derive` reproduces the committed generated/ exactly (never hand-edited)."""
    subprocess.run([sys.executable, "-m", "derive", str(tmp_path)], check=True, cwd=ROOT,
                   capture_output=True)
    fresh = sorted(p.name for p in tmp_path.iterdir())
    committed = sorted(p.name for p in (ROOT / "generated").iterdir())
    assert fresh == committed
    cmp = filecmp.cmpfiles(tmp_path, ROOT / "generated", fresh, shallow=False)
    assert cmp[1] == [] and cmp[2] == [], f"generated/ differs from `make derive`: {cmp[1] + cmp[2]}"


# --------------------------------------------------------------------------
# Independent numerical evaluation of the kernels (numpy polynomials and
# nested Gauss-Legendre quadrature), to check the exact arrays.

XG, WG = leggauss(24)
XG, WG = (XG + 1) / 2, WG / 2


def _basis_1d(n, clamp):
    """Coefficient vectors (power basis) of xi^clamp T_r(2 xi - 1), r < n."""
    out = []
    for r in range(n):
        c = Ch.cheb2poly([0] * r + [1])                         # T_r(t) in powers of t
        p = np.polynomial.Polynomial(c)(np.polynomial.Polynomial([-1, 2]))
        out.append(p * np.polynomial.Polynomial([0] * clamp + [1]))
    return out


def _kernel_values(k, nx, nz, xi, zeta):
    """Kernel ``k`` at the tensor grid (xi, zeta): array (J.., len(xi), len(zeta))."""
    tag = k[0]
    if tag == "mono":
        return np.multiply.outer(xi ** k[1], zeta ** k[2])
    if tag == "psi":
        X, Y = _basis_1d(nx, 2), _basis_1d(nz, 0)
        return np.array([np.multiply.outer(X[r](xi), Y[s](zeta)) for r in range(nx) for s in range(nz)])
    if tag == "d":
        var, inner = k[1], k[2]
        if inner == ("psi",):
            X, Y = _basis_1d(nx, 2), _basis_1d(nz, 0)
            dX = [p.deriv() if var == "xi" else p for p in X]
            dY = [p.deriv() if var == "zeta" else p for p in Y]
            return np.array([np.multiply.outer(dX[r](xi), dY[s](zeta)) for r in range(nx) for s in range(nz)])
        if inner[0] == "d" and inner[2] == ("psi",):
            X, Y = _basis_1d(nx, 2), _basis_1d(nz, 0)
            vs = [var, inner[1]]
            dX = [p.deriv(vs.count("xi")) for p in X]
            dY = [p.deriv(vs.count("zeta")) for p in Y]
            return np.array([np.multiply.outer(dX[r](xi), dY[s](zeta)) for r in range(nx) for s in range(nz)])
    if tag == "mul":
        a, b = _kernel_values(k[1], nx, nz, xi, zeta), _kernel_values(k[2], nx, nz, xi, zeta)
        ra, rb = K.rank(k[1]), K.rank(k[2])
        return a.reshape(a.shape[:ra] + (1,) * rb + a.shape[ra:]) * b.reshape((1,) * ra + b.shape)
    if tag == "rint":
        var, inner = k[1], k[2]
        out = []
        if var == "xi":
            for x in xi:   # Gauss rule on [0, x]
                v = _kernel_values(inner, nx, nz, x * XG, zeta)
                out.append(np.tensordot(v, x * WG, axes=([-2], [0])))
            return np.moveaxis(np.array(out), 0, -2)
        for z in zeta:
            v = _kernel_values(inner, nx, nz, xi, z * XG)
            out.append(np.tensordot(v, z * WG, axes=([-1], [0])))
        return np.moveaxis(np.array(out), 0, -1)
    raise AssertionError(f"test cannot evaluate kernel {k}")


@pytest.mark.parametrize("nx,nz", [(3, 4), (2, 3)])
@pytest.mark.parametrize("name", sorted(EQS["tensors"]))
def test_coefficient_arrays_against_quadrature(name, nx, nz):
    """Every exact coefficient array equals Gauss-Legendre quadrature to 1e-13."""
    t = EQS["tensors"][name]
    F, G = kernel_from_json(t["F"]), kernel_from_json(t["G"])
    f, g = _kernel_values(F, nx, nz, XG, XG), _kernel_values(G, nx, nz, XG, XG)
    num = np.tensordot(f * np.outer(WG, WG), g, axes=([-2, -1], [-2, -1]))
    exact = C.dense(F, G, nx, nz)
    assert exact.shape == num.shape
    assert np.max(np.abs(exact - num)) <= 1e-13 * np.max(np.abs(num))


@pytest.mark.parametrize("name", [n for n, t in EQS["tensors"].items() if t["storage"] == "factors"])
def test_legendre_factorization_reproduces_dense(name):
    t = EQS["tensors"][name]
    F, G = kernel_from_json(t["F"]), kernel_from_json(t["G"])
    f = C.factors(F, G, 3, 4)
    A = C.dense(F, G, 3, 4)
    weighted = f["F"] * f["norm"].reshape((-1,) + (1,) * (f["F"].ndim - 1))
    rebuilt = np.tensordot(weighted, f["G"], axes=([0], [0]))
    assert np.max(np.abs(rebuilt - A)) <= 1e-14 * np.max(np.abs(A))
    # the separable factors are the dense factor
    r = t["rank_F"]
    sep = np.multiply.outer(f["Fx"], f["Fz"])                      # bx, r.., bz, s..
    order = [0, r + 1] + [a for pair in zip(range(1, r + 1), range(r + 2, 2 * r + 2)) for a in pair]
    assert np.allclose(sep.transpose(order).reshape(f["F"].shape), f["F"], rtol=0, atol=1e-15)


def test_symmetries_are_exact():
    """G^X is symmetric in i<->j, k<->l and under pair swap, entry for entry."""
    HX = kernel_from_json(EQS["tensors"]["HX_HX"]["F"])
    G = C.dense(HX, HX, 3, 4)
    assert np.array_equal(G, G.transpose(1, 0, 2, 3))
    assert np.array_equal(G, G.transpose(0, 1, 3, 2))
    assert np.array_equal(G, G.transpose(2, 3, 0, 1))


# --------------------------------------------------------------------------
# Structure of the derivation


def _tensors(order):
    effects = set(EQS["orders"][order])
    return {r["tensor"] for recs in EQS["records"].values() for r in recs
            if r["effect"] in effects and r["tensor"]}


def test_model_orders_keep_what_spec_section_2_says():
    zero, foac, hoc = (_tensors(o) for o in ("zero", "foac", "hoc"))
    assert zero < foac < hoc
    assert not any("HX" in t or "HY" in t for t in zero)          # u_c = v_c = 0
    assert foac - zero == {"one_HX", "xi_HX"}                      # C_ij: 2 Omega^2 (R+x) u_c only
    assert {"HX_HX", "HY_HY", "psi_HX"} <= hoc - foac              # G^X, G^Y, E
    foac_c = (ROOT / "generated" / "plate_foac.c").read_text()
    assert "HX_HX" not in foac_c and "HY_HY" not in foac_c and "psi_HX" not in foac_c  # no quartic terms


def test_mass_matrix_blocks_are_symmetric_and_paper_shaped():
    recs = EQS["records"]
    by_effect = lambda d: {r["effect"] for r in recs[d]}  # noqa: E731
    assert by_effect("Mmn") == {"deflection_inertia", "foreshortening_inertia_x", "foreshortening_inertia_y"}
    assert by_effect("M0n") == by_effect("Mm0") == {"rigid_elastic_coupling", "foreshortening_coriolis"}
    # eq. 12: M11 = J_oh + J1 + M qq - C qq + 1/4 G^X qqqq
    assert by_effect("M00") == {"hub_inertia", "rigid_body_inertia", "spin_softening",
                                "centrifugal_stiffening", "foreshortening_centrifugal"}
    # no generalized force depends on theta; the strain energy only enters the q rows
    assert "bending_stiffness" not in by_effect("R0")


def test_derivation_does_not_grow_with_modes():
    """The derived equations are in index form: no mode count appears in them."""
    text = json.dumps(EQS["records"])
    assert "J" not in {r["coef"] for recs in EQS["records"].values() for r in recs}
    assert all(len(r["slots"]) <= 4 for recs in EQS["records"].values() for r in recs)
    assert len(text) < 40000
