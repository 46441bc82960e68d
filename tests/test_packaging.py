"""The package as users get it: a wheel installed anywhere, a thin runtime, the
declared Python versions, one version number, no import cycles."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from docs_snippets import argv, command_lines, is_concrete, is_long, python_blocks

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


def _pyproject() -> dict:
    from runtime.scene.reader import tomllib
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


# ---------------------------------------------------------------------------
# the installed wheel


def _clean_env(**extra) -> dict:
    """The environment of a fresh shell: no checkout on the path, no active venv,
    none of the test session's settings (a user's default build)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "ROTPLATE_SPECIALIZE")}
    env.update({k: str(v) for k, v in extra.items()})
    return env


#: the module fixtures below are built once: these tests share one pytest-xdist worker
pytestmark = pytest.mark.xdist_group("test_packaging")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A wheel built from this checkout, installed (without extras) into a fresh venv."""
    tmp = tmp_path_factory.mktemp("wheel")
    subprocess.run([PY, "-m", "build", "--wheel", "--outdir", str(tmp / "dist"), str(ROOT)],
                   check=True, capture_output=True, text=True)
    wheels = list((tmp / "dist").glob("rotplate-*.whl"))
    assert len(wheels) == 1
    venv = tmp / "venv"
    subprocess.run([PY, "-m", "venv", str(venv)], check=True)
    # --no-compile: byte-compiling every dependency (numpy, SciPy, matplotlib, Dask, ...) is
    # 30 s of CPU; the commands below compile the modules they import, on first import
    pip = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "--no-compile",
                          str(wheels[0])], capture_output=True, text=True, env=_clean_env(), cwd=tmp)
    assert pip.returncode == 0, pip.stderr[-2000:]
    return {"venv": venv, "wheel": wheels[0], "tmp": tmp}


def _in_venv(installed, *args, cwd, session_cache: bool = False):
    """A command of the installed wheel, in a fresh shell's environment, on the wheel's own
    empty kernel cache (first use); with ``session_cache`` on the test session's cache and
    kernel settings instead: the wheel's sources are the checkout's, so its kernels are the
    ones the session has compiled (the docs' blocks need not compile them again)."""
    if session_cache:
        from runtime.native.cache import configured_cache
        settings = {"ROTPLATE_CACHE": configured_cache()[0]}
        if os.environ.get("ROTPLATE_SPECIALIZE") is not None:
            settings["ROTPLATE_SPECIALIZE"] = os.environ["ROTPLATE_SPECIALIZE"]
        env = _clean_env(**settings)
    else:
        env = _clean_env(ROTPLATE_CACHE=installed["tmp"] / "kernels")
    env.pop("PYTHONDONTWRITEBYTECODE", None)     # a user's shell keeps the bytecode it compiles
    return subprocess.run([str(installed["venv"] / "bin" / args[0]), *args[1:]], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_wheel_carries_the_generated_kernels_the_c_sources_and_the_scenes(installed):
    import zipfile
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    generated = {p.name for p in (ROOT / "generated").iterdir()}
    assert {f"runtime/generated/{n}" for n in generated} <= names
    assert {f"runtime/native/csrc/{p.name}" for p in (ROOT / "runtime" / "native" / "csrc").iterdir()} <= names
    assert {f"runtime/scenes/{p.name}" for p in (ROOT / "scenes").glob("*.toml")} <= names
    assert {f"derive/templates/{p.name}" for p in (ROOT / "derive" / "templates").glob("*.j2")} <= names
    assert any(n.endswith("licenses/LICENSE") for n in names)


def test_installed_package_runs_a_shipped_scene_from_any_folder(installed, tmp_path):
    """`rotplate run --example` from an unrelated folder gives the same bytes as
    the checkout: same kernel sources, same machine, same trajectory."""
    args = ["--example", "torque5_hoc", "--set", "time.t_end=0.3", "--set", "modes.Nx=2",
            "--set", "modes.Ny=2", "--quiet", "--out", "res"]
    away = tmp_path / "elsewhere"
    away.mkdir()
    p = _in_venv(installed, "rotplate", "run", *args, cwd=away)
    assert p.returncode == 0, p.stderr
    summary = json.loads((away / "res" / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["rotplate"]["version"] == _pyproject_version()
    assert summary["rotplate"]["source"] is None              # no checkout behind an installed wheel
    here = tmp_path / "checkout"
    here.mkdir()
    q = subprocess.run([PY, "-m", "runtime", "run", *args], cwd=here, capture_output=True, text=True,
                       env=_clean_env(PYTHONPATH=ROOT))
    assert q.returncode == 0, q.stderr
    assert (away / "res" / "trajectory.npz").read_bytes() == (here / "res" / "trajectory.npz").read_bytes()


def test_installed_commands_work_without_sympy(installed, tmp_path):
    p = _in_venv(installed, "python", "-c", "import importlib.util, runtime, sys; "
                 "print(importlib.util.find_spec('sympy') is None, 'sympy' in sys.modules)", cwd=tmp_path)
    assert p.returncode == 0 and p.stdout.split() == ["True", "False"], p.stderr
    assert _in_venv(installed, "rotplate", "--version", cwd=tmp_path).stdout.strip() == \
        f"rotplate {_pyproject_version()}"
    listing = _in_venv(installed, "rotplate", "examples", cwd=tmp_path)
    assert listing.returncode == 0 and "torque60_hoc" in listing.stdout and "table1_modal" in listing.stdout
    modes = _in_venv(installed, "rotplate", "modes", "--example", "table1_modal", "--out", "m", cwd=tmp_path)
    assert modes.returncode == 0, modes.stderr
    assert (tmp_path / "m" / "loci_sorted.csv").exists()
    info = _in_venv(installed, "rotplate", "cache", "info", cwd=tmp_path)
    assert info.returncode == 0 and str(installed["tmp"] / "kernels") in info.stdout
    derive = _in_venv(installed, "python", "-m", "derive", str(tmp_path / "g"), cwd=tmp_path)
    assert derive.returncode == 2 and "rotplate[derive]" in derive.stderr and "Traceback" not in derive.stderr


def test_pip_install_of_the_source_folder_works_too(installed, tmp_path):
    p = subprocess.run([str(installed["venv"] / "bin" / "python"), "-m", "pip", "install", "--quiet",
                        "--no-deps", "--force-reinstall", str(ROOT)], capture_output=True, text=True,
                       env=_clean_env(), cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    r = _in_venv(installed, "rotplate", "explain", "--example", "spinup_foac", cwd=tmp_path)
    assert r.returncode == 0 and "no hub equation" in r.stdout


def _pyproject_version() -> str:
    from runtime._version import __version__
    return __version__


# ---------------------------------------------------------------------------
# the runtime, statically


def test_import_runtime_does_not_import_sympy():
    """The derivation is the build step; the runtime reads what it emitted."""
    p = subprocess.run([PY, "-c", "import sys, runtime; runtime.load_scene('scenes/torque60_hoc.toml'); "
                        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('sympy', 'mpmath')))"],
                       cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"


def test_declared_python_versions_are_met():
    """requires-python is checked by vermin over every shipped module (only 3.11 can
    be installed here): no syntax or standard-library use newer than declared."""
    low = re.match(r">=\s*(\d+\.\d+)", _pyproject()["project"]["requires-python"]).group(1)
    p = subprocess.run([str(Path(PY).with_name("vermin")), f"--target={low}-", "--violations", "--no-tips",
                        "--eval-annotations", "runtime", "derive"], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    deps = _pyproject()["project"]["dependencies"]
    if tuple(map(int, low.split("."))) < (3, 11):
        assert any(d.replace(" ", "").startswith("tomli>=") and "python_version<'3.11'" in d.replace(" ", "")
                   for d in deps), "tomllib is 3.11+: tomli must be a dependency below it"


def test_one_version_everywhere():
    from importlib.metadata import version
    p = subprocess.run([PY, "-m", "runtime", "--version"], cwd=ROOT, capture_output=True, text=True)
    assert p.stdout.strip() == f"rotplate {_pyproject_version()}" == f"rotplate {version('rotplate')}"
    assert _pyproject()["tool"]["setuptools"]["dynamic"]["version"]["attr"] == "runtime._version.__version__"


def test_usage_says_rotplate():
    p = subprocess.run([PY, "-m", "runtime", "run", "--help"], cwd=ROOT, capture_output=True, text=True)
    assert p.stdout.startswith("usage: rotplate run") and "python -m runtime" not in p.stdout


def test_shipped_scenes_load_from_the_package_resources():
    from runtime.plumbing.resources import example_scenes, scenes_dir
    import runtime
    found = example_scenes()
    assert set(found) == {p.stem for p in (ROOT / "scenes").glob("*.toml")}
    from runtime.scene.sweep import load_sweep
    for path in found.values():
        load = load_sweep if path.stem.startswith("sweep_") else runtime.load_scene
        assert load(path).name == path.stem
    assert scenes_dir() == ROOT / "scenes"                     # a checkout uses its own folders


def test_api_reference_builds_without_warnings(tmp_path):
    """``make docs``: the API reference (docs/api, Sphinx + numpydoc) builds with
    warnings as errors: every public method's parameters documented (numpydoc
    PR01, PR02), no broken reStructuredText in a docstring."""
    pytest.importorskip("sphinx")
    pytest.importorskip("numpydoc")
    p = subprocess.run([PY, "-m", "sphinx", "-b", "html", "-W", "--keep-going", "-E", "-q",
                        str(ROOT / "docs" / "api"), str(tmp_path / "html")],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-5000:]
    assert p.stderr == "", p.stderr[-5000:]


# ---------------------------------------------------------------------------
# the docs' code blocks, as a reader runs them (tests/docs_snippets.py)


@pytest.mark.parametrize("block", python_blocks(), ids=lambda b: b.id)
def test_docs_python_block_runs_as_shown(block, installed, tmp_path):
    """Every Python block of README.md and docs/*.md runs, as printed, from the
    installed wheel in a fresh folder (a block the docs mark as skipped says why)."""
    if block.skip:
        pytest.skip(f"{block.id}: {block.skip}")
    (tmp_path / "snippet.py").write_text(block.text + "\n")
    p = _in_venv(installed, "python", "snippet.py", cwd=tmp_path, session_cache=True)
    assert p.returncode == 0, f"{block.id}:\n{block.text}\n---\n{p.stderr[-3000:]}"


def _subcommand_options() -> dict[str, set[str]]:
    from runtime.cli.main import _parser
    sub = next(a for a in _parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    return {name: set(p._option_string_actions) for name, p in sub.choices.items()}


def test_docs_command_lines_exist_and_the_quick_ones_run(installed, tmp_path):
    """Every ``rotplate`` line of the docs' sh blocks names a real command and real
    options; the concrete ones parse, and those that take seconds run from the
    installed wheel in a fresh folder."""
    from runtime.cli.main import _parser
    options = _subcommand_options()
    ran = 0
    for block, cmd in command_lines():
        words = argv(cmd)
        sub = words[0] if words and not words[0].startswith("-") else None
        if sub is not None:
            assert sub in options, f"{block.id}: no command {sub!r} in {cmd!r}"
            used = {w.split("=")[0] for w in re.findall(r"--[\w-]+(?:=\S+)?", cmd)}
            assert used <= options[sub], f"{block.id}: {cmd!r} uses unknown options {used - options[sub]}"
        if not is_concrete(cmd):
            continue
        if sub is not None:
            _parser().parse_args(words)                          # raises SystemExit on a bad line
        if is_long(cmd) or words[:2] == ["cache", "clear"]:      # never clear the session's kernels
            continue
        p = _in_venv(installed, "rotplate", *words, cwd=tmp_path, session_cache=True)
        assert p.returncode == 0, f"{block.id}: {cmd}\n{p.stderr[-2000:]}"
        ran += 1
    assert ran >= 3
