"""The model error of each order against the exact order, and the law a run quotes.

    python docs/scripts/model_error_law.py [OUT.json]      # about 10 minutes on 2 cores

Runs a set of torque-pulse and spin-up cases of the paper's plate, its
equivalent beam and Kane's beam with the exact order and with ``hoc``,
``foac`` and ``zero`` at the SAME modes and tolerance (so that the difference
is the model alone, not the basis), and measures for each order

* the relative error of the peak tip deflection, ``|peak - peak_exact| / peak_exact``;
* the largest difference of the tip histories over the run, relative to the
  exact peak;

against a measure ``r`` of the order's own run (what a run knows):

* ``hoc`` and ``foac`` truncate the geometry: ``r = peak / L``, the error is
  about ``c r^2``;
* ``zero`` omits the centrifugal stiffening, whatever the deflection:
  ``r = Omega_max / omega_1`` (the largest hub speed over the first natural
  frequency at rest), the error is about ``c r^2``.

The coefficients ``c = error / r^2`` (median, smallest and largest over the
cases with ``r`` above ``SMALL``, where the leading term dominates the
noise of which lobe of the response is the peak) and the ``floor`` (the
largest error among the cases below ``SMALL``) are the law
``runtime.transient.checks.MODEL_ERROR_LAW`` quotes.  Prints a Markdown table
and writes every case to OUT.json (default ``docs/figures/model_error/law.json``).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import runtime
from runtime.io.jsonfile import dumps
from runtime.io.provenance import provenance

#: (name, example scene, changes, modes) of the calibration cases.
PLATE = {"plate": "torque60_hoc"}
CASES = []
for tau in (2.0, 5.0, 10.0, 20.0, 30.0, 40.0, 60.0):
    CASES.append((f"plate torque {tau:g} N m", "torque60_hoc", {"motion.tau0": tau}, (4, 4)))
for tau in (2.0, 5.0, 10.0, 20.0, 30.0, 40.0, 60.0, 80.0):
    for J in (0.0, 0.1):
        CASES.append((f"beam torque {tau:g} N m, J_oh {J:g}", "fig5_beam",
                      {"motion.tau0": tau, "beam.EI": 50.08, "hub.J_oh": J}, (6, 1)))
for Om in (2.0, 4.0, 6.0, 8.0):
    CASES.append((f"Kane beam spin-up to {Om:g} rad/s", "beam_kane_hoc", {"motion.Omega_s": Om}, (6, 1)))
for Om in (10.0, 20.0):
    CASES.append((f"plate spin-up to {Om:g} rad/s", "spinup_hoc", {"motion.Omega_s": Om}, (4, 4)))

ORDERS = ("hoc", "foac", "zero")
#: The measure of each order's law, and below which value a case counts as small.
VARIABLE = {"hoc": "peak_over_L", "foac": "peak_over_L", "zero": "spin_ratio"}
SMALL = {"peak_over_L": 0.04, "spin_ratio": 0.2}
COMMON = {"integrator.rtol": 1e-10, "integrator.atol": 1e-12, "output.plots": False, "output.csv": False}


def _run(example: str, changes: dict, modes, order: str):
    scene = runtime.load_scene(example=example)
    ch = dict(COMMON, **changes, **{"model.order": order, "model.effects": None,
                                    "modes.Nx": modes[0], "modes.Ny": modes[1]})
    if scene.beam is not None:
        ch.pop("modes.Ny")
    return runtime.simulate(scene.replace(ch))


def _first_frequency(scene) -> float:
    """omega_1 [rad/s] of the scene's body at rest (its linear model)."""
    from runtime.model.linear import linear_model
    return float(linear_model(scene.configuration, scene.modes.Nx, scene.modes.Ny, order="zero").frequencies(0.0)[0])


def measure():
    rows = []
    for name, example, changes, modes in CASES:
        ex = _run(example, changes, modes, "exact")
        omega1 = _first_frequency(ex.scene)
        L = ex.scene.body.length
        peak_ex = ex.peak_tip[0]
        row = {"case": name, "example": example, "changes": changes, "modes": list(modes),
               "exact_peak_m": peak_ex, "exact_peak_over_L": peak_ex / L, "exact_status": ex.status,
               "omega_1": omega1}
        for order in ORDERS:
            r = _run(example, changes, modes, order)
            peak = r.peak_tip[0]
            n = min(r.t.size, ex.t.size)
            hist = float(np.max(np.abs(r.tip[:n] - ex.tip[:n]))) / peak_ex if n else float("nan")
            Om = float(np.max(np.abs(r.Omega))) if r.Omega.size else 0.0
            row[order] = {"status": r.status, "peak_m": peak, "peak_over_L": peak / L,
                          "Omega_max": Om, "spin_ratio": Om / omega1,
                          "peak_error": abs(peak - peak_ex) / peak_ex, "history_error": hist}
        rows.append(row)
        print(name, {o: f"{row[o]['peak_error']:.2e} ({row[o]['status']})" for o in ORDERS}, file=sys.stderr)
    return rows


def law(rows, order: str, measure: str = "peak_error") -> dict:
    """Median and range of ``error / r^2`` over the cases where the order ran to the
    end with ``r >= SMALL``, and the largest error of the smaller cases (``floor``)."""
    var = VARIABLE[order]
    done = [r[order] for r in rows if r[order]["status"] in ("ok", "invalid")]
    c = [d[measure] / d[var] ** 2 for d in done if d[var] >= SMALL[var]]
    floor = max((d[measure] for d in done if d[var] < SMALL[var]), default=0.0)
    if not c:
        return {"variable": var, "cases": 0, "floor": floor}
    return {"variable": var, "cases": len(c), "median": float(np.median(c)), "min": float(np.min(c)),
            "max": float(np.max(c)), "floor": float(floor)}


def main(argv=None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    out = Path(args[0] if args else "docs/figures/model_error/law.json")
    runtime.limit_blas_threads()
    rows = measure()
    laws = {o: {m: law(rows, o, m) for m in ("peak_error", "history_error")} for o in ORDERS}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(dumps({"provenance": provenance(command="python docs/scripts/model_error_law.py"),
                          "common": COMMON, "cases": rows, "law": laws}))
    print("| case | exact peak / L | " + " | ".join(f"{o} peak err" for o in ORDERS) + " |")
    print("|---|---|" + "---|" * len(ORDERS))
    for r in rows:
        cells = [f"{r[o]['peak_error']:.2e}" if r[o]["status"] in ("ok", "invalid") else r[o]["status"]
                 for o in ORDERS]
        print(f"| {r['case']} | {r['exact_peak_over_L']:.3f} | " + " | ".join(cells) + " |")
    for o in ORDERS:
        print(o, laws[o])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
