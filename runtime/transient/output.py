"""Result files of a time-domain run, written as one consistent set.

``write_result(result, out_dir)`` writes, as one transaction
(:class:`runtime.io.outdir.ResultDir`: the folder holds this run's files and no
other run's):

* ``scene.toml``      the validated scene; ``rotplate run scene.toml`` reproduces the result;
* ``summary.json``    status, peak deflection and when, checks, step and RHS counts, the
                      physical parameters and how the run was made (version, commit,
                      kernel, software, machine, command);
* ``timing.json``     wall and CPU time, start time, load average (the only file that
                      differs between two runs of the same scene on the same machine);
* ``trajectory.npz``  all arrays (``t, theta, Omega, q, qd, tip, T, U, E, H, tau, power, work``);
* ``trajectory.csv``  the same, one column per quantity and mode, units in the column
                      names (``tip_m``, ``q1_m``: :mod:`runtime.io.columns`), readable by
                      ``pandas.read_csv`` as is;
* ``trajectory.nc``   NetCDF (``[output] netcdf = true``): ``Result.to_xarray()``, units and
                      long names as attributes;
* ``tip.<fmt>``, ``energy.<fmt>``  tip deflection, and energies with the work of the hub
                      torque and the power-balance residual, versus time;
* ``free_phase.<fmt>`` while the hub turns freely (paper Fig. 4): T, U, T + U on their
                      own scale and the relative drift of T + U and of the hub momentum;
  ``<fmt>`` is ``[output] format`` (png, svg, pdf; PNG at ``[output] dpi``).

Everything but ``timing.json`` is a function of the scene and the machine: the
same scene gives the same bytes.
"""
from __future__ import annotations

import io
import zipfile

import numpy as np

from ..io.outdir import ResultDir
from ..io.jsonfile import dumps
from .result import Result
from ..plumbing.signals import StopFlag, stop_requests

__all__ = ["write_result", "result_files", "write_files", "npz_bytes", "csv_text"]

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)      # fixed: the archive must not depend on the clock


def npz_bytes(arrays: dict) -> bytes:
    """``numpy.savez`` content with fixed member dates (byte-identical for equal arrays)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as zf:
        for name, value in arrays.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
            zf.writestr(zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE), member.getvalue())
    return buf.getvalue()


def csv_text(columns: dict) -> str:
    """A header line of names and one line per row; each number in the shortest
    form that reads back to the same float (Python's ``repr``)."""
    names = list(columns)
    rows = zip(*(np.asarray(columns[n], dtype=float).tolist() for n in names))
    return ",".join(names) + "\n" + "".join(",".join(map(repr, row)) + "\n" for row in rows)


def result_files(res: Result, csv: bool = True, plots: bool = True, netcdf: bool = False,
                 stop: StopFlag | None = None) -> dict[str, bytes]:
    """The run's files as ``{name: content}``, in writing order (see the module
    docstring).  The plots are left out when a stop signal arrives meanwhile."""
    seen = stop.count if stop is not None else 0
    files = {"scene.toml": res.scene.to_toml(header=_scene_header(res)).encode(),
             "summary.json": dumps(res.summary()).encode(),
             "timing.json": dumps(res.timing()).encode(),
             "trajectory.npz": npz_bytes({"q": res.q, "qd": res.qd, **{k: getattr(res, k) for k in res.series()},
                                          "status": np.array(res.status), "message": np.array(res.message)})}
    if csv:
        files["trajectory.csv"] = csv_text(res.columns()).encode()
    if netcdf:
        files["trajectory.nc"] = res.to_xarray().to_netcdf(engine="h5netcdf")
    if plots and res.t.size > 1 and (stop is None or stop.count == seen):
        files.update(_plots(res))
    return files


def write_result(res: Result, out_dir=None, *, csv: bool | None = None, plots: bool | None = None,
                 netcdf: bool | None = None, stop: StopFlag | None = None) -> list[str]:
    """Write a run's files as one set (see the module docstring).

    Parameters
    ----------
    res : Result
        The run (:func:`runtime.simulate`).
    out_dir : str or path-like, optional
        The folder (default the scene's ``[output] dir``); an earlier result there
        is replaced as a whole, a folder of other files is refused.
    csv, plots, netcdf : bool, optional
        Write ``trajectory.csv``, the figures, ``trajectory.nc`` (default: the
        scene's ``[output]`` settings, as are the folder and the figures' format
        and dpi: every ``[output]`` key).
    stop : StopFlag, optional
        A stop signal meanwhile is held: the plots are left out if they were not
        drawn yet, the set is completed and swapped in, and ``stop.count`` grows.

    Returns
    -------
    list of str
        The names of the files written.

    Raises
    ------
    runtime.io.outdir.OutputError
        The files cannot be written (the folder's previous content is then unchanged).
    """
    o = res.scene.output
    out_dir = o.dir if out_dir is None else out_dir
    csv, plots, netcdf = (o.csv if csv is None else csv, o.plots if plots is None else plots,
                          o.netcdf if netcdf is None else netcdf)
    with stop_requests(stop) as stop:
        return write_files(result_files(res, csv, plots, netcdf, stop), out_dir)


def write_files(files: dict[str, bytes], out_dir) -> list[str]:
    """``{name: content}`` into ``out_dir`` as one set (:class:`runtime.io.outdir.ResultDir`)."""
    with ResultDir(out_dir) as rd:
        for name, data in files.items():
            rd.write_bytes(name, data)
        return list(rd.written)


def _scene_header(res: Result) -> str:
    p = res.provenance or {}
    return (f"scene of a rotplate {p.get('version', '')} run ({res.status}); "
            f"`rotplate run scene.toml` reproduces it\ncommand: {p.get('command', '')}")


def figure_names(res: Result) -> list[str]:
    """The figures a run writes: ``tip``, ``energy`` and, when the hub turns freely
    for part of the run, ``free_phase`` (each ``.<[output] format>``)."""
    names = ["tip", "energy"]
    if res.free_from is not None and res.t.size and res.t[-1] > res.free_from:
        names.append("free_phase")
    fmt = res.scene.output.format
    return [f"{n}.{fmt}" for n in names]


def _plots(res: Result) -> dict[str, bytes]:
    from ..plots.figures import figure_bytes
    from ..plots.time import energy_figure, free_phase_figure, run_label, tip_figure

    o = res.scene.output
    title = run_label(res)
    figs = {"tip": lambda: tip_figure([res], labels=[title], difference=False), "energy": lambda: energy_figure(res),
            "free_phase": lambda: free_phase_figure(res, res.free_from)}
    return {name: figure_bytes(figs[name.rsplit(".", 1)[0]](), o.format, o.dpi) for name in figure_names(res)}
