"""The parts of a scene: vocabulary, limits and one frozen dataclass per section.

These are plain values; :mod:`runtime.scene.reader` validates a parsed TOML
mapping into them and :mod:`runtime.scene.scene` assembles the :class:`Scene`.
Units are SI throughout (metres, kilograms, seconds, radians, newtons).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..model.configuration import MAX_MODES as _MODEL_MAX_MODES

__all__ = [
    "Modes", "Motion", "TimeGrid", "Integrator", "Output", "Modal",
    "KINDS", "MOTION_TYPES", "PRESCRIBED_MOTIONS", "TORQUE_MOTIONS", "FREE_MOTIONS",
    "MOTION_PARAMETERS", "MOTION_TABLES", "METHODS", "TRACKS", "MAX_MODES", "MAX_N_OUT",
]

# ---------------------------------------------------------------------------
# Vocabulary and limits
# ---------------------------------------------------------------------------

KINDS = ("time", "modal")

#: Largest Nx and Ny (the model layer's bound, which the API's build_model checks too).
MAX_MODES = _MODEL_MAX_MODES

MAX_N_OUT = 10 ** 6

#: Default and largest step budget of an integration (step attempts, accepted + rejected).
DEFAULT_MAX_STEPS = 10 ** 7
MAX_MAX_STEPS = 10 ** 10

#: Smallest step of the integrators relative to the time scale of the run (t_end):
#: below it t + h no longer resolves h (runtime.transient.simulate uses the same number).
MIN_STEP_REL = 1e-14

#: Largest dimensionless spin gamma of a modal sweep (beyond, gamma^2 times the
#: centrifugal matrices swamps the bending stiffness by more than the precision).
MAX_GAMMA = 1e6

#: Figure formats of ``[output] format`` and the PNG resolution ``[output] dpi`` [dots per inch]
#: (what journals ask for line art in print: 300).
FORMATS = ("png", "svg", "pdf")
DEFAULT_FORMAT = "png"
DEFAULT_DPI = 300
MIN_DPI, MAX_DPI = 50, 1200

METHODS = ("dopri5", "dop853", "radau", "bdf", "scipy-rk45", "scipy-dop853")
TRACKS = ("mac", "sorted")

PRESCRIBED_MOTIONS = ("spinup", "constant_speed", "ramp", "speed_table")
TORQUE_MOTIONS = ("torque_pulse", "constant_torque", "torque_table")
FREE_MOTIONS = ("free",)
MOTION_TYPES = PRESCRIBED_MOTIONS + TORQUE_MOTIONS + FREE_MOTIONS

#: Required scalar parameters of each motion type (tables: MOTION_TABLES).
MOTION_PARAMETERS = {
    "spinup": ("Omega_s", "T"),
    "constant_speed": ("Omega",),
    "ramp": ("Omega0", "Omega1", "T"),
    "speed_table": (),
    "torque_pulse": ("tau0", "T"),
    "constant_torque": ("tau",),
    "torque_table": (),
    "free": (),
}
#: Table motions: name of the value column next to ``t``.
MOTION_TABLES = {"speed_table": "Omega", "torque_table": "tau"}

_MOTION_COMMON = ("type", "q0", "qd0", "theta0")

PARAMETER_TEXT = {
    "Omega_s": "final spin speed Omega_s [rad/s]",
    "T": "duration T [s]",
    "Omega": "spin speed Omega [rad/s]",
    "Omega0": "initial spin speed Omega0 [rad/s]",
    "Omega1": "final spin speed Omega1 [rad/s]",
    "tau0": "torque amplitude tau0 [N m]",
    "tau": "torque tau [N m]",
    "theta0": "initial hub angle theta0 [rad]",
}

PLATE_TEXT = {
    "a": "plate length a [m]",
    "b": "plate width b [m]",
    "h": "plate thickness h [m]",
    "rho": "density rho [kg/m^3]",
    "E": "Young's modulus E [Pa]",
    "mu": "Poisson ratio mu",
}

BEAM_TEXT = {
    "L": "beam length L [m]",
    "rhoA": "mass per length rhoA [kg/m]",
    "EI": "bending stiffness EI [N m^2]",
}

_SECTION_KEYS = {
    "scene": ("name", "kind", "description"),
    "plate": ("a", "b", "h", "rho", "E", "mu"),
    "beam": ("L", "rhoA", "EI"),
    "hub": ("R", "J_oh", "setting_angle"),
    "modes": ("Nx", "Ny"),
    "model": ("order", "effects", "check_modes"),
    "motion": ("type", "Omega_s", "T", "Omega", "Omega0", "Omega1", "tau0", "tau", "t",
               "q0", "qd0", "theta0"),
    "time": ("t_end", "n_out"),
    "integrator": ("method", "rtol", "atol", "max_step", "max_steps", "max_wall_time"),
    "output": ("dir", "plots", "csv", "netcdf", "format", "dpi"),
    "modal": ("sigma", "mu", "delta", "gamma", "gamma_range", "Omega", "n_freq", "track", "prestress"),
    "tip": ("mass", "inertia"),
    "damping": ("stiffness_proportional", "mass_proportional"),
}

_KIND_SECTIONS = {
    "time": ("scene", "plate", "beam", "hub", "tip", "damping", "modes", "model", "motion", "time",
             "integrator", "output"),
    "modal": ("scene", "plate", "hub", "tip", "damping", "modes", "modal", "output"),
}

_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*\Z")


# ---------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Modes:
    """Assumed modes: Nx along x, Ny along y (1..MAX_MODES each); J = Nx Ny."""

    Nx: int
    Ny: int

    @property
    def J(self) -> int:
        """Number of generalized elastic coordinates ``Nx * Ny``."""
        return self.Nx * self.Ny


@dataclass(frozen=True)
class Motion:
    """Hub motion of a time scene.

    type:    one of MOTION_TYPES.  ``drive`` tells the family:
             ``"speed"`` (Omega(t) prescribed, no hub equation),
             ``"torque"`` (tau(t) given, hub equation integrated),
             ``"free"`` (tau = 0, hub equation integrated).
    Parameters, unused ones ``None``:
      Omega_s [rad/s], T [s]            spinup
      Omega [rad/s]                     constant_speed
      Omega0, Omega1 [rad/s], T [s]     ramp (Omega0 is also the initial hub
                                        speed of torque-driven and free motion)
      tau0 [N m], T [s]                 torque_pulse
      tau [N m]                         constant_torque
      table_t [s], table_values         speed_table (values: Omega [rad/s]) and
                                        torque_table (values: tau [N m])
    Initial state:
      q0 [m], qd0 [m/s]   length J each;  theta0 [rad];
      Omega0 [rad/s]      initial hub speed; for prescribed motion it is the
                          profile's value at t = 0 (the laws themselves are
                          evaluated by runtime.transient.drive, in C).
    """

    type: str
    Omega_s: float | None = None
    T: float | None = None
    Omega: float | None = None
    Omega0: float = 0.0
    Omega1: float | None = None
    tau0: float | None = None
    tau: float | None = None
    table_t: tuple[float, ...] = ()
    table_values: tuple[float, ...] = ()
    q0: tuple[float, ...] = ()
    qd0: tuple[float, ...] = ()
    theta0: float = 0.0

    @property
    def drive(self) -> str:
        """``"speed"``, ``"torque"`` or ``"free"``."""
        if self.type in PRESCRIBED_MOTIONS:
            return "speed"
        return "torque" if self.type in TORQUE_MOTIONS else "free"

    @property
    def prescribed(self) -> bool:
        """True when Omega(t) is prescribed (the hub has no equation of motion)."""
        return self.drive == "speed"


@dataclass(frozen=True)
class TimeGrid:
    """Simulated interval [0, t_end] [s] and number of output samples n_out (2..10^6)."""

    t_end: float
    n_out: int = 2001


@dataclass(frozen=True)
class Integrator:
    """ODE integrator: method (one of METHODS), relative/absolute tolerances,
    max_step [s] (0.0 = unlimited); budgets: max_steps step attempts (every
    method) and max_wall_time [s] (0.0 = unlimited; a run that uses it up ends
    as ``stopped``)."""

    method: str = "dop853"
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float = 0.0
    max_steps: int = DEFAULT_MAX_STEPS
    max_wall_time: float = 0.0


@dataclass(frozen=True)
class Output:
    """Where and what to write: dir (relative paths are relative to the working
    directory at run time; not created at load time), plots, csv, netcdf
    (``trajectory.nc``, time scenes); format of the figures (one of
    ``runtime.plots.figures.FORMATS``: png, svg, pdf) and dpi (PNG resolution)."""

    dir: Path
    plots: bool = True
    csv: bool = True
    netcdf: bool = False
    format: str = "png"
    dpi: int = 300


@dataclass(frozen=True)
class Modal:
    """Free-vibration sweep (docs/physics.md section 3), dimensionless.

    sigma = a/b [-], mu [-], delta = R/a [-],
    gamma: dimensionless spins ``Omega T*`` (strictly increasing, >= 0),
    Omega: the spins in rad/s when the scene gave them (then gamma = Omega T*), else None,
    n_freq: number of frequencies reported (1..J), track: "mac" | "sorted",
    prestress: "fibre" (the paper's fibre-wise centrifugal field) or "plane_stress"
    (the consistent membrane state of the clamped plate, ``runtime.model.prestress``).
    """

    sigma: float
    mu: float
    delta: float
    gamma: tuple[float, ...]
    Omega: tuple[float, ...] | None
    n_freq: int
    track: str = "mac"
    #: the centrifugal prestress: "fibre" (the paper's) or "plane_stress" (runtime.model.prestress)
    prestress: str = "fibre"


