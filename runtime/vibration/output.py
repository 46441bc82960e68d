"""Result files of a modal sweep: loci as CSV, events as JSON, the Campbell diagram's
crossings and curves as CSV, plots (``runtime.plots.modal``)."""
from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from .._version import __version__
from ..io.columns import column
from .campbell import CampbellData, campbell
from .modal import ModalResult
from ..transient.output import write_files
from ..io.provenance import provenance
from ..io.jsonfile import dumps
from ..plumbing.signals import StopFlag, stop_requests

__all__ = ["loci_csv", "crossings_csv", "campbell_curves_csv", "write_modal_outputs", "modal_files"]


def loci_csv(result: ModalResult, tracked: bool) -> bytes:
    """CSV text of the sorted or the MAC-tracked loci, columns named by
    :mod:`runtime.io.columns`: ``gamma``, ``Omega_rad_s`` (a dimensional sweep),
    ``omega_k``, ``nu_k_rad_s`` and ``nu_k_Hz`` (with T*), ``sorted_index_k``,
    ``parity_k``, ``step_mac_k`` (tracked) or ``parity_k`` (sorted), ``zeta_k`` and
    ``omega_d_k`` (structural damping)."""
    n = result.n_freq
    cols: dict[str, np.ndarray] = {column("gamma"): result.gamma}

    def per_mode(name: str, values) -> None:
        for i in range(n):
            cols[column(name, i + 1)] = values[:, i]

    if result.Omega is not None:
        cols[column("Omega_rad_s")] = result.Omega
    om = result.omega_tracked if tracked else result.omega_sorted
    per_mode("omega_{k}", om)
    if result.T_star is not None:
        per_mode("nu_{k}_rad_s", om / result.T_star)
        per_mode("nu_{k}_Hz", om / result.T_star / (2 * np.pi))
    if tracked:
        per_mode("sorted_index_{k}", result.tracked_index + 1)
        per_mode("parity_{k}", result.parity_tracked)
        per_mode("step_mac_{k}", result.track_quality)
    else:
        per_mode("parity_{k}", result.parity_sorted)
    damped = result.damped_tracked if tracked else result.damped_sorted
    if damped is not None:                  # structural damping: quadratic eigenproblem
        per_mode("zeta_{k}", damped.zeta)
        per_mode("omega_d_{k}", damped.omega_d)
    return _table(list(cols), ([float(x) for x in row] for row in zip(*cols.values())))


def _table(header: list[str], rows) -> bytes:
    """CSV of rows whose floats are written with 15 significant digits."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow([f"{x:.15g}" if isinstance(x, float) else x for x in row])
    return buf.getvalue().encode()


def crossings_csv(data: CampbellData) -> bytes:
    """Crossings of the tracked curves with the engine-order lines, by speed: columns
    ``speed_rpm, nu_Hz, mode, family, engine_order`` (a dimensional diagram)."""
    return _table([column(c) for c in ("speed_rpm", "nu_Hz", "mode", "family", "engine_order")],
                  ([float(c.speed), float(c.frequency), c.mode, c.family, c.order] for c in data.crossings))


def campbell_curves_csv(data: CampbellData) -> bytes:
    """The tracked curves at the scene's spins, one row per spin and curve: columns
    ``speed_rpm, mode, family, nu_Hz`` (the family of the curve's shape at that speed)."""
    rows = np.flatnonzero(data.on_grid)
    return _table([column(c) for c in ("speed_rpm", "mode", "family", "nu_Hz")],
                  ([float(data.speed[i]), c.mode, c.families[i], float(c.frequency[i])]
                   for i in rows for c in data.curves))


def _campbell_of(result: ModalResult) -> CampbellData | None:
    """The Campbell diagram of a dimensional sweep over two or more spins, else None."""
    if result.Omega is None or result.T_star is None or result.gamma.size < 2 or result.gamma[-1] <= 0:
        return None
    return campbell(result)


def write_modal_outputs(result: ModalResult, out_dir, *, plots: bool | None = None,
                        csv: bool | None = None, nodal: dict | None = None,
                        stop: StopFlag | None = None) -> dict:
    """Write the results of a sweep into ``out_dir`` as one set (``runtime.io.outdir``:
    the folder then holds this sweep's files and no other's).

    * ``scene.toml``    the validated scene, when the sweep came from one
    * ``summary.json``  what was swept and how the result was made (version, software, machine, command)
    * ``events.json``   model, criterion, events, chains (always)
    * ``loci_sorted.csv``, ``loci_tracked.csv``  frequencies per spin (csv)
    * ``loci.<fmt>``    the first n frequencies versus gamma, events marked (Fig. 6 style;
                        a dimensional scene in Hz against rpm)
    * ``loci_tracked.<fmt>``  MAC-tracked loci coloured by parity
    * a dimensional sweep over two or more spins (``runtime.vibration.campbell``):
      ``campbell_crossings.csv`` (speed_rpm, nu_Hz, mode, family, engine_order) and
      ``campbell_curves.csv`` (speed_rpm, mode, family, nu_Hz) (csv), ``campbell.<fmt>``
    * ``nodal_mode<k>.<fmt>`` nodal-line panels of sorted mode k across spins (Figs. 7-9)
    * ``nodal_overlay_mode<k>.<fmt>`` the same lines overlaid (Fig. 10)

    (``<fmt>``: the scene's ``[output] format``, png without a scene.)

    ``plots`` / ``csv`` default to the scene's [output] flags (True without a
    scene); ``nodal`` maps 1-based mode -> list of spins (default: the modes of
    the events at spins around each event, see ``modal_plots.default_nodal_plan``).
    A stop signal meanwhile is held: the plots are left out if they were not
    drawn yet, and the set is completed (``stop`` tells the caller).  Returns {name: path}."""
    with stop_requests(stop) as stop:
        files = modal_files(result, plots=plots, csv=csv, nodal=nodal, stop=stop)
        names = write_files(files, out_dir)
    return {name: Path(out_dir) / name for name in names}


def modal_files(result: ModalResult, *, plots: bool | None = None, csv: bool | None = None,
                nodal: dict | None = None, stop: StopFlag | None = None) -> dict[str, bytes]:
    """The files of :func:`write_modal_outputs` as ``{name: content}``."""
    o = result.scene.output if result.scene is not None else None
    plots = (o.plots if o is not None else True) if plots is None else plots
    csv = (o.csv if o is not None else True) if csv is None else csv
    seen = stop.count if stop is not None else 0
    files = {}
    if result.scene is not None:
        files["scene.toml"] = result.scene.to_toml(
            header=f"scene of a rotplate {__version__} modal sweep; `rotplate modes scene.toml` reproduces it").encode()
    files["summary.json"] = dumps(_summary(result)).encode()
    files["events.json"] = dumps(result.summary(), indent=2).encode()
    diagram = _campbell_of(result) if csv or plots else None
    if csv:
        for tracked, fname in ((False, "loci_sorted.csv"), (True, "loci_tracked.csv")):
            files[fname] = loci_csv(result, tracked)
        if diagram is not None:
            files["campbell_crossings.csv"] = crossings_csv(diagram)
            files["campbell_curves.csv"] = campbell_curves_csv(diagram)
    if plots and (stop is None or stop.count == seen):
        from ..plots import modal as MP
        MP.write_plots(result, Path("."), nodal=nodal, campbell=diagram,
                       writer=lambda path, data: files.__setitem__(path.name, data))
    return files


def _summary(result: ModalResult) -> dict:
    p = result.problem
    return {"scene": result.name, "kind": "modal", "status": "ok",
            "sweep": {"gamma_min": float(result.gamma[0]), "gamma_max": float(result.gamma[-1]),
                      "n_gamma": int(result.gamma.size), "n_freq": result.n_freq, "track": result.track},
            "model": {"Nx": p.Nx, "Ny": p.Ny, "sigma": p.sigma, "delta": p.delta, "mu": p.mu,
                      "order": p.order, "T_star": result.T_star,
                      **({"prestress": p.prestress} if p.prestress != "fibre" else {})},
            "events": len(result.events), "notes": list(result.notes),
            "parameters": result.scene.to_dict() if result.scene is not None else None,
            "rotplate": provenance(kernel=None)}
