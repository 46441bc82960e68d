"""Figures of a cost ladder (``runtime.studies.cost.study``), one panel per figure at a journal's
column width (house style and formats of :mod:`runtime.plots.figures`).

``write_figures(report, out_dir, prefix)`` writes (``.<fmt>``, png by default):

* the tolerance sweep at fixed modes, error versus integration time (log-log),
  one marker per model order, one line (colour) per integrator through the
  tolerances: ``<prefix>_wp_peak`` and ``<prefix>_wp_rms`` against the
  reference (what a user gets; shaded: within the reference's own
  uncertainty), ``<prefix>_wp_peak_int`` and ``<prefix>_wp_rms_int`` against
  the same model at a tight tolerance (the integration error alone),
  ``<prefix>_wp_check`` the energy drift (free hub) or the power-balance
  residual (prescribed motion);
* ``<prefix>_nfev``: right-hand-side evaluations versus rtol with the
  explicit stability floor;
* the mode ladder: ``<prefix>_modes_error`` (error versus J),
  ``<prefix>_modes_time`` (time versus J), ``<prefix>_modes_wp`` (error
  versus time);
* ``<prefix>_scaling_rhs``, ``_scaling_setup``, ``_scaling_memory``: one C
  right-hand side, coefficient setup and memory versus J per order, with
  fitted exponents.

Diverged runs are drawn (a cross in the band at the top of the axes,
labelled with their stop time), not dropped; skipped runs are listed in the
tables and the CSV only (they have no time).

``python -m runtime.studies.cost.report DIR`` draws the figures again from the
``cost.json`` a ladder wrote into DIR (no run is repeated):
:meth:`runtime.studies.cost.report.CostReport.from_files`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

ORDER_MARKERS = {"zero": "v", "foac": "s", "hoc": "o", "exact": "D"}
METHOD_COLORS = {"dop853": "tab:blue", "dopri5": "tab:cyan", "scipy-dop853": "tab:purple",
                 "scipy-rk45": "tab:pink", "radau": "tab:red", "bdf": "tab:orange"}
METHOD_LINES = {"dop853": "-", "dopri5": "--", "scipy-dop853": "-.", "scipy-rk45": ":", "radau": "-", "bdf": "--"}


def _panel(height: float = 2.9):
    """A one-panel figure at column width (call inside ``figures.style()``)."""
    from .figures import COLUMN, new_figure
    return new_figure(COLUMN, height)


def _finite(x) -> bool:
    return x is not None and np.isfinite(x) and x > 0


def _legend(fig, orders, methods):
    """Orders (markers), integrators (lines) and the divergence cross, below the axes."""
    from matplotlib.lines import Line2D
    h = [Line2D([], [], color="k", marker=ORDER_MARKERS[o], ls="none", label=o) for o in orders]
    h += [Line2D([], [], color=METHOD_COLORS.get(m, "k"), ls=METHOD_LINES.get(m, "-"), label=m) for m in methods]
    h += [Line2D([], [], color="k", marker="x", ls="none", label="diverged")]
    fig.legend(handles=h, fontsize=6.5, loc="outside lower center", ncol=4)


def _wp_panel(ax, runs, attr, title, band_label=None, band=None, clock="wall"):
    """Error (attr) versus wall time; lines per (order, method) through rtol."""
    groups = {}
    for r in runs:
        groups.setdefault((r.config.order, r.config.method), []).append(r)
    for (order, method), rs in groups.items():
        rs = sorted(rs, key=lambda r: -r.config.rtol)
        ok = [r for r in rs if r.ok and _finite(getattr(r, attr)) and _finite(r.time(clock))]
        if ok:
            ax.loglog([r.time(clock) for r in ok], [getattr(r, attr) for r in ok], color=METHOD_COLORS.get(method, "k"),
                      ls=METHOD_LINES.get(method, "-"), marker=ORDER_MARKERS.get(order, "o"), ms=5, lw=1.2,
                      mfc="none" if order == "foac" else None)
            for r in ok:       # rtol of the ends of the fast path's line (the others: cost_nfev)
                if method == "dop853" and (r is ok[0] or r is ok[-1]):
                    ax.annotate(f"{r.config.rtol:.0e}", (r.time(clock), getattr(r, attr)), fontsize=6,
                                xytext=(2, 2), textcoords="offset points", color=METHOD_COLORS.get(method, "k"))
        for r in rs:
            if r.status == "diverged" and _finite(r.time(clock)):
                ax.plot([r.time(clock)], [0.93], color=METHOD_COLORS.get(method, "k"), marker="x", ms=7, ls="none",
                        transform=ax.get_xaxis_transform())
    div = {}
    for r in runs:
        if r.status == "diverged":
            div.setdefault(r.config.order, []).append(r.t_stop)
    if div:
        text = "x: diverged, " + "; ".join(
            f"{o} ({len(t)} runs) at t = {min(t):.3g}" + (f"-{max(t):.3g}" if max(t) - min(t) > 1e-3 * max(t) else "")
            + " s" for o, t in div.items())
        ax.set_xlabel(f"integration {clock} time [s] (median)\n{text}")
    if band is not None and _finite(band):
        ax.axhspan(ax.get_ylim()[0] if ax.get_ylim()[0] > 0 else band * 1e-3, band, color="0.85", zorder=0)
        ax.axhline(band, color="0.5", lw=0.8, ls=":")
        ax.annotate(band_label or "shaded: within the reference's uncertainty",
                    (ax.get_xlim()[0], band), fontsize=6, color="0.4", xytext=(3, -9), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    if not div:
        ax.set_xlabel(f"integration {clock} time [s] (median)")
    ax.set_title(title)
    ax.grid(True, which="major", alpha=0.3)


def work_precision(report) -> dict:
    """{suffix: figure} of the tolerance sweep (see the module docstring)."""
    from .figures import style
    lad = report.ladder
    nx, ny = lad.sweep_modes
    runs = [r for r in report.ladder_runs if (r.config.Nx, r.config.Ny) == (nx, ny)
            and r.config.rtol in lad.rtols and r.config.method in lad.methods]
    conv = report.convergence()
    ck = report.clock
    free = any(np.isfinite(r.energy_drift) for r in runs)
    panels = {
        "wp_peak": ("peak_err", f"peak tip deflection vs reference ({nx}x{ny})", conv["peak"]["uncertainty"],
                    "relative error"),
        "wp_rms": ("rms_err", f"RMS tip history vs reference ({nx}x{ny})", conv["rms"]["uncertainty"],
                   "relative error"),
        "wp_peak_int": ("peak_err_int", f"peak vs same model at rtol {lad.model_ref_rtol:g}", None,
                        "relative error (integration)"),
        "wp_rms_int": ("rms_err_int", f"RMS vs same model at rtol {lad.model_ref_rtol:g}", None,
                       "relative error (integration)"),
        "wp_check": ("energy_drift" if free else "power_balance",
                     "energy drift, free hub" if free else "power-balance residual", None, "relative residual"),
    }
    out = {}
    for key, (attr, title, band, ylabel) in panels.items():
        with style():
            fig, ax = _panel(3.1)
            _wp_panel(ax, runs, attr, title, band=band, clock=ck)
            ax.set_ylabel(ylabel)
            _legend(fig, list(lad.orders), list(lad.methods))
        out[key] = fig
    with style():
        fig, ax = _panel(2.9)
        _stability_panel(ax, report, runs)
    out["nfev"] = fig
    return out


def _stability_panel(ax, report, runs):
    """nfev versus rtol per method, with the explicit stability floor."""
    lad = report.ladder
    nx, ny = lad.sweep_modes
    order = lad.reference_order
    for method in lad.methods:
        rs = sorted([r for r in runs if r.config.order == order and r.config.method == method
                     and r.status in ("ok", "diverged") and r.nfev], key=lambda r: r.config.rtol)
        if rs:
            ax.loglog([r.config.rtol for r in rs], [r.nfev for r in rs], color=METHOD_COLORS.get(method, "k"),
                      ls=METHOD_LINES.get(method, "-"), marker=ORDER_MARKERS[order], ms=5, label=method)
    w = report.omega_max.get(f"{nx}x{ny}", float("nan"))
    if np.isfinite(w):
        for method, (stages, radius, floor) in report.stability_floors().items():
            ax.axhline(floor, color=METHOD_COLORS[method], lw=0.8, ls=":")
            ax.annotate(f"{method} stability floor ({stages} t_end omega_max / {radius:g})",
                        (0.02, floor), xycoords=("axes fraction", "data"), fontsize=6,
                        color=METHOD_COLORS[method], xytext=(0, 2 if method == "dop853" else -8),
                        textcoords="offset points")
    ax.invert_xaxis()
    ax.set_xlabel("rtol")
    ax.set_ylabel("right-hand-side evaluations")
    ax.set_title(f"{order} {nx}x{ny}: cost vs rtol (highest mode {w:.4g} rad/s)")
    ax.grid(True, which="major", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:          # a ladder stopped early may have no such run yet
        ax.legend(fontsize=6.5)


def modes_figure(report) -> dict:
    """{suffix: figure} of the mode ladder (see the module docstring)."""
    from .figures import style
    with style():
        figs = [_panel(3.7) for _ in range(3)]
        axes = [ax for _, ax in figs]
        _modes_panels(report, axes)
    return {"modes_error": figs[0][0], "modes_time": figs[1][0], "modes_wp": figs[2][0]}


def _modes_panels(report, axes):
    clock = report.clock
    lad = report.ladder
    runs = [r for r in report.ladder_runs if r.config.method in lad.mode_methods and r.config.rtol in lad.mode_rtols
            and (r.config.Nx, r.config.Ny) in set(map(tuple, lad.modes))]
    conv = report.convergence()
    groups = {}
    for r in runs:
        groups.setdefault((r.config.order, r.config.method, r.config.rtol), []).append(r)
    ls_rtol = {rt: ls for rt, ls in zip(sorted(lad.mode_rtols, reverse=True), ["--", "-", ":", "-."])}
    from matplotlib.lines import Line2D
    handles = []
    for (order, method, rtol), rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r.config.J)
        ok = [r for r in rs if r.ok]
        kw = dict(color=METHOD_COLORS.get(method, "k"), marker=ORDER_MARKERS.get(order, "o"),
                  ls=ls_rtol.get(rtol, "-"), ms=5, mfc="none" if order == "foac" else None)
        handles.append(Line2D([], [], label=f"{order} {method} {rtol:.0e}", **kw))
        e = [(r.config.J, r.peak_err) for r in ok if _finite(r.peak_err)
             and not (r.config.order == lad.reference_order and r.config.J == report.reference.config.J)]
        if e:
            axes[0].semilogy(*zip(*e), **kw, label=f"{order} {method} {rtol:.0e}")
        w = [(r.config.J, r.time(clock)) for r in ok if _finite(r.time(clock))]
        if w:
            axes[1].loglog(*zip(*w), **kw)
            for r in ok:
                if np.isfinite(r.h_omega) and r.config.order == lad.reference_order and rtol == min(lad.mode_rtols):
                    axes[1].annotate(f"h*w={r.h_omega:.2g}", (r.config.J, r.time(clock)), fontsize=6,
                                     xytext=(2, -8), textcoords="offset points", color=kw["color"])
        ew = [(r.time(clock), r.peak_err) for r in ok if _finite(r.time(clock)) and _finite(r.peak_err)]
        if ew:
            axes[2].loglog(*zip(*ew), **kw)
            if order == lad.reference_order and rtol == min(lad.mode_rtols):
                for r in ok:
                    if _finite(r.time(clock)) and _finite(r.peak_err):
                        axes[2].annotate(r.config.modes, (r.time(clock), r.peak_err), fontsize=6, xytext=(2, 2),
                                         textcoords="offset points", color=kw["color"])
        for r in rs:
            if r.status == "diverged" and _finite(r.time(clock)):
                axes[1].loglog([r.config.J], [r.time(clock)], color=kw["color"], marker="x", ms=6, ls="none")
            if r.status == "skipped" and np.isfinite(r.estimate):
                axes[1].loglog([r.config.J], [r.estimate], color=kw["color"], marker=ORDER_MARKERS.get(order, "o"),
                               mfc="white", ms=6, ls="none", alpha=0.6)
    div = sorted({(r.config.order, round(r.t_stop, 2)) for r in runs if r.status == "diverged"})
    if div:
        orders_div = sorted({o for o, _ in div})
        ts = [t for _, t in div]
        axes[1].text(0.01, 0.99, "x: diverged (" + ", ".join(orders_div) + f", at t = {min(ts):.3g}-{max(ts):.3g} s)",
                     transform=axes[1].transAxes, fontsize=6, va="top")
    unc = conv["peak"]["uncertainty"]
    Jref = report.reference.config.J
    dm = conv["peak"]["modes_change"]
    if _finite(dm):
        up = report.by_role("ref-modes")[0].config
        axes[0].semilogy([Jref], [dm], marker="*", ms=11, color="k", ls="none",
                         label=f"reference {report.reference.config.modes} vs {up.modes}")
    axes[0].axvline(Jref, color="0.6", lw=0.8, ls="--")
    axes[0].annotate("reference modes", (Jref, axes[0].get_ylim()[0]),
                     fontsize=6, color="0.4", rotation=90, xytext=(-9, 3), textcoords="offset points")
    for ax in (axes[0], axes[2]):
        if _finite(unc):
            ax.axhline(unc, color="0.5", lw=0.8, ls=":")
            ax.annotate("reference uncertainty", (ax.get_xlim()[0], unc),
                        fontsize=6, color="0.4", xytext=(3, 3), textcoords="offset points")
    axes[0].set_xlabel("J = Nx Ny")
    axes[0].set_ylabel("peak error vs reference")
    axes[0].set_title("mode truncation: error vs modes")
    handles += [Line2D([], [], color="k", marker="x", ls="none", label="diverged"),
                Line2D([], [], color="k", marker="o", mfc="white", ls="none", alpha=0.6,
                       label="skipped (estimated time)")]
    star = [h for h in axes[0].get_legend_handles_labels()[0] if h.get_marker() == "*"]
    from matplotlib.ticker import NullFormatter, ScalarFormatter
    Js = sorted({r.config.J for r in runs})
    for ax in axes:
        ax.figure.legend(handles=handles + (star if ax is axes[0] else []), fontsize=6, ncol=2,
                         loc="outside lower center")
        if ax is not axes[2] and Js:            # J axes: ticks at the mode counts of the ladder
            ax.set_xticks(Js)
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_formatter(NullFormatter())
    axes[1].set_xlabel("J = Nx Ny")
    axes[1].set_ylabel(f"integration {clock} time [s]")
    axes[1].set_title("cost vs modes (h*w > 1: stability-limited)")
    axes[2].set_xlabel(f"integration {clock} time [s]")
    axes[2].set_ylabel("peak error vs reference")
    axes[2].set_title("error vs time across modes (labels: modes)")
    for ax in axes:
        ax.grid(True, which="major", alpha=0.3)


def scaling_figure(scaling) -> dict:
    """{suffix: figure}: rhs time, coefficient setup time and memory versus J per order."""
    from .figures import style
    titles = {"scaling_rhs": ("rhs_time", 1e6, "one C right-hand side [us]"),
              "scaling_setup": ("setup_time", 1e3, "coefficient setup (caches cleared) [ms]"),
              "scaling_memory": ("coef_bytes", 1 / 1024, "coefficient memory [KiB]")}
    out = {}
    for name, (key, scale, title) in titles.items():
        with style():
            fig, ax = _panel(2.6)
            for order in dict.fromkeys(r["order"] for r in scaling.rows):
                rs = sorted([r for r in scaling.rows if r["order"] == order], key=lambda r: r["J"])
                p = scaling.exponents.get(order, {}).get(key)
                ax.loglog([r["J"] for r in rs], [r[key] * scale for r in rs], marker=ORDER_MARKERS.get(order, "o"),
                          label=f"{order}" + (f" (~J^{p:.2f})" if p is not None else ""))
            ax.set_xlabel("J = Nx Ny")
            ax.set_title(title)
            ax.grid(True, which="major", alpha=0.3)
            ax.legend(fontsize=6.5)
        out[name] = fig
    return out


def write_figures(report, out_dir, prefix: str = "cost", fmt: str | None = None, dpi: int | None = None) -> list[Path]:
    """Every figure of the module docstring into ``out_dir``; format and dpi from
    the scene's [output] unless given."""
    from .figures import figure_bytes
    from ..io.files import write_bytes
    o = report.scene.output
    fmt = fmt or o.format
    dpi = dpi or o.dpi
    out = Path(out_dir)
    figs = {**work_precision(report), **modes_figure(report)}
    if report.scaling:
        figs.update(scaling_figure(report.scaling))
    return [write_bytes(out / f"{prefix}_{name}.{fmt}", figure_bytes(fig, fmt, dpi)) for name, fig in figs.items()]
