"""docs/stability.md figure: energy and momentum drift over 100 s of free
rotation after the 60 N m pulse (hoc, 3x4 modes), at rtol 1e-8 and 1e-10.

Run: python docs/scripts/long_free_rotation.py   (the table states the wall times)
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import runtime  # noqa: E402
from runtime.plots.figures import PAGE, figure_bytes, new_figure, style  # noqa: E402
from runtime.io.files import write_bytes, write_text  # noqa: E402
from runtime.transient.simulate import simulate  # noqa: E402


def main():
    base = runtime.load_scene(ROOT / "scenes" / "torque60_hoc.toml")
    lines = ["| rtol | wall [s] | RHS evals | energy drift at 100 s | slope [1/s] | momentum drift |",
             "|---|---|---|---|---|---|"]
    with style():
        fig, ax = new_figure(PAGE, 3.2)
        for rtol in (1e-8, 1e-10):
            sc = base.replace({"time.t_end": 102.0, "time.n_out": 10201,
                               "integrator.rtol": rtol, "integrator.atol": rtol * 1e-2})
            r = simulate(sc)
            free = r.t >= 2.0
            t, E, H = r.t[free] - 2.0, r.E[free], r.H[free]
            dE = np.abs(E - E[0]) / abs(E[0])
            dH = np.abs(H - H[0]) / np.max(np.abs(r.H))
            slope = np.polyfit(t[t > 1], dE[t > 1], 1)[0]
            ax.semilogy(t[1:], dE[1:], label=f"energy, rtol {rtol:g}")
            ax.semilogy(t[1:], np.maximum(dH[1:], 1e-17), ":", label=f"momentum, rtol {rtol:g}")
            lines.append(f"| {rtol:g} | {r.wall_time:.0f} | {r.nfev} | {dE[-1]:.2e} | {slope:.2e} | {dH.max():.1e} |")
        ax.set(xlabel="time since the pulse ended [s]", ylabel="relative drift",
               title="torque60_hoc: free rotation after the pulse")
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    write_bytes(ROOT / "docs" / "figures" / "long_free_rotation.png", figure_bytes(fig, "png"))
    write_text(ROOT / "docs" / "figures" / "long_free_rotation.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
