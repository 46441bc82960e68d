"""Sphinx configuration of the API reference (``make docs`` -> out/docs/html/index.html).

The reference documents ``runtime.__all__`` from the docstrings (autodoc,
numpydoc); ``index.rst`` lists every public name once (tests/test_api.py
checks that it is exactly that list).
"""
import os
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, ROOT)

from runtime import __version__  # noqa: E402


def runtime_classes():
    """The public names that are classes."""
    import inspect

    import runtime
    return [n for n in runtime.__all__ if inspect.isclass(getattr(runtime, n, None))]


project = "rotplate"
author = "the rotplate developers"
version = release = __version__
extensions = ["sphinx.ext.autodoc", "numpydoc"]
autodoc_member_order = "bysource"
autodoc_typehints = "none"           # the numpydoc sections carry the types, with units and shapes
numpydoc_show_class_members = False
# every function's parameters documented, none unknown; a class documents its
# fields in its own words (tests/test_api.py checks that each is named)
numpydoc_validation_checks = {"PR01", "PR02"}
numpydoc_validation_exclude = {rf"^runtime\.{name}$" for name in runtime_classes()}
html_theme = "alabaster"
html_static_path = []
exclude_patterns = []
