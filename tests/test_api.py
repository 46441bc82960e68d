"""The public API: ``runtime.__all__`` is a documented list of plain functions and types.

* ``import runtime`` loads nothing but the list (each name on first use) and
  changes nothing in the process (no threads pinned, no environment set);
* every public function has a numpydoc ``Parameters`` section naming each of
  its parameters, and a ``Returns`` section;
* every public class has a docstring that names its fields (a dataclass) or
  its constructor's parameters.
"""
from __future__ import annotations

import dataclasses
import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

import runtime

ROOT = Path(__file__).resolve().parents[1]
PUBLIC = [n for n in runtime.__all__ if n != "__version__"]


def _obj(name):
    return getattr(runtime, name)


FUNCTIONS = [n for n in PUBLIC if inspect.isfunction(inspect.unwrap(_obj(n)))]
CLASSES = [n for n in PUBLIC if inspect.isclass(_obj(n))]


def test_every_public_name_is_a_function_or_a_class():
    assert sorted(FUNCTIONS + CLASSES) == sorted(PUBLIC)


def _parameters(fn) -> list[str]:
    return [p.name for p in inspect.signature(inspect.unwrap(fn)).parameters.values()
            if p.name not in ("self", "cls") and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def _documented(doc) -> set[str]:
    names = set()
    for p in doc["Parameters"] + doc["Other Parameters"]:
        names.update(n.strip() for n in p.name.replace("*", "").split(","))
    return names


@pytest.mark.parametrize("name", FUNCTIONS)
def test_public_function_documents_its_parameters_and_returns(name):
    fn = _obj(name)
    doc = FunctionDoc(fn)
    missing = [p for p in _parameters(fn) if p not in _documented(doc)]
    assert not missing, f"runtime.{name}: parameters without a numpydoc entry: {missing}"
    assert doc["Returns"] or doc["Yields"], f"runtime.{name}: no Returns section"
    assert doc["Summary"], f"runtime.{name}: no summary line"


@pytest.mark.parametrize("name", CLASSES)
def test_public_class_documents_its_fields(name):
    cls = _obj(name)
    assert cls.__doc__ and cls.__doc__.strip(), f"runtime.{name} has no docstring"
    if issubclass(cls, BaseException):
        return
    if dataclasses.is_dataclass(cls):
        fields = [f.name for f in dataclasses.fields(cls) if not f.name.startswith("_")]
    else:
        fields = _parameters(cls.__init__)
    doc = ClassDoc(cls, config={"show_class_members": False})
    text = cls.__doc__
    documented = _documented(doc) | {a.name for a in doc["Attributes"]}
    missing = [f for f in fields if f not in documented and not re.search(rf"(?<![\w.]){re.escape(f)}(?!\w)", text)]
    assert not missing, f"runtime.{name}: fields not described in the docstring: {missing}"


def test_import_runtime_is_fast_and_changes_nothing():
    code = ("import os, sys, time; t = time.perf_counter(); env = dict(os.environ); import runtime; "
            "dt = time.perf_counter() - t; "
            "heavy = [m for m in ('numpy', 'scipy', 'matplotlib', 'pandas', 'xarray', 'dask', 'cffi', 'sympy') "
            "if m in sys.modules]; "
            "print(dt, heavy, dict(os.environ) == env)")
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env,
                         check=True).stdout.split(maxsplit=1)
    dt, rest = float(out[0]), out[1]
    assert rest.strip() == "[] True", rest
    assert dt < 0.15, f"import runtime took {dt:.3f} s"


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        runtime.simulat


def test_the_api_reference_lists_every_public_name_once():
    """docs/api/index.rst (``make docs``) documents exactly ``runtime.__all__``."""
    text = (ROOT / "docs" / "api" / "index.rst").read_text()
    listed = re.findall(r"^\.\. auto(?:function|class):: runtime\.(\w+)$", text, flags=re.M)
    assert sorted(listed) == sorted(PUBLIC) and len(listed) == len(set(listed))
    for name in listed:
        kind = "class" if name in CLASSES else "function"
        assert f".. auto{kind}:: runtime.{name}" in text, name


def test_a_result_prints_a_short_useful_summary():
    """repr(Result) states the status, the model, the peak and every check; the
    notebook form is the same, escaped (a message may hold any text)."""
    scene = runtime.load_scene(example="torque5_hoc").replace(
        {"time.t_end": 0.05, "time.n_out": 11, "modes.Nx": 2, "modes.Ny": 2})
    res = runtime.simulate(scene)
    text = repr(res)
    assert text.startswith("<Result torque5_hoc: ok") and "hoc, 2x2 modes" in text
    assert f"peak tip deflection {res.peak_tip[0]:.5g} m" in text
    assert all(f"{name}: " in text for name in res.checks) and len(text.splitlines()) == 3 + len(res.checks)
    res.message = "a <b>tag</b>"
    html = res._repr_html_()
    assert "a &lt;b&gt;tag&lt;/b&gt;" in html and "<table>" in html and "<b>tag" not in html
