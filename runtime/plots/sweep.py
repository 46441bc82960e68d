"""Pictures of a sweep, chosen by what was swept.

Time-domain sweeps (the response is the peak tip deflection):

* one numeric axis: ``response.<fmt>``, the response against the parameter,
  one line per model order when ``model.order`` is an axis, diverged points
  marked where they stopped;
* two numeric axes: ``map_<order>.<fmt>``, a map of the response; with
  ``model.order`` as a third axis, every order but the richest one swept
  (zero < foac < hoc < exact) gets ``departure_<order>.<fmt>``: its relative
  departure from that reference, diverged cells hatched and the 1 % and 5 %
  contours drawn.

Modal sweeps:

* over ``modal.Omega`` (spins in rad/s, one per point): ``campbell.<fmt>``,
  the Campbell diagram of :func:`runtime.plots.modal.plot_campbell` (the
  MAC-tracked curves named by family, the engine orders 1P..nP and their
  crossings, which the study computes: ``runtime.vibration.campbell.sweep_campbell``);
* over any other field with a sweep in ``gamma`` at each point:
  ``veering_map.<fmt>``, the veering events (their ``gamma``) against the
  parameter, mild and abrupt veering and exact crossings told apart.

``<fmt>`` and the resolution are the sweep's ``[output] format`` and ``dpi``.
The figures are drawn from the sweep's table (and, for a response against a
hub speed, the body's first natural frequency, and for a sweep over spin the
Campbell diagram's data, which the study computes): nothing is computed here.
"""
from __future__ import annotations

import numpy as np

from derive.effects import ORDERS

from ..io.columns import column
from .figures import COLUMN, figure_bytes, new_figure, style
from .modal import plot_campbell

__all__ = ["sweep_figures", "field_label", "DEPARTURES", "SPIN_FIELDS"]

#: Statuses of points whose run reached its end (an "invalid" one is drawn: its value is the model's).
FINISHED = ("ok", "invalid")
#: The relative departures from the reference order drawn as contours on the maps (with their line styles).
DEPARTURES = {0.01: "-", 0.05: "--"}
_ORDER_STYLE = {"zero": ("#D55E00", ":"), "foac": ("#0072B2", "--"), "hoc": ("k", "-"),
                "exact": ("#009E73", "-")}
#: The response drawn: the peak tip deflection of each point (its column in points.csv).
PEAK = column("peak_tip_m")
#: Fields that are a hub speed [rad/s]: a response against them is read against the body's first frequency.
SPIN_FIELDS = ("motion.Omega_s", "motion.Omega", "motion.Omega1")


def field_label(name: str) -> str:
    """Axis label of a scene field, with its unit: ``motion.tau0`` -> ``tau0 [N m] (motion.tau0)``."""
    from ..scene.sections import BEAM_TEXT, PARAMETER_TEXT, PLATE_TEXT
    section, key = name.split(".", 1)
    texts = {"motion": PARAMETER_TEXT, "plate": PLATE_TEXT, "beam": BEAM_TEXT,
             "hub": {"R": "hub radius R [m]", "J_oh": "hub moment of inertia J_oh [kg m^2]"},
             "modal": {"Omega": "spin Omega [rad/s]", "sigma": "aspect ratio sigma = a/b",
                       "delta": "hub ratio delta = R/a", "mu": "Poisson ratio mu"}}.get(section, {})
    return f"{texts[key]} ({name})" if key in texts else name


def _numeric(axis) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in axis.values)


def sweep_figures(result, first_frequency: float | None = None, campbell=None) -> dict[str, bytes]:
    """The pictures that fit the sweep ``result`` (a :class:`runtime.studies.sweep.SweepResult`),
    as ``{file name: bytes}`` in the sweep's format; ``first_frequency`` [rad/s]: the
    body's first natural frequency at rest, drawn on a response against a hub speed;
    ``campbell``: the :class:`runtime.vibration.campbell.CampbellData` of a sweep over spin."""
    sw = result.sweep
    df = result.to_dataframe()
    with style():
        figures = _modal_figures(sw, df, campbell) if sw.base.kind == "modal" else \
            _time_figures(sw, df, first_frequency)
    return {f"{name}.{sw.format}": figure_bytes(fig, sw.format, sw.dpi) for name, fig in figures.items()}


# ---------------------------------------------------------------------------
# time-domain sweeps


def _time_figures(sw, df, first_frequency) -> dict:
    orders = [a for a in sw.axes if a.field == "model.order"]
    params = [a for a in sw.axes if a.field != "model.order" and _numeric(a)]
    if sw.mode != "grid" or len(params) + len(orders) != len(sw.axes) or not params:
        return {}
    if len(params) == 1:
        first = first_frequency if params[0].field in SPIN_FIELDS else None
        return {"response": _response(sw, df, params[0], orders[0] if orders else None, first)}
    if len(params) == 2:
        out = {}
        by_order = list(orders[0].values) if orders else [sw.base.order]
        for order in by_order:
            sel = df[df["model.order"] == order] if orders else df
            out[f"map_{order}"] = _map(sw, sel, params, f"peak tip deflection, {order}")
        if orders and len(by_order) > 1:
            reference = max(by_order, key=ORDERS.index)       # the richest order of the sweep
            ref = df[df["model.order"] == reference]
            for order in by_order:
                if order != reference:
                    out[f"departure_{order}"] = _departure(sw, df[df["model.order"] == order], ref, params,
                                                           order, reference)
        return out
    return {}


def _response(sw, df, axis, order_axis, first):
    """Response against the parameter; a diverged point is marked on the top edge
    (its peak, taken where the run stopped, would swamp the scale)."""
    fig, ax = new_figure(COLUMN, 2.8)
    orders = list(order_axis.values) if order_axis else [sw.base.order]
    ok_peaks = df.loc[df["status"].isin(FINISHED), PEAK].to_numpy(float)
    top = 1.25 * float(np.nanmax(ok_peaks)) if ok_peaks.size else 1.0
    marked = False
    for order in orders:
        sel = df[df["model.order"] == order] if order_axis else df
        sel = sel.sort_values(axis.field)
        color, ls = _ORDER_STYLE.get(order, ("0.4", "-"))
        ok = sel["status"].isin(FINISHED).to_numpy()
        x, y = sel[axis.field].to_numpy(float), sel[PEAK].to_numpy(float)
        ax.plot(x[ok], y[ok], ls, color=color, marker="o", ms=3, label=order)
        bad = (sel["status"] == "diverged").to_numpy()
        if bad.any():
            ax.plot(x[bad], np.full(bad.sum(), 0.97 * top), "x", color=color, ms=6, mew=1.5, clip_on=False,
                    label=f"{order} diverged")
            marked = True
    if first is not None:
        ax.axvline(first, color="#009E73", lw=1.0, ls="-.",
                   label=f"first natural frequency at rest, {first:.3g} rad/s")
    ax.set(xlabel=field_label(axis.field), ylabel="peak tip deflection [m]", title=f"{sw.name}: response",
           ylim=(0, top))
    ax.legend(fontsize=6.5)
    if not marked:
        ax.text(0.99, 0.01, "no point diverged", transform=ax.transAxes, ha="right", va="bottom", fontsize=6.5)
    return fig


def _grid(sel, params, column):
    xs = sorted(set(sel[params[0].field]))
    ys = sorted(set(sel[params[1].field]))
    Z = np.full((len(ys), len(xs)), np.nan)
    S = np.empty((len(ys), len(xs)), dtype=object)
    for _, r in sel.iterrows():
        i, j = ys.index(r[params[1].field]), xs.index(r[params[0].field])
        Z[i, j] = r[column] if column in r else np.nan
        S[i, j] = r["status"]
    return np.array(xs, float), np.array(ys, float), Z, S


def _edges(v):
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _hatch(ax, xs, ys, S, label="diverged"):
    from matplotlib.patches import Rectangle
    ex, ey = _edges(xs), _edges(ys)
    first = True
    for i in range(len(ys)):
        for j in range(len(xs)):
            if S[i, j] not in FINISHED + (None,):
                ax.add_patch(Rectangle((ex[j], ey[i]), ex[j + 1] - ex[j], ey[i + 1] - ey[i], fill=False,
                                       hatch="///", edgecolor="#D55E00", lw=0, label=label if first else None))
                first = False
    return not first


def _map(sw, sel, params, title):
    xs, ys, Z, S = _grid(sel, params, PEAK)
    fig, ax = new_figure(COLUMN, 3.0)
    Zm = np.where(np.isin(S, FINISHED), Z, np.nan)
    m = ax.pcolormesh(_edges(xs), _edges(ys), Zm, cmap="viridis", shading="flat")
    fig.colorbar(m, ax=ax, label="peak tip deflection [m]")
    if _hatch(ax, xs, ys, S):
        ax.legend(loc="upper right", fontsize=6.5)
    ax.grid(False)
    ax.set(xlabel=field_label(params[0].field), ylabel=field_label(params[1].field), title=f"{sw.name}: {title}")
    return fig


def _departure(sw, sel, ref, params, order, reference):
    import matplotlib.colors as mcolors
    xs, ys, Z, S = _grid(sel, params, PEAK)
    _, _, Zr, Sr = _grid(ref, params, PEAK)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(Z - Zr) / np.abs(Zr)
    ok = np.isin(S, FINISHED) & np.isin(Sr, FINISHED)
    rel = np.where(ok, rel, np.nan)
    fig, ax = new_figure(COLUMN, 3.0)
    finite = rel[np.isfinite(rel) & (rel > 0)]
    lo = max(float(finite.min()), 1e-8) if finite.size else 1e-6
    hi = max(float(finite.max()), lo * 10) if finite.size else 1.0
    m = ax.pcolormesh(_edges(xs), _edges(ys), np.maximum(rel, lo), cmap="magma_r", shading="flat",
                      norm=mcolors.LogNorm(vmin=lo, vmax=hi))
    fig.colorbar(m, ax=ax, label=f"|peak({order}) - peak({reference})| / peak({reference})")
    handles = []
    from matplotlib.lines import Line2D
    for level, ls in DEPARTURES.items():
        if np.isfinite(rel).sum() >= 4 and xs.size > 1 and ys.size > 1 and np.nanmin(rel) < level < np.nanmax(rel):
            X, Y = np.meshgrid(xs, ys)
            cs = ax.contour(X, Y, rel, levels=[level], colors="w", linewidths=1.5, linestyles=ls)
            ax.clabel(cs, fmt={level: f"{level:.0%}"}, fontsize=6.5)
            handles.append(Line2D([], [], color="w", lw=1.5, ls=ls, label=f"{level:.0%} departure from {reference}"))
    if _hatch(ax, xs, ys, S, label=f"{order} diverged"):
        from matplotlib.patches import Patch
        handles.append(Patch(fill=False, hatch="///", edgecolor="#D55E00", label=f"{order} diverged"))
    if handles:
        ax.legend(handles=handles, loc="upper right", fontsize=6.5, facecolor="0.6", frameon=True)
    ax.grid(False)
    ax.set(xlabel=field_label(params[0].field), ylabel=field_label(params[1].field),
           title=f"{sw.name}: where {order} departs from {reference}")
    return fig


# ---------------------------------------------------------------------------
# modal sweeps


def _modal_figures(sw, df, campbell) -> dict:
    if len(sw.axes) != 1:
        return {}
    axis = sw.axes[0]
    if campbell is not None:
        return {"campbell": plot_campbell(campbell, title=f"{sw.name}: Campbell diagram")}
    if _numeric(axis) and (df["n_spins"] > 1).all():
        return {"veering_map": _veering_map(sw, df, axis)}
    return {}


def _veering_map(sw, df, axis):
    fig, ax = new_figure(COLUMN, 3.0)
    styles = {"mild": ("o", "#0072B2"), "abrupt": ("s", "#D55E00"), "crossing": ("x", "k")}
    seen = set()
    for _, r in df.iterrows():
        for item in filter(None, str(r.get("event_list", "") or "").split("; ")):
            words = item.split()
            modes, kind, gamma = words[0], words[1], float(words[-1])
            key = "crossing" if "crossing" in words else kind
            marker, color = styles.get(key, ("^", "0.4"))
            ax.plot(r[axis.field], gamma, marker, color=color, ms=4, mfc="none" if key == "mild" else color,
                    label=None if key in seen else {"mild": "mild veering", "abrupt": "abrupt veering",
                                                    "crossing": "exact crossing (opposite symmetry)"}.get(key, key))
            ax.annotate(modes, (r[axis.field], gamma), fontsize=5.5, xytext=(3, 2), textcoords="offset points")
            seen.add(key)
    ax.set(xlabel=field_label(axis.field), ylabel="dimensionless spin gamma of the event",
           title=f"{sw.name}: veering map")
    if seen:
        ax.legend(fontsize=6.5)
    return fig
