"""Scene files: one study each, loaded from TOML and validated (docs/physics.md).

A scene describes one study: the plate and hub, the assumed modes, the model
order and its physical effects, the hub motion (prescribed speed, driving
torque or free rotation), the time grid and integrator, and the outputs; or,
for ``kind = "modal"``, a free-vibration sweep over the dimensionless spin
``gamma`` (docs/physics.md section 3).

Entry points:

``load_scene(path) -> Scene``            read and validate a TOML file.
``scene_from_dict(d, source) -> Scene``  validate an already parsed mapping.
``Scene.to_dict()``                      plain dict that loads back to an equal scene.

Every problem is reported as a :class:`runtime.plumbing.errors.SceneError` whose
``str()`` is one line naming the file, the dotted field, the value and what is
accepted.  Only the FIRST problem is reported; checks run in a fixed order:
file -> TOML syntax -> sections -> [scene] -> [plate] or [beam] -> [hub] -> [modes] ->
[model] -> [motion] -> [time] -> [integrator] -> [output] (time scenes) or
[plate] -> [hub] -> [modes] -> [modal] -> [output] (modal scenes); within a
section unknown keys are reported first, then the keys in the order of the
format table below.

Units are SI throughout: metres, kilograms, seconds, radians, newtons.
Generalized coordinates ``q_j`` are in metres (``w = sum_j psi_j q_j`` with
the dimensionless basis of ``derive.basis``).

Format (defaults in parentheses)::

    [scene]      name (file stem), kind = "time" | "modal" ("time"), description ("")
    [plate]      a, b, h [m], rho [kg/m^3], E [Pa], mu [-]   (all required for kind = "time")
    [beam]       L [m], rhoA [kg/m], EI [N m^2]: all required, > 0; a time scene has
                 exactly one of [plate] and [beam] (Chen, Zhang & Hong 2013 beam, Fig. 5)
    [hub]        R [m] (0.0), J_oh [kg m^2] (0.0)
    [modes]      Nx, Ny: integers 1..12 (MAX_MODES); with a [beam] only Nx (Ny absent or 1)
    [model]      order = "zero" | "foac" | "hoc" | "exact" ("hoc"), effects = [...] (all effects of the
                 order), check_modes (false): also run the next richer basis, to state the truncation
    [motion]     type + its parameters (MOTION_PARAMETERS), q0, qd0 [m, m/s], theta0 [rad],
                 Omega0 [rad/s] for torque-driven and free motion
    [time]       t_end [s] (required), n_out (2001)
    [integrator] method ("dop853"), rtol (1e-8), atol (1e-10), max_step [s] (0 = unlimited)
    [output]     dir ("out/<name>"), plots (true), csv (true), netcdf (false),
                 format = "png" | "svg" | "pdf" ("png"): the figures, dpi (300): PNG resolution
    [modal]      sigma, mu | [plate];  delta | [hub] R;  gamma | gamma_range | Omega;
                 n_freq (8), track = "mac" | "sorted" ("mac")

Extensions (runtime.scene.extensions, docs/physics.md section 7)::

    [hub]        setting_angle [deg] (0.0): angle beta of the body about its radial axis
    [tip]        mass [kg] (required, > 0), inertia [kg m^2] (0.0): rigid tip body
    [damping]    stiffness_proportional [s] (0.0), mass_proportional [1/s] (0.0)

A scene with any of them is computed with the extended structure and the
effects of the families it asks for; the paper's scenes are unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..plumbing.errors import SceneError, format_value
from .reader import default_effects, read_scene, read_toml, tomllib
from .reader import body_effects  # noqa: F401  (public)
from derive.effects import OWN_STRUCTURE

from ..model.configuration import EXTENSION_PARTS, Configuration
from ..model.parts import Beam, Damping, Hub, Plate, Tip, unit_plate
from .sections import (FREE_MOTIONS, KINDS, MAX_MODES, MAX_N_OUT, METHODS,  # noqa: F401
                       MOTION_PARAMETERS, MOTION_TABLES, MOTION_TYPES, PRESCRIBED_MOTIONS,
                       TORQUE_MOTIONS, TRACKS, Integrator, Modal, Modes,
                       Motion, Output, TimeGrid)

__all__ = [
    "Scene", "Plate", "Beam", "Hub", "Modes", "Motion", "TimeGrid", "Integrator", "Output", "Modal",
    "Tip", "Damping",
    "load_scene", "scene_from_dict", "validated", "apply_changes", "parse_assignments",
    "SceneError", "body_effects",
    "KINDS", "MOTION_TYPES", "PRESCRIBED_MOTIONS", "TORQUE_MOTIONS", "FREE_MOTIONS",
    "MOTION_PARAMETERS", "METHODS", "TRACKS", "MAX_MODES", "MAX_N_OUT",
]


@dataclass(frozen=True)
class Scene:
    """One validated study.

    name, kind ("time" | "modal"), description; order (one of ORDERS) and the
    resolved effect names ``effects`` (catalog order of derive.effects.EFFECTS);
    plate (None for a dimensionless modal scene and for a beam scene), hub, modes;
    beam (a time scene's body when it has a [beam] section, else None; ``body`` is
    whichever of beam and plate the scene has);
    motion, time, integrator (None for modal scenes); output; modal (None for
    time scenes); check_modes: a time scene also runs the next richer basis to
    state its mode truncation; source: the file it came from (not compared); tip, damping:
    the [tip] and [damping] sections (None without them; hub.setting_angle is the
    third extension, runtime.model.configuration).
    Modal scenes always use the linearized foac model (docs/physics.md section 3).
    """

    name: str
    kind: str
    description: str
    order: str
    effects: tuple[str, ...]
    plate: Plate | None
    hub: Hub
    modes: Modes
    motion: Motion | None
    time: TimeGrid | None
    integrator: Integrator | None
    output: Output
    modal: Modal | None
    source: str = field(default="<dict>", compare=False)
    beam: "Beam | None" = None
    tip: "Tip | None" = None
    damping: "Damping | None" = None
    #: time scenes: also run the next richer basis and state the mode truncation ([model] check_modes)
    check_modes: bool = False

    @property
    def body(self) -> "Plate | Beam":
        """The flexible body: the beam if the scene has one, else the plate (the unit
        plate of :func:`runtime.model.parts.unit_plate` for a dimensionless modal scene)."""
        if self.beam is not None:
            return self.beam
        if self.plate is None and self.modal is not None:
            return unit_plate(self.modal.sigma, self.modal.mu)
        return self.plate

    @property
    def configuration(self) -> Configuration:
        """The physical system: body, hub, tip body and damping, as one value."""
        return Configuration(self.body, self.hub, **{k: getattr(self, k) for k in EXTENSION_PARTS})

    def to_dict(self) -> dict:
        """Plain nested dict (lists, no tuples or Paths) that ``scene_from_dict``
        turns back into an equal Scene; also suitable for JSON/TOML output."""
        d = {"scene": {"name": self.name, "kind": self.kind, "description": self.description}}
        if self.plate is not None:
            d["plate"] = dict(vars(self.plate))
        if self.beam is not None:
            d["beam"] = dict(vars(self.beam))
        d["hub"] = _hub_dict(self)
        for name in EXTENSION_PARTS:
            if getattr(self, name) is not None:
                d[name] = dict(vars(getattr(self, name)))
        d["modes"] = {"Nx": self.modes.Nx, "Ny": self.modes.Ny}
        if self.kind == "time":
            d["model"] = {"order": self.order}
            if self.check_modes:
                d["model"]["check_modes"] = True
            structure = self.body.structure + (f"_{self.order}" if self.order in OWN_STRUCTURE else "")
            if self.effects != default_effects(self.order, structure):
                d["model"]["effects"] = list(self.effects)
            d["motion"] = _motion_dict(self.motion)
            d["time"] = dict(vars(self.time))
            d["integrator"] = dict(vars(self.integrator))
        else:
            d["modal"] = _modal_dict(self)
        d["output"] = {"dir": str(self.output.dir), "plots": self.output.plots,
                       "csv": self.output.csv, "netcdf": self.output.netcdf}
        for key, default in (("format", "png"), ("dpi", 300)):      # written when not the default
            if getattr(self.output, key) != default:
                d["output"][key] = getattr(self.output, key)
        return d

    def replace(self, changes: dict | None = None) -> "Scene":
        """A validated copy with dotted fields changed, e.g.
        ``scene.replace({"motion.tau0": 30, "modes.Nx": 5})``; a value ``None``
        removes the field (its default applies).  Raises SceneError (one line
        naming the field) exactly as a scene file with those values would.

        Parameters
        ----------
        changes : dict, optional
            Dotted field -> new value (the command line's ``--set``), in the units
            of the scene file (SI); default: no change.

        Returns
        -------
        Scene
            The changed scene, validated like a file (same source and name
            unless ``scene.name`` is changed).
        """
        return scene_from_dict(apply_changes(self.to_dict(), changes or {}, self.source),
                               source=self.source, default_name=self.name)

    def to_toml(self, header: str = "") -> str:
        """The scene as a TOML file that loads back to an equal scene.

        Parameters
        ----------
        header : str
            Text put before the tables, each of its lines as a ``#`` comment
            (default: none).

        Returns
        -------
        str
            The TOML text.
        """
        import tomli_w
        lines = "".join(f"# {line}\n" for line in header.splitlines())
        return lines + tomli_w.dumps(self.to_dict())


def _hub_dict(scene: Scene) -> dict:
    """[hub] of to_dict; a modal scene's hub ratio is written as modal.delta
    unless it came from a nonzero hub.R."""
    extra = {"setting_angle": scene.hub.setting_angle} if scene.hub.setting_angle != 0.0 else {}
    if scene.kind == "modal" and scene.hub.R == 0.0:
        return {"J_oh": scene.hub.J_oh, **extra}
    return {"R": scene.hub.R, "J_oh": scene.hub.J_oh, **extra}


def _motion_dict(m: Motion) -> dict:
    """[motion] of to_dict: the type, its own parameters and the initial state."""
    d = {"type": m.type}
    for key in MOTION_PARAMETERS[m.type]:
        d[key] = getattr(m, key)
    if m.type in MOTION_TABLES:
        d["t"] = list(m.table_t)
        d[MOTION_TABLES[m.type]] = list(m.table_values)
    if not m.prescribed:
        d["Omega0"] = m.Omega0
    for key in ("q0", "qd0"):         # zero (the default) for any mode count: left out
        if any(getattr(m, key)):
            d[key] = list(getattr(m, key))
    d["theta0"] = m.theta0
    return d


def _modal_dict(scene: Scene) -> dict:
    """[modal] of to_dict."""
    md = scene.modal
    d = {}
    if scene.plate is None:
        d.update(sigma=md.sigma, mu=md.mu)
    if scene.hub.R == 0.0:
        d["delta"] = md.delta
    if md.Omega is not None:
        d["Omega"] = list(md.Omega)
    else:
        d["gamma"] = list(md.gamma)
    d.update(n_freq=md.n_freq, track=md.track)
    if md.prestress != "fibre":            # written when not the paper's
        d["prestress"] = md.prestress
    return d


# ---------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------


def load_scene(path=None, kind: str | None = None, command: str | None = None,
               changes: dict | None = None, *, example: str | None = None) -> Scene:
    """Read, parse and validate a TOML scene file, or a shipped scene by name.

    Parameters
    ----------
    path : str or path-like, optional
        The scene file.  Exactly one of ``path`` and ``example`` is given.
    kind : {"time", "modal"}, optional
        The kind the caller needs: a scene of the other kind is a SceneError.
    command : str, optional
        Who needs that kind, for the message (e.g. ``"`run`"``).
    changes : dict, optional
        Dotted fields set before validation (``{"motion.tau0": 30}``; the command
        line's ``--set``), validated like the file; ``None`` removes a field.
    example : str, optional
        A shipped scene by name (``runtime.example_scenes()`` lists them), e.g.
        ``"torque60_hoc"``; works from an installed package in any folder.

    Returns
    -------
    Scene
        The validated scene.

    Raises
    ------
    SceneError
        One readable line naming the file, the field, the value and what is
        accepted: a missing, unreadable or malformed file, any invalid content.
    """
    if (path is None) == (example is None):
        raise TypeError("load_scene takes exactly one of a path or example=NAME")
    if example is not None:
        from ..plumbing.resources import example_path
        try:
            path = example_path(example)
        except KeyError:
            raise SceneError("is not a shipped scene; runtime.example_scenes() lists them",
                             field="example", source="<example>", value=example) from None
    source = str(path)
    data = read_toml(Path(path), source)
    if changes:
        source = f"{source} with --set {', '.join(f'{k}={format_value(v)}' for k, v in changes.items())}"
        data = apply_changes(data, changes, source)
    scene = scene_from_dict(data, source=source, default_name=Path(path).stem)
    if kind is not None and scene.kind != kind:
        other = {"time": "`run`", "modal": "`modes`"}[scene.kind]
        raise SceneError(f"{command or 'this command'} needs a {kind} scene; use {other}",
                         field="scene.kind", source=source, value=scene.kind)
    return scene


def scene_from_dict(d, source: str = "<dict>", default_name: str | None = None, *,
                    check_output: bool = True) -> Scene:
    """Validate a parsed scene mapping (as from ``tomllib``) and build the Scene.

    Parameters
    ----------
    d : dict
        The scene's sections (``{"scene": {...}, "plate": {...}, ...}``).
    source : str
        Named in error messages (a file path or ``"<dict>"``).
    default_name : str, optional
        Scene name when ``[scene] name`` is absent; default the stem of
        ``source`` (``"scene"`` for ``"<dict>"``).
    check_output : bool
        Also check that ``output.dir`` could be created and written.

    Returns
    -------
    Scene
        The validated scene.
    """
    return Scene(**read_scene(d, source, default_name, check_output=check_output))


def validated(scene: Scene) -> Scene:
    """``scene`` checked again as a scene file would be (a Scene edited with
    ``dataclasses.replace`` may hold values no file could); raises SceneError."""
    if not isinstance(scene, Scene):
        raise TypeError(f"expected a runtime.Scene, got {type(scene).__name__}")
    return scene_from_dict(scene.to_dict(), source=scene.source, default_name=scene.name,
                           check_output=False)


def apply_changes(d: dict, changes: dict, source: str = "<dict>") -> dict:
    """A copy of the scene mapping ``d`` with dotted fields (``"motion.tau0"``) set
    (or removed, for the value ``None``)."""
    import copy
    out = copy.deepcopy(d)
    for dotted, value in changes.items():
        parts = str(dotted).split(".")
        if len(parts) < 2 or not all(p.strip() for p in parts):
            raise SceneError("is not a field: write it as section.key, e.g. motion.tau0",
                             field=str(dotted), source=source)
        table = out
        for part in parts[:-1]:
            if not isinstance(table.get(part, {}), dict):
                raise SceneError(f"is not a field: {part} is a value, not a section",
                                 field=str(dotted), source=source)
            table = table.setdefault(part, {})
        if value is None:
            table.pop(parts[-1], None)
        else:
            table[parts[-1]] = value
    return out


def parse_assignments(texts) -> dict:
    """``["motion.tau0=30", "model.order=foac"]`` (the command line's ``--set``) ->
    ``{"motion.tau0": 30, "model.order": "foac"}``.  A value is read as a TOML value
    (``30``, ``1e-6``, ``true``, ``[0.0, 1.0]``, ``"text"``); one that is not valid
    TOML is taken as a bare string (``foac``); an empty value (``motion.tau0=``)
    removes the key, so its default applies."""
    out = {}
    for text in texts or ():
        key, sep, raw = str(text).partition("=")
        if not sep or not key.strip():
            raise SceneError(f"--set {text!r} is not of the form section.key=value "
                             "(e.g. --set motion.tau0=30)", source="command line")
        out[key.strip()] = _toml_value(key.strip(), raw.strip()) if raw.strip() else None
    return out


def _toml_value(key: str, raw: str):
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw
    except RecursionError:
        raise SceneError("is nested too deeply to read", field=key, source="--set") from None
    except ValueError as e:        # an integer beyond Python's digit limit
        raise SceneError(f"cannot be read: {' '.join(str(e).split())}", field=key, source="--set") from None
