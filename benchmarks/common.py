"""Shared benchmark helpers: the machine and versions (runtime's provenance, so a
benchmark describes its machine as every result does), thread-CPU timing of
interleaved contenders, the machine's FMA peak, markdown tables.

The benchmarks time what users call (``runtime.build_model``, ``simulate``,
``modal``, ``sweep``) through the public API.  Where they time one layer below
it (the C right-hand side in a loop, a contraction scheme, the size-generic
module), they import that stage's module, because that layer is what is
measured: a Python call around it would add its own overhead to the number.
"""
from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:          # run from a checkout without installing
    sys.path.insert(0, str(ROOT))
CACHE = Path(os.environ.get("ROTPLATE_BENCH_CACHE", ROOT / "benchmarks" / ".cache"))


def versions() -> dict:
    """The software versions of a result (``runtime.io.provenance.environment``),
    with SymPy and the benchmark-only baselines."""
    import sympy

    from runtime.io.provenance import environment
    out = dict(environment(), sympy=sympy.__version__)
    try:
        import Cython
        import pydy
        out.update(pydy=pydy.__version__, cython=Cython.__version__)
    except ImportError:
        pass
    return out


def machine_info() -> dict:
    """The machine of a result (``runtime.io.provenance.machine``), with the BLAS
    threads and the kernels' compiler flags."""
    from runtime.io.provenance import machine
    from runtime.native.build import CFLAGS
    return dict(machine(), blas_threads=os.environ.get("ROTPLATE_THREADS", "1"), cflags=list(CFLAGS))


def machine() -> str:
    """One line: CPU, cores, versions (the text the older benchmarks print)."""
    m, v = machine_info(), versions()
    return (f"{m['cpu']}, {m['cores']} cores, Python {v['python']}, NumPy {v['numpy']}, SciPy {v['scipy']}; "
            f"BLAS threads pinned to {m['blas_threads']}")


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
#include <string.h>
#include <time.h>

/* The widest FMA instruction this compiler targets here, and enough
   independent chains to cover its latency on two FMA ports without spilling
   registers (16 vector registers below AVX-512, 32 with it). */
#if defined(__AVX512F__)
#include <immintrin.h>
typedef __m512d vec;
#define W 8
#define NCH 16
#define SET1 _mm512_set1_pd
#define FMA _mm512_fmadd_pd
#elif defined(__AVX__) && defined(__FMA__)
#include <immintrin.h>
typedef __m256d vec;
#define W 4
#define NCH 10
#define SET1 _mm256_set1_pd
#define FMA _mm256_fmadd_pd
#else
typedef double vec;
#define W 1
#define NCH 8
#define SET1(v) (v)
#define FMA(a, b, c) ((a) * (b) + (c))
#endif

/* The same arithmetic written as the generated kernels write it (a * x + y),
   compiled with the kernels' flags: whether it becomes FMAs is their choice. */
typedef double vplain __attribute__((vector_size(8 * W)));

static double seconds(struct timespec t0, struct timespec t1)
{
    return (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
}

int fma_width(void) { return W; }
int fma_chains(void) { return NCH; }

double fma_peak(long n, double *sink)
{
    vec a[NCH], x = SET1(1.0), y = SET1(1e-9);
    for (int i = 0; i < NCH; ++i) a[i] = SET1((double)(i + 1));
    struct timespec t0, t1;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
    for (long k = 0; k < n; ++k)
        for (int i = 0; i < NCH; ++i) a[i] = FMA(a[i], x, y);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t1);
    double s = 0.0, lane[W];
    for (int i = 0; i < NCH; ++i) {
        memcpy(lane, &a[i], sizeof lane);
        for (int l = 0; l < W; ++l) s += lane[l];
    }
    *sink = s;
    return seconds(t0, t1);
}

double muladd_peak(long n, double *sink)
{
    vplain a[NCH], x, y;
    for (int l = 0; l < W; ++l) { x[l] = 1.0; y[l] = 1e-9; }
    for (int i = 0; i < NCH; ++i) a[i] = x * (double)(i + 1);
    struct timespec t0, t1;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
    for (long k = 0; k < n; ++k)
        for (int i = 0; i < NCH; ++i) a[i] = a[i] * x + y;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t1);
    double s = 0.0;
    for (int i = 0; i < NCH; ++i)
        for (int l = 0; l < W; ++l) s += a[i][l];
    *sink = s;
    return seconds(t0, t1);
}
"""

_PEAK_CDEF = """
int fma_width(void);
int fma_chains(void);
double fma_peak(long n, double *sink);
double muladd_peak(long n, double *sink);
"""


def fma_peak() -> dict:
    """Measured double-precision FMA peak of one core: the widest FMA
    instruction the kernels' flags target (AVX-512, AVX2 or scalar), in enough
    independent chains to hide its latency; plus the rate of the same
    ``a * x + y`` written as plain C and compiled with the kernels' flags,
    which is an FMA only when those flags let the compiler contract it.
    Rates in (multiply-add pairs) per second, best of 5."""
    from runtime.native.build import CFLAGS, _load_or_build
    import hashlib
    name = "_bench_peak_" + hashlib.sha256((_PEAK + " ".join(CFLAGS)).encode()).hexdigest()[:12]
    mod = _load_or_build(name, {}, _PEAK_CDEF, _PEAK, [])
    sink = mod.ffi.new("double[1]")
    width, chains = mod.lib.fma_width(), mod.lib.fma_chains()
    n = 160_000_000 // (width * chains)
    per_call = n * width * chains
    fma = min(mod.lib.fma_peak(n, sink) for _ in range(5))
    plain = min(mod.lib.muladd_peak(n, sink) for _ in range(5))
    return {"fma_per_s": per_call / fma, "muladd_per_s": per_call / plain, "width": width, "chains": chains,
            "note": f"{chains} independent chains of {width}-wide FMA instructions, best of 5"}


def table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def us(s: float) -> str:
    return f"{s * 1e6:.2f}" if s < 1e-4 else f"{s * 1e6:.1f}" if s < 1e-2 else f"{s * 1e6:.0f}"
