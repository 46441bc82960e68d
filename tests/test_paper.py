"""The paper reproduced: the report's numbers against the paper's printed
values (runtime/studies/paper/values.py) with the report's own criteria, and the
figures and commands a reader uses (compare, modes).  The report runs in its
quick mode (time scenes cut short after the features the paper quotes); the
full `make paper` is not run here."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from runtime.studies.paper import report as P
from runtime.studies.paper import values as PV
from runtime.vibration.modal import modal
from runtime.scene.scene import load_scene

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "runtime", *args], cwd=cwd, capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))


#: the module fixtures below are built once: these tests share one pytest-xdist worker
pytestmark = pytest.mark.xdist_group("test_paper")


@pytest.fixture(scope="module")
def report():
    return P.paper_report(quick=True, jobs=2)


def test_table1_rounds_to_every_printed_digit(report):
    for gamma, printed in PV.TABLE1.items():
        for k, p in enumerate(printed):
            row = report.row("table1", f"gamma = {gamma:g}, mode {k + 1}")
            assert row.paper == p.text and row.agrees is True
            assert abs(row.value - p.value) <= p.half_ulp
            digits = len(p.text.split(".")[1])
            assert f"{row.value:.{digits}f}" == p.text          # rounds to the printed number


def test_peak_deflections_are_about_the_quoted_ones(report):
    for section, key in (("fig2", "fig2"), ("fig3a", "fig3a"), ("fig3b", "fig3b")):
        row = report.row(section, "peak, hoc")
        quoted = PV.PEAKS[key]
        assert row.paper_value == quoted.value
        assert abs(row.value / quoted.value - 1) <= P.ABOUT_REL and row.agrees is True
    assert report.row("fig2", "peak, hoc").value == pytest.approx(0.0515, abs=5e-4)
    assert report.row("fig3a", "peak, hoc").value == pytest.approx(0.0294, abs=5e-4)
    assert report.row("fig3b", "peak, hoc").value == pytest.approx(0.320, abs=5e-3)
    for section in ("fig2", "fig3a"):
        close = report.row(section, "hoc against foac")
        assert close.agrees is True and close.value < P.AGREE_CLOSE


def test_foac_diverges_hoc_stays_bounded_and_the_free_phase_conserves(report):
    foac = report.row("fig3b", "foac diverges")
    assert foac.agrees is True and 0.1 < foac.value < 0.2
    assert report.row("fig3b", "hoc stays bounded").agrees is True
    drift = report.row("fig4", "T + U in the free phase")
    assert drift.agrees is True and drift.value < 1e-7
    assert report.row("fig4", "power balance").value < 1e-9
    ratio = report.row("fig5", "peak, plate / beam")
    assert ratio.agrees is True and ratio.value == pytest.approx(0.919, abs=0.005)


def test_veering_and_shape_swaps_as_the_paper_says(report):
    for modes, kind, printed in PV.VEERING:
        row = report.row("fig6", f"modes {modes[0]}-{modes[1]}")
        assert row.agrees is True and abs(row.value - printed.value) <= P.ABOUT_GAMMA and kind in row.rotplate
    assert report.row("fig6", "transitive 8, 7, 6").agrees is True
    assert report.row("fig6", "interacting 4, 5, 6").agrees is True
    for mode, gamma, shape in PV.SHAPE_SWAPS:
        assert report.row("fig7_10", f"mode {mode} at gamma = {gamma:g}").agrees is True


def test_every_comparison_agrees_and_the_criteria_can_fail(report):
    assert report.disagreements == [] and sum(r.agrees is not None for r in report.rows) >= 35
    # a paper value one unit off in its last digit is reported as a disagreement
    res = modal(load_scene(ROOT / "scenes" / "table1_modal.toml"))
    wrong = PV.Printed("3.5038", "-", PV.TABLE1[1.0][0].source)
    saved = PV.TABLE1[1.0]
    try:
        PV.TABLE1[1.0] = (wrong,) + saved[1:]
        rows = P._table1(res).rows
    finally:
        PV.TABLE1[1.0] = saved
    assert rows[0].agrees is False and "**no**" in rows[0].cells()
    off = P._about("fig3b", "peak, hoc", PV.Printed("0.25", "m", PV.PEAKS["fig3b"].source, about=True), 0.3203)
    assert off.agrees is False


def test_report_files_and_numbers_on_disk(report, tmp_path):
    names = report.write(tmp_path / "r")
    md = (tmp_path / "r" / "report.md").read_text()
    for s in report.sections:
        assert f"## {s.title}" in md
    linked = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert set(linked) == set(report.figures) and all((tmp_path / "r" / n).stat().st_size > 10_000 for n in linked)
    for k in (2, 4, 5, 6, 7, 8, 9):
        assert any(n.startswith(f"fig{k}") for n in linked), k
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["kind"] == "paper" and summary["quick"] is True and summary["disagreements"] == []
    t1 = [r for r in summary["rows"] if r["section"] == "table1"]
    assert [r["paper"] for r in t1] == [p.text for g in (1.0, 2.0) for p in PV.TABLE1[g]]
    assert "Quick mode" in md and "wall time" in md and report.made["machine"]["cores"] >= 1
    assert "summary.json" in names
    # the docs copy links its figures relative to itself
    report.write_docs(tmp_path / "docs" / "paper.md", tmp_path / "docs" / "figures" / "paper")
    doc = (tmp_path / "docs" / "paper.md").read_text()
    for n in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", doc):
        assert n.startswith("figures/paper/") and (tmp_path / "docs" / n).exists()


def test_paper_command_writes_the_report_and_replaces_its_docs_copy(tmp_path):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "paper.md").write_text("an older report\n")
    p = _cli("paper", "--quick", "--jobs", "1", "--format", "svg", "--out", str(tmp_path / "o"),
             "--docs", str(docs / "paper.md"))
    assert p.returncode == 0, p.stderr
    assert "comparisons agree" in p.stdout and "does not agree" not in p.stdout
    md = (docs / "paper.md").read_text()
    assert md.startswith("# Fang & Zhang 2016") and "figures/paper/fig6.svg" in md
    assert (docs / "figures" / "paper" / "fig6.svg").read_bytes().startswith(b"<?xml")
    assert (tmp_path / "o" / "report.md").exists() and "rotplate paper --quick" in md


def test_paper_command_checks_its_output_before_any_work(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    p = _cli("paper", "--out", str(f))
    assert p.returncode == 2 and "not a directory" in p.stderr and "Traceback" not in p.stderr
    p = _cli("paper", "--out", str(tmp_path / "o"), "--docs", str(tmp_path))
    assert p.returncode == 2 and "--docs" in p.stderr and not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------
# compare and modes


def test_compare_overlays_any_time_scenes(tmp_path):
    sets = ["--set", "time.t_end=0.3", "--set", "time.n_out=61", "--set", "modes.Nx=3", "--set", "modes.Ny=3"]
    p = _cli("compare", "scenes/torque60_hoc.toml", "scenes/torque60_foac.toml", *sets, "--out", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    assert "torque60_foac: diverged" in p.stdout and "against torque60_hoc" in p.stdout
    s = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert [r["status"] for r in s["runs"]] == ["ok", "diverged"] and s["differences"][0]["against"] == "torque60_hoc"
    assert 0.1 < s["runs"][1]["t_stop"] < 0.2
    assert (tmp_path / "c" / "tip.png").stat().st_size > 10_000
    assert load_scene(tmp_path / "c" / "scene_2_torque60_foac.toml").order == "foac"
    assert _cli("compare", "scenes/torque5_hoc.toml", "--out", str(tmp_path / "x")).returncode == 2


def test_compare_overlays_the_orders_of_one_scene(tmp_path):
    """--orders runs one scene in each order: at 60 N m the exact order is about 10 %
    below hoc at the same modes and time; at 5 N m they agree to 0.1 %."""
    sets = ["--set", "time.t_end=0.6", "--set", "time.n_out=121"]
    p = _cli("compare", "scenes/torque60_hoc.toml", "--orders", "hoc,exact", *sets, "--out", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert [r["scene"] for r in s["runs"]] == ["torque60_hoc", "torque60_exact"]
    d = s["differences"][0]
    assert d["against"] == "torque60_hoc" and 0.85 < d["peak_ratio"] < 0.95
    assert load_scene(tmp_path / "c" / "scene_2_torque60_exact.toml").order == "exact"
    p = _cli("compare", "scenes/torque5_hoc.toml", "--orders", "hoc,exact", "--set", "time.t_end=2",
             "--set", "output.plots=false", "--out", str(tmp_path / "s"))
    assert p.returncode == 0, p.stderr
    d = json.loads((tmp_path / "s" / "summary.json").read_text())["differences"][0]
    assert abs(d["peak_ratio"] - 1) < 1e-3
    # bad orders, and a scene an order does not fit: one line, exit 2, nothing written
    p = _cli("compare", "scenes/torque5_hoc.toml", "--orders", "hoc,exactly", "--out", str(tmp_path / "x"))
    assert p.returncode == 2 and "--orders" in p.stderr and "Traceback" not in p.stderr
    p = _cli("compare", "scenes/torque5_tip_damped_hoc.toml", "--orders", "hoc,exact", "--out", str(tmp_path / "y"))
    assert p.returncode == 2 and "model.order" in p.stderr and not (tmp_path / "y").exists()


def test_tip_figure_labels_a_beam_and_marks_a_stop():
    from runtime.transient.simulate import simulate
    from runtime.plots.time import tip_figure
    beam = simulate(load_scene(ROOT / "scenes" / "fig5_beam.toml", changes={"time.t_end": 0.2, "time.n_out": 21}))
    foac = simulate(load_scene(ROOT / "scenes" / "torque60_foac.toml", changes={"time.t_end": 0.3, "time.n_out": 31}))
    ax = tip_figure([beam]).axes[0]
    assert "w(L)" in ax.get_ylabel() and "w(a, b/2)" not in ax.get_ylabel()
    fig = tip_figure([foac], ylim=(-0.01, 0.05))
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert any("diverged" in t and "off scale" in t for t in texts), texts


def test_modes_prints_the_frequency_table(tmp_path):
    p = _cli("modes", "scenes/table1_modal.toml", "--out", str(tmp_path / "m"))
    assert p.returncode == 0, p.stderr
    for p_ in PV.TABLE1[1.0] + PV.TABLE1[2.0]:
        digits = len(p_.text.split(".")[1])
        assert any(f"{float(c):.{digits}f}" == p_.text for line in p.stdout.splitlines() if line.startswith("| 1 |")
                   or line.startswith("| 2 |") for c in line.strip("|").split("|")[1:]), p_.text
    assert "no veering events" in p.stdout and "| modes | gamma |" not in p.stdout


def test_loci_of_a_dimensional_scene_in_hz_against_rpm_and_complete_legend(tmp_path):
    from runtime.plots.modal import plot_loci
    dim = tmp_path / "dim.toml"
    dim.write_text('[scene]\nname = "dim"\nkind = "modal"\n[plate]\na = 1.0\nb = 0.5\nh = 0.0025\nrho = 3000.0\n'
                   'E = 70e9\nmu = 0.3\n[modes]\nNx = 3\nNy = 3\n[modal]\nOmega = [0.0, 10.0, 20.0]\nn_freq = 4\n')
    res = modal(load_scene(dim))
    ax = plot_loci(res).axes[0]
    assert "rpm" in ax.get_xlabel() and "Hz" in ax.get_ylabel()
    x, y = ax.lines[0].get_data()
    assert x[-1] == pytest.approx(20.0 * 60 / (2 * np.pi)) and y[0] == pytest.approx(res.omega_sorted[0, 0]
                                                                                     / res.T_star / (2 * np.pi))
    fig6 = modal(load_scene(ROOT / "scenes" / "fig6_veering.toml"))
    labels = [t.get_text() for t in plot_loci(fig6).axes[0].get_legend().get_texts()]
    assert "mild veering" in labels and any("crossing" in t for t in labels)


def test_fig2_marks_a_divergence_at_its_time_not_where_it_leaves_the_axes():
    """The zero-order spin-up of Fig. 2 leaves the axes near t = 2 s and diverges at
    t = 3.34 s: the 'x' stands on the edge of the axes at 3.34 s, with its label."""
    from runtime.transient.simulate import simulate
    from runtime.plots.time import tip_figure
    zero = simulate(load_scene(ROOT / "scenes" / "spinup_zero.toml", changes={"time.t_end": 3.5, "time.n_out": 351}))
    assert zero.status == "diverged" and zero.t_stop == pytest.approx(3.34, abs=0.01)
    ylim = (-0.005, 0.07)                                  # the paper's axes: hoc's and foac's peaks
    ax = tip_figure([zero], ylim=ylim).axes[0]
    (cross,) = [line for line in ax.lines if line.get_marker() == "x"]
    assert cross.get_xdata()[0] == pytest.approx(zero.t_stop) and cross.get_ydata()[0] == ylim[1]
    leaves = float(zero.t[np.argmax(zero.tip > ylim[1])])
    assert leaves < zero.t_stop - 1.0
    (label,) = [a for a in ax.texts if a.get_text().startswith("diverged")]
    assert label.xy == (pytest.approx(zero.t_stop), ylim[1])
    assert f"t = {zero.t_stop:.3g} s" in label.get_text() and f"off scale from t = {leaves:.3g} s" in label.get_text()


def test_free_phase_figure_shows_the_envelope_a_zoom_and_the_drift():
    """Half a second of free rotation after the 60 N m pulse: the envelope has one step
    per two periods of U, the zoom its first three periods sample by sample."""
    from runtime.transient.simulate import simulate
    from runtime.plots.time import ENVELOPE_PERIODS, ZOOM_PERIODS, free_phase_figure
    r = simulate(load_scene(ROOT / "scenes" / "torque60_hoc.toml",
                            changes={"time.t_end": 2.5, "time.n_out": 834, "model.check_modes": False}))
    envelope, zoom, drift = free_phase_figure(r, r.free_from).axes
    free = r.t >= r.free_from
    period = 0.057                                         # U's oscillation (twice the plate's frequency)
    steps = [p for p in envelope.patches if p.get_label().startswith("U: mean")]
    (u_mean,) = steps
    values, edges, _ = u_mean.get_data()
    assert edges[0] == r.t[free][0] and edges[-1] == r.t[-1]
    assert np.diff(edges)[:-1] == pytest.approx(ENVELOPE_PERIODS * period, rel=0.1)
    assert values == pytest.approx(0.5 * r.E[free][0], rel=0.1)        # U holds half the energy on average
    t_zoom = zoom.lines[0].get_xdata()
    assert t_zoom[0] == r.t[free][0] and t_zoom[-1] - t_zoom[0] == pytest.approx(ZOOM_PERIODS * period, rel=0.1)
    assert drift.get_xlim() == envelope.get_xlim() and "drift" in drift.get_ylabel()
