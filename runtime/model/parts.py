"""The physical parts of a rotating-body configuration: body, hub, tip body, damping.

Plain frozen values in SI units (metres, kilograms, seconds, newtons; the
setting angle in degrees).  A scene's sections are read into them
(:mod:`runtime.scene.scene`); :class:`runtime.model.configuration.Configuration`
groups the parts of one system.

Each extension part (:class:`Tip`, :class:`Damping`, and the hub's setting
angle) says which *family* of derived effects it turns on (``families``), the
values of its parameter symbols in the derived equations (``parameters``)
and, for the dimensionless free-vibration pencil, the same values scaled by
the plate's mass and time scale (``dimensionless_parameters``): a new part
that follows these rules needs no change above the model layer
(``docs/extending.md``).

Every part checks its values when it is made, in the ranges and with the
one-line messages of the scene files' sections (``[plate]``, ``[beam]``,
``[hub]``, ``[tip]``, ``[damping]``; :mod:`runtime.scene.reader`): a part
built through the API holds only values a scene file could hold, e.g.
``runtime.Plate: plate.mu = 0.7 is out of range: Poisson ratio mu must be in
(-1, 0.5)`` (a :class:`runtime.plumbing.errors.SceneError`).  The values are
stored as floats.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from fractions import Fraction

from ..plumbing.errors import SceneError

__all__ = ["Plate", "Beam", "Hub", "Tip", "Damping", "Bound", "unit_plate", "setting_axis"]


@dataclass(frozen=True)
class Bound:
    """An interval of accepted values, described as the scene files describe it.

    lo, hi: the ends (``-inf``, ``inf`` for none); lo_open, hi_open: whether
    an end itself is excluded.
    """

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, x: float) -> bool:
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    def text(self) -> str:
        """``> 0``, ``>= 0``, ``in (-1, 0.5)``, ``in [-360, 360]``."""
        if self.hi == math.inf:
            return "a finite number" if self.lo == -math.inf else f"{'>' if self.lo_open else '>='} {_num(self.lo)}"
        return (f"in {'(' if self.lo_open else '['}{_num(self.lo)}, {_num(self.hi)}"
                f"{')' if self.hi_open else ']'}")


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e6 else f"{x:g}"


POSITIVE = Bound(0.0, lo_open=True)
NON_NEGATIVE = Bound(0.0)
POISSON = Bound(-1.0, 0.5, lo_open=True, hi_open=True)
SETTING_ANGLE = Bound(-360.0, 360.0)


def _check_values(part, section: str, accepted: dict) -> None:
    """Check every field of a frozen part against ``accepted`` (field -> (what, Bound))
    and store it as a float; the first bad one is a SceneError naming
    ``<section>.<field>`` and its range, worded as for a scene file."""
    for f in fields(part):
        what, bound = accepted[f.name]
        value = getattr(part, f.name)
        object.__setattr__(part, f.name, _checked_number(value, what, bound, f"{section}.{f.name}",
                                                         f"runtime.{type(part).__name__}"))


def _checked_number(value, what: str, bound: Bound, field: str, source: str) -> float:
    need = f"{what} must be {bound.text()}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        kind = {bool: "a boolean", str: "a string"}.get(type(value), f"a {type(value).__name__}")
        raise SceneError(f"has the wrong type: expected a number, got {kind} ({need})", field, source, value)
    try:
        x = float(value)
    except OverflowError:           # an integer beyond the float range
        raise SceneError(f"is out of range: it exceeds the largest float ({need})", field, source, value) from None
    if not math.isfinite(x):
        raise SceneError(f"is not finite: {need}", field, source, x)
    if not bound.contains(x):
        raise SceneError(f"is out of range: {need}", field, source, value)
    return x


@dataclass(frozen=True)
class Plate:
    """Plate geometry and material, SI units.

    a [m] length along x (clamped at x = 0), b [m] width along y,
    h [m] thickness, rho [kg/m^3] density, E [Pa] Young's modulus (all > 0),
    mu [-] Poisson ratio in (-1, 0.5).
    """

    a: float
    b: float
    h: float
    rho: float
    E: float
    mu: float

    #: field -> (its description, accepted values): the [plate] section's
    ACCEPTED = {"a": ("plate length a [m]", POSITIVE), "b": ("plate width b [m]", POSITIVE),
                "h": ("plate thickness h [m]", POSITIVE), "rho": ("density rho [kg/m^3]", POSITIVE),
                "E": ("Young's modulus E [Pa]", POSITIVE), "mu": ("Poisson ratio mu", POISSON)}

    def __post_init__(self):
        _check_values(self, "plate", self.ACCEPTED)

    @property
    def D(self) -> float:
        """Bending stiffness ``E h^3 / (12 (1 - mu^2))`` [N m]."""
        return self.E * self.h ** 3 / (12.0 * (1.0 - self.mu ** 2))

    @property
    def mass(self) -> float:
        """Plate mass ``rho h a b`` [kg]."""
        return self.rho * self.h * self.a * self.b

    @property
    def T_star(self) -> float:
        """Time scale ``sqrt(rho h a^4 / D)`` [s]; ``gamma = Omega T_star``."""
        return math.sqrt(self.rho * self.h * self.a ** 4 / self.D)

    @property
    def sigma(self) -> float:
        """Aspect ratio ``a / b`` [-]."""
        return self.a / self.b

    #: derived structure (derive/field.py) whose kernels this body uses
    structure = "plate"

    @property
    def length(self) -> float:
        """Length along the span x [m]."""
        return self.a

    def kernel_parameters(self) -> dict:
        """Values of the structure's parameter symbols (SI)."""
        return dict(a=self.a, b=self.b, h=self.h, rho=self.rho, D=self.D, mu=self.mu)


@dataclass(frozen=True)
class Beam:
    """Cantilever beam deflecting in the plane of rotation (Chen, Zhang & Hong 2013).

    L [m] length, rhoA [kg/m] mass per length, EI [N m^2] bending stiffness
    (all > 0).  Uses the plate's x basis (``Ny = 1``).
    """

    L: float
    rhoA: float
    EI: float

    #: field -> (its description, accepted values): the [beam] section's
    ACCEPTED = {"L": ("beam length L [m]", POSITIVE), "rhoA": ("mass per length rhoA [kg/m]", POSITIVE),
                "EI": ("bending stiffness EI [N m^2]", POSITIVE)}

    def __post_init__(self):
        _check_values(self, "beam", self.ACCEPTED)

    structure = "beam"

    @property
    def length(self) -> float:
        return self.L

    @property
    def mass(self) -> float:
        return self.rhoA * self.L

    @property
    def T_star(self) -> float:
        """Time scale ``sqrt(rhoA L^4 / EI)`` [s]."""
        return math.sqrt(self.rhoA * self.L ** 4 / self.EI)

    def kernel_parameters(self) -> dict:
        return dict(a=self.L, rhoA=self.rhoA, EI=self.EI)


@dataclass(frozen=True)
class Hub:
    """Rigid hub: radius R [m] (>= 0) and moment of inertia J_oh [kg m^2] (>= 0);
    setting_angle [deg] in [-360, 360]: the angle beta of the body about its own radial axis x
    (the spin axis is (0, cos beta, sin beta) in body axes; 0 is the paper's
    arrangement, 90 puts a plate in the plane of rotation; docs/physics.md section 7)."""

    R: float = 0.0
    J_oh: float = 0.0
    setting_angle: float = 0.0

    #: field -> (its description, accepted values): the [hub] section's
    ACCEPTED = {"R": ("hub radius R [m]", NON_NEGATIVE),
                "J_oh": ("hub moment of inertia J_oh [kg m^2]", NON_NEGATIVE),
                "setting_angle": ("setting angle beta [deg]", SETTING_ANGLE)}

    def __post_init__(self):
        _check_values(self, "hub", self.ACCEPTED)

    #: extension parameters of the derived structures (derive/field.py) this part sets,
    #: with their values when the part asks for nothing
    EXTENSION_PARAMETERS = {"cb": 1.0, "sb": 0.0}

    def families(self) -> tuple[str, ...]:
        """``("setting_angle",)`` when beta is not a multiple of 360 degrees, else ``()``."""
        return ("setting_angle",) if setting_axis(self.setting_angle) != (1.0, 0.0) else ()

    def parameters(self) -> dict:
        """``cos beta``, ``sin beta`` of the setting angle (exact at multiples of 90 degrees)."""
        cb, sb = setting_axis(self.setting_angle)
        return {"cb": cb, "sb": sb}

    def dimensionless_parameters(self, plate: "Plate") -> dict:
        """The same for the dimensionless pencil (an angle has no scale), as Fractions.

        Parameters
        ----------
        plate : Plate
            The body whose scales would apply (unused: ``cos beta``, ``sin beta``
            are dimensionless already).

        Returns
        -------
        dict
            ``{"cb": cos beta, "sb": sin beta}`` [-] as Fractions.
        """
        return {k: Fraction(v) for k, v in self.parameters().items()}

    def describe(self) -> str:
        cb, sb = setting_axis(self.setting_angle)
        return (f"setting angle beta = {self.setting_angle:g} deg: spin axis (0, cos beta, sin beta) = "
                f"(0, {cb:.6g}, {sb:.6g}) in body axes")


@dataclass(frozen=True)
class Tip:
    """Rigid body at the free edge's midpoint (x = a, y = b/2; x = L for a beam):
    mass [kg] (> 0) and inertia [kg m^2] (>= 0), its moment about its centre
    (isotropic: the same about every axis through the centre)."""

    mass: float
    inertia: float = 0.0

    EXTENSION_PARAMETERS = {"m_t": 0.0, "I_t": 0.0}

    #: field -> (its description, accepted values): the [tip] section's
    ACCEPTED = {"mass": ("tip mass [kg]", POSITIVE),
                "inertia": ("tip body's moment of inertia about its centre [kg m^2]", NON_NEGATIVE)}

    def __post_init__(self):
        _check_values(self, "tip", self.ACCEPTED)

    def families(self) -> tuple[str, ...]:
        return ("tip",) if self.mass > 0.0 or self.inertia > 0.0 else ()

    def parameters(self) -> dict:
        """Tip mass ``m_t`` [kg] and central moment ``I_t`` [kg m^2]."""
        return {"m_t": float(self.mass), "I_t": float(self.inertia)}

    def dimensionless_parameters(self, plate: "Plate") -> dict:
        """``m_t / (rho h a b)`` and ``I_t / (rho h a^3 b)``, per unit plate of
        :func:`unit_plate` (whose mass is ``1/sigma``), as exact Fractions.

        Parameters
        ----------
        plate : Plate
            The plate (SI) whose mass ``rho h a b`` [kg], length ``a`` [m] and
            aspect ratio ``sigma = a/b`` [-] scale the tip body.

        Returns
        -------
        dict
            ``{"m_t": ..., "I_t": ...}`` [-] as Fractions.
        """
        m, s = plate.mass, Fraction(plate.sigma)
        return {"m_t": Fraction(self.mass / m) / s, "I_t": Fraction(self.inertia / (m * plate.a ** 2)) / s}

    def describe(self) -> str:
        return f"tip body at the free edge's midpoint: mass {self.mass:g} kg, central moment {self.inertia:g} kg m^2"


@dataclass(frozen=True)
class Damping:
    """Rayleigh (structural) damping: stiffness_proportional c_K [s] (Kelvin-Voigt
    on the bending strain rates), mass_proportional c_M [1/s] (on the deflection
    rate); both >= 0.  Modal damping ratio zeta_k = (c_M / omega_k + c_K omega_k) / 2."""

    stiffness_proportional: float = 0.0
    mass_proportional: float = 0.0

    EXTENSION_PARAMETERS = {"c_K": 0.0, "c_M": 0.0}

    #: field -> (its description, accepted values): the [damping] section's
    ACCEPTED = {"stiffness_proportional": ("stiffness-proportional damping c_K [s]", NON_NEGATIVE),
                "mass_proportional": ("mass-proportional damping c_M [1/s]", NON_NEGATIVE)}

    def __post_init__(self):
        _check_values(self, "damping", self.ACCEPTED)

    def families(self) -> tuple[str, ...]:
        return ("damping",) if self.stiffness_proportional > 0.0 or self.mass_proportional > 0.0 else ()

    def parameters(self) -> dict:
        """``c_K`` [s] and ``c_M`` [1/s]."""
        return {"c_K": float(self.stiffness_proportional), "c_M": float(self.mass_proportional)}

    def dimensionless_parameters(self, plate: "Plate") -> dict:
        """``c_K / T*`` and ``c_M T*`` (``T* = sqrt(rho h a^4 / D)``), as exact Fractions.

        Parameters
        ----------
        plate : Plate
            The plate (SI) whose time scale ``T*`` [s] scales the damping.

        Returns
        -------
        dict
            ``{"c_K": ..., "c_M": ...}`` [-] as Fractions.
        """
        T = plate.T_star
        return {"c_K": Fraction(self.stiffness_proportional / T), "c_M": Fraction(self.mass_proportional * T)}

    def describe(self) -> str:
        return f"Rayleigh damping: c_K = {self.stiffness_proportional:g} s, c_M = {self.mass_proportional:g} 1/s"


def unit_plate(sigma: float, mu: float) -> Plate:
    """The plate of a dimensionless scene: ``a = 1``, ``b = 1/sigma``, ``rho h = D = 1``
    (so ``T* = 1`` and the dimensionless pencil of docs/physics.md section 3 is the
    dimensional one divided by ``rho h a b = 1/sigma``)."""
    return Plate(a=1.0, b=1.0 / sigma, h=1.0, rho=1.0, E=12.0 * (1 - mu ** 2), mu=mu)


def setting_axis(beta_deg: float) -> tuple[float, float]:
    """``(cos beta, sin beta)`` of a setting angle in degrees, exact at multiples of 90."""
    beta = float(beta_deg)
    k = beta / 90.0
    if k == round(k):
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(round(k)) % 4]
    r = math.radians(beta)
    return math.cos(r), math.sin(r)
