"""Drive laws in C (runtime/native/csrc/system.c) against the paper's formulas (docs/physics.md section 4)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

import runtime
from runtime.transient.drive import Drive
from runtime.scene.scene import scene_from_dict

PLATE = {"a": 1.0, "b": 0.5, "h": 0.0025, "rho": 3000.0, "E": 70e9, "mu": 0.3}


def _drive(motion: dict) -> Drive:
    scene = scene_from_dict({"plate": PLATE, "modes": {"Nx": 1, "Ny": 1}, "motion": motion,
                             "time": {"t_end": 10.0}})
    order = "zero"
    model = runtime.build_model(scene.configuration, 1, 1, order=order,
                                motion="prescribed" if scene.motion.prescribed else "free")
    return Drive(scene.motion, model.module)


T = np.linspace(0.0, 9.0, 9001)


def _check_integral(d: Drive):
    v, _, iv = d(T)
    assert np.allclose(iv, cumulative_trapezoid(v, T, initial=0.0), atol=1e-5 * max(1.0, np.abs(v).max()))


def test_spinup_is_spec_eq_17():
    d = _drive({"type": "spinup", "Omega_s": 20.0, "T": 5.0})
    v, dv, _ = d(T)
    inside = T <= 5.0
    ref = np.where(inside, 20.0 * (T / 5.0 - np.sin(2 * np.pi * T / 5.0) / (2 * np.pi)), 20.0)
    assert np.allclose(v, ref, rtol=0, atol=1e-12)
    assert np.allclose(dv, np.gradient(ref, T), atol=2e-3)
    _check_integral(d)


def test_torque_pulse_is_spec_eq_18():
    d = _drive({"type": "torque_pulse", "tau0": 60.0, "T": 2.0})
    v, _, _ = d(T)
    assert np.allclose(v, np.where(T <= 2.0, 60.0 * np.sin(np.pi * T), 0.0), atol=1e-12)
    assert d.free_from == 2.0
    _check_integral(d)


def test_ramp_and_constant():
    d = _drive({"type": "ramp", "Omega0": 1.0, "Omega1": 3.0, "T": 4.0})
    v, dv, _ = d(np.array([0.0, 2.0, 4.0, 7.0]))
    assert np.allclose(v, [1.0, 2.0, 3.0, 3.0]) and np.allclose(dv, [0.5, 0.5, 0.5, 0.0])
    _check_integral(d)
    d = _drive({"type": "constant_speed", "Omega": 7.0})
    assert np.allclose(d(T)[0], 7.0) and np.allclose(d(T)[2], 7.0 * T)


@pytest.mark.parametrize("kind,column", [("speed_table", "Omega"), ("torque_table", "tau")])
def test_tables_are_smooth_splines_through_the_samples(kind, column):
    ts = [0.0, 1.0, 2.5, 4.0, 6.0]
    vs = [0.0, 2.0, 3.0, 2.5, 4.0]
    d = _drive({"type": kind, "t": ts, column: vs})
    v, dv, _ = d(np.array(ts))
    assert np.allclose(v, vs, atol=1e-12)
    # C1 (indeed C2) across breakpoints: one-sided slopes agree
    e = 1e-7
    for tk in ts[1:-1]:
        left, right = d(np.array([tk - e]))[1][0], d(np.array([tk + e]))[1][0]
        assert left == pytest.approx(right, rel=1e-5, abs=1e-6)
    after, rate_after, _ = d(np.array([8.0]))
    assert after[0] == pytest.approx(4.0) and rate_after[0] == 0.0
    _check_integral(d)
