"""Figures a journal can print: one style, column-width sizes, files that are
a function of their content (PNG, SVG or PDF).

Every figure of rotplate is drawn on a :class:`matplotlib.figure.Figure`
(pyplot and the global backend are not touched) inside :func:`style` and
written by :func:`figure_bytes`:

* sizes are those of a printed page: ``COLUMN`` (3.5 in, one column of a
  two-column journal) and ``PAGE`` (7.2 in, both columns); text is 7-8 pt at
  that size, so nothing has to be scaled down to fit;
* ``[output] format`` picks ``png`` (raster, ``[output] dpi``, default
  ``DEFAULT_DPI``), ``svg`` or ``pdf`` (vector, text as paths / embedded
  TrueType);
* the bytes depend only on what is drawn: no date or software version goes
  into the file (PNG ``Software``, SVG ``Date`` and ``Creator``, PDF ``CreationDate``,
  ``Creator`` and ``Producer``), and
  the SVG element ids come from a fixed salt, so the same result gives the
  same file.
"""
from __future__ import annotations

import contextlib
import io

__all__ = ["FORMATS", "DEFAULT_FORMAT", "DEFAULT_DPI", "MIN_DPI", "MAX_DPI", "COLUMN", "PAGE", "STYLE",
           "style", "new_figure", "figure_bytes"]

from ..scene.sections import DEFAULT_DPI, DEFAULT_FORMAT, FORMATS, MAX_DPI, MIN_DPI  # noqa: E402  (the [output] vocabulary)

#: Width of one column and of a full page of a two-column journal [in].
COLUMN = 3.5
PAGE = 7.2

STYLE = {
    "font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "legend.fontsize": 7,
    "xtick.labelsize": 7, "ytick.labelsize": 7, "figure.titlesize": 8,
    "lines.linewidth": 1.1, "lines.markersize": 4, "axes.linewidth": 0.6,
    "xtick.major.width": 0.6, "ytick.major.width": 0.6, "grid.linewidth": 0.5,
    "legend.frameon": False, "legend.handlelength": 2.2,
    "axes.grid": True, "grid.alpha": 0.3,
    "svg.hashsalt": "rotplate", "svg.fonttype": "path", "pdf.fonttype": 42,
    "savefig.bbox": None,
}

_METADATA = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None},
             "pdf": {"CreationDate": None, "Creator": None, "Producer": None}}


@contextlib.contextmanager
def style():
    """rcParams of the house style while a figure is drawn and written."""
    import matplotlib
    with matplotlib.rc_context(STYLE):
        yield


def new_figure(width: float = COLUMN, height: float = 2.6, nrows: int = 1, ncols: int = 1, **subplots):
    """``(figure, axes)`` of the given size in inches, constrained layout, on an Agg
    canvas (pyplot and the global backend are not touched); ``axes`` as from
    ``Figure.subplots``, or None with ``nrows = 0`` (the caller lays out its own
    axes).  Call inside :func:`style`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=True, **subplots) if nrows and ncols else None
    return fig, axes


def figure_bytes(fig, fmt: str = DEFAULT_FORMAT, dpi: int = DEFAULT_DPI) -> bytes:
    """The figure as ``fmt`` bytes, without dates or versions (see the module doc)."""
    if fmt not in FORMATS:
        raise ValueError(f"figure format must be one of {FORMATS}, not {fmt!r}")
    buf = io.BytesIO()
    with style():
        fig.savefig(buf, format=fmt, dpi=dpi, metadata=_METADATA[fmt])
    return buf.getvalue()
