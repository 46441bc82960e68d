"""One vocabulary for the columns of every table rotplate writes.

:data:`COLUMNS` maps each column name to its unit and meaning.  It is the one
place the names are decided; the writers take their names from it (through
:func:`column`) and every ``xarray`` object rotplate returns takes its
``units`` and ``long_name`` attributes from it (:func:`attrs`).  The tables:

* ``trajectory.csv`` of ``rotplate run`` (:meth:`runtime.Result.to_dataframe`);
* ``loci_sorted.csv`` and ``loci_tracked.csv`` of ``rotplate modes``, and the
  Campbell diagram's ``campbell_crossings.csv`` and ``campbell_curves.csv``;
* ``points.csv`` of ``rotplate sweep`` (:meth:`runtime.SweepResult.to_dataframe`,
  ``to_xarray``);
* ``cost.csv`` and ``cost_scaling.csv`` of ``rotplate cost``;
* ``comparison.csv`` of ``rotplate compare``.

The rule: a quantity with a unit is named ``<quantity>_<unit>``, the unit
spelled by :func:`column_name` (``m`` -> ``_m``, ``rad/s`` -> ``_rad_s``,
``kg m^2/s`` -> ``_kg_m2_s``, ``Hz`` -> ``_Hz``); a dimensionless number
(ratio, relative error, count, dimensionless frequency; unit ``"1"``) and a
text column (unit ``""``) have no suffix.  The same quantity has the same name
in every table.  ``{k}`` in a name stands for a mode number counted from 1
(``q3_m``, ``omega_2``).  JSON files keep their own keys (``summary.json``:
``peak_tip_deflection``, ``t_stop``, ...; ``cost.json``: a run's ``wall``,
``peak``, ...); ``cost.json`` and ``cost_scaling.csv`` say which column is which
key.

The table (``docs/columns.md`` shows the same, :func:`markdown_table`):
"""
from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["Column", "COLUMNS", "FIELDS", "column", "describe", "attrs", "field_attrs", "column_name", "markdown_table"]


@dataclass(frozen=True)
class Column:
    """A column's ``unit`` (``"1"``: a dimensionless number, ``""``: text) and ``meaning``."""

    unit: str
    meaning: str


def _c(unit: str, meaning: str) -> Column:
    return Column(unit, meaning)


#: Column name -> unit and meaning; ``{k}`` is a mode number (from 1).
COLUMNS: dict[str, Column] = {
    # -- a trajectory (trajectory.csv) --------------------------------------------------------
    "t_s": _c("s", "time"),
    "theta_rad": _c("rad", "hub angle"),
    "Omega_rad_s": _c("rad/s", "hub speed; in the loci CSVs the spin of a dimensional modal scene"),
    "tip_m": _c("m", "deflection at the monitor point: w(a, b/2) of a plate, w(L) of a beam"),
    "T_J": _c("J", "kinetic energy"),
    "U_J": _c("J", "strain energy"),
    "E_J": _c("J", "total energy T + U"),
    "H_kg_m2_s": _c("kg m^2/s", "hub angular momentum dT/dOmega"),
    "tau_N_m": _c("N m", "hub torque (applied, or needed by a prescribed motion)"),
    "power_W": _c("W", "power of the hub torque tau Omega"),
    "work_J": _c("J", "work of the hub torque"),
    "dissipation_W": _c("W", "power 2R taken out by structural damping"),
    "dissipated_J": _c("J", "energy taken out by structural damping"),
    "q{k}_m": _c("m", "generalized coordinate of mode k"),
    "qd{k}_m_s": _c("m/s", "generalized velocity of mode k"),
    # -- what a run gives (points.csv, cost.csv, comparison.csv) ------------------------------
    "scene": _c("", "scene name"),
    "label": _c("", "legend text of the run"),
    "structure": _c("", "plate or beam"),
    "status": _c("", "how the run (or point) ended: ok, invalid, diverged, failed, stopped, interrupted; "
                     "a sweep also rejected, pending; a cost ladder also skipped"),
    "message": _c("", "why, with the time"),
    "t_end_s": _c("s", "end of the simulated interval (time.t_end)"),
    "t_stop_s": _c("s", "where the run ended (t_end_s unless it stopped early)"),
    "peak_tip_m": _c("m", "largest |tip deflection| of the run"),
    "t_peak_s": _c("s", "time of that peak"),
    "rhs_evaluations": _c("1", "right-hand-side evaluations"),
    "steps": _c("1", "accepted integration steps"),
    "wall_time_s": _c("s", "wall time of the integration (cost.csv: the median of the repeats)"),
    "cpu_time_s": _c("s", "CPU time of the integration in its process (cost.csv: the median of the repeats)"),
    "power_balance": _c("1", "check: largest residual of the power balance E(t) - E(0) = W(t) - D(t), relative"),
    "energy_drift": _c("1", "check: relative drift of T + U while the hub turns freely"),
    "momentum_drift": _c("1", "check: relative drift of the hub momentum while the hub turns freely"),
    "model_error": _c("1", "check: estimated relative model error of the peak (polynomial orders)"),
    "mode_truncation": _c("1", "check: relative change of the peak with one more mode each way (check_modes)"),
    "peak_ratio": _c("1", "peak_tip_m of the run over that of the first run"),
    "max_tip_difference_m": _c("m", "largest |tip difference| to the first run over the interval both cover"),
    # -- a cost ladder (cost.csv; cost_scaling.csv) -------------------------------------------
    "role": _c("", "ladder, reference, ref-modes, ref-tol, model-ref or verify"),
    "order": _c("", "model order: zero, foac, hoc, exact"),
    "Nx": _c("1", "modes along the span"),
    "Ny": _c("1", "modes across the width"),
    "J": _c("1", "modes in all, Nx Ny"),
    "method": _c("", "integrator"),
    "rtol": _c("1", "relative tolerance of the integrator"),
    "repeats": _c("1", "timed runs of the configuration"),
    "wall_time_min_s": _c("s", "shortest integration wall time of the repeats"),
    "wall_time_max_s": _c("s", "longest integration wall time of the repeats"),
    "total_time_s": _c("s", "wall time of one whole simulate() call: model, integration, observables"),
    "cpu_share": _c("1", "CPU time / wall time of that call (below about 0.9: the core was shared)"),
    "wall_time_estimate_s": _c("s", "integration wall time estimated from the pilot run (inf: stopped)"),
    "h_omega": _c("1", "mean step times the highest linearized frequency (explicit C methods)"),
    "peak_err": _c("1", "relative error of the peak tip deflection against the reference run"),
    "rms_err": _c("1", "relative RMS error of the tip history against the reference run"),
    "peak_err_int": _c("1", "peak_err against the same model at a tight rtol: the integration error alone"),
    "rms_err_int": _c("1", "rms_err against the same model at a tight rtol: the integration error alone"),
    "rhs_time_s": _c("s", "one C right-hand side (cost_scaling.csv)"),
    "setup_time_s": _c("s", "coefficient setup with the caches cleared (cost_scaling.csv)"),
    "coef_bytes": _c("bytes", "memory of the coefficient arrays (cost_scaling.csv)"),
    "n_arrays": _c("1", "coefficient arrays (cost_scaling.csv)"),
    # -- free vibration (loci_*.csv; points.csv of a modal sweep) ------------------------------
    "gamma": _c("1", "dimensionless spin gamma = Omega T*"),
    "omega_{k}": _c("1", "dimensionless frequency omega = nu T* of mode k (sorted, or tracked locus k); "
                         "points.csv: at the point's last spin"),
    "nu_{k}_rad_s": _c("rad/s", "angular frequency nu = omega / T* of mode k (dimensional scenes)"),
    "nu_{k}_Hz": _c("Hz", "frequency nu / (2 pi) of mode k (dimensional scenes)"),
    "parity_{k}": _c("1", "symmetry class of mode k's shape (runtime.vibration.pencil.mode_parity_names)"),
    "sorted_index_{k}": _c("1", "sorted position (from 1) of tracked locus k"),
    "step_mac_{k}": _c("1", "smallest MAC of tracked locus k between two refined spins since the previous row"),
    "zeta_{k}": _c("1", "damping ratio of mode k (structural damping)"),
    "omega_d_{k}": _c("1", "dimensionless damped frequency of mode k (structural damping)"),
    "n_spins": _c("1", "spins of the point's sweep"),
    "gamma_last": _c("1", "the point's last spin, where its frequencies are taken"),
    "events": _c("1", "veering events found"),
    "event_list": _c("", "the events: modes, kind, crossing, gamma"),
    # -- the Campbell diagram (campbell_crossings.csv, campbell_curves.csv) ---------------------
    "speed_rpm": _c("rpm", "hub speed in revolutions per minute"),
    "nu_Hz": _c("Hz", "frequency of the tracked curve (a crossing: engine_order * speed_rpm / 60)"),
    "engine_order": _c("1", "engine order n of the excitation line nP"),
    "mode": _c("1", "tracked curve, numbered from 1"),
    "family": _c("", "mode family of the curve's shape at that speed"),
    # -- the bookkeeping of a sweep (points.csv) ----------------------------------------------
    "point": _c("1", "point number, from 0"),
    "id": _c("", "hash of the point's validated scene: its folder points/<id>"),
}

#: Scene field (the dotted name a sweep axis has) -> unit and meaning; others: dimensionless or text.
FIELDS: dict[str, Column] = {
    "plate.a": _c("m", "plate length a"), "plate.b": _c("m", "plate width b"),
    "plate.h": _c("m", "plate thickness h"), "plate.rho": _c("kg/m^3", "density rho"),
    "plate.E": _c("Pa", "Young's modulus E"), "plate.mu": _c("1", "Poisson ratio mu"),
    "beam.L": _c("m", "beam length L"), "beam.rhoA": _c("kg/m", "mass per length rhoA"),
    "beam.EI": _c("N m^2", "bending stiffness EI"),
    "hub.R": _c("m", "hub radius R"), "hub.J_oh": _c("kg m^2", "hub moment of inertia J_oh"),
    "hub.setting_angle": _c("deg", "setting angle beta"),
    "modes.Nx": _c("1", "modes along the span"), "modes.Ny": _c("1", "modes across the width"),
    "model.order": _c("", "model order"),
    "motion.Omega_s": _c("rad/s", "final spin speed Omega_s"), "motion.T": _c("s", "duration T"),
    "motion.Omega": _c("rad/s", "spin speed Omega"), "motion.Omega0": _c("rad/s", "initial spin speed Omega0"),
    "motion.Omega1": _c("rad/s", "final spin speed Omega1"), "motion.tau0": _c("N m", "torque amplitude tau0"),
    "motion.tau": _c("N m", "torque tau"), "motion.t": _c("s", "times of the torque table"),
    "motion.theta0": _c("rad", "initial hub angle theta0"),
    "time.t_end": _c("s", "end time t_end"), "time.n_out": _c("1", "output samples"),
    "integrator.method": _c("", "integrator"), "integrator.rtol": _c("1", "relative tolerance rtol"),
    "integrator.atol": _c("1", "absolute tolerance atol"), "integrator.max_step": _c("s", "maximum step"),
    "integrator.max_steps": _c("1", "step budget"), "integrator.max_wall_time": _c("s", "wall-time budget"),
    "modal.sigma": _c("1", "aspect ratio sigma = a/b"), "modal.mu": _c("1", "Poisson ratio mu"),
    "modal.delta": _c("1", "hub ratio delta = R/a"), "modal.Omega": _c("rad/s", "spin Omega"),
    "modal.n_freq": _c("1", "frequencies reported"),
    "tip.mass": _c("kg", "tip mass"), "tip.inertia": _c("kg m^2", "tip body's moment of inertia"),
    "damping.stiffness_proportional": _c("s", "stiffness-proportional damping c_K"),
    "damping.mass_proportional": _c("1/s", "mass-proportional damping c_M"),
}

_TEMPLATES = {re.compile("^" + re.escape(name).replace(r"\{k\}", "([1-9][0-9]*)") + "$"): name
              for name in COLUMNS if "{k}" in name}


def column_name(quantity: str, unit: str) -> str:
    """The column of ``quantity`` in ``unit``: ``tip`` + ``m`` -> ``tip_m``; ``Omega`` +
    ``rad/s`` -> ``Omega_rad_s``; ``H`` + ``kg m^2/s`` -> ``H_kg_m2_s``; no suffix for
    ``"1"`` or ``""``."""
    if unit in ("", "1"):
        return quantity
    return f"{quantity}_" + unit.replace("^", "").replace("/", "_").replace(" ", "_")


def column(name: str, k: int | None = None) -> str:
    """``name`` checked against the vocabulary (``{k}`` filled with ``k``): what a writer
    calls to name a column.  A name not in :data:`COLUMNS` raises ``KeyError``."""
    if name not in COLUMNS:
        raise KeyError(f"{name!r} is not a column of runtime.io.columns.COLUMNS")
    if "{k}" in name:
        if k is None:
            raise KeyError(f"{name!r} needs a mode number k")
        return name.replace("{k}", str(int(k)))
    return name


def describe(name: str) -> Column | None:
    """The unit and meaning of a column as written (``q3_m``, ``nu_2_Hz``), None if unknown."""
    if name in COLUMNS:
        return COLUMNS[name]
    for pattern, template in _TEMPLATES.items():
        m = pattern.match(name)
        if m:
            c = COLUMNS[template]
            return Column(c.unit, c.meaning.replace("mode k", f"mode {m.group(1)}")
                          .replace("locus k", f"locus {m.group(1)}"))
    return None


def attrs(name: str, fallback_unit: str = "1") -> dict:
    """``{"units": ..., "long_name": ...}`` of a column (the attributes of its ``xarray``
    variable); an unknown name gets ``fallback_unit`` and its own name."""
    c = describe(name)
    if c is None:
        return {"units": fallback_unit, "long_name": name}
    return {"units": c.unit, "long_name": c.meaning}


def field_attrs(field: str, values=()) -> dict:
    """``{"units": ..., "long_name": ...}`` of a scene field (a sweep axis): from
    :data:`FIELDS`, else dimensionless for numbers and ``""`` for text."""
    c = FIELDS.get(field)
    if c is not None:
        return {"units": c.unit, "long_name": f"{c.meaning} ({field})"}
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    return {"units": "1" if numeric and len(values) else "", "long_name": field}


def markdown_table() -> str:
    """:data:`COLUMNS` as a Markdown table: column, unit, meaning."""
    lines = ["| column | unit | meaning |", "|---|---|---|"]
    for name, c in COLUMNS.items():
        unit = {"1": "1 (dimensionless)", "": "text"}.get(c.unit, c.unit)
        lines.append(f"| `{name}` | {unit} | {c.meaning.replace('|', chr(92) + '|')} |")
    return "\n".join(lines) + "\n"


def _text_table() -> str:
    width = max(map(len, COLUMNS)) + 2
    return "".join(f"    {name:<{width}}{c.unit or 'text':<10}{c.meaning}\n" for name, c in COLUMNS.items())


__doc__ += "\n" + _text_table()
