"""Figures of time-domain runs (house style of :mod:`runtime.plots.figures`).

``tip_figure(results)``     tip deflection histories overlaid on one axes, each
                            run's end marked where it stopped early (diverged,
                            failed, ...), optionally the difference to the first
                            run below (paper Figs. 2, 3 and 5);
``energy_figure(res)``      T, U, T + U, the work of the hub torque (and the energy
                            damping took out), and the power-balance residual on
                            its own scale below;
``free_phase_figure(res)``  the free rotation after the drive (paper Fig. 4):
                            T, U and T + U on the free phase's own scale, and
                            the relative drift of T + U and of the hub angular
                            momentum below;
``tip_label(scene)``        ``w(a, b/2)`` for a plate, ``w(L)`` for a beam.

Units are SI.  Every function returns a :class:`matplotlib.figure.Figure`;
write it with :func:`runtime.plots.figures.figure_bytes`.
"""
from __future__ import annotations

import numpy as np

from .figures import COLUMN, new_figure, style

__all__ = ["tip_figure", "energy_figure", "free_phase_figure", "tip_label", "run_label", "LINES"]

#: Line styles of overlaid runs, in order: colour-blind-safe colours and dashes
#: that stay distinct in greyscale print.
LINES = [dict(color="#0072B2", ls="-"), dict(color="#D55E00", ls="--"), dict(color="#009E73", ls="-."),
         dict(color="#CC79A7", ls=":"), dict(color="#E69F00", ls=(0, (5, 1, 1, 1))), dict(color="0.3", ls="-")]


def tip_label(scene) -> str:
    """Where the deflection is monitored: ``w(a, b/2)`` (plate) or ``w(L)`` (beam)."""
    return "w(a, b/2)" if scene.body.structure == "plate" else "w(L)"


def run_label(res) -> str:
    """``name (order, NxxNy modes)``, plus how the run ended when not ``ok``."""
    sc = res.scene
    modes = f"{sc.modes.Nx}x{sc.modes.Ny}" if sc.body.structure == "plate" else f"{sc.modes.Nx}"
    text = f"{sc.name}: {sc.body.structure} {sc.order}, {modes} modes"
    if res.status != "ok":
        text += f" ({res.status} at t = {res.t_stop:.3g} s)"
    return text


def _mark_end(ax, res, line, ylim=None):
    """An 'x' and the stop time where a run ended before t_end (at the edge of
    the axes, with "off scale", when its last deflection is outside ``ylim``)."""
    if res.status == "ok" or res.t.size == 0:
        return
    y, note = float(res.tip[-1]), ""
    if ylim is not None and not ylim[0] <= y <= ylim[1]:
        y, note = (ylim[1] if y > ylim[1] else ylim[0]), f"\n(w = {res.tip[-1]:.3g} m, off scale)"
        t_in = res.t[(res.tip >= ylim[0]) & (res.tip <= ylim[1])]
        x = float(t_in[-1]) if t_in.size else float(res.t[-1])
    else:
        x = float(res.t[-1])
    ax.plot([x], [y], marker="x", ms=7, mew=1.6, color=line["color"], ls="none", zorder=5, clip_on=False)
    ax.annotate(f"{res.status}\nt = {res.t_stop:.3g} s{note}", (x, y), xytext=(5, -4 if note else 0),
                textcoords="offset points", fontsize=6.5, color=line["color"], va="top" if note else "center",
                bbox=dict(fc="white", ec="none", alpha=0.8, pad=0.3))


def tip_figure(results, labels=None, title: str | None = None, difference: bool | None = None,
               width: float = COLUMN, ylim=None, difference_of=None):
    """Tip deflection histories of ``results`` (Result objects) on one axes.

    ``labels``: legend text per run (default :func:`run_label`); ``difference``
    (default: when a run besides the first reached t_end): a second panel with
    each such run minus the first over their common interval (a diverged run
    has no meaningful difference and is left out there); ``ylim``: the
    deflection axis limits (a diverging run would otherwise set them);
    ``difference_of``: indices of the runs drawn in the difference panel
    (default: every run after the first that reached t_end)."""
    results = list(results)
    labels = list(labels) if labels is not None else [run_label(r) for r in results]
    if difference is None:
        difference = bool(difference_of) if difference_of is not None else \
            any(r.status == "ok" for r in results[1:])
    with style():
        if difference:
            fig, (ax, ax2) = new_figure(width, 3.6, 2, 1, sharex=True, gridspec_kw={"height_ratios": [2.2, 1]})
        else:
            fig, ax = new_figure(width, 2.5)
            ax2 = None
        kinds = {r.scene.body.structure for r in results}
        if ylim is not None:
            ax.set_ylim(*ylim)
        for i, (res, lab) in enumerate(zip(results, labels)):
            line = LINES[i % len(LINES)]
            ax.plot(res.t, res.tip, label=lab, **line)
            _mark_end(ax, res, line, ylim)
        where = " / ".join(sorted({tip_label(r.scene) for r in results}, reverse=True)) if len(kinds) > 1 \
            else tip_label(results[0].scene)
        # two structures: where each tip is read goes on its own line (one line overflows a column)
        ax.set_ylabel(f"tip deflection [m]\n{where}" if len(kinds) > 1 else f"tip deflection {where} [m]")
        if ylim is not None:
            ax.set_ylim(*ylim)
        if title:
            ax.set_title(title)
        fig.legend(loc="outside upper center", fontsize=6.5, ncol=1)
        if ax2 is not None:
            ref = results[0]
            pick = set(difference_of) if difference_of is not None else {
                i for i, r in enumerate(results) if i > 0 and r.status == "ok"}
            for i, res in enumerate(results[1:], start=1):
                if i not in pick:
                    continue
                t_end = min(ref.t[-1], res.t[-1])
                sel = ref.t <= t_end
                t = ref.t[sel]
                ax2.plot(t, np.interp(t, res.t, res.tip) - ref.tip[sel], **LINES[i % len(LINES)])
            ax2.set_ylabel("minus the first [m]")
            ax2.set_xlabel("t [s]")
            ax2.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
        else:
            ax.set_xlabel("t [s]")
    return fig


def energy_figure(res, width: float = COLUMN):
    """T, U, T + U and the work W of the hub torque [J]; below, the power-balance
    residual ``(E - E(0) - W) / max(|E|, |W|)`` on its own scale."""
    with style():
        fig, (ax, ax2) = new_figure(width, 3.6, 2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
        ax.plot(res.t, res.T, label="T (kinetic)", **LINES[0])
        ax.plot(res.t, res.U, label="U (strain)", **LINES[1])
        ax.plot(res.t, res.E, label="T + U", color="k", lw=1.4)
        ax.plot(res.t, res.work, label="W = int tau Omega dt", color=LINES[2]["color"], ls=":", lw=1.6)
        D = res.dissipated
        if D is not None:
            ax.plot(res.t, D, label="D: dissipated by damping", color=LINES[3]["color"], ls="-.")
        ax.set_ylabel("energy [J]")
        ax.legend(loc="best", fontsize=6.5)
        D = np.zeros_like(res.E) if D is None else D
        scale = max(float(np.max(np.abs(res.E))), float(np.max(np.abs(res.work))), float(np.max(np.abs(D))), 1e-300)
        ax2.plot(res.t, (res.E - res.E[0] - res.work + D) / scale, color="k")
        ax2.set_ylabel("(E - E(0) - W + D)\n/ max |E|" if np.any(D) else "(E - E(0) - W)\n/ max |E|")
        ax2.set_xlabel("t [s]")
        ax2.ticklabel_format(axis="y", style="sci", scilimits=(0, 0))
        c = res.checks.get("power_balance")
        if c:
            ax2.set_title(f"power balance: largest relative residual {c['value']:.2g}", fontsize=7)
    return fig


def free_phase_figure(res, free_from: float, width: float = COLUMN):
    """The hub turning freely (``t >= free_from``, paper Fig. 4): T, U and T + U on
    their own scale; below, the relative drift ``(E - E(t_f)) / E(t_f)`` and
    ``(H - H(t_f)) / max |H|`` of the run (``t_f = free_from``)."""
    sel = res.t >= free_from - 1e-12
    t, T, U, E, H = res.t[sel], res.T[sel], res.U[sel], res.E[sel], res.H[sel]
    with style():
        fig, (ax, ax2) = new_figure(width, 3.8, 2, 1, sharex=True, gridspec_kw={"height_ratios": [1.6, 1]})
        ax.plot(t, T, label="T (kinetic)", **LINES[0])
        ax.plot(t, U, label="U (strain)", **LINES[1])
        ax.plot(t, E, label="T + U", color="k", lw=1.4)
        ax.set_ylabel("energy [J]")
        if E.size and np.max(E) > 0:
            ax.set_ylim(bottom=min(0.0, float(np.min(U))), top=1.15 * float(np.max(E)))
        ax.legend(loc="upper right", ncol=3, fontsize=6.5)
        ax.set_title(f"free rotation after t = {free_from:g} s: T + U = {E[0]:.4g} J" if E.size else "free rotation")
        if E.size:
            Hs = max(float(np.max(np.abs(res.H))), 1e-300)
            ax2.plot(t, (E - E[0]) / abs(E[0]) if E[0] else E - E[0], color="k", label="T + U")
            ax2.plot(t, (H - H[0]) / Hs, color=LINES[2]["color"], ls="--", label="hub momentum dT/dOmega")
            ax2.ticklabel_format(axis="y", style="sci", scilimits=(0, 0))
            ax2.legend(loc="best", fontsize=6.5)
        ax2.set_ylabel("relative drift")
        ax2.set_xlabel("t [s]")
    return fig
