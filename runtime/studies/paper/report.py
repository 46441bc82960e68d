"""The paper's results regenerated next to the published ones: ``rotplate paper``.

``paper_report(quick=False, jobs=None) -> PaperReport`` runs the shipped
scenes that stand for Fang & Zhang 2016's results (``runtime.studies.paper.values``:
``TIME_CASES``, ``MODAL_CASES``), draws the figures like the paper's
(model orders overlaid on one axes, each run's end marked where it
diverged; the free phase on its own scale; the veering loci; nodal lines)
and sets every number beside the paper's printed value or description,
with the difference and whether it agrees:

* printed digits (Table 1) agree when rotplate's value rounds to them
  (difference within half a unit of the last printed digit);
* values the text gives as "about" (约为) agree within ``ABOUT_REL`` (10 %)
  for deflections and ``ABOUT_GAMMA`` for the spins it reads off Fig. 6;
* a claim ("hoc and foac agree closely", "foac soon diverges", "T + U is
  constant") is turned into a stated, measured criterion (``AGREE_CLOSE``,
  the run's own energy-drift check, ...); what cannot be measured is shown
  in a figure and said to be a visual comparison.

``PaperReport.write(out_dir)`` writes ``report.md`` (the report), its
figures and ``summary.json`` (every row as data, and how the report was
made) as one set (:class:`runtime.io.outdir.ResultDir`);
``PaperReport.write_docs(md_path, figures_dir)`` writes the same report with
links relative to another folder (``make paper`` puts it in docs/paper.md
and docs/figures/paper/).  ``quick`` cuts each time scene short after the
feature the paper quotes (and drops the extra runs), for tests.
"""
from __future__ import annotations

import math
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import values as PV
from ..._version import __version__
from ...plumbing.signals import Interrupted, StopFlag, stop_requests
from ..execution import KernelStage, prepare_kernels, run_tasks

__all__ = ["Row", "PaperReport", "paper_report", "ABOUT_REL", "ABOUT_GAMMA", "AGREE_CLOSE", "QUICK_T_END"]

#: "about x" (约为 x) of a deflection: agreement within this relative difference.
ABOUT_REL = 0.10
#: "gamma about x" of a veering event read off Fig. 6: agreement within this difference.
ABOUT_GAMMA = 0.5
#: "agree closely" (高度吻合) of two histories: largest difference over the run
#: within this fraction of the peak deflection.
AGREE_CLOSE = 0.05
#: "slightly smaller" (稍小于): the plate's peak between these fractions of the beam's.
SLIGHTLY_SMALLER = (0.8, 1.0)

#: quick mode: each time scene ends shortly after the feature the paper quotes
#: (the peak; for the 60 N m pulse half a second of the free phase).
QUICK_T_END = {"spinup": 3.5, "torque5": 2.0, "torque60": 2.5, "fig5": 2.5}

#: The spins of the nodal-line panels of Figs. 7-9 (the paper's 12, 13.4, 14.4,
#: 14.5 and the steps around them) and of the overlays of Fig. 10.
NODAL_GAMMAS = (12.0, 13.0, 13.4, 14.0, 14.4, 14.5, 15.0)
NODAL_MODES = (4, 5, 6)
OVERLAY_MODES = (5, 6)


@dataclass
class Row:
    """One comparison: what (``item``), the paper's value or words, rotplate's,
    the difference, the criterion and whether it holds (None: no criterion,
    shown for information or as a figure)."""

    section: str
    item: str
    paper: str
    rotplate: str
    difference: str = ""
    criterion: str = ""
    agrees: bool | None = None
    source: str = ""
    value: float | None = None           # rotplate's number, when there is one
    paper_value: float | None = None

    def cells(self) -> list[str]:
        verdict = {True: "yes", False: "**no**", None: "-"}[self.agrees]
        return [self.item, self.paper, self.rotplate, self.difference or "-", self.criterion or "-", verdict]

    def as_dict(self) -> dict:
        return {"section": self.section, "item": self.item, "paper": self.paper, "rotplate": self.rotplate,
                "difference": self.difference, "criterion": self.criterion, "agrees": self.agrees,
                "source": self.source, "value": self.value, "paper_value": self.paper_value}


@dataclass
class Section:
    key: str
    title: str
    text: list[str] = field(default_factory=list)     # Markdown paragraphs
    rows: list[Row] = field(default_factory=list)
    figures: list[tuple[str, str]] = field(default_factory=list)   # (file name, caption)


@dataclass
class PaperReport:
    """The paper regenerated: ``sections`` (each with its rows of paper value,
    rotplate value and verdict, its text and figures), ``figures`` (name ->
    bytes), ``made`` (how the report was made: command, versions, machine, wall
    time) and ``quick`` (the time scenes were cut short)."""

    sections: list[Section]
    figures: dict[str, bytes]
    made: dict
    quick: bool = False

    @property
    def rows(self) -> list[Row]:
        return [r for s in self.sections for r in s.rows]

    def section(self, key: str) -> Section:
        return next(s for s in self.sections if s.key == key)

    def row(self, section: str, item_start: str) -> Row:
        """The first row of ``section`` whose item starts with ``item_start``.

        Parameters
        ----------
        section : str
            Key of the section (``table1``, ``fig2``, ..., ``fig7_10``).
        item_start : str
            The start of the row's item text.

        Returns
        -------
        Row
            The row (StopIteration when there is none).
        """
        return next(r for r in self.section(section).rows if r.item.startswith(item_start))

    @property
    def disagreements(self) -> list[Row]:
        return [r for r in self.rows if r.agrees is False]

    # -- text ---------------------------------------------------------------
    def markdown(self, figure_prefix: str = "") -> str:
        m = self.made
        judged = [r for r in self.rows if r.agrees is not None]
        ok = sum(bool(r.agrees) for r in judged)
        out = ["# Fang & Zhang 2016 reproduced by rotplate", "",
               f"The results of *{PV.CITATION}* (doi {PV.DOI}), regenerated by rotplate and set beside the "
               "values and descriptions the paper prints.  Every rotplate number below comes from the run "
               "this report was made with; the paper's values are quoted in `runtime/studies/paper/values.py` "
               "with their place in the paper.", "",
               f"- made by: `{m['command']}`" + (" (quick mode: time scenes cut short, see each section)"
                                                  if self.quick else ""),
               f"- date: {m['date']}; wall time {m['wall_time_s']:.1f} s ({m['jobs']} parallel job"
               f"{'s' if m['jobs'] != 1 else ''})",
               f"- {m['kernels']['text']}",
               f"- machine: {m['machine']['cpu']}, {m['machine']['cores']} usable cores, {m['platform']}",
               f"- software: rotplate {m['version']}" + (f" (commit {m['commit'][:12]}"
                                                         + (", with local changes" if m.get('dirty') else "") + ")"
                                                         if m.get("commit") else "")
               + ", " + ", ".join(f"{k} {v}" for k, v in m["software"].items()),
               "", f"**{ok} of {len(judged)} comparisons agree** with the criterion stated in their row"
               + ("; disagreements: " + "; ".join(f"{r.section} {r.item}" for r in self.disagreements)
                  if self.disagreements else "") + ".", "",
               "Criteria: printed digits agree when rotplate's value rounds to them; \"about\" (约为) "
               f"deflections within {ABOUT_REL:.0%}; spins read off Fig. 6 within {ABOUT_GAMMA:g}; "
               f"\"agree closely\" (高度吻合) when the largest difference of the two histories is within "
               f"{AGREE_CLOSE:.0%} of the peak.", ""]
        for s in self.sections:
            out += [f"## {s.title}", ""]
            for para in s.text:
                out += [para, ""]
            if s.rows:
                out += _table(["", "paper", "rotplate", "difference", "criterion", "agrees"], [r.cells() for r in s.rows])
                out.append("")
            for name, caption in s.figures:
                out += [f"![{caption}]({figure_prefix}{name})", "", f"*{caption}*", ""]
        return "\n".join(out).rstrip() + "\n"

    def summary(self) -> dict:
        return {"kind": "paper", "status": "ok", "quick": self.quick, "citation": PV.CITATION, "doi": PV.DOI,
                "agree": sum(bool(r.agrees) for r in self.rows), "judged": sum(r.agrees is not None for r in self.rows),
                "disagreements": [r.as_dict() for r in self.disagreements],
                "rows": [r.as_dict() for r in self.rows], "made": self.made,
                "figures": sorted(self.figures)}

    # -- files --------------------------------------------------------------
    def write(self, out_dir) -> list[str]:
        """``report.md``, the figures and ``summary.json`` into ``out_dir`` as one set.

        Parameters
        ----------
        out_dir : str or path-like
            The output folder.

        Returns
        -------
        list of str
            The names of the files written, in ``out_dir``.
        """
        from ...io.outdir import ResultDir
        from ...io.jsonfile import dumps
        with ResultDir(out_dir) as rd:
            rd.write_text("summary.json", dumps(self.summary()))
            rd.write_text("report.md", self.markdown())
            for name, data in sorted(self.figures.items()):
                rd.write_bytes(name, data)
            return list(rd.written)

    def write_docs(self, md_path, figures_dir) -> list[Path]:
        """The report as ``md_path`` with its figures (and ``summary.json``) in
        ``figures_dir`` (one set), linked relative to the Markdown file.

        Parameters
        ----------
        md_path : str or path-like
            The Markdown file written (e.g. ``docs/paper.md``).
        figures_dir : str or path-like
            The folder of the figures and ``summary.json`` (e.g.
            ``docs/figures/paper``).

        Returns
        -------
        list of Path
            ``[md_path, figures_dir]``.
        """
        from ...io.files import write_text
        md_path, figures_dir = Path(md_path), Path(figures_dir)
        self.write(figures_dir)
        rel = os.path.relpath(figures_dir.resolve(), md_path.resolve().parent).replace(os.sep, "/")
        write_text(md_path, self.markdown(figure_prefix=f"{rel}/"))
        return [md_path, figures_dir]


def _table(head, rows) -> list[str]:
    esc = lambda c: str(c).replace("|", "\\|")  # noqa: E731
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + \
        ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]


# ---------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------


def _load(name: str):
    """A shipped scene by name (its output folder is not checked: the report does not use it)."""
    from ...plumbing.resources import example_path
    from ...scene.scene import scene_from_dict
    from ...scene.reader import read_toml
    path = example_path(name)
    return scene_from_dict(read_toml(path, str(path)), source=str(path), default_name=name, check_output=False)


def _scene(name: str, quick: bool, changes: dict | None = None):
    sc = _load(name)
    changes = dict(changes or {})
    if quick:
        for prefix, t_end in QUICK_T_END.items():
            if name.startswith(prefix) and t_end < sc.time.t_end:
                dt = sc.time.t_end / (sc.time.n_out - 1)
                changes.update({"time.t_end": t_end, "time.n_out": int(round(t_end / dt)) + 1})
    return sc.replace(changes) if changes else sc


def _physics_key(scene) -> str:
    """Scenes that differ only in name, description and output run the same physics."""
    import json
    d = scene.to_dict()
    d.pop("scene", None)
    d.pop("output", None)
    return json.dumps(d, sort_keys=True)


def _task(job):
    """Worker entry (module level: picklable): a time scene's run, or a modal case's sweep."""
    kind, what = job
    if kind == "modal":
        from ...vibration.modal import modal
        return modal(_load(PV.MODAL_CASES[what]))
    from ...transient.simulate import simulate
    return simulate(what, command="rotplate paper")


def _run_all(scenes: dict, jobs: int, log, stop: StopFlag) -> tuple[dict, dict]:
    """Simulate ``scenes`` ({key: Scene}), identical physics once, and sweep the
    modal cases, ``jobs`` at a time in worker processes.  Returns ({key: Result},
    {case: ModalResult}).

    Raises :class:`Interrupted` (saying how many had finished) on a stop signal."""
    unique: dict[str, object] = {}
    for key, sc in scenes.items():
        unique.setdefault(_physics_key(sc), sc)
    order = sorted(unique.items(), key=lambda kv: -kv[1].time.t_end * kv[1].modes.J)  # long ones first
    jobs_list = [("time", sc) for _, sc in order] + [("modal", case) for case in PV.MODAL_CASES]
    done: dict[str, object] = {}

    def finished(i, value):
        kind, what = jobs_list[i]
        done[i] = value
        log(f"  {value.scene.name}: {value.status}, {value.wall_time:.2f} s" if kind == "time" else
            f"  {value.name}: {value.gamma.size} spins, {len(value.events)} veering events")

    try:
        values = run_tasks(_task, jobs_list, jobs, on_result=finished, stop=stop)
    except Interrupted as e:
        raise Interrupted(e.signum, f"after {len(done)} of {len(jobs_list)} runs and sweeps: the report needs "
                                    "all of them; nothing was written") from None
    results = {k: v for (k, _), v in zip(order, values)}
    modal = {case: v for (_, case), v in zip(jobs_list[len(order):], values[len(order):])}
    out = {}
    for key, sc in scenes.items():
        res = results[_physics_key(sc)]
        if res.scene.name != sc.name:          # same physics under another name: the same numbers
            import copy
            res = copy.copy(res)
            res.scene = sc
        out[key] = res
    return out, modal


# ---------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------


def paper_report(quick: bool = False, jobs: int | None = None, fmt: str = "png", dpi: int = 300,
                 log=None, command: str = "rotplate paper", stop: StopFlag | None = None) -> PaperReport:
    """Run the paper's cases and set each result beside the value the paper prints.

    Parameters
    ----------
    quick : bool
        Cut the time scenes short after the features the paper quotes (a test of the report).
    jobs : int, optional
        Time scenes run at a time (default ``min(2, cores)``).
    fmt : {"png", "svg", "pdf"}
        Figure format.
    dpi : int
        PNG resolution [dots per inch].
    log : callable, optional
        Receives one-line progress messages.
    command : str
        The command line recorded in the report.
    stop : StopFlag, optional
        A flag of the caller's to share: a stop signal (Ctrl-C, SIGTERM, SIGHUP)
        sets it, and the report stops at once (the kernels compile and the scenes
        run in worker processes, which are killed).

    Returns
    -------
    PaperReport
        Table 1 and Figs. 2-10 regenerated with the paper's values, differences
        and criteria; ``.write(folder)`` writes ``report.md``, its figures and
        ``summary.json``.

    Raises
    ------
    Interrupted
        A stop signal arrived; its text says at which stage and what was kept
        (compiled kernels stay in the kernel cache; no report is made).
    """
    from ...plumbing.threads import usable_cores

    say = log or (lambda *_: None)
    t0 = time.perf_counter()
    jobs = max(1, min(jobs or min(2, usable_cores()), 8))
    names = sorted({n for case in PV.TIME_CASES.values() for n in case})
    scenes = {n: _scene(n, quick) for n in names}
    if not quick:
        scenes["fig5_plate_mu0"] = _scene("fig5_plate", False, {"plate.mu": 0.0, "scene.name": "fig5_plate_mu0"})
    say(f"paper: {len(scenes)} time scenes ({'quick' if quick else 'the paper settings'}), "
        f"{len(PV.MODAL_CASES)} modal sweeps, {jobs} job{'s' if jobs != 1 else ''}")
    with stop_requests(stop) as stop:
        kernels = prepare_kernels(scenes.values(), jobs, eigensolver=True, log=say, stop=stop)
        say(kernels.text())
        runs, modal = _run_all(scenes, jobs, say, stop)
        sections, figures = _sections(runs, modal, quick, fmt, dpi, stop)
    made = _made(command, jobs, time.perf_counter() - t0, kernels)
    say(f"paper: done in {made['wall_time_s']:.1f} s")
    return PaperReport(sections, figures, made, quick=quick)


def _sections(runs: dict, modal: dict, quick: bool, fmt: str, dpi: int, stop: StopFlag):
    """The report's sections and their figures ({file name: bytes}); a stop signal
    meanwhile ends the drawing at the next section (:class:`Interrupted`)."""
    from ...plots.figures import figure_bytes
    figures: dict[str, bytes] = {}

    def fig(name: str, figure) -> str:
        fname = f"{name}.{fmt}"
        figures[fname] = figure_bytes(figure, fmt, dpi)
        return fname

    makers = [lambda: _settings(runs, modal, quick), lambda: _table1(modal["table1"]),
              lambda: _fig2(runs, fig, quick), lambda: _fig3a(runs, fig, quick), lambda: _fig3b(runs, fig, quick),
              lambda: _fig4(runs, fig, quick), lambda: _fig5(runs, fig, quick),
              lambda: _fig6(modal["fig6"], fig), lambda: _fig7_10(modal["fig6"], fig), lambda: _runs(runs, modal)]
    sections = []
    for make in makers:
        if stop:
            raise Interrupted(stop.signum, "while drawing the figures (every run had finished, but the report "
                                           "needs all its figures); nothing was written")
        sections.append(make())
    return sections, figures


def _made(command: str, jobs: int, wall: float, kernels: KernelStage) -> dict:
    import matplotlib
    import scipy

    from ...io.provenance import machine, source_revision
    rev = source_revision() or {}
    return {"command": command, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "wall_time_s": wall, "jobs": jobs, "kernels": {**kernels.as_dict(), "text": kernels.text()},
            "machine": machine(), "platform": platform.platform(),
            "version": __version__, "commit": rev.get("commit"), "dirty": rev.get("dirty"),
            "software": {"Python": platform.python_version(), "NumPy": np.__version__, "SciPy": scipy.__version__,
                         "matplotlib": matplotlib.__version__}}


def _g(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}g}" if x is not None and math.isfinite(x) else "-"


def _about(section: str, item: str, printed: PV.Printed, value: float) -> Row:
    d = value - printed.value
    rel = d / printed.value
    return Row(section, item, f"about {printed.text} {printed.unit}", f"{value:.4g} {printed.unit}",
               f"{d:+.3g} {printed.unit} ({rel:+.1%})", f"within {ABOUT_REL:.0%}", abs(rel) <= ABOUT_REL,
               printed.source.where, value, printed.value)


def _close(section: str, item: str, a, b, claim: PV.Quote) -> Row:
    """"a and b agree closely": the largest tip difference over the common interval
    relative to a's peak."""
    n = min(a.t.size, b.t.size)
    both_ok = a.status == "ok" and b.status == "ok"
    diff = float(np.max(np.abs(a.tip[:n] - b.tip[:n]))) if n else math.nan
    rel = diff / a.peak_tip[0] if a.peak_tip[0] > 0 else math.nan
    return Row(section, item, "agree closely (高度吻合)",
               f"largest difference {diff:.3g} m = {rel:.2%} of the peak" + ("" if both_ok else " (a run stopped)"),
               f"{rel:.2%}", f"<= {AGREE_CLOSE:.0%} of the peak, both reach t_end",
               bool(both_ok and rel <= AGREE_CLOSE), claim.where, rel)


def _quote(q: PV.Quote) -> str:
    return f"The paper ({q.where}): \"{q.english}\" (「{q.text}」)"


def _quick_note(runs, names, quick) -> list[str]:
    if not quick:
        return []
    return ["Quick mode: " + ", ".join(f"`{n}` to t = {runs[n].scene.time.t_end:g} s" for n in names) + "."]


def _settings(runs, modal, quick) -> Section:
    s = Section("settings", "Settings")
    r = runs["torque60_hoc"]
    pl, hub = r.scene.plate, r.scene.hub
    s.text.append(f"The time-domain cases use the paper's plate: a = {pl.a:g} m, b = {pl.b:g} m, h = {pl.h:g} m, "
                  f"rho = {pl.rho:g} kg/m^3, E = {pl.E:.3g} Pa, mu = {pl.mu:g}, hub radius R = {hub.R:g} m, "
                  f"{r.scene.modes.Nx} x {r.scene.modes.Ny} modes (Sec. 3).  The paper does not state the hub's "
                  f"moment of inertia; the scenes use J_oh = {hub.J_oh:g} kg m^2.  Integrator "
                  f"{r.scene.integrator.method}, rtol = {r.scene.integrator.rtol:g}, atol = "
                  f"{r.scene.integrator.atol:g}.  The modal cases use the dimensionless pencil with 5 x 7 modes "
                  "(Sec. 4).  Every scene is a shipped one (`rotplate examples`); `rotplate run --example NAME` "
                  "or `rotplate modes --example NAME` reruns it alone.")
    if quick:
        s.text.append("**Quick mode**: the time scenes end shortly after the feature the paper quotes "
                      f"({', '.join(f'{k}*: t_end = {v:g} s' for k, v in QUICK_T_END.items())}); "
                      "the extra run with mu = 0 is left out.")
    return s


def _runs(runs, modal) -> Section:
    s = Section("runs", "Runs")
    rows, seen = [], {}
    for key, r in sorted(runs.items()):
        sc = r.scene
        k = _physics_key(sc)
        same = seen.setdefault(k, key)
        peak, t_peak = r.peak_tip
        rows.append([f"`{sc.name}`", f"{sc.body.structure} {sc.order} {sc.modes.Nx}x{sc.modes.Ny}",
                     f"{sc.integrator.method} {sc.integrator.rtol:g}", f"{sc.time.t_end:g}",
                     f"{r.status}" + (f" at {r.t_stop:.4g} s" if r.status != "ok" else ""),
                     f"{peak:.5g} m at {t_peak:.4g} s", f"{r.nstep}",
                     f"{r.wall_time:.2f}" if same == key else f"(the run of `{same}`)"])
    s.text.append("Every time-domain run of this report (peak = max |w| at the monitor point):")
    s.text += ["\n".join(_table(["scene", "model", "method, rtol", "t_end [s]", "status", "peak", "steps",
                                  "wall [s]"], rows))]
    for case, res in modal.items():
        s.text.append(f"`{res.name}`: {res.gamma.size} spins in [{res.gamma[0]:g}, {res.gamma[-1]:g}], "
                      f"{res.problem.Nx} x {res.problem.Ny} modes, {len(res.events)} veering events, "
                      f"sweep {sum(res.timings.values()):.2f} s.")
    return s


def _table1(res) -> Section:
    s = Section("table1", "Table 1: dimensionless natural frequencies, square plate, delta = 0, 5 x 7 modes")
    s.text.append(f"Scene `{PV.MODAL_CASES['table1']}` (`rotplate modes`): the foac pencil "
                  "(KBbar + gamma^2 (Cbar - Mbar)) theta = omega^2 Mbar theta solved exactly "
                  "(docs/modal.md).  Agreement: rotplate's value rounds to the printed digits.")
    for gamma, printed in PV.TABLE1.items():
        i = int(np.argmin(np.abs(res.gamma - gamma)))
        for k, p in enumerate(printed):
            v = float(res.omega_sorted[i, k])
            d = v - p.value
            s.rows.append(Row(s.key, f"gamma = {gamma:g}, mode {k + 1}", p.text, f"{v:.8f}", f"{d:+.2e}",
                              f"|difference| <= {p.half_ulp:g} (half a unit of the last printed digit)",
                              abs(d) <= p.half_ulp * (1 + 1e-9), p.source.where, v, p.value))
    others = PV.TABLE1_OTHERS
    s.text.append("For context, the two other methods of Table 1 at gamma = 1: " + "; ".join(
        f"{name}: {', '.join(vals[1.0])}" for name, vals in others.items()) + ".")
    return s


def _ylim(*results):
    peaks = [np.max(np.abs(r.tip)) for r in results if r.status == "ok" and r.tip.size]
    top = max(peaks) if peaks else 1.0
    lo = min(float(np.min(r.tip)) for r in results if r.status == "ok" and r.tip.size) if peaks else -1.0
    return (min(lo, 0.0) - 0.08 * top, 1.35 * top)


def _fig2(runs, fig, quick) -> Section:
    from ...plots.time import tip_figure
    s = Section("fig2", "Fig. 2: spin-up to Omega_s = 20 rad/s in T = 5 s, tip deflection w(a, b/2)")
    hoc, foac, zero = runs["spinup_hoc"], runs["spinup_foac"], runs["spinup_zero"]
    s.text.append(_quote(PV.CLAIMS["fig2"]) + ".  " + _quote(PV.PEAKS["fig2"].source) + ".")
    s.text += _quick_note(runs, ["spinup_hoc", "spinup_foac", "spinup_zero"], quick)
    s.rows.append(_about(s.key, "peak, hoc", PV.PEAKS["fig2"], hoc.peak_tip[0]))
    s.rows.append(_about(s.key, "peak, foac", PV.PEAKS["fig2"], foac.peak_tip[0]))
    s.rows.append(_close(s.key, "hoc against foac", hoc, foac, PV.CLAIMS["fig2"]))
    s.rows.append(Row(s.key, "zero-order model", "not discussed in the text",
                      f"{zero.status} at t = {zero.t_stop:.3g} s" if zero.status != "ok" else "bounded",
                      criterion="(for information: the spin gamma passes the first frequency, docs/physics.md)",
                      source="-"))
    name = fig("fig2", tip_figure([hoc, foac, zero], ylim=_ylim(hoc, foac), difference_of=[1],
                                  title="spin-up, Omega_s = 20 rad/s, T = 5 s"))
    s.figures.append((name, "Fig. 2 regenerated: hoc, foac and the zero-order model (marked where it diverges); "
                            "below, foac minus hoc"))
    return s


def _fig3a(runs, fig, quick) -> Section:
    from ...plots.time import tip_figure
    s = Section("fig3a", "Fig. 3(a): torque pulse tau0 = 5 N m over T = 2 s, then a free hub")
    hoc, foac = runs["torque5_hoc"], runs["torque5_foac"]
    s.text.append(_quote(PV.CLAIMS["fig3a"]) + ".  " + _quote(PV.PEAKS["fig3a"].source) + ".")
    s.text += _quick_note(runs, ["torque5_hoc", "torque5_foac"], quick)
    s.rows.append(_about(s.key, "peak, hoc", PV.PEAKS["fig3a"], hoc.peak_tip[0]))
    s.rows.append(_about(s.key, "peak, foac", PV.PEAKS["fig3a"], foac.peak_tip[0]))
    s.rows.append(_close(s.key, "hoc against foac", hoc, foac, PV.CLAIMS["fig3a"]))
    name = fig("fig3a", tip_figure([hoc, foac], title="torque pulse, tau0 = 5 N m"))
    s.figures.append((name, "Fig. 3(a) regenerated: hoc and foac; below, foac minus hoc"))
    return s


def _fig3b(runs, fig, quick) -> Section:
    from ...plots.time import tip_figure
    s = Section("fig3b", "Fig. 3(b): torque pulse tau0 = 60 N m, large deflection")
    hoc, foac, exact = runs["torque60_hoc"], runs["torque60_foac"], runs["torque60_exact"]
    T = hoc.scene.motion.T
    integration = ("power_balance", "energy_drift", "momentum_drift")
    sound = all(hoc.checks[c]["passed"] for c in integration)
    s.text.append(_quote(PV.CLAIMS["fig3b"]) + ".  " + _quote(PV.PEAKS["fig3b"].source) + ".")
    s.text += _quick_note(runs, ["torque60_hoc", "torque60_foac", "torque60_exact"], quick)
    s.rows.append(_about(s.key, "peak, hoc", PV.PEAKS["fig3b"], hoc.peak_tip[0]))
    s.rows.append(Row(s.key, "hoc stays bounded", "converges (依然收敛)",
                      f"{hoc.status}, reaches t = {hoc.t_stop:g} s, power balance and free-phase drifts "
                      f"passed: {sound}",
                      criterion="reaches t_end with the integration checks passed",
                      agrees=hoc.status == "ok" and sound, source=PV.CLAIMS["fig3b"].where))
    s.rows.append(Row(s.key, "foac diverges", "soon diverges (很快发散)",
                      f"{foac.status} at t = {foac.t_stop:.4g} s: {foac.message}",
                      criterion=f"diverged before the end of the pulse (t < {T:g} s)",
                      agrees=foac.status == "diverged" and foac.t_stop < T, source=PV.CLAIMS["fig3b"].where,
                      value=foac.t_stop))
    over = hoc.peak_tip[0] / exact.peak_tip[0] - 1
    s.text.append(
        f"What the paper's model misses here: the geometrically exact order (scene `torque60_exact`, the "
        f"same plate, modes and tolerance) peaks at {exact.peak_tip[0]:.4g} m, so hoc's "
        f"{hoc.peak_tip[0]:.4g} m is {over:.1%} too large.  At a tip deflection of 0.3 of the length the "
        "second-order foreshortening of hoc is no longer enough: hoc keeps fourth-order terms that soften "
        "and drops terms of the same order that stiffen (the nonlinear curvature, the next foreshortening "
        "term).  The paper's 0.31 m is therefore about 10 % above a geometrically exact plate.  hoc's run "
        f"says so itself: {hoc.checks['model_error']['message']}.")
    s.rows.append(Row(s.key, "peak, exact order", "(not in the paper)", f"{exact.peak_tip[0]:.4g} m",
                      criterion="hoc above it by the model error its run estimates (within the law's range)",
                      agrees=exact.status == "ok" and hoc.checks["model_error"]["upper"] >= over > 0,
                      source="docs/physics.md section 2.2", value=exact.peak_tip[0]))
    name = fig("fig3b", tip_figure([hoc, foac, exact], difference=False, title="torque pulse, tau0 = 60 N m"))
    s.figures.append((name, "Fig. 3(b) regenerated: hoc bounded, foac marked where it diverges, and the "
                            "geometrically exact order"))
    return s


def _fig4(runs, fig, quick) -> Section:
    from ...plots.time import energy_figure, free_phase_figure
    s = Section("fig4", "Fig. 4: energy of the free rotation after the 60 N m pulse")
    r = runs["torque60_hoc"]
    tf = r.free_from
    s.text.append(_quote(PV.CLAIMS["fig4"]) + ".")
    s.text += _quick_note(runs, ["torque60_hoc"], quick)
    sel = r.t >= tf - 1e-12
    E = r.E[sel]
    s.text.append(f"Scene `torque60_hoc` at rtol = {r.scene.integrator.rtol:g}: after t = {tf:g} s the hub "
                  f"turns freely with T + U = {E[0]:.5g} J, against {np.max(r.E):.4g} J at the height of the "
                  "pulse; the free phase is drawn on its own scale.")
    ed, md, pb = r.checks["energy_drift"], r.checks["momentum_drift"], r.checks["power_balance"]
    s.rows.append(Row(s.key, "T + U in the free phase", "constant (T + U = const, eq. 19)",
                      f"relative drift {ed['value']:.2g}", criterion=f"<= {ed['bound']:g} (the run's check, 1e4 rtol)",
                      agrees=ed["passed"], source=PV.CLAIMS["fig4"].where, value=ed["value"]))
    s.rows.append(Row(s.key, "hub momentum dT/dOmega", "(theta is cyclic: constant; not in the paper)",
                      f"relative drift {md['value']:.2g}", criterion=f"<= {md['bound']:g}", agrees=md["passed"],
                      source="-", value=md["value"]))
    s.rows.append(Row(s.key, "power balance over the whole run", "(energy check of the driven phase; not in the paper)",
                      f"largest residual {pb['value']:.2g} of max(T + U)", criterion=f"<= {pb['bound']:g}",
                      agrees=pb["passed"], source="-", value=pb["value"]))
    name = fig("fig4", free_phase_figure(r, tf))
    s.figures.append((name, f"Fig. 4 regenerated: T, U and T + U for t >= {tf:g} s (T and U as their mean and range "
                            "over two periods of U), a zoom on the first three periods, and the relative drift of "
                            "T + U and of the hub momentum"))
    name = fig("fig4_energy", energy_figure(r))
    s.figures.append((name, "the whole run: energies and the work of the hub torque (integrated with the motion); "
                            "below, the power-balance residual"))
    return s


def _fig5(runs, fig, quick) -> Section:
    from ...plots.time import tip_figure
    s = Section("fig5", "Fig. 5: hoc plate against the hoc beam, tau0 = 60 N m")
    p, b = runs["fig5_plate"], runs["fig5_beam"]
    beam = b.scene.beam
    s.text.append(_quote(PV.CLAIMS["fig5"]) + ".")
    s.text.append(f"The beam has the plate's length, mass per length rho h b and stiffness EI = E b h^3 / 12 = "
                  f"{beam.EI:.5g} N m^2 (docs/beam.md).")
    s.text += _quick_note(runs, ["fig5_plate", "fig5_beam"], quick)
    ratio = p.peak_tip[0] / b.peak_tip[0]
    lo, hi = SLIGHTLY_SMALLER
    s.rows.append(Row(s.key, "peak, plate / beam", "slightly smaller (稍小于)",
                      f"{p.peak_tip[0]:.4g} m / {b.peak_tip[0]:.4g} m = {ratio:.4f}", f"{ratio - 1:+.2%}",
                      f"ratio in ({lo:g}, {hi:g})", lo < ratio < hi, PV.CLAIMS["fig5"].where, ratio))
    if "fig5_plate_mu0" in runs:
        p0 = runs["fig5_plate_mu0"]
        r0 = p0.peak_tip[0] / b.peak_tip[0]
        s.rows.append(Row(s.key, "the same plate with mu = 0", "the difference is the Poisson ratio (泊松比所致)",
                          f"peak ratio {r0:.6f}", f"{r0 - 1:+.2e}", "ratio 1 within 1e-6 (D = E h^3/12 then)",
                          abs(r0 - 1) <= 1e-6, PV.CLAIMS["fig5"].where, r0))
    name = fig("fig5", tip_figure([p, b], title="plate against beam, tau0 = 60 N m"))
    s.figures.append((name, "Fig. 5 regenerated: the plate's w(a, b/2) and the beam's w(L); below, beam minus plate"))
    return s


def _fig6(res, fig) -> Section:
    from ...plots.modal import plot_loci
    s = Section("fig6", "Fig. 6: frequency veering, square plate, delta = 2, gamma 0..16, 5 x 7 modes")
    s.text.append(_quote(PV.CLAIMS["fig6"]) + ".")
    s.text.append(f"Scene `{PV.MODAL_CASES['fig6']}` (`rotplate modes`): events found and classified as in "
                  "docs/modal.md.  An \"abrupt veering\" of the paper is, in rotplate, an exact crossing of a "
                  "symmetric and an antisymmetric mode (no term couples them); it is counted as abrupt.")
    for modes, kind, printed in PV.VEERING:
        e = next((e for e in res.events if tuple(e.modes) == tuple(modes)), None)
        if e is None:
            s.rows.append(Row(s.key, f"modes {modes[0]}-{modes[1]}", f"{kind} near gamma = {printed.text}",
                              "no event found", criterion="found", agrees=False, source=printed.source.where))
            continue
        d = e.gamma - printed.value
        ok = abs(d) <= ABOUT_GAMMA and e.kind == kind
        s.rows.append(Row(s.key, f"modes {modes[0]}-{modes[1]}", f"{kind} near gamma = {printed.text}",
                          f"{e.kind} at gamma = {e.gamma:.4f}" + (" (crossing)" if e.crossing else
                                                                 f" (rel. gap {e.rel_gap:.3g})"),
                          f"{d:+.3f}", f"same class, |difference| <= {ABOUT_GAMMA:g}", ok,
                          printed.source.where, e.gamma, printed.value))
    chain = next((c for c in res.chains if tuple(c.modes[:3]) == (8, 7, 6)), None)
    s.rows.append(Row(s.key, "transitive 8, 7, 6", "modes 8, 7 and 6 veer one after another",
                      f"chain {' -> '.join(map(str, chain.modes))}, gamma {chain.gamma_range[0]:.2f}-"
                      f"{chain.gamma_range[1]:.2f}" if chain else "no such chain",
                      criterion="a chain through 8, 7, 6", agrees=chain is not None, source=PV.CLAIMS["fig6"].where))
    inter = next((c for c in res.interacting if set(c.modes) == {4, 5, 6}), None)
    s.rows.append(Row(s.key, "interacting 4, 5, 6", "mild and abrupt together, gamma about 13 to 15",
                      f"interacting chain {' -> '.join(map(str, inter.modes))}, gamma {inter.gamma_range[0]:.2f}-"
                      f"{inter.gamma_range[1]:.2f}" if inter else "none",
                      criterion="an interacting chain of 4, 5, 6 inside gamma 13-15",
                      agrees=bool(inter and 13 <= inter.gamma_range[0] and inter.gamma_range[1] <= 15),
                      source=PV.CLAIMS["fig6"].where))
    name = fig("fig6", plot_loci(res))
    s.figures.append((name, "Fig. 6 regenerated: the first eight sorted loci and the events"))
    return s


def _fig7_10(res, fig) -> Section:
    from ...plots.modal import plot_nodal_overlay, plot_nodal_panels
    s = Section("fig7_10", "Figs. 7-10: nodal lines of modes 4, 5 and 6 across the spins")
    s.text.append(_quote(PV.CLAIMS["fig7_9"]) + ".  " + _quote(PV.CLAIMS["fig9_transfer"]) + ".")
    s.text.append("Bending-like means symmetric about the centre line zeta = 1/2 (S), torsion-like antisymmetric "
                  "(A); rotplate's modes have an exact parity (docs/modal.md), read from the eigenvector.")
    for mode, gamma, shape in PV.SHAPE_SWAPS:
        sp = res.problem.solve(gamma, mode)
        par = int(sp.parity[mode - 1])
        got = {1: "bending", -1: "torsion"}.get(par, "mixed")
        s.rows.append(Row(s.key, f"mode {mode} at gamma = {gamma:g}", f"{shape}-dominated",
                          f"{got}-like ({'S' if par == 1 else 'A' if par == -1 else '?'}), omega = {sp.omega[mode - 1]:.4f}",
                          criterion="same shape family", agrees=got == shape, source=PV.CLAIMS["fig7_9"].where))
    s.text.append(_quote(PV.CLAIMS["fig10"]) + ".  rotplate draws the same overlays; the two fixed points are a "
                  "visual comparison (not computed).")
    for k, mode in zip((7, 8, 9), NODAL_MODES):
        name = fig(f"fig{k}_mode{mode}", plot_nodal_panels(res, mode, NODAL_GAMMAS))
        s.figures.append((name, f"Fig. {k} regenerated: nodal lines of mode {mode} at gamma = "
                                f"{', '.join(f'{g:g}' for g in NODAL_GAMMAS)}"))
    for part, mode in zip("ab", OVERLAY_MODES):
        name = fig(f"fig10{part}_mode{mode}", plot_nodal_overlay(res, mode, NODAL_GAMMAS))
        s.figures.append((name, f"Fig. 10({part}) regenerated: nodal lines of mode {mode} overlaid"))
    return s


# ---------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------
