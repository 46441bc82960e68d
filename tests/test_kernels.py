"""Generated C kernels: invariants of Lagrangian mechanics, an independent
contraction path (NumPy einsum on dense arrays), custom effect sets, and the
cffi build cache."""
from __future__ import annotations

import multiprocessing as mp
import os
from pathlib import Path

import numpy as np
import pytest

import runtime
from runtime.model.configuration import Configuration
from runtime.model.equations import equations, variant_metadata
from runtime.native import build as B
from runtime.plumbing.errors import KernelBuildError
from runtime.model.numpy_backend import NumpyModel

PLATE = runtime.Plate(a=0.8, b=1.3, h=0.003, rho=2700.0, E=69e9, mu=0.33)
HUB = runtime.Hub(R=0.3, J_oh=0.7)
CONFIG = Configuration(PLATE, HUB)
ORDERS = ("zero", "foac", "hoc")


def _state(J, seed, scale=0.02):
    rng = np.random.default_rng(seed)
    return rng.normal(size=J) * scale, rng.normal(size=J) * 0.3, 4.0 + rng.normal()


@pytest.mark.parametrize("order", ORDERS)
def test_mass_matrix_is_hessian_of_T(order):
    """T is quadratic in v = (Omega, qd): polarization gives M exactly."""
    m = runtime.build_model(CONFIG, 3, 4, order=order)
    q, qd, Om = _state(m.J, 1)
    M = m.mass_matrix(q)
    T = lambda v: m.kinetic_energy(q, v[1:], v[0])  # noqa: E731
    n = m.J + 1
    E = np.eye(n)
    v0 = np.zeros(n)
    H = np.array([[T(E[i] + E[j]) - T(E[i]) - T(E[j]) + T(v0) for j in range(n)] for i in range(n)])
    assert np.max(np.abs(H - M)) <= 1e-12 * np.max(np.abs(M))
    v = np.r_[Om, qd]
    assert m.hub_momentum(q, qd, Om) == pytest.approx((M @ v)[0], rel=1e-12)
    assert m.kinetic_energy(q, qd, Om) == pytest.approx(0.5 * v @ M @ v, rel=1e-12)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def _power_residual(energy, y, ydot, power):
    """d/dt E along the flow by Richardson-extrapolated central differences."""
    def d(eps):
        return (energy(y + eps * ydot) - energy(y - eps * ydot)) / (2 * eps)
    eps = 1e-4 / max(1.0, np.max(np.abs(ydot)) * 1e-2)
    dE = (4 * d(eps / 2) - d(eps)) / 3
    return abs(dE - power) / max(abs(power), 1e-300)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("seed", [2, 3])
def test_power_balance_free_hub(order, seed):
    """d(T+U)/dt = tau Omega along the equations of motion (catches any sign
    error in a gyroscopic or Coriolis term)."""
    m = runtime.build_model(CONFIG, 3, 4, order=order)
    J = m.J
    q, qd, Om = _state(J, seed)
    tau = 3.0
    M, Q = m.mass_and_forces(q, qd, Om, tau)
    acc = np.linalg.solve(M, Q)
    y = np.r_[q, qd, Om]
    ydot = np.r_[qd, acc[1:], acc[0]]
    energy = lambda y: m.kinetic_energy(y[:J], y[J:2 * J], y[-1]) + m.strain_energy(y[:J])  # noqa: E731
    assert _power_residual(energy, y, ydot, tau * Om) < 1e-6


@pytest.mark.parametrize("order", ORDERS)
def test_power_balance_prescribed(order):
    """Prescribed Omega(t): d(T+U)/dt = tau_drive Omega with the kernel's drive torque."""
    m = runtime.build_model(CONFIG, 3, 4, order=order, motion="prescribed")
    J = m.J
    q, qd, Om = _state(J, 4)
    Omd = 1.7
    M, Q = m.mass_and_forces(q, qd, Om, Omd)
    qdd = np.linalg.solve(M, Q)
    tau = m.hub_torque(q, qd, qdd, Om, Omd)
    y = np.r_[q, qd, Om]
    ydot = np.r_[qd, qdd, Omd]
    energy = lambda y: m.kinetic_energy(y[:J], y[J:2 * J], y[-1]) + m.strain_energy(y[:J])  # noqa: E731
    assert _power_residual(energy, y, ydot, tau * Om) < 1e-6


def test_power_balance_detects_a_sign_error():
    """The check above is sharp: flipping the Coriolis force breaks it."""
    m = runtime.build_model(CONFIG, 3, 4, order="hoc")
    J = m.J
    q, qd, Om = _state(J, 5, scale=0.1)
    M, Q = m.mass_and_forces(q, qd, Om, 0.0)
    nm = NumpyModel(CONFIG, 3, 4, effects=["foreshortening_coriolis"])
    _, Qc = nm.mass_and_forces(q, qd, Om, 0.0)
    acc = np.linalg.solve(M, Q - 2 * Qc)          # Coriolis term with the wrong sign
    y, ydot = np.r_[q, qd, Om], np.r_[qd, acc[1:], acc[0]]
    energy = lambda y: m.kinetic_energy(y[:J], y[J:2 * J], y[-1]) + m.strain_energy(y[:J])  # noqa: E731
    assert _power_residual(energy, y, ydot, 0.0 + 1e-300) > 1e-3


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("nx,ny", [(3, 4), (4, 5)])
def test_c_kernels_match_dense_numpy_einsum(order, nx, ny):
    """The Legendre-factored C contractions equal dense einsum of the same records."""
    m = runtime.build_model(CONFIG, nx, ny, order=order)
    nm = NumpyModel(CONFIG, nx, ny, order=order)
    for seed in range(3):
        q, qd, Om = _state(m.J, seed, scale=0.1)
        M1, Q1 = m.mass_and_forces(q, qd, Om, 2.5)
        M2, Q2 = nm.mass_and_forces(q, qd, Om, 2.5)
        assert np.max(np.abs(M1 - M2)) <= 1e-13 * np.max(np.abs(M2))
        assert np.max(np.abs(Q1 - Q2)) <= 1e-12 * np.max(np.abs(Q2))


def test_custom_effect_set_is_rendered_compiled_and_correct():
    """An effect set that is not a model order gets its own kernel, rendered
    from the derived equations at run time; it evaluates only its effects."""
    effects = [e for e in equations("plate")["orders"]["hoc"]
               if e not in ("foreshortening_inertia_y", "foreshortening_centrifugal")]
    m = runtime.build_model(CONFIG, 3, 4, effects=effects)
    assert m.variant.id.startswith("fx")
    meta = variant_metadata("plate", m.effects)
    assert "HY_HY" not in meta["tensors"]
    nm = NumpyModel(CONFIG, 3, 4, effects=effects)
    q, qd, Om = _state(m.J, 7, scale=0.1)
    M1, Q1 = m.mass_and_forces(q, qd, Om, 1.0)
    M2, Q2 = nm.mass_and_forces(q, qd, Om, 1.0)
    assert np.allclose(M1, M2, rtol=0, atol=1e-13 * np.abs(M2).max())
    assert np.allclose(Q1, Q2, rtol=0, atol=1e-12 * np.abs(Q2).max())


# --------------------------------------------------------------------------
# build cache


def _build_in(cache, effects, q):
    os.environ["ROTPLATE_CACHE"] = str(cache)
    B._LOADED.clear()
    mod = B.build("plate", tuple(effects), "free")
    q.put(mod.__name__)


def test_concurrent_builds_both_succeed(tmp_path):
    effects = equations("plate")["orders"]["zero"]
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=_build_in, args=(tmp_path, effects, q)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0]
    names = {q.get(timeout=5), q.get(timeout=5)}
    assert len(names) == 1
    assert len(list(tmp_path.glob("_rotplate_*.so"))) == 1


def _run_build(cache, effects):
    """Build in a fresh process (a loaded library must not be overwritten in place)."""
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_build_in, args=(cache, effects, q))
    p.start()
    p.join(120)
    assert p.exitcode == 0
    return q.get(timeout=5)


def test_corrupted_cache_entry_is_rebuilt(tmp_path):
    effects = equations("plate")["orders"]["zero"]
    name = _run_build(tmp_path, effects)
    lib = next(tmp_path.glob(f"{name}*.so"))
    good = lib.read_bytes()
    lib.write_bytes(good[: len(good) // 2])          # truncated by a crash or a full disk
    assert _run_build(tmp_path, effects) == name
    assert lib.read_bytes() != good[: len(good) // 2] and len(lib.read_bytes()) == len(good)


def test_runtime_c_is_compiled_once_and_rebuilt_when_corrupt(tmp_path, monkeypatch):
    """The integrator and system C (runtime/native/csrc) is compiled once into cached
    objects that every variant module links: two variants share one copy, a
    second request compiles nothing, a damaged object is rebuilt."""
    monkeypatch.setenv("ROTPLATE_CACHE", str(tmp_path))
    monkeypatch.setattr(B, "_LOADED", {})
    eq = equations("plate")["orders"]
    B.build("plate", tuple(eq["zero"]), "free")
    B.build("plate", tuple(eq["foac"]), "prescribed")
    (folder,) = [p for p in tmp_path.glob("_rotplate_core_*") if p.is_dir()]
    objects = [Path(p) for p in B.core_objects()]
    assert sorted(p.name for p in objects) == sorted(f"{n}.o" for n in B.CORE)
    assert all(p.parent == folder for p in objects)
    good = objects[0].read_bytes()
    stamp_time = (tmp_path / f"{folder.name}.json").stat().st_mtime_ns
    B.core_objects()
    assert (tmp_path / f"{folder.name}.json").stat().st_mtime_ns == stamp_time    # nothing rebuilt
    objects[0].write_bytes(b"garbage")
    assert [Path(p) for p in B.core_objects()] == objects
    assert objects[0].read_bytes() == good                                      # rebuilt, same bytes


def test_missing_compiler_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("ROTPLATE_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setattr(B, "_LOADED", {})
    with pytest.raises(KernelBuildError, match="no C compiler found"):
        B.build("plate", tuple(equations("plate")["orders"]["foac"]), "free")


def test_cache_key_changes_with_the_source(tmp_path, monkeypatch):
    """A stale kernel is never reused: the module name hashes every source."""
    monkeypatch.setenv("ROTPLATE_CACHE", str(tmp_path))
    monkeypatch.setattr(B, "_LOADED", {})
    effects = tuple(equations("plate")["orders"]["zero"])
    a = B.build("plate", effects, "free").__name__
    monkeypatch.setattr(B, "CFLAGS", B.CFLAGS + ("-DROTPLATE_TEST_FLAG",))
    b = B.build("plate", effects, "free").__name__
    assert a != b
    assert Path(tmp_path).exists()
