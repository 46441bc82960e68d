"""Scene format, effect selection and ``rotplate explain`` for the extensions.

A scene asks for an extension by its section ([hub] setting_angle, [tip],
[damping]); only then is the extended structure used, and only the effects of
the families it asks for, minus those that vanish for its values, are
generated, compiled and evaluated.  The paper's scenes are untouched.
"""
from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import pytest

from derive.effects import EFFECTS, FAMILIES, effects_of_order
from runtime.model.configuration import Configuration
from runtime.model.equations import equations
from runtime.model.parts import Damping, Hub, Plate, Tip, setting_axis
from runtime.plumbing.errors import SceneError
from runtime.studies.cost.ladder import Config, configure
from runtime.scene.scene import load_scene, scene_from_dict

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"
PAPER = ("spinup_hoc", "spinup_foac", "spinup_zero", "torque5_hoc", "torque5_foac", "torque60_hoc",
         "torque60_foac", "fig5_plate", "fig5_beam", "beam_kane_zero", "beam_kane_foac", "beam_kane_hoc")


def _time_scene(**extra) -> dict:
    d = {"scene": {"name": "x", "kind": "time"},
         "plate": {"a": 1.0, "b": 0.5, "h": 0.0025, "rho": 3000.0, "E": 70e9, "mu": 0.3},
         "hub": {"R": 0.0, "J_oh": 0.0}, "modes": {"Nx": 3, "Ny": 4}, "model": {"order": "hoc"},
         "motion": {"type": "spinup", "Omega_s": 20.0, "T": 5.0}, "time": {"t_end": 1.0},
         "output": {"plots": False}}
    for k, v in extra.items():
        d.setdefault(k, {}).update(v)
    return d


@pytest.mark.parametrize("name", PAPER)
def test_paper_scenes_keep_the_paper_structure_and_effects(name):
    s = load_scene(SCENES / f"{name}.toml")
    assert s.tip is None and s.damping is None and s.hub.setting_angle == 0.0
    assert s.configuration.structure() == s.body.structure
    have = set(equations(s.body.structure)["effects"])
    assert s.effects == tuple(e for e in effects_of_order(s.order) if e in have)
    assert not any(EFFECTS[e].family for e in s.effects)


def test_the_model_orders_alone_are_the_papers():
    for order in ("zero", "foac", "hoc"):
        assert not any(EFFECTS[e].family for e in effects_of_order(order))
    # every effect but the exact order's own (which act on the exact structures alone)
    own = {n for n, e in EFFECTS.items() if e.order == "exact"}
    assert own and set(effects_of_order("hoc", FAMILIES)) == set(EFFECTS) - own


def test_effects_follow_the_sections_and_vanishing_terms_are_left_out():
    s = scene_from_dict(_time_scene(hub={"setting_angle": 90.0}))
    assert {"width_centrifugal_stiffening", "width_rigid_inertia"} <= set(s.effects)
    assert not {"spin_softening", "rigid_elastic_coupling", "centrifugal_twist"} & set(s.effects)
    assert not any(EFFECTS[e].family in ("tip", "damping") for e in s.effects)
    s = scene_from_dict(_time_scene(hub={"setting_angle": 30.0}))
    assert {"spin_softening", "centrifugal_twist", "centrifugal_twist_foreshortening"} <= set(s.effects)
    s = scene_from_dict(_time_scene(tip={"mass": 0.1}))           # beta = 0: no sin(beta) term
    assert not any(EFFECTS[e].family == "setting_angle" for e in s.effects)
    assert "tip_inertia" in s.effects and "tip_rotary_inertia" not in s.effects
    s = scene_from_dict(_time_scene(tip={"mass": 0.1, "inertia": 1e-3}, damping={"mass_proportional": 0.1},
                                    model={"order": "foac"}))
    assert {"tip_rotary_inertia", "tip_rotary_coupling", "mass_proportional_damping", "tip_mass_damping",
            "tip_rotary_damping", "tip_centrifugal_stiffening"} <= set(s.effects)
    assert "stiffness_proportional_damping" not in s.effects and "tip_foreshortening" not in s.effects
    s = scene_from_dict(_time_scene(damping={"stiffness_proportional": 0.0}))     # zero damping: paper model
    assert s.configuration.structure() == "plate"
    assert s.effects == tuple(effects_of_order("hoc"))


def test_round_trip_of_the_extension_sections():
    d = _time_scene(hub={"setting_angle": -20.0}, tip={"mass": 0.2, "inertia": 1e-4},
                    damping={"stiffness_proportional": 1e-3, "mass_proportional": 0.1})
    s = scene_from_dict(d)
    assert s.hub == Hub(setting_angle=-20.0) and s.tip == Tip(0.2, 1e-4) and s.damping == Damping(1e-3, 0.1)
    assert scene_from_dict(s.to_dict()) == s
    s90 = scene_from_dict(_time_scene(hub={"setting_angle": 90.0}))
    assert scene_from_dict(s90.to_dict()) == s90       # vanishing core effects may be left out


@pytest.mark.parametrize("section,table,field,text", [
    ("tip", {"inertia": 1.0}, "tip.mass", "is missing"),
    ("tip", {"mass": -1.0}, "tip.mass", "> 0"),
    ("tip", {"mass": 1.0, "inertia": -1.0}, "tip.inertia", ">= 0"),
    ("tip", {"mass": 1.0, "radius": 0.1}, "tip.radius", "not a known key"),
    ("damping", {"stiffness_proportional": -1e-3}, "damping.stiffness_proportional", ">= 0"),
    ("damping", {"mass_proportional": "a lot"}, "damping.mass_proportional", "number"),
    ("hub", {"setting_angle": 400.0}, "hub.setting_angle", "[-360, 360]"),
])
def test_bad_extension_values_are_one_line_errors(section, table, field, text):
    d = _time_scene()
    d[section] = dict(d.get(section, {}), **table) if section == "hub" else table
    with pytest.raises(SceneError) as e:
        scene_from_dict(d)
    msg = str(e.value)
    assert field in msg and text in msg and "\n" not in msg, msg


def test_an_extension_effect_needs_its_section():
    d = _time_scene(model={"effects": list(effects_of_order("zero")) + ["tip_inertia"]})
    with pytest.raises(SceneError, match=r"model.effects\[\d+\].*tip extension.*\[tip\] section"):
        scene_from_dict(d)
    d = _time_scene(tip={"mass": 0.1}, model={"order": "zero",
                                              "effects": list(effects_of_order("zero")) + ["tip_foreshortening"]})
    with pytest.raises(SceneError, match='not kept by order "zero"'):
        scene_from_dict(d)
    d = _time_scene(hub={"setting_angle": 45.0})
    d["beam"] = {"L": 1.0, "rhoA": 1.0, "EI": 1.0}
    del d["plate"]
    d["modes"] = {"Nx": 4}
    d["model"] = {"order": "foac", "effects": list(effects_of_order("foac")) + ["width_centrifugal_stiffening"]}
    with pytest.raises(SceneError, match="not an effect of a beam"):
        scene_from_dict(d)


def test_modal_scene_tip_and_damping_need_a_plate():
    d = {"scene": {"name": "m", "kind": "modal"}, "modes": {"Nx": 3, "Ny": 3},
         "modal": {"sigma": 1.0, "mu": 0.3, "gamma": [0.0, 1.0]}, "tip": {"mass": 0.1}}
    with pytest.raises(SceneError, match=r"tip.*needs a dimensional \[plate\]"):
        scene_from_dict(d)
    d = copy.deepcopy(d)
    del d["tip"]
    d["hub"] = {"setting_angle": 90.0}
    s = scene_from_dict(d)                                   # a setting angle is dimensionless
    assert "width_centrifugal_stiffening" in s.effects and "spin_softening" not in s.effects


def test_cost_ladder_keeps_the_extension_effects():
    s = load_scene(SCENES / "torque5_tip_damped_hoc.toml")
    for order in ("zero", "foac", "hoc"):
        c = configure(s, Config(order, 2, 2, "dop853", 1e-6))
        assert c.tip == s.tip and c.damping == s.damping
        assert c.effects == s.configuration.resolve(order).effects
        assert "tip_inertia" in c.effects and "stiffness_proportional_damping" in c.effects
    base = load_scene(SCENES / "torque5_hoc.toml")
    assert configure(base, Config("foac", 2, 2, "dop853", 1e-6)).effects == effects_of_order("foac")


def test_explain_shows_the_extensions_and_what_vanishes(tmp_path):
    out = subprocess.run([sys.executable, "-m", "runtime", "explain", str(SCENES / "spinup_flapwise_zero.toml")],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert "kernel variant plate_ext_" in out
    assert "setting angle beta = 90 deg" in out and "(0, 0, 1)" in out
    vanish = next(line for line in out.splitlines() if "vanishing for this scene" in line)
    assert "spin_softening" in vanish and "rigid_elastic_coupling" in vanish
    evaluated = out.split("effects evaluated:")[1].split("effects not generated")[0]
    assert "spin_softening" not in evaluated and "width_rigid_inertia" in evaluated
    out = subprocess.run([sys.executable, "-m", "runtime", "explain", str(SCENES / "torque5_tip_damped_hoc.toml")],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert "tip body at the free edge's midpoint: mass 0.2 kg" in out and "Rayleigh damping" in out
    assert "tip_psi_tip_psi" in out
    out = subprocess.run([sys.executable, "-m", "runtime", "explain", str(SCENES / "torque5_hoc.toml")],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert "kernel variant plate_hoc" in out and "extensions" not in out


def test_vanishing_is_exact_at_multiples_of_90_degrees():
    assert setting_axis(90.0) == (0.0, 1.0) and setting_axis(-90.0) == (0.0, -1.0)
    assert setting_axis(180.0) == (-1.0, 0.0) and setting_axis(360.0) == (1.0, 0.0)
    assert Hub(setting_angle=360.0).families() == ()
    assert Configuration(Plate(1.0, 0.5, 0.0025, 3000.0, 70e9, 0.3), Hub(setting_angle=360.0)).families == ()
    p = Plate(1.0, 0.5, 0.0025, 3000.0, 70e9, 0.3)
    r = Configuration(p, Hub(setting_angle=89.9)).resolve("hoc")
    assert r.dropped == ()                                     # nothing vanishes near 90


def test_the_beam_standing_for_a_plate_keeps_its_tip_and_damping():
    """Plate versus beam (docs/beam.md) with the extensions: the beam scene carries the
    plate scene's tip body and damping effects (the width's effects have no beam
    counterpart)."""
    from runtime.studies.compare import beam_scene_for
    s = load_scene(SCENES / "torque5_tip_damped_hoc.toml")
    b = beam_scene_for(s)
    assert b.tip == s.tip and b.damping == s.damping
    assert set(b.effects) == set(s.effects) - {"foreshortening_inertia_y"}
    assert b.configuration.structure() == "beam_ext"
