"""Plots of a modal sweep (matplotlib, Agg canvas; pyplot and the global backend are
not touched; house style and file formats of :mod:`runtime.plots.figures`).

``plot_loci``           first n frequencies versus gamma, veering events marked (paper Fig. 6);
                        a dimensional scene (plate in SI, spins in rad/s) is drawn in Hz against rpm
``plot_nodal_panels``   nodal lines of one mode across a list of spins (Figs. 7-9)
``plot_nodal_overlay``  the same nodal lines overlaid in one panel (Fig. 10)
``default_nodal_plan``  which modes and spins to draw for a result
``plot_campbell``       Campbell diagram: the tracked curves named by family, engine-order
                        lines and their crossings (:class:`runtime.vibration.campbell.CampbellData`)
``write_plots``         all of the above as files (``[output] format`` and ``dpi``)
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .figures import new_figure

__all__ = ["plot_loci", "plot_nodal_panels", "plot_nodal_overlay", "default_nodal_plan",
           "plot_campbell", "write_plots"]

_KIND_STYLE = {"mild": dict(marker="o", mfc="none", mec="tab:blue", ms=8, mew=1.4),
               "abrupt": dict(marker="o", mfc="tab:red", mec="tab:red", ms=5),
               "crossing": dict(marker="X", mfc="tab:red", mec="white", ms=7, mew=0.6)}
_PARITY_STYLE = {1: dict(color="tab:blue", ls="-"), -1: dict(color="tab:red", ls="--"),
                 0: dict(color="k", ls="-")}


def _figure(w: float, h: float) -> Figure:
    return new_figure(w, h, 0)[0]


def _dimensional(result) -> bool:
    return result.Omega is not None and result.T_star is not None


def _axes_values(result, omega):
    """(x, y, x label, y label) of a loci plot: gamma and omega, or for a
    dimensional sweep the spin in rpm and the frequency nu / (2 pi) in Hz."""
    if _dimensional(result):
        return (np.asarray(result.Omega) * 60.0 / (2 * math.pi), result.dimensional(omega) / (2 * math.pi),
                "hub speed Omega [rpm]", "natural frequency [Hz]")
    return result.gamma, omega, "dimensionless spin gamma = Omega T*", "dimensionless frequency omega"


def _event_xy(result, e):
    """Where an event is drawn (in the plot's units)."""
    y = 0.5 * (e.omega[0] + e.omega[1])
    if _dimensional(result):
        return e.gamma / result.T_star * 60.0 / (2 * math.pi), y / result.T_star / (2 * math.pi)
    return e.gamma, y


def _title(result) -> str:
    p = result.problem
    return (f"{result.name}: sigma = {p.sigma:g}, delta = {p.delta:g}, mu = {p.mu:g}, "
            f"{p.Nx} x {p.Ny} modes")


def plot_loci(result, tracked: bool = False, n: int | None = None) -> Figure:
    """Frequencies versus spin.  Sorted loci (black) with the events marked: open
    blue circle = mild veering, filled red = abrupt veering, red X = a crossing
    of opposite-parity modes (an "abrupt veering" whose gap is exactly 0); or,
    ``tracked``, the MAC-tracked loci coloured by parity (blue solid = symmetric
    about zeta = 1/2, red dashed = antisymmetric).  A dimensional sweep is drawn
    in Hz against rpm (the events at their spins in rpm)."""
    from .figures import COLUMN, style
    n = result.n_freq if n is None else min(n, result.n_freq)
    with style():
        fig = _figure(COLUMN, 3.4)
        ax = fig.add_subplot(1, 1, 1)
        if tracked:
            x, Y, xl, yl = _axes_values(result, result.omega_tracked)
            for i in range(n):
                st = _PARITY_STYLE.get(int(result.parity_tracked[0, i]), _PARITY_STYLE[0])
                ax.plot(x, Y[:, i], lw=1.1, **st)
                ax.annotate(str(i + 1), (x[-1], Y[-1, i]), fontsize=6.5, xytext=(2, 0),
                            textcoords="offset points", va="center")
            handles = [Line2D([], [], lw=1.1, **_PARITY_STYLE[1], label="symmetric (bending-like)"),
                       Line2D([], [], lw=1.1, **_PARITY_STYLE[-1], label="antisymmetric (torsion-like)")]
            ax.set_title("MAC-tracked loci (labels: sorted number at the first spin)", fontsize=7)
        else:
            x, Y, xl, yl = _axes_values(result, result.omega_sorted)
            for i in range(n):
                ax.plot(x, Y[:, i], color="k", lw=1.0)
                ax.annotate(str(i + 1), (x[-1], Y[-1, i]), fontsize=6.5, xytext=(2, 0),
                            textcoords="offset points", va="center")
            kinds = set()
            for e in result.events:
                if e.modes[1] > n:
                    continue
                kind = "crossing" if e.crossing else e.kind
                kinds.add(kind)
                ex, ey = _event_xy(result, e)
                ax.plot([ex], [ey], ls="none", zorder=4, **_KIND_STYLE[kind])
                ax.annotate(f"{e.modes[0]}-{e.modes[1]}", (ex, ey), xytext=(4, -9), textcoords="offset points",
                            fontsize=6, color="tab:blue" if kind == "mild" else "tab:red")
            text = {"mild": "mild veering", "abrupt": "abrupt veering",
                    "crossing": "abrupt: crossing of opposite-parity modes"}
            handles = [Line2D([], [], color="k", lw=1.0, label="sorted loci")]
            handles += [Line2D([], [], ls="none", **_KIND_STYLE[k], label=text[k])
                        for k in ("mild", "abrupt", "crossing") if k in kinds]
            ax.set_title(f"first {n} natural frequencies", fontsize=7)
        ax.legend(handles=handles, fontsize=6, loc="upper left", frameon=True, framealpha=0.9)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_xlim(x[0], x[-1] + 0.06 * (x[-1] - x[0] or 1.0))
        ax.grid(alpha=0.3)
        fig.suptitle(_title(result), fontsize=6.5)
    return fig


def _plate_axes(ax, sigma: float):
    """Outline of the plate (x/a in [0, 1], y/a in [0, 1/sigma]); clamped edge hatched."""
    b = 1.0 / sigma
    ax.plot([0, 1, 1, 0], [0, 0, b, b], color="0.3", lw=0.8)
    ax.plot([0, 0], [0, b], color="k", lw=3.0, solid_capstyle="butt")
    ax.set_xlim(-0.04, 1.02)
    ax.set_ylim(-0.02, b + 0.02)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def _draw_nodal(ax, result, mode: int, gamma: float, tracked: bool, color="k", shade=True,
                n: int = 120):
    p = result.problem
    xi = np.linspace(1.0 / n, 1.0, n)       # skip the clamped edge, where w = 0 identically
    zeta = np.linspace(0.0, 1.0, n)
    W = result.w(mode, gamma, xi, zeta, tracked)
    W = W / (np.max(np.abs(W)) or 1.0)
    y = zeta / p.sigma
    if shade:
        ax.contourf(xi, y, W, levels=[-2, 0, 2], colors=["#dfe7f3", "#f6e3dc"])
    cs = ax.contour(xi, y, W, levels=[0.0], colors=[color], linewidths=1.4)
    return cs


def plot_nodal_panels(result, mode: int, gammas, tracked: bool = False) -> Figure:
    """Nodal lines (w = 0, black) of 1-based ``mode`` at each spin in ``gammas``;
    shading shows the sign of w; the clamped edge x = 0 is the thick line."""
    from .figures import PAGE, style
    gammas = list(gammas)
    k = len(gammas)
    cols = k if k <= 4 else int(math.ceil(k / 2))
    rows = int(math.ceil(k / cols))
    b = 1.0 / result.problem.sigma
    side = min(1.75, PAGE / cols)
    with style():
        return _nodal_panels(result, mode, gammas, tracked, cols, rows, side, b)


def _nodal_panels(result, mode, gammas, tracked, cols, rows, side, b) -> Figure:
    fig = _figure(side * cols, side * rows * min(1.0, b) + 0.6)
    for i, g in enumerate(gammas):
        ax = fig.add_subplot(rows, cols, i + 1)
        _plate_axes(ax, result.problem.sigma)
        _draw_nodal(ax, result, mode, g, tracked)
        sp = result.problem.solve(g, mode)
        par = int(sp.parity[mode - 1]) if not tracked else None
        tag = {1: "S", -1: "A"}.get(par, "")
        ax.set_title(f"gamma = {g:g}\nomega = {sp.omega[mode - 1]:.3f} {tag}", fontsize=6.5)
    what = "tracked locus" if tracked else "mode"
    fig.suptitle(f"Nodal lines of {what} {mode} (S = symmetric, A = antisymmetric)\n"
                 + _title(result), fontsize=7)
    return fig


def plot_nodal_overlay(result, mode: int, gammas, tracked: bool = False) -> Figure:
    """The nodal lines of ``mode`` at all spins in one panel, coloured by gamma."""
    import matplotlib as mpl

    from .figures import COLUMN, style
    with style():
        return _nodal_overlay(result, mode, list(gammas), tracked, COLUMN, mpl)


def _nodal_overlay(result, mode, gammas, tracked, width, mpl) -> Figure:
    fig = _figure(width, 0.62 * width / result.problem.sigma + 0.8)
    ax = fig.add_subplot(1, 1, 1)
    _plate_axes(ax, result.problem.sigma)
    cmap = mpl.colormaps["viridis"]
    handles = []
    for i, g in enumerate(gammas):
        c = cmap(i / max(len(gammas) - 1, 1))
        _draw_nodal(ax, result, mode, g, tracked, color=c, shade=False)
        handles.append(Line2D([], [], color=c, lw=1.4, label=f"gamma = {g:g}"))
    ax.legend(handles=handles, fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5))
    ax.set_title(f"Nodal lines of mode {mode} overlaid\n" + _title(result), fontsize=6.5)
    return fig


def _snap(result, g: float) -> float:
    i = int(np.argmin(np.abs(result.gamma - g)))
    return float(result.gamma[i])


def default_nodal_plan(result, max_panels: int = 8) -> dict[int, list[float]]:
    """{mode: spins}: for every mode of an event, the user-grid spins bracketing each
    abrupt event and gamma* - w, gamma*, gamma* + w of each mild one (snapped to the
    grid); without events, the first modes at six spins across the sweep."""
    plan: dict[int, set] = {}
    for e in result.events:
        for m in e.modes:
            s = plan.setdefault(m, set())
            if e.kind == "abrupt":
                s.update(e.grid_interval)
            else:
                w = e.exchange_width
                s.update(_snap(result, x) for x in (e.gamma - w, e.gamma, e.gamma + w))
    if not plan:
        g = result.gamma
        picks = sorted({_snap(result, x) for x in np.linspace(g[0], g[-1], 6)})
        return {m: picks for m in range(1, min(result.n_freq, 6) + 1)}
    out = {}
    for m in sorted(plan):
        v = sorted(plan[m])
        if len(v) > max_panels:
            v = [v[int(round(i))] for i in np.linspace(0, len(v) - 1, max_panels)]
        out[m] = v
    return out


#: Line style of a curve by its dominant width shape s (1 bending, 2 twist, 3 width bending, more).
_WIDTH_STYLE = {1: "-", 2: "--", 3: "-."}
#: Colours of the curves: the default cycle without its grey (the engine-order lines are grey).
_CURVE_COLORS = ("C0", "C1", "C2", "C3", "C4", "C5", "C6", "C8", "C9")


def plot_campbell(data, title: str | None = None) -> Figure:
    """Campbell diagram (page width): each MAC-tracked curve in its own colour,
    solid where its shape is a chordwise bending, dashed a twist, dash-dot a width
    bending, dotted a higher width mode (so a curve that changes family through a
    mild veering changes style there); the engine-order lines nP (grey, labelled
    where they leave the frame) and their crossings with the curves (open
    circles); the legend below names each curve by its family.  ``data``:
    :class:`runtime.vibration.campbell.CampbellData`; ``title`` replaces its title."""
    from .figures import PAGE, style
    with style():
        fig = _figure(PAGE, 4.6)
        ax = fig.add_subplot(1, 1, 1)
        for n, s, f in data.lines:
            ax.plot(s, f, color="0.6", lw=0.6, zorder=1)
            right = s[-1] >= data.speed[-1]           # leaves through the right edge, else the top
            ax.annotate(f"{n}P", (s[-1], f[-1]), xytext=(2, 0) if right else (-2, -2), textcoords="offset points",
                        fontsize=6, color="0.35", ha="left" if right else "right", va="center" if right else "top")
        handles = []
        for i, c in enumerate(data.curves):
            color = _CURVE_COLORS[i % len(_CURVE_COLORS)]
            for lo, hi in _runs(c.width):
                ax.plot(data.speed[lo:hi], c.frequency[lo:hi], color=color, lw=1.2, zorder=2,
                        ls=_WIDTH_STYLE.get(int(c.width[lo]), ":"))
            handles.append(Line2D([], [], color=color, lw=1.2, ls=_WIDTH_STYLE.get(int(c.width[0]), ":"),
                                  label=c.label.replace(" -> ", " \u2192 ")))
        if data.crossings:
            ax.plot([x.speed for x in data.crossings], [x.frequency for x in data.crossings], ls="none",
                    marker="o", mfc="none", mec="k", ms=3.5, mew=0.8, zorder=3)
            handles.append(Line2D([], [], ls="none", marker="o", mfc="none", mec="k", ms=3.5, mew=0.8,
                                  label=f"crossing with an engine order nP ({len(data.crossings)})"))
        ax.set(xlim=(data.speed[0], data.speed[-1]), ylim=(0.0, data.frequency_top),
               xlabel=data.speed_label, ylabel=data.frequency_label)
        ax.set_title(title or data.title, fontsize=7)
        fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=6.5,
                   title="MAC-tracked curve: family at the first speed \u2192 at the last", title_fontsize=6.5)
    return fig


def _runs(values: np.ndarray) -> list[tuple[int, int]]:
    """``[(lo, hi), ...]``: slices of equal ``values``, each overlapping the next by
    one point so that the drawn pieces join."""
    cuts = [0, *(np.flatnonzero(values[1:] != values[:-1]) + 1).tolist(), values.size]
    return [(lo, min(hi + 1, values.size)) for lo, hi in zip(cuts, cuts[1:])]


def write_plots(result, out_dir, nodal: dict | None = None, writer=None, fmt: str | None = None,
                dpi: int | None = None, campbell=None) -> dict:
    """Write loci, loci_tracked and the nodal-line figures, and ``campbell`` (a
    :class:`runtime.vibration.campbell.CampbellData`) when given; returns {name: path}.
    ``writer(path, bytes)`` writes a file (default: ``runtime.io.files.write_bytes``);
    ``fmt``/``dpi`` default to the scene's [output] (png, 300 dpi without a scene)."""
    from .figures import DEFAULT_DPI, DEFAULT_FORMAT, figure_bytes
    if writer is None:
        from ..io.files import write_bytes as writer
    o = result.scene.output if result.scene is not None else None
    fmt = fmt or (o.format if o is not None else DEFAULT_FORMAT)
    dpi = dpi or (o.dpi if o is not None else DEFAULT_DPI)
    out = Path(out_dir)
    written = {}

    def save(name, fig):
        name = f"{name}.{fmt}"
        writer(out / name, figure_bytes(fig, fmt, dpi))
        written[name] = out / name

    save("loci", plot_loci(result))
    save("loci_tracked", plot_loci(result, tracked=True))
    if campbell is not None:
        save("campbell", plot_campbell(campbell))
    plan = default_nodal_plan(result) if nodal is None else {int(k): list(v) for k, v in nodal.items()}
    mild_modes = {m for e in result.events if e.kind == "mild" for m in e.modes}
    for mode, gammas in plan.items():
        if not gammas or not 1 <= mode <= result.problem.J:
            continue
        save(f"nodal_mode{mode}", plot_nodal_panels(result, mode, gammas))
        if nodal is not None or mode in mild_modes:
            save(f"nodal_overlay_mode{mode}", plot_nodal_overlay(result, mode, gammas))
    return written
