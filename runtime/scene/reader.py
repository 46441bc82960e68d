"""Validation of scene files: a parsed TOML mapping -> the checked parts of a Scene.

Every problem is a :class:`runtime.plumbing.errors.SceneError` whose ``str()`` is one
line naming the file, the dotted field, the value and what is accepted.  Only
the first problem is reported; the order of the checks is described in
:mod:`runtime.scene.scene`.
"""
from __future__ import annotations

import errno
import os
import re
import stat
from dataclasses import replace
from pathlib import Path

try:
    import tomllib  # novermin  (the standard library from 3.11; tomli below it)
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from derive.effects import EFFECTS, ORDERS, OWN_STRUCTURE, effects_of_order

from ..io.outdir import path_problem
from ..model.configuration import PRESTRESSES, Configuration
from ..model.equations import equations
from ..model.parts import Beam, Hub, Plate, unit_plate
from ..plumbing.errors import SceneError
from . import extensions as XT
from .fields import _FINITE, _NON_NEGATIVE, _POISSON, _POSITIVE, _Range, _Section, _suggest, _type_name
from .sections import (BEAM_TEXT, _KIND_SECTIONS, _MOTION_COMMON, _NAME_RE, PARAMETER_TEXT, PLATE_TEXT,
                       _SECTION_KEYS, DEFAULT_DPI, DEFAULT_FORMAT, DEFAULT_MAX_STEPS, FORMATS, KINDS, MAX_GAMMA, MAX_MAX_STEPS, MAX_MODES, MAX_N_OUT,
                       MAX_DPI, METHODS, MIN_DPI, MIN_STEP_REL, MOTION_PARAMETERS, MOTION_TABLES, MOTION_TYPES, PRESCRIBED_MOTIONS,
                       TRACKS, Integrator, Modal, Modes, Motion, Output, TimeGrid)

__all__ = ["read_toml", "read_scene", "body_effects", "default_effects", "MAX_SCENE_BYTES"]


#: Largest scene file read [bytes].  A scene rotplate writes back for the largest sweep it
#: accepts (10^5 spins, one per line) is about 2.3 MiB; anything larger is not a scene.
MAX_SCENE_BYTES = 8 * 2 ** 20


def read_toml(path: Path, source: str) -> dict:
    """Parsed TOML document of ``path``; file-level problems as SceneError."""
    text = _scene_text(_scene_bytes(path, source), source)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise _toml_error(e, source) from None
    except RecursionError:
        raise SceneError("invalid TOML: arrays or tables are nested too deeply", source=source) from None
    except ValueError as e:        # e.g. an integer beyond Python's digit limit
        raise SceneError(f"invalid TOML: {' '.join(str(e).split())}", source=source) from None


def _scene_bytes(path: Path, source: str) -> bytes:
    """The content of a scene file, at most MAX_SCENE_BYTES: a regular file is
    refused by its size before it is read; anything else that can be read (a
    pipe, a device) is read up to the limit."""
    try:
        st = path.stat()
    except FileNotFoundError:
        raise SceneError(_missing_file(path), source=source) from None
    except (OSError, ValueError) as e:          # ValueError: a NUL byte in the path
        raise SceneError(_unreadable(e), source=source) from None
    if stat.S_ISDIR(st.st_mode):
        raise SceneError("is a directory, not a scene file (scene files are *.toml)", source=source)
    if stat.S_ISREG(st.st_mode) and st.st_size > MAX_SCENE_BYTES:
        raise SceneError(f"is too large for a scene file: {st.st_size / 2 ** 20:,.1f} MiB, more than the "
                         f"{MAX_SCENE_BYTES // 2 ** 20} MiB a scene file may have", source=source)
    try:
        if stat.S_ISREG(st.st_mode):
            raw = path.read_bytes()
        else:
            with path.open("rb") as f:
                raw = f.read(MAX_SCENE_BYTES + 1)
    except (OSError, ValueError) as e:
        raise SceneError(_unreadable(e), source=source) from None
    if len(raw) > MAX_SCENE_BYTES:
        raise SceneError(f"is not a scene file: it is {_file_kind(st.st_mode)} that gives more than the "
                         f"{MAX_SCENE_BYTES // 2 ** 20} MiB a scene file may have", source=source)
    return raw


def _scene_text(raw: bytes, source: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SceneError(f"is not UTF-8 text (bad byte at offset {e.start})", source=source) from None


def _missing_file(path: Path) -> str:
    """Why a path that does not resolve to a file is not there: a dangling link, or no file."""
    if path.is_symlink():
        try:
            target = os.readlink(path)
        except OSError:
            target = "?"
        return f"is a symbolic link to '{target}', which does not exist"
    return "no such scene file" + _file_suggestion(path)


def _unreadable(e: Exception) -> str:
    """The message of an error opening or reading a scene path."""
    if getattr(e, "errno", None) == errno.ELOOP:
        return "is a symbolic link that leads back to itself (a loop of links): point it at a scene file"
    return f"cannot be read: {getattr(e, 'strerror', None) or e}"


def _file_kind(mode: int) -> str:
    kinds = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a pipe"),
             (stat.S_ISSOCK, "a socket"))
    return next((name for test, name in kinds if test(mode)), "a file")


def _file_suggestion(path: Path) -> str:
    """'; did you mean ...?' for a close sibling scene file (another one), else ''."""
    try:
        siblings = {p.stem: p.name for p in path.parent.iterdir() if p.suffix == ".toml" and p.name != path.name}
    except OSError:
        return ""
    import difflib  # only to suggest a name for a misspelt one
    close = difflib.get_close_matches(path.stem, list(siblings), n=1, cutoff=0.75)
    return f"; did you mean '{path.parent / siblings[close[0]]}'?" if close else ""


def _toml_error(e: Exception, source: str) -> SceneError:
    """SceneError with line and column from a tomllib.TOMLDecodeError."""
    msg = getattr(e, "msg", None) or str(e)
    line, col = getattr(e, "lineno", None), getattr(e, "colno", None)
    match = re.search(r"\s*\(at line (\d+), column (\d+)\)\s*$", msg)
    if match:
        line, col = int(match.group(1)), int(match.group(2))
        msg = msg[:match.start()]
    elif "(at end of document)" in msg:
        msg = msg.replace("(at end of document)", "at end of document").strip()
    return SceneError(f"invalid TOML: {msg}", source=source, line=line, column=col)


def read_scene(d, source: str = "<dict>", default_name: str | None = None, *,
               check_output: bool = True) -> dict:
    """Validate a parsed scene mapping (as from tomllib): the keyword arguments
    of :class:`runtime.scene.scene.Scene` (its checked parts).

    source:       named in error messages (a file path or ``"<dict>"``).
    default_name: scene name when [scene] name is absent; defaults to the stem
                  of ``source`` (``"scene"`` for ``"<dict>"``).
    """
    if default_name is None:
        default_name = "scene" if source.startswith("<") else Path(source).stem
    if not isinstance(d, dict):
        raise SceneError(f"a scene must be a table of sections, got {_type_name(d)}",
                         source=source)
    if isinstance(d.get("scene"), dict) and d["scene"].get("kind") == "sweep":
        raise SceneError("is a sweep scene: run it with `rotplate sweep` (or runtime.studies.sweep)",
                         field="scene.kind", source=source, value="sweep")
    _check_sections(d, source)
    head = _Section("scene", d, source)
    head.check_keys()
    name = _scene_name(head, default_name)
    kind = head.choice("kind", KINDS, "scene kind", default="time")
    description = head.string("description", default="")
    _check_sections_of_kind(d, kind, source)
    build = _build_time_scene if kind == "time" else _build_modal_scene
    return build(d, source, name, kind, description, check_output)


def _build_time_scene(d, source, name, kind, description, check_output=True) -> dict:
    """The sections of a kind = "time" scene, checked in order."""
    plate, beam = _read_body(d, source)
    hub = _read_hub(_Section("hub", d, source))
    parts = _read_extensions(d, source)
    modes = _read_modes(_Section("modes", d, source), beam=beam is not None)
    model_section = _Section("model", d, source)
    order, effects = _read_model(model_section, "beam" if beam is not None else "plate",
                                 Configuration(beam if beam is not None else plate, hub, **parts))
    check_modes = model_section.boolean("check_modes", default=False)
    motion = _read_motion(_Section("motion", d, source), modes)
    time = _read_time(_Section("time", d, source))
    integrator = _read_integrator(_Section("integrator", d, source), time)
    output = _read_output(_Section("output", d, source), name, check_output)
    return dict(name=name, kind=kind, description=description, order=order, effects=effects,
                plate=plate, hub=hub, modes=modes, motion=motion, time=time, integrator=integrator,
                output=output, modal=None, source=source, beam=beam, check_modes=check_modes,
                **_extension_fields(parts))


def _build_modal_scene(d, source, name, kind, description, check_output=True) -> dict:
    """The sections of a kind = "modal" scene, checked in order."""
    plate_section = _Section("plate", d, source)
    plate = _read_plate(plate_section) if plate_section.present else None
    hub_section = _Section("hub", d, source)
    hub = _read_hub(hub_section)
    parts = _read_extensions(d, source, modal_plate=plate, modal=True)
    modes = _read_modes(_Section("modes", d, source))
    modal = _read_modal(_Section("modal", d, source), plate, hub, hub_section, modes)
    output = _read_output(_Section("output", d, source), name, check_output)
    effects = effects_of_order("foac")
    config = Configuration(plate or unit_plate(modal.sigma, modal.mu), hub, **parts)
    if modal.prestress != "fibre" and config.is_extended:
        raise SceneError(f"= \"{modal.prestress}\" is for the paper's plate: the consistent prestress of a plate "
                         f"with {', '.join(config.families)} is not derived; use prestress = \"fibre\"",
                         field="modal.prestress", source=source)
    if config.is_extended:
        effects = XT.resolved_effects("foac", None, config)
    return dict(name=name, kind=kind, description=description, order="foac",
                effects=effects, plate=plate, hub=hub, modes=modes, motion=None,
                time=None, integrator=None, output=output, modal=modal, source=source,
                **_extension_fields(parts))


# ---------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------


def _check_sections(d: dict, source: str) -> None:
    """Every top-level entry is a known [section] table."""
    key_home = {k: s for s, keys in _SECTION_KEYS.items() for k in keys}
    for key, value in d.items():
        if not isinstance(value, dict) and key in _SECTION_KEYS:
            raise SceneError(f"has the wrong type: expected a section [{key}] (a table), got "
                             f"{_type_name(value)}", field=str(key), source=source, value=value)
        if not isinstance(value, dict):
            hint = f"; did you mean {key_home[key]}.{key}?" if key in key_home else ""
            raise SceneError("is not inside a section: write it under a [section] header"
                             + hint, field=str(key), source=source, value=value)
        if key not in _SECTION_KEYS:
            raise SceneError("is not a known section" + _suggest(
                key, _SECTION_KEYS, "known sections"), field=str(key), source=source)


def _check_sections_of_kind(d: dict, kind: str, source: str) -> None:
    """Sections that the scene's kind does not use are errors, not silently ignored."""
    for key in d:
        if key in _KIND_SECTIONS[kind]:
            continue
        if kind == "time":
            why = 'is a section that only kind = "modal" uses; this scene has kind = "time"'
        elif key == "beam":
            why = ('is a section that only kind = "time" uses: a modal sweep is over the plate\'s '
                   'dimensionless model (give [plate] or modal.sigma and modal.mu)')
        else:
            why = ('is a section that kind = "modal" does not use (the sweep holds the spin '
                   'constant and uses the linearized foac model); put the spins in [modal]')
        raise SceneError(why, field=key, source=source)


def _scene_name(head: "_Section", default_name: str) -> str:
    """[scene] name, or the default; must be usable as a directory name."""
    name = head.string("name", default=None)
    rule = "must start with a letter or digit and contain only letters, digits and _ . + -"
    if name is None:
        if not _NAME_RE.match(default_name):
            head.fail("name", f"is missing and the default {default_name!r} (the file stem) "
                      f"is not a valid name: a scene name {rule}")
        return default_name
    if not _NAME_RE.match(name):
        head.fail("name", f"is not a valid scene name: a scene name {rule}", name)
    return name


def _read_plate(s: "_Section", missing_hint: str = "") -> Plate:
    """[plate]: all six constants required; mu in (-1, 0.5), the rest > 0."""
    s.check_keys()
    values = [s.number(k, PLATE_TEXT[k], _POSITIVE, missing_hint=missing_hint)
              for k in ("a", "b", "h", "rho", "E")]
    mu = s.number("mu", PLATE_TEXT["mu"], _POISSON, missing_hint=missing_hint)
    return Plate(*values, mu)


def _read_beam(s: "_Section") -> Beam:
    """[beam]: L [m], rhoA [kg/m], EI [N m^2], all required, finite and > 0."""
    s.check_keys()
    return Beam(*(s.number(k, BEAM_TEXT[k], _POSITIVE) for k in ("L", "rhoA", "EI")))


def _read_body(d: dict, source: str) -> tuple[Plate | None, Beam | None]:
    """The flexible body of a time scene: exactly one of [plate] and [beam]."""
    plate_section, beam_section = _Section("plate", d, source), _Section("beam", d, source)
    if plate_section.present and beam_section.present:
        raise SceneError("conflicts with [plate]: a time scene has exactly one flexible body; "
                         "keep either [plate] (a, b, h, rho, E, mu) or [beam] (L, rhoA, EI)",
                         field="beam", source=source)
    if beam_section.present:
        return None, _read_beam(beam_section)
    hint = "" if plate_section.present else \
        "or describe a beam with a [beam] section (L, rhoA, EI) instead of [plate]"
    return _read_plate(plate_section, missing_hint=hint), None


def _read_hub(s: "_Section") -> Hub:
    """[hub]: R [m] >= 0 and J_oh [kg m^2] >= 0, both default 0; setting_angle [deg]
    (runtime.scene.extensions)."""
    s.check_keys()
    return Hub(R=s.number("R", "hub radius R [m]", _NON_NEGATIVE, default=0.0),
               J_oh=s.number("J_oh", "hub moment of inertia J_oh [kg m^2]", _NON_NEGATIVE,
                             default=0.0),
               setting_angle=XT.read_setting_angle(s))


def _read_extensions(d: dict, source: str, modal_plate=None, modal: bool = False) -> dict:
    """The extension sections (runtime.scene.extensions: [tip], [damping]) as
    ``{field: part or None}``; in a modal scene they need a dimensional [plate]."""
    sections = {name: _Section(name, d, source) for name in XT.SECTION_READERS}
    if modal and modal_plate is None:
        for sec in sections.values():
            if sec.present:
                raise SceneError("needs a dimensional [plate] in a modal scene (the mass ratio and the "
                                 "time scale T* come from it)", field=sec.name, source=source)
    return {name: read(sections[name]) for name, read in XT.SECTION_READERS.items()}


def _extension_fields(parts: dict) -> dict:
    """Scene fields of the extension sections (only when present: Scene defaults them)."""
    return {k: v for k, v in parts.items() if v is not None}


def _read_modes(s: "_Section", beam: bool = False) -> Modes:
    """[modes]: Nx, Ny integers in 1..MAX_MODES; a beam takes Nx only (Ny absent or 1)."""
    s.check_keys()
    nx = s.integer("Nx", "number of modes along x Nx", 1, MAX_MODES)
    if not beam:
        return Modes(Nx=nx, Ny=s.integer("Ny", "number of modes along y Ny", 1, MAX_MODES))
    ny = s.integer("Ny", "number of modes along y Ny", 1, MAX_MODES, default=1)
    if ny != 1:
        s.fail("Ny", "is not allowed with a [beam]: a beam has one mode family along its "
               "length (Ny = 1); remove modes.Ny or set it to 1", ny)
    return Modes(Nx=nx, Ny=1)


def body_effects(structure: str) -> tuple[str, ...]:
    """Effects the derived structure has at all (catalog order): every one of the
    paper's effects for the plate; a beam has no lateral foreshortening v_c
    (``foreshortening_inertia_y``).  Read from ``generated/<structure>_equations.json``."""
    have = set(equations(structure)["effects"])
    return tuple(n for n in EFFECTS if n in have)


def default_effects(order: str, structure: str = "plate") -> tuple[str, ...]:
    """The effects a model order keeps for a structure (catalog order)."""
    have = body_effects(structure)
    return tuple(e for e in effects_of_order(order) if e in have)


def _read_model(s: "_Section", structure: str = "plate", config: Configuration | None = None
                ) -> tuple[str, tuple[str, ...]]:
    """[model]: order and its resolved effect names (catalog order), restricted to
    the effects the body's structure has.  ``config``: a scene asking for an
    extension gets its effects too, without the vanishing ones
    (runtime.scene.extensions)."""
    s.check_keys()
    order = s.choice("order", ORDERS, "model order", default="hoc")
    extended = config is not None and config.is_extended
    families = config.families if config is not None else ()
    if order in OWN_STRUCTURE:                  # the exact order: a structure of its own
        try:
            structure = config.structure(order=order)
        except ValueError as e:
            s.fail("order", f"cannot be combined with this scene: {e}", order)
        extended = False
    if extended:
        have, kept = XT.extended_effects(order, config)
    else:
        have = body_effects(structure)
        kept = tuple(e for e in effects_of_order(order) if e in have)
    if "effects" not in s.table:
        return order, (XT.resolved_effects(order, None, config) if extended else kept)
    names = s.string_list("effects")
    for i, name in enumerate(names):
        XT.check_family(s, i, name, families)
        _check_effect(s, i, name, names[:i], order, kept, structure, have)
    core = [n for n, e in EFFECTS.items() if e.core and n in have]
    vanish = XT.vanishing_core(order, config) if extended else ()
    missing = [n for n in core if n not in names and n not in vanish]
    if missing:
        s.fail("effects", f"is missing the core effect '{missing[0]}': every model must "
               f"include {', '.join(core)}", names)
    if extended:
        return order, XT.resolved_effects(order, names, config)
    return order, tuple(n for n in EFFECTS if n in names)


def _check_effect(s: "_Section", i: int, name: str, before, order: str, kept,
                  structure: str = "plate", have=tuple(EFFECTS)) -> None:
    """One entry of model.effects: known, not repeated, present in the body, kept by the order."""
    key = f"effects[{i}]"
    if name not in EFFECTS:
        s.fail(key, "is not a known effect" + _suggest(name, EFFECTS, "known effects"), name)
    if name in before:
        s.fail(key, "is listed twice; list each effect once", name)
    if name not in have:
        s.fail(key, f"is not an effect of a {structure} (its displacement field has no such "
               f"term); a {structure} has {', '.join(have)}", name)
    if name not in kept:
        s.fail(key, f'is not kept by order "{order}": it needs order "{EFFECTS[name].order}" '
               f"or higher (order \"{order}\" keeps {', '.join(kept)})", name)


def _read_motion(s: "_Section", modes: Modes) -> Motion:
    """[motion]: type, its parameters, and the initial state."""
    if not s.present:
        s.fail_missing_section("a time scene needs a hub motion, e.g. type = \"spinup\"")
    mtype = s.choice("type", MOTION_TYPES, "motion type")
    s.check_keys(_motion_keys(mtype), _motion_key_hint)
    params = {k: s.number(k, PARAMETER_TEXT[k], _POSITIVE if k == "T" else _FINITE)
              for k in MOTION_PARAMETERS[mtype]}
    if mtype in MOTION_TABLES:
        params["table_t"], params["table_values"] = _read_table(s, MOTION_TABLES[mtype])
    if mtype not in PRESCRIBED_MOTIONS:
        params["Omega0"] = s.number("Omega0", PARAMETER_TEXT["Omega0"], _FINITE, default=0.0)
    q0 = _read_state_vector(s, "q0", "initial generalized coordinates q0 [m]", modes)
    qd0 = _read_state_vector(s, "qd0", "initial generalized velocities qd0 [m/s]", modes)
    theta0 = s.number("theta0", PARAMETER_TEXT["theta0"], _FINITE, default=0.0)
    motion = Motion(type=mtype, q0=q0, qd0=qd0, theta0=theta0, **params)
    if motion.prescribed and mtype != "ramp":
        motion = replace(motion, Omega0=_initial_speed(motion))
    return motion


def _initial_speed(m: Motion) -> float:
    """Omega(0) of a prescribed-speed profile (spin-up starts from rest)."""
    return {"constant_speed": m.Omega, "spinup": 0.0}.get(m.type, m.table_values[0] if m.table_values else 0.0)


def _motion_keys(mtype: str) -> tuple[str, ...]:
    """Keys accepted by [motion] of the given type."""
    keys = _MOTION_COMMON + MOTION_PARAMETERS[mtype]
    if mtype in MOTION_TABLES:
        keys += ("t", MOTION_TABLES[mtype])
    if mtype not in PRESCRIBED_MOTIONS and "Omega0" not in keys:
        keys += ("Omega0",)
    return keys


def _motion_key_hint(key: str) -> str:
    """Which motion types use a key that the current type does not accept."""
    users = [t for t in MOTION_TYPES if key in _motion_keys(t)]
    if not users:
        return ""
    note = "; a prescribed speed profile fixes the initial speed" if key == "Omega0" else ""
    types = f"motion types {', '.join(users)} use" if len(users) > 1 else \
        f"motion type {users[0]} uses"
    return f" (only {types} it{note})"


def _read_table(s: "_Section", column: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """motion.t [s] and motion.<column>: >= 2 samples, equal lengths, t strictly increasing."""
    ts = s.number_list("t", "table times t [s]")
    if len(ts) < 2:
        s.fail("t", f"has {len(ts)} entr{'y' if len(ts) == 1 else 'ies'}: a table needs at "
               "least 2 samples", list(ts))
    for i in range(1, len(ts)):
        if not ts[i] > ts[i - 1]:
            s.fail(f"t[{i}]", f"is not greater than motion.t[{i - 1}] = {ts[i - 1]!r}: "
                   "table times must be strictly increasing", ts[i])
    unit = "[rad/s]" if column == "Omega" else "[N m]"
    vs = s.number_list(column, f"table values {column} {unit}")
    if len(vs) != len(ts):
        s.fail(column, f"has {len(vs)} entries but motion.t has {len(ts)}: give one value "
               "per time", list(vs))
    return ts, vs


def _read_state_vector(s: "_Section", key: str, what: str, modes: Modes) -> tuple[float, ...]:
    """Optional initial-state vector of length J = Nx Ny (default zeros)."""
    if key not in s.table:
        return (0.0,) * modes.J
    values = s.number_list(key, what)
    if len(values) != modes.J:
        s.fail(key, f"has {len(values)} entries: {what} needs Nx*Ny = {modes.Nx}*{modes.Ny} "
               f"= {modes.J} (one per assumed mode)", list(values))
    return values


def _read_time(s: "_Section") -> TimeGrid:
    """[time]: t_end [s] > 0 (required), n_out in 2..MAX_N_OUT."""
    if not s.present:
        s.fail_missing_section("a time scene needs t_end [s], e.g. t_end = 10.0")
    s.check_keys()
    return TimeGrid(t_end=s.number("t_end", "end time t_end [s]", _POSITIVE),
                    n_out=s.integer("n_out", "number of output samples n_out", 2, MAX_N_OUT,
                                    default=2001))


def _read_integrator(s: "_Section", time: TimeGrid) -> Integrator:
    """[integrator]: method, rtol in [1e-14, 1e-1], atol in (0, 1], max_step = 0 or a
    step the integrator can take and its budget allows, max_steps, max_wall_time >= 0."""
    s.check_keys()
    integ = Integrator(
        method=s.choice("method", METHODS, "integration method", default="dop853"),
        rtol=s.number("rtol", "relative tolerance rtol", _Range(1e-14, 1e-1), default=1e-8),
        atol=s.number("atol", "absolute tolerance atol", _Range(0.0, 1.0, lo_open=True),
                      default=1e-10),
        max_step=s.number("max_step", "maximum step max_step [s] (0 = unlimited)",
                          _NON_NEGATIVE, default=0.0),
        max_steps=s.integer("max_steps", "step budget max_steps", 1, MAX_MAX_STEPS,
                            default=DEFAULT_MAX_STEPS),
        max_wall_time=s.number("max_wall_time", "wall-time budget max_wall_time [s] (0 = unlimited)",
                               _NON_NEGATIVE, default=0.0))
    if integ.max_step:
        floor = MIN_STEP_REL * time.t_end
        if integ.max_step < floor:
            s.fail("max_step", f"is below the smallest step the integrator resolves over "
                   f"t_end = {time.t_end:g} s ({MIN_STEP_REL:g} t_end = {floor:.3g} s): give 0 "
                   "(unlimited) or a step of at least that", integ.max_step)
        need = time.t_end / integ.max_step
        if need > integ.max_steps:
            s.fail("max_step", f"needs at least {need:.3g} steps over t_end = {time.t_end:g} s, more "
                   f"than the step budget integrator.max_steps = {integ.max_steps}: raise max_step "
                   "or max_steps", integ.max_step)
    return integ


def _read_output(s: "_Section", name: str, check: bool = True) -> Output:
    """[output]: dir (default out/<name>, must be creatable), plots, csv, netcdf, format, dpi."""
    s.check_keys()
    raw = s.string("dir", default=None)
    if raw is not None and not raw.strip():
        s.fail("dir", "is empty: give a directory path, e.g. \"out/my_scene\"", raw)
    directory = Path(raw) if raw is not None else Path("out") / name
    problem = path_problem(raw if raw is not None else directory) if check else None
    if problem:
        s.fail("dir", problem, raw if raw is not None else str(directory))
    return Output(dir=directory, plots=s.boolean("plots", default=True),
                  csv=s.boolean("csv", default=True), netcdf=s.boolean("netcdf", default=False),
                  format=s.choice("format", FORMATS, "figure format", default=DEFAULT_FORMAT),
                  dpi=s.integer("dpi", "PNG resolution dpi [dots per inch]", MIN_DPI, MAX_DPI,
                                default=DEFAULT_DPI))


def _read_modal(s: "_Section", plate: Plate | None, hub: Hub, hub_section: "_Section",
                modes: Modes) -> Modal:
    """[modal]: sigma and mu (or [plate]), delta (or [hub] R), the spins, n_freq, track."""
    if not s.present:
        s.fail_missing_section('a modal scene needs the spins, e.g. gamma = [0.0, 1.0, 2.0]')
    s.check_keys()
    sigma, mu = _modal_shape(s, plate)
    delta = _modal_delta(s, plate, hub, hub_section)
    gamma, omega = _modal_spins(s, plate)
    n_freq = s.integer("n_freq", "number of frequencies n_freq", 1, modes.J,
                       default=min(8, modes.J), limit_text=f"J = Nx*Ny = {modes.J}")
    track = s.choice("track", TRACKS, "mode tracking method", default="mac")
    prestress = s.choice("prestress", PRESTRESSES, "prestress field", default="fibre")
    return Modal(sigma, mu, delta, gamma, omega, n_freq, track, prestress)


def _modal_shape(s: "_Section", plate: Plate | None) -> tuple[float, float]:
    """(sigma, mu): from [plate] when given, else from [modal]."""
    if plate is not None:
        for key in ("sigma", "mu"):
            if key in s.table:
                s.fail(key, "conflicts with [plate]: with a dimensional plate sigma = a/b and "
                       "mu come from [plate]; remove one of them", s.table[key])
        return plate.sigma, plate.mu
    sigma = s.number("sigma", "aspect ratio sigma = a/b", _POSITIVE,
                     missing_hint="or give a dimensional [plate]")
    mu = s.number("mu", PLATE_TEXT["mu"], _POISSON, missing_hint="or give a dimensional [plate]")
    return sigma, mu


def _modal_delta(s: "_Section", plate: Plate | None, hub: Hub, hub_section: "_Section") -> float:
    """delta = R/a: from modal.delta, else from [hub] R (needs [plate] a), else 0."""
    has_r = "R" in hub_section.table
    if "delta" in s.table:
        if has_r:
            s.fail("delta", "conflicts with hub.R: give either modal.delta = R/a or hub.R, not "
                   "both", s.table["delta"])
        return s.number("delta", "hub ratio delta = R/a", _NON_NEGATIVE)
    if not has_r or hub.R == 0.0:
        return 0.0
    if plate is None:
        hub_section.fail("R", "needs a dimensional [plate] to give delta = R/a; give "
                         "modal.delta instead", hub.R)
    return hub.R / plate.a


def _modal_spins(s: "_Section", plate: Plate | None) -> tuple[tuple[float, ...], tuple | None]:
    """(gamma, Omega or None) from exactly one of gamma, gamma_range, Omega."""
    given = [k for k in ("gamma", "gamma_range", "Omega") if k in s.table]
    if not given:
        s.fail("gamma", "is missing: give one of modal.gamma = [...], modal.gamma_range = "
               "[start, stop, n] or modal.Omega = [...] (rad/s)")
    if len(given) > 1:
        s.fail(given[1], f"conflicts with modal.{given[0]}: give only one of gamma, "
               "gamma_range, Omega", s.table[given[1]])
    if given[0] == "gamma":
        return _spin_list(s, "gamma", "dimensionless spins gamma", _GAMMA), None
    if given[0] == "gamma_range":
        return _gamma_range(s), None
    if plate is None:
        s.fail("Omega", "needs a dimensional [plate] to convert rad/s into gamma = Omega T*; "
               "give modal.gamma instead", s.table["Omega"])
    top = MAX_GAMMA / plate.T_star
    omega = _spin_list(s, "Omega", f"spin speeds Omega [rad/s] (gamma = Omega T* <= {MAX_GAMMA:g}, "
                       f"T* = {plate.T_star:.4g} s)", _Range(0.0, top))
    return tuple(w * plate.T_star for w in omega), omega


#: Dimensionless spins of a sweep.
_GAMMA = _Range(0.0, MAX_GAMMA)


def _spin_list(s: "_Section", key: str, what: str, allowed: _Range) -> tuple[float, ...]:
    """Non-empty, strictly increasing list of spins within ``allowed``."""
    values = s.number_list(key, what, allowed)
    if not values:
        s.fail(key, f"is empty: {what} needs at least one value", [])
    for i in range(1, len(values)):
        if not values[i] > values[i - 1]:
            s.fail(f"{key}[{i}]", f"is not greater than modal.{key}[{i - 1}] = "
                   f"{values[i - 1]!r}: the sweep must be strictly increasing", values[i])
    return values


def _gamma_range(s: "_Section") -> tuple[float, ...]:
    """gamma_range = [start, stop, n]: n evenly spaced spins, 0 <= start < stop, n in 2..10^5."""
    raw = s.table["gamma_range"]
    shape = f"must be [start, stop, n] with 0 <= start < stop <= {MAX_GAMMA:g} and an integer n in 2..100000"
    if not isinstance(raw, list) or len(raw) != 3:
        s.fail("gamma_range", shape, raw)
    items = _Section.of_table("modal.gamma_range", dict(zip(("[0]", "[1]", "[2]"), raw)),
                              s.source, joiner="")
    start = items.number("[0]", "sweep start", _GAMMA)
    stop = items.number("[1]", "sweep stop", _GAMMA)
    n = items.integer("[2]", "number of spins n", 2, 100000)
    if not stop > start:
        s.fail("gamma_range[1]", f"is not greater than the start {start!r}: " + shape, stop)
    return tuple(start + (stop - start) * i / (n - 1) for i in range(n - 1)) + (stop,)
