"""Compile kernel variants with cffi (API mode), cached by content hash.

One extension module per (structure, effect set, motion): it holds the
generated variant (``generated/<s>_<variant>.c``, or a custom effect set
rendered from ``generated/<s>_equations.json``) and the shared headers, and
links the hand-written runtime C (``runtime/native/csrc``: the adaptive integrator,
the system right-hand side, the work quadrature, dense linear algebra).  That
runtime C is the same for every variant, motion and mode count, so it is
compiled once per machine into cached object files (:func:`core_objects`)
rather than into every module.  Functions of the motion a scene does not use
are compiled out (``WITHOUT_FREE_HUB`` / ``WITHOUT_PRESCRIBED``).

Cache (``runtime.native.cache``: ``$ROTPLATE_CACHE`` or the platform's user cache
folder); a module is keyed by the SHA-256 of every source text, the compile
flags, the Python/cffi versions and the CPU.  A stamp file records the
SHA-256 of the built library, so a corrupted or truncated cache entry is
detected and rebuilt; a library that fails to load is removed and rebuilt
once.  Builds take an exclusive file lock (a holder that keeps it longer than
``ROTPLATE_LOCK_TIMEOUT`` seconds, default 600, is reported instead of waited
for), compile in a private temporary directory and move the result into place
atomically, so concurrent processes are safe; build folders left by a killed
process are removed by the next build.  A module links copies of the runtime
objects taken into its build folder under their lock, so that clearing the
cache meanwhile (``rotplate cache clear``, which leaves locked entries and
live build folders alone: :mod:`runtime.native.cache`) cannot take them away.
"""
from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from functools import lru_cache
from pathlib import Path

import cffi

from .cache import BUILD_PREFIX, MODULE_PREFIX, build_folder_prefix, cache_dir, owner_alive
from ..plumbing import environment
from ..plumbing.errors import KernelBuildError
from ..io.provenance import cpu_model as _cpu_model
from ..io.locks import FileLockTimeout, lock_timeout, locked
from ..model.equations import equations, variant_id
from ..plumbing.resources import csrc_dir, generated_dir

# -g0 overrides the -g of Python's own flags: debug information changes no
# instruction and is about a fifth of the compile time of a large kernel;
# array-bounds warnings are false alarms on the empty loops of small mode counts.
CFLAGS = ("-O3", "-std=c99", "-fno-math-errno", "-march=native", "-g0", "-Wno-array-bounds")
#: The runtime C every variant module links (``runtime/native/csrc``), compiled once.
CORE = ("ode", "linalg", "system", "work")
MOTIONS = ("free", "prescribed")
#: Seconds a kernel build waits for another process's build of the same module.
BUILD_LOCK_TIMEOUT = 600.0


def _cdef_of_header(text: str) -> str:
    """Declarations of a C header for ``ffi.cdef``: no preprocessor, no C++ guards."""
    out, skip = [], False
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("#ifdef __cplusplus"):
            skip = True
            continue
        if skip:
            skip = not s.startswith("#endif")
            continue
        if s.startswith("#"):
            continue
        out.append(line)
    return "\n".join(out)


def _variant_sources(structure: str, effects: tuple[str, ...]) -> tuple[str, dict[str, str]]:
    """(prefix, {file name: text}) of the generated C for one effect set."""
    prefix = f"{structure}_{variant_id(structure, effects)}"
    path = generated_dir() / f"{prefix}.c"
    if path.exists():
        files = {f"{prefix}.c": path.read_text(), f"{prefix}.h": path.with_suffix(".h").read_text()}
    else:  # a custom effect set: rendered from the same derived equations
        from derive import codegen  # jinja2 only; no SymPy
        rendered = codegen.render_variant(equations(structure), effects)
        files = {n: rendered[n] for n in (f"{prefix}.c", f"{prefix}.h")}
    files.update({
             "contract.h": (generated_dir() / "contract.h").read_text(),
             f"{structure}_model.h": (generated_dir() / f"{structure}_model.h").read_text()})
    return prefix, files


def _glue(structure: str, prefix: str, motion: str) -> str:
    """Binds the variant's kernel functions to the generic system context."""
    lines = [f'#include "{prefix}.h"', '#include "ode.h"', '#include "linalg.h"', '#include "system.h"', '#include "work.h"']
    if motion == "free":
        lines.append(f"static void free_mf(const void *s, const double *q, const double *qd, double Omega, "
                     f"double tau, double *M, double *Q) {{ {prefix}_free_mass_forces((const {structure}_model *)s, "
                     f"q, qd, Omega, tau, M, Q); }}")
        lines.append(f"static void jac(const void *s, const double *q, const double *qd, double Omega, double Omegadot, "
                     f"const double *qdd, double *Jq, double *Jv) {{ {prefix}_free_jacobian((const {structure}_model *)s, "
                     f"q, qd, Omega, Omegadot, qdd, Jq, Jv); }}")
        lines.append(f"static int solve(const void *s, int n, double *M, double *Q) {{ const {structure}_model *m = s; "
                     "return m->mass_L ? block_solve_hub(n - 1, m->mass_L, m->mass_x, m->mass_sxs, M, Q) "
                     ": cholesky_solve(n, M, Q); }")
        lines.append("void system_bind(system_ctx *c) { c->free_mf = free_mf; c->prescribed_mf = 0; "
                     "c->jacobian = jac; c->prescribed = 0; c->solve = solve; }")
        lines.append("void work_bind(work_ctx *w) { w->hub_momentum = 0; w->damping = 0; }")
    else:
        lines.append(f"static void prescribed_mf(const void *s, const double *q, const double *qd, double Omega, "
                     f"double Omegadot, double *M, double *Q) {{ {prefix}_prescribed_mass_forces((const {structure}_model *)s, "
                     f"q, qd, Omega, Omegadot, M, Q); }}")
        lines.append(f"static void jac(const void *s, const double *q, const double *qd, double Omega, double Omegadot, "
                     f"const double *qdd, double *Jq, double *Jv) {{ {prefix}_prescribed_jacobian((const {structure}_model *)s, "
                     f"q, qd, Omega, Omegadot, qdd, Jq, Jv); }}")
        lines.append(f"static int solve(const void *s, int n, double *M, double *Q) {{ const {structure}_model *m = s; "
                     "if (!m->mass_L) return cholesky_solve(n, M, Q); cholesky_substitute(n, m->mass_L, Q); return 0; }")
        lines.append("void system_bind(system_ctx *c) { c->prescribed_mf = prescribed_mf; c->free_mf = 0; "
                     "c->jacobian = jac; c->prescribed = 1; c->solve = solve; }")
        # the hub momentum for the work quadrature (csrc/work.h)
        lines.append(f"static double hub_momentum(const void *s, const double *q, const double *qd, double Omega) "
                     f"{{ return {prefix}_hub_momentum((const {structure}_model *)s, q, qd, Omega); }}")
        lines.append("void work_bind(work_ctx *w) { w->hub_momentum = hub_momentum; w->damping = 0; }")
    return "\n".join(lines) + "\n"


def _compiler_available() -> bool:
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    return shutil.which((environment.compiler() or cc).split()[0]) is not None


def build(structure: str, effects: tuple[str, ...], motion: str, sizes: tuple[int, ...] | None = None,
          scheme: str | None = None):
    """Compiled module (with ``.ffi`` and ``.lib``) for one kernel variant;
    with ``sizes = (Nx, Ny, nqx, nqz)`` the quadrature scheme alone, compiled
    for that mode count and grid (the generic module reads them at run time);
    with ``scheme`` that contraction scheme alone (default: both)."""
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {MOTIONS}, not {motion!r}")
    prefix, files = _variant_sources(structure, tuple(effects))
    files.update(_core_sources())
    cdef = "\n".join([_variant_cdef(structure, prefix, motion),
                      _cdef_of_header(files["ode.h"]), _cdef_of_header(files["system.h"]),
                      _cdef_of_header(files["work.h"]),
                      "void system_bind(system_ctx *c);", "void work_bind(work_ctx *w);"])
    defines = ["-DWITHOUT_PRESCRIBED" if motion == "free" else "-DWITHOUT_FREE_HUB"]
    if sizes:
        defines += [f"-DROTPLATE_{k}={int(v)}" for k, v in zip(("NX", "NY", "NQX", "NQZ"), sizes)]
        scheme = "quadrature"
    if scheme:
        defines.append("-DWITHOUT_LEGENDRE" if scheme == "quadrature" else "-DWITHOUT_QUADRATURE")
    glue = _glue(structure, prefix, motion)
    modname = f"{MODULE_PREFIX}{prefix}_{motion}_{_digest(cdef, glue, defines, files)}"
    return _load_or_build(modname, files, cdef, glue, defines)


def _variant_cdef(structure: str, prefix: str, motion: str) -> str:
    """The cffi declarations of a variant's kernel functions for one motion
    (``derive.codegen.render_cdef``, a jinja2 template), part of the module's
    cache key.  The rendered text is kept in the kernel cache, keyed by
    everything it is rendered from (derive/codegen.py, the template, the derived
    equations, the variant and the motion), so that loading a cached kernel
    imports neither jinja2 nor derive.codegen (~40 ms); a missing, unreadable or
    damaged copy is rendered again."""
    import derive

    here = Path(derive.__file__).parent
    key = hashlib.sha256()
    for text in (_read_bytes(here / "codegen.py"), _read_bytes(here / "templates" / "cdef.h.j2"),
                 _read_bytes(generated_dir() / f"{structure}_equations.json"), prefix.encode(), motion.encode()):
        key.update(text + b"\0")
    root = cache_dir()
    path = root / f"{MODULE_PREFIX}cdef_{prefix}_{motion}_{key.hexdigest()[:16]}.json"
    try:
        kept = json.loads(path.read_text())
        if hashlib.sha256(kept["cdef"].encode()).hexdigest() == kept["sha256"]:
            return kept["cdef"]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass
    from derive import codegen  # jinja2 only; no SymPy

    cdef = codegen.render_cdef(equations(structure), [prefix], (motion,))
    try:
        _write_stamp(path, {"cdef": cdef, "sha256": hashlib.sha256(cdef.encode()).hexdigest()})
    except OSError:           # not kept: rendered again next time
        pass
    return cdef


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError:
        return b""


def _digest(cdef: str, glue: str, defines: list, files: dict) -> str:
    """Cache key of a module: every source text, the flags, Python/cffi versions, the CPU."""
    key = hashlib.sha256()
    for part in [cdef, glue, *CFLAGS, *defines, sys.version, cffi.__version__, platform.machine(), _cpu_model()] + \
            [f"{n}\0{t}" for n, t in sorted(files.items())]:
        key.update(part.encode() + b"\0")
    return key.hexdigest()[:16]


def _core_sources() -> dict[str, str]:
    """{file name: text} of the runtime C every variant module links (``CORE``)."""
    return {f"{n}{ext}": (csrc_dir() / f"{n}{ext}").read_text() for n in CORE for ext in (".h", ".c")}


def core_objects(into: Path | None = None) -> list[str]:
    """Paths of the compiled runtime C (one object file per ``CORE`` source),
    built into the cache on first use under the same lock, stamp and atomic
    move as the modules; keyed like them by source texts, flags, compiler
    and CPU.  With ``into`` (a private build folder): copies of them made there
    under their lock, which a cache clear cannot remove before the link."""
    files = _core_sources()
    name = f"{MODULE_PREFIX}core_{_digest(' '.join(_compiler_command()), '', [], files)}"
    root = cache_dir()
    folder, stamp = root / name, root / f"{name}.json"
    objects = [folder / f"{n}.o" for n in CORE]
    if into is None and _objects_valid(objects, stamp):
        return [str(p) for p in objects]
    try:
        with locked(root / f"{name}.lock", lock_timeout(BUILD_LOCK_TIMEOUT)):
            if not _objects_valid(objects, stamp):    # another process may have built them
                _remove_stale_builds(root)
                _compile_objects(name, files, folder, stamp)
            if into is not None:
                objects = _copies(objects, into)
    except FileLockTimeout as e:
        raise KernelBuildError(f"runtime objects {name}: {e}") from None
    return [str(p) for p in objects]


def _copies(objects: list[Path], into: Path) -> list[Path]:
    """Copies of the runtime objects in the folder ``into`` (created)."""
    try:
        into.mkdir(exist_ok=True)
        return [Path(shutil.copy2(p, into / p.name)) for p in objects]
    except OSError as e:
        raise KernelBuildError(f"cannot copy the runtime objects into {into}: {e.strerror or e}") from None


def _objects_valid(objects: list[Path], stamp: Path) -> bool:
    try:
        want = json.loads(stamp.read_text())["sha256"]
        return all(p.exists() and want[p.name] == _sha256(p) for p in objects)
    except (OSError, ValueError, KeyError, TypeError):
        return False


@lru_cache(maxsize=None)
def _compiler_command() -> tuple[str, ...]:
    """The command setuptools compiles extension sources with (compiler, Python's
    flags, position-independent code), so the objects link into its modules."""
    import setuptools  # noqa: F401  (provides distutils where the standard library no longer does)
    from distutils.ccompiler import new_compiler
    from distutils.sysconfig import customize_compiler

    cc = new_compiler()
    customize_compiler(cc)
    return tuple(cc.compiler_so)


@contextlib.contextmanager
def _build_folder(what: str, cache: Path, files: dict):
    """A private build folder in the kernel cache holding ``files`` (name -> text),
    removed afterwards; says on stderr that ``what`` is being compiled."""
    if not _compiler_available():
        raise KernelBuildError("no C compiler found: the kernels are compiled on first use; "
                               "install one (e.g. `apt-get install gcc`) or set CC")
    # on a terminal, first erase the line a progress bar may be drawing (another process's,
    # e.g. a sweep's driver): the message then stands on a line of its own
    erase = "\r\033[K" if sys.stderr.isatty() else ""
    print(f"{erase}rotplate: compiling {what} (first use; cached in {cache})", file=sys.stderr, flush=True)
    try:
        tmpdir = tempfile.TemporaryDirectory(dir=cache, prefix=build_folder_prefix())
    except OSError as e:
        raise KernelBuildError(f"cannot compile in the kernel cache {cache}: {e.strerror or e}") from None
    with tmpdir as tmp:
        tmp = Path(tmp)
        try:
            for name, text in files.items():
                (tmp / name).write_text(text)
        except OSError as e:
            raise KernelBuildError(f"cannot write kernel sources into {tmp}: {e.strerror or e}") from None
        yield tmp


def _write_stamp(stamp: Path, record: dict) -> None:
    """The cache entry's stamp, replaced atomically (its presence means the entry is whole)."""
    part = stamp.with_suffix(f".json.{os.getpid()}.part")
    part.write_text(json.dumps(record))
    os.replace(part, stamp)


def _compile_objects(name: str, files: dict, folder: Path, stamp: Path) -> None:
    with _build_folder(f"the runtime C {name}", folder.parent, files) as tmp:
        out = tmp / "objects"
        try:
            out.mkdir()
        except OSError as e:
            raise KernelBuildError(f"cannot write kernel sources into {tmp}: {e.strerror or e}") from None
        for n in CORE:
            cmd = [*_compiler_command(), *CFLAGS, f"-I{tmp}", "-c", str(tmp / f"{n}.c"), "-o", str(out / f"{n}.o")]
            run = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if run.returncode != 0:
                tail = (run.stderr or run.stdout).strip().splitlines()[-3:]
                raise KernelBuildError(f"compiling {n}.c failed: " + " / ".join(tail))
        sums = {p.name: _sha256(p) for p in out.iterdir()}
        try:
            if folder.exists():                      # an invalid earlier build (we hold the lock)
                shutil.rmtree(folder)
            os.replace(out, folder)
            _write_stamp(stamp, {"objects": name, "sha256": sums})
        except OSError as e:
            shutil.rmtree(folder, ignore_errors=True)
            stamp.unlink(missing_ok=True)
            raise KernelBuildError(f"cannot store {name} in the cache {folder.parent}: {e.strerror or e}") from None


def build_csrc(name: str, uses: tuple[str, ...] = ("linalg",)):
    """Compiled module for a piece of ``runtime/native/csrc``: ``name.c`` with its API in
    ``name.h`` (e.g. ``eigen``), linked with the ``uses`` parts; cached like the
    variants."""
    files = {f"{part}{ext}": (csrc_dir() / f"{part}{ext}").read_text() for part in (name, *uses) for ext in (".h", ".c")}
    cdef = _cdef_of_header(files[f"{name}.h"])
    glue = f'#include "{name}.h"\n'
    return _load_or_build(f"{MODULE_PREFIX}{name}_{_digest(cdef, glue, [], files)}", files, cdef, glue, [])


def _lib_path(directory: Path, modname: str) -> Path:
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    return directory / f"{modname}{suffix}"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _import(path: Path, modname: str):
    spec = importlib.util.spec_from_file_location(modname, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _valid(lib: Path, stamp: Path) -> bool:
    try:
        return lib.exists() and json.loads(stamp.read_text())["sha256"] == _sha256(lib)
    except (OSError, ValueError, KeyError):
        return False


_LOADED: dict = {}


def _load_or_build(modname: str, files: dict, cdef: str, glue: str, defines: list):
    if modname in _LOADED:
        return _LOADED[modname]
    root = cache_dir()
    lib, stamp = _lib_path(root, modname), root / f"{modname}.json"
    module = _try_import(lib, stamp, modname)
    for attempt in (1, 2):
        if module is not None:
            break
        try:
            with locked(root / f"{modname}.lock", lock_timeout(BUILD_LOCK_TIMEOUT)):
                module = _try_import(lib, stamp, modname)     # another process may have built it
                if module is None:
                    _remove_stale_builds(root)
                    _compile(modname, files, cdef, glue, defines, lib, stamp)
                    module = _try_import(lib, stamp, modname, final=attempt == 2)
        except FileLockTimeout as e:
            raise KernelBuildError(f"kernel {modname}: {e}") from None
    _LOADED[modname] = module
    return module


def _try_import(lib: Path, stamp: Path, modname: str, final: bool = False):
    """The cached module, or None when it is absent, stale or does not load
    (then its files are removed so that it is rebuilt)."""
    if not _valid(lib, stamp):
        return None
    try:
        return _import(lib, modname)
    except (ImportError, OSError) as e:
        for p in (lib, stamp):
            p.unlink(missing_ok=True)
        if final:
            raise KernelBuildError(f"kernel {modname} was rebuilt but still does not load: {e}") from None
        return None


def _remove_stale_builds(root: Path) -> None:
    """Build folders whose process is gone (killed during a compile)."""
    for d in root.glob(f"{BUILD_PREFIX}*"):
        if d.is_dir() and not owner_alive(d):
            shutil.rmtree(d, ignore_errors=True)


def _compile(modname, files, cdef, glue, defines, lib: Path, stamp: Path) -> None:
    with _build_folder(f"kernel {modname}", lib.parent, files) as tmp:
        ffi = cffi.FFI()
        ffi.cdef(cdef)
        linked = {f"{n}.c" for n in CORE} if "ode.c" in files else set()
        sources = [str(tmp / n) for n in sorted(files) if n.endswith(".c") and n not in linked]
        objects = core_objects(into=tmp / "core") if linked else []
        ffi.set_source(modname, glue, sources=sources, include_dirs=[str(tmp)], extra_objects=objects,
                       extra_compile_args=list(CFLAGS) + defines, libraries=["m"])
        try:
            built = Path(ffi.compile(tmpdir=str(tmp), verbose=False))
        except Exception as exc:  # distutils/setuptools raise several types
            raise KernelBuildError(f"compiling {modname} failed: {exc}") from exc
        try:
            part = lib.with_suffix(lib.suffix + f".{os.getpid()}.part")
            shutil.copyfile(built, part)
            os.replace(part, lib)
            _write_stamp(stamp, {"module": modname, "sha256": _sha256(lib)})
        except OSError as e:
            for p in (part, lib, stamp):
                p.unlink(missing_ok=True)
            raise KernelBuildError(f"cannot store kernel {modname} in the cache {lib.parent}: "
                                   f"{e.strerror or e}") from None
