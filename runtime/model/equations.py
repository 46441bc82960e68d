"""The derived equations as plain data, and their coefficients evaluated without SymPy.

``generated/<structure>_equations.json`` holds every term of the energies,
the mass matrix, the forces and their Jacobian (``derive.lagrange.Records``,
in plain data); ``generated/<structure>_<variant>.json`` the metadata of each
generated kernel variant.  Record coefficients are SymPy ``str()`` output:
products, quotients and integer powers of the parameter symbols, valid Python
syntax.  They are compiled once and evaluated with a namespace of numbers only
(no builtins).
"""
from __future__ import annotations

import json
from functools import lru_cache

from ..plumbing.errors import KernelBuildError
from ..plumbing.resources import generated_dir

__all__ = ["equations", "variant_id", "variant_metadata", "evaluate", "spin_polynomial", "compiled_coefficient"]


@lru_cache(maxsize=None)
def equations(structure: str) -> dict:
    """Plain-data derived equations of a structure (``generated/<s>_equations.json``)."""
    path = generated_dir() / f"{structure}_equations.json"
    if not path.exists():
        raise KernelBuildError(f"{path} is missing: run `make derive` first")
    return json.loads(path.read_text())


def variant_id(structure: str, effects) -> str:
    """The variant name of an effect set (``derive.codegen.variant_id``): the order's
    name (``zero``, ``foac``, ``hoc``, ``exact``) for its standard set, else
    ``fx<hash>``.  The standard sets are answered here, so that a run of a
    shipped variant imports neither derive.codegen nor jinja2 (~40 ms);
    ``tests/test_startup.py`` checks that both give the same names."""
    data = equations(structure)
    chosen = set(effects)
    chosen = {e for e in data["effects"] if e in chosen}
    for order, standard in data["orders"].items():
        if set(standard) == chosen:
            return order
    from derive import codegen  # a custom effect set: its name is codegen's hash

    return codegen.variant_id(data, effects)


def variant_metadata(structure: str, effects: tuple[str, ...]) -> dict:
    """Metadata of a variant (effects, arrays, struct fields its code reads)."""
    prefix = f"{structure}_{variant_id(structure, effects)}"
    path = generated_dir() / f"{prefix}.json"
    if path.exists():
        return json.loads(path.read_text())
    from derive import codegen  # a custom effect set: rendered (jinja2) from the derived equations

    return json.loads(codegen.render_variant(equations(structure), effects)[f"{prefix}.json"])


@lru_cache(maxsize=None)
def compiled_coefficient(text: str):
    """The coefficient text compiled once (``eval`` it with a namespace of numbers)."""
    return compile(text, "<coefficient>", "eval")


def evaluate(text: str, values: dict) -> float:
    """Value of a coefficient for the given parameter values (SI)."""
    return float(eval(compiled_coefficient(text), {"__builtins__": {}}, values))  # noqa: S307 (generated text)


def spin_polynomial(text: str, values: dict) -> dict[int, float]:
    """Coefficient as a polynomial in ``Omega``: ``{power: value}``.

    Every coefficient is a polynomial of degree <= 2 in the hub speed, so it
    is recovered exactly from three evaluations."""
    f = [evaluate(text, {**values, "Omega": w}) for w in (0.0, 1.0, -1.0)]
    c0, c1, c2 = f[0], (f[1] - f[2]) / 2.0, (f[1] + f[2]) / 2.0 - f[0]
    return {k: v for k, v in ((0, c0), (1, c1), (2, c2)) if v != 0.0}
