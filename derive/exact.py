"""The geometrically exact order: inextensible kinematics along the span, no truncation in the deflection.

The polynomial orders (``zero``, ``foac``, ``hoc``) describe the deflection
``w`` and its foreshortening ``u_c = -1/2 int w_x^2``, truncated at second
order in the deformation.  The exact order describes each fibre along the
span by its *section angle* ``phi(x, y, t)`` instead, and the position of a
point by integrating the unit tangent along the fibre (the fibre neither
stretches nor shears):

    r(x, y) = (R + X, y, Z)            in the rotating axes (spin axis y),
    X(x, y) = int_0^x cos(phi) dx'      (the span position, foreshortened exactly),
    Z(x, y) = int_0^x sin(phi) dx'      (the deflection in the plane of rotation),
    phi     = sum_j chi_j(xi, zeta) q_j,   chi_j = d psi_j / dx,

so that ``Z = sum_j psi_j q_j + O(q^3)`` and ``X = x - 1/2 int phi^2 + O(q^4)``:
the generalized coordinates mean what they mean in the other orders, and
the exact order agrees with ``hoc`` to second order in the deformation.
The curvature along the span is ``phi_x = sum_j psi_j,xx q_j`` exactly, so the
bending energy of a fibre is the same quadratic form as the other orders'
(``bending_stiffness``, with ``w_yy`` and the twist ``w_xy = phi_y`` linear in
``q``: the width bending and the twist stay at the first order); the lateral
foreshortening is kept at the ``hoc`` level (``foreshortening_inertia_y``).

What SymPy derives here, for any mode count (the fields are symbols at one
point, never expanded over modes):

* the rates of the running-integral fields from their integrands:
  ``Xdot = int -sin(phi) phidot``, ``Xddot = int (-cos(phi) phidot^2 - sin(phi) phiddot)``,
  ..., and their variations ``dX(x)/dq_k = int -sin(phi) chi_k``;
* the kinetic energy density ``m/2 |r' + Omega j x r|^2`` (``m = rho h`` or
  ``rho A``), split into physical effects by the power of ``Omega``;
* per effect, Lagrange's equations in field form: the hub momentum density
  ``p = dT/dOmega`` and its time derivative (the theta row), and for each
  position field ``F`` the Euler-Lagrange expression ``E_F = d/dt dT/dFdot -
  dT/dF`` (the q rows are ``sum_F int E_F dF/dq_k``), each split into the part
  proportional to the accelerations (the mass matrix) and the rest (the
  forces).

The code generator (``derive/codegen.py``, ``templates/exact.h.j2``) evaluates
these point-wise expressions at a composite Gauss grid along the span
(running integrals by each element's exact polynomial integration matrix)
and a Gauss grid across the width, and contracts them with the modes: the
mass matrix costs ``O(J^2 P)``, the forces ``O(J P)``.
"""
from __future__ import annotations

import sympy as sp

from . import kernels as K
from .field import (D, EI, J_oh, Omega, Omegadot, R, Structure, a, b, deflection, h, mu, rho, rhoA,
                    rotating_frame_velocity)

#: Point-wise symbols: the section angle and its rates at a point.
phi, phid, phidd = sp.symbols("phi phid phidd", real=True)
#: The position fields (running integrals along the span) and their rates;
#: ``*dd0`` is the part of the second rate without the angular accelerations.
X, Z = sp.symbols("X Z", real=True)
Xd, Zd, Xdd, Zdd, Xdd0, Zdd0 = sp.symbols("Xd Zd Xdd Zdd Xdd0 Zdd0", real=True)
#: Mass per unit reference area (plate: rho h; beam: rhoA per unit length).
m = sp.Symbol("m", positive=True)

FIELDS = ("X", "Z")
_F = {"X": X, "Z": Z}
_FD = {"X": Xd, "Z": Zd}
_FDD = {"X": Xdd, "Z": Zdd}
_FDD0 = {"X": Xdd0, "Z": Zdd0}
#: The unit tangent of a fibre: what each position field integrates.
TANGENT = {"X": sp.cos(phi), "Z": sp.sin(phi)}

#: Effects of the exact kinetic energy, by the power of Omega in the monomials.
EFFECT_OF_POWER = {0: "exact_relative_inertia", 1: "exact_spin_coupling", 2: "exact_centrifugal"}


def field_integrands() -> dict[str, dict[str, sp.Expr]]:
    """For each position field ``F = int g(phi)``: the integrands of ``F``, of its rate
    ``Fd``, of the acceleration-free part of its second rate ``Fdd0``, and of its
    variation per unit ``q_k`` divided by ``chi_k`` (``dF``).  Derived by the chain
    rule with ``phi`` a function of time."""
    t = sp.Symbol("t")
    f = sp.Function("f")(t)
    out = {}
    for name, g in TANGENT.items():
        gt = g.subs(phi, f)
        d1 = sp.diff(gt, t)
        d2 = sp.diff(gt, t, 2)
        rates = {sp.Derivative(f, (t, 2)): phidd, sp.Derivative(f, t): phid}
        d1 = d1.subs(rates).subs(f, phi)
        d2 = sp.expand(d2.subs(rates).subs(f, phi))
        dF = sp.diff(g, phi)                     # dF/dq_k = int dF(phi) chi_k
        if sp.simplify(d1 - dF * phid) != 0:
            raise AssertionError(f"the rate of {name} is not its variation times phidot")
        mass, rest = d2.coeff(phidd), d2.subs(phidd, 0)
        if sp.simplify(mass - dF) != 0:
            raise AssertionError(f"the acceleration part of {name}'s second rate is not its variation")
        out[name] = {"F": g, "Fd": sp.expand(d1), "Fdd0": rest, "dF": dF}
    return out


def kinetic_density() -> sp.Expr:
    """``m/2 |v|^2`` with ``v = r' + Omega j x r``, ``r = (R + X, 0, Z)`` (the y
    coordinate of a plate point does not enter: the spin axis is y)."""
    velocity = rotating_frame_velocity(sp.Matrix([R + X, 0, Z]), sp.Matrix([Xd, 0, Zd]))
    return sp.expand(m / 2 * velocity.dot(velocity))


def effect_densities() -> dict[str, sp.Expr]:
    """The kinetic density split into the exact order's effects (by the power of Omega)."""
    T = sp.Poly(kinetic_density(), Omega)
    out = {}
    for (power,), coef in T.terms():
        out[EFFECT_OF_POWER[power]] = sp.expand(coef * Omega ** power)
    return {e: out[e] for e in EFFECT_OF_POWER.values() if e in out}


def _ddt(expr: sp.Expr) -> sp.Expr:
    """Total time derivative of a point-wise expression in the position fields."""
    out = sp.diff(expr, Omega) * Omegadot
    for fa in FIELDS:
        out += sp.diff(expr, _F[fa]) * _FD[fa] + sp.diff(expr, _FD[fa]) * _FDD[fa]
    return sp.expand(out)


def lagrange(density: sp.Expr) -> dict:
    """Lagrange's equations of one effect in field form.

    Returns the point-wise expressions (``sympy``) of: ``T`` (the density),
    ``p`` (hub momentum density ``dT/dOmega``), ``M00`` (``dp/dOmega``: the
    theta row's Omegadot coefficient), ``M0`` (per field: ``dp/dFd``, the
    coefficient of ``Fdd`` in the theta row), ``R0`` (the theta row's rest, with
    ``Fdd`` replaced by ``Fdd0``), and per field ``Mq`` (``{field: coefficient of
    its Fdd}`` in ``E_F``), ``Mq0`` (its Omegadot coefficient) and ``Rq`` (the rest,
    ``Fdd -> Fdd0``).  Checks that the mass matrix is symmetric:
    ``Mq0[F] = M0[F]`` and ``Mq[F][G] = Mq[G][F]``, constant in the state."""
    T = density
    p = sp.expand(sp.diff(T, Omega))
    dp = _ddt(p)
    out = {"T": T, "p": p, "M00": sp.expand(dp.coeff(Omegadot)),
           "M0": {fa: sp.expand(dp.coeff(_FDD[fa])) for fa in FIELDS}}
    rest0 = dp.subs(Omegadot, 0)
    for fa in FIELDS:
        rest0 = rest0.subs(_FDD[fa], 0)
    out["R0"] = sp.expand(rest0 + sum(out["M0"][fa] * _FDD0[fa] for fa in FIELDS))
    out["Mq"], out["Mq0"], out["Rq"] = {}, {}, {}
    for fa in FIELDS:
        E = sp.expand(_ddt(sp.diff(T, _FD[fa])) - sp.diff(T, _F[fa]))
        out["Mq"][fa] = {fb: sp.expand(E.coeff(_FDD[fb])) for fb in FIELDS}
        out["Mq0"][fa] = sp.expand(E.coeff(Omegadot))
        rest = E.subs(Omegadot, 0)
        for fb in FIELDS:
            rest = rest.subs(_FDD[fb], 0)
        out["Rq"][fa] = sp.expand(rest + sum(out["Mq"][fa][fb] * _FDD0[fb] for fb in FIELDS))
        if sp.simplify(out["Mq0"][fa] - out["M0"][fa]) != 0:
            raise AssertionError(f"the mass matrix is not symmetric: theta-{fa} coupling")
    for fa in FIELDS:
        for fb in FIELDS:
            c = out["Mq"][fa][fb]
            if sp.simplify(c - out["Mq"][fb][fa]) != 0 or c.free_symbols & ({Omega} | set(_F.values()) | set(_FD.values())):
                raise AssertionError(f"the field mass {fa}{fb} is not a symmetric constant: {c}")
    return out


def derive_exact() -> dict:
    """Everything the code generator needs, as SymPy expressions: the field
    integrands and, per effect, the point-wise Lagrange expressions."""
    return {"integrands": field_integrands(),
            "effects": {e: lagrange(T) for e, T in effect_densities().items()}}


# --------------------------------------------------------------------------
# plain data (generated/<structure>_equations.json, "exact" block)


def _c(expr: sp.Expr) -> str:
    """C code of a point-wise expression; ``cos(phi)``, ``sin(phi)`` as the locals ``cphi``, ``sphi``."""
    e = sp.expand(expr).subs({sp.cos(phi): sp.Symbol("cphi"), sp.sin(phi): sp.Symbol("sphi")})
    return sp.ccode(e)


def to_data(mass_symbol: sp.Expr, area: sp.Expr) -> dict:
    """The exact order's block of the equations' data: ``integrands`` (C code per
    field: ``F``, ``Fd``, ``Fdd0``, ``dF`` in ``cphi``, ``sphi``, ``phid``),
    ``effects`` (per effect, C code of every point-wise expression of
    :func:`lagrange` with ``m`` the structure's mass per unit reference area
    ``mass_symbol``), ``area`` (the reference area element ``dA / (dxi dzeta)``)
    and the SymPy text of each expression for the record."""
    d = derive_exact()
    sub = {m: mass_symbol}

    def code(e):
        return _c(e.subs(sub))

    effects = {}
    for name, ex in d["effects"].items():
        effects[name] = {
            "T": code(ex["T"]), "p": code(ex["p"]), "M00": code(ex["M00"]), "R0": code(ex["R0"]),
            "M0": {fa: code(ex["M0"][fa]) for fa in FIELDS},
            "Mq": {fa: {fb: code(ex["Mq"][fa][fb]) for fb in FIELDS} for fa in FIELDS},
            "Rq": {fa: code(ex["Rq"][fa]) for fa in FIELDS},
            "text": {"T": str(ex["T"].subs(sub)), "p": str(ex["p"].subs(sub))},
        }
    integrands = {fa: {k: _c(v) for k, v in ig.items()} for fa, ig in d["integrands"].items()}
    return {"fields": list(FIELDS), "integrands": integrands, "effects": effects, "area": sp.ccode(area),
            "mass": sp.ccode(mass_symbol)}


# --------------------------------------------------------------------------
# the polynomial part of the exact structures (derive.lagrange derives it)


def plate_exact() -> Structure:
    """The terms of the exact plate that are polynomial in ``q``: the bending energy
    (``phi_x = w_xx``, ``w_yy`` and the twist ``phi_y = w_xy``: the same quadratic
    form as the plate's) and the kinetic energy of the lateral foreshortening
    ``rho h/2 v_c_t^2`` (``v_c = -1/2 int_0^y w_eta^2``, as in ``hoc``).  The hub
    inertia is added by the derivation; the rest of the kinetic energy is the
    exact kinematics of this module (:func:`to_data`)."""
    v_c_t = sp.Symbol("v_c_t")
    w_xx, w_yy, w_xy = sp.symbols("w_xx w_yy w_xy")
    kinetic = sp.expand(rho * h / 2 * v_c_t ** 2)
    strain = D / 2 * (w_xx**2 + 2 * mu * w_xx * w_yy + w_yy**2 + 2 * (1 - mu) * w_xy**2)
    wf = deflection()
    w_x, w_y = wf.diff("xi", a), wf.diff("zeta", b)
    vcf = (w_y * w_y).running_integral("zeta", b).scaled(sp.Rational(-1, 2))
    fields = {v_c_t: vcf.rate(), w_xx: w_x.diff("xi", a), w_yy: w_y.diff("zeta", b), w_xy: w_x.diff("zeta", b)}
    names = {K.PSI: "psi", vcf.terms[0].kernel: "HY", fields[w_xx].terms[0].kernel: "psi_xx",
             fields[w_yy].terms[0].kernel: "psi_yy", fields[w_xy].terms[0].kernel: "psi_xy"}
    return Structure("plate_exact", kinetic, strain, a * b, fields, names,
                     params=(a, b, h, rho, D, mu, R, J_oh))


def beam_exact() -> Structure:
    """The polynomial terms of the exact beam: its bending energy ``EI/2 phi_x^2``
    (the curvature ``phi_x = sum psi_j,xx q_j`` is exact)."""
    w_xx = sp.Symbol("w_xx")
    wf = deflection()
    wxx = wf.diff("xi", a).diff("xi", a)
    fields = {w_xx: wxx}
    names = {K.PSI: "psi", wxx.terms[0].kernel: "psi_xx"}
    return Structure("beam_exact", sp.Integer(0), EI / 2 * w_xx ** 2, a, fields, names,
                     params=(a, rhoA, EI, R, J_oh))


#: The exact structures: mass per unit reference area and the reference area element.
EXACT_STRUCTURES = {"plate_exact": (plate_exact, rho * h, a * b), "beam_exact": (beam_exact, rhoA, a)}
