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

The assumed modes of every analysis are bounded here too (:data:`MAX_MODES`,
:func:`check_modes`), with the messages of a scene's ``[modes]`` section.
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass, field

from derive.effects import EFFECTS, FAMILIES, OWN_STRUCTURE, effects_of_order

from ..plumbing.errors import SceneError
from .equations import equations, spin_polynomial
from .parts import Beam, Damping, Hub, Plate, Tip, unit_plate

__all__ = ["Configuration", "Resolution", "vanishing", "extension_defaults", "check_modes", "EXTENSION_PARTS",
           "PRESTRESSES", "MAX_MODES"]

#: Largest Nx and Ny of every analysis (the scene files' [modes] limit).  The quartic
#: foreshortening arrays (G^X, G^Y) have J^4 entries (J = Nx Ny); at 12 x 12 that is
#: already 4.3e8, and the Chebyshev basis times xi^2 gets ill-conditioned beyond degree ~14.
MAX_MODES = 12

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

    def __post_init__(self):
        if not isinstance(self.body, (Plate, Beam)):
            raise TypeError(f"Configuration body must be a runtime.Plate or runtime.Beam, got {type(self.body).__name__}")
        if not isinstance(self.hub, Hub):
            raise TypeError(f"Configuration hub must be a runtime.Hub, got {type(self.hub).__name__}")
        for name, part in EXTENSION_PARTS.items():
            value = getattr(self, name)
            if value is not None and not isinstance(value, part):
                raise TypeError(f"Configuration {name} must be a runtime.{part.__name__} or None, "
                                f"got {type(value).__name__}")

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
        have no extensions yet.

        Parameters
        ----------
        extended : bool, optional
            Force the extended structure (True) or the paper's (False, a
            ValueError when a family is asked for); default: extended exactly
            when a family is asked for.
        order : str, optional
            Model order (``derive.effects.ORDERS``); only an order with
            structures of its own (``exact``) changes the answer.

        Returns
        -------
        str
            ``plate``, ``beam``, ``plate_ext``, ``beam_ext``, ``plate_exact`` or
            ``beam_exact``.
        """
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
        """Values of every parameter symbol of the structure (SI).

        Parameters
        ----------
        extended : bool, optional
            Force the choice of structure, as in :meth:`structure`.
        order : str, optional
            Model order, as in :meth:`structure`.

        Returns
        -------
        dict
            Symbol -> value: the body's (``a``, ``b``, ``h``, ``rho``, ``D``, ``mu``
            of a plate; ``a``, ``rhoA``, ``EI`` of a beam), the hub's ``R`` [m] and
            ``J_oh`` [kg m^2] and, for an extended structure, every extension
            parameter (``cb``, ``sb`` [-], ``m_t`` [kg], ``I_t`` [kg m^2], ``c_K``
            [s], ``c_M`` [1/s]).
        """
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
        minus the vanishing ones (extended structures only: the paper's keep theirs).

        Parameters
        ----------
        order : {"zero", "foac", "hoc", "exact"}
            Model order (``derive.effects.ORDERS``); it also picks the structure
            (:meth:`structure`).
        effects : sequence of str, optional
            An explicit effect set (``derive.effects.EFFECTS`` names) instead of
            the order's.
        extended : bool, optional
            Force the choice of structure, as in :meth:`structure`.

        Returns
        -------
        Resolution
            The structure, the effects evaluated, those dropped as vanishing,
            the families and the parameter values (SI).
        """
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
        """The configuration of a dimensionless plate (a = 1, b = 1/sigma, rho h = D = 1).

        Parameters
        ----------
        sigma : float
            Aspect ratio ``a / b`` [-] (> 0).
        mu : float
            Poisson ratio [-] in (-1, 0.5).
        delta : float
            Hub radius ratio ``R / a`` [-] (>= 0); used when ``hub`` is not given.
        hub : Hub, optional
            The hub instead of ``Hub(R=delta)`` (its ``R`` in units of ``a``, its
            setting angle [deg]).
        tip : Tip, optional
            Rigid body at the free edge's midpoint.
        damping : Damping, optional
            Rayleigh (structural) damping.

        Returns
        -------
        Configuration
            The unit plate (:func:`runtime.model.parts.unit_plate`, ``T* = 1``) on its hub.
        """
        hub = hub if hub is not None else Hub(R=delta)
        return cls(unit_plate(sigma, mu), hub, tip, damping)


def check_modes(body, Nx, Ny, source: str) -> tuple[int, int]:
    """``(Nx, Ny)`` if a scene's [modes] section could hold them for ``body``, else
    the SceneError (naming ``modes.Nx`` or ``modes.Ny``, from ``source``) a scene
    file with them gets: integers in 1..MAX_MODES, ``Ny = 1`` for a beam."""
    nx = _mode_count(Nx, "Nx", "x", source)
    ny = _mode_count(Ny, "Ny", "y", source)
    if isinstance(body, Beam) and ny != 1:
        raise SceneError("is not allowed with a [beam]: a beam has one mode family along its length (Ny = 1); "
                         "remove modes.Ny or set it to 1", "modes.Ny", source, Ny)
    return nx, ny


def _mode_count(value, key: str, axis: str, source: str) -> int:
    need = f"number of modes along {axis} {key} must be an integer in 1..{MAX_MODES}"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        fix = f"; write {int(value)}, not {value!r}" if isinstance(value, float) and value.is_integer() else ""
        raise SceneError(f"has the wrong type: expected an integer, got a {type(value).__name__} ({need}{fix})",
                         f"modes.{key}", source, value)
    if not 1 <= value <= MAX_MODES:
        raise SceneError(f"is out of range: {need}", f"modes.{key}", source, value)
    return int(value)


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

