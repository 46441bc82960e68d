"""Progress bars (tqdm) that a terminal or a notebook sees: logs and CI output stay clean.

Where the bar goes (:func:`bar_kind`):

* in a Jupyter kernel (an IPython kernel whose shell is ``ZMQInteractiveShell``):
  the notebook widget (``tqdm.auto``) when ``ipywidgets`` can be imported,
  else the text bar on stderr, shown (the kernel's stderr is no terminal, but
  the notebook draws it);
* anywhere else: the text bar on stderr when stderr is a terminal, none when
  it is a file or a pipe (a log, CI, ``2> file``).
"""
from __future__ import annotations

import importlib.util
import sys

__all__ = ["progress_bar", "bar_kind", "in_notebook"]


class _Null:
    def update(self, *_):
        pass

    def close(self):
        pass


def in_notebook() -> bool:
    """Whether this process is a Jupyter kernel (``ipykernel`` loaded and the IPython
    shell a ``ZMQInteractiveShell``): a plain ``ipython`` terminal is not."""
    if "ipykernel" not in sys.modules:
        return False
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def _have_widgets() -> bool:
    return importlib.util.find_spec("ipywidgets") is not None


def bar_kind() -> str:
    """Which bar a progress bar is: ``"widget"`` (a Jupyter kernel with ipywidgets),
    ``"notebook-text"`` (a Jupyter kernel without: the text bar, always shown) or
    ``"terminal"`` (the text bar, shown only when stderr is a terminal)."""
    if in_notebook():
        return "widget" if _have_widgets() else "notebook-text"
    return "terminal"


def progress_bar(total: float, enabled: bool, unit: str, fmt: str | None = None, delay: float = 3.0):
    """A tqdm bar over ``total`` (shown after ``delay`` seconds, on a terminal or in a
    notebook only, :func:`bar_kind`), or an object with the same ``update``/``close``
    that shows nothing."""
    if not enabled:
        return _Null()
    kind = bar_kind()
    try:
        if kind == "widget":
            from tqdm.auto import tqdm
        else:
            from tqdm import tqdm
    except ImportError:
        return _Null()
    kw = {"bar_format": fmt} if fmt else {}
    # None: tqdm shows the bar only when its file (stderr) is a terminal
    disable = None if kind == "terminal" else False
    return tqdm(total=total, unit=unit, delay=delay, leave=False, disable=disable, file=sys.stderr, **kw)
