"""Contraction schemes of the generated kernels: the quadrature scheme (size-
generic and compiled for the mode count) against the Legendre scheme, for
every kernel function, model order, motion and structure; the choice of
scheme by operation count; the constant mass block factored once."""
from __future__ import annotations

import numpy as np
import pytest

import runtime
from runtime.model.configuration import Configuration
from runtime.model.equations import equations, variant_metadata
from runtime.native import schemes as S

PLATE = runtime.Plate(a=0.8, b=1.3, h=0.003, rho=2700.0, E=69e9, mu=0.33)
HUB = runtime.Hub(R=0.3, J_oh=0.7)
CONFIG = Configuration(PLATE, HUB)
ORDERS = ("zero", "foac", "hoc")


def _state(J, seed, scale=0.1):
    rng = np.random.default_rng(seed)
    return rng.normal(size=J) * scale, rng.normal(size=J), 3.0 + rng.normal(), rng.normal(size=J) * 5.0


def _jacobian(m, q, qd, Om, Omd, qdd):
    ffi, lib = m.ffi, m.lib
    n = m.J + 1 if m.motion == "free" else m.J
    Jq = np.empty((n, m.J))
    Jv = np.empty((n, n))
    dp = lambda x: ffi.cast("double *", x.ctypes.data)  # noqa: E731
    getattr(lib, f"{m.variant.prefix}_{m.motion}_jacobian")(m.struct, dp(q), dp(qd), Om, Omd, dp(qdd), dp(Jq), dp(Jv))
    return Jq, Jv


def _all_outputs(m, seed):
    q, qd, Om, qdd = _state(m.J, seed)
    out = dict(zip(("M", "Q"), m.mass_and_forces(q, qd, Om, 1.7)))
    out["T"] = m.kinetic_energy(q, qd, Om)
    out["U"] = m.strain_energy(q)
    out["p"] = m.hub_momentum(q, qd, Om)
    if m.motion == "prescribed":
        out["tau"] = m.hub_torque(q, qd, qdd, Om, 1.7)
    out["Jq"], out["Jv"] = _jacobian(m, q, qd, Om, 1.7, qdd)
    return out


def _close(a, b, rtol, what):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(np.abs(b).max(), 1e-300)
    assert np.abs(a - b).max() <= rtol * scale, f"{what}: {np.abs(a - b).max() / scale:.2e}"


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("motion", ("free", "prescribed"))
@pytest.mark.parametrize("nx,ny", [(3, 4), (2, 3), (4, 1)])
def test_quadrature_equals_legendre_every_function(order, motion, nx, ny):
    """Both schemes, and the quadrature scheme compiled for the size, evaluate
    the same records: every output agrees to rounding."""
    ref = runtime.build_model(CONFIG, nx, ny, order=order, motion=motion, scheme="legendre")
    gen = runtime.build_model(CONFIG, nx, ny, order=order, motion=motion, scheme="quadrature",
                              specialize=False)
    spe = runtime.build_model(CONFIG, nx, ny, order=order, motion=motion, scheme="quadrature",
                              specialize=True)
    assert (ref.scheme, gen.scheme, spe.scheme) == ("legendre", "quadrature", "quadrature")
    assert spe.specialized and not gen.specialized
    for seed in (0, 1):
        a, b, c = _all_outputs(ref, seed), _all_outputs(gen, seed), _all_outputs(spe, seed)
        for key in a:
            _close(b[key], a[key], 1e-13, f"generic {key}")
            _close(c[key], a[key], 1e-13, f"specialized {key}")


@pytest.mark.parametrize("order", ORDERS)
def test_beam_schemes_agree(order):
    beam = runtime.Beam(L=1.1, rhoA=2.5, EI=90.0)
    ref = runtime.build_model(Configuration(beam, HUB), 5, 1, order=order, scheme="legendre")
    spe = runtime.build_model(Configuration(beam, HUB), 5, 1, order=order, scheme="quadrature")
    a, c = _all_outputs(ref, 3), _all_outputs(spe, 3)
    for key in a:
        _close(c[key], a[key], 1e-13, key)


def test_scheme_chosen_by_operation_count():
    data = equations("plate")
    meta = variant_metadata("plate", tuple(data["orders"]["hoc"]))
    for nx, ny in ((3, 3), (3, 4), (5, 7), (8, 8)):
        ops = S.operation_counts(data, meta, nx, ny)
        assert ops["quadrature"]["free_mass_forces"] < ops["legendre"]["free_mass_forces"]
        assert S.choose(data, meta, nx, ny, "free") == "quadrature"
    # the Legendre count at the paper's size (35.8k FMAs) and the grid of its exact rule
    assert S.operation_counts(data, meta, 3, 4)["legendre"]["free_mass_forces"] == 35832
    assert S.grid(data, meta, 3, 4) == (9, 7)
    assert S.choose(data, meta, 3, 4, "free", "legendre") == "legendre"
    with pytest.raises(ValueError):
        S.choose(data, meta, 3, 4, "free", "simpson")


def test_scheme_environment_override(monkeypatch):
    monkeypatch.setenv("ROTPLATE_SCHEME", "legendre")
    m = runtime.build_model(CONFIG, 2, 2, order="hoc")
    assert m.scheme == "legendre" and not m.specialized
    monkeypatch.setenv("ROTPLATE_SCHEME", "quadrature")
    monkeypatch.setenv("ROTPLATE_SPECIALIZE", "1")             # a user's default
    m = runtime.build_model(CONFIG, 2, 3, order="hoc")
    assert m.scheme == "quadrature" and m.specialized
    monkeypatch.setenv("ROTPLATE_SPECIALIZE", "0")             # the test session's (conftest.py)
    m = runtime.build_model(CONFIG, 2, 3, order="hoc")
    assert m.scheme == "quadrature" and not m.specialized
    monkeypatch.delenv("ROTPLATE_SPECIALIZE")
    assert runtime.build_model(CONFIG, 2, 3, order="hoc").specialized


def test_gauss_grid_is_exact_and_minimal():
    """The grid integrates the pairings exactly with the fewest points: one
    point fewer in either direction breaks the quartic mass term."""
    nx, ny = 3, 4
    data = equations("plate")
    meta = variant_metadata("plate", tuple(data["orders"]["hoc"]))
    gx, gz = S.grid(data, meta, nx, ny)
    ref = runtime.build_model(CONFIG, nx, ny, order="hoc", scheme="legendre")
    q, qd, Om, _ = _state(ref.J, 5)
    M0 = ref.mass_matrix(q)
    for dgx, dgz, exact in ((0, 0, True), (-1, 0, False), (0, -1, False)):
        m = runtime.build_model(CONFIG, nx, ny, order="hoc", scheme="quadrature", specialize=False)
        m.struct.nqx, m.struct.nqz = gx + dgx, gz + dgz
        values = dict(PLATE.kernel_parameters(), R=HUB.R, J_oh=HUB.J_oh)
        tabs = S.tables(data, meta, nx, ny, values, gx + dgx, gz + dgz)
        tab = m.ffi.new("const double *[]", len(tabs))
        for k, t in enumerate(tabs):
            tab[k] = m.ffi.cast("const double *", t.ctypes.data)
        m.struct.tab = tab
        err = np.abs(m.mass_matrix(q) - M0).max() / np.abs(M0).max()
        assert (err < 1e-13) == exact, (dgx, dgz, err)


def _rhs(m, y):
    from runtime.transient.system import System
    import dataclasses
    from runtime.plumbing.resources import scenes_dir
    sc = runtime.load_scene(scenes_dir() / "torque60_foac.toml")
    sc = dataclasses.replace(sc, plate=PLATE, hub=HUB,
                             modes=dataclasses.replace(sc.modes, Nx=m.Nx, Ny=m.Ny),
                             motion=dataclasses.replace(sc.motion, q0=(), qd0=()))
    s = System(sc, m)
    code, d = s.rhs(0.3, y)
    return code, d, s.ctx.fail_pivot


@pytest.mark.parametrize("order", ("zero", "foac"))
def test_constant_mass_block_factored_once(order):
    """zero/foac: the modal mass block is constant; block elimination on the hub
    row gives the Cholesky solution, and a lost effective hub inertia is the
    failing pivot 0."""
    block = runtime.build_model(CONFIG, 4, 4, order=order)
    chol = runtime.build_model(CONFIG, 4, 4, order=order, solver="cholesky")
    assert (block.solver, chol.solver) == ("block", "cholesky")
    J = block.J
    rng = np.random.default_rng(2)
    y = np.r_[0.2, rng.normal(size=J) * 1e-3, 4.0, rng.normal(size=J) * 0.1]
    (c1, d1, _), (c2, d2, _) = _rhs(block, y), _rhs(chol, y)
    assert c1 == c2 == 0
    _close(d1, d2, 1e-12, "rhs")
    if order == "foac":                   # large deflection: q^T (C - M) q exceeds the hub inertia
        M = block.mass_matrix(y[1:J + 1] * 400)
        assert np.linalg.eigvalsh(M)[0] < 0
        y[1:J + 1] *= 400
        code, _, pivot = _rhs(block, y)
        assert (code, pivot) == (1, 0)
        assert _rhs(chol, y)[0] == 1


def test_hoc_mass_block_is_not_constant():
    m = runtime.build_model(CONFIG, 3, 3, order="hoc")
    assert m.solver == "cholesky"


@pytest.mark.parametrize("body", ("plate", "beam"))
def test_extended_structures_schemes_agree(body, motion="free"):
    """The extended structures (setting angle, tip body, damping: kernels at a
    point, running integrals from the centre line) in both schemes.  Free hub
    only: a prescribed variant's rows are the free variant's q rows
    (tests/test_extensions_kernels.py), and each extra scheme pair is two more
    compiles of the largest generated modules."""
    b = PLATE if body == "plate" else runtime.Beam(L=1.1, rhoA=2.5, EI=90.0)
    nx, ny = (3, 3) if body == "plate" else (4, 1)
    hub = runtime.Hub(R=0.3, J_oh=0.7, setting_angle=25.0)
    tip, damping = runtime.Tip(mass=0.4, inertia=0.01), runtime.Damping(stiffness_proportional=1e-4,
                                                                      mass_proportional=0.05)
    config = Configuration(b, hub, tip, damping)
    kw = dict(order="hoc", motion=motion)
    ref = runtime.build_model(config, nx, ny, scheme="legendre", **kw)
    spe = runtime.build_model(config, nx, ny, scheme="quadrature", **kw)
    assert ref.structure.endswith("_ext")
    for seed in (0, 1):
        a, c = _all_outputs(ref, seed), _all_outputs(spe, seed)
        for key in a:
            _close(c[key], a[key], 1e-13, key)
