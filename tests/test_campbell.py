"""Campbell diagram (runtime.vibration.campbell, docs/modal.md section 9): MAC-tracked
curves named by mode family, engine-order lines and their crossings.

The crossings are checked against frequencies computed independently
(scipy.linalg.eigh of runtime.linear_model's SI matrices, Brent's method on
the sorted loci); the family names against the nodal lines of the shapes and
against what a veering does to them.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

import runtime
from runtime.plots.figures import figure_bytes
from runtime.plots.modal import plot_campbell, write_plots
from runtime.scene.scene import load_scene, scene_from_dict
from runtime.scene.sweep import load_sweep
from runtime.vibration.campbell import campbell, mode_families, sweep_campbell
from runtime.vibration.modal import modal, modal_problem, spin_analysis
from runtime.vibration.output import modal_files

REPO = Path(__file__).resolve().parents[1]

#: The paper's plate (scenes/sweep_campbell.toml): a = 1 m, b = 0.5 m, h = 2.5 mm, no hub.
PLATE = {"a": 1.0, "b": 0.5, "h": 0.0025, "rho": 3000.0, "E": 70e9, "mu": 0.3}
RPM_MAX = 3000.0


@pytest.fixture(scope="module")
def paper():
    """(scene, modal result, Campbell data) of the paper's plate from 0 to 3000 rpm, 5 x 7 modes."""
    Omega = np.linspace(0.0, RPM_MAX * math.pi / 30.0, 31).tolist()
    scene = scene_from_dict({"scene": {"name": "paper_plate", "kind": "modal"}, "plate": PLATE,
                             "hub": {"R": 0.0}, "modes": {"Nx": 5, "Ny": 7},
                             "modal": {"Omega": Omega, "n_freq": 8}})
    result = modal(scene)
    return scene, result, campbell(result)


def _independent_crossings(scene, n_max: int, n_loci: int) -> list[tuple[int, float, float]]:
    """``(order, rpm, Hz)`` where one of the n_loci lowest sorted frequencies of the SI
    linear model meets ``f = order * rpm / 60``: eigh on a grid of 301 speeds, Brent inside
    each bracket."""
    lm = runtime.linear_model(scene.configuration, 5, 7)

    def hz(Om: float) -> np.ndarray:
        lam = sla.eigh(lm.stiffness(Om), lm.M, eigvals_only=True, subset_by_index=[0, n_loci - 1])
        return np.sqrt(lam) / (2 * math.pi)

    grid = np.linspace(0.0, RPM_MAX * math.pi / 30.0, 301)
    F = np.array([hz(Om) for Om in grid])
    out = []
    for n in range(1, n_max + 1):
        for j in range(n_loci):
            d = F[:, j] - n * grid / (2 * math.pi)
            for i in np.flatnonzero(d[:-1] * d[1:] < 0):
                Om = brentq(lambda x: hz(x)[j] - n * x / (2 * math.pi), grid[i], grid[i + 1], xtol=1e-13)
                out.append((n, Om * 30.0 / math.pi, n * Om / (2 * math.pi)))
    return out


def test_crossings_agree_with_independent_eigh_and_brent(paper):
    """Every crossing of a tracked curve with an engine order is a crossing of a sorted
    locus of the SI model, and the other way round (the eight tracked curves stay the
    eight lowest): rpm and Hz to 1e-6 relative."""
    scene, result, data = paper
    assert result.tracked_index.max() < result.n_freq         # the tracked set is the sorted set
    ref = _independent_crossings(scene, max(data.orders), result.n_freq)
    assert len(data.crossings) == len(ref) > 20
    for c in data.crossings:
        assert c.frequency == pytest.approx(c.order * c.speed / 60.0, rel=1e-12)
        n, rpm, f = min((r for r in ref if r[0] == c.order), key=lambda r: abs(r[1] - c.speed))
        assert c.speed == pytest.approx(rpm, rel=1e-6) and c.frequency == pytest.approx(f, rel=1e-6), c
    # independently of the sweep, at a few speeds the curves are the SI model's frequencies
    lm = runtime.linear_model(scene.configuration, 5, 7)
    for i in (0, 12, 30):
        Om = scene.modal.Omega[i]
        nu = np.sqrt(sla.eigh(lm.stiffness(Om), lm.M, eigvals_only=True)[:8]) / (2 * math.pi)
        at = int(np.flatnonzero(data.on_grid)[i])
        got = np.sort([c.frequency[at] for c in data.curves])
        np.testing.assert_allclose(got, nu, rtol=1e-9)


def test_engine_orders_stay_inside_the_frame(paper):
    """Default orders: up to the first line that leaves through the top of the frame (at
    3000 rpm, 1P = 50 Hz and the curves reach 199 Hz: 1P..4P end on the right edge, 5P on
    the top); every crossing inside the frame; fewer orders give a subset."""
    _, result, data = paper
    assert data.dimensional and data.orders == (1, 2, 3, 4, 5)
    assert data.frequency_top == pytest.approx(1.05 * max(c.frequency.max() for c in data.curves))
    ends = {n: (s[-1], f[-1]) for n, s, f in data.lines}
    assert all(ends[n][0] == pytest.approx(RPM_MAX) for n in (1, 2, 3, 4))
    assert ends[5][1] == pytest.approx(data.frequency_top) and ends[5][0] < RPM_MAX
    assert all(0 < c.speed <= RPM_MAX and c.frequency <= data.frequency_top for c in data.crossings)
    assert [c.speed for c in data.crossings] == sorted(c.speed for c in data.crossings)
    low = campbell(result, n_max=2)
    assert low.orders == (1, 2)
    assert {(c.order, c.mode) for c in low.crossings} == {(c.order, c.mode) for c in data.crossings
                                                         if c.order <= 2}


def test_a_few_speeds_give_the_same_diagram(paper):
    """The crossings are roots of the curves, not of the grid: four speeds instead of 31
    give the same crossings (rpm and Hz to 1e-9) with the same families and orders."""
    scene, _, data = paper
    coarse = campbell(modal(scene.replace({"modal.Omega": [0.0, 60.0, 200.0, RPM_MAX * math.pi / 30.0]})))
    assert [(c.order, c.mode, c.family) for c in coarse.crossings] == \
        [(c.order, c.mode, c.family) for c in data.crossings]
    np.testing.assert_allclose([c.speed for c in coarse.crossings], [c.speed for c in data.crossings], rtol=1e-9)
    np.testing.assert_allclose([c.frequency for c in coarse.crossings], [c.frequency for c in data.crossings],
                               rtol=1e-9)


def test_families_of_known_modes_match_their_nodal_lines():
    """The paper's plate at rest: mode 1 is the 1st chordwise bending, the first mode whose
    shape is linear across the width (mode 2) the 1st twist, mode 3 the 2nd chordwise
    bending, the first quadratic-across one (mode 6) the 1st width bending; their nodal
    lines say the same (none; the centre line; one across the span; two along the span,
    reaching the tip symmetrically about the centre line)."""
    r = spin_analysis(modal_problem(5, 7, 2.0, 0.0, 0.3), [0.0, 1.0], 8, detect=False)
    width, rank, names = mode_families(r.problem, r.Y_sorted[0])
    assert list(names[:3]) == ["1st chordwise bending", "1st twist", "2nd chordwise bending"]
    assert list(width[:6]) == [1, 2, 1, 2, 1, 3] and names[5] == "1st width bending"
    assert names[3] == "2nd twist" and list(rank[:6]) == [1, 1, 2, 2, 3, 1]
    assert r.nodal_lines(1, 0.0) == []
    (twist,) = r.nodal_lines(2, 0.0)
    np.testing.assert_allclose(twist[:, 1], 0.5, atol=1e-9)                # zeta = 1/2
    (across,) = r.nodal_lines(3, 0.0)
    assert np.ptp(across[:, 1]) > 0.95 and np.ptp(across[:, 0]) < 0.1     # xi nearly constant
    tip = np.concatenate([line[np.isclose(line[:, 0], 1.0), 1] for line in r.nodal_lines(6, 0.0)])
    assert tip.size == 2 and tip.min() + tip.max() == pytest.approx(1.0) and tip.min() > 0.1   # two along


def test_a_tracked_curve_keeps_its_family_through_the_veering_region_of_fig6():
    """Fig. 6 plate (delta = 2), gamma 10..16: sorted loci 4 and 5 swap shapes at the abrupt
    4-5 veering (14.43) and so their families; the MAC-tracked curves keep theirs
    from 14 to 15.  At the mild 5-6 veering (13.5) the shapes of the two loci are
    exchanged gradually: the family of each changes inside gamma* +- w."""
    base = load_scene(REPO / "scenes" / "fig6_veering.toml")
    r = modal(base.replace({"modal.gamma": np.linspace(10.0, 16.0, 61).tolist()}))
    data = campbell(r)
    g = data.speed
    abrupt = next(e for e in r.events if e.modes == (4, 5))
    mild = next(e for e in r.events if e.modes == (5, 6))
    assert abrupt.kind == "abrupt" and mild.kind == "mild"
    before, after = (int(np.argmin(np.abs(r.gamma - x))) for x in (14.4, 14.5))
    _, _, sorted_names = mode_families(r.problem, r.Y_sorted)
    assert sorted_names[before, 3] == sorted_names[after, 4] != sorted_names[before, 4] == sorted_names[after, 3]
    window = (g >= 14.0) & (g <= 15.0)
    for k in r.tracked_index[before, :].tolist().index(3), r.tracked_index[before, :].tolist().index(4):
        fam = np.asarray(data.curves[k].families, dtype=object)
        assert set(fam[window]) == {sorted_names[before, r.tracked_index[before, k]]}
    at = int(np.argmin(np.abs(r.gamma - mild.gamma)))
    pair = [data.curves[r.tracked_index[at].tolist().index(k)] for k in (4, 5)]    # sorted loci 5 and 6
    i0, i1 = (int(np.argmin(np.abs(g - x))) for x in (mild.gamma - mild.exchange_width,
                                                       mild.gamma + mild.exchange_width))
    assert pair[0].families[i0] == pair[1].families[i1] != pair[1].families[i0] == pair[0].families[i1]


def test_campbell_files_of_a_dimensional_scene(paper):
    """``rotplate modes`` of a dimensional scene writes the crossings and the curves as CSV
    (columns name_unit, modes from 1) and campbell.<fmt> in the scene's format; the
    figure's bytes depend only on the data.  A dimensionless scene gets none of them."""
    scene, result, data = paper
    files = modal_files(result, plots=False)
    rows = list(csv.reader(io.StringIO(files["campbell_crossings.csv"].decode())))
    assert rows[0] == ["speed_rpm", "nu_Hz", "mode", "family", "engine_order"]
    assert len(rows) - 1 == len(data.crossings)
    for row, c in zip(rows[1:], data.crossings):
        assert (float(row[0]), float(row[1]), int(row[2]), row[3], int(row[4])) == \
            (pytest.approx(c.speed, rel=1e-14), pytest.approx(c.frequency, rel=1e-14), c.mode, c.family, c.order)
    curves = list(csv.reader(io.StringIO(files["campbell_curves.csv"].decode())))
    assert curves[0] == ["speed_rpm", "mode", "family", "nu_Hz"]
    assert len(curves) - 1 == 31 * 8 and {int(r[1]) for r in curves[1:]} == set(range(1, 9))
    assert curves[1][2] == "1st chordwise bending"
    figures = {}
    write_plots(result, ".", nodal={}, fmt="svg", campbell=data, writer=lambda path, b: figures.__setitem__(path.name, b))
    assert figures["campbell.svg"] == figure_bytes(plot_campbell(data), "svg")
    flat = modal_files(modal(load_scene(REPO / "scenes" / "table1_modal.toml")), plots=False)
    assert not any(name.startswith("campbell") for name in flat)


def test_the_sweeps_diagram_is_the_modal_sweep_over_its_spins():
    """sweep_campbell of scenes/sweep_campbell.toml: one tracked sweep over the 61 swept
    spins, whose curves at each spin are that point's own frequencies; a time-domain
    sweep has none."""
    sw = load_sweep(REPO / "scenes" / "sweep_campbell.toml")
    data = sweep_campbell(sw)
    assert int(data.on_grid.sum()) == 61 and data.speed[-1] == pytest.approx(RPM_MAX)
    for p in (sw.points[7], sw.points[45]):
        r = modal(p.scene)
        hz = r.dimensional(r.omega_sorted[-1]) / (2 * math.pi)
        at = int(np.flatnonzero(np.isclose(data.speed, p.scene.modal.Omega[0] * 30 / math.pi, rtol=1e-12))[0])
        np.testing.assert_allclose(np.sort([c.frequency[at] for c in data.curves]), hz, rtol=1e-12)
    assert sweep_campbell(load_sweep(REPO / "scenes" / "sweep_kane_divergence.toml")) is None
