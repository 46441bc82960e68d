"""Plate versus beam (Fang & Zhang 2016, Fig. 5; docs/physics.md section 4) and the beam studies.

Engineers often reduce a cantilever plate to a beam.  The paper compares its
high-order (``hoc``) plate with the high-order beam of Chen, Zhang & Hong
(2013) under the same torque pulse.  Both bodies come from the same derivation
(``derive/field.py``: ``plate()`` and ``beam()``) and share the x basis
``xi^2 T_r(2 xi - 1)``; the beam is the plate without its y direction.

Entry points:

``equivalent_beam(plate, stiffness="narrow") -> Beam``
    same length ``a``, mass per length ``rho h b`` and bending stiffness
    ``E b h^3 / 12`` ("narrow", the paper's and Chen et al.'s beam) or the
    plate's ``D b = E b h^3 / (12 (1 - mu^2))`` ("wide", a plate strip that
    cannot curl anticlastically).  With ``mu = 0`` the two are equal.
``beam_scene_for(plate_scene, beam=None) -> Scene``
    the beam scene that stands for a plate scene: same hub, motion, time grid,
    integrator, model order and ``Nx`` (``Ny = 1``).
``compare_plate_beam(plate_scene, beam_scene, out_png=None) -> PlateBeamComparison``
    simulate both (or take given results), draw both tip histories
    (plate: midpoint ``w(a, b/2)``, beam: ``w(L)``) into one PNG, and return
    the results with the peaks and the largest difference.
``beam_chordwise_frequencies(gamma, delta, Nx=8, n=3)``
    dimensionless in-plane frequencies ``omega = nu T*`` of the rotating
    cantilever beam, ``T* = sqrt(rhoA L^4 / EI)``, ``gamma = Omega T*``,
    ``delta = R / L`` (linearized ``foac`` model, docs/physics.md section 3 for a beam).
``write_doc_figures(out_dir)``
    the figures of ``docs/beam.md`` (``python -m runtime.studies.compare docs/figures``).
``compare_scenes(scenes) -> Comparison``, ``Comparison.write(out_dir)``
    any time scenes run and overlaid (model orders, plate and beam, two
    parameter sets, ...): ``rotplate compare A.toml B.toml ...``.

Units are SI; deflections in metres.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..io.columns import column
from ..model.configuration import Configuration
from ..model.equations import equations
from ..model.parts import Beam, Hub, Plate
from ..scene.scene import Modes, Scene, body_effects
from ..transient.simulate import Result, simulate

__all__ = ["equivalent_beam", "beam_scene_for", "compare_plate_beam", "PlateBeamComparison",
           "beam_chordwise_frequencies", "write_doc_figures", "Comparison", "compare_scenes", "in_order",
           "run_labels"]

STIFFNESS = ("narrow", "wide")


def equivalent_beam(plate: Plate, stiffness: str = "narrow") -> Beam:
    """Beam of the plate's length and mass per length ``rho h b`` [kg/m].

    stiffness = "narrow": ``EI = E b h^3 / 12`` [N m^2] (Fig. 5's beam);
    stiffness = "wide":   ``EI = D b`` (the plate strip without anticlastic curvature).
    """
    if stiffness not in STIFFNESS:
        raise ValueError(f"stiffness must be one of {STIFFNESS}, not {stiffness!r}")
    EI = plate.E * plate.b * plate.h ** 3 / 12.0 if stiffness == "narrow" else plate.D * plate.b
    return Beam(L=plate.a, rhoA=plate.rho * plate.h * plate.b, EI=EI)


def beam_scene_for(plate_scene: Scene, beam: Beam | None = None, name: str | None = None) -> Scene:
    """The beam scene standing for ``plate_scene`` (a time scene with a plate).

    Same hub, motion, time grid, integrator, model order, effects and ``Nx``;
    ``Ny = 1``.  ``beam`` defaults to ``equivalent_beam(plate_scene.plate)``.
    The plate scene must start from rest (its initial modal state has no beam
    counterpart in general).
    """
    if plate_scene.kind != "time" or plate_scene.plate is None:
        raise ValueError(f"scene {plate_scene.name!r} is not a time scene with a [plate]")
    m = plate_scene.motion
    if any(m.q0) or any(m.qd0):
        raise ValueError(f"scene {plate_scene.name!r} starts from a deflected plate (q0, qd0); "
                         "the beam scene needs an explicit initial state")
    beam = beam or equivalent_beam(plate_scene.plate)
    nx = plate_scene.modes.Nx
    name = name or f"{plate_scene.name}_beam"
    structure = Configuration(beam, plate_scene.hub, plate_scene.tip, plate_scene.damping).structure()
    have = body_effects("beam") if structure == "beam" else \
        tuple(equations(structure)["effects"])   # setting angle, tip body, damping
    return replace(plate_scene, name=name, plate=None, beam=beam, modes=Modes(Nx=nx, Ny=1),
                   effects=tuple(e for e in plate_scene.effects if e in have),
                   motion=replace(m, q0=(0.0,) * nx, qd0=(0.0,) * nx),
                   output=replace(plate_scene.output, dir=plate_scene.output.dir.parent / name))


@dataclass
class PlateBeamComparison:
    """Both results of a plate-versus-beam run and what Fig. 5 reads from them.

    peak_plate, peak_beam: (max |tip| [m], time [s]); ratio = plate / beam peak;
    max_difference: max over the common time grid of |w_plate(a, b/2) - w_beam(L)| [m];
    png: the figure written (or None).
    """

    plate: Result
    beam: Result
    png: Path | None = None

    @property
    def peak_plate(self) -> tuple[float, float]:
        return self.plate.peak_tip

    @property
    def peak_beam(self) -> tuple[float, float]:
        return self.beam.peak_tip

    @property
    def ratio(self) -> float:
        return self.peak_plate[0] / self.peak_beam[0]

    @property
    def max_difference(self) -> float:
        t = self.plate.t[self.plate.t <= self.beam.t[-1]]
        beam_tip = np.interp(t, self.beam.t, self.beam.tip)
        return float(np.max(np.abs(self.plate.tip[:t.size] - beam_tip))) if t.size else math.nan

    def summary(self) -> dict:
        return {"plate": self.plate.scene.name, "beam": self.beam.scene.name,
                "status": [self.plate.status, self.beam.status],
                "peak_plate": list(self.peak_plate), "peak_beam": list(self.peak_beam),
                "ratio": self.ratio, "max_difference": self.max_difference,
                "png": str(self.png) if self.png else None}


def compare_plate_beam(plate_scene: Scene, beam_scene: Scene, out_png=None, *,
                       plate_result: Result | None = None, beam_result: Result | None = None,
                       title: str | None = None) -> PlateBeamComparison:
    """Simulate the plate and the beam scene (unless their results are given) and,
    if ``out_png`` is given, draw both tip-deflection histories in one PNG."""
    if plate_scene.plate is None or beam_scene.beam is None:
        raise ValueError("compare_plate_beam needs a plate scene and a beam scene, in that order")
    if not math.isclose(plate_scene.plate.a, beam_scene.beam.L, rel_tol=1e-12):
        raise ValueError(f"the plate length a = {plate_scene.plate.a:g} m and the beam length "
                         f"L = {beam_scene.beam.L:g} m differ")
    cmp = PlateBeamComparison(plate_result or simulate(plate_scene),
                              beam_result or simulate(beam_scene))
    if out_png is not None:
        cmp.png = _draw(cmp, Path(out_png), title)
    return cmp


def _draw(cmp: PlateBeamComparison, path: Path, title: str | None) -> Path:
    from ..plots.figures import figure_bytes
    from ..io.files import write_bytes
    from ..plots.time import tip_figure

    p, b = cmp.plate, cmp.beam
    labels = [f"plate {p.scene.order} {p.scene.modes.Nx}x{p.scene.modes.Ny}: w(a, b/2), mu = {p.scene.plate.mu:g}",
              f"beam {b.scene.order} {b.scene.modes.Nx}: w(L), EI = {b.scene.beam.EI:.4g} N m$^2$"]
    fig = tip_figure([p, b], labels=labels, title=title or f"plate vs beam: peak ratio {cmp.ratio:.4f}")
    fmt = path.suffix.lstrip(".") or "png"
    return write_bytes(path, figure_bytes(fig, fmt, 300))


# ---------------------------------------------------------------------------
# Any time scenes side by side
# ---------------------------------------------------------------------------


@dataclass
class Comparison:
    """Results of several time scenes on one set of axes (``rotplate compare``).

    results: one :class:`Result` per scene, in the order given; ``labels`` the
    legend texts.  :meth:`summary` gives per run the status, the stop time and
    the peak, and against the first run the peak ratio and the largest
    difference of the tip deflection over the common interval [m];
    :meth:`rows` the same as a table (``comparison.csv``, columns of
    :mod:`runtime.io.columns`)."""

    results: list
    labels: list

    def differences(self) -> list[dict]:
        ref = self.results[0]
        out = []
        for res in self.results[1:]:
            t_end = min(ref.t[-1], res.t[-1]) if ref.t.size and res.t.size else math.nan
            sel = ref.t <= t_end
            diff = (float(np.max(np.abs(np.interp(ref.t[sel], res.t, res.tip) - ref.tip[sel])))
                    if np.any(sel) else math.nan)
            out.append({"scene": res.scene.name, "against": ref.scene.name, "common_interval_s": [0.0, t_end],
                        "max_tip_difference_m": diff, "peak_ratio": res.peak_tip[0] / ref.peak_tip[0]
                        if ref.peak_tip[0] > 0 else math.nan})
        return out

    def rows(self) -> list[dict]:
        """One row per run (the table of ``comparison.csv``), columns named by
        :mod:`runtime.io.columns`: the run, how it ended, its peak and, against the
        first run, the peak ratio and the largest tip difference [m]."""
        against = [{"peak_ratio": 1.0, "max_tip_difference_m": 0.0}] + self.differences() if self.results else []
        out = []
        for res, label, d in zip(self.results, self.labels, against):
            sc = res.scene
            peak, t_peak = res.peak_tip
            values = {"label": label, "scene": sc.name, "structure": sc.body.structure, "order": sc.order,
                      "Nx": sc.modes.Nx, "Ny": sc.modes.Ny, "status": res.status, "t_end_s": sc.time.t_end,
                      "t_stop_s": res.t_stop, "peak_tip_m": peak, "t_peak_s": t_peak,
                      "rhs_evaluations": res.nfev, "steps": res.nstep, "peak_ratio": d["peak_ratio"],
                      "max_tip_difference_m": d["max_tip_difference_m"], "message": res.message}
            out.append({column(k): v for k, v in values.items()})
        return out

    def to_csv(self) -> str:
        """:meth:`rows` as CSV text (``pandas.read_csv`` reads it as is; floats round-trip)."""
        import csv
        import io
        rows = self.rows()
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(list(rows[0]) if rows else [])
        for r in rows:
            w.writerow([repr(float(v)) if isinstance(v, float) else v for v in r.values()])
        return buf.getvalue()

    def to_dataframe(self):
        """``pandas.DataFrame`` of :meth:`rows` (the table of ``comparison.csv``)."""
        import pandas as pd
        return pd.DataFrame(self.rows())

    def summary(self) -> dict:
        runs = []
        for res, label in zip(self.results, self.labels):
            peak, t_peak = res.peak_tip
            runs.append({"scene": res.scene.name, "label": label, "source": res.scene.source,
                         "structure": res.scene.body.structure, "order": res.scene.order,
                         "modes": [res.scene.modes.Nx, res.scene.modes.Ny], "status": res.status,
                         "message": res.message, "t_end": res.scene.time.t_end, "t_stop": res.t_stop,
                         "peak_tip_deflection": peak, "peak_tip_time": t_peak, "warnings": res.warnings})
        return {"kind": "compare", "status": "ok", "runs": runs, "differences": self.differences()}

    def write(self, out_dir, title: str | None = None, stop=None) -> list[str]:
        """``summary.json`` (the runs and their differences, how it was made),
        ``comparison.csv`` (the same as a table, :meth:`rows`), the scenes
        (``scene_<k>_<name>.toml``, each reproducing its run) and ``tip.<fmt>``
        (the overlay, and the differences to the first run), as one set; format
        and dpi from the first scene's [output].  Returns the names.

        Parameters
        ----------
        out_dir : str or path-like
            The output folder.
        title : str, optional
            Title of the figure (default: none).
        stop : StopFlag, optional
            Set by a stop signal while the files are written (default: a new
            one); after a signal the figure is not drawn.

        Returns
        -------
        list of str
            The names of the files written, in ``out_dir``.
        """
        from ..plots.figures import figure_bytes
        from ..io.outdir import ResultDir
        from ..io.provenance import provenance
        from ..io.jsonfile import dumps
        from ..plumbing.signals import stop_requests
        from ..plots.time import tip_figure

        first = self.results[0].scene.output
        with stop_requests(stop) as stop, ResultDir(out_dir) as rd:
            seen = stop.count
            data = self.summary()
            data["rotplate"] = provenance(kernel=None)
            rd.write_text("summary.json", dumps(data))
            rd.write_text("comparison.csv", self.to_csv())
            for k, res in enumerate(self.results, start=1):
                rd.write_text(f"scene_{k}_{res.scene.name}.toml", res.scene.to_toml(
                    header=f"scene {k} of a rotplate comparison; `rotplate run` on it reproduces its run"))
            if stop.count == seen and any(r.t.size > 1 for r in self.results):
                fig = tip_figure(self.results, labels=self.labels, title=title)
                rd.write_bytes(f"tip.{first.format}", figure_bytes(fig, first.format, first.dpi))
            return list(rd.written)


def in_order(scene: Scene, order: str) -> Scene:
    """The scene in another model order, with the order's own effects, named after
    it (``torque60_hoc`` in ``exact`` is ``torque60_exact``; a name without an
    order suffix gets one).  Raises SceneError (naming the field) when the scene's
    sections do not fit that order."""
    from derive.effects import ORDERS
    stem = scene.name
    for o in ORDERS:
        if stem.endswith(f"_{o}"):
            stem = stem[:-len(o) - 1]
            break
    return scene.replace({"model.order": order, "model.effects": None, "scene.name": f"{stem}_{order}"})


def compare_scenes(scenes, results=None, labels=None) -> Comparison:
    """Time scenes run and set side by side (model orders, plate and beam, parameter sets).

    Parameters
    ----------
    scenes : sequence of Scene
        ``kind = "time"`` scenes; the first is the one the others are compared with.
    results : sequence of Result, optional
        Their results when already computed (default: simulate each).
    labels : sequence of str, optional
        Legend texts (default: :func:`run_labels`, the scene's name, body, order
        and modes, and where two runs would read the same, the fields they
        differ in).

    Returns
    -------
    Comparison
        The results, their peaks and the largest tip differences [m] against the
        first; ``.write(folder)`` writes the overlay and its summary.
    """
    scenes = list(scenes)
    for sc in scenes:
        if sc.kind != "time":
            raise ValueError(f"scene {sc.name!r} is a {sc.kind} scene: compare overlays time scenes")
    results = list(results) if results is not None else [simulate(sc) for sc in scenes]
    return Comparison(results, list(labels) if labels is not None else run_labels(results))


def run_labels(results) -> list[str]:
    """Legend texts of runs, distinct for distinct runs: each run's
    :func:`runtime.plots.time.run_label` (name, body, order, modes), and where
    two or more read the same, the scene fields in which they differ
    (``motion.tau0 = 5`` against ``motion.tau0 = 7.5``; the output settings
    aside), or ``run k`` (from 1) when the scenes are the same."""
    from ..plots.time import run_label
    results = list(results)
    labels = [run_label(r) for r in results]
    for text in {t for t in labels if labels.count(t) > 1}:
        same = [i for i, t in enumerate(labels) if t == text]
        flat = [_flat(results[i].scene.to_dict()) for i in same]
        keys = sorted({k for f in flat for k in f if not k.startswith("output.")})
        differ = [k for k in keys if len({repr(f.get(k, _DEFAULT)) for f in flat}) > 1]
        for i, f in zip(same, flat):
            if differ:
                shown = ", ".join(f"{k} = {_value_text(f.get(k, _DEFAULT))}" for k in differ[:3])
                labels[i] = f"{text}; {shown}" + (f" (+{len(differ) - 3} more)" if len(differ) > 3 else "")
    for text in {t for t in labels if labels.count(t) > 1}:      # the same scene twice
        for i in [i for i, t in enumerate(labels) if t == text]:
            labels[i] = f"{text} (run {i + 1})"
    return labels


_DEFAULT = "(default)"


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _value_text(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value_text(x) for x in v[:4]) + (", ..." if len(v) > 4 else "") + "]"
    return str(v)


# ---------------------------------------------------------------------------
# Modal analysis of the rotating beam
# ---------------------------------------------------------------------------


def beam_chordwise_frequencies(gamma, delta: float, Nx: int = 8, n: int = 3) -> np.ndarray:
    """Lowest ``n`` dimensionless frequencies ``omega = nu T*`` of the rotating
    cantilever beam deflecting in the plane of rotation, for each ``gamma``
    (array of shape ``(len(gamma), n)``).

    ``(K0 + gamma^2 K2) theta = omega^2 M theta`` from ``runtime.model.linear.linear_model``
    of ``Beam(L=1, rhoA=1, EI=1)`` (so ``T* = 1``) and ``Hub(R=delta)``, foac
    order: ``K2`` holds the centrifugal stiffening and the in-plane spin
    softening ``-M``.
    """
    from ..model.linear import linear_model

    lm = linear_model(Configuration(Beam(L=1.0, rhoA=1.0, EI=1.0), Hub(R=float(delta))), Nx, 1)
    # negative: omega^2 < 0, unstable
    return np.array([lm.frequencies(g)[:n] for g in np.atleast_1d(np.asarray(gamma, dtype=float))])


#: Flapwise frequencies of the uniform rotating cantilever (delta = 0), first
#: three, for gamma = 0..12: the classic table of Wright, Smith, Thresher & Wang
#: (1982, J. Appl. Mech. 49:197) / Hodges & Rutkowski (1981, AIAA J. 19:1459),
#: reproduced in many later papers (values quoted, not re-derived here; see
#: docs/beam.md for how they were checked).  For a beam deflecting in the
#: plane of rotation (this model) omega_chord^2 = omega_flap^2 - gamma^2.
FLAPWISE_DELTA0 = {
    0: (3.5160, 22.0345, 61.6972), 1: (3.6816, 22.1810, 61.8418), 2: (4.1373, 22.6149, 62.2732),
    3: (4.7973, 23.3203, 62.9850), 4: (5.5850, 24.2733, 63.9668), 5: (6.4495, 25.4461, 65.2050),
    6: (7.3604, 26.8091, 66.6840), 7: (8.2996, 28.3341, 68.3860), 8: (9.2568, 29.9954, 70.2930),
    9: (10.2257, 31.7705, 72.3867), 10: (11.2023, 33.6404, 74.6493),
    11: (12.1843, 35.5890, 77.0638), 12: (13.1702, 37.6031, 79.6145),
}


# ---------------------------------------------------------------------------
# Figures of docs/beam.md
# ---------------------------------------------------------------------------


def write_doc_figures(out_dir="docs/figures", scenes_dir="scenes") -> list[Path]:
    """beam_fig5.png (mu = 0.3), beam_fig5_mu0.png, beam_kane.png, beam_modal.png,
    in the house style of :mod:`runtime.plots.figures` (page width, 300 dpi)."""
    from ..plots.figures import PAGE, figure_bytes, new_figure, style
    from ..io.files import write_bytes
    from ..scene.scene import load_scene

    out, sc = Path(out_dir), Path(scenes_dir)
    paths = []
    plate_scene, beam_scene = load_scene(sc / "fig5_plate.toml"), load_scene(sc / "fig5_beam.toml")
    cmp = compare_plate_beam(plate_scene, beam_scene, out / "beam_fig5.png",
                             title="Fig. 5: plate (mu = 0.3) vs beam, 60 N m")
    paths.append(cmp.png)
    p0 = plate_scene.replace({"plate.mu": 0.0})
    cmp0 = compare_plate_beam(p0, beam_scene, out / "beam_fig5_mu0.png",
                              title="plate with mu = 0 vs the same beam")
    paths.append(cmp0.png)

    with style():
        fig, ax = new_figure(PAGE, 3.0)
        # the exact order underneath, wide and grey: the reference the others are read against
        for order, kw in (("exact", dict(color="0.7", lw=3.0)), ("zero", dict(ls=":", color="C0")),
                          ("foac", dict(ls="-", color="C1")), ("hoc", dict(ls="--", color="C2"))):
            r = simulate(load_scene(sc / f"beam_kane_{order}.toml"))
            label = f"{order}" + (f" ({r.status} at t = {r.t_stop:.2f} s)" if r.status not in ("ok", "invalid") else
                                  f" (peak {r.peak_tip[0]:.4f} m at {r.peak_tip[1]:.2f} s)")
            ax.plot(r.t, r.tip, label=label, **kw)
        ax.set(xlabel="t [s]", ylabel="tip deflection w(L) [m]\n(> 0: lags the rotation)",
               ylim=(-0.2, 1.0), title="Kane et al. 1987 spin-up: L = 10 m, Omega_s = 6 rad/s, T = 15 s")
        ax.legend()
    paths.append(write_bytes(out / "beam_kane.png", figure_bytes(fig, "png")))

    gam = np.linspace(0.0, 12.0, 49)
    g_ref = np.array(sorted(FLAPWISE_DELTA0))
    with style():
        fig, axes = new_figure(PAGE, 2.9, 1, 3)
        for i, ax in enumerate(axes):
            for delta, line in ((0.0, "-"), (1.0, "--")):
                w = beam_chordwise_frequencies(gam, delta)
                ax.plot(gam, w[:, i], line, color=f"C{int(delta)}", label=f"this model, delta = {delta:g}")
            flap = np.array([FLAPWISE_DELTA0[g][i] for g in g_ref])
            ax.plot(g_ref, np.sqrt(flap ** 2 - g_ref ** 2), "kx",
                    label="published, delta = 0\n(flapwise$^2$ - gamma$^2$)")
            if i == 0:
                ax.plot(gam, gam, "k:", lw=0.8, label="omega = gamma (1/rev)")
            ax.set(xlabel="gamma = Omega T*", title=f"chordwise mode {i + 1}")
        axes[0].set(ylabel="omega = nu T*", ylim=(0, 17))
        axes[0].legend(fontsize=6)
    paths.append(write_bytes(out / "beam_modal.png", figure_bytes(fig, "png")))
    return paths
