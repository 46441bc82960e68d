"""What a process imports: the package's import, the command line's parser and a
small cached run load only what they need (the import graph, not timings: those
are ``benchmarks/bench_startup.py``'s).

* ``import runtime`` and ``rotplate --version`` / building the parser import
  none of the heavy dependencies (NumPy, SciPy, matplotlib, pandas, xarray,
  Dask, jinja2, SymPy, cffi, filelock);
* a run of a shipped scene whose kernel is cached imports neither jinja2 nor
  SymPy nor ``derive.codegen`` (the kernel's declarations come from the
  kernel cache, the variant's name and tensors from its generated metadata),
  nor the plotting and table libraries it does not use;
* the names the runtime gives the standard effect sets without
  ``derive.codegen`` are codegen's.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

HEAVY = ("numpy", "scipy", "matplotlib", "pandas", "xarray", "dask", "distributed", "jinja2", "sympy", "cffi",
         "filelock", "derive.codegen", "threadpoolctl", "tqdm")
#: what a small run without plots or CSV must not import (it needs NumPy and cffi)
NOT_IN_A_RUN = ("jinja2", "sympy", "derive.codegen", "matplotlib", "pandas", "xarray", "dask", "distributed",
                "scipy", "filelock")


def _python(code: str, *args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


def _loaded(names) -> str:
    """Code that prints which of ``names`` (packages and their submodules) are in sys.modules."""
    return (f"import json, sys; names = {list(names)!r}; "
            "print(json.dumps(sorted(n for n in names if any(m == n or m.startswith(n + '.') for m in sys.modules))))")


def _last_json(p: subprocess.CompletedProcess):
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_import_runtime_loads_no_heavy_dependency():
    p = _python("import runtime\n" + _loaded(HEAVY))
    assert _last_json(p) == []


def test_the_parser_and_version_load_no_heavy_dependency():
    code = ("import runtime.cli.main as m\n"
            "m._parser().parse_args(['run', '--example', 'torque5_hoc'])\n"
            "try:\n    m.main(['--version'])\nexcept SystemExit as e:\n    assert e.code == 0, e.code\n"
            + _loaded(HEAVY + ("runtime.cli.scenes", "runtime.cli.studies", "runtime.cli.sweep")))
    p = _python(code)
    assert "rotplate " in p.stdout
    assert _last_json(p) == []


def test_a_cached_small_run_loads_no_code_generator(tmp_path):
    """The second of two identical runs (the first may compile the kernel and keep its
    declarations in the cache) imports no code generator, no SymPy, no plotting."""
    code = ("import sys, runtime.cli.main as m\n"
            "rc = m.main(sys.argv[1:])\n"
            "assert rc == 0, rc\n" + _loaded(NOT_IN_A_RUN + ("numpy", "cffi")))
    args = ["run", "--example", "torque5_hoc", "--set", "modes.Nx=2", "--set", "modes.Ny=2",
            "--set", "output.plots=false", "--set", "output.csv=false", "--quiet"]
    for k in range(2):
        p = _python(code, *args, "--out", str(tmp_path / f"r{k}"), cwd=tmp_path)
        loaded = _last_json(p)
    assert loaded == ["cffi", "numpy"], (loaded, p.stderr)
    assert "compiling" not in p.stderr


@pytest.mark.parametrize("structure", ["plate", "beam", "plate_ext", "beam_ext", "plate_exact", "beam_exact"])
def test_variant_names_and_tensors_are_codegens(structure):
    from derive import codegen

    from runtime.model.equations import equations, variant_id, variant_metadata
    data = equations(structure)
    sets = [tuple(s) for s in data["orders"].values()]
    sets += [tuple(e for k, e in enumerate(data["effects"]) if k % 3 != r) for r in range(3)]   # custom sets
    sets += [tuple(reversed(s)) for s in sets[:1]]                                              # order-free
    for effects in sets:
        assert variant_id(structure, effects) == codegen.variant_id(data, effects), effects
        meta = variant_metadata(structure, effects)
        assert meta["variant"] == codegen.variant_id(data, effects)
        assert meta["tensors"] == codegen.tensors_used(data, effects), effects


def test_kernel_declarations_kept_in_the_cache_are_checked(tmp_path, monkeypatch):
    """The cffi declarations a module's cache key is computed from come from the kernel
    cache when kept there, equal to the rendered ones; a damaged copy is rendered again."""
    from derive import codegen

    from runtime.model.equations import equations
    from runtime.native import build
    monkeypatch.setenv("ROTPLATE_CACHE", str(tmp_path))
    want = codegen.render_cdef(equations("plate"), ["plate_hoc"], ("free",))
    assert build._variant_cdef("plate", "plate_hoc", "free") == want
    (kept,) = tmp_path.glob("_rotplate_cdef_plate_hoc_free_*.json")
    assert build._variant_cdef("plate", "plate_hoc", "free") == want
    for damage in ("{", json.dumps({"cdef": want + "x", "sha256": json.loads(kept.read_text())["sha256"]})):
        kept.write_text(damage)
        assert build._variant_cdef("plate", "plate_hoc", "free") == want
    assert json.loads(kept.read_text())["cdef"] == want                     # written again
    other = build._variant_cdef("plate", "plate_hoc", "prescribed")
    assert other == codegen.render_cdef(equations("plate"), ["plate_hoc"], ("prescribed",)) != want
