"""Pictures of a sweep, chosen by what was swept.

Time-domain sweeps (the response is the peak tip deflection):

* one numeric axis: ``response.png``, the response against the parameter,
  one line per model order when ``model.order`` is an axis, diverged points
  marked where they stopped;
* two numeric axes: ``map_<order>.png``, a map of the response; with
  ``model.order`` as a third axis and ``hoc`` among its values, every lower
  order gets ``departure_<order>.png``: its relative departure from ``hoc``,
  diverged cells hatched and the 1 % contour drawn.

Modal sweeps:

* over ``modal.Omega`` (spins in rad/s, one per point): ``campbell.png``,
  frequencies in Hz against spin in rpm with the excitation lines 1P..nP and
  their crossings with the frequencies marked (resonance candidates);
* over any other field with a sweep in ``gamma`` at each point:
  ``veering_map.png``, the veering events (their ``gamma``) against the
  parameter, mild and abrupt veering and exact crossings told apart.
"""
from __future__ import annotations

import io
import math

import numpy as np

from .files import write_bytes

__all__ = ["write_sweep_figures", "campbell_crossings", "field_label", "DEPARTURE"]

#: The relative departure from hoc drawn as a contour on the maps.
DEPARTURE = 0.01
_DPI = 150
_ORDER_STYLE = {"zero": ("tab:red", ":"), "foac": ("tab:blue", "--"), "hoc": ("k", "-")}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI, metadata={"Software": None})
    _plt().close(fig)
    return buf.getvalue()


def field_label(name: str) -> str:
    """Axis label of a scene field, with its unit: ``motion.tau0`` -> ``tau0 [N m] (motion.tau0)``."""
    from .scene_sections import _BEAM_TEXT, _PARAMETER_TEXT, _PLATE_TEXT
    section, key = name.split(".", 1)
    texts = {"motion": _PARAMETER_TEXT, "plate": _PLATE_TEXT, "beam": _BEAM_TEXT,
             "hub": {"R": "hub radius R [m]", "J_oh": "hub moment of inertia J_oh [kg m^2]"},
             "modal": {"Omega": "spin Omega [rad/s]", "sigma": "aspect ratio sigma = a/b",
                       "delta": "hub ratio delta = R/a", "mu": "Poisson ratio mu"}}.get(section, {})
    return f"{texts[key]} ({name})" if key in texts else name


def _numeric(axis) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in axis.values)


def write_sweep_figures(result, out_dir) -> list[str]:
    """Write the pictures that fit the sweep into ``out_dir``; returns their names."""
    sw = result.sweep
    df = result.to_dataframe()
    figures = _modal_figures(sw, df) if sw.base.kind == "modal" else _time_figures(sw, df)
    for name, data in figures.items():
        write_bytes(out_dir / name, data)
    return list(figures)


# ---------------------------------------------------------------------------
# time-domain sweeps


def _time_figures(sw, df) -> dict[str, bytes]:
    orders = [a for a in sw.axes if a.field == "model.order"]
    params = [a for a in sw.axes if a.field != "model.order" and _numeric(a)]
    if sw.mode != "grid" or len(params) + len(orders) != len(sw.axes) or not params:
        return {}
    if len(params) == 1:
        return {"response.png": _response(sw, df, params[0], orders[0] if orders else None)}
    if len(params) == 2:
        out = {}
        by_order = list(orders[0].values) if orders else [sw.base.order]
        for order in by_order:
            sel = df[df["model.order"] == order] if orders else df
            out[f"map_{order}.png"] = _map(sw, sel, params, f"peak tip deflection, {order}")
        if orders and "hoc" in by_order:
            ref = df[df["model.order"] == "hoc"]
            for order in by_order:
                if order != "hoc":
                    out[f"departure_{order}.png"] = _departure(sw, df[df["model.order"] == order], ref, params,
                                                               order)
        return out
    return {}


def _response(sw, df, axis, order_axis) -> bytes:
    """Response against the parameter; a diverged point is marked on the top edge
    (its peak, taken where the run stopped, would swamp the scale)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.8), layout="constrained")
    orders = list(order_axis.values) if order_axis else [sw.base.order]
    ok_peaks = df.loc[df["status"] == "ok", "peak_tip_deflection"].to_numpy(float)
    top = 1.25 * float(np.nanmax(ok_peaks)) if ok_peaks.size else 1.0
    marked = False
    for order in orders:
        sel = df[df["model.order"] == order] if order_axis else df
        sel = sel.sort_values(axis.field)
        color, style = _ORDER_STYLE.get(order, ("tab:gray", "-"))
        ok = (sel["status"] == "ok").to_numpy()
        x, y = sel[axis.field].to_numpy(float), sel["peak_tip_deflection"].to_numpy(float)
        ax.plot(x[ok], y[ok], style, color=color, marker="o", ms=3, label=order)
        bad = (sel["status"] == "diverged").to_numpy()
        if bad.any():
            ax.plot(x[bad], np.full(bad.sum(), 0.97 * top), "x", color=color, ms=8, mew=2, clip_on=False,
                    label=f"{order} diverged")
            marked = True
    first = _first_frequency(sw, axis)
    if first is not None:
        ax.axvline(first, color="tab:green", lw=1.2, ls="-.",
                   label=f"first natural frequency at rest, {first:.3g} rad/s")
    ax.set(xlabel=field_label(axis.field), ylabel="peak tip deflection [m]", title=f"{sw.name}: response",
           ylim=(0, top))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if not marked:
        ax.text(0.99, 0.01, "no point diverged", transform=ax.transAxes, ha="right", va="bottom", fontsize=8)
    return _png(fig)


#: Fields that are a hub speed [rad/s]: a response against them is read against the body's first frequency.
SPIN_FIELDS = ("motion.Omega_s", "motion.Omega", "motion.Omega1")


def _first_frequency(sw, axis) -> float | None:
    """First natural frequency [rad/s] of the non-rotating body (linearized about
    rest), when the axis is a hub speed: where the zero-order model loses its stiffness."""
    if axis.field not in SPIN_FIELDS:
        return None
    import scipy.linalg as sl

    from .linear import linear_model
    b = sw.base
    lm = linear_model(b.body, b.hub, b.modes.Nx, b.modes.Ny, order="foac")
    return float(np.sqrt(sl.eigh(lm.stiffness(0.0), lm.M, eigvals_only=True)[0]))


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
            if S[i, j] not in ("ok", None):
                ax.add_patch(Rectangle((ex[j], ey[i]), ex[j + 1] - ex[j], ey[i + 1] - ey[i], fill=False,
                                       hatch="///", edgecolor="tab:red", lw=0, label=label if first else None))
                first = False
    return not first


def _map(sw, sel, params, title) -> bytes:
    plt = _plt()
    xs, ys, Z, S = _grid(sel, params, "peak_tip_deflection")
    fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
    Zm = np.where(S == "ok", Z, np.nan)
    m = ax.pcolormesh(_edges(xs), _edges(ys), Zm, cmap="viridis", shading="flat")
    fig.colorbar(m, ax=ax, label="peak tip deflection [m]")
    if _hatch(ax, xs, ys, S):
        ax.legend(loc="upper right", fontsize=8)
    ax.set(xlabel=field_label(params[0].field), ylabel=field_label(params[1].field), title=f"{sw.name}: {title}")
    return _png(fig)


def _departure(sw, sel, ref, params, order) -> bytes:
    import matplotlib.colors as mcolors
    plt = _plt()
    xs, ys, Z, S = _grid(sel, params, "peak_tip_deflection")
    _, _, Zr, Sr = _grid(ref, params, "peak_tip_deflection")
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(Z - Zr) / np.abs(Zr)
    ok = (S == "ok") & (Sr == "ok")
    rel = np.where(ok, rel, np.nan)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
    finite = rel[np.isfinite(rel) & (rel > 0)]
    lo = max(float(finite.min()), 1e-8) if finite.size else 1e-6
    hi = max(float(finite.max()), lo * 10) if finite.size else 1.0
    m = ax.pcolormesh(_edges(xs), _edges(ys), np.maximum(rel, lo), cmap="magma_r", shading="flat",
                      norm=mcolors.LogNorm(vmin=lo, vmax=hi))
    fig.colorbar(m, ax=ax, label=f"|peak({order}) - peak(hoc)| / peak(hoc)")
    handles = []
    if np.isfinite(rel).sum() >= 4 and xs.size > 1 and ys.size > 1 and np.nanmin(rel) < DEPARTURE < np.nanmax(rel):
        X, Y = np.meshgrid(xs, ys)
        cs = ax.contour(X, Y, rel, levels=[DEPARTURE], colors="w", linewidths=2)
        ax.clabel(cs, fmt={DEPARTURE: f"{DEPARTURE:.0%}"}, fontsize=8)
        from matplotlib.lines import Line2D
        handles.append(Line2D([], [], color="w", lw=2, label=f"{DEPARTURE:.0%} departure from hoc"))
    if _hatch(ax, xs, ys, S, label=f"{order} diverged"):
        from matplotlib.patches import Patch
        handles.append(Patch(fill=False, hatch="///", edgecolor="tab:red", label=f"{order} diverged"))
    if handles:
        ax.legend(handles=handles, loc="upper right", fontsize=8, facecolor="0.6")
    ax.set(xlabel=field_label(params[0].field), ylabel=field_label(params[1].field),
           title=f"{sw.name}: where {order} departs from hoc")
    return _png(fig)


# ---------------------------------------------------------------------------
# modal sweeps


def _modal_figures(sw, df) -> dict[str, bytes]:
    if len(sw.axes) != 1:
        return {}
    axis = sw.axes[0]
    if axis.field == "modal.Omega" and "nu_1_hz" in df.columns:
        return {"campbell.png": _campbell(sw, df)}
    if _numeric(axis) and (df["n_spins"] > 1).all():
        return {"veering_map.png": _veering_map(sw, df, axis)}
    return {}


def campbell_crossings(rpm: np.ndarray, hz: np.ndarray, n_max: int) -> list[tuple[int, int, float, float]]:
    """Where frequency locus k (Hz, against spin in rpm) meets the excitation line
    ``n P``: ``f = n rpm / 60``.  Returns ``[(n, k, rpm, Hz)]`` by linear
    interpolation between the swept spins."""
    out = []
    for n in range(1, n_max + 1):
        line = n * rpm / 60.0
        for k in range(hz.shape[1]):
            d = hz[:, k] - line
            for i in np.flatnonzero(d == 0.0):              # on a swept spin exactly
                out.append((n, k + 1, float(rpm[i]), float(hz[i, k])))
            for i in np.flatnonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0):
                s = d[i] / (d[i] - d[i + 1])
                r = rpm[i] + s * (rpm[i + 1] - rpm[i])
                out.append((n, k + 1, float(r), float(n * r / 60.0)))
    return out


def _campbell(sw, df) -> bytes:
    plt = _plt()
    df = df.sort_values("modal.Omega")
    rpm = df["modal.Omega"].to_numpy(float) * 60.0 / (2 * math.pi)
    cols = sorted((c for c in df.columns if c.startswith("nu_") and c.endswith("_hz")),
                  key=lambda c: int(c.split("_")[1]))
    hz = df[cols].to_numpy(float)
    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    for k in range(hz.shape[1]):
        ax.plot(rpm, hz[:, k], "-", lw=1.5, label=f"mode {k + 1}" if k < 8 else None)
    top = float(np.nanmax(hz)) * 1.05
    n_max = int(math.ceil(top / (rpm[-1] / 60.0))) if rpm[-1] > 0 else 0
    n_max = min(max(n_max, 1), 40)
    for n in range(1, n_max + 1):
        ax.plot(rpm, n * rpm / 60.0, color="0.6", lw=0.7, ls="--", zorder=0)
        r_end = min(rpm[-1], top * 60.0 / n)
        ax.text(r_end, n * r_end / 60.0, f"{n}P", fontsize=7, color="0.4", ha="left", va="bottom")
    xs = campbell_crossings(rpm, hz, n_max)
    if xs:
        ax.plot([x[2] for x in xs], [x[3] for x in xs], "o", mfc="none", mec="tab:red", ms=6,
                label=f"crossings with nP ({len(xs)})")
    ax.set(xlim=(rpm[0], rpm[-1]), ylim=(0, top), xlabel="spin [rpm]", ylabel="natural frequency [Hz]",
           title=f"{sw.name}: Campbell diagram")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    return _png(fig)


def _veering_map(sw, df, axis) -> bytes:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
    styles = {"mild": ("o", "tab:blue"), "abrupt": ("s", "tab:red"), "crossing": ("x", "k")}
    seen = set()
    for _, r in df.iterrows():
        for item in filter(None, str(r.get("event_list", "") or "").split("; ")):
            words = item.split()
            modes, kind, gamma = words[0], words[1], float(words[-1])
            key = "crossing" if "crossing" in words else kind
            marker, color = styles.get(key, ("^", "tab:gray"))
            ax.plot(r[axis.field], gamma, marker, color=color, ms=5, mfc="none" if key == "mild" else color,
                    label=None if key in seen else {"mild": "mild veering", "abrupt": "abrupt veering",
                                                    "crossing": "exact crossing (opposite symmetry)"}.get(key, key))
            ax.annotate(modes, (r[axis.field], gamma), fontsize=6, xytext=(3, 2), textcoords="offset points")
            seen.add(key)
    ax.set(xlabel=field_label(axis.field), ylabel="dimensionless spin gamma of the event",
           title=f"{sw.name}: veering map")
    ax.grid(alpha=0.3)
    if seen:
        ax.legend(fontsize=8)
    return _png(fig)
