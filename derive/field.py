"""Displacement fields and energy densities (docs/physics.md section 1, paper eqs. 1-3, 7-9).

Two levels:

* the *continuum* level is ordinary SymPy: the position of a mid-surface
  point in rotating axes, its inertial velocity ``r' = d r/dt + omega x r``,
  and the kinetic and strain energy densities, written with plain symbols
  for the field values (``w``, ``u_c``, their rates, second derivatives);
* the *modal* level (:class:`ModalField`) says what each field symbol is in
  terms of mode-indexed kernels and generalized coordinates, built from the
  deflection by derivatives, products and running integrals exactly as the
  continuum definitions read (``u_c = -1/2 int_0^x w_x^2 dx``).

A :class:`Structure` bundles both for one body (the plate; a beam is the same
with one coordinate), so that ``derive.lagrange`` works for any of them.

The extended fields ``plate_ext`` and ``beam_ext`` (``docs/physics_extensions.md``)
are the same bodies with the spin axis at a setting angle ``beta`` to the
plate (``omega = Omega (0, cos beta, sin beta)`` in plate axes), a rigid tip
body at the free edge's midpoint (:class:`PointBody`: its energy is the field
evaluated at that point) and a Rayleigh dissipation function; ``plate`` and
``beam`` are the paper's fields, kept as they are.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from . import kernels as K

# Coordinates on the unit square and physical parameters (SI units).
xi, zeta = sp.symbols("xi zeta", nonnegative=True)
a, b, h, rho, D, mu, R, J_oh = sp.symbols("a b h rho D mu R J_oh", positive=True)
# Extensions: cos and sin of the setting angle, tip mass and central moment of
# inertia, stiffness- and mass-proportional damping coefficients.
cb, sb = sp.symbols("cb sb", real=True)
m_t, I_t, c_K, c_M = sp.symbols("m_t I_t c_K c_M", nonnegative=True)
rhoA, EI = sp.symbols("rhoA EI", positive=True)          # beam: mass per length, bending stiffness
Omega, Omegadot, tau = sp.symbols("Omega Omegadot tau", real=True)

# Generalized coordinates in index form: q_i, their rates and accelerations.
q, qd, qdd = sp.IndexedBase("q"), sp.IndexedBase("qd"), sp.IndexedBase("qdd")
RATE = {"q": "qd", "qd": "qdd"}


@dataclass(frozen=True)
class ModalTerm:
    """``coef * K_{i1..ik}(xi, zeta) * v1[i1] * ... * vk[ik]`` (summed over indices).

    coef:    SymPy expression in the physical parameters.
    kernel:  a kernel of ``derive.kernels`` with ``rank == len(vars)``.
    vars:    names of the generalized-coordinate arrays, "q", "qd" or "qdd".
    """

    coef: sp.Expr
    kernel: tuple
    vars: tuple[str, ...]


@dataclass(frozen=True)
class ModalField:
    """A field as a sum of modal terms, with the operations the continuum
    definitions need.  ``order`` counts the deformation order (w -> 1)."""

    terms: tuple[ModalTerm, ...]

    def __mul__(self, other: "ModalField") -> "ModalField":
        return ModalField(tuple(ModalTerm(s.coef * o.coef, K.mul(s.kernel, o.kernel), s.vars + o.vars)
                                for s in self.terms for o in other.terms))

    def scaled(self, c) -> "ModalField":
        return ModalField(tuple(ModalTerm(c * t.coef, t.kernel, t.vars) for t in self.terms))

    def diff(self, var: str, length) -> "ModalField":
        """Derivative along a physical coordinate ``x = length * var``."""
        return ModalField(tuple(ModalTerm(t.coef / length, K.d(var, t.kernel), t.vars)
                                for t in self.terms))

    def running_integral(self, var: str, length) -> "ModalField":
        """``int_0^x (.) dx`` along ``x = length * var``."""
        return ModalField(tuple(ModalTerm(t.coef * length, K.rint(var, t.kernel), t.vars)
                                for t in self.terms))

    def rate(self) -> "ModalField":
        """Time derivative: product rule over the generalized coordinates."""
        out = []
        for t in self.terms:
            for pos, v in enumerate(t.vars):
                out.append(ModalTerm(t.coef, t.kernel, t.vars[:pos] + (RATE[v],) + t.vars[pos + 1:]))
        return ModalField(tuple(out))

    @property
    def deformation_order(self) -> int:
        return max(len(t.vars) for t in self.terms)


def deflection() -> ModalField:
    """``w = sum_j psi_j(xi, zeta) q_j`` (q in metres)."""
    return ModalField((ModalTerm(sp.Integer(1), K.PSI, ("q",)),))


@dataclass
class PointBody:
    """A rigid body attached at one point of a structure.

    name:        signature prefix of its energy monomials (``tip``, ``tip_rot``).
    kinetic:     its kinetic energy (not a density), in its own field symbols.
    dissipation: its share of the Rayleigh dissipation function (or 0).
    fields:      field symbol -> ModalField evaluated at the point.
    """

    name: str
    kinetic: sp.Expr
    dissipation: sp.Expr
    fields: dict[sp.Symbol, ModalField]


@dataclass
class Structure:
    """One flexible body on the hub: continuum energy densities and what each
    field symbol is in modal form.

    name:            identifier used for generated files ("plate", "beam").
    kinetic_density: kinetic energy per unit reference area, without the hub.
    strain_density:  strain energy per unit reference area.
    area_element:    ``dA / (dxi dzeta)`` (``a b`` for the plate).
    fields:          field symbol -> ModalField.
    kernel_names:    short names of kernels, for readable generated code.
    params:          physical parameters that appear, for the C model struct.
    markers:         symbols whose powers are part of an energy monomial's
                     signature (``cb``, ``sb``: the setting angle), so that
                     terms of different angular dependence are different effects.
    points:          rigid bodies at points (:class:`PointBody`).
    dissipation_density: Rayleigh dissipation function per unit reference area (or 0).
    """

    name: str
    kinetic_density: sp.Expr
    strain_density: sp.Expr
    area_element: sp.Expr
    fields: dict[sp.Symbol, ModalField]
    kernel_names: dict[tuple, str] = field(default_factory=dict)
    params: tuple[sp.Symbol, ...] = ()
    markers: tuple[sp.Symbol, ...] = ()
    points: tuple[PointBody, ...] = ()
    dissipation_density: sp.Expr = sp.Integer(0)


def rotating_frame_velocity(position: sp.Matrix, rates: sp.Matrix, axis=(0, 1, 0)) -> sp.Matrix:
    """Inertial velocity in rotating axes, ``r' = dr/dt + omega x r``, with the
    hub spinning about ``axis`` (in body axes): the y axis (``omega = Omega j``,
    paper eq. 7) unless a setting angle tilts it to ``(0, cos beta, sin beta)``."""
    omega = Omega * sp.Matrix(axis)
    return rates + omega.cross(position)


def plate() -> Structure:
    """The rotating cantilever thin plate of docs/physics.md section 1."""
    w, w_t = sp.symbols("w w_t")
    u_c, u_c_t, v_c, v_c_t = sp.symbols("u_c u_c_t v_c v_c_t")
    w_xx, w_yy, w_xy = sp.symbols("w_xx w_yy w_xy")
    x, y = a * xi, b * zeta

    # eq. 1: r = (R + x + u) i + (y + v) j + w k, in-plane stretch neglected
    position = sp.Matrix([R + x + u_c, y + v_c, w])
    rates = sp.Matrix([u_c_t, v_c_t, w_t])
    velocity = rotating_frame_velocity(position, rates)
    kinetic = sp.expand(rho * h / 2 * velocity.dot(velocity))
    strain = D / 2 * (w_xx**2 + 2 * mu * w_xx * w_yy + w_yy**2 + 2 * (1 - mu) * w_xy**2)

    wf = deflection()
    w_x, w_y = wf.diff("xi", a), wf.diff("zeta", b)
    # eq. 3: foreshortening by the deflection
    ucf = (w_x * w_x).running_integral("xi", a).scaled(sp.Rational(-1, 2))
    vcf = (w_y * w_y).running_integral("zeta", b).scaled(sp.Rational(-1, 2))
    fields = {
        w: wf, w_t: wf.rate(),
        u_c: ucf, u_c_t: ucf.rate(),
        v_c: vcf, v_c_t: vcf.rate(),
        w_xx: w_x.diff("xi", a), w_yy: w_y.diff("zeta", b), w_xy: w_x.diff("zeta", b),
    }
    names = {
        K.PSI: "psi",
        ucf.terms[0].kernel: "HX",
        vcf.terms[0].kernel: "HY",
        fields[w_xx].terms[0].kernel: "psi_xx",
        fields[w_yy].terms[0].kernel: "psi_yy",
        fields[w_xy].terms[0].kernel: "psi_xy",
    }
    return Structure("plate", kinetic, strain, a * b, fields, names,
                     params=(a, b, h, rho, D, mu, R, J_oh))


def beam() -> Structure:
    """A cantilever beam on the hub, deflecting in the plane of rotation
    (Chen, Zhang & Hong 2013): the plate's field without the y direction.

    Run with ``Ny = 1`` (the y basis is the constant 1, so every zeta
    integral is 1); ``a`` is the beam length, ``rhoA`` the mass per length,
    ``EI`` the bending stiffness.
    """
    w, w_t = sp.symbols("w w_t")
    u_c, u_c_t = sp.symbols("u_c u_c_t")
    w_xx = sp.Symbol("w_xx")
    x = a * xi
    position = sp.Matrix([R + x + u_c, 0, w])
    rates = sp.Matrix([u_c_t, 0, w_t])
    velocity = rotating_frame_velocity(position, rates)
    kinetic = sp.expand(rhoA / 2 * velocity.dot(velocity))
    strain = EI / 2 * w_xx**2
    wf = deflection()
    w_x = wf.diff("xi", a)
    ucf = (w_x * w_x).running_integral("xi", a).scaled(sp.Rational(-1, 2))
    fields = {w: wf, w_t: wf.rate(), u_c: ucf, u_c_t: ucf.rate(), w_xx: w_x.diff("xi", a)}
    names = {K.PSI: "psi", ucf.terms[0].kernel: "HX", fields[w_xx].terms[0].kernel: "psi_xx"}
    return Structure("beam", kinetic, strain, a, fields, names, params=(a, rhoA, EI, R, J_oh))


# --------------------------------------------------------------------------
# Extended fields: setting angle, tip body, structural damping


def _canonical_angles(expr: sp.Expr) -> sp.Expr:
    """``expr`` with every group of terms that differ only in their powers of
    ``cb``, ``sb`` written as ONE monomial in them, using ``cb^2 + sb^2 = 1``
    (e.g. ``X^2 (cb^2 + sb^2) -> X^2``), so that a term's angular dependence is
    a single product ``cos(beta)^i sin(beta)^j`` (its signature markers)."""
    groups: dict = {}
    for term in sp.Add.make_args(sp.expand(expr)):
        num, rest = term.as_coeff_Mul()
        powers = rest.as_powers_dict()
        i, j = int(powers.get(cb, 0)), int(powers.get(sb, 0))
        key = sp.expand(rest / (cb**i * sb**j))
        groups[key] = groups.get(key, 0) + num * cb**i * sb**j
    out = 0
    relation = cb**2 + sb**2 - 1
    for key, p in groups.items():
        p = sp.expand(p)
        if p == 0:
            continue
        if len(sp.Add.make_args(p)) > 1:
            for gens in ((sb, cb), (cb, sb)):
                r = sp.expand(sp.reduced(p, [relation], *gens, order="lex")[1])
                if len(sp.Add.make_args(r)) == 1:
                    p = r
                    break
            else:
                raise AssertionError(f"angular factor {p} of {key} is not a single monomial")
        out += p * key
    return sp.expand(out)


def _tip_bodies(position, at_tip: dict, plate: bool) -> tuple[PointBody, ...]:
    """Tip mass ``m_t`` at ``position`` (its translation) and the tip body's central
    moment ``I_t`` (its rotation: hub spin plus the small rotation of the
    material at the attachment, ``phi = (w_y, -w_x, 0)`` in plate axes).

    ``at_tip``: {symbol: ModalField} of the fields at the point (``w``, ``w_t``,
    ``u_c``, ``u_c_t``, the slope rates ``w_x_t`` and, for the plate, ``w_y_t``).
    The tip body's inertia is taken isotropic (the same moment about every axis
    through its centre), so its rotational energy is ``I_t/2 |omega + phi_t|^2``.
    """
    w_t, u_c_t, w_x_t, w_y_t = sp.symbols("w_t u_c_t w_x_t w_y_t")
    axis = (0, cb, sb)
    vel = rotating_frame_velocity(sp.Matrix(position), sp.Matrix([u_c_t, 0, w_t]), axis)
    names = {"w", "w_t", "u_c", "u_c_t"}
    mass = PointBody("tip", _canonical_angles(m_t / 2 * vel.dot(vel)), sp.expand(c_M * m_t / 2 * w_t**2),
                     {k: v for k, v in at_tip.items() if str(k) in names})
    phi_t = sp.Matrix([w_y_t if plate else 0, -w_x_t, 0])
    spin = Omega * sp.Matrix(axis) + phi_t
    rot = PointBody("tip_rot", _canonical_angles(I_t / 2 * spin.dot(spin)),
                    sp.expand(c_M * I_t / 2 * phi_t.dot(phi_t)),
                    {k: v for k, v in at_tip.items() if str(k) in ("w_x_t", "w_y_t")})
    return mass, rot


def _at_point(f: ModalField, **where) -> ModalField:
    """A modal field evaluated at a point: ``xi = 1``, ``zeta = 1/2`` ..."""
    out = []
    for t in f.terms:
        k = t.kernel
        for var, value in where.items():
            k = K.at(var, value, k)
        out.append(ModalTerm(t.coef, k, t.vars))
    return ModalField(tuple(out))


def plate_ext() -> Structure:
    """The plate of docs/physics.md section 1 with the extensions of docs/physics_extensions.md.

    * y is measured from the centre line (the plate's own radial axis x, about
      which it is set): ``y = b (zeta - 1/2)``; the lateral foreshortening is
      measured from the centre line too, ``v_c = -1/2 int_{b/2}^{y} w_eta^2``
      (edge coordinates), so a plate symmetric about its centre line responds
      symmetrically;
    * the spin axis in plate axes is ``(0, cos beta, sin beta)``: ``beta = 0`` is
      the paper's arrangement, ``beta = 90`` degrees puts the plate in the plane
      of rotation;
    * a rigid tip body (mass ``m_t``, central moment ``I_t``) at ``x = a`` on
      the centre line, its energy the field evaluated there;
    * the Rayleigh dissipation function ``c_K D/2 (w_xx_t^2 + 2 mu w_xx_t w_yy_t
      + w_yy_t^2 + 2 (1 - mu) w_xy_t^2) + c_M rho h/2 w_t^2`` (Kelvin-Voigt on
      the bending strain rates, and on the deflection rate).
    """
    w, w_t = sp.symbols("w w_t")
    u_c, u_c_t, v_c, v_c_t = sp.symbols("u_c u_c_t v_c v_c_t")
    w_xx, w_yy, w_xy = sp.symbols("w_xx w_yy w_xy")
    w_xx_t, w_yy_t, w_xy_t = sp.symbols("w_xx_t w_yy_t w_xy_t")
    x, y = a * xi, b * (zeta - sp.Rational(1, 2))

    position = sp.Matrix([R + x + u_c, y + v_c, w])
    rates = sp.Matrix([u_c_t, v_c_t, w_t])
    velocity = rotating_frame_velocity(position, rates, (0, cb, sb))
    kinetic = _canonical_angles(rho * h / 2 * velocity.dot(velocity))
    strain = D / 2 * (w_xx**2 + 2 * mu * w_xx * w_yy + w_yy**2 + 2 * (1 - mu) * w_xy**2)
    dissipation = (c_K * D / 2 * (w_xx_t**2 + 2 * mu * w_xx_t * w_yy_t + w_yy_t**2 + 2 * (1 - mu) * w_xy_t**2)
                   + c_M * rho * h / 2 * w_t**2)

    wf = deflection()
    w_x, w_y = wf.diff("xi", a), wf.diff("zeta", b)
    ucf = (w_x * w_x).running_integral("xi", a).scaled(sp.Rational(-1, 2))
    vcf = ModalField(tuple(ModalTerm(t.coef * b, K.rint_from("zeta", sp.Rational(1, 2), t.kernel), t.vars)
                           for t in (w_y * w_y).terms)).scaled(sp.Rational(-1, 2))
    wxx, wyy, wxy = w_x.diff("xi", a), w_y.diff("zeta", b), w_x.diff("zeta", b)
    fields = {
        w: wf, w_t: wf.rate(),
        u_c: ucf, u_c_t: ucf.rate(),
        v_c: vcf, v_c_t: vcf.rate(),
        w_xx: wxx, w_yy: wyy, w_xy: wxy,
        w_xx_t: wxx.rate(), w_yy_t: wyy.rate(), w_xy_t: wxy.rate(),
    }
    tip = dict(xi=1, zeta=sp.Rational(1, 2))
    at_tip = {w: _at_point(wf, **tip), w_t: _at_point(wf.rate(), **tip),
              u_c: _at_point(ucf, **tip), u_c_t: _at_point(ucf.rate(), **tip),
              sp.Symbol("w_x_t"): _at_point(w_x.rate(), **tip), sp.Symbol("w_y_t"): _at_point(w_y.rate(), **tip)}
    # the tip is on the centre line: y = 0 and v_c = 0 there
    points = _tip_bodies((R + a + u_c, 0, w), at_tip, plate=True)
    names = {
        K.PSI: "psi",
        ucf.terms[0].kernel: "HX",
        vcf.terms[0].kernel: "HYc",
        wxx.terms[0].kernel: "psi_xx",
        wyy.terms[0].kernel: "psi_yy",
        wxy.terms[0].kernel: "psi_xy",
        at_tip[w].terms[0].kernel: "tip_psi",
        at_tip[u_c].terms[0].kernel: "tip_HX",
        at_tip[sp.Symbol("w_x_t")].terms[0].kernel: "tip_psi_x",
        at_tip[sp.Symbol("w_y_t")].terms[0].kernel: "tip_psi_y",
    }
    return Structure("plate_ext", kinetic, strain, a * b, fields, names,
                     params=(a, b, h, rho, D, mu, R, J_oh, cb, sb, m_t, I_t, c_K, c_M),
                     markers=(cb, sb), points=points, dissipation_density=dissipation)


def beam_ext() -> Structure:
    """The beam of :func:`beam` with the extensions of :func:`plate_ext`: setting
    angle (the beam has no width, so only the ``cos beta`` factors of the spin
    softening and the Coriolis terms change: ``beta = 90`` is the flapwise
    beam), tip body at ``x = L`` and damping ``c_K EI/2 w_xx_t^2 + c_M rhoA/2 w_t^2``."""
    w, w_t = sp.symbols("w w_t")
    u_c, u_c_t = sp.symbols("u_c u_c_t")
    w_xx, w_xx_t = sp.symbols("w_xx w_xx_t")
    x = a * xi
    position = sp.Matrix([R + x + u_c, 0, w])
    rates = sp.Matrix([u_c_t, 0, w_t])
    velocity = rotating_frame_velocity(position, rates, (0, cb, sb))
    kinetic = _canonical_angles(rhoA / 2 * velocity.dot(velocity))
    strain = EI / 2 * w_xx**2
    dissipation = c_K * EI / 2 * w_xx_t**2 + c_M * rhoA / 2 * w_t**2
    wf = deflection()
    w_x = wf.diff("xi", a)
    ucf = (w_x * w_x).running_integral("xi", a).scaled(sp.Rational(-1, 2))
    wxx = w_x.diff("xi", a)
    fields = {w: wf, w_t: wf.rate(), u_c: ucf, u_c_t: ucf.rate(), w_xx: wxx, w_xx_t: wxx.rate()}
    at_tip = {w: _at_point(wf, xi=1), w_t: _at_point(wf.rate(), xi=1),
              u_c: _at_point(ucf, xi=1), u_c_t: _at_point(ucf.rate(), xi=1),
              sp.Symbol("w_x_t"): _at_point(w_x.rate(), xi=1)}
    points = _tip_bodies((R + a + u_c, 0, w), at_tip, plate=False)
    names = {K.PSI: "psi", ucf.terms[0].kernel: "HX", wxx.terms[0].kernel: "psi_xx",
             at_tip[w].terms[0].kernel: "tip_psi", at_tip[u_c].terms[0].kernel: "tip_HX",
             at_tip[sp.Symbol("w_x_t")].terms[0].kernel: "tip_psi_x"}
    return Structure("beam_ext", kinetic, strain, a, fields, names,
                     params=(a, rhoA, EI, R, J_oh, cb, sb, m_t, I_t, c_K, c_M),
                     markers=(cb, sb), points=points, dissipation_density=dissipation)
