"""The runtime's stages import only the stages below them, never another stage's private names.

The order (docs/extending.md): plumbing < io < model < native < scene < plots
< transient < vibration < studies < cli.  Every ``import`` and ``from ...
import`` of every module under runtime/ (function bodies included) is
parsed; relative imports are resolved against the module's package.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "runtime"
ORDER = ("plumbing", "io", "model", "native", "scene", "plots", "transient", "vibration", "studies", "cli")


def _modules():
    for path in sorted(ROOT.rglob("*.py")):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        is_pkg = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if is_pkg else parts)
        yield path, name, is_pkg


def _imports(path: Path, name: str, is_pkg: bool):
    """(imported module, imported name or None) of every import in the file."""
    package = name.split(".") if is_pkg else name.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, None
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for a in node.names:
                yield module, a.name


def _stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "runtime" and parts[1] in ORDER else None


def _violations():
    out = []
    for path, name, is_pkg in _modules():
        here = _stage(name)
        if here is None:                        # runtime/__init__.py, __main__.py, _version.py
            continue
        for module, attr in _imports(path, name, is_pkg):
            target = f"{module}.{attr}" if attr and _stage(f"{module}.{attr}") and module.count(".") == 1 else module
            there = _stage(target)
            if there is None:
                continue
            if ORDER.index(there) > ORDER.index(here):
                out.append(f"{name} imports {target} (stage {there} is above {here})")
            elif there != here and attr and attr.startswith("_"):
                out.append(f"{name} imports the private name {attr} of {module}")
    return out


def test_every_module_belongs_to_a_stage():
    loose = [name for _, name, _ in _modules()
             if _stage(name) is None and name not in ("runtime", "runtime.__main__", "runtime._version")]
    assert loose == []


def test_stages_import_only_stages_below_and_no_private_names():
    assert _violations() == []


def test_the_check_catches_a_violation(tmp_path, monkeypatch):
    """The parser sees an upward import and a private name (a test that cannot fail would prove nothing)."""
    fake = tmp_path / "runtime"
    (fake / "plots").mkdir(parents=True)
    (fake / "plots" / "__init__.py").write_text("")
    (fake / "plots" / "bad.py").write_text("def f():\n    from ..studies import sweep\n"
                                           "from ..scene.sections import _NAME_RE\n")
    monkeypatch.setattr(sys.modules[__name__], "ROOT", fake)
    found = _violations()
    assert any("runtime.studies.sweep" in v for v in found) and any("_NAME_RE" in v for v in found)


@pytest.mark.parametrize("stage", ORDER)
def test_each_stage_states_its_rule(stage):
    doc = ast.get_docstring(ast.parse((ROOT / stage / "__init__.py").read_text()))
    assert doc and "Rule:" in doc
