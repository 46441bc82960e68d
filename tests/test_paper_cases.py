"""The paper's time-domain cases (docs/physics.md section 4, items 1-3), from the shipped scenes.

"About" a figure means within 10 % of it: the paper reads them off plots.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

import runtime
from runtime.transient.simulate import simulate

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def _run(name, **integrator):
    scene = runtime.load_scene(SCENES / f"{name}.toml")
    if integrator:
        scene = dataclasses.replace(scene, integrator=dataclasses.replace(scene.integrator, **integrator))
    return simulate(scene)


#: the module fixtures below are built once: these tests share one pytest-xdist worker
pytestmark = pytest.mark.xdist_group("test_paper_cases")


@pytest.fixture(scope="module")
def spinup():
    return {o: _run(f"spinup_{o}") for o in ("zero", "foac", "hoc")}


@pytest.fixture(scope="module")
def torque5():
    return {o: _run(f"torque5_{o}") for o in ("foac", "hoc")}


@pytest.fixture(scope="module")
def torque60():
    return {o: _run(f"torque60_{o}") for o in ("foac", "hoc")}


def test_spinup_hoc_and_foac_agree_near_paper(spinup):
    """Fig. 2: peak tip deflection about 0.05 m; hoc and foac (ref. [5]'s linear model) agree."""
    hoc, foac = spinup["hoc"].peak_tip[0], spinup["foac"].peak_tip[0]
    assert spinup["hoc"].status == spinup["foac"].status == "ok"
    assert hoc == pytest.approx(0.05, rel=0.10)
    assert abs(hoc - foac) <= 0.02 * hoc
    assert all(c["passed"] for c in spinup["hoc"].checks.values())


def test_spinup_zero_order_diverges_with_its_cause(spinup):
    """Kane et al.: once gamma passes the first frequency the zero-order model loses stiffness."""
    r = spinup["zero"]
    assert r.status == "diverged"
    assert "unbounded" in r.message
    # it stops while spinning up, after Omega has passed the first natural frequency
    assert 1.0 < r.t_stop < 5.0
    assert r.t.size == r.q.shape[0] and abs(r.tip[-1]) > r.scene.plate.a


def test_torque5_hoc_and_foac_agree_near_paper(torque5):
    """Fig. 3(a): peak about 0.029 m, hoc and foac agree."""
    hoc, foac = torque5["hoc"].peak_tip[0], torque5["foac"].peak_tip[0]
    assert hoc == pytest.approx(0.029, rel=0.10)
    assert abs(hoc - foac) <= 0.02 * hoc


def test_torque60_hoc_large_deflection_is_bounded(torque60):
    """Fig. 3(b): hoc peak about 0.31 m, bounded over the whole run, the integration
    checks passed; its model error (about 10 %, docs/physics.md section 2.2) is warned."""
    r = torque60["hoc"]
    assert r.status == "ok" and r.t_stop == pytest.approx(6.0)
    assert r.peak_tip[0] == pytest.approx(0.31, rel=0.10)
    assert all(c["passed"] for k, c in r.checks.items() if k != "model_error"), r.warnings
    assert not r.checks["model_error"]["passed"] and 0.05 < r.checks["model_error"]["value"] < 0.2


def test_torque60_foac_diverges_with_its_cause(torque60):
    """Fig. 3(b): foac diverges; the cause is the free hub's mass matrix losing
    positive definiteness (J_oh + J1 + q^T (M - C) q, docs/physics.md section 2)."""
    r = torque60["foac"]
    assert r.status == "diverged"
    assert "mass matrix" in r.message and "hub inertia" in r.message
    assert 0.0 < r.t_stop < 2.0
    assert r.t[-1] == pytest.approx(r.t_stop)   # trajectory kept up to the failure


def test_free_phase_conserves_energy_and_momentum_tightly():
    """Fig. 4: after the pulse the hub turns freely; T + U and dT/dOmega are
    constant (relative drift below 1e-7 at rtol = 1e-10)."""
    r = _run("torque60_hoc", rtol=1e-10, atol=1e-12)
    assert r.status == "ok"
    assert r.checks["energy_drift"]["value"] < 1e-7
    assert r.checks["momentum_drift"]["value"] < 1e-7
    assert r.checks["power_balance"]["value"] < 1e-5
