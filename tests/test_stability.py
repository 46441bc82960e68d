"""Hard cases stay numerically stable: large deflection, long free
rotation, high spin, high mode counts, stiff plates, bounded-time divergence
detection, and property-based checks over random physical parameters."""
from __future__ import annotations

import contextlib
import dataclasses
import signal
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

import runtime
from derive.effects import effects_of_order
from runtime.model.configuration import Configuration
from runtime.model.linear import linear_model
from runtime.scene.scene import Modes
from runtime.transient.simulate import simulate

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def scene(name, *, motion=None, integrator=None, plate=None, order=None, time=None, modes=None, hub=None):
    s = runtime.load_scene(SCENES / f"{name}.toml")
    if motion:
        s = dataclasses.replace(s, motion=dataclasses.replace(s.motion, **motion))
    if integrator:
        s = dataclasses.replace(s, integrator=dataclasses.replace(s.integrator, **integrator))
    if plate:
        s = dataclasses.replace(s, plate=dataclasses.replace(s.plate, **plate))
    if order:
        s = dataclasses.replace(s, order=order, effects=effects_of_order(order))
    if time:
        s = dataclasses.replace(s, time=dataclasses.replace(s.time, **time))
    if modes:
        s = dataclasses.replace(s, modes=Modes(*modes), motion=dataclasses.replace(s.motion, q0=(), qd0=()))
    if hub:
        s = dataclasses.replace(s, hub=hub)
    return s


@contextlib.contextmanager
def time_limit(seconds: int):
    """Fail instead of hanging: a divergence must be detected in bounded time."""
    def handler(signum, frame):
        raise TimeoutError(f"no result within {seconds} s")
    old = signal.signal(signal.SIGALRM, handler)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# --------------------------------------------------------------------------
# 1. large deflection


@pytest.mark.parametrize("tau0", [60.0, 100.0])
def test_large_deflection_hoc_is_bounded_and_conservative(tau0):
    r = simulate(scene("torque60_hoc", motion={"tau0": tau0}, integrator={"rtol": 1e-10, "atol": 1e-12}))
    assert r.status in ("ok", "invalid"), r.message
    assert np.all(np.isfinite(r.q))
    assert r.checks["energy_drift"]["value"] < 1e-7
    assert r.checks["momentum_drift"]["value"] < 1e-7
    peak = r.peak_tip[0]
    err = r.checks["model_error"]
    if tau0 == 60.0:
        # stable and conservative, but 11 % from the exact order: the run says so
        assert r.status == "ok", r.message
        assert not err["passed"] and 0.05 < err["value"] < 0.25
        assert "order exact is right" in err["message"]
    else:
        # bounded (a few lengths at most), but far past the model's validity: the
        # integration is fine, the answer is not, and the status says which
        assert 1.0 < peak < 5.0
        assert r.status == "invalid", r.message
        assert err["value"] > 0.5


# --------------------------------------------------------------------------
# 2. long free rotation


def test_long_free_rotation_energy_drift_grows_at_most_linearly():
    """12 s of free spin after the 60 N m pulse: |E(t) - E(T)| / E <= d0 + c (t - T)
    with d0 = 1e-9 (the step across the end of the pulse, where tau has a kink)
    and c = 1e-10 per second at rtol 1e-10 (measured: d0 ~ 4e-10, c ~ 8e-12/s;
    docs/stability.md has the 100 s curve, `python docs/scripts/long_free_rotation.py`)."""
    r = simulate(scene("torque60_hoc", integrator={"rtol": 1e-10, "atol": 1e-12},
                       time={"t_end": 14.0, "n_out": 1401}))
    assert r.status == "ok"
    free = r.t >= 2.0
    t, E, H = r.t[free], r.E[free], r.H[free]
    drift = np.abs(E - E[0]) / abs(E[0])
    elapsed = t - t[0]
    assert np.all(drift <= 1e-9 + 1e-10 * elapsed)
    # no secular growth faster than linear: the second half drifts at most ~2x the first
    half = drift[elapsed <= 6.0].max()
    assert drift.max() <= 3.0 * half + 1e-12
    assert np.max(np.abs(H - H[0])) <= 1e-9 * np.max(np.abs(r.H))


# --------------------------------------------------------------------------
# 3. high spin


def _first_frequency(s) -> float:
    lm = linear_model(Configuration(s.plate, s.hub), s.modes.Nx, s.modes.Ny, order="zero")
    return float(np.sqrt(sl.eigh(lm.K0, lm.M, eigvals_only=True)[0]))


@pytest.mark.parametrize("Omega_s", [20.0, 50.0, 100.0])
def test_high_spin_foac_and_hoc_agree_and_zero_diverges_when_gamma_passes_first_frequency(Omega_s):
    runs = {o: simulate(scene(f"spinup_{o}", motion={"Omega_s": Omega_s})) for o in ("zero", "foac", "hoc")}
    foac, hoc, zero = runs["foac"], runs["hoc"], runs["zero"]
    assert foac.status == hoc.status == "ok"
    assert hoc.peak_tip[0] < 0.2                                   # small deflection
    rel = np.max(np.abs(hoc.tip - foac.tip)) / hoc.peak_tip[0]
    assert rel < 0.06 * (Omega_s / 20.0)                           # agree; hoc stiffer at high spin
    assert zero.status == "diverged"
    nu1 = _first_frequency(zero.scene)
    T = zero.scene.motion.T
    t_cross = brentq(lambda t: Omega_s * (t / T - np.sin(2 * np.pi * t / T) / (2 * np.pi)) - nu1, 1e-9, T)
    assert t_cross < zero.t_stop < t_cross + 1.5, (t_cross, zero.t_stop)


# --------------------------------------------------------------------------
# 4. high mode counts


def test_tip_response_converges_as_modes_are_added():
    """Spin-up (foac, prescribed), first second: 3x4 -> 4x5 -> 6x6 -> 8x8 changes
    the tip history less and less (no loss of accuracy from the ill-conditioned
    raw basis; 10x10 over the full spin-up is in docs/stability.md)."""
    tips = []
    for nx, ny in [(3, 4), (4, 5), (6, 6), (8, 8)]:
        r = simulate(scene("spinup_foac", modes=(nx, ny), time={"t_end": 1.0, "n_out": 201}))
        assert r.status == "ok"
        tips.append(r.tip)
    scale = np.max(np.abs(tips[-1]))
    d = [np.max(np.abs(b - a)) / scale for a, b in zip(tips, tips[1:])]
    assert d[2] < d[0] and d[2] < 2e-3, d


def test_hoc_time_domain_at_6x6_matches_3x4():
    a = simulate(scene("torque5_hoc", time={"t_end": 0.6, "n_out": 121}))
    b = simulate(scene("torque5_hoc", modes=(6, 6), time={"t_end": 0.6, "n_out": 121}))
    assert b.status == "ok"
    assert b.peak_tip[0] == pytest.approx(a.peak_tip[0], rel=0.02)


# --------------------------------------------------------------------------
# 5. stiffness


def test_thick_plate_implicit_path_has_no_step_collapse_and_explicit_says_it_is_stability_limited():
    thick = scene("torque5_hoc", plate={"h": 0.02}, time={"t_end": 0.05, "n_out": 51})
    explicit = simulate(thick)
    assert explicit.status == "ok"
    assert explicit.diagnostics["stiffness"]["stability_limited"]
    msg = explicit.diagnostics["stiffness"]["message"]
    assert "stability limit" in msg and "radau/bdf" in msg and "may be cheaper" not in msg   # says, never guesses
    implicit = simulate(dataclasses.replace(thick, integrator=dataclasses.replace(
        thick.integrator, method="bdf", rtol=1e-6, atol=1e-9)))
    assert implicit.status == "ok"
    assert np.max(np.abs(implicit.tip - explicit.tip)) <= 1e-3 * np.max(np.abs(explicit.tip)) + 1e-9


def test_thin_plate_spin_up_is_integrated_stably():
    thin = scene("spinup_hoc", plate={"h": 0.0005}, motion={"Omega_s": 2.0}, time={"t_end": 6.0})
    r = simulate(thin)
    assert r.status == "ok" and r.checks["power_balance"]["passed"]
    assert r.peak_tip[0] < 1.0


# --------------------------------------------------------------------------
# 7. divergence in bounded time, never NaN output or a hang


@pytest.mark.parametrize("name,overrides,cause", [
    ("spinup_zero", {}, "unbounded"),
    ("spinup_zero", {"motion": {"Omega_s": 100.0}}, "unbounded"),
    ("torque60_foac", {}, "mass matrix"),
    ("torque60_foac", {"motion": {"tau0": 100.0}}, "mass matrix"),
])
def test_divergence_is_detected_in_bounded_time(name, overrides, cause):
    with time_limit(60):
        r = simulate(scene(name, **overrides))
    assert r.status == "diverged" and cause in r.message
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.tip))
    assert r.t.size >= 2 and r.t[-1] == pytest.approx(r.t_stop)


@pytest.mark.parametrize("method", ["scipy-dop853", "scipy-rk45", "radau", "bdf"])
def test_scipy_integrators_keep_the_trajectory_when_the_model_fails(method):
    """foac under 60 N m loses its mass matrix at t = 0.142 s: every integrator
    must stop there with the samples reached so far, and those samples must be
    the C integrator's to the tolerance."""
    with time_limit(60):
        c = simulate(scene("torque60_foac", integrator={"method": "dop853", "rtol": 1e-8, "atol": 1e-11}))
        r = simulate(scene("torque60_foac", integrator={"method": method, "rtol": 1e-8, "atol": 1e-11}))
    assert c.status == r.status == "diverged"
    assert "mass matrix" in r.message, r.message
    assert r.t_stop == pytest.approx(c.t_stop, abs=2e-3)
    assert r.t.size >= 45 and r.t[-1] == pytest.approx(r.t_stop)
    n = min(r.t.size, c.t.size) - 2                  # the common output samples
    np.testing.assert_array_equal(r.t[:n], c.t[:n])
    assert np.max(np.abs(r.tip[:n] - c.tip[:n])) < 1e-5 * np.max(np.abs(c.tip[:n]))


# --------------------------------------------------------------------------
# 8. property-based: random physical parameters in their valid ranges

plates = st.builds(
    runtime.Plate,
    a=st.floats(0.2, 3.0), b=st.floats(0.1, 2.0), h=st.floats(5e-4, 2e-2),
    rho=st.floats(1000.0, 9000.0), E=st.floats(1e9, 3e11), mu=st.floats(-0.9, 0.49))
hubs = st.builds(runtime.Hub, R=st.floats(0.0, 2.0), J_oh=st.floats(0.0, 10.0))
PROPERTY = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(plate=plates, hub=hubs, seed=st.integers(0, 2**31 - 1))
def test_hoc_mass_matrix_is_spd_and_power_balance_holds(plate, hub, seed):
    m = runtime.build_model(Configuration(plate, hub), 2, 3, order="hoc")
    rng = np.random.default_rng(seed)
    q = rng.normal(size=m.J) * 0.2 * plate.a        # up to large deflection
    qd = rng.normal(size=m.J) * plate.a
    Om, tau = rng.normal() * 5.0, rng.normal() * 10.0
    M, Q = m.mass_and_forces(q, qd, Om, tau)
    assert np.allclose(M, M.T, rtol=0, atol=1e-14 * np.abs(M).max())
    assert np.linalg.eigvalsh(M)[0] > 0.0
    acc = np.linalg.solve(M, Q)
    J = m.J
    y, ydot = np.r_[q, qd, Om], np.r_[qd, acc[1:], acc[0]]
    E = lambda y: m.kinetic_energy(y[:J], y[J:2 * J], y[-1]) + m.strain_energy(y[:J])  # noqa: E731
    eps = 1e-5 / max(1.0, np.abs(ydot).max())
    d = lambda e: (E(y + e * ydot) - E(y - e * ydot)) / (2 * e)  # noqa: E731
    dE = (4 * d(eps / 2) - d(eps)) / 3
    scale = max(abs(tau * Om), np.abs(ydot * np.r_[np.abs(Q[1:]), np.abs(Q[1:]), abs(Q[0])]).max(), 1e-300)
    assert abs(dE - tau * Om) <= 1e-6 * scale


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(plate=plates, hub=hubs, omega0=st.floats(0.5, 20.0), seed=st.integers(0, 2**31 - 1))
def test_free_rotation_conserves_energy_and_momentum(plate, hub, omega0, seed):
    rng = np.random.default_rng(seed)
    q0 = tuple(rng.normal(size=4) * 0.02 * plate.a)
    s = runtime.scene_from_dict({
        "plate": dataclasses.asdict(plate), "hub": dataclasses.asdict(hub), "modes": {"Nx": 2, "Ny": 2},
        "model": {"order": "hoc"}, "motion": {"type": "free", "Omega0": omega0, "q0": list(q0)},
        "time": {"t_end": 0.05, "n_out": 51}, "integrator": {"rtol": 1e-10, "atol": 1e-13}})
    r = simulate(s)
    assert r.status == "ok"
    assert r.checks["energy_drift"]["value"] < 1e-7
    assert r.checks["momentum_drift"]["value"] < 1e-7
