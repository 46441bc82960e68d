"""Markdown tables for docs/cost.md from the cost.json that `rotplate cost` writes.

    python docs/scripts/cost_tables.py docs/figures/cost_spinup_hoc/cost.json [--scaling]

Prints two tables: the tolerance sweep at the scene's modes (one row per model
order and integrator, one column per rtol; each cell "wall time / relative
peak error") and the mode ladder (one row per order, integrator and rtol, one
column per mode count).  ``--scaling`` adds the cost-per-right-hand-side table.
Diverged runs show "div t" (their stop time), skipped runs "skip".
"""
from __future__ import annotations

import json
import sys


def _cell(run: dict | None) -> str:
    if run is None:
        return ""
    if run["status"] == "diverged":
        return f"div {run['t_stop']:.2g} s"
    if run["status"] != "ok":
        return "skip"
    return f"{run['wall']:.2g} s / {run['peak_err']:.1e}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def sweep_table(data: dict) -> str:
    """Tolerance sweep at the sweep modes: order x method rows, rtol columns."""
    lad = data["ladder"]
    nx, ny = lad["sweep_modes"]
    runs = {(r["order"], r["method"], r["rtol"]): r for r in data["runs"]
            if r["role"] == "ladder" and (r["Nx"], r["Ny"]) == (nx, ny)}
    rows = [[o, m] + [_cell(runs.get((o, m, t))) for t in lad["rtols"]]
            for o in lad["orders"] for m in lad["methods"]]
    head = ["order", "integrator"] + [f"rtol {t:g}" for t in lad["rtols"]]
    return f"Tolerance sweep at {nx}x{ny} modes (wall time / peak error):\n\n" + _table(head, rows)


def mode_table(data: dict) -> str:
    """Mode ladder: order x method x rtol rows, mode-count columns."""
    lad = data["ladder"]
    modes = sorted({(r["Nx"], r["Ny"]) for r in data["runs"] if r["role"] == "ladder"},
                   key=lambda m: (m[0] * m[1], m))
    runs = {(r["order"], r["method"], r["rtol"], r["Nx"], r["Ny"]): r for r in data["runs"]
            if r["role"] == "ladder"}
    rows = [[o, m, f"{t:g}"] + [_cell(runs.get((o, m, t, nx, ny))) for nx, ny in modes]
            for o in lad["orders"] for m in lad["mode_methods"] for t in lad["mode_rtols"]]
    head = ["order", "integrator", "rtol"] + [f"{nx}x{ny}" for nx, ny in modes]
    ref = data["reference"]["config"]
    conv = data["convergence"]["peak"]
    return (f"Mode ladder (wall time / peak error); reference hoc {ref['modes'][0]}x{ref['modes'][1]} "
            f"{ref['method']} rtol {ref['rtol']:g} ({data['reference']['wall']:.3g} s), peak uncertainty "
            f"{conv['uncertainty']:.2g}:\n\n" + _table(head, rows))


def scaling_table(data: dict) -> str:
    """Right-hand-side time, coefficient setup time and array memory versus J."""
    sc = data["scaling"]
    by = {}
    for r in sc["rows"]:
        by.setdefault(r["J"], {})[r["order"]] = r
    orders = list(sc["exponents"])
    head = ["J"] + [f"{o} rhs [us]" for o in orders] + [f"{o} setup [s]" for o in orders] \
        + [f"{o} arrays [kB]" for o in orders]
    rows = []
    for J in sorted(by):
        d = by[J]
        rows.append([str(J)] + [f"{1e6 * d[o]['rhs_time']:.3g}" if o in d else "" for o in orders]
                    + [f"{d[o]['setup_time']:.2g}" if o in d else "" for o in orders]
                    + [f"{d[o]['coef_bytes'] / 1e3:.3g}" if o in d else "" for o in orders])
    ex = sc["exponents"]
    rows.append(["fit J^p"] + [f"{ex[o]['rhs_time']:.2f}" for o in orders]
                + [f"{ex[o]['setup_time']:.2f}" for o in orders] + [f"{ex[o]['coef_bytes']:.2f}" for o in orders])
    return f"Cost scaling ({sc['motion']} hub):\n\n" + _table(head, rows)


def main(argv: list[str]) -> int:
    if not argv or argv[0].startswith("-"):
        print(__doc__, file=sys.stderr)
        return 2
    with open(argv[0]) as f:
        data = json.load(f)
    m = data["machine"]
    print(f"<!-- {argv[0]}: {m['cpu']}, {m['cores']} cores, jobs={data['jobs']}, "
          f"median of up to {data['repeats']} repeats, {data['elapsed']:.0f} s -->\n")
    print(sweep_table(data) + "\n")
    print(mode_table(data) + "\n")
    if "--scaling" in argv:
        print(scaling_table(data) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
