"""The analytic Jacobian (derived by differentiating the index-form residuals)
against central finite differences of the C right-hand side."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.transient.simulate import model_for, simulate
from runtime.transient.system import System

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def _system(name, order, R=0.3, J_oh=0.7):
    sc = runtime.load_scene(SCENES / f"{name}.toml")
    from derive.effects import effects_of_order
    sc = dataclasses.replace(sc, order=order, effects=effects_of_order(order),
                             hub=runtime.Hub(R=R, J_oh=J_oh))
    return System(sc, model_for(sc))


@pytest.mark.parametrize("order", ["zero", "foac", "hoc"])
@pytest.mark.parametrize("name", ["torque60_hoc", "spinup_hoc"])     # free hub, prescribed Omega(t)
def test_jacobian_matches_finite_differences(name, order):
    s = _system(name, order)
    rng = np.random.default_rng(3)
    y = rng.normal(size=s.n) * 0.05
    t = 0.7
    code, jac = s.jacobian(t, y)
    assert code == 0
    fd = np.empty_like(jac)
    for k in range(s.n):
        e = np.zeros(s.n)
        e[k] = 1e-6 * max(1.0, abs(y[k]))
        fd[:, k] = (s.rhs(t, y + e)[1] - s.rhs(t, y - e)[1]) / (2 * e[k])
    scale = np.abs(fd).max()
    assert np.max(np.abs(jac - fd)) <= 1e-6 * scale


def test_implicit_integrator_with_analytic_jacobian_reproduces_explicit():
    sc = runtime.load_scene(SCENES / "torque5_hoc.toml")
    short = dataclasses.replace(sc, time=dataclasses.replace(sc.time, t_end=0.5, n_out=101))
    ref = simulate(short)
    for method in ("radau", "bdf"):
        r = simulate(dataclasses.replace(short, integrator=dataclasses.replace(
            short.integrator, method=method, rtol=1e-8, atol=1e-10)))
        assert r.status == "ok"
        assert np.max(np.abs(r.tip - ref.tip)) <= 1e-4 * np.max(np.abs(ref.tip))
