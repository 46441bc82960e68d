"""Figures of a cost ladder (``runtime.cost``): matplotlib Agg, PNG.

``write_figures(report, out_dir, prefix)`` writes

* ``<prefix>_work_precision.png``: the tolerance sweep at fixed modes, error
  versus integration wall time (log-log), one marker family per model order,
  one line (colour) per integrator through the tolerances; top row against the
  reference (what a user gets), bottom row against the same model at a tight
  tolerance (the integration error alone); energy drift (free hub) or the
  power-balance residual (prescribed motion); right-hand-side evaluations
  versus rtol with the explicit stability floor;
* ``<prefix>_modes.png``: the mode ladder: error versus J, wall time versus J,
  error versus wall time;
* ``<prefix>_scaling.png``: one C right-hand side, coefficient setup and
  coefficient memory versus J per order, with fitted exponents.

Diverged runs are drawn (a cross in the band above the axes' error range,
labelled with their stop time), not dropped; skipped runs are listed in the
tables and the CSV only (they have no time).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

ORDER_MARKERS = {"zero": "v", "foac": "s", "hoc": "o"}
METHOD_COLORS = {"dop853": "tab:blue", "dopri5": "tab:cyan", "scipy-dop853": "tab:purple",
                 "scipy-rk45": "tab:pink", "radau": "tab:red", "bdf": "tab:orange"}
METHOD_LINES = {"dop853": "-", "dopri5": "--", "scipy-dop853": "-.", "scipy-rk45": ":", "radau": "-", "bdf": "--"}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _finite(x) -> bool:
    return x is not None and np.isfinite(x) and x > 0


def _legend(ax, orders, methods):
    from matplotlib.lines import Line2D
    h = [Line2D([], [], color="k", marker=ORDER_MARKERS[o], ls="none", label=o) for o in orders]
    h += [Line2D([], [], color=METHOD_COLORS.get(m, "k"), ls=METHOD_LINES.get(m, "-"), label=m) for m in methods]
    h += [Line2D([], [], color="k", marker="x", ls="none", label="diverged (stop time)")]
    ax.legend(handles=h, fontsize=7, loc="best", ncol=2)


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
            for r in ok:
                if r is ok[0] or r is ok[-1]:
                    ax.annotate(f"{r.config.rtol:.0e}", (r.time(clock), getattr(r, attr)), fontsize=5,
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
        text = "x (top): diverged, " + "; ".join(
            f"{o} ({len(t)} runs) at t = {min(t):.3g}" + (f"-{max(t):.3g}" if max(t) - min(t) > 1e-3 * max(t) else "")
            + " s" for o, t in div.items())
        ax.text(0.01, 0.99, text, transform=ax.transAxes, fontsize=6, va="top", color="0.2")
    if band is not None and _finite(band):
        ax.axhspan(ax.get_ylim()[0] if ax.get_ylim()[0] > 0 else band * 1e-3, band, color="0.85", zorder=0)
        ax.axhline(band, color="0.5", lw=0.8, ls=":")
        ax.annotate(band_label or "shaded: within the reference's uncertainty (one more mode step / rtol/10)",
                    (ax.get_xlim()[0], band), fontsize=6, color="0.4", xytext=(3, -9), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(f"integration {clock} time [s] (median)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="major", alpha=0.3)


def work_precision(report):
    plt = _plt()
    lad = report.ladder
    nx, ny = lad.sweep_modes
    runs = [r for r in report.ladder_runs if (r.config.Nx, r.config.Ny) == (nx, ny)
            and r.config.rtol in lad.rtols and r.config.method in lad.methods]
    conv = report.convergence()
    fig, axes = plt.subplots(2, 3, figsize=(16, 9.5))
    ck = report.clock
    _wp_panel(axes[0, 0], runs, "peak_err", f"peak tip deflection error vs reference ({nx}x{ny} modes)",
              band=conv["peak"]["uncertainty"], clock=ck)
    _wp_panel(axes[0, 1], runs, "rms_err", f"RMS tip trajectory error vs reference ({nx}x{ny} modes)",
              band=conv["rms"]["uncertainty"], clock=ck)
    _wp_panel(axes[1, 0], runs, "peak_err_int", f"peak error vs the same model at rtol {lad.model_ref_rtol:g}"
              " (integration error)", clock=ck)
    _wp_panel(axes[1, 1], runs, "rms_err_int", f"RMS error vs the same model at rtol {lad.model_ref_rtol:g}"
              " (integration error)", clock=ck)
    for ax in axes[:, :2].ravel():
        ax.set_ylabel("relative error")
    free = any(np.isfinite(r.energy_drift) for r in runs)
    _wp_panel(axes[0, 2], runs, "energy_drift" if free else "power_balance",
              "energy drift while the hub turns freely" if free else "power-balance residual", clock=ck)
    axes[0, 2].set_ylabel("relative residual")
    _stability_panel(axes[1, 2], report, runs)
    _legend(axes[0, 0], [o for o in lad.orders], [m for m in lad.methods])
    m = report.machine
    fig.suptitle(f"{report.scene.name}: work-precision, t_end = {report.scene.time.t_end:g} s, "
                 f"{report.scene.time.n_out} output samples; reference {report.reference.config.label}; "
                 f"{m['cpu']}, {m['cores']} cores, median of up to {report.repeats} runs "
                 f"(CPU steal {m.get('steal', float('nan')):.0%}, jobs {report.jobs})", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return fig


def _stability_panel(ax, report, runs):
    """nfev versus rtol per method, with the explicit stability floor."""
    lad = report.ladder
    nx, ny = lad.sweep_modes
    order = "hoc" if "hoc" in lad.orders else lad.orders[-1]
    from .ladder import STABILITY
    for method in lad.methods:
        rs = sorted([r for r in runs if r.config.order == order and r.config.method == method
                     and r.status in ("ok", "diverged") and r.nfev], key=lambda r: r.config.rtol)
        if rs:
            ax.loglog([r.config.rtol for r in rs], [r.nfev for r in rs], color=METHOD_COLORS.get(method, "k"),
                      ls=METHOD_LINES.get(method, "-"), marker=ORDER_MARKERS[order], ms=5, label=method)
    w = report.omega_max.get(f"{nx}x{ny}", float("nan"))
    t_end = report.scene.time.t_end
    if np.isfinite(w):
        for method, (stages, radius) in STABILITY.items():
            if method in ("dop853", "dopri5") and method in lad.methods:
                floor = stages * t_end * w / radius
                ax.axhline(floor, color=METHOD_COLORS[method], lw=0.8, ls=":")
                ax.annotate(f"{method}: ideal stability floor {stages} x t_end x omega_max / {radius:g}",
                            (0.02, floor), xycoords=("axes fraction", "data"), fontsize=6,
                            color=METHOD_COLORS[method], xytext=(0, 2 if method == "dop853" else -8),
                            textcoords="offset points")
    ax.invert_xaxis()
    ax.set_xlabel("rtol")
    ax.set_ylabel("right-hand-side evaluations")
    ax.set_title(f"{order} {nx}x{ny}: cost vs tolerance (highest mode {w:.4g} rad/s)", fontsize=9)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=7)


def modes_figure(report):
    plt = _plt()
    clock = report.clock
    lad = report.ladder
    runs = [r for r in report.ladder_runs if r.config.method in lad.mode_methods and r.config.rtol in lad.mode_rtols
            and (r.config.Nx, r.config.Ny) in set(map(tuple, lad.modes))]
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2))
    conv = report.convergence()
    groups = {}
    for r in runs:
        groups.setdefault((r.config.order, r.config.method, r.config.rtol), []).append(r)
    ls_rtol = {rt: ls for rt, ls in zip(sorted(lad.mode_rtols, reverse=True), ["--", "-", ":", "-."])}
    for (order, method, rtol), rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r.config.J)
        ok = [r for r in rs if r.ok]
        kw = dict(color=METHOD_COLORS.get(method, "k"), marker=ORDER_MARKERS.get(order, "o"),
                  ls=ls_rtol.get(rtol, "-"), ms=5, mfc="none" if order == "foac" else None)
        e = [(r.config.J, r.peak_err) for r in ok if _finite(r.peak_err)
             and not (r.config.order == "hoc" and r.config.J == report.reference.config.J)]
        if e:
            axes[0].semilogy(*zip(*e), **kw, label=f"{order} {method} {rtol:.0e}")
        w = [(r.config.J, r.time(clock)) for r in ok if _finite(r.time(clock))]
        if w:
            axes[1].loglog(*zip(*w), **kw)
            for r in ok:
                if np.isfinite(r.h_omega) and r.config.order == "hoc" and rtol == min(lad.mode_rtols):
                    axes[1].annotate(f"h*w={r.h_omega:.2g}", (r.config.J, r.time(clock)), fontsize=5,
                                     xytext=(2, -8), textcoords="offset points", color=kw["color"])
        ew = [(r.time(clock), r.peak_err) for r in ok if _finite(r.time(clock)) and _finite(r.peak_err)]
        if ew:
            axes[2].loglog(*zip(*ew), **kw)
            if order == "hoc" and rtol == min(lad.mode_rtols):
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
                axes[1].annotate("skipped (estimate)", (r.config.J, r.estimate), fontsize=5, alpha=0.7)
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
    axes[0].annotate("reference modes: errors here are integration errors only", (Jref, axes[0].get_ylim()[0]),
                     fontsize=6, color="0.4", rotation=90, xytext=(-9, 3), textcoords="offset points")
    for ax in (axes[0], axes[2]):
        if _finite(unc):
            ax.axhline(unc, color="0.5", lw=0.8, ls=":")
            ax.annotate("reference uncertainty (one more mode step / rtol/10)", (ax.get_xlim()[0], unc),
                        fontsize=6, color="0.4", xytext=(3, 3), textcoords="offset points")
    axes[0].set_xlabel("J = Nx Ny")
    axes[0].set_ylabel("peak tip deflection error vs reference")
    axes[0].set_title("mode truncation: error vs modes", fontsize=9)
    axes[0].legend(fontsize=6, ncol=2)
    axes[1].set_xlabel("J = Nx Ny")
    axes[1].set_ylabel(f"integration {clock} time [s]")
    axes[1].set_title("cost vs modes (h*w: mean step x highest mode; >1 = stability-limited)", fontsize=9)
    axes[2].set_xlabel(f"integration {clock} time [s]")
    axes[2].set_ylabel("peak tip deflection error vs reference")
    axes[2].set_title("work-precision across modes (labels: modes)", fontsize=9)
    for ax in axes:
        ax.grid(True, which="major", alpha=0.3)
    fig.suptitle(f"{report.scene.name}: mode ladder; reference {report.reference.config.label}", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    return fig


def scaling_figure(scaling):
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    for order in dict.fromkeys(r["order"] for r in scaling.rows):
        rs = sorted([r for r in scaling.rows if r["order"] == order], key=lambda r: r["J"])
        J = [r["J"] for r in rs]
        ex = scaling.exponents.get(order, {})
        for ax, key, scale in zip(axes, ("rhs_time", "setup_time", "coef_bytes"), (1e6, 1e3, 1 / 1024)):
            p = ex.get(key)
            ax.loglog(J, [r[key] * scale for r in rs], marker=ORDER_MARKERS.get(order, "o"),
                      label=f"{order}" + (f" (~J^{p:.2f})" if p is not None else ""))
    titles = ("one C right-hand side [us]", "coefficient-array setup (build_model, caches cleared) [ms]",
              "coefficient-array memory [KiB]")
    for ax, t in zip(axes, titles):
        ax.set_xlabel("J = Nx Ny")
        ax.set_title(t, fontsize=9)
        ax.grid(True, which="major", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"cost scaling versus J ({scaling.motion} hub motion; one compiled kernel per order serves every J, "
                 "so compile time does not depend on J)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    return fig


def write_figures(report, out_dir, prefix: str = "cost") -> list[Path]:
    from .files import save_figure
    plt = _plt()
    out = Path(out_dir)
    files = []
    for name, make in (("work_precision", lambda: work_precision(report)), ("modes", lambda: modes_figure(report)),
                       ("scaling", (lambda: scaling_figure(report.scaling)) if report.scaling else None)):
        if make is None:
            continue
        fig = make()
        try:
            files.append(save_figure(fig, out / f"{prefix}_{name}.png", dpi=110))
        finally:
            plt.close(fig)
    return files
