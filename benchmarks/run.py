"""``make bench``: run every benchmark and write docs/benchmarks.md.

Usage: python benchmarks/run.py [NAME ...]   (names: kernels, simulate, modal)
"""
from __future__ import annotations

import contextlib
import importlib
import io
import os
import sys
import time

from common import ROOT, machine

import runtime  # noqa: F401  (pins BLAS threads)

BENCHES = {"kernels": "bench_kernels", "simulate": "bench_simulate", "modal": "bench_modal", "sweep": "bench_sweep"}


def main(argv) -> int:
    names = argv or list(BENCHES)
    load0 = os.getloadavg()[0]
    parts = ["# Benchmarks", "",
             f"Machine: {machine()}.  Command: `make bench` (`python benchmarks/run.py`), "
             f"run on {time.strftime('%Y-%m-%d')}.  Ratios are against baselines measured in the same run.", ""]
    for name in names:
        mod = importlib.import_module(BENCHES[name])
        t0 = time.perf_counter()
        if hasattr(mod, "run"):
            text = mod.run()
        else:                                   # a script that prints markdown
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                mod.main()
            text = buf.getvalue()
        print(text, flush=True)
        parts += [text, f"_({name}: {time.perf_counter() - t0:.0f} s)_", ""]
    parts += [f"Load average (1 min) at the start / end of this run: {load0:.2f} / {os.getloadavg()[0]:.2f}. "
              "Absolute times on this VM vary up to ~2x between runs on the same day (host "
              "contention); compare the ratios, which are measured within one run.", ""]
    out = ROOT / "docs" / "benchmarks.md"
    if set(names) == set(BENCHES):
        from runtime.files import write_text
        write_text(out, "\n".join(parts))
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.exit(main(sys.argv[1:]))
