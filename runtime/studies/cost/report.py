"""The report of a cost study: advice, cost scaling, tables, CSV/JSON files (:mod:`runtime.studies.cost.study`)."""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from derive.effects import ORDERS

from ...plumbing.signals import StopFlag
from ...scene.scene import Scene
from ..execution import KernelStage


from ...io.columns import COLUMNS, column
from .ladder import (_ROLES, ALL_METHODS, CSV_COLUMNS, OUTPUTS, RUN_COLUMNS, STABILITY, Config, Ladder, Run, configure,
                     errors, timed_simulation)

__all__ = ["Advice", "Scaling", "CostReport", "machine_info", "measured_method_costs", "MIN_CPU_SHARE",
           "SCALING_COLUMNS"]

#: Below this median CPU share (CPU time / wall time of the runs) the cores were
#: busy with other work while the ladder was timed: its wall times are then not
#: comparable between configurations, and the advice states no speed-ups.
MIN_CPU_SHARE = 0.8

#: The columns of cost_scaling.csv (runtime.io.columns) -> the key of a row of ``Scaling.rows``
#: (and of cost.json's ``scaling``).
SCALING_COLUMNS = {column(name): key for name, key in (
    ("order", "order"), ("Nx", "Nx"), ("Ny", "Ny"), ("J", "J"), ("rhs_time_s", "rhs_time"),
    ("rhs_evaluations", "rhs_evals"), ("setup_time_s", "setup_time"), ("coef_bytes", "coef_bytes"),
    ("n_arrays", "n_arrays"))}


@dataclass
class Advice:
    """The cheapest configuration meeting ``tolerance`` on ``output``."""

    tolerance: float
    output: str
    run: Run | None
    reference: Run
    uncertainty: float
    verified_error: float = float("nan")
    verified: bool | None = None
    message: str = ""
    clock: str = "wall"
    #: median CPU share of the ladder's runs (nan: not measured)
    cpu_share: float = float("nan")

    @property
    def timing_reliable(self) -> bool:
        """False when the ladder ran with a median CPU share below ``MIN_CPU_SHARE``."""
        return not (math.isfinite(self.cpu_share) and self.cpu_share < MIN_CPU_SHARE)

    @property
    def withheld(self) -> str:
        """Why no speed-up is stated ('' when it is)."""
        if self.timing_reliable:
            return ""
        return (f"speed-up not stated: the ladder ran with a median CPU share of {self.cpu_share:.2f} "
                f"(< {MIN_CPU_SHARE:g}: other work shared the cores), so its times are not comparable; "
                "rerun on an idle machine")

    @property
    def config(self) -> Config | None:
        return self.run.config if self.run else None

    @property
    def error(self) -> float:
        return self.run.error(self.output) if self.run else float("nan")

    @property
    def time(self) -> float:
        return self.run.time(self.clock) if self.run else float("nan")

    @property
    def speedup(self) -> float:
        if not self.run or not self.time > 0:
            return float("nan")
        return self.reference.time(self.clock) / self.time

    def as_dict(self) -> dict:
        return {"tolerance": self.tolerance, "output": self.output,
                "config": self.config.as_dict() if self.config else None,
                "error": self.error, "clock": self.clock, "time": self.time,
                "wall": self.run.wall if self.run else None, "cpu": self.run.cpu if self.run else None,
                "reference_time": self.reference.time(self.clock),
                "speedup": self.speedup if self.timing_reliable else None,
                "speedup_withheld": self.withheld or None, "cpu_share": self.cpu_share,
                "reference_uncertainty": self.uncertainty, "verified_error": self.verified_error,
                "verified": self.verified, "message": self.message}

    def text(self) -> str:
        what = {"peak": "peak tip deflection", "rms": "RMS tip trajectory"}[self.output]
        if self.run is None:
            return f"tolerance {self.tolerance:g} on the {what}: {self.message}"
        if self.timing_reliable:
            s = (f"tolerance {self.tolerance:g} on the {what}: cheapest is {self.config.label} "
                 f"(error {self.error:.2g}, {self.time:.3g} s {self.clock}), {self.speedup:.3g}x faster than the "
                 f"reference {self.reference.config.label} ({self.reference.time(self.clock):.3g} s)")
        else:
            s = (f"tolerance {self.tolerance:g} on the {what}: {self.config.label} meets it "
                 f"(error {self.error:.2g}); {self.withheld}")
        if self.verified is not None:
            s += (f"; re-run: error {self.verified_error:.2g} "
                  + ("meets it" if self.verified else "DOES NOT meet it"))
        return s


@dataclass
class Scaling:
    """Cost per model order versus J: rhs time [s], coefficient setup time [s],
    coefficient memory [bytes]; exponents fitted on log-log (J >= 4)."""

    motion: str
    rows: list[dict]
    exponents: dict

    def to_csv(self) -> str:
        """``cost_scaling.csv``: :data:`SCALING_COLUMNS` (the rows' keys are those of
        ``cost.json``'s ``scaling``)."""
        lines = [",".join(SCALING_COLUMNS)]
        for r in self.rows:
            lines.append(",".join(_fmt(r[key]) for key in SCALING_COLUMNS.values()))
        return "\n".join(lines) + "\n"


@dataclass
class CostReport:
    """All runs of a ladder, the reference and its convergence, the advice.

    scene: the time scene; ``ladder``: the configurations; ``runs``: every run
    (:class:`Run`: configuration, role, status, times [s], errors [relative]);
    ``repeats``, ``jobs``: timed runs per configuration and runs at a time;
    ``machine``: where it ran, with the load and the CPU steal; ``elapsed`` [s];
    ``scaling``: the cost per right-hand side against the mode count (or None);
    ``advice``: the cheapest configuration meeting a tolerance (or None);
    ``omega_max`` [rad/s]: the highest linearized frequency per mode count;
    ``clock``: ``"wall"`` or ``"cpu"``; ``notes``; ``stop_signal``: the signal
    that stopped the ladder early (None when it finished); ``kernels``: the
    kernels compiled (or found in the kernel cache) before the first run, with
    the compile time [s] (:class:`runtime.studies.execution.KernelStage`; no run's
    time contains a compile).
    """

    scene: Scene
    ladder: Ladder
    runs: list[Run]
    repeats: int
    jobs: int
    machine: dict
    elapsed: float = float("nan")
    scaling: Scaling | None = None
    advice: Advice | None = None
    omega_max: dict = field(default_factory=dict)
    clock: str = "wall"
    notes: list = field(default_factory=list)
    #: the signal that stopped the ladder early (the report then holds the runs that finished)
    stop_signal: int | None = None
    #: the kernels made ready before the first run, and how long their compile took
    kernels: KernelStage | None = None

    # -- lookups ----------------------------------------------------------
    def by_role(self, role: str) -> list[Run]:
        return [r for r in self.runs if r.role == role]

    @property
    def reference(self) -> Run:
        return self.by_role("reference")[0]

    @property
    def ladder_runs(self) -> list[Run]:
        return self.by_role("ladder")

    @property
    def cpu_share(self) -> float:
        """Median CPU share (CPU time / wall time) of the timed runs: near 1 when each
        run had a core to itself; nan when none was timed."""
        x = [r.cpu_share for r in self.runs if r.cpu_share is not None and math.isfinite(r.cpu_share)]
        return float(np.median(x)) if x else float("nan")

    @property
    def timing_warning(self) -> str:
        """A warning when the runs shared their cores ('' otherwise)."""
        share = self.cpu_share
        if not (math.isfinite(share) and share < MIN_CPU_SHARE):
            return ""
        return (f"WARNING the ladder ran with a median CPU share of {share:.2f} (below {MIN_CPU_SHARE:g}): "
                "other work shared the cores, so wall times are inflated unevenly and not comparable "
                "between configurations; the advice states no speed-ups. Rerun on an idle machine "
                "(or with --jobs 1)")

    def convergence(self) -> dict:
        """One more step in modes and in tolerance: how much each changes the
        reference, next to the smallest error reported."""
        out = {}
        for key in ("ref-modes", "ref-tol"):
            rs = self.by_role(key)
            r = rs[0] if rs else None
            out[key] = {"config": r.config.as_dict() if r else None, "status": r.status if r else "missing",
                        "message": r.message if r else "",
                        "peak": r.peak_err if r else float("nan"), "rms": r.rms_err if r else float("nan")}
        ref = self.reference
        for output in OUTPUTS:
            errs = [r.error(output) for r in self.ladder_runs if r.ok and r.error(output) > 0]
            fewer = [r.error(output) for r in self.ladder_runs
                     if r.ok and r.config.J < ref.config.J and r.error(output) > 0]
            d_modes, d_tol = out["ref-modes"][output], out["ref-tol"][output]
            smallest = min(errs) if errs else float("nan")
            smallest_fewer = min(fewer) if fewer else float("nan")
            out[output] = {
                "uncertainty": float(np.nanmax([d_modes, d_tol])) if np.isfinite([d_modes, d_tol]).any() else float("nan"),
                "modes_change": d_modes, "tolerance_change": d_tol,
                "smallest_error": smallest, "smallest_error_fewer_modes": smallest_fewer,
                "tolerance_converged": bool(d_tol < smallest) if np.isfinite(d_tol) and errs else None,
                "modes_converged": bool(d_modes < smallest_fewer) if np.isfinite(d_modes) and fewer else None,
            }
        return out

    def uncertainty(self, output: str) -> float:
        u = self.convergence()[output]["uncertainty"]
        return u if np.isfinite(u) else 0.0

    # -- advice -----------------------------------------------------------
    def cheapest(self, tolerance: float, output: str = "peak") -> Advice:
        """Cheapest configuration with ``error + reference uncertainty <= tolerance``.

        Parameters
        ----------
        tolerance : float
            Largest relative error [-] accepted, against the reference run.
        output : {"peak", "rms"}
            What is compared: the peak tip deflection or the RMS tip trajectory.

        Returns
        -------
        Advice
            The cheapest run by the report's clock (``run`` None, with the
            reason in ``message``, when no run is shown to meet the tolerance).
        """
        if output not in OUTPUTS:
            raise ValueError(f"output must be one of {OUTPUTS}, not {output!r}")
        ref = self.reference
        unc = self.uncertainty(output)
        clock = self.clock
        cands = [r for r in self.ladder_runs + [ref] if r.ok and np.isfinite(r.time(clock))
                 and r.error(output) + unc <= tolerance]
        if not cands:
            ok = [r for r in self.ladder_runs if r.ok and np.isfinite(r.error(output))]
            best = min(ok, key=lambda r: r.error(output)) if ok else None
            msg = "no configuration of the ladder is shown to meet it"
            if unc >= tolerance:
                msg += (f": the reference itself is uncertain by {unc:.2g} (one more step in modes or "
                        "tolerance changes it that much); extend the ladder to more modes")
            elif best is not None:
                msg += f"; the most accurate run is {best.config.label} (error {best.error(output):.2g})"
            return Advice(tolerance, output, None, ref, unc, message=msg, clock=clock, cpu_share=self.cpu_share)
        best = min(cands, key=lambda r: r.time(clock))
        return Advice(tolerance, output, best, ref, unc, clock=clock, cpu_share=self.cpu_share,
                      message=f"error {best.error(output):.2g} + reference uncertainty {unc:.2g} <= {tolerance:g}")

    def verify(self, advice: Advice, stop: StopFlag | None = None) -> Advice:
        """Re-run the advised configuration; its error must meet the tolerance
        (``stop``: shared with the run, which raises :class:`Interrupted` when stopped).

        Parameters
        ----------
        advice : Advice
            From :meth:`cheapest` (returned as is when it advises no run).
        stop : StopFlag, optional
            The stop flag the re-run watches.

        Returns
        -------
        Advice
            ``advice`` itself, with ``verified_error`` [-] (relative) and
            ``verified`` set.
        """
        if advice.run is None:
            return advice
        res = timed_simulation(configure(self.scene, advice.config), stop=stop).result
        ref = self.reference
        if res.status != "ok" or res.t.size != ref.tip.size:
            advice.verified_error, advice.verified = float("nan"), False
        else:
            e = errors(np.asarray(res.tip), ref.tip)[OUTPUTS.index(advice.output)]
            advice.verified_error = e
            advice.verified = bool(e + advice.uncertainty <= advice.tolerance)
        return advice

    # -- output -----------------------------------------------------------
    def rows(self) -> list[dict]:
        """The rows of ``cost.csv`` (:data:`CSV_COLUMNS`), one per run."""
        return [r.row() for r in self.runs]

    def to_csv(self) -> str:
        """One row per run, one header line (``pandas.read_csv`` reads it as is);
        what the columns mean is in the JSON summary (``columns``)."""
        lines = [",".join(CSV_COLUMNS)]
        for row in self.rows():
            lines.append(",".join(_fmt(row[c]) for c in CSV_COLUMNS))
        return "\n".join(lines) + "\n"

    def columns(self) -> dict:
        """What each column of ``cost.csv`` is: ``{name: {"unit", "meaning", "json"}}``, ``json``
        the key of the same value in ``cost.json``'s ``runs`` (:mod:`runtime.io.columns`)."""
        own = {"status": "ok | diverged | skipped | interrupted",
               "wall_time_s": "median integration wall time of up to `repeats` runs",
               "cpu_time_s": "median integration CPU time of this process of up to `repeats` runs",
               "peak_err_int": f"peak_err against the same model at rtol {self.ladder.model_ref_rtol:g}: "
                               "the integration error alone",
               "rms_err_int": f"rms_err against the same model at rtol {self.ladder.model_ref_rtol:g}: "
                              "the integration error alone"}
        return {name: {"unit": COLUMNS[name].unit, "meaning": own.get(name, COLUMNS[name].meaning), "json": key}
                for name, key in RUN_COLUMNS.items()}

    def summary(self) -> dict:
        ref = self.reference
        adv = {}
        for output in OUTPUTS:
            for tol in (1e-2, 1e-3, 1e-4, 1e-6):
                a = self.cheapest(tol, output)
                adv[f"{output}@{tol:g}"] = a.as_dict()
        return {
            "scene": self.scene.name, "source": self.scene.source, "columns": self.columns(),
            "t_end": self.scene.time.t_end, "n_out": self.scene.time.n_out,
            "machine": self.machine, "repeats": self.repeats, "jobs": self.jobs, "elapsed": self.elapsed,
            "kernels": self.kernels.as_dict() if self.kernels else None,
            "clock": self.clock, "cpu_share": self.cpu_share, "min_cpu_share": MIN_CPU_SHARE,
            "timing_warning": self.timing_warning or None,
            "ladder": dataclasses.asdict(self.ladder),
            "reference": {"config": ref.config.as_dict(), "wall": ref.wall, "peak": ref.peak,
                          "t_peak": ref.t_peak, "status": ref.status},
            "convergence": self.convergence(),
            "omega_max": self.omega_max, "notes": self.notes,
            "advice": self.advice.as_dict() if self.advice else None,
            "cheapest": adv,
            "scaling": {"motion": self.scaling.motion, "exponents": self.scaling.exponents,
                        "rows": self.scaling.rows} if self.scaling else None,
            "runs": [r.record() for r in self.runs],
        }

    def stability_floors(self) -> dict:
        """``{method: (evaluations per step, stability radius, floor)}`` of the explicit
        C methods in the ladder: the fewest right-hand-side evaluations over ``t_end``
        that stability allows at the sweep modes' highest linearized frequency
        (``floor = stages t_end omega_max / radius``; nan when it was not measured)."""
        nx, ny = self.ladder.sweep_modes
        w = self.omega_max.get(f"{nx}x{ny}", float("nan"))
        t_end = self.scene.time.t_end
        return {m: (stages, radius, stages * t_end * w / radius)
                for m, (stages, radius) in STABILITY.items() if m in ("dop853", "dopri5") and m in self.ladder.methods}

    def table(self) -> str:
        """Readable table of the ladder (and the reference chain)."""
        hdr = f"{'role':9s} {'order':5s} {'modes':5s} {'method':12s} {'rtol':>7s} {'status':8s} " \
              f"{'wall[s]':>8s} {'cpu[s]':>8s} {'n':>2s} {'nfev':>8s} {'h*w':>5s} {'peak err':>9s} {'rms err':>9s} " \
              f"{'int err':>9s} {'E drift':>8s}  note"
        lines = [hdr, "-" * len(hdr)]
        seen = set()
        for r in sorted(self.runs, key=_run_key):
            c = r.config
            if (r.role, c) in seen:
                continue
            seen.add((r.role, c))
            note = ""
            if r.status == "diverged":
                note = f"diverged at t = {r.t_stop:.4g} s: {r.message}"
            elif r.status == "skipped":
                note = r.message
            lines.append(f"{r.role:9s} {c.order:5s} {c.modes:5s} {c.method:12s} {c.rtol:7.0e} {r.status:8s} "
                         f"{_g(r.wall, 8)} {_g(r.cpu, 8)} {r.repeats:2d} {r.nfev:8d} {_g(r.h_omega, 5, 2)} "
                         f"{_g(r.peak_err, 9)} {_g(r.rms_err, 9)} {_g(r.peak_err_int, 9)} "
                         f"{_g(r.energy_drift, 8)}  {note[:110]}")
        conv = self.convergence()
        ref = self.reference
        lines += [""] + ([self.kernels.text()] if self.kernels else []) + self.notes + [
            f"reference: {ref.config.label}, wall {ref.wall:.3g} s, peak {ref.peak:.6g} m at t = {ref.t_peak:.4g} s"]
        lines.append(f"median CPU share of the runs {_g(self.cpu_share)} (CPU time / wall time; "
                     f"below {MIN_CPU_SHARE:g} the times are not comparable)")
        if self.timing_warning:
            lines.append(self.timing_warning)
        for output in OUTPUTS:
            c = conv[output]
            lines.append(f"  {output:4s}: one more mode step changes it by {_g(c['modes_change'])}, "
                         f"rtol/10 by {_g(c['tolerance_change'])}; smallest error reported {_g(c['smallest_error'])} "
                         f"(with fewer modes {_g(c['smallest_error_fewer_modes'])})")
        return "\n".join(lines)

    @classmethod
    def from_files(cls, folder) -> "CostReport":
        """The report of a ladder written earlier (its ``cost.json``), enough to
        draw its figures and tables again; no run is repeated (the tip
        histories are not stored, so errors are the stored ones).

        Parameters
        ----------
        folder : str or path-like
            The output folder of the ladder, holding ``cost.json``.

        Returns
        -------
        CostReport
            The runs, ladder, scaling and kernels as stored (its ``scene`` only
            the name and times).
        """
        import json
        from types import SimpleNamespace
        folder = Path(folder)
        data = json.loads((folder / "cost.json").read_text())

        def num(x):
            return float("nan") if x is None else x

        runs = []
        for row in data["runs"]:
            # a record of cost.json (its own keys); a row named like cost.csv is read too
            row = {**{key: row[name] for name, key in RUN_COLUMNS.items() if name in row}, **row}
            cfg = Config(row["order"], int(row["Nx"]), int(row["Ny"]), row["method"], float(row["rtol"]))
            r = Run(cfg, role=row["role"], status=row["status"], message=row.get("message") or "")
            for k in ("t_stop", "wall", "cpu", "total_time", "cpu_share", "estimate", "peak", "t_peak", "h_omega",
                      "energy_drift", "power_balance", "peak_err", "rms_err", "peak_err_int", "rms_err_int"):
                setattr(r, k, num(row.get(k)))
            r.nfev, r.nstep = int(row.get("nfev") or 0), int(row.get("nstep") or 0)
            n = int(row.get("repeats") or 0)
            r.walls = (r.wall,) * n if math.isfinite(r.wall) else ()
            runs.append(r)
        lad = {k: v for k, v in data["ladder"].items() if k in Ladder.__dataclass_fields__}
        for k, v in lad.items():
            if isinstance(v, list):
                lad[k] = tuple(tuple(x) if isinstance(x, list) else x for x in v)
        scene = SimpleNamespace(name=data["scene"], time=SimpleNamespace(t_end=data["t_end"], n_out=data["n_out"]),
                                output=SimpleNamespace(format="png", dpi=300))
        rep = cls(scene, Ladder(**lad), runs, int(data.get("repeats") or 1), int(data.get("jobs") or 1),
                  data.get("machine") or {}, clock=data.get("clock") or "wall")
        rep.omega_max = data.get("omega_max") or {}
        if data.get("kernels"):
            rep.kernels = KernelStage.from_dict(data["kernels"])
        sc = data.get("scaling")
        if sc:
            rep.scaling = Scaling(sc["motion"], sc["rows"], sc["exponents"])
        return rep

    def write(self, out_dir, prefix: str = "cost", plots: bool = True) -> list[Path]:
        """The scene, a summary with provenance, CSV, JSON and figures, as one set
        (``runtime.io.outdir``); returns the paths.

        Parameters
        ----------
        out_dir : str or path-like
            The output folder.
        prefix : str
            Stem of the CSV, JSON and figure names (``<prefix>.csv``, ...).
        plots : bool
            Also draw the figures.

        Returns
        -------
        list of Path
            The files written, in ``out_dir``.
        """
        from ..._version import __version__
        from ...io.outdir import ResultDir
        from ...io.provenance import provenance
        from ...io.jsonfile import dumps
        out = Path(out_dir)
        with ResultDir(out) as rd:
            rd.write_text("scene.toml", self.scene.to_toml(
                header=f"scene of a rotplate {__version__} cost ladder (`rotplate cost scene.toml`)"))
            rd.write_text("summary.json", dumps({
                "scene": self.scene.name, "kind": "cost",
                "status": "ok" if self.stop_signal is None else "interrupted", "runs": len(self.runs),
                "parameters": self.scene.to_dict(), "rotplate": provenance(kernel=None)}))
            rd.write_text(f"{prefix}.csv", self.to_csv())
            rd.write_text(f"{prefix}.json", dumps(self.summary()))
            if self.scaling:
                rd.write_text(f"{prefix}_scaling.csv", self.scaling.to_csv())
            if plots:
                from ...plots import cost as cost_plots
                for p in cost_plots.write_figures(self, rd.staging, prefix):
                    rd.written.append(p.name)
            names = list(rd.written)
        return [out / n for n in names]


def _run_key(r: Run):
    order = {o: i for i, o in enumerate(ORDERS)}
    meth = {m: i for i, m in enumerate(ALL_METHODS)}
    c = r.config
    return (_ROLES.index(r.role), order.get(c.order, 9), c.J, c.modes, meth.get(c.method, 9), -c.rtol)


def _g(x, width: int = 0, prec: int = 3) -> str:
    s = "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{prec}g}"
    return s.rjust(width) if width else s


def _fmt(x) -> str:
    if isinstance(x, str):
        return '"' + x.replace('"', "'") + '"' if ("," in x or '"' in x) else x
    if isinstance(x, float):
        return repr(x) if math.isfinite(x) else ("nan" if math.isnan(x) else ("inf" if x > 0 else "-inf"))
    return str(x)


def _cpu_ticks() -> list[int] | None:
    """Aggregate /proc/stat cpu ticks (user nice system idle iowait irq softirq steal ...)."""
    try:
        with open("/proc/stat") as f:
            return [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None


def _steal(t0, t1) -> float:
    """Fraction of CPU time the hypervisor took (steal) between two tick samples."""
    if not t0 or not t1 or len(t0) < 8:
        return float("nan")
    d = [b - a for a, b in zip(t0, t1)]
    total = sum(d[:8])
    return d[7] / total if total > 0 else float("nan")


def machine_info() -> dict:
    """The machine a ladder ran on (:func:`runtime.io.provenance.machine`), the
    software versions, and the load when it started."""
    from ...io.provenance import environment, machine
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    return {**machine(), **environment(), "load_average_1min": load}


def measured_method_costs(scene: Scene, cost_json) -> str | None:
    """What a cost ladder of ``scene`` written earlier (``cost_json``, a
    ``cost.json`` of :meth:`CostReport.write`) measured about explicit against
    implicit methods at the scene's model and modes, as one sentence; None when
    there is no such file or it is of another scene (name, t_end) or has no
    finished runs of both kinds.  This is what a run's stiffness note quotes
    instead of guessing which method is cheaper."""
    import json
    from .ladder import EXPLICIT_METHODS, IMPLICIT_METHODS
    try:
        data = json.loads(Path(cost_json).read_text())
    except (OSError, ValueError):
        return None
    if data.get("scene") != scene.name or data.get("t_end") != scene.time.t_end:
        return None
    J = (scene.modes.Nx, scene.modes.Ny)
    best: dict[str, tuple[float, str]] = {}
    shares = []
    for r in data.get("runs", []):
        if (r.get("role") != "ladder" or r.get("status") != "ok" or r.get("order") != scene.order
                or (r.get("Nx"), r.get("Ny")) != J or not isinstance(r.get("wall"), (int, float))):
            continue
        kind = "explicit" if r["method"] in EXPLICIT_METHODS else "implicit" if r["method"] in IMPLICIT_METHODS else None
        if kind is None:
            continue
        if isinstance(r.get("cpu_share"), (int, float)):
            shares.append(r["cpu_share"])
        if kind not in best or r["wall"] < best[kind][0]:
            best[kind] = (float(r["wall"]), f"{r['method']} rtol {r['rtol']:g}")
    if len(best) < 2:
        return None
    (te, ce), (ti, ci) = best["explicit"], best["implicit"]
    verdict = (f"the fastest implicit run was {ti / te:.3g}x slower" if ti > te else
               f"the fastest implicit run was {te / ti:.3g}x faster")
    text = (f"the cost ladder in {Path(cost_json).parent} measured at {scene.order} {J[0]}x{J[1]}: fastest explicit "
            f"{ce} {te:.3g} s, fastest implicit {ci} {ti:.3g} s: {verdict}")
    share = float(np.median(shares)) if shares else float("nan")
    if np.isfinite(share) and share < MIN_CPU_SHARE:
        text += f" (but it ran with a median CPU share of {share:.2f}: the times are not reliable)"
    return text
