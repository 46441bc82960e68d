"""Scene loading and validation (runtime.scene, runtime.errors).

Every bad input must raise exactly ``SceneError`` with the right dotted
``field`` and a one-line message that names the accepted range or a
did-you-mean suggestion.  Good inputs (the shipped scenes, a hand-written
dict) must load and round-trip through ``Scene.to_dict``.
"""
from __future__ import annotations

import copy
import json
import math
import os
import pickle
from pathlib import Path

import pytest

from derive.effects import EFFECTS, effects_of_order
from runtime.plumbing.errors import KernelBuildError, SceneError
from runtime.scene.scene import (MAX_MODES, Scene, load_scene, scene_from_dict)

REPO = Path(__file__).resolve().parents[1]
SCENE_DIR = REPO / "scenes"
SOURCE = "scenes/x.toml"
PAPER_SCENES = {"spinup_hoc", "spinup_foac", "spinup_zero", "torque5_hoc", "torque5_foac",
                "torque60_hoc", "torque60_foac", "table1_modal", "fig6_veering"}


# ---------------------------------------------------------------------------
# Good inputs
# ---------------------------------------------------------------------------


def good_time() -> dict:
    """A valid time scene (docs/physics.md section 4 plate, spin-up)."""
    return {
        "scene": {"name": "good", "kind": "time", "description": "test"},
        "plate": {"a": 1.0, "b": 0.5, "h": 0.0025, "rho": 3000.0, "E": 70e9, "mu": 0.3},
        "hub": {"R": 0.0, "J_oh": 0.0},
        "modes": {"Nx": 3, "Ny": 4},
        "model": {"order": "hoc"},
        "motion": {"type": "spinup", "Omega_s": 20.0, "T": 5.0},
        "time": {"t_end": 10.0, "n_out": 101},
        "integrator": {"method": "dop853", "rtol": 1e-8, "atol": 1e-10},
        "output": {"plots": False, "csv": True},
    }


def good_modal() -> dict:
    """A valid dimensionless modal scene."""
    return {
        "scene": {"name": "modal", "kind": "modal"},
        "modes": {"Nx": 5, "Ny": 7},
        "modal": {"sigma": 1.0, "mu": 0.3, "delta": 2.0, "gamma_range": [0.0, 16.0, 161],
                  "n_freq": 8},
    }


def good_beam() -> dict:
    """A valid beam time scene (Kane, Ryan & Banerjee 1987 spin-up beam)."""
    d = good_time()
    del d["plate"]
    d["beam"] = {"L": 10.0, "rhoA": 1.2, "EI": 1.4e4}
    d["modes"] = {"Nx": 5}
    d["motion"] = {"type": "spinup", "Omega_s": 6.0, "T": 15.0}
    return d


PLATE = good_time()["plate"]


def with_(base, **changes):
    """Copy of a good scene with dotted-path changes; a value of ``DEL`` deletes."""
    d = copy.deepcopy(base())
    for dotted, value in changes.items():
        *sections, key = dotted.split("__")
        table = d
        for s in sections:
            table = table.setdefault(s, {})
        if value is DEL:
            table.pop(key, None)
        else:
            table[key] = value
    return d


DEL = object()
T = good_time
M = good_modal
B = good_beam


# ---------------------------------------------------------------------------
# Bad inputs: (scene dict, expected field, substrings the message must contain)
# ---------------------------------------------------------------------------

BAD = [
    # missing required keys and sections
    pytest.param(with_(T, plate__E=DEL), "plate.E", ["is missing", "> 0"], id="missing-E"),
    pytest.param(with_(T, plate=DEL), "plate.a", ["is missing", "> 0"], id="missing-plate"),
    pytest.param(with_(T, motion__type=DEL), "motion.type", ["is missing", '"spinup"'],
                 id="missing-motion-type"),
    pytest.param(with_(T, motion=DEL), "motion", ["is missing", "[motion]"],
                 id="missing-motion-section"),
    pytest.param(with_(T, time__t_end=DEL), "time.t_end", ["is missing", "> 0"],
                 id="missing-t_end"),
    pytest.param(with_(T, modes__Ny=DEL), "modes.Ny", ["is missing", "1..12"], id="missing-Ny"),
    pytest.param(with_(T, motion__T=DEL), "motion.T", ["is missing", "> 0"],
                 id="missing-spinup-T"),
    # unknown sections / keys, with suggestions
    pytest.param(with_(T, plat={"a": 1.0}), "plat", ["not a known section",
                 "did you mean 'plate'?"], id="unknown-section"),
    pytest.param(with_(T, plate__rhoo=3000.0), "plate.rhoo", ["did you mean 'rho'?"],
                 id="unknown-key-typo"),
    pytest.param(with_(T, plate__e=1.0), "plate.e", ["did you mean 'E'?"],
                 id="unknown-key-case"),
    pytest.param(with_(T, plate__R=1.0), "plate.R", ["belongs in [hub]"],
                 id="key-in-wrong-section"),
    pytest.param(dict(good_time(), a=1.0), "a", ["not inside a section", "did you mean plate.a?"],
                 id="top-level-key"),
    pytest.param(with_(T, motion__tau0=5.0), "motion.tau0", ["torque_pulse", "known keys"],
                 id="key-of-other-motion-type"),
    pytest.param(with_(T, motion__Omega0=1.0), "motion.Omega0",
                 ["prescribed speed profile fixes the initial speed"], id="Omega0-for-spinup"),
    pytest.param(with_(T, time__tend=3.0), "time.tend", ["did you mean 't_end'?"],
                 id="unknown-time-key"),
    # wrong types
    pytest.param(with_(T, plate__E=True), "plate.E", ["expected a number", "got a boolean"],
                 id="bool-not-number"),
    pytest.param(with_(T, plate__a="1.0"), "plate.a", ["expected a number", "got a string"],
                 id="string-not-number"),
    pytest.param(with_(T, modes__Nx=3.0), "modes.Nx", ["expected an integer", "1..12",
                 "write 3, not 3.0"], id="float-not-int"),
    pytest.param(with_(T, modes__Nx=True), "modes.Nx", ["expected an integer", "got a boolean"],
                 id="bool-not-int"),
    pytest.param(with_(T, output__plots=1), "output.plots", ["expected true or false"],
                 id="int-not-bool"),
    pytest.param(with_(T, plate=5), "plate", ["expected a section [plate]"],
                 id="section-not-table"),
    # non-positive / non-finite dimensions and material constants
    pytest.param(with_(T, plate__a=0.0), "plate.a", ["out of range", "> 0"], id="zero-a"),
    pytest.param(with_(T, plate__h=-0.0025), "plate.h", ["out of range", "> 0"],
                 id="negative-h"),
    pytest.param(with_(T, plate__rho=math.nan), "plate.rho", ["not finite", "> 0"],
                 id="nan-rho"),
    pytest.param(with_(T, plate__E=math.inf), "plate.E", ["not finite", "> 0"], id="inf-E"),
    pytest.param(with_(T, plate__b=-math.inf), "plate.b", ["not finite"], id="minus-inf-b"),
    pytest.param(with_(T, plate__mu=0.7), "plate.mu", ["out of range", "(-1, 0.5)"],
                 id="mu-too-large"),
    pytest.param(with_(T, plate__mu=0.5), "plate.mu", ["(-1, 0.5)"], id="mu-at-0.5"),
    pytest.param(with_(T, plate__mu=-1), "plate.mu", ["(-1, 0.5)"], id="mu-at-minus-1"),
    pytest.param(with_(T, hub__R=-0.1), "hub.R", [">= 0"], id="negative-R"),
    pytest.param(with_(T, hub__J_oh=math.nan), "hub.J_oh", ["not finite", ">= 0"],
                 id="nan-J_oh"),
    # modes
    pytest.param(with_(T, modes__Nx=0), "modes.Nx", ["out of range", "1..12"], id="Nx-zero"),
    pytest.param(with_(T, modes__Ny=-2), "modes.Ny", ["1..12"], id="Ny-negative"),
    pytest.param(with_(T, modes__Ny=MAX_MODES + 1), "modes.Ny", ["1..12"], id="Ny-13"),
    # time and integrator
    pytest.param(with_(T, time__t_end=0.0), "time.t_end", ["out of range", "> 0"],
                 id="t_end-zero"),
    pytest.param(with_(T, time__t_end=-1.0), "time.t_end", ["> 0"], id="t_end-negative"),
    pytest.param(with_(T, time__n_out=1), "time.n_out", ["2..1000000"], id="n_out-1"),
    pytest.param(with_(T, integrator__rtol=1e-15), "integrator.rtol", ["[1e-14, 0.1]"],
                 id="rtol-too-small"),
    pytest.param(with_(T, integrator__rtol=0.5), "integrator.rtol", ["[1e-14, 0.1]"],
                 id="rtol-too-large"),
    pytest.param(with_(T, integrator__atol=0.0), "integrator.atol", ["(0, 1]"], id="atol-zero"),
    pytest.param(with_(T, integrator__atol=2.0), "integrator.atol", ["(0, 1]"],
                 id="atol-too-large"),
    pytest.param(with_(T, integrator__max_step=-1.0), "integrator.max_step", [">= 0"],
                 id="max_step-negative"),
    # unknown names, with suggestions
    pytest.param(with_(T, integrator__method="dop835"), "integrator.method",
                 ["did you mean 'dop853'?"], id="method-typo"),
    pytest.param(with_(T, integrator__method="euler"), "integrator.method",
                 ["one of", "radau"], id="method-unknown"),
    pytest.param(with_(T, model__order="hocc"), "model.order", ["did you mean 'hoc'?"],
                 id="order-typo"),
    pytest.param(with_(T, motion__type="spin_up"), "motion.type", ["did you mean 'spinup'?"],
                 id="motion-type-typo"),
    pytest.param(with_(T, scene__kind="modle"), "scene.kind", ["did you mean 'modal'?"],
                 id="kind-typo"),
    pytest.param(with_(T, scene__name="my scene"), "scene.name", ["letters, digits"],
                 id="bad-name"),
    # effects
    pytest.param(with_(T, model__effects=list(effects_of_order("hoc"))[:-1] +
                       ["centrifugal_stifening"]), "model.effects[10]",
                 ["did you mean 'centrifugal_stiffening'?"], id="effect-typo"),
    pytest.param(with_(T, model__order="foac", model__effects=list(effects_of_order("hoc"))),
                 "model.effects[7]", ['not kept by order "foac"', 'needs order "hoc"'],
                 id="effect-above-order"),
    pytest.param(with_(T, model__order="zero",
                       model__effects=list(effects_of_order("zero")) + ["centrifugal_stiffening"]),
                 "model.effects[6]", ['needs order "foac"'], id="effect-above-zero"),
    pytest.param(with_(T, model__effects=[n for n in effects_of_order("hoc")
                                          if n != "bending_stiffness"]),
                 "model.effects", ["missing the core effect 'bending_stiffness'"],
                 id="missing-core-effect"),
    pytest.param(with_(T, model__effects=[]), "model.effects", ["missing the core effect"],
                 id="empty-effects"),
    pytest.param(with_(T, model__effects=list(effects_of_order("zero")) + ["hub_inertia"]),
                 "model.effects[6]", ["listed twice"], id="duplicate-effect"),
    pytest.param(with_(T, model__effects="hoc"), "model.effects", ["expected a list"],
                 id="effects-not-list"),
    pytest.param(with_(T, model__effects=["hub_inertia", 3]), "model.effects[1]",
                 ["expected a string"], id="effect-not-string"),
    # motion parameters and tables
    pytest.param(with_(T, motion__T=0.0), "motion.T", ["> 0"], id="spinup-T-zero"),
    pytest.param(with_(T, motion__Omega_s=math.nan), "motion.Omega_s", ["not finite"],
                 id="spinup-Omega_s-nan"),
    pytest.param(with_(T, motion={"type": "speed_table", "t": [0.0, 1.0, 1.0],
                                  "Omega": [0.0, 1.0, 2.0]}), "motion.t[2]",
                 ["strictly increasing"], id="table-not-increasing"),
    pytest.param(with_(T, motion={"type": "speed_table", "t": [0.0, 2.0, 1.0],
                                  "Omega": [0.0, 1.0, 2.0]}), "motion.t[2]",
                 ["strictly increasing"], id="table-decreasing"),
    pytest.param(with_(T, motion={"type": "speed_table", "t": [0.0, 1.0, 2.0],
                                  "Omega": [0.0, 1.0]}), "motion.Omega",
                 ["has 2 entries but motion.t has 3"], id="table-unequal-lengths"),
    pytest.param(with_(T, motion={"type": "torque_table", "t": [0.0], "tau": [1.0]}), "motion.t",
                 ["at least 2 samples"], id="table-too-short"),
    pytest.param(with_(T, motion={"type": "torque_table", "t": [0.0, 1.0],
                                  "tau": [0.0, math.inf]}), "motion.tau[1]",
                 ["not finite", "finite number"], id="table-inf-value"),
    pytest.param(with_(T, motion={"type": "torque_table", "t": [0.0, math.nan],
                                  "tau": [0.0, 1.0]}), "motion.t[1]", ["not finite"],
                 id="table-nan-time"),
    pytest.param(with_(T, motion={"type": "torque_table", "t": [0.0, "1"], "tau": [0.0, 1.0]}),
                 "motion.t[1]", ["expected a number"], id="table-string-entry"),
    pytest.param(with_(T, motion={"type": "speed_table", "t": [0.0, 1.0]}), "motion.Omega",
                 ["is missing"], id="table-values-missing"),
    pytest.param(with_(T, motion__q0=[0.0] * 5), "motion.q0",
                 ["has 5 entries", "Nx*Ny = 3*4 = 12"], id="q0-wrong-length"),
    pytest.param(with_(T, motion__qd0=[0.0] * 11 + [math.nan]), "motion.qd0[11]",
                 ["not finite"], id="qd0-nan"),
    pytest.param(with_(T, motion={"type": "free", "Omega0": True}), "motion.Omega0",
                 ["expected a number"], id="free-Omega0-bool"),
    # sections that the kind does not use
    pytest.param(with_(T, modal={"sigma": 1.0}), "modal", ['only kind = "modal" uses'],
                 id="modal-section-in-time-scene"),
    # modal scenes
    pytest.param(with_(M, modal__sigma=0.0), "modal.sigma", ["> 0"], id="modal-sigma-zero"),
    pytest.param(with_(M, modal__mu=DEL), "modal.mu", ["is missing", "(-1, 0.5)", "[plate]"],
                 id="modal-mu-missing"),
    pytest.param(with_(M, modal__gamma_range=DEL), "modal.gamma",
                 ["is missing", "gamma_range = [start, stop, n]"], id="modal-spins-missing"),
    pytest.param(with_(M, modal__gamma=[0.0, 1.0]), "modal.gamma_range",
                 ["give only one of gamma, gamma_range, Omega"], id="modal-spins-twice"),
    pytest.param(with_(M, modal__gamma_range=[0.0, 16.0]), "modal.gamma_range",
                 ["[start, stop, n]"], id="gamma_range-shape"),
    pytest.param(with_(M, modal__gamma_range=[0.0, 16.0, 161.0]), "modal.gamma_range[2]",
                 ["expected an integer", "2..100000"], id="gamma_range-float-n"),
    pytest.param(with_(M, modal__gamma_range=[5.0, 1.0, 10]), "modal.gamma_range[1]",
                 ["0 <= start < stop"], id="gamma_range-reversed"),
    pytest.param(with_(M, modal__gamma_range=DEL, modal__gamma=[0.0, 2.0, 1.0]),
                 "modal.gamma[2]", ["strictly increasing"], id="gamma-not-increasing"),
    pytest.param(with_(M, modal__gamma_range=DEL, modal__gamma=[-1.0, 2.0]), "modal.gamma[0]",
                 ["in [0, 1e+06]"], id="gamma-negative"),
    pytest.param(with_(M, modal__n_freq=36), "modal.n_freq", ["1..35", "J = Nx*Ny = 35"],
                 id="n_freq-above-J"),
    pytest.param(with_(M, modal__track="macc"), "modal.track", ["did you mean 'mac'?"],
                 id="track-typo"),
    pytest.param(with_(M, modal__gamma_range=DEL, modal__Omega=[0.0, 10.0]), "modal.Omega",
                 ["needs a dimensional [plate]"], id="Omega-without-plate"),
    pytest.param(with_(M, plate=dict(PLATE)), "modal.sigma", ["conflicts with [plate]"],
                 id="sigma-and-plate"),
    pytest.param(with_(M, hub={"R": 1.0}), "modal.delta", ["conflicts with hub.R"],
                 id="delta-and-hub-R"),
    pytest.param(with_(M, modal__delta=DEL, hub={"R": 1.0}), "hub.R",
                 ["needs a dimensional [plate]"], id="hub-R-without-plate"),
    pytest.param(with_(M, motion={"type": "free"}), "motion",
                 ['kind = "modal" does not use'], id="motion-in-modal-scene"),
    pytest.param(with_(M, modal=DEL), "modal", ["is missing", "gamma"],
                 id="modal-section-missing"),
    # beam scenes: [beam] instead of [plate], Nx only
    pytest.param(with_(B, plate=dict(PLATE)), "beam", ["conflicts with [plate]",
                 "exactly one flexible body"], id="beam-and-plate"),
    pytest.param(with_(T, plate=DEL), "plate.a", ["is missing", "or describe a beam with a [beam]"],
                 id="no-body-suggests-beam"),
    pytest.param(with_(B, beam__EI=DEL), "beam.EI", ["is missing", "bending stiffness EI",
                 "> 0"], id="beam-missing-EI"),
    pytest.param(with_(B, beam__L=0.0), "beam.L", ["out of range", "beam length L [m]", "> 0"],
                 id="beam-zero-L"),
    pytest.param(with_(B, beam__rhoA=-1.2), "beam.rhoA", ["out of range", "> 0"],
                 id="beam-negative-rhoA"),
    pytest.param(with_(B, beam__EI=math.inf), "beam.EI", ["not finite", "> 0"],
                 id="beam-inf-EI"),
    pytest.param(with_(B, beam__L=math.nan), "beam.L", ["not finite"], id="beam-nan-L"),
    pytest.param(with_(B, beam__EI="1.4e4"), "beam.EI", ["expected a number", "got a string"],
                 id="beam-string-EI"),
    pytest.param(with_(B, beam__rhoa=1.2), "beam.rhoa", ["did you mean 'rhoA'?"],
                 id="beam-key-case"),
    pytest.param(with_(B, beam__a=10.0), "beam.a", ["belongs in [plate]"],
                 id="plate-key-in-beam"),
    pytest.param(with_(T, plate__L=1.0), "plate.L", ["belongs in [beam]"],
                 id="beam-key-in-plate"),
    pytest.param(with_(B, beam=5), "beam", ["expected a section [beam]"],
                 id="beam-not-table"),
    pytest.param(with_(B, modes__Ny=4), "modes.Ny", ["not allowed with a [beam]", "Ny = 1"],
                 id="beam-Ny-4"),
    pytest.param(with_(B, modes__Ny=1.0), "modes.Ny", ["expected an integer"],
                 id="beam-Ny-float"),
    pytest.param(with_(B, modes__Nx=DEL), "modes.Nx", ["is missing", "1..12"],
                 id="beam-missing-Nx"),
    pytest.param(with_(B, motion__q0=[0.0] * 4), "motion.q0", ["Nx*Ny = 5*1 = 5"],
                 id="beam-q0-wrong-length"),
    pytest.param(with_(B, model__effects=list(effects_of_order("hoc"))), "model.effects[10]",
                 ["is not an effect of a beam", "foreshortening_inertia_x"],
                 id="plate-effect-in-beam"),
    pytest.param(with_(M, beam={"L": 1.0, "rhoA": 1.0, "EI": 1.0}), "beam",
                 ['only kind = "time" uses'], id="beam-in-modal-scene"),
]


@pytest.mark.parametrize("scene, field, needles", BAD)
def test_bad_scene_is_rejected_readably(scene, field, needles):
    with pytest.raises(SceneError) as info:
        scene_from_dict(scene, source=SOURCE)
    err = info.value
    assert type(err) is SceneError and isinstance(err, ValueError)
    assert err.field == field, str(err)
    text = str(err)
    assert "\n" not in text
    assert text.startswith(f"{SOURCE}: {field} ")
    for needle in needles:
        assert needle in text, f"{needle!r} not in {text!r}"


def test_at_least_35_distinct_bad_cases():
    ids = [p.id for p in BAD]
    assert len(set(ids)) == len(ids) >= 35


def test_example_message_from_the_brief():
    with pytest.raises(SceneError) as info:
        scene_from_dict(with_(T, plate__mu=0.7), source=SOURCE)
    assert str(info.value) == ("scenes/x.toml: plate.mu = 0.7 is out of range: "
                               "Poisson ratio mu must be in (-1, 0.5)")
    assert info.value.source == SOURCE and info.value.value == 0.7


def test_only_the_first_error_is_reported_in_a_fixed_order():
    scene = with_(T, plate__mu=0.9, plate__a=-1.0, time__t_end=0.0, modes__Nx=99)
    for _ in range(3):
        with pytest.raises(SceneError) as info:
            scene_from_dict(copy.deepcopy(scene), source=SOURCE)
        assert info.value.field == "plate.a"  # [plate] before [modes] and [time]; a before mu


# ---------------------------------------------------------------------------
# Files: missing, directory, unreadable, not UTF-8, malformed TOML
# ---------------------------------------------------------------------------


def write(tmp_path: Path, text, name="s.toml") -> Path:
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


@pytest.mark.parametrize("text, line, column, needle", [
    pytest.param("[plate]\na = 1.0\nb = \n", 3, 5, "Invalid value", id="missing-value"),
    pytest.param("[plate]\na = 1.0\na = 2.0\n", 3, 8, "Cannot overwrite", id="duplicate-key"),
    pytest.param("[plate\na = 1.0\n", 1, 7, "Expected ']'", id="unclosed-header"),
    pytest.param('[scene]\nname = "x\n', 2, 10, "", id="unterminated-string"),
])
def test_malformed_toml_reports_line_and_column(tmp_path, text, line, column, needle):
    path = write(tmp_path, text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    err = info.value
    assert err.field is None and (err.line, err.column) == (line, column)
    assert str(err).startswith(f"{path}: line {line}, column {column}: invalid TOML: ")
    assert needle in str(err) and "\n" not in str(err)


def test_missing_file_suggests_a_close_name(tmp_path):
    write(tmp_path, "", "spinup_hoc.toml")
    with pytest.raises(SceneError) as info:
        load_scene(tmp_path / "spinup_hocc.toml")
    assert info.value.field is None
    assert "no such scene file" in str(info.value)
    assert f"did you mean '{tmp_path / 'spinup_hoc.toml'}'?" in str(info.value)


def test_directory_instead_of_file(tmp_path):
    (tmp_path / "d.toml").mkdir()
    with pytest.raises(SceneError, match="is a directory, not a scene file"):
        load_scene(tmp_path / "d.toml")


def test_unreadable_file(tmp_path, monkeypatch):
    path = write(tmp_path, "[scene]\n")

    def deny(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", deny)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value) == f"{path}: cannot be read: Permission denied"


def test_not_utf8(tmp_path):
    with pytest.raises(SceneError, match="is not UTF-8 text"):
        load_scene(write(tmp_path, b"\xff\xfe[scene]\n"))


# ---------------------------------------------------------------------------
# Output directory: checked, never created at load time
# ---------------------------------------------------------------------------


def test_output_dir_under_a_file(tmp_path):
    blocker = write(tmp_path, "x", "blocker")
    with pytest.raises(SceneError) as info:
        scene_from_dict(with_(T, output__dir=str(blocker / "out")), source=SOURCE)
    assert info.value.field == "output.dir"
    assert "is a file, not a directory" in str(info.value)


def test_output_dir_that_is_a_file(tmp_path):
    blocker = write(tmp_path, "x", "blocker")
    with pytest.raises(SceneError, match="exists and is not a directory"):
        scene_from_dict(with_(T, output__dir=str(blocker)), source=SOURCE)


def test_output_dir_not_writable(tmp_path, monkeypatch):
    real_access = os.access

    def access(path, mode, **kw):
        return False if Path(path) == tmp_path else real_access(path, mode, **kw)

    monkeypatch.setattr(os, "access", access)
    with pytest.raises(SceneError) as info:
        scene_from_dict(with_(T, output__dir=str(tmp_path / "a" / "b")), source=SOURCE)
    assert info.value.field == "output.dir"
    assert f"nearest existing parent {tmp_path} is not writable" in str(info.value)


def test_loading_creates_no_directory(tmp_path):
    target = tmp_path / "new" / "deeper"
    scene = scene_from_dict(with_(T, output__dir=str(target)))
    assert scene.output.dir == target and not (tmp_path / "new").exists()


# ---------------------------------------------------------------------------
# Good scenes
# ---------------------------------------------------------------------------


SHIPPED = sorted(p for p in SCENE_DIR.glob("*.toml") if not p.stem.startswith("sweep_"))   # sweeps: test_sweep.py


def test_the_paper_scenes_are_shipped():
    assert PAPER_SCENES <= {p.stem for p in SHIPPED}


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scene_loads_and_round_trips(path):
    scene = load_scene(path)
    assert isinstance(scene, Scene) and scene.name == path.stem
    assert path.read_text().startswith("# Fang & Zhang 2016, ")  # says what it reproduces
    assert scene_from_dict(scene.to_dict()) == scene
    json.dumps(scene.to_dict())


@pytest.mark.parametrize("stem", ["spinup_hoc", "spinup_foac", "spinup_zero", "torque5_hoc",
                                  "torque5_foac", "torque60_hoc", "torque60_foac"])
def test_paper_time_scenes_match_spec_section_4(stem):
    s = load_scene(SCENE_DIR / f"{stem}.toml")
    assert s.plate.a == 1.0 and s.plate.b == 0.5 and s.plate.h == 0.0025
    assert s.plate.rho == 3000.0 and s.plate.E == 70e9 and s.plate.mu == 0.3
    assert s.hub.R == 0.0 and s.hub.J_oh == 0.0 and (s.modes.Nx, s.modes.Ny) == (3, 4)
    assert s.order == stem.split("_")[1] and s.effects == effects_of_order(s.order)
    m = s.motion
    if stem.startswith("spinup"):
        assert (m.type, m.Omega_s, m.T, s.time.t_end) == ("spinup", 20.0, 5.0, 10.0)
    else:
        tau0 = float(stem[len("torque"):].split("_")[0])
        assert (m.type, m.tau0, m.T, s.time.t_end) == ("torque_pulse", tau0, 2.0, 6.0)


def test_paper_modal_scenes():
    t1 = load_scene(SCENE_DIR / "table1_modal.toml").modal
    assert (t1.sigma, t1.mu, t1.delta, t1.gamma, t1.n_freq) == (1.0, 0.3, 0.0, (0.0, 1.0, 2.0), 5)
    f6 = load_scene(SCENE_DIR / "fig6_veering.toml")
    assert (f6.modes.Nx, f6.modes.Ny, f6.modal.delta, f6.modal.n_freq) == (5, 7, 2.0, 8)
    assert len(f6.modal.gamma) == 161 and f6.modal.gamma[0] == 0.0 and f6.modal.gamma[-1] == 16.0
    assert f6.modal.gamma[144] == 14.4 and f6.modal.gamma[145] == 14.5


def test_good_time_dict_round_trips_and_fills_defaults():
    scene = scene_from_dict(good_time())
    assert scene_from_dict(scene.to_dict()) == scene
    assert scene.effects == effects_of_order("hoc")
    assert scene.integrator.max_step == 0.0 and scene.output.dir == Path("out/good")
    assert scene.motion.q0 == (0.0,) * 12 and scene.motion.theta0 == 0.0
    assert scene.motion.drive == "speed" and scene.modal is None


def test_good_beam_dict_round_trips():
    scene = scene_from_dict(good_beam())
    assert scene.plate is None and scene.body is scene.beam
    assert (scene.beam.L, scene.beam.rhoA, scene.beam.EI) == (10.0, 1.2, 1.4e4)
    assert (scene.modes.Nx, scene.modes.Ny) == (5, 1) and scene.motion.q0 == (0.0,) * 5
    assert scene_from_dict(scene.to_dict()) == scene
    assert scene_from_dict(with_(B, modes__Ny=1)) == scene  # Ny = 1 may be written
    # a beam has no lateral foreshortening v_c: its hoc model has every hoc effect but that one
    assert scene.effects == tuple(e for e in effects_of_order("hoc") if e != "foreshortening_inertia_y")
    json.dumps(scene.to_dict())


def test_good_modal_dicts_round_trip():
    for d in (good_modal(),
              with_(M, modal__sigma=DEL, modal__mu=DEL, modal__delta=DEL, plate=dict(PLATE),
                    hub={"R": 0.3}, modal__gamma_range=DEL, modal__Omega=[0.0, 5.0, 10.0])):
        scene = scene_from_dict(d)
        assert scene_from_dict(scene.to_dict()) == scene and scene.motion is None


def test_dimensional_modal_scene_resolves_sigma_delta_gamma():
    d = with_(M, modal__sigma=DEL, modal__mu=DEL, modal__delta=DEL, plate=dict(PLATE),
              hub={"R": 0.3}, modal__gamma_range=DEL, modal__Omega=[0.0, 10.0])
    scene = scene_from_dict(d)
    plate = scene.plate
    assert scene.modal.sigma == 2.0 and scene.modal.delta == pytest.approx(0.3)
    assert scene.modal.gamma[1] == pytest.approx(10.0 * plate.T_star)
    assert plate.T_star == pytest.approx(math.sqrt(3000 * 0.0025 / plate.D))


def test_ints_are_accepted_where_floats_are_expected():
    scene = scene_from_dict(with_(T, plate__a=1, plate__E=70_000_000_000, time__t_end=10))
    assert type(scene.plate.a) is float and scene.plate.a == 1.0
    assert type(scene.time.t_end) is float


def test_explicit_effect_subset_is_resolved_in_catalog_order():
    core = [n for n, e in EFFECTS.items() if e.core and e.order != "exact"]     # the plate's core
    scene = scene_from_dict(with_(T, model__order="foac",
                                  model__effects=["centrifugal_stiffening"] + core[::-1]))
    assert scene.effects == tuple(n for n in EFFECTS if n in core or n == "centrifugal_stiffening")
    assert "spin_softening" not in scene.effects
    assert scene_from_dict(scene.to_dict()) == scene


def test_default_name_is_the_file_stem(tmp_path):
    d = good_time()
    del d["scene"]["name"]
    text = "\n".join(f"[{s}]\n" + "\n".join(f"{k} = {json.dumps(v)}" for k, v in t.items())
                     for s, t in d.items())
    scene = load_scene(write(tmp_path, text, "my_study.toml"))
    assert scene.name == "my_study" and scene.output.dir == Path("out/my_study")


def test_motion_initial_speed_and_family():
    spin = scene_from_dict(good_time()).motion
    assert spin.Omega0 == 0.0 and spin.prescribed and spin.drive == "speed"
    table = scene_from_dict(with_(T, motion={"type": "speed_table", "t": [0.0, 2.0],
                                             "Omega": [1.0, 5.0]})).motion
    assert table.Omega0 == 1.0
    free = scene_from_dict(with_(T, motion={"type": "free", "Omega0": 2.0})).motion
    assert free.drive == "free" and free.Omega0 == 2.0


# ---------------------------------------------------------------------------
# CLI contract and error classes
# ---------------------------------------------------------------------------


def test_a_bad_scene_is_one_line_on_stderr_and_exit_2(tmp_path, capsys):
    """The command line's contract for bad input (runtime.cli.main)."""
    import tomli_w

    from runtime.cli.main import main
    path = tmp_path / "x.toml"
    path.write_text(tomli_w.dumps(with_(T, modes__Nx=13)))
    status = main(["explain", str(path)])
    out, err = capsys.readouterr()
    assert status == 2 and out == ""
    assert err == (f"error: {path}: modes.Nx = 13 is out of range: number of modes "
                   "along x Nx must be an integer in 1..12\n")


def test_error_classes():
    assert issubclass(SceneError, ValueError)
    assert issubclass(KernelBuildError, RuntimeError)
    err = SceneError("is missing: x", field="plate.a", source="f.toml")
    assert str(err) == "f.toml: plate.a is missing: x"
    again = pickle.loads(pickle.dumps(err))
    assert str(again) == str(err) and again.field == "plate.a"
    valued = pickle.loads(pickle.dumps(SceneError("is bad", "plate.mu", "f.toml", 0.7)))
    assert str(valued) == "f.toml: plate.mu = 0.7 is bad"
