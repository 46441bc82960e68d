"""Scene sections of the extensions: ``[hub] setting_angle``, ``[tip]``, ``[damping]``,
and the effect set of a scene that asks for them (docs/physics.md section 7).

Format (defaults in parentheses)::

    [hub]      setting_angle [deg] (0): the body's angle beta about its radial axis x;
               the spin axis is (0, cos beta, sin beta) in body axes; 0 is the paper's
               arrangement (chordwise), 90 puts the plate in the plane of rotation
               (flapwise).  In [-360, 360].
    [tip]      mass [kg] (> 0, required), inertia [kg m^2] (0): a rigid body at the
               free edge's midpoint (x = a, y = b/2; x = L for a beam), inertia its
               moment about its centre (isotropic).
    [damping]  stiffness_proportional c_K [s] (0), mass_proportional c_M [1/s] (0):
               Rayleigh damping, zeta_k = (c_M / omega_k + c_K omega_k) / 2 at rest.

A modal scene may have all three; [tip] and [damping] need a dimensional
[plate] there (the tip's mass ratio m / (rho h a b) and the damping's time
scale T* come from it).
"""
from __future__ import annotations

from derive.effects import EFFECTS, effects_of_order

from ..model.configuration import Configuration
from ..model.equations import equations
from ..model.parts import SETTING_ANGLE, Damping, Tip
from .fields import _NON_NEGATIVE, _POSITIVE, _Section

__all__ = ["read_setting_angle", "read_tip", "read_damping", "SECTION_READERS", "check_family", "extended_effects",
           "resolved_effects", "vanishing_core"]

_SETTING_ANGLE = SETTING_ANGLE


def read_setting_angle(s: _Section) -> float:
    """[hub] setting_angle [deg], default 0."""
    return s.number("setting_angle", "setting angle beta [deg]", _SETTING_ANGLE, default=0.0)


def read_tip(s: _Section) -> Tip | None:
    """[tip]: mass [kg] > 0 (required when the section is there), inertia [kg m^2] >= 0."""
    if not s.present:
        return None
    s.check_keys()
    return Tip(mass=s.number("mass", "tip mass [kg]", _POSITIVE),
               inertia=s.number("inertia", "tip body's moment of inertia about its centre [kg m^2]",
                                _NON_NEGATIVE, default=0.0))


def read_damping(s: _Section) -> Damping | None:
    """[damping]: stiffness_proportional [s] >= 0, mass_proportional [1/s] >= 0 (both 0 by default)."""
    if not s.present:
        return None
    s.check_keys()
    return Damping(
        stiffness_proportional=s.number("stiffness_proportional",
                                        "stiffness-proportional damping c_K [s]", _NON_NEGATIVE, default=0.0),
        mass_proportional=s.number("mass_proportional", "mass-proportional damping c_M [1/s]",
                                   _NON_NEGATIVE, default=0.0))


#: Section name -> its reader (a [section] of the scene -> the part, or None when absent);
#: the names are the fields of :class:`runtime.model.configuration.Configuration` and of the Scene.
SECTION_READERS = {"tip": read_tip, "damping": read_damping}

_FAMILY_SECTION = {"setting_angle": "a nonzero hub.setting_angle", "tip": "a [tip] section",
                   "damping": "a [damping] section with a nonzero coefficient"}


def check_family(s: _Section, i: int, name: str, families) -> None:
    """An extension effect in model.effects needs its family to be asked for."""
    e = EFFECTS.get(name)
    if e is not None and e.family is not None and e.family not in families:
        s.fail(f"effects[{i}]", f"is an effect of the {e.family} extension: the scene needs "
               f"{_FAMILY_SECTION[e.family]} for it", name)


def extended_effects(order: str, config: Configuration) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(effects the extended structure has, effects kept by ``order`` with the families asked for)."""
    res = config.resolve(order)
    have = tuple(e for e in EFFECTS if e in set(equations(res.structure)["effects"]))
    kept = tuple(e for e in effects_of_order(order, res.families) if e in have)
    return have, kept


def resolved_effects(order: str, names, config: Configuration) -> tuple[str, ...]:
    """The effects an extended scene evaluates: ``names`` (or the order's), without
    those that vanish for its values (:meth:`Configuration.resolve`)."""
    return config.resolve(order, effects=names).effects


def vanishing_core(order: str, config: Configuration) -> tuple[str, ...]:
    """Core effects that vanish for these values (they may be left out of model.effects)."""
    res = config.resolve(order)
    return tuple(e for e in res.dropped if EFFECTS[e].core)
