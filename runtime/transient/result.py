"""The outcome of a time-domain run and its tabular forms.

:class:`Result` holds the trajectory (named arrays with units), the physics
checks, the status and the provenance of the run.  Its table has one column
per quantity with the unit in the column name (``t_s``, ``tip_m``,
``q3_m``): the same table is ``trajectory.csv``, :meth:`Result.to_dataframe`
and, with units as attributes, :meth:`Result.to_xarray` (``trajectory.nc``).

Modes are numbered from 1 everywhere, as in the basis: mode
``j = (r - 1) Ny + s`` with ``r = 1..Nx`` along the span and ``s = 1..Ny``
across the width; ``q[:, j - 1]`` is mode ``j``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..io.columns import attrs as column_attrs, column_name
from ..io.jsonfile import dumps

__all__ = ["Result", "UNITS", "STATUSES", "column_name"]

UNITS = {"t": "s", "theta": "rad", "Omega": "rad/s", "Omegadot": "rad/s^2", "q": "m", "qd": "m/s",
         "tip": "m", "T": "J", "U": "J", "E": "J", "H": "kg m^2/s", "tau": "N m", "power": "W",
         "work": "J", "dissipation": "W", "dissipated": "J"}

#: Scalar series of a trajectory, in table order (then q1..qJ, qd1..qdJ).
SERIES = ("t", "theta", "Omega", "tip", "T", "U", "E", "H", "tau", "power", "work")
#: Series a run has only with structural damping (``Result.series()``), after SERIES.
DAMPING_SERIES = ("dissipation", "dissipated")

#: What a run can end as.
STATUSES = {
    "ok": "reached t_end",
    "invalid": "reached t_end, but far outside the model order's validity: the estimated model error "
               "of the peak exceeds 50 % (the exact order is right there)",
    "diverged": "the model left its domain (mass matrix lost positive definiteness, unbounded "
                "deflection, non-finite state, or a step collapse at a singularity)",
    "failed": "the integrator could not continue although the model stayed in its domain",
    "stopped": "a step or wall-time budget was used up before t_end",
    "interrupted": "a stop signal (Ctrl-C, SIGTERM, SIGHUP) arrived",
}


@dataclass
class Result:
    """Outcome of one simulation.

    Arrays (rows = output times): ``t`` [s], ``theta`` [rad], ``Omega``
    [rad/s], ``q`` (n, J) [m], ``qd`` (n, J) [m/s], ``tip`` = w(a, b/2) (plate) or w(L) (beam) [m],
    ``T``, ``U``, ``E = T + U`` [J], ``H`` hub angular momentum [kg m^2/s],
    ``tau`` hub torque (applied, or needed by a prescribed motion) [N m],
    ``power = tau Omega`` [W], ``work`` = its integral from 0 [J];
    with structural damping ``dissipation = 2 R`` [W] (the power the Rayleigh
    function takes out) and ``dissipated`` = its integral from 0 [J], else None.
    status: one of :data:`STATUSES`; message says why, with the time.
    scene: the validated scene; ``t_stop`` [s]: where the run ended; ``nfev``,
    ``nstep``: right-hand-side evaluations and accepted steps; ``wall_time``,
    ``cpu_time`` [s] of the integration and ``started`` (Unix time);
    ``checks``: the physics checks (name -> value, bound, passed, message);
    ``diagnostics``: notes such as the stiffness of the steps; ``units``: the
    unit of each array; ``free_from`` [s]: when the hub starts turning freely
    (None if it never does).
    provenance: how it was made (``runtime.io.provenance``: version, source
    revision, kernel, software, machine, command); ``stop_signal``: the signal
    number when interrupted by one.
    """

    scene: object
    status: str
    message: str
    t: np.ndarray
    theta: np.ndarray
    Omega: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tip: np.ndarray = None
    T: np.ndarray = None
    U: np.ndarray = None
    E: np.ndarray = None
    H: np.ndarray = None
    tau: np.ndarray = None
    power: np.ndarray = None
    work: np.ndarray = None
    dissipation: np.ndarray = None
    dissipated: np.ndarray = None
    t_stop: float = 0.0
    nfev: int = 0
    nstep: int = 0
    wall_time: float = 0.0
    cpu_time: float = float("nan")
    started: float = 0.0
    checks: dict = field(default_factory=dict)
    diagnostics: dict = field(default_factory=dict)
    units: dict = field(default_factory=lambda: dict(UNITS))
    provenance: dict = field(default_factory=dict)
    stop_signal: int | None = None
    #: time [s] from which the hub turns freely (no torque), None if it never does
    free_from: float | None = None

    # -- figures ------------------------------------------------------------
    @property
    def peak_tip(self) -> tuple[float, float]:
        """(``max |w_tip|`` [m], time of it [s]) over the computed trajectory."""
        if self.tip is None or self.tip.size == 0:
            return float("nan"), float("nan")
        k = int(np.argmax(np.abs(self.tip)))
        return float(abs(self.tip[k])), float(self.t[k])

    @property
    def warnings(self) -> list[str]:
        return [c["message"] for c in self.checks.values() if not c["passed"]]

    @property
    def J(self) -> int:
        return int(self.q.shape[1])

    def series(self) -> tuple[str, ...]:
        """Names of the scalar series this run has: SERIES, and DAMPING_SERIES with damping."""
        return SERIES + tuple(k for k in DAMPING_SERIES if getattr(self, k) is not None)

    # -- tables -------------------------------------------------------------
    def columns(self) -> dict[str, np.ndarray]:
        """The trajectory as ``{column name with unit: array}`` (see the module docstring)."""
        cols = {column_name(k, self.units[k]): np.asarray(getattr(self, k)) for k in self.series()}
        for name, arr in (("q", self.q), ("qd", self.qd)):
            for j in range(self.J):
                cols[column_name(f"{name}{j + 1}", self.units[name])] = arr[:, j]
        return cols

    def to_dataframe(self):
        """``pandas.DataFrame`` with the columns of :meth:`columns` (the CSV's)."""
        import pandas as pd
        return pd.DataFrame(self.columns())

    def to_xarray(self):
        """``xarray.Dataset`` over ``time`` (and ``mode`` = 1..J for q, qd); each variable
        and coordinate has ``units`` and ``long_name`` (those of its column,
        :mod:`runtime.io.columns`), the scene and provenance are global attributes."""
        import xarray as xr
        nx, ny = self.scene.modes.Nx, self.scene.modes.Ny
        modes = np.arange(1, self.J + 1)

        def meta(k: str) -> dict:
            return {"units": self.units[k], "long_name": column_attrs(column_name(k, self.units[k]))["long_name"]}

        data = {k: ("time", np.asarray(getattr(self, k)), meta(k)) for k in self.series() if k != "t"}
        for k, col in (("q", "q{k}_m"), ("qd", "qd{k}_m_s")):
            long_name = column_attrs(col)["long_name"].replace("mode k", "a mode")
            data[k] = (("time", "mode"), getattr(self, k), {"units": self.units[k], "long_name": long_name})
        one = {"units": "1"}
        coords = {"time": ("time", self.t, meta("t")),
                  "mode": ("mode", modes, {**one, "long_name": "mode number j = (r - 1) Ny + s"}),
                  "mode_r": ("mode", (modes - 1) // ny + 1, {**one, "long_name": "span index r (1..Nx)"}),
                  "mode_s": ("mode", (modes - 1) % ny + 1, {**one, "long_name": "width index s (1..Ny)"})}
        attrs = {"title": f"rotplate scene {self.scene.name}", "status": self.status,
                 "message": self.message, "modes": f"{nx}x{ny}",
                 "summary_json": dumps(self.summary())}
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def summary(self) -> dict:
        """Status, figures, checks and how the run was made (the ``summary.json``);
        a function of the scene and the machine only (times are in :meth:`timing`)."""
        peak, t_peak = self.peak_tip
        sc = self.scene
        return {
            "scene": sc.name, "status": self.status, "message": self.message,
            "t_end": sc.time.t_end, "t_stop": self.t_stop,
            "peak_tip_deflection": peak, "peak_tip_time": t_peak,
            "rhs_evaluations": self.nfev, "steps": self.nstep,
            "checks": self.checks, "warnings": self.warnings, "diagnostics": self.diagnostics,
            "units": self.units,
            "parameters": sc.to_dict(),
            "rotplate": self.provenance,
        }

    # -- display ------------------------------------------------------------
    def _lines(self) -> list[str]:
        sc = self.scene
        peak, t_peak = self.peak_tip
        n = int(self.t.size)
        span = f"t = 0 .. {self.t_stop:.4g} s of {sc.time.t_end:g} s ({n} samples)" if n else "no samples"
        lines = [f"{sc.name}: {self.status}" + (f" - {self.message}" if self.message else ""),
                 f"{sc.order}, {sc.modes.Nx}x{sc.modes.Ny} modes, {sc.integrator.method} rtol "
                 f"{sc.integrator.rtol:g}; {span}",
                 f"peak tip deflection {peak:.5g} m at t = {t_peak:.4g} s"]
        lines += [f"{name}: {_check_text(c)}" for name, c in self.checks.items()]
        return lines

    def __repr__(self) -> str:
        """The run in a few lines: status, model, peak and every check."""
        first, *rest = self._lines()
        return "<Result " + first + ("\n  " + "\n  ".join(rest) if rest else "") + ">"

    def _repr_html_(self) -> str:
        """The same summary as a small table, for notebooks."""
        from html import escape
        first, model, peak, *checks = self._lines()
        rows = "".join(f"<tr><td>{escape(a)}</td><td>{escape(b)}</td></tr>"
                       for a, _, b in (c.partition(": ") for c in checks))
        return (f"<div><b>{escape(first)}</b><br>{escape(model)}<br>{escape(peak)}"
                f"<table>{rows}</table></div>")

    def timing(self) -> dict:
        """What differs between runs of the same scene (the ``timing.json``)."""
        from ..io.provenance import timing
        return timing(self.wall_time, self.started, self.cpu_time)


def _check_text(check: dict) -> str:
    """``value (bound b): passed`` or the check's own message when it failed."""
    if not check["passed"]:
        return check["message"]
    value = check.get("value")
    return "passed" if value is None else f"{value:.3g} (bound {check['bound']:.3g}), passed"
