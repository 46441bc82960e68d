"""Exception types of the runtime.

``SceneError``       a scene file or dict is invalid (raised at load time).
``KernelBuildError`` the generated C kernels could not be compiled or loaded.

A ``SceneError`` always renders as ONE line that names the file, the dotted
field, the offending value and what would be accepted, e.g.::

    scenes/x.toml: plate.mu = 0.7 is out of range: Poisson ratio must be in (-1, 0.5)
"""
from __future__ import annotations

import math


class _NoValue:
    """Type of ``NO_VALUE``; a singleton that survives pickling."""

    _instance = None

    def __new__(cls):
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __reduce__(self):
        return (_NoValue, ())

    def __repr__(self) -> str:
        return "NO_VALUE"


#: Sentinel: the error concerns no particular value (missing key, bad file).
NO_VALUE = _NoValue()

_MAX_VALUE_CHARS = 60


def format_value(value, depth: int = 0) -> str:
    """A short, single-line, TOML-like rendering of a scene value (deeply nested
    lists and tables are abbreviated, never recursed into without bound)."""
    if depth > 4 and isinstance(value, (list, tuple, dict)):
        return "[...]" if isinstance(value, (list, tuple)) else "{...}"
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, float):
        text = "nan" if math.isnan(value) else ("inf" if value == math.inf else
                                                 "-inf" if value == -math.inf else repr(value))
    elif isinstance(value, str):
        text = '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(format_value(v, depth + 1) for v in value[:8]) + \
            (", ..." if len(value) > 8 else "") + "]"
    elif isinstance(value, dict):
        items = list(value.items())
        text = "{" + ", ".join(f"{k} = {format_value(v, depth + 1)}" for k, v in items[:8]) + \
            (", ..." if len(items) > 8 else "") + "}"
    elif isinstance(value, int) and abs(value) >= 10 ** 30:
        text = f"<an integer of {len(str(abs(value)))} digits>"
    else:
        text = str(value)
    text = " ".join(text.split())  # never more than one line
    if len(text) > _MAX_VALUE_CHARS:
        text = text[:_MAX_VALUE_CHARS - 3] + "..."
    return text


class SceneError(ValueError):
    """An invalid scene.

    Parameters
    ----------
    message : str
        What is wrong and what is accepted; the text that follows
        ``field = value`` in ``str(err)``.
    field : str or None
        Dotted path of the offending entry (``"plate.mu"``, ``"motion.t[3]"``),
        or ``None`` when the error concerns the file as a whole (missing,
        unreadable, malformed TOML).
    source : str
        The scene file path, or ``"<dict>"`` for in-memory scenes.
    value : object
        The offending value, or ``NO_VALUE``.
    line, column : int or None
        Position of a TOML syntax error (1-based), else ``None``.
    """

    def __init__(self, message: str, field: str | None = None, source: str = "<dict>",
                 value=NO_VALUE, line: int | None = None, column: int | None = None):
        self.message = " ".join(str(message).split())
        self.field = field
        self.source = str(source)
        self.value = value
        self.line = line
        self.column = column
        super().__init__(str(self))

    def __str__(self) -> str:
        head = self.source
        if self.line is not None:
            head += f": line {self.line}, column {self.column}"
        if self.field is None:
            return f"{head}: {self.message}"
        if self.value is NO_VALUE:
            return f"{head}: {self.field} {self.message}"
        return f"{head}: {self.field} = {format_value(self.value)} {self.message}"

    def __reduce__(self):  # keep pickling (multiprocessing) working
        return (_rebuild_scene_error,
                (self.message, self.field, self.source, self.value, self.line, self.column))


def _rebuild_scene_error(message, field, source, value, line, column):
    return SceneError(message, field, source, value, line, column)


class KernelBuildError(RuntimeError):
    """The generated C kernels could not be built or loaded."""


class UsageError(ValueError):
    """A command-line option or output location that cannot work, found before
    any work is done (one line; the command exits with status 2)."""
