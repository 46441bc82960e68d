"""Result files of a modal sweep: loci as CSV, events as JSON, plots (``runtime.modal_plots``)."""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from .files import write_bytes
from .modal import ModalResult

__all__ = ["loci_csv", "write_modal_outputs"]




def loci_csv(result: ModalResult, tracked: bool) -> bytes:
    """CSV text of the sorted or the MAC-tracked loci."""
    n = result.n_freq
    header, cols = ["gamma"], [result.gamma]
    if result.Omega is not None:
        header.append("Omega_rad_s")
        cols.append(result.Omega)
    om = result.omega_tracked if tracked else result.omega_sorted
    header += [f"omega_{i + 1}" for i in range(n)]
    cols += [om[:, i] for i in range(n)]
    if result.T_star is not None:
        header += [f"nu_{i + 1}_rad_s" for i in range(n)]
        cols += [om[:, i] / result.T_star for i in range(n)]
    if tracked:
        header += [f"sorted_index_{i + 1}" for i in range(n)]
        cols += [result.tracked_index[:, i] + 1 for i in range(n)]
        header += [f"parity_{i + 1}" for i in range(n)]
        cols += [result.parity_tracked[:, i] for i in range(n)]
        header += [f"step_mac_{i + 1}" for i in range(n)]
        cols += [result.track_quality[:, i] for i in range(n)]
    else:
        header += [f"parity_{i + 1}" for i in range(n)]
        cols += [result.parity_sorted[:, i] for i in range(n)]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in zip(*cols):
        w.writerow([f"{float(x):.15g}" for x in row])
    return buf.getvalue().encode()


def write_modal_outputs(result: ModalResult, out_dir, *, plots: bool | None = None,
                        csv: bool | None = None, nodal: dict | None = None) -> dict:
    """Write the results of a sweep into ``out_dir`` (created), every file atomically.

    * ``loci_sorted.csv``, ``loci_tracked.csv``  frequencies per spin (csv)
    * ``events.json``   model, criterion, events, chains (always)
    * ``loci.png``      the first n frequencies versus gamma, events marked (Fig. 6 style)
    * ``loci_tracked.png``  MAC-tracked loci coloured by parity
    * ``nodal_mode<k>.png`` nodal-line panels of sorted mode k across spins (Figs. 7-9)
    * ``nodal_overlay_mode<k>.png`` the same lines overlaid (Fig. 10)

    ``plots`` / ``csv`` default to the scene's [output] flags (True without a
    scene); ``nodal`` maps 1-based mode -> list of spins (default: the modes of
    the events at spins around each event, see ``modal_plots.default_nodal_plan``).
    Returns {name: path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    o = getattr(result.scene, "output", None)
    plots = (o.plots if o is not None else True) if plots is None else plots
    csv = (o.csv if o is not None else True) if csv is None else csv
    written = {}
    if csv:
        for tracked, fname in ((False, "loci_sorted.csv"), (True, "loci_tracked.csv")):
            write_bytes(out / fname, loci_csv(result, tracked))
            written[fname] = out / fname
    write_bytes(out / "events.json",
                  (json.dumps(result.summary(), indent=2, allow_nan=False) + "\n").encode())
    written["events.json"] = out / "events.json"
    if plots:
        from . import modal_plots as MP
        written.update(MP.write_plots(result, out, nodal=nodal, writer=write_bytes))
    return written
