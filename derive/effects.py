"""Physical effects and model orders (docs/physics.md section 2).

Every monomial of the kinetic energy density ``rho h r'.r'/2`` and of the strain
energy density is a product of field factors (``w``, ``w_t``, ``u_c``,
``u_c_t``, ``v_c_t``, second derivatives of ``w``) times powers of ``Omega`` and
of the position ``R + x``.  The *signature* of a monomial is the sorted tuple
of its field factors.  This table names the physical effect each signature
represents; the derivation (``derive.lagrange``) tags every term of ``M(q)``
and ``Q`` with the effect of the energy monomial it came from, and checks that
the deformation order it computes (``w`` counts 1, ``u_c``/``v_c`` count 2)
agrees with the model order stated here.

Model orders are nested: ``zero`` is a subset of ``foac``, which is a subset of
``hoc``.  An effect is kept by an order when its ``order`` is that order or a
lower one.  The ``exact`` order is another displacement field
(``derive/exact.py``: the section angle along the span, the position by
integrating the unit tangent), derived into its own structures
(``plate_exact``, ``beam_exact``): its kinetic effects (``exact_*``) replace the
polynomial ones, and it shares with the others the bending energy (the
curvature along the span is exact there), the hub inertia and, for the plate,
the lateral foreshortening at the ``hoc`` level.  ``effects_of_order("exact")``
is, as for every order, restricted to the effects its structure has.

Extensions (``docs/physics_extensions.md``): the same catalog names the terms
of the extended fields (``derive.field.plate_ext`` / ``beam_ext``): the setting
angle (the spin axis ``(0, cos beta, sin beta)`` in plate axes; the markers
``cb``, ``sb`` of a signature are the powers of ``cos beta`` and ``sin beta``
in the monomial's coefficient, so that every effect's coefficient vanishes as
a whole at ``beta = 0`` or ``90`` degrees or not at all), a rigid tip body
(signatures of its point energies start with ``tip`` or ``tip_rot``) and
structural damping (energy ``R``: the Rayleigh dissipation function).  An
extension effect belongs to a *family* (``setting_angle``, ``tip``,
``damping``) and is only in a model whose scene asks for that family: the
model orders alone (``effects_of_order(order)``) are the paper's.
"""
from __future__ import annotations

from dataclasses import dataclass

#: Model orders from lowest to highest fidelity (``exact``: its own structures, see above).
ORDERS = ("zero", "foac", "hoc", "exact")
#: Orders whose kinematics is a structure of its own (``<body>_exact``).
OWN_STRUCTURE = ("exact",)


@dataclass(frozen=True)
class Effect:
    """One physical effect: a group of energy monomials.

    name:        identifier used in scenes, kernels and metadata.
    order:       lowest model order that keeps it (one of ``ORDERS``).
    energy:      ``"T"`` (kinetic), ``"U"`` (strain) or ``"R"`` (Rayleigh dissipation).
    signatures:  field-factor signatures of the monomials it groups.
    symbol:      the paper's coefficient-array name (eqs. 12-16).
    description: one line, for ``runtime explain`` and the docs.
    core:        cannot be removed from a model (without it the model is void).
    family:      extension family (``FAMILIES``) or None for the paper's effects.
    """

    name: str
    order: str
    energy: str
    signatures: tuple[tuple[str, ...], ...]
    symbol: str
    description: str
    core: bool = False
    family: str | None = None


#: Extension families: what a scene asks for to get the effects of each.
FAMILIES = ("setting_angle", "tip", "damping")

EFFECTS: dict[str, Effect] = {e.name: e for e in (
    Effect("hub_inertia", "zero", "T", (("hub",),), "J_oh",
           "moment of inertia of the rigid hub, 1/2 J_oh Omega^2", core=True),
    Effect("rigid_body_inertia", "zero", "T", ((),), "J1",
           "inertia of the undeformed body about the axis, Omega^2 (R+x)^2", core=True),
    Effect("deflection_inertia", "zero", "T", (("w_t", "w_t"),), "M",
           "transverse kinetic energy of the deflection, w_t^2", core=True),
    Effect("rigid_elastic_coupling", "zero", "T", (("w_t",), ("cb", "w_t")), "S",
           "coupling of hub spin and deflection rate, -2 Omega (R+x) w_t", core=True),
    Effect("spin_softening", "zero", "T", (("w", "w"), ("cb", "cb", "w", "w")), "M",
           "centrifugal softening in the plane of rotation and hub-inertia gain, Omega^2 w^2"),
    Effect("bending_stiffness", "zero", "U", (("w_xx", "w_xx"), ("w_xx", "w_yy"),
                                              ("w_yy", "w_yy"), ("w_xy", "w_xy")), "K^B",
           "Kirchhoff bending strain energy", core=True),
    Effect("centrifugal_stiffening", "foac", "T", (("u_c",),), "C",
           "dynamic stiffening by foreshortening in the centrifugal field, 2 Omega^2 (R+x) u_c"),
    Effect("foreshortening_coriolis", "hoc", "T", (("u_c_t", "w"), ("u_c", "w_t"),
                                                   ("cb", "u_c_t", "w"), ("cb", "u_c", "w_t")), "E",
           "Coriolis coupling of deflection and foreshortening, 2 Omega (w u_c_t - w_t u_c)"),
    Effect("foreshortening_centrifugal", "hoc", "T", (("u_c", "u_c"),), "G^X",
           "centrifugal energy of the foreshortening, Omega^2 u_c^2"),
    Effect("foreshortening_inertia_x", "hoc", "T", (("u_c_t", "u_c_t"),), "G^X",
           "kinetic energy of the axial foreshortening motion, u_c_t^2"),
    Effect("foreshortening_inertia_y", "hoc", "T", (("v_c_t", "v_c_t"),), "G^Y",
           "kinetic energy of the lateral foreshortening motion, v_c_t^2"),
    # -- setting angle beta: the centrifugal field across the width (plate only)
    Effect("width_rigid_inertia", "zero", "T", (("sb", "sb"),), "J1^Y",
           "inertia of the undeformed width about the tilted spin axis, Omega^2 sin(beta)^2 y^2",
           family="setting_angle"),
    Effect("centrifugal_twist", "zero", "T", (("cb", "sb", "w"),), "F^T",
           "centrifugal (propeller) moment on the set plate, -2 Omega^2 sin(beta) cos(beta) y w",
           family="setting_angle"),
    Effect("width_centrifugal_stiffening", "foac", "T", (("sb", "sb", "v_c"),), "C^Y",
           "stiffening by the lateral foreshortening in the centrifugal field across the width, "
           "2 Omega^2 sin(beta)^2 y v_c", family="setting_angle"),
    Effect("in_plane_coriolis", "foac", "T", (("sb", "v_c_t"), ("sb", "u_c_t")), "D^Y",
           "Coriolis coupling of the hub with the in-plane foreshortening motion, "
           "2 Omega sin(beta) ((R+x) v_c_t - y u_c_t)", family="setting_angle"),
    Effect("width_foreshortening_centrifugal", "hoc", "T", (("sb", "sb", "v_c", "v_c"),), "G^YY",
           "centrifugal energy of the lateral foreshortening, Omega^2 sin(beta)^2 v_c^2",
           family="setting_angle"),
    Effect("centrifugal_twist_foreshortening", "hoc", "T", (("cb", "sb", "v_c", "w"),), "E^T",
           "centrifugal coupling of lateral foreshortening and deflection, "
           "-2 Omega^2 sin(beta) cos(beta) v_c w", family="setting_angle"),
    Effect("in_plane_coriolis_foreshortening", "hoc", "T", (("sb", "u_c", "v_c_t"), ("sb", "u_c_t", "v_c")),
           "G^XY", "Coriolis coupling of the two foreshortenings, 2 Omega sin(beta) (u_c v_c_t - v_c u_c_t)",
           family="setting_angle"),
    # -- the exact order (derive/exact.py): position fields X = int cos(phi), Z = int sin(phi)
    Effect("exact_relative_inertia", "exact", "T", (("exact", "Xd", "Xd"), ("exact", "Zd", "Zd")), "M^ex",
           "kinetic energy of the motion relative to the rotating axes, m/2 (Xd^2 + Zd^2): deflection and "
           "foreshortening without truncation", core=True),
    Effect("exact_spin_coupling", "exact", "T", (("exact", "Omega", "Xd", "Z"), ("exact", "Omega", "X", "Zd")), "S^ex",
           "coupling of hub spin and the relative motion (Coriolis, transport), m Omega (Z Xd - (R + X) Zd)",
           core=True),
    Effect("exact_centrifugal", "exact", "T", (("exact", "Omega", "Omega", "X", "X"), ("exact", "Omega", "Omega", "Z", "Z")),
           "C^ex", "centrifugal energy of the deformed body, m/2 Omega^2 ((R + X)^2 + Z^2): rigid inertia, "
           "stiffening and softening without truncation", core=True),
    # -- rigid tip body at the free edge's midpoint: mass m_t, central moment I_t
    Effect("tip_inertia", "zero", "T", (("tip",), ("tip", "w_t", "w_t")), "m_t",
           "tip mass: rigid inertia m_t (R+a)^2 Omega^2 and transverse kinetic energy m_t w_t^2",
           family="tip"),
    Effect("tip_rigid_elastic_coupling", "zero", "T", (("cb", "tip", "w_t"),), "S^t",
           "coupling of hub spin and tip deflection rate, -2 m_t Omega cos(beta) (R+a) w_t",
           family="tip"),
    Effect("tip_spin_softening", "zero", "T", (("cb", "cb", "tip", "w", "w"),), "M^t",
           "centrifugal softening of the tip mass, m_t Omega^2 cos(beta)^2 w^2", family="tip"),
    Effect("tip_centrifugal_stiffening", "foac", "T", (("tip", "u_c"),), "C^t",
           "stiffening by the tip mass's centrifugal force, 2 m_t Omega^2 (R+a) u_c", family="tip"),
    Effect("tip_foreshortening_coriolis", "hoc", "T", (("cb", "tip", "u_c_t", "w"), ("cb", "tip", "u_c", "w_t")),
           "E^t", "Coriolis coupling of the tip's deflection and foreshortening, "
           "2 m_t Omega cos(beta) (w u_c_t - w_t u_c)", family="tip"),
    Effect("tip_foreshortening", "hoc", "T", (("tip", "u_c", "u_c"), ("tip", "u_c_t", "u_c_t")), "G^t",
           "centrifugal and kinetic energy of the tip's foreshortening, m_t (Omega^2 u_c^2 + u_c_t^2)",
           family="tip"),
    Effect("tip_rotary_inertia", "zero", "T", (("tip_rot",), ("tip_rot", "w_x_t", "w_x_t"),
                                               ("tip_rot", "w_y_t", "w_y_t")), "I_t",
           "rotary inertia of the tip body: I_t (Omega^2 + w_x_t^2 + w_y_t^2)", family="tip"),
    Effect("tip_rotary_coupling", "zero", "T", (("cb", "tip_rot", "w_x_t"),), "S^r",
           "coupling of hub spin and tip slope rate, -2 I_t Omega cos(beta) w_x_t", family="tip"),
    # -- structural damping: Rayleigh dissipation function R, forces -dR/dqd
    Effect("stiffness_proportional_damping", "zero", "R", (("w_xx_t", "w_xx_t"), ("w_xx_t", "w_yy_t"),
                                                           ("w_yy_t", "w_yy_t"), ("w_xy_t", "w_xy_t")),
           "c_K K^B", "Kelvin-Voigt damping of the bending strain rates, c_K D/2 (w_xx_t^2 + ...)",
           family="damping"),
    Effect("mass_proportional_damping", "zero", "R", (("w_t", "w_t"),), "c_M M",
           "damping of the deflection rate, c_M rho h/2 w_t^2", family="damping"),
    Effect("tip_mass_damping", "zero", "R", (("tip", "w_t", "w_t"),), "c_M m_t",
           "mass-proportional damping of the tip mass, c_M m_t/2 w_t^2", family="damping"),
    Effect("tip_rotary_damping", "zero", "R", (("tip_rot", "w_x_t", "w_x_t"), ("tip_rot", "w_y_t", "w_y_t")),
           "c_M I_t", "mass-proportional damping of the tip body's rotation, c_M I_t/2 (w_x_t^2 + w_y_t^2)",
           family="damping"),
)}


def effects_of_order(order: str, families=()) -> tuple[str, ...]:
    """Names of the effects a model order keeps, in catalog order: the paper's
    effects, and those of the extension ``families`` asked for."""
    if order not in ORDERS:
        raise ValueError(f"unknown model order {order!r}; expected one of {ORDERS}")
    unknown = set(families) - set(FAMILIES)
    if unknown:
        raise ValueError(f"unknown extension families {sorted(unknown)}; expected some of {FAMILIES}")
    rank = ORDERS.index(order)
    return tuple(n for n, e in EFFECTS.items() if ORDERS.index(e.order) <= rank
                 and (e.family is None or e.family in families))


def effect_of_signature(signature: tuple[str, ...], energy: str | None = None) -> Effect:
    """The effect an energy monomial with this field-factor signature belongs to
    (of the energy ``"T"``, ``"U"`` or ``"R"`` when given)."""
    key = tuple(sorted(signature))
    for effect in EFFECTS.values():
        if key in effect.signatures and (energy is None or effect.energy == energy):
            return effect
    raise KeyError(f"no physical effect is catalogued for the energy monomial {key}"
                   + (f" of {energy}" if energy else "") + "; add it to derive.effects.EFFECTS")


def lowest_order_containing(effects) -> str:
    """Lowest model order whose effect set (with every extension family) contains all of ``effects``."""
    for order in ORDERS:
        if set(effects) <= set(effects_of_order(order, FAMILIES)):
            return order
    unknown = sorted(set(effects) - set(EFFECTS))
    raise ValueError(f"unknown effects {unknown}")
