"""``make bench``: run the benchmarks, write ``benchmarks/results.json`` (every
measured number, with date, machine, load average, versions, command) and
render ``docs/benchmarks.md`` from it.

Usage: python benchmarks/run.py [NAME ...]     (names: kernels, simulate, modal, sweep, exact, startup, ensemble)
       python benchmarks/run.py --render       (docs/benchmarks.md from the results file)
       python benchmarks/run.py --no-pydy ...  (skip the PyDy baseline)

PyDy is a benchmark-only dependency (``pip install -e .[bench]``); without it
the PyDy rows are left out and the run says so.
"""
from __future__ import annotations

import importlib
import json
import os
import sys
import time

from common import ROOT, machine_info, versions

import runtime  # noqa: F401  (pins BLAS threads)

BENCHES = {"kernels": "bench_kernels", "simulate": "bench_simulate", "modal": "bench_modal", "sweep": "bench_sweep",
           "exact": "bench_exact", "startup": "bench_startup", "ensemble": "bench_ensemble"}
RESULTS = ROOT / "benchmarks" / "results.json"
DOC = ROOT / "docs" / "benchmarks.md"


def _have_pydy() -> bool:
    try:
        import Cython  # noqa: F401
        import pydy  # noqa: F401
        return True
    except ImportError:
        return False


def render(res: dict) -> str:
    m, v = res["machine"], res["versions"]
    head = ["# Benchmarks", "",
            f"Produced by `{res['command']}` on {res['date']} ({res['wall_s']:.0f} s): every number below is "
            "in `benchmarks/results.json` from the same run; ratios are against baselines measured in that run.",
            "",
            f"Machine: {m['cpu']}, {m['cores']} cores ({m['platform']}); load average (1 min) at start / end "
            f"{res['load'][0]:.2f} / {res['load'][1]:.2f} (the VM is shared: absolute times vary between runs, "
            "ratios within a run much less). BLAS threads pinned to 1. Kernel flags: "
            f"`{' '.join(m['cflags'])}`. Versions: " + ", ".join(f"{k} {x}" for k, x in v.items()) + ".", ""]
    if not res.get("pydy", True):
        head += ["PyDy is not installed (`pip install -e .[bench]`): its rows are missing.", ""]
    parts = head
    for name in BENCHES:
        if name in res["results"]:
            parts += [_markdown(name, res["results"][name]), f"_({name}: {res['seconds'][name]:.0f} s)_", ""]
    return "\n".join(parts)


def _markdown(name: str, result) -> str:
    """A benchmark's section: rendered from its results, or the markdown a
    benchmark that reports text returned (kept verbatim in the results file)."""
    if isinstance(result, dict) and set(result) == {"markdown"}:
        return result["markdown"]
    return importlib.import_module(BENCHES[name]).markdown(result)


def _run(mod, name: str, pydy: bool):
    import inspect
    kw = {"pydy": pydy} if "pydy" in inspect.signature(mod.run).parameters else {}
    out = mod.run(**kw)
    return {"markdown": out} if isinstance(out, str) else out


def main(argv) -> int:
    if "--render" in argv:
        res = json.loads(RESULTS.read_text())
        from runtime.io.files import write_text
        write_text(DOC, render(res))
        print(f"wrote {DOC}")
        return 0
    pydy = "--no-pydy" not in argv and _have_pydy()
    names = [a for a in argv if not a.startswith("--")] or list(BENCHES)
    t_start = time.perf_counter()
    res = {"date": time.strftime("%Y-%m-%d %H:%M %Z"), "command": "make bench (python benchmarks/run.py"
           + (" " + " ".join(argv) if argv else "") + ")", "machine": machine_info(), "versions": versions(),
           "pydy": pydy, "load": [os.getloadavg()[0]], "results": {}, "seconds": {}}
    for name in names:
        mod = importlib.import_module(BENCHES[name])
        t0 = time.perf_counter()
        res["results"][name] = _run(mod, name, pydy)
        res["seconds"][name] = time.perf_counter() - t0
        print(_markdown(name, res["results"][name]), flush=True)
    res["load"].append(os.getloadavg()[0])
    res["wall_s"] = time.perf_counter() - t_start
    if set(names) == set(BENCHES):
        from runtime.io.files import write_text
        from runtime.io.jsonfile import dumps
        write_text(RESULTS, dumps(res))
        write_text(DOC, render(res))
        print(f"wrote {RESULTS} and {DOC}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "benchmarks"))
    sys.exit(main(sys.argv[1:]))
