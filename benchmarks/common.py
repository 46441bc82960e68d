"""Shared benchmark helpers: machine description, thread-CPU timing of
interleaved contenders, the machine's FMA peak, markdown tables."""
from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:          # run from a checkout without installing
    sys.path.insert(0, str(ROOT))
CACHE = Path(os.environ.get("ROTPLATE_BENCH_CACHE", ROOT / "benchmarks" / ".cache"))


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def versions() -> dict:
    import cffi
    import scipy
    import sympy
    out = {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
           "sympy": sympy.__version__, "cffi": cffi.__version__}
    try:
        import Cython
        import pydy
        out.update(pydy=pydy.__version__, cython=Cython.__version__)
    except ImportError:
        pass
    try:
        cc = subprocess.run(["cc", "--version"], capture_output=True, text=True, check=True).stdout
        out["cc"] = cc.splitlines()[0]
    except (OSError, subprocess.CalledProcessError):
        pass
    return out


def machine() -> str:
    """One line: CPU, cores, versions (the text the older benchmarks print)."""
    import scipy
    return (f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"NumPy {np.__version__}, SciPy {scipy.__version__}; BLAS threads pinned to 1")


def machine_info() -> dict:
    from runtime.build import CFLAGS
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "platform": platform.platform(),
            "blas_threads": os.environ.get("ROTPLATE_THREADS", "1"), "cflags": list(CFLAGS)}


def interleaved(contenders: dict, rounds: int = 3) -> dict:
    """Run each zero-argument callable (returning seconds per call, measured in
    thread CPU time by the callable itself) once per round, contenders
    interleaved; ``{name: {"median": s, "rounds": [...]}}``."""
    out = {name: [] for name in contenders}
    for _ in range(rounds):
        for name, fn in contenders.items():
            out[name].append(float(fn()))
    return {k: {"median": statistics.median(v), "rounds": v} for k, v in out.items()}


def thread_time(fn, number: int = 1) -> float:
    """Thread CPU seconds per call of ``number`` calls of ``fn``."""
    t0 = time.thread_time()
    for _ in range(number):
        fn()
    return (time.thread_time() - t0) / number


def process_time(fn, number: int = 1) -> float:
    """Process CPU seconds (all threads) per call."""
    t0 = time.process_time()
    for _ in range(number):
        fn()
    return (time.process_time() - t0) / number


_PEAK = r"""
#include <time.h>
typedef double v8 __attribute__((vector_size(64)));
double fma_peak(long n, double *sink)
{
    v8 a[16], x = {1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0}, y = {1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9, 1e-9};
    for (int i = 0; i < 16; ++i) a[i] = x * (double)(i + 1);
    struct timespec t0, t1;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
    for (long k = 0; k < n; ++k)
        for (int i = 0; i < 16; ++i) a[i] = a[i] * x + y;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t1);
    v8 s = a[0];
    for (int i = 1; i < 16; ++i) s += a[i];
    for (int i = 0; i < 8; ++i) sink[i] = s[i];
    return (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
}
"""


def fma_peak() -> dict:
    """Measured double-precision FMA peak of one core (16 independent 512-bit
    FMA chains, compiled with the kernels' flags): FMAs per second."""
    from runtime.build import CFLAGS, _load_or_build
    import hashlib
    name = "_bench_peak_" + hashlib.sha256((_PEAK + " ".join(CFLAGS)).encode()).hexdigest()[:12]
    mod = _load_or_build(name, {}, "double fma_peak(long n, double *sink);", _PEAK, [])
    sink = mod.ffi.new("double[8]")
    n = 20_000_000
    best = min(mod.lib.fma_peak(n, sink) for _ in range(5))
    return {"fma_per_s": n * 16 * 8 / best, "note": "16 independent chains of 8-wide FMAs, best of 5"}


def table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def us(s: float) -> str:
    return f"{s * 1e6:.2f}" if s < 1e-4 else f"{s * 1e6:.1f}" if s < 1e-2 else f"{s * 1e6:.0f}"
