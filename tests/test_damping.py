"""Structural damping: a Rayleigh dissipation function derived from the field.

``R = c_K D/2 int (w_xx_t^2 + 2 mu w_xx_t w_yy_t + w_yy_t^2 + 2 (1 - mu) w_xy_t^2) dA
+ c_M rho h/2 int w_t^2 dA`` (+ the tip body's ``c_M`` terms): Kelvin-Voigt on the
bending strain rates and on the deflection rate, generalized forces ``-dR/dqd``,
so ``C = c_K K^B + c_M M`` and at rest every mode has ``zeta_k = (c_M / omega_k +
c_K omega_k) / 2``.  Checks:

* the modal analysis' quadratic eigenproblem gives exactly that at rest (plate
  with a tip body), and the time-domain logarithmic decrement agrees, at rest
  and spinning;
* the power balance ``d(T + U)/dt = tau Omega - 2 R`` (checked by the runtime);
* a torque pulse's free phase: T + U decreases monotonically, the hub's angular
  momentum stays constant (R depends on the deflection rates only).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl

import runtime
from runtime.model.configuration import Configuration
from runtime.model.linear import linear_model
from runtime.model.parts import Damping, Hub, Plate, Tip
from runtime.vibration.modal import modal
from runtime.scene.scene import load_scene, scene_from_dict
from runtime.scene.sections import Modes, Motion
from runtime.transient.simulate import simulate

SCENES = Path(__file__).resolve().parents[1] / "scenes"
PLATE = Plate(a=1.0, b=0.5, h=0.0025, rho=3000.0, E=70e9, mu=0.3)
DAMP = Damping(stiffness_proportional=1e-3, mass_proportional=0.2)


def test_damping_matrix_is_rayleigh():
    """C = c_K K^B + c_M M (plate and tip body) for the non-rotating linear model."""
    tip = Tip(mass=0.3, inertia=1e-3)
    lm = linear_model(Configuration(PLATE, Hub(), tip, DAMP), 3, 4)
    assert np.max(np.abs(lm.C - (DAMP.stiffness_proportional * lm.K0 + DAMP.mass_proportional * lm.M))) \
        < 1e-13 * np.max(np.abs(lm.C))


def test_modal_damping_ratios_at_rest_are_the_rayleigh_formula():
    """``rotplate modes`` on a plate with tip body and damping: at gamma = 0 the
    quadratic eigenproblem's damping ratios are (c_M / nu_k + c_K nu_k) / 2 and the
    damped frequencies nu_k sqrt(1 - zeta_k^2); spinning, they differ (C is then no
    longer a combination of M and K(gamma))."""
    d = {"scene": {"name": "damped", "kind": "modal"},
         "plate": {k: getattr(PLATE, k) for k in ("a", "b", "h", "rho", "E", "mu")},
         "hub": {"setting_angle": 90.0}, "tip": {"mass": 0.3, "inertia": 1e-3},
         "damping": {"stiffness_proportional": DAMP.stiffness_proportional,
                     "mass_proportional": DAMP.mass_proportional},
         "modes": {"Nx": 4, "Ny": 4}, "modal": {"Omega": [0.0, 20.0, 40.0], "n_freq": 6},
         "output": {"plots": False}}
    res = modal(scene_from_dict(d))
    nu = res.dimensional(res.omega_sorted[0])                     # rad/s
    zeta = (DAMP.mass_proportional / nu + DAMP.stiffness_proportional * nu) / 2
    dm = res.damped_sorted
    assert dm.zeta[0] == pytest.approx(zeta, rel=1e-9)
    assert dm.omega_d[0] == pytest.approx(res.omega_sorted[0] * np.sqrt(1 - zeta ** 2), rel=1e-9)
    assert np.all(dm.mac[0] > 0.999999) and np.all(dm.mac > 0.99)    # complex modes when spinning
    spin = res.dimensional(res.omega_sorted[2])
    formula = (DAMP.mass_proportional / spin + DAMP.stiffness_proportional * spin) / 2
    assert np.max(np.abs(dm.zeta[2] / formula - 1)) > 1e-4
    assert np.all(np.isfinite(dm.zeta)) and np.all(dm.zeta > 0)


def _log_decrement_zeta(t, eta):
    """Damping ratio from the logarithmic decrement of successive maxima of eta(t)
    (each maximum refined by a parabola through its three samples)."""
    k = np.flatnonzero((eta[1:-1] > eta[:-2]) & (eta[1:-1] >= eta[2:]) & (eta[1:-1] > 0)) + 1
    tp, yp = [], []
    for i in k:
        y0, y1, y2 = eta[i - 1], eta[i], eta[i + 1]
        s = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
        yp.append(y1 - 0.25 * (y0 - y2) * s)
        tp.append(t[i] + s * (t[1] - t[0]))
    yp = np.array(yp)
    n = len(yp) - 1
    delta = np.log(yp[0] / yp[-1]) / n
    return delta / np.sqrt(4 * np.pi ** 2 + delta ** 2), np.array(tp)


@pytest.mark.parametrize("mode,Omega", [(0, 0.0), (1, 0.0), (2, 0.0), (0, 15.0)])
def test_free_decay_of_each_mode_matches_the_damping_ratio(mode, Omega):
    """Start in one undamped mode shape at constant spin (plate set at 90 degrees
    while spinning, so no static load): its modal coordinate decays with the
    logarithmic decrement of zeta_k from the quadratic eigenproblem; at rest that is
    (c_M / omega_k + c_K omega_k) / 2."""
    hub = Hub(setting_angle=90.0 if Omega else 0.0)
    lm = linear_model(Configuration(PLATE, hub, damping=DAMP), 3, 4)
    lam, V = sl.eigh(lm.stiffness(Omega), lm.M)
    w = np.sqrt(lam[mode])
    phi = V[:, mode]                                         # M-normalized
    # quadratic eigenproblem of the same model
    J = lm.M.shape[0]
    A = np.block([[np.zeros((J, J)), np.eye(J)],
                  [-np.linalg.solve(lm.M, lm.stiffness(Omega)), -np.linalg.solve(lm.M, lm.C)]])
    ev = np.linalg.eigvals(A)
    z_qep = [-e.real / abs(e) for e in ev if e.imag > 0 and abs(abs(e) - w) < 0.01 * w]
    assert len(z_qep) == 1
    if Omega == 0.0:
        assert z_qep[0] == pytest.approx((DAMP.mass_proportional / w + DAMP.stiffness_proportional * w) / 2,
                                         rel=1e-10)
    periods = 12
    scene = load_scene(SCENES / "spinup_flapwise_zero.toml")
    scene = replace(scene, hub=hub, damping=DAMP, modes=Modes(3, 4),
                    motion=Motion(type="constant_speed", Omega=Omega, Omega0=Omega, q0=tuple(1e-3 * phi / np.max(np.abs(phi))),
                                  qd0=(0.0,) * 12),
                    time=replace(scene.time, t_end=periods * 2 * np.pi / w, n_out=periods * 200 + 1),
                    integrator=replace(scene.integrator, rtol=1e-11, atol=1e-14))
    scene = replace(scene, order="foac",
                    effects=Configuration(scene.body, scene.hub, None, DAMP).resolve("foac").effects)
    r = simulate(scene)
    assert r.status == "ok" and r.checks["power_balance"]["passed"], r.checks
    eta = r.q @ (lm.M @ phi)
    zeta, tp = _log_decrement_zeta(r.t, eta)
    assert zeta == pytest.approx(z_qep[0], rel=1e-5), (zeta, z_qep[0])          # measured: 5e-8
    assert np.mean(np.diff(tp)) == pytest.approx(2 * np.pi / (w * np.sqrt(1 - z_qep[0] ** 2)), rel=1e-5)


def test_torque_pulse_with_damping_loses_energy_and_keeps_momentum():
    """The shipped scene (tip body and damping, hoc, hub already spinning): the
    power balance with -2R holds, the free phase's T + U never increases, its loss
    is the dissipated energy, and the hub's angular momentum is constant."""
    s = load_scene(SCENES / "torque5_tip_damped_hoc.toml")
    assert s.configuration.families == ("tip", "damping")
    r = simulate(s)
    assert r.status == "ok", r.message
    for name in ("power_balance", "energy_decay", "momentum_drift"):
        assert r.checks[name]["passed"], r.checks[name]["message"]
    assert "energy_drift" not in r.checks
    free = r.t >= 2.0
    E, H, D = r.E[free], r.H[free], r.dissipated[free]
    assert np.all(np.diff(E) <= 1e-12 * E[0])
    assert E[0] - E[-1] > 1e-3 * (E[0] - r.T[free][0] + np.max(r.U))       # it does lose energy
    assert (E[0] - E[-1]) == pytest.approx(D[-1] - D[0], rel=1e-4)
    assert np.ptp(H) / np.max(np.abs(r.H)) < 1e-9
    assert np.max(np.abs(H)) > 1.0                                     # the hub keeps turning
    assert np.all(r.dissipation >= 0)
    # 2R from the model equals the derived dissipation function
    model = runtime.build_model(Configuration(s.body, s.hub, s.tip, s.damping), 3, 4, effects=s.effects,
                                motion="free")
    k = int(np.argmax(r.dissipation))
    assert 2 * model.dissipation(r.qd[k]) == pytest.approx(r.dissipation[k], rel=1e-12)


def test_without_damping_the_energy_of_the_same_run_is_constant():
    """The same scene without [damping]: T + U constant after the pulse (the
    decrease above is the damping, not the integrator)."""
    s = load_scene(SCENES / "torque5_tip_damped_hoc.toml")
    s = replace(s, damping=None)
    s = replace(s, effects=Configuration(s.body, s.hub, s.tip).resolve("hoc").effects)
    r = simulate(s)
    assert r.dissipated is None and r.checks["energy_drift"]["passed"], r.checks
