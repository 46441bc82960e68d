"""The extensions of the paper's model: setting angle, tip body, structural damping.

A scene (or a ``build_model`` call) that sets any of ``Hub.setting_angle != 0``,
a :class:`~runtime.scene_sections.Tip` or a nonzero
:class:`~runtime.scene_sections.Damping` is computed with the extended
structure of its body (``plate_ext`` / ``beam_ext``, ``derive/field.py``); every
other scene keeps the paper's structure and its kernels, unchanged.  The
physics and the conventions are in ``docs/physics.md` section 7`.

What an extended model evaluates is decided here, once, for every caller
(scene reader, model builder, modal analysis, cost ladder, ``explain``):

* the *families* the scene asks for (:func:`families`): ``setting_angle`` (beta
  not a multiple of 360 degrees), ``tip``, ``damping``;
* the effects: those of the model order and of the families
  (``derive.effects.effects_of_order(order, families)``) that the structure has,
  minus the ones whose every derived term VANISHES for the scene's values
  (:func:`vanishing`): e.g. the spin softening ``cos(beta)^2 w^2`` of a plate
  set at 90 degrees, the in-width terms ``sin(beta)`` at 0, the tip's rotary
  terms without a tip inertia.  They are not generated, compiled or evaluated.

``cos`` and ``sin`` of the setting angle are exact (0, +-1) at multiples of 90
degrees (:func:`setting_axis`), so such terms vanish exactly, not to 1e-17.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from derive.effects import EFFECTS, FAMILIES, effects_of_order

from . import build as _build
from .coefs import spin_polynomial

__all__ = ["setting_axis", "extension_values", "families", "structure_of", "vanishing", "resolve",
           "Resolution", "EXT_PARAMS", "is_extended"]

#: Parameters of the extended structures beyond the paper's (derive/field.py).
EXT_PARAMS = ("cb", "sb", "m_t", "I_t", "c_K", "c_M")


def setting_axis(beta_deg: float) -> tuple[float, float]:
    """``(cos beta, sin beta)`` of a setting angle in degrees, exact at multiples of 90."""
    beta = float(beta_deg)
    k = beta / 90.0
    if k == round(k):
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(round(k)) % 4]
    r = math.radians(beta)
    return math.cos(r), math.sin(r)


def extension_values(hub, tip=None, damping=None) -> dict:
    """Values of the extension parameters (``EXT_PARAMS``), SI units."""
    cb, sb = setting_axis(getattr(hub, "setting_angle", 0.0))
    return dict(cb=cb, sb=sb,
                m_t=float(tip.mass) if tip is not None else 0.0,
                I_t=float(tip.inertia) if tip is not None else 0.0,
                c_K=float(damping.stiffness_proportional) if damping is not None else 0.0,
                c_M=float(damping.mass_proportional) if damping is not None else 0.0)


def families(hub, tip=None, damping=None) -> tuple[str, ...]:
    """Extension families a configuration asks for (catalog order of ``FAMILIES``)."""
    v = extension_values(hub, tip, damping)
    on = {"setting_angle": (v["cb"], v["sb"]) != (1.0, 0.0),
          "tip": v["m_t"] > 0.0 or v["I_t"] > 0.0,
          "damping": v["c_K"] > 0.0 or v["c_M"] > 0.0}
    return tuple(f for f in FAMILIES if on[f])


def is_extended(hub, tip=None, damping=None) -> bool:
    return bool(families(hub, tip, damping))


def structure_of(body, hub, tip=None, damping=None, extended: bool | None = None) -> str:
    """Derived structure a configuration uses: the paper's (``plate``, ``beam``) or its
    extension (``plate_ext``, ``beam_ext``); ``extended`` forces the choice (None:
    the extension exactly when a family is asked for)."""
    if extended is None:
        extended = is_extended(hub, tip, damping)
    elif not extended and is_extended(hub, tip, damping):
        raise ValueError(f"{families(hub, tip, damping)} need the extended structure")
    return f"{body.structure}_ext" if extended else body.structure


def parameter_values(body, hub, tip=None, damping=None, extended: bool | None = None) -> dict:
    """Values of every parameter symbol of the configuration's structure (SI)."""
    values = dict(body.kernel_parameters(), R=hub.R, J_oh=hub.J_oh)
    if structure_of(body, hub, tip, damping, extended).endswith("_ext"):
        values.update(extension_values(hub, tip, damping))
    return values


def vanishing(structure: str, effects, values: dict) -> tuple[str, ...]:
    """Effects (of ``effects``) whose energy (``T``, ``U`` or the dissipation ``R``)
    is identically zero for the extension parameters in ``values``: every
    derived energy term's coefficient, a polynomial in Omega, vanishes.

    Only the extension parameters decide: a zero hub radius or hub inertia keeps
    its effects, as in the paper's structures (their kernels carry them)."""
    data = _build.equations(structure)
    generic = {k: (v if v != 0.0 or k in EXT_PARAMS else 1.0) for k, v in values.items()}
    nonzero = set()
    for dest in ("T", "U", "Rdiss"):
        for r in data["records"].get(dest, []):
            if r["effect"] in nonzero or r["effect"] not in effects:
                continue
            if any(v != 0.0 for v in spin_polynomial(r["coef"], generic).values()):
                nonzero.add(r["effect"])
    return tuple(e for e in effects if e in set(data["effects"]) and e not in nonzero)


@dataclass(frozen=True)
class Resolution:
    """What a configuration evaluates: ``structure``, ``effects`` (catalog order),
    ``dropped`` (asked for, or implied by the order, but vanishing for these
    values), ``families``, ``values`` (parameter values of the structure)."""

    structure: str
    effects: tuple[str, ...]
    dropped: tuple[str, ...]
    families: tuple[str, ...]
    values: dict


def resolve(order: str, body, hub, tip=None, damping=None, effects=None,
            extended: bool | None = None) -> Resolution:
    """Effects of a configuration: ``effects`` (an explicit list), or those of
    ``order`` and the families asked for; restricted to the structure's effects;
    minus the vanishing ones (extended structures only: the paper's keep theirs)."""
    fam = families(hub, tip, damping)
    structure = structure_of(body, hub, tip, damping, extended)
    data = _build.equations(structure)
    present = set(data["effects"])
    wanted = set(effects_of_order(order, fam) if effects is None else effects)
    chosen = tuple(e for e in EFFECTS if e in wanted and e in present)
    values = parameter_values(body, hub, tip, damping, extended)
    dropped = vanishing(structure, chosen, values) if structure.endswith("_ext") else ()
    return Resolution(structure, tuple(e for e in chosen if e not in dropped), dropped, fam, values)


def explain_lines(scene) -> list[str]:
    """What ``rotplate explain`` says about a scene's extensions: the structure, the
    parameters and the effects of its families that vanish for it (not compiled)."""
    tip, damping = getattr(scene, "tip", None), getattr(scene, "damping", None)
    if not is_extended(scene.hub, tip, damping):
        return []
    body = scene.body if scene.body is not None else _unit_plate(scene)
    res = resolve(scene.order, body, scene.hub, tip, damping, effects=None)
    v = res.values
    out = [f"extensions: {', '.join(res.families)} (structure {res.structure}, docs/physics.md section 7)"]
    if "setting_angle" in res.families or v.get("cb", 1.0) != 1.0:
        out.append(f"  setting angle beta = {scene.hub.setting_angle:g} deg: spin axis (0, cos beta, sin beta) = "
                   f"(0, {v['cb']:.6g}, {v['sb']:.6g}) in body axes")
    if tip is not None:
        out.append(f"  tip body at the free edge's midpoint: mass {tip.mass:g} kg, central moment "
                   f"{tip.inertia:g} kg m^2")
    if damping is not None:
        out.append(f"  Rayleigh damping: c_K = {damping.stiffness_proportional:g} s, "
                   f"c_M = {damping.mass_proportional:g} 1/s")
    if scene.kind == "modal":
        out.append("  effects of the pencil: " + ", ".join(scene.effects))
    if res.dropped:
        out.append("  vanishing for this scene (every term zero: not generated, compiled or evaluated): "
                   + ", ".join(res.dropped))
    return out


def _unit_plate(scene):
    """A dimensionless modal scene's plate (a = 1, b = 1/sigma, rho h = D = 1)."""
    from .scene_sections import Plate
    md = scene.modal
    return Plate(a=1.0, b=1.0 / md.sigma, h=1.0, rho=1.0, E=12.0 * (1 - md.mu ** 2), mu=md.mu)
