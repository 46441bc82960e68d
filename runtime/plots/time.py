"""Figures of time-domain runs (house style of :mod:`runtime.plots.figures`).

``tip_figure(results)``     tip deflection histories overlaid on one axes, each
                            run's end marked where it stopped early (diverged,
                            failed, ...), optionally the difference to the first
                            run below (paper Figs. 2, 3 and 5);
``energy_figure(res)``      T, U, T + U, the work of the hub torque (and the energy
                            damping took out), and the power-balance residual on
                            its own scale below;
``free_phase_figure(res)``  the free rotation after the drive (paper Fig. 4):
                            the envelope of T and U (range and mean over a few
                            periods) and T + U on the free phase's own scale, a
                            zoom on its first periods, and the relative drift of
                            T + U and of the hub angular momentum below;
``tip_label(scene)``        ``w(a, b/2)`` for a plate, ``w(L)`` for a beam.

Units are SI.  Every function returns a :class:`matplotlib.figure.Figure`;
write it with :func:`runtime.plots.figures.figure_bytes`.
"""
from __future__ import annotations

import numpy as np

from .figures import COLUMN, STYLE, new_figure, style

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
    """An 'x' at the time a run ended before t_end, labelled with that time.

    When its last deflection is outside ``ylim`` the 'x' sits on the edge of the
    axes at the stop time, a dotted line along that edge marks where the curve
    was off scale (from the time it left the axes), and the label gives both
    times and the last deflection.  Call once the axes hold every curve (the
    label goes left of the 'x' in the right third of the time axis)."""
    if res.status == "ok" or res.t.size == 0:
        return
    x, y, note = float(res.t_stop), float(res.tip[-1]), ""
    if ylim is not None and not ylim[0] <= y <= ylim[1]:
        y = ylim[1] if y > ylim[1] else ylim[0]
        inside = np.flatnonzero((res.tip >= ylim[0]) & (res.tip <= ylim[1]))
        left = float(res.t[inside[-1] + 1]) if inside.size and inside[-1] + 1 < res.t.size else float(res.t[0])
        ax.plot([left, x], [y, y], color=line["color"], ls=":", lw=1.4, clip_on=False, zorder=5)
        note = f"\n(w = {res.tip[-1]:.3g} m;\noff scale from t = {left:.3g} s)"
    t0, t1 = ax.get_xlim()
    right = (x - t0) / (t1 - t0) > 2 / 3 if t1 > t0 else False
    ax.plot([x], [y], marker="x", ms=7, mew=1.6, color=line["color"], ls="none", zorder=6, clip_on=False)
    ax.annotate(f"{res.status}\nt = {res.t_stop:.3g} s{note}", (x, y), xytext=(-5 if right else 5, -4 if note else 0),
                textcoords="offset points", fontsize=6.5, color=line["color"], va="top" if note else "center",
                ha="right" if right else "left", bbox=dict(fc="white", ec="none", alpha=0.8, pad=0.3))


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
            ax.plot(res.t, res.tip, label=lab, **LINES[i % len(LINES)])
        for i, res in enumerate(results):
            _mark_end(ax, res, LINES[i % len(LINES)], ylim)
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
    """The hub turning freely (``t >= free_from``, paper Fig. 4), in three panels:

    * the envelope of T and U over the free phase (their range and mean over
      blocks of ``ENVELOPE_PERIODS`` periods of U's oscillation) and T + U: the
      energy exchanged between kinetic and strain at constant total, readable
      however many periods the phase holds;
    * a zoom on the first ``ZOOM_PERIODS`` periods: T, U and T + U sample by sample;
    * the relative drift ``(E - E(t_f)) / E(t_f)`` and ``(H - H(t_f)) / max |H|``
      of the run (``t_f = free_from``).

    U gets an axis of its own (right) when its swing is below ``OWN_AXIS`` of T
    (a hub that keeps spinning carries most of T).  Energies in J, times in s."""
    sel = res.t >= free_from - 1e-12
    t, T, U, E, H = res.t[sel], res.T[sel], res.U[sel], res.E[sel], res.H[sel]
    with style():
        fig, (ax, zoom, ax2) = new_figure(width, 5.4, 3, 1, gridspec_kw={"height_ratios": [1.5, 1.2, 1]})
        title = f"free rotation after t = {free_from:g} s"
        if E.size:
            period = _period(t, U)
            title += f": T + U = {E[0]:.4g} J\n" + _envelope_panel(ax, t, T, U, E, period)
            _zoom_panel(zoom, t, T, U, E, period)
            Hs = max(float(np.max(np.abs(res.H))), 1e-300)
            ax2.plot(t, (E - E[0]) / abs(E[0]) if E[0] else E - E[0], color="k", label="T + U")
            ax2.plot(t, (H - H[0]) / Hs, color=LINES[2]["color"], ls="--", label="hub momentum dT/dOmega")
            ax2.ticklabel_format(axis="y", style="sci", scilimits=(0, 0))
            ax2.legend(loc="best", fontsize=6.5)
            ax2.set_xlim(ax.get_xlim())
        ax.set_title(title)
        ax2.set_ylabel("relative drift")
        ax2.set_xlabel("t [s]")
    return fig


#: Periods of U's oscillation per block of the free-phase envelope, and in the zoom.
ENVELOPE_PERIODS = 2
ZOOM_PERIODS = 3
#: U is drawn on an axis of its own when its swing is below this fraction of max T.
OWN_AXIS = 0.1


def _period(t: np.ndarray, x: np.ndarray) -> float:
    """The dominant period [s] of ``x(t)`` on the uniform grid ``t``: the peak of the
    spectrum of ``x`` less its linear trend, among periods that fit four times
    into the interval; nan when there is none."""
    if t.size < 16:
        return float("nan")
    x = x - np.polyval(np.polyfit(t - t[0], x, 1), t - t[0])
    amp = np.abs(np.fft.rfft(x))
    freq = np.fft.rfftfreq(x.size, (t[-1] - t[0]) / (t.size - 1))
    fits = freq >= 4.0 / (t[-1] - t[0])
    if not np.any(amp[fits] > 0):
        return float("nan")
    return float(1.0 / freq[fits][int(np.argmax(amp[fits]))])


def _u_axis(ax, T: np.ndarray, U: np.ndarray):
    """The axes U is drawn on: ``ax``, or a right-hand axis of its own when its swing
    is below ``OWN_AXIS`` of max T."""
    if float(np.ptp(U)) >= OWN_AXIS * float(np.max(np.abs(T))):
        return ax
    right = ax.twinx()
    right.set_ylabel("U [J]", color=LINES[1]["color"])
    right.tick_params(axis="y", colors=LINES[1]["color"])
    right.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
    right.grid(False)
    return right


def _legend(ax, right, **kw) -> None:
    """One legend for the curves of ``ax`` and of U's own axis ``right``."""
    handles, labels = ax.get_legend_handles_labels()
    if right is not ax:
        h, lab = right.get_legend_handles_labels()
        handles, labels = handles + h, labels + lab
    ax.legend(handles, labels, fontsize=6, **kw)


def _limits(ax, right, U, E) -> None:
    """From zero (or below, for a negative U) to above the largest energy, room for the legend."""
    top = float(np.max(E))
    if right is ax:
        ax.set_ylim(min(0.0, float(np.min(U))), 1.3 * top if top > 0 else None)
        return
    ax.set_ylim(0.0, 1.3 * top if top > 0 else None)
    lo, hi = float(np.min(U)), float(np.max(U))
    right.set_ylim(min(0.0, lo), hi + 0.3 * (hi - min(0.0, lo)) if hi > lo else None)


def _envelope_panel(ax, t, T, U, E, period: float) -> str:
    """T and U as their range (band) and mean (line) over blocks of samples, drawn as
    steps over each block, and T + U itself; returns what a block is, for the title."""
    n = max(1, int(round(ENVELOPE_PERIODS * period / ((t[-1] - t[0]) / (t.size - 1))))) \
        if np.isfinite(period) else 1
    starts = np.arange(0, t.size, n)
    if starts.size > 1 and t.size - starts[-1] < n / 2:     # a short last block joins the one before
        starts = starts[:-1]
    edges = np.append(t[starts], t[-1])
    right = _u_axis(ax, T, U)
    for x, name, line, where in ((T, "T", LINES[0], ax), (U, "U", LINES[1], right)):
        lo, hi = np.minimum.reduceat(x, starts), np.maximum.reduceat(x, starts)
        mean = np.add.reduceat(x, starts) / np.diff(np.append(starts, t.size))
        where.stairs(hi, edges, baseline=lo, fill=True, color=line["color"], alpha=0.15, lw=0)
        where.stairs(mean, edges, baseline=None, label=f"{name}: mean, range", color=line["color"], ls=line["ls"],
                     lw=STYLE["lines.linewidth"])
    ax.plot(t, E, label="T + U", color="k", lw=1.4)
    _limits(ax, right, U, E)
    ax.set_ylabel("energy [J]")
    _legend(ax, right, loc="upper right", ncol=3 if right is ax else 2)
    return (f"T and U: mean and range over {ENVELOPE_PERIODS} periods of U ({ENVELOPE_PERIODS * period:.3g} s)"
            if n > 1 else "T and U sample by sample")


def _zoom_panel(ax, t, T, U, E, period: float) -> None:
    """T, U and T + U sample by sample over the first ``ZOOM_PERIODS`` periods of U."""
    end = t[0] + ZOOM_PERIODS * period if np.isfinite(period) else t[-1]
    sel = t <= end + 1e-12
    right = _u_axis(ax, T, U)
    ax.plot(t[sel], T[sel], label="T", **LINES[0])
    right.plot(t[sel], U[sel], label="U", **LINES[1])
    ax.plot(t[sel], E[sel], label="T + U", color="k", lw=1.4)
    _limits(ax, right, U[sel], E[sel])
    ax.set_ylabel("energy [J]")
    ax.set_xlabel("t [s]")
    ax.set_title(f"zoom: the first {ZOOM_PERIODS} periods of U" if np.isfinite(period) else "zoom", fontsize=7)
    _legend(ax, right, loc="upper right", ncol=3)
