"""One rotating system as one value: the body on its hub, with its tip body and damping.

A :class:`Configuration` is what every analysis of the runtime takes (the
compiled model, the linearized model, the free-vibration pencil, the time
integration, the studies): the parts travel together, never as separate
keyword arguments.

What a configuration evaluates is decided here, once, for every caller:

* its *structure*: the paper's (``plate``, ``beam``), or the extended one
  (``plate_ext``, ``beam_ext``, ``derive/field.py``) when a part asks for an
  extension *family*: a setting angle that is not a multiple of 360 degrees
  (``setting_angle``), a tip body (``tip``), nonzero damping (``damping``);
  every other configuration keeps the paper's structure and kernels;
* its *effects* (:meth:`Configuration.resolve`): those of the model order and
  of the families asked for (``derive.effects.effects_of_order``) that the
  structure has, minus the ones whose every derived term VANISHES for these
  values (:func:`vanishing`): e.g. the spin softening ``cos(beta)^2 w^2`` of a
  plate set at 90 degrees, the in-width terms ``sin(beta)`` at 0, the tip's
  rotary terms without a tip inertia.  They are not generated, compiled or
  evaluated.

The extension rules a part follows (:mod:`runtime.model.parts`): it names the
families it turns on, the values of its parameter symbols, and their
dimensionless values for the free-vibration pencil; the configuration lists
its parts in :attr:`Configuration.parts` and needs nothing else of them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from derive.effects import EFFECTS, FAMILIES, OWN_STRUCTURE, effects_of_order

from .equations import equations, spin_polynomial
from .parts import Damping, Hub, Tip, unit_plate

__all__ = ["Configuration", "Resolution", "vanishing", "extension_defaults", "EXTENSION_PARTS", "PRESTRESSES"]

#: The extension parts a configuration may carry besides its hub (field name -> class).
EXTENSION_PARTS = {"tip": Tip, "damping": Damping}

#: The centrifugal prestress fields of the linearized analyses: the paper's fibre-wise
#: one, and the consistent plane-stress one (runtime.model.prestress).
PRESTRESSES = ("fibre", "plane_stress")


@dataclass(frozen=True)
class Resolution:
    """What a configuration evaluates for a model order.

    structure: derived structure (``plate``, ``beam``, ``plate_ext``, ``beam_ext``);
    effects:   the effects evaluated (catalog order of ``derive.effects.EFFECTS``);
    dropped:   effects asked for (or implied by the order) that vanish for these values;
    families:  the extension families asked for;
    values:    the values of the structure's parameter symbols (SI).
    """

    structure: str
    effects: tuple[str, ...]
    dropped: tuple[str, ...]
    families: tuple[str, ...]
    values: dict = field(hash=False)


@dataclass(frozen=True)
class Configuration:
    """A flexible body on a rigid hub, with an optional tip body and damping.

    Parameters
    ----------
    body : Plate or Beam
        The flexible body (SI units).
    hub : Hub
        Hub radius [m], moment of inertia [kg m^2] and setting angle [deg].
    tip : Tip, optional
        Rigid body at the free edge's midpoint.
    damping : Damping, optional
        Rayleigh (structural) damping.
    """

    body: object
    hub: Hub = Hub()
    tip: Tip | None = None
    damping: Damping | None = None

    @property
    def parts(self) -> tuple:
        """The parts that may ask for an extension: the hub, then the present extension parts."""
        return (self.hub,) + tuple(getattr(self, name) for name in EXTENSION_PARTS
                                   if getattr(self, name) is not None)

    @property
    def families(self) -> tuple[str, ...]:
        """Extension families asked for (catalog order of ``derive.effects.FAMILIES``)."""
        on = {f for part in self.parts for f in part.families()}
        return tuple(f for f in FAMILIES if f in on)

    @property
    def is_extended(self) -> bool:
        return bool(self.families)

    def structure(self, extended: bool | None = None, order: str | None = None) -> str:
        """The derived structure: the paper's, or its extension exactly when a family
        is asked for; ``extended`` forces the choice (the extended structure can
        always stand for the paper's, not the other way round).  The ``exact``
        order has structures of its own (``plate_exact``, ``beam_exact``), which
        have no extensions yet."""
        if order in OWN_STRUCTURE:
            if extended or self.is_extended:
                raise ValueError(f"the {order} order has no {', '.join(self.families) or 'extended'} terms yet: "
                                 "use order hoc with a setting angle, tip body or damping")
            return f"{self.body.structure}_{order}"
        if extended is None:
            extended = self.is_extended
        elif not extended and self.is_extended:
            raise ValueError(f"{self.families} need the extended structure")
        return f"{self.body.structure}_ext" if extended else self.body.structure

    def values(self, extended: bool | None = None, order: str | None = None) -> dict:
        """Values of every parameter symbol of the structure (SI)."""
        values = dict(self.body.kernel_parameters(), R=self.hub.R, J_oh=self.hub.J_oh)
        if self.structure(extended, order).endswith("_ext"):
            values.update(extension_defaults())
            for part in self.parts:
                values.update(part.parameters())
        return values

    def dimensionless_values(self) -> dict:
        """The extension parameters for the dimensionless pencil of a plate
        (:func:`runtime.model.parts.unit_plate`), as exact Fractions."""
        from fractions import Fraction
        out = {k: Fraction(v) for k, v in extension_defaults().items()}
        for part in self.parts:
            out.update(part.dimensionless_parameters(self.body))
        return out

    def resolve(self, order: str, effects=None, extended: bool | None = None) -> Resolution:
        """Effects of the configuration: ``effects`` (an explicit list), or those of
        ``order`` and the families asked for; restricted to the structure's effects;
        minus the vanishing ones (extended structures only: the paper's keep theirs)."""
        fam = self.families
        structure = self.structure(extended, order)
        present = set(equations(structure)["effects"])
        wanted = set(effects_of_order(order, fam) if effects is None else effects)
        chosen = tuple(e for e in EFFECTS if e in wanted and e in present)
        values = self.values(extended, order)
        dropped = vanishing(structure, chosen, values) if structure.endswith("_ext") else ()
        return Resolution(structure, tuple(e for e in chosen if e not in dropped), dropped, fam, values)

    def describe(self) -> list[str]:
        """One line per extension part (what ``rotplate explain`` prints)."""
        lines = []
        if "setting_angle" in self.families or self.hub.parameters()["cb"] != 1.0:
            lines.append(self.hub.describe())
        lines += [getattr(self, name).describe() for name in EXTENSION_PARTS if getattr(self, name) is not None]
        return lines

    @classmethod
    def dimensionless(cls, sigma: float, mu: float, delta: float = 0.0, hub: Hub | None = None,
                      tip=None, damping=None) -> "Configuration":
        """The configuration of a dimensionless plate (a = 1, b = 1/sigma, rho h = D = 1)."""
        hub = hub if hub is not None else Hub(R=delta)
        return cls(unit_plate(sigma, mu), hub, tip, damping)


def extension_defaults() -> dict:
    """Every extension parameter at the value that asks for nothing."""
    out = dict(Hub.EXTENSION_PARAMETERS)
    for part in EXTENSION_PARTS.values():
        out.update(part.EXTENSION_PARAMETERS)
    return out


def vanishing(structure: str, effects, values: dict) -> tuple[str, ...]:
    """Effects (of ``effects``) whose energy (``T``, ``U`` or the dissipation ``R``)
    is identically zero for the extension parameters in ``values``: every
    derived energy term's coefficient, a polynomial in Omega, vanishes.

    Only the extension parameters decide: a zero hub radius or hub inertia keeps
    its effects, as in the paper's structures (their kernels carry them)."""
    data = equations(structure)
    ext = set(extension_defaults())
    generic = {k: (v if v != 0.0 or k in ext else 1.0) for k, v in values.items()}
    nonzero = set()
    for dest in ("T", "U", "Rdiss"):
        for r in data["records"].get(dest, []):
            if r["effect"] in nonzero or r["effect"] not in effects:
                continue
            if any(v != 0.0 for v in spin_polynomial(r["coef"], generic).values()):
                nonzero.add(r["effect"])
    return tuple(e for e in effects if e in set(data["effects"]) and e not in nonzero)

