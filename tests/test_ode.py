"""Tests for the C Runge-Kutta integrator runtime/native/csrc/ode.c (DOPRI5, DOP853).

ode.c is compiled with cffi (API mode) together with test right-hand sides
written in C, into a module private to this test session.
"""
import importlib.util
import math
import os
import threading
import uuid
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from runtime.native.build import _cdef_of_header

CSRC = Path(__file__).resolve().parents[1] / "runtime" / "native" / "csrc"

ODE_OK, ODE_RHS_FAILED, ODE_NONFINITE, ODE_STEP_COLLAPSE = 0, 1, 2, 3
ODE_MAX_STEPS, ODE_CHECK_FAILED, ODE_BAD_INPUT = 4, 5, 6
METHODS = {"DOPRI5": 0, "DOP853": 1}

ODE_PAUSED = 8

# the declarations of ode.h itself, so the test never drifts from the header
CDEF = _cdef_of_header((CSRC / "ode.h").read_text()) + """
int rhs_harmonic(void *, double, const double *, double *);
int rhs_kepler(void *, double, const double *, double *);
int rhs_vdp(void *, double, const double *, double *);
int rhs_decay_fail7_after_1(void *, double, const double *, double *);
int rhs_decay_abort_after_1(void *, double, const double *, double *);
int rhs_decay_nan_after_half(void *, double, const double *, double *);
int rhs_blowup(void *, double, const double *, double *);
int check_big(void *, double, const double *);
"""

TEST_RHS_SOURCE = r"""
#include <math.h>
#include "ode.h"

/* y'' = -y as a first-order system: y = (cos t, -sin t) from (1, 0). */
static int rhs_harmonic(void *ctx, double t, const double *y, double *dy)
{
    (void)ctx; (void)t;
    dy[0] = y[1];
    dy[1] = -y[0];
    return 0;
}

/* Kepler problem, GM = 1: y = (x, y, vx, vy). */
static int rhs_kepler(void *ctx, double t, const double *y, double *dy)
{
    (void)ctx; (void)t;
    const double r2 = y[0] * y[0] + y[1] * y[1];
    const double r3 = r2 * sqrt(r2);
    dy[0] = y[2];
    dy[1] = y[3];
    dy[2] = -y[0] / r3;
    dy[3] = -y[1] / r3;
    return 0;
}

/* Van der Pol, ctx -> mu. */
static int rhs_vdp(void *ctx, double t, const double *y, double *dy)
{
    (void)t;
    const double mu = *(const double *)ctx;
    dy[0] = y[1];
    dy[1] = mu * (1.0 - y[0] * y[0]) * y[1] - y[0];
    return 0;
}

/* y' = -y, but the rhs cannot be evaluated beyond t = 1 (code 7). */
static int rhs_decay_fail7_after_1(void *ctx, double t, const double *y,
                                   double *dy)
{
    (void)ctx;
    if (t > 1.0)
        return 7;
    dy[0] = -y[0];
    return 0;
}

/* Same, but with a negative code: stop at once. */
static int rhs_decay_abort_after_1(void *ctx, double t, const double *y,
                                   double *dy)
{
    (void)ctx;
    if (t > 1.0)
        return -2;
    dy[0] = -y[0];
    return 0;
}

/* y' = -y, derivative NaN for t > 0.5. */
static int rhs_decay_nan_after_half(void *ctx, double t, const double *y,
                                    double *dy)
{
    (void)ctx;
    dy[0] = (t > 0.5) ? NAN : -y[0];
    return 0;
}

/* y' = y^2, y(0) = 1: y = 1/(1-t) blows up at t = 1. */
static int rhs_blowup(void *ctx, double t, const double *y, double *dy)
{
    (void)ctx; (void)t;
    dy[0] = y[0] * y[0];
    return 0;
}

static int check_big(void *ctx, double t, const double *y)
{
    (void)ctx; (void)t;
    return fabs(y[0]) > 1e6 ? 3 : 0;
}
"""


@pytest.fixture(scope="session")
def ode(tmp_path_factory):
    cffi = pytest.importorskip("cffi")
    build_dir = tmp_path_factory.mktemp("ode_cffi")
    modname = "_ode_test_%d_%s" % (os.getpid(), uuid.uuid4().hex[:8])
    ffi = cffi.FFI()
    ffi.cdef(CDEF)
    ffi.set_source(
        modname,
        TEST_RHS_SOURCE,
        sources=[str(CSRC / "ode.c")],
        include_dirs=[str(CSRC)],
        extra_compile_args=["-std=c99", "-O2", "-Wall", "-Wextra"],
        libraries=["m"],
    )
    so_path = ffi.compile(tmpdir=str(build_dir))
    spec = importlib.util.spec_from_file_location(modname, so_path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return Integrator(mod.ffi, mod.lib)


class Result:
    def __init__(self, rows, y_out, y, stats):
        self.rows, self.y_out, self.y, self.stats = rows, y_out, y, stats
        self.status, self.code = stats.status, stats.code
        self.t, self.h = stats.t, stats.h
        self.nfev, self.nstep = stats.nfev, stats.nstep
        self.naccept, self.nreject = stats.naccept, stats.nreject


class Integrator:
    """Thin numpy wrapper around ode_integrate."""

    def __init__(self, ffi, lib):
        self.ffi, self.lib = ffi, lib

    def new_stats(self):
        return self.ffi.new("ode_stats *")

    def run(self, rhs, y0, t_out, *, method="DOP853", rtol=1e-8, atol=None,
            t0=0.0, h0=0.0, max_step=0.0, min_step_rel=1e-14, max_steps=0,
            check=None, ctx=None, stats=None, store=True, pause_steps=0):
        ffi, lib = self.ffi, self.lib
        y = np.array(y0, dtype=float)
        t_out = np.ascontiguousarray(np.atleast_1d(t_out), dtype=float)
        y_out = np.full((len(t_out), y.size), np.nan)
        opt = ffi.new("ode_options *", {
            "method": METHODS[method], "rtol": rtol,
            "atol": rtol if atol is None else atol, "h0": h0,
            "max_step": max_step, "min_step_rel": min_step_rel,
            "max_steps": max_steps, "pause_steps": pause_steps})
        if stats is None:
            stats = self.new_stats()
        rows = lib.ode_integrate(
            ffi.addressof(lib, rhs),
            ffi.addressof(lib, check) if check else ffi.NULL,
            ctx if ctx is not None else ffi.NULL,
            y.size, t0, ffi.from_buffer("double[]", y),
            len(t_out), ffi.from_buffer("double[]", t_out),
            ffi.from_buffer("double[]", y_out) if store else ffi.NULL,
            opt, stats)
        return Result(rows, y_out, y, stats)

    def mu(self, value):
        return self.ffi.new("double *", value)


def harmonic_exact(t):
    t = np.asarray(t, dtype=float)
    return np.stack([np.cos(t), -np.sin(t)], axis=-1)


def kepler_y0(e=0.5):
    return [1.0 - e, 0.0, 0.0, math.sqrt((1.0 + e) / (1.0 - e))]


def kepler_invariants(y):
    y = np.atleast_2d(y)
    x, q, vx, vy = y.T
    energy = 0.5 * (vx**2 + vy**2) - 1.0 / np.hypot(x, q)
    ang_mom = x * vy - q * vx
    return energy, ang_mom


# ---------------------------------------------------------------- accuracy

@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_harmonic_oscillator_exact(ode, method):
    res = ode.run("rhs_harmonic", [1.0, 0.0], [10.0], method=method,
                  rtol=1e-11, atol=1e-11)
    assert res.status == ODE_OK and res.rows == 1
    assert res.t == 10.0
    exact = harmonic_exact(10.0)
    assert np.max(np.abs(res.y_out[0] - exact)) < 1e-9
    np.testing.assert_array_equal(res.y, res.y_out[0])


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_harmonic_error_decreases_with_rtol(ode, method):
    errors = []
    for rtol in [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]:
        res = ode.run("rhs_harmonic", [1.0, 0.0], [10.0], method=method,
                      rtol=rtol, atol=rtol)
        assert res.status == ODE_OK
        errors.append(np.max(np.abs(res.y - harmonic_exact(10.0))))
    errors = np.array(errors)
    assert np.all(np.diff(errors) < 0), errors
    # roughly tolerance proportional over 6 decades
    assert errors[0] / errors[-1] > 1e4


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_kepler_invariants(ode, method):
    y0 = kepler_y0(0.5)
    period = 2.0 * math.pi             # semi-major axis 1, GM 1
    t_out = np.linspace(0.0, 3.0 * period, 301)
    res = ode.run("rhs_kepler", y0, t_out, method=method,
                  rtol=1e-11, atol=1e-11)
    assert res.status == ODE_OK and res.rows == len(t_out)
    e0, l0 = kepler_invariants(y0)
    energy, ang_mom = kepler_invariants(res.y_out)
    assert np.max(np.abs(energy - e0)) < 1e-8
    assert np.max(np.abs(ang_mom - l0)) < 1e-8
    # after whole periods the orbit closes
    assert np.max(np.abs(res.y - y0)) < 1e-7


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_van_der_pol_against_scipy(ode, method):
    mu = 5.0
    t_out = np.linspace(0.0, 20.0, 81)
    ref = solve_ivp(lambda t, y: [y[1], mu * (1 - y[0]**2) * y[1] - y[0]],
                    (0.0, 20.0), [2.0, 0.0], method="DOP853", t_eval=t_out,
                    rtol=1e-12, atol=1e-12)
    assert ref.success
    res = ode.run("rhs_vdp", [2.0, 0.0], t_out, method=method,
                  rtol=1e-12, atol=1e-12, ctx=ode.mu(mu))
    assert res.status == ODE_OK and res.rows == len(t_out)
    assert np.max(np.abs(res.y_out - ref.y.T)) < 1e-6


def test_nfev_same_order_as_scipy(ode):
    mu = 5.0
    rtol = atol = 1e-10
    ref = solve_ivp(lambda t, y: [y[1], mu * (1 - y[0]**2) * y[1] - y[0]],
                    (0.0, 20.0), [2.0, 0.0], method="DOP853",
                    rtol=rtol, atol=atol)
    res = ode.run("rhs_vdp", [2.0, 0.0], [20.0], method="DOP853",
                  rtol=rtol, atol=atol, ctx=ode.mu(mu))
    assert res.status == ODE_OK
    ratio = res.nfev / ref.nfev
    print("\nVan der Pol mu=5, t in [0,20], rtol=atol=1e-10, DOP853: "
          "nfev ode.c = %d (steps %d, rejected %d), scipy = %d, ratio %.3f"
          % (res.nfev, res.naccept, res.nreject, ref.nfev, ratio))
    assert 0.5 < ratio < 2.0
    assert np.max(np.abs(res.y - ref.y[:, -1])) < 1e-6


# ------------------------------------------------------------- dense output

@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_dense_output_matches_separate_runs(ode, method):
    mu, rtol = 5.0, 1e-9
    t_out = np.linspace(0.0, 20.0, 1001)[1:]          # 1000 points
    ctx = ode.mu(mu)
    dense = ode.run("rhs_vdp", [2.0, 0.0], t_out, method=method, rtol=rtol,
                    atol=rtol, ctx=ctx)
    assert dense.status == ODE_OK and dense.rows == 1000
    separate = np.array([
        ode.run("rhs_vdp", [2.0, 0.0], [t], method=method, rtol=rtol,
                atol=rtol, ctx=ctx).y for t in t_out])
    # Both are accurate to the global error of the run (tolerance
    # proportional); the interpolant adds an error of the same size.
    scale = 1.0 + np.abs(separate)
    assert np.max(np.abs(dense.y_out - separate) / scale) < 100 * rtol


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_dense_output_does_not_restrict_steps(ode, method):
    t_out = np.linspace(0.0, 10.0, 1001)
    one = ode.run("rhs_harmonic", [1.0, 0.0], [10.0], method=method,
                  rtol=1e-10)
    many = ode.run("rhs_harmonic", [1.0, 0.0], t_out, method=method,
                   rtol=1e-10)
    assert one.naccept == many.naccept and one.nreject == many.nreject
    assert many.naccept < len(t_out) // 3      # far fewer steps than outputs
    np.testing.assert_array_equal(one.y, many.y)
    assert np.max(np.abs(many.y_out - harmonic_exact(t_out))) < 5e-9
    if method == "DOPRI5":           # interpolant is free
        assert many.nfev == one.nfev
    else:                            # 3 extra stages per step with output
        assert many.nfev <= one.nfev + 3 * one.naccept
    # y_out == NULL: nothing stored, same trajectory
    none = ode.run("rhs_harmonic", [1.0, 0.0], t_out, method=method,
                   rtol=1e-10, store=False)
    assert none.rows == len(t_out) and none.nfev == one.nfev
    np.testing.assert_array_equal(none.y, one.y)


# ----------------------------------------------------------------- chunking

@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_chunked_integration(ode, method):
    mu, rtol = 5.0, 1e-10
    ctx = ode.mu(mu)
    t_out = np.linspace(0.0, 20.0, 201)
    whole = ode.run("rhs_vdp", [2.0, 0.0], t_out, method=method, rtol=rtol,
                    ctx=ctx)
    assert whole.status == ODE_OK

    stats = ode.new_stats()
    y = np.array([2.0, 0.0])
    rows, h, t0 = [], 0.0, 0.0
    nfev_before = 0
    for chunk in np.split(t_out[1:], 10):
        fresh = ode.run("rhs_vdp", y, chunk, method=method, rtol=rtol,
                        ctx=ctx, t0=t0, h0=h)
        res = ode.run("rhs_vdp", y, chunk, method=method, rtol=rtol,
                      ctx=ctx, t0=t0, h0=h, stats=stats)
        assert res.status == ODE_OK and res.rows == len(chunk)
        assert res.t == chunk[-1] and res.h > 0
        # counters accumulate over calls
        assert stats.nfev == nfev_before + fresh.nfev
        nfev_before = stats.nfev
        rows.append(res.y_out)
        y, h, t0 = res.y, res.h, res.t
    rows = np.vstack(rows)
    assert np.max(np.abs(rows - whole.y_out[1:])) < 1e-7
    # resuming with the last step size: modest overhead, not a restart
    assert stats.nfev < 1.1 * whole.nfev
    assert stats.naccept > 0 and stats.nstep == stats.naccept + stats.nreject


# ----------------------------------------------------------------- failures

@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_rhs_failure_code_propagated(ode, method):
    t_out = np.linspace(0.0, 2.0, 21)
    res = ode.run("rhs_decay_fail7_after_1", [1.0], t_out, method=method,
                  rtol=1e-8)
    assert res.status == ODE_RHS_FAILED and res.code == 7
    assert abs(res.t - 1.0) < 1e-6 and res.t <= 1.0
    assert res.rows == np.count_nonzero(t_out <= res.t)
    assert res.rows >= 10
    np.testing.assert_allclose(res.y_out[:res.rows, 0],
                               np.exp(-t_out[:res.rows]), rtol=1e-7)
    assert np.all(np.isnan(res.y_out[res.rows:]))
    np.testing.assert_allclose(res.y[0], math.exp(-res.t), rtol=1e-7)
    assert ode.ffi.string(ode.lib.ode_status_text(res.status))


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_negative_rhs_code_stops_at_once(ode, method):
    t_out = np.linspace(0.0, 2.0, 21)
    res = ode.run("rhs_decay_abort_after_1", [1.0], t_out, method=method,
                  rtol=1e-8)
    assert res.status == ODE_RHS_FAILED and res.code == -2
    # stopped at the last accepted point, before the step that crossed t = 1
    assert 0.0 < res.t <= 1.0 < res.t + res.h
    assert res.rows == np.count_nonzero(t_out <= res.t)
    np.testing.assert_allclose(res.y[0], math.exp(-res.t), rtol=1e-7)


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_nonfinite_derivative(ode, method):
    res = ode.run("rhs_decay_nan_after_half", [1.0], [0.25, 1.0, 2.0],
                  method=method, rtol=1e-8)
    assert res.status == ODE_NONFINITE
    assert abs(res.t - 0.5) < 1e-6 and res.t <= 0.5
    assert res.rows == 1
    assert np.all(np.isfinite(res.y))
    # non-finite initial state
    res = ode.run("rhs_harmonic", [np.nan, 0.0], [1.0], method=method)
    assert res.status == ODE_NONFINITE and res.rows == 0 and res.nfev == 0


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_blowup_stops_near_singularity(ode, method):
    res = ode.run("rhs_blowup", [1.0], [0.5, 2.0], method=method, rtol=1e-8)
    assert res.status in (ODE_NONFINITE, ODE_STEP_COLLAPSE)
    # the numerical singularity sits within O(tol) of t = 1
    assert abs(res.t - 1.0) < 1e-6
    assert res.y[0] > 1e8
    assert res.rows == 1
    assert abs(res.y_out[0, 0] - 2.0) < 1e-6
    assert res.nstep < 20000


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_check_callback_stops_run(ode, method):
    res = ode.run("rhs_blowup", [1.0], [0.5, 2.0], method=method, rtol=1e-8,
                  check="check_big")
    assert res.status == ODE_CHECK_FAILED and res.code == 3
    assert 1.0 - 1e-5 < res.t < 1.0
    # y is the state the check rejected: the first one beyond 1e6 (y grows
    # by a bounded factor per step; y = 1/(1-t) is too ill-conditioned near
    # the singularity for a tighter comparison)
    assert 1e6 < res.y[0] < 1e7
    np.testing.assert_allclose(res.y[0], 1.0 / (1.0 - res.t), rtol=1e-2)
    assert res.rows == 1


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
def test_max_steps(ode, method):
    res = ode.run("rhs_harmonic", [1.0, 0.0], [1000.0], method=method,
                  rtol=1e-10, max_steps=50)
    assert res.status == ODE_MAX_STEPS
    assert res.nstep == 50 and 0.0 < res.t < 1000.0
    assert res.rows == 0
    np.testing.assert_allclose(res.y, harmonic_exact(res.t), atol=1e-8)


def test_bad_input(ode):
    res = ode.run("rhs_harmonic", [1.0, 0.0], [2.0, 1.0])   # decreasing
    assert res.status == ODE_BAD_INPUT and res.rows == 0 and res.nfev == 0
    res = ode.run("rhs_harmonic", [1.0, 0.0], [1.0], t0=2.0)  # t_out < t0
    assert res.status == ODE_BAD_INPUT
    res = ode.run("rhs_harmonic", [1.0, 0.0], [1.0], rtol=0.0, atol=0.0)
    assert res.status == ODE_BAD_INPUT
    for status in range(8):
        assert ode.ffi.string(ode.lib.ode_status_text(status))


def test_outputs_at_t0_and_max_step(ode):
    res = ode.run("rhs_harmonic", [1.0, 0.0], [0.0, 0.0], rtol=1e-8)
    assert res.status == ODE_OK and res.rows == 2 and res.nfev == 0
    np.testing.assert_array_equal(res.y_out, [[1.0, 0.0], [1.0, 0.0]])
    res = ode.run("rhs_harmonic", [1.0, 0.0], [0.0, 5.0], rtol=1e-8,
                  max_step=0.01)
    assert res.status == ODE_OK and res.naccept >= 500
    assert res.h <= 0.01


def test_thread_safety(ode):
    """Concurrent runs (cffi releases the GIL) give the sequential results."""
    mus = [1.0, 2.0, 5.0, 8.0]
    t_out = np.linspace(0.0, 20.0, 101)

    def solve(mu):
        return ode.run("rhs_vdp", [2.0, 0.0], t_out, rtol=1e-10,
                       ctx=ode.mu(mu)).y_out

    expected = [solve(mu) for mu in mus]
    results = [None] * len(mus)

    def worker(i):
        for _ in range(5):
            results[i] = solve(mus[i])

    threads = [threading.Thread(target=worker, args=(i,))
               for i in range(len(mus))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for got, want in zip(results, expected):
        np.testing.assert_array_equal(got, want)


# ---------------------------------------------------------------- pause and resume

def _run_paused(ode, rhs, y0, t_out, pause, **kw):
    """The same integration in calls of ``pause`` accepted steps, resumed exactly."""
    ffi, lib = ode.ffi, ode.lib
    y = np.array(y0, dtype=float)
    t_out = np.ascontiguousarray(t_out, dtype=float)
    y_out = np.full((t_out.size, y.size), np.nan)
    fsal = np.zeros(y.size)
    opt = ffi.new("ode_options *", {"method": METHODS[kw.get("method", "DOP853")],
                                    "rtol": kw.get("rtol", 1e-8), "atol": kw.get("rtol", 1e-8),
                                    "min_step_rel": 1e-14, "pause_steps": pause,
                                    "fsal": ffi.cast("double *", fsal.ctypes.data)})
    st = ffi.new("ode_stats *")
    k, t, calls = 0, 0.0, 0
    ctx = kw.get("ctx", ffi.NULL)
    while True:
        rows = lib.ode_integrate(ffi.addressof(lib, rhs), ffi.NULL, ctx, y.size, t,
                                 ffi.cast("double *", y.ctypes.data), t_out.size - k,
                                 ffi.cast("const double *", t_out[k:].ctypes.data),
                                 ffi.cast("double *", y_out[k:].ctypes.data), opt, st)
        k += rows
        t = st.t
        calls += 1
        if st.status != ODE_PAUSED:
            break
        opt.resume = 1
    return y_out, y, st, calls


@pytest.mark.parametrize("method", ["DOPRI5", "DOP853"])
@pytest.mark.parametrize("pause", [1, 7, 100])
def test_paused_run_is_bit_identical_to_one_call(ode, method, pause):
    """A run split into pauses (the progress/Ctrl-C chunks of runtime.simulate)
    is the run in one call: same bits, same step and evaluation counts."""
    mu = ode.mu(5.0)
    t_out = np.linspace(0.0, 20.0, 57)
    one = ode.run("rhs_vdp", [2.0, 0.0], t_out, method=method, rtol=1e-7, ctx=mu)
    y_out, y, st, calls = _run_paused(ode, "rhs_vdp", [2.0, 0.0], t_out, pause, method=method,
                                      rtol=1e-7, ctx=mu)
    assert calls >= 2 and st.status == ODE_OK
    np.testing.assert_array_equal(y_out, one.y_out)
    np.testing.assert_array_equal(y, one.y)
    assert (st.nfev, st.nstep, st.naccept, st.nreject) == (one.nfev, one.nstep, one.naccept, one.nreject)


def test_resume_needs_its_saved_derivative(ode):
    opt = ode.ffi.new("ode_options *", {"method": 1, "rtol": 1e-8, "atol": 1e-8, "resume": 1})
    st = ode.ffi.new("ode_stats *")
    st.h = 0.1
    y = np.array([1.0, 0.0])
    t_out = np.array([1.0])
    ode.lib.ode_integrate(ode.ffi.addressof(ode.lib, "rhs_harmonic"), ode.ffi.NULL, ode.ffi.NULL, 2, 0.0,
                          ode.ffi.cast("double *", y.ctypes.data), 1,
                          ode.ffi.cast("const double *", t_out.ctypes.data), ode.ffi.NULL, opt, st)
    assert st.status == ODE_BAD_INPUT
