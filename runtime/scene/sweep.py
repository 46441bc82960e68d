"""Sweep scenes: one base scene and axes over any of its validated fields.

A sweep file has ``kind = "sweep"``::

    [scene]
    name = "validity_map"
    kind = "sweep"

    [sweep]
    base = "torque60_hoc.toml"   # a scene file, relative to this file, or an inline [sweep.base] table
    mode = "grid"                # "grid" (Cartesian product of the axes) or "zip" (axes side by side)
    max_points = 1000            # refuse more points than this (the command line's --max-points raises it)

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

Every point is the base scene with the axes' values set (a scalar for a
list-valued field, such as ``modal.Omega``, means a one-element list) and is
validated like a scene file before any work starts.  A point's identity is a
hash of its validated scene (without the name and the output settings), so a
resumed sweep recognises the points it has already computed.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..plumbing.errors import NO_VALUE, SceneError, format_value
from .scene import Scene, apply_changes, scene_from_dict
from .fields import _Range, _Section, _type_name
from .reader import _NAME_RE, read_toml
from .sections import DEFAULT_DPI, DEFAULT_FORMAT, FORMATS, MAX_DPI, MIN_DPI

__all__ = ["SweepScene", "Axis", "Point", "load_sweep", "sweep_from_dict", "MAX_POINTS", "MODES"]

#: Points a sweep may have unless it (or --max-points) states more.
MAX_POINTS = 1000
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


@dataclass(frozen=True)
class SweepScene:
    """A validated sweep.

    name, description: the ``[scene]`` entries; ``base``: the studied scene as
    validated and ``base_dict`` as written; ``axes``: the swept fields and their
    values; ``mode``: ``"grid"`` (Cartesian product) or ``"zip"``; ``max_points``:
    the point limit; ``points``: every point (its index, changes, validated scene
    and id); ``out_dir``: the output folder; ``plots``, ``point_csv``,
    ``point_plots``: what is drawn and written; ``format``, ``dpi``: of the
    sweep's figures; ``source``: the file it came from; ``kind`` is ``"sweep"``.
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
    points: tuple[Point, ...] = field(compare=False)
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
    """12 hex digits identifying a point by its physics and numerics (its validated
    scene without the name, description and output settings)."""
    d = scene.to_dict()
    d.pop("output", None)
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
        The point limit instead of the file's ``sweep.max_points``.

    Returns
    -------
    SweepScene
        The validated sweep, every point's scene validated.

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
    limit = s.integer("max_points", "point limit max_points", 1, 10 ** 7, default=MAX_POINTS)
    if max_points is not None:
        limit = int(max_points)
    base_dict, base_source = _base(s, base_dir, source)
    if base_changes:
        base_source = f"{base_source} with --set {', '.join(f'{k}={format_value(v)}' for k, v in base_changes.items())}"
        base_dict = apply_changes(base_dict, base_changes, base_source)
    base = scene_from_dict(base_dict, source=base_source, check_output=False)
    axes = _axes(s, base)
    o = _Section("output", d, source)
    o.check_keys(_OUTPUT_KEYS)
    raw_dir = o.string("dir", default=None)
    out_dir = Path(raw_dir) if raw_dir is not None else Path("out") / name
    from ..io.outdir import path_problem
    why = path_problem(out_dir)
    if why:
        o.fail("dir", why, str(out_dir))
    points = _points(s, base, base_dict, axes, mode, limit, source)
    plots, point_csv, point_plots = (o.boolean("plots", default=True), o.boolean("point_csv", default=False),
                                     o.boolean("point_plots", default=False))
    fmt = o.choice("format", FORMATS, "figure format", default=DEFAULT_FORMAT)
    dpi = o.integer("dpi", "PNG resolution dpi [dots per inch]", MIN_DPI, MAX_DPI, default=DEFAULT_DPI)
    return SweepScene(name, head.string("description", default=""), base, base_dict, tuple(axes), mode, limit,
                      out_dir, plots, point_csv, point_plots, tuple(points), source, format=fmt, dpi=dpi)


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


def _axes(s: _Section, base: Scene) -> list[Axis]:
    raw = s.table.get("axis")
    if raw is None:
        s.fail("axis", "is missing: give at least one [[sweep.axis]] with field and values (or range)")
    if not isinstance(raw, list) or not raw or not all(isinstance(a, dict) for a in raw):
        s.fail("axis", "must be one or more [[sweep.axis]] tables", raw)
    axes, seen = [], set()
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
        values = _values(a) if given[0] == "values" else _range(a)
        axes.append(Axis(name, tuple(values)))
    return axes


def _values(a: _Section) -> list:
    v = a.table["values"]
    if not isinstance(v, list):
        a.fail("values", f"has the wrong type: expected a list [...], got {_type_name(v)}", v)
    if not v:
        a.fail("values", "is empty: an axis needs at least one value", v)
    return list(v)


def _range(a: _Section) -> list[float]:
    r = _Section.of_table(f"{a.name}.range", a.table["range"] if isinstance(a.table["range"], dict) else {},
                          a.source)
    if not isinstance(a.table["range"], dict):
        a.fail("range", "must be a table {start = ..., stop = ..., num = ...}", a.table["range"])
    r.check_keys(_RANGE_KEYS)
    log = r.boolean("log", default=False)
    allowed = _Range(0.0, lo_open=True) if log else _Range()
    start = r.number("start", "range start" + (" (log: > 0)" if log else ""), allowed)
    stop = r.number("stop", "range stop" + (" (log: > 0)" if log else ""), allowed)
    num = r.integer("num", "number of values num", 1, 10 ** 6)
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


def _points(s: _Section, base: Scene, base_dict: dict, axes: list[Axis], mode: str, limit: int,
            source: str) -> list[Point]:
    # each value alone first, so that a bad one is named by its axis
    for i, ax in enumerate(axes):
        for k, v in enumerate(ax.values):
            try:
                scene_from_dict(apply_changes(base_dict, {ax.field: _as_field_value(base_dict, ax.field, v)}),
                                source=source, check_output=False)
            except SceneError as e:
                raise SceneError(f"is rejected by {ax.field}: {_inner(e)}", field=f"sweep.axis[{i}].values[{k}]",
                                 source=source, value=v) from None
    if mode == "zip":
        n = {len(a.values) for a in axes}
        if len(n) > 1:
            s.fail("mode", f"is \"zip\" but the axes have {', '.join(str(len(a.values)) for a in axes)} values: "
                   "zipped axes need equal lengths (or use mode = \"grid\")", mode)
        combos = list(zip(*(a.values for a in axes)))
    else:
        count = math.prod(len(a.values) for a in axes)
        if count > limit:
            s.fail("axis", f"makes {count} points, more than the limit of {limit}: raise sweep.max_points "
                   "(or give --max-points) if you mean it")
        combos = list(itertools.product(*(a.values for a in axes)))
    if len(combos) > limit:
        s.fail("axis", f"makes {len(combos)} points, more than the limit of {limit}: raise sweep.max_points "
               "(or give --max-points) if you mean it")
    points, ids = [], {}
    for index, combo in enumerate(combos):
        changes = {a.field: _as_field_value(base_dict, a.field, v) for a, v in zip(axes, combo)}
        try:
            scene = scene_from_dict(apply_changes(base_dict, changes), source=source, check_output=False)
        except SceneError as e:
            where = ", ".join(f"{k} = {format_value(v)}" for k, v in changes.items())
            raise SceneError(f"(point {index}: {where}) is rejected: {_inner(e)}", field="sweep.axis",
                             source=source) from None
        pid = point_id(scene)
        if pid in ids:
            where = ", ".join(f"{k} = {format_value(v)}" for k, v in changes.items())
            s.fail("axis", f"gives the same scene twice (points {ids[pid]} and {index}, {where}): every point "
                   "must differ")
        ids[pid] = index
        points.append(Point(index, changes, scene, pid))
    return points


def _inner(e: SceneError) -> str:
    """A SceneError's text without its source (the sweep names its own)."""
    text = str(e)
    return text[len(e.source) + 2:] if text.startswith(e.source + ": ") else text
