"""Sweep scenes: one base scene and axes over any of its validated fields.

A sweep file has ``kind = "sweep"``::

    [scene]
    name = "validity_map"
    kind = "sweep"

    [sweep]
    base = "torque60_hoc.toml"   # a scene file, relative to this file, or an inline [sweep.base] table
    mode = "grid"                # "grid" (Cartesian product of the axes) or "zip" (axes side by side)
    max_points = 1000            # refuse more points than this (at most POINTS_CEILING; --max-points)

    [[sweep.axis]]
    field = "motion.tau0"
    values = [5, 10, 20, 40, 60]

    [[sweep.axis]]
    field = "hub.J_oh"
    range = { start = 0.0, stop = 0.5, num = 6 }    # evenly spaced; log = true for a geometric range

    [output]
    dir = "out/validity_map"     # default out/<name>
    plots = true                 # the sweep's pictures
    point_csv = false            # trajectory.csv in each point's folder
    point_plots = false          # tip.png etc. in each point's folder
    format = "png"               # the sweep's figures: png, svg or pdf
    dpi = 300                    # PNG resolution

What is checked when the sweep is loaded, before any work: the sections and
keys, the base scene, the point count (from the axes' lengths alone, before
any value is made or validated) against the limit, and every value of every
axis alone (the base with that one value set), so that a value a field
rejects is named by its axis.  The points themselves (a scalar for a
list-valued field, such as ``modal.Omega``, means a one-element list) are
built and validated one at a time when they are asked for
(:class:`Points`): a sweep of ten million points costs no memory until its
points are run.  A point's identity is a hash of its validated scene without
the name and the output folder, the files it writes included (its
``output.csv`` and ``output.plots`` are the sweep's ``point_csv`` and
``point_plots``), so a resumed sweep reuses exactly the points whose results
it would write again.
"""
from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..plumbing.errors import NO_VALUE, SceneError, format_value
from .scene import Scene, apply_changes, scene_from_dict
from .fields import _Range, _Section, _type_name
from .reader import _NAME_RE, read_toml
from .sections import DEFAULT_DPI, DEFAULT_FORMAT, FORMATS, MAX_DPI, MIN_DPI

__all__ = ["SweepScene", "Axis", "Point", "Points", "load_sweep", "sweep_from_dict", "point_id", "MAX_POINTS",
           "POINTS_CEILING", "MODES"]

#: Points a sweep may have unless it (or --max-points) states more.
MAX_POINTS = 1000
#: The most points any sweep may state (sweep.max_points, --max-points).
POINTS_CEILING = 10 ** 7
#: Values a ``range`` axis may have.
MAX_RANGE_VALUES = 10 ** 6
MODES = ("grid", "zip")
_SECTIONS = ("scene", "sweep", "output")
_SWEEP_KEYS = ("base", "mode", "max_points", "axis")
_AXIS_KEYS = ("field", "values", "range")
_RANGE_KEYS = ("start", "stop", "num", "log")
_OUTPUT_KEYS = ("dir", "plots", "point_csv", "point_plots", "format", "dpi")


@dataclass(frozen=True)
class Axis:
    """One swept field and its values (in order)."""

    field: str
    values: tuple

    @property
    def section(self) -> str:
        return self.field.split(".")[0]


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its index, the axis values, the validated scene, its id."""

    index: int
    changes: dict
    scene: Scene
    id: str


class Points(Sequence):
    """The points of a sweep in order, each built and validated when asked for.

    ``len(points)`` is known from the axes alone; ``points[i]`` validates point
    ``i`` (about 0.2 ms) and raises :class:`SceneError` naming the point when
    its values are rejected together (a slice gives a list of points);
    ``points.changes(i)`` gives its axis
    values without validating.  Grid points are numbered like
    ``itertools.product`` of the axes (the last axis varies fastest).

    Parameters
    ----------
    point_base : dict
        The base scene as written, with the point output settings applied.
    axes : tuple of Axis
        The swept fields and their values.
    mode : str
        ``"grid"`` or ``"zip"`` (the axes then have equal lengths).
    source : str
        Named in error messages.
    """

    def __init__(self, point_base: dict, axes: tuple[Axis, ...], mode: str, source: str):
        self._base, self._axes, self._mode, self._source = point_base, axes, mode, source
        self._len = len(axes[0].values) if mode == "zip" else math.prod(len(a.values) for a in axes)

    def __len__(self) -> int:
        return self._len

    def _index(self, index: int) -> int:
        if not isinstance(index, int):
            raise TypeError(f"sweep points are indexed by an integer, not {type(index).__name__}")
        i = index + self._len if index < 0 else index
        if not 0 <= i < self._len:
            raise IndexError(f"point {index} of a sweep of {self._len} points")
        return i

    def changes(self, index: int) -> dict:
        """``{field: value}`` of point ``index`` (not validated)."""
        i = self._index(index)
        if self._mode == "zip":
            picks = [a.values[i] for a in self._axes]
        else:
            picks = []
            for a in reversed(self._axes):
                i, k = divmod(i, len(a.values))
                picks.append(a.values[k])
            picks.reverse()
        return {a.field: _as_field_value(self._base, a.field, v) for a, v in zip(self._axes, picks)}

    def __getitem__(self, index: int | slice) -> Point | list[Point]:
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(self._len))]
        i = self._index(index)
        changes = self.changes(i)
        try:
            scene = scene_from_dict(apply_changes(self._base, changes), source=self._source, check_output=False)
        except SceneError as e:
            where = ", ".join(f"{k} = {format_value(v)}" for k, v in changes.items())
            raise SceneError(f"(point {i}: {where}) is rejected: {_inner(e)}", field="sweep.axis",
                             source=self._source) from None
        return Point(i, changes, scene, point_id(scene))


@dataclass(frozen=True)
class SweepScene:
    """A validated sweep.

    name, description: the ``[scene]`` entries; ``base``: the studied scene as
    validated and ``base_dict`` as written; ``axes``: the swept fields and their
    values; ``mode``: ``"grid"`` (Cartesian product) or ``"zip"``; ``max_points``:
    the point limit; ``points``: every point, built and validated when asked
    for (:class:`Points`); ``out_dir``: the output folder; ``plots``,
    ``point_csv``, ``point_plots``: what is drawn and written; ``format``,
    ``dpi``: of the sweep's figures; ``source``: the file it came from; ``kind``
    is ``"sweep"``.
    """

    name: str
    description: str
    base: Scene
    base_dict: dict
    axes: tuple[Axis, ...]
    mode: str
    max_points: int
    out_dir: Path
    plots: bool
    point_csv: bool
    point_plots: bool
    points: Points = field(compare=False)
    source: str = field(default="<dict>", compare=False)
    kind: str = "sweep"
    #: the sweep's figures: format (png, svg, pdf) and PNG resolution [dpi], as a scene's [output]
    format: str = DEFAULT_FORMAT
    dpi: int = DEFAULT_DPI

    @property
    def shape(self) -> tuple[int, ...]:
        """Points per axis (grid) or the common length (zip)."""
        if self.mode == "zip":
            return (len(self.axes[0].values),)
        return tuple(len(a.values) for a in self.axes)

    def to_dict(self) -> dict:
        """A self-contained sweep file (the base scene inline) that loads back to an equal sweep."""
        sweep = {"mode": self.mode, "max_points": self.max_points, "base": self.base_dict,
                 "axis": [{"field": a.field, "values": list(a.values)} for a in self.axes]}
        return {"scene": {"name": self.name, "kind": "sweep", "description": self.description},
                "sweep": sweep,
                "output": {"dir": str(self.out_dir), "plots": self.plots, "point_csv": self.point_csv,
                           "point_plots": self.point_plots,
                           **({"format": self.format} if self.format != DEFAULT_FORMAT else {}),
                           **({"dpi": self.dpi} if self.dpi != DEFAULT_DPI else {})}}

    def to_toml(self, header: str = "") -> str:
        import tomli_w
        return "".join(f"# {line}\n" for line in header.splitlines()) + tomli_w.dumps(self.to_dict())


def point_id(scene: Scene) -> str:
    """12 hex digits identifying a point by what decides its result folder: its
    validated scene without the name, the description and the output folder
    (the physics, the numerics and which files the point writes)."""
    d = scene.to_dict()
    d["output"].pop("dir", None)
    d["scene"] = {"kind": d["scene"]["kind"]}
    text = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def load_sweep(path, changes: dict | None = None, max_points: int | None = None) -> SweepScene:
    """Read and validate a sweep file (``kind = "sweep"``; see the module docstring).

    Parameters
    ----------
    path : str or path-like
        The sweep file; a base scene file it names is relative to it.
    changes : dict, optional
        Dotted fields (the command line's ``--set``): of the sweep's own sections
        (``sweep.mode``, ``output.dir``) or, for any other section, of the base scene.
    max_points : int, optional
        The point limit instead of the file's ``sweep.max_points``
        (1 to :data:`POINTS_CEILING`).

    Returns
    -------
    SweepScene
        The validated sweep (its points are validated one by one when asked for).

    Raises
    ------
    SceneError
        One line naming the field (a bad value of an axis is named by its axis).
    """
    source = str(path)
    data = read_toml(Path(path), source)
    return sweep_from_dict(data, source=source, base_dir=Path(path).parent, default_name=Path(path).stem,
                           changes=changes, max_points=max_points)


def sweep_from_dict(d: dict, source: str = "<dict>", base_dir: Path | None = None,
                    default_name: str = "sweep", changes: dict | None = None,
                    max_points: int | None = None) -> SweepScene:
    """Validate a parsed sweep mapping; see :func:`load_sweep`."""
    changes = dict(changes or {})
    own = {k: v for k, v in changes.items() if str(k).split(".")[0] in _SECTIONS}
    base_changes = {k: v for k, v in changes.items() if k not in own}
    if own:
        source = f"{source} with --set {', '.join(f'{k}={format_value(v)}' for k, v in own.items())}"
        d = apply_changes(d, own, source)
    if not isinstance(d, dict):
        raise SceneError(f"a sweep must be a table of sections, got {_type_name(d)}", source=source)
    for key in d:
        if key not in _SECTIONS:
            raise SceneError("is not a section of a sweep scene (a sweep has [scene], [sweep] and "
                             "[output]; the studied scene is [sweep] base)", field=str(key), source=source)
    head = _Section("scene", d, source)
    head.check_keys(("name", "kind", "description"))
    name = head.string("name", default=default_name)
    if not _NAME_RE.match(name):
        head.fail("name", "is not a valid scene name: it must start with a letter or digit and contain "
                  "only letters, digits and _ . + -", name)
    if head.table.get("kind") != "sweep":
        head.fail("kind", 'must be "sweep" in a sweep scene', head.table.get("kind", NO_VALUE))
    s = _Section("sweep", d, source)
    if not s.present:
        s.fail_missing_section('a sweep needs base = "scene.toml" and at least one [[sweep.axis]]')
    s.check_keys(_SWEEP_KEYS)
    mode = s.choice("mode", MODES, "sweep mode", default="grid")
    limit = s.integer("max_points", "point limit max_points", 1, POINTS_CEILING, default=MAX_POINTS)
    if max_points is not None:
        if isinstance(max_points, bool) or not isinstance(max_points, int) or not 1 <= max_points <= POINTS_CEILING:
            raise SceneError(f"is out of range: the point limit must be an integer from 1 to {POINTS_CEILING}",
                             field="max_points", source=f"{source} (max_points given)", value=max_points)
        limit = max_points
    specs = _axis_specs(s)
    _check_count(s, specs, mode, limit)
    o = _Section("output", d, source)
    o.check_keys(_OUTPUT_KEYS)
    raw_dir = o.string("dir", default=None)
    out_dir = Path(raw_dir) if raw_dir is not None else Path("out") / name
    from ..io.outdir import path_problem
    why = path_problem(out_dir)
    if why:
        o.fail("dir", why, str(out_dir))
    plots, point_csv, point_plots = (o.boolean("plots", default=True), o.boolean("point_csv", default=False),
                                     o.boolean("point_plots", default=False))
    fmt = o.choice("format", FORMATS, "figure format", default=DEFAULT_FORMAT)
    dpi = o.integer("dpi", "PNG resolution dpi [dots per inch]", MIN_DPI, MAX_DPI, default=DEFAULT_DPI)
    base_dict, base_source = _base(s, base_dir, source)
    if base_changes:
        base_source = f"{base_source} with --set {', '.join(f'{k}={format_value(v)}' for k, v in base_changes.items())}"
        base_dict = apply_changes(base_dict, base_changes, base_source)
    base = scene_from_dict(base_dict, source=base_source, check_output=False)
    point_base = apply_changes(base_dict, {"output.csv": point_csv or base.kind != "time",
                                           "output.plots": point_plots})
    axes = tuple(Axis(name, tuple(values)) for name, values in ((a.table["field"], _axis_values(a))
                                                               for a, _ in specs))
    _check_values(s, point_base, axes, mode, source)
    return SweepScene(name, head.string("description", default=""), base, base_dict, axes, mode, limit,
                      out_dir, plots, point_csv, point_plots, Points(point_base, axes, mode, source), source,
                      format=fmt, dpi=dpi)


def _base(s: _Section, base_dir: Path | None, source: str) -> tuple[dict, str]:
    """The base scene as written: a file (relative to the sweep file) or an inline table."""
    if "base" not in s.table:
        s.fail("base", 'is missing: give the studied scene, base = "scene.toml" or an inline [sweep.base]')
    raw = s.table["base"]
    if isinstance(raw, dict):
        if raw.get("scene", {}).get("kind") == "sweep":
            s.fail("base", "is a sweep: the base must be a time or modal scene", "sweep")
        return raw, f"{source} [sweep.base]"
    if not isinstance(raw, str) or not raw.strip():
        s.fail("base", f"has the wrong type: expected a scene file name or a table, got {_type_name(raw)}", raw)
    path = Path(raw)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    d = read_toml(path, str(path))
    if isinstance(d.get("scene"), dict) and d["scene"].get("kind") == "sweep":
        s.fail("base", "is a sweep: the base must be a time or modal scene", raw)
    return d, str(path)


def _axis_specs(s: _Section) -> list[tuple[_Section, int]]:
    """Every ``[[sweep.axis]]`` checked for its form, with its number of values (no value made yet)."""
    raw = s.table.get("axis")
    if raw is None:
        s.fail("axis", "is missing: give at least one [[sweep.axis]] with field and values (or range)")
    if not isinstance(raw, list) or not raw or not all(isinstance(a, dict) for a in raw):
        s.fail("axis", "must be one or more [[sweep.axis]] tables", raw)
    specs, seen = [], set()
    for i, table in enumerate(raw):
        a = _Section.of_table(f"sweep.axis[{i}]", table, s.source)
        a.check_keys(_AXIS_KEYS)
        name = a.string("field")
        parts = name.split(".")
        if len(parts) != 2 or not all(parts):
            a.fail("field", "is not a field: write it as section.key, e.g. motion.tau0", name)
        if name in seen:
            a.fail("field", "is swept by two axes; sweep each field once", name)
        seen.add(name)
        given = [k for k in ("values", "range") if k in a.table]
        if len(given) != 1:
            a.fail("values", "and range: give exactly one of values = [...] or range = {start, stop, num}"
                   if given else "is missing: give values = [...] or range = {start, stop, num}")
        specs.append((a, _values_count(a) if given[0] == "values" else _range_count(a)))
    return specs


def _check_count(s: _Section, specs: list[tuple[_Section, int]], mode: str, limit: int) -> None:
    """The point count, from the axes' lengths alone, within ``limit``."""
    lengths = [n for _, n in specs]
    if mode == "zip" and len(set(lengths)) > 1:
        s.fail("mode", f"is \"zip\" but the axes have {', '.join(str(n) for n in lengths)} values: "
               "zipped axes need equal lengths (or use mode = \"grid\")", mode)
    count = lengths[0] if mode == "zip" else math.prod(lengths)
    if count > limit:
        raise_to = ("raise sweep.max_points (or give --max-points) if you mean it" if limit < POINTS_CEILING
                    else f"{POINTS_CEILING} is the most any sweep may have")
        s.fail("axis", f"makes {count} points, more than the limit of {limit}: {raise_to}")


def _values_count(a: _Section) -> int:
    v = a.table["values"]
    if not isinstance(v, list):
        a.fail("values", f"has the wrong type: expected a list [...], got {_type_name(v)}", v)
    if not v:
        a.fail("values", "is empty: an axis needs at least one value", v)
    return len(v)


def _range_section(a: _Section) -> _Section:
    if not isinstance(a.table["range"], dict):
        a.fail("range", "must be a table {start = ..., stop = ..., num = ...}", a.table["range"])
    r = _Section.of_table(f"{a.name}.range", a.table["range"], a.source)
    r.check_keys(_RANGE_KEYS)
    return r


def _range_count(a: _Section) -> int:
    return _range_section(a).integer("num", "number of values num", 1, MAX_RANGE_VALUES)


def _axis_values(a: _Section) -> list:
    """The values of an axis whose form :func:`_axis_specs` checked."""
    if "values" in a.table:
        return list(a.table["values"])
    r = _range_section(a)
    log = r.boolean("log", default=False)
    allowed = _Range(0.0, lo_open=True) if log else _Range()
    start = r.number("start", "range start" + (" (log: > 0)" if log else ""), allowed)
    stop = r.number("stop", "range stop" + (" (log: > 0)" if log else ""), allowed)
    num = r.integer("num", "number of values num", 1, MAX_RANGE_VALUES)
    if num == 1:
        return [start]
    if log:
        f = math.log(stop / start)
        return [start * math.exp(f * k / (num - 1)) for k in range(num - 1)] + [stop]
    return [start + (stop - start) * k / (num - 1) for k in range(num - 1)] + [stop]


def _as_field_value(base_dict: dict, name: str, value):
    """A scalar given for a list-valued field (e.g. modal.Omega) is a one-element list."""
    section, key = name.split(".")
    current = base_dict.get(section, {}).get(key) if isinstance(base_dict.get(section), dict) else None
    if isinstance(current, list) and not isinstance(value, list):
        return [value]
    return value


def _check_values(s: _Section, point_base: dict, axes: tuple[Axis, ...], mode: str, source: str) -> None:
    """Every value of every axis alone (named by its axis when rejected), and no two points the
    same scene: a grid axis holds no two values that give one scene, zipped points no two equal tuples."""
    ids = []
    for i, ax in enumerate(axes):
        seen: dict[str, int] = {}
        for k, v in enumerate(ax.values):
            try:
                scene = scene_from_dict(apply_changes(point_base, {ax.field: _as_field_value(point_base, ax.field, v)}),
                                        source=source, check_output=False)
            except SceneError as e:
                raise SceneError(f"is rejected by {ax.field}: {_inner(e)}", field=f"sweep.axis[{i}].values[{k}]",
                                 source=source, value=v) from None
            pid = point_id(scene)
            if mode == "grid" and pid in seen:
                s.fail("axis", f"gives the same scene twice ({ax.field} values {seen[pid]} and {k}, "
                       f"{format_value(v)}): every point must differ")
            seen.setdefault(pid, k)
            ids.append(pid)
    if mode == "zip":
        n = len(axes[0].values)
        first: dict[tuple, int] = {}
        for index, key in enumerate(zip(*(ids[j * n:(j + 1) * n] for j in range(len(axes))))):
            if key in first:
                s.fail("axis", f"gives the same scene twice (points {first[key]} and {index}): every point "
                       "must differ")
            first[key] = index


def _inner(e: SceneError) -> str:
    """A SceneError's text without its source (the sweep names its own)."""
    text = str(e)
    return text[len(e.source) + 2:] if text.startswith(e.source + ": ") else text
