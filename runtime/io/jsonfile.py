"""Strict JSON, the one writer of every JSON file rotplate makes.

Strict: no ``NaN`` or ``Infinity`` tokens (which JSON does not have and many
readers reject).  A non-finite number is written as ``null`` and its dotted
path recorded under the top-level ``"non_finite"`` key with what it was
(``"nan"``, ``"inf"``, ``"-inf"``), so nothing is lost.  NumPy scalars and
arrays become Python numbers and lists, paths become strings.
"""
from __future__ import annotations

import json
import math

import numpy as np

__all__ = ["jsonable", "dumps"]


def jsonable(x, path: str = "", non_finite: dict | None = None):
    """``x`` as strict JSON data: numpy scalars and arrays as Python numbers and
    lists, Paths as strings, and NaN/inf as ``null``, each recorded in
    ``non_finite`` as ``{dotted path: "nan" | "inf" | "-inf"}``."""
    if isinstance(x, dict):
        return {str(k): jsonable(v, f"{path}.{k}" if path else str(k), non_finite) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [jsonable(v, f"{path}[{i}]", non_finite) for i, v in enumerate(list(x))]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isfinite(x):
            return x
        if non_finite is not None:
            non_finite[path] = "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
        return None
    if x is None or isinstance(x, str):
        return x
    return str(x)


def dumps(data: dict, indent: int = 1) -> str:
    """Strict JSON text (``allow_nan=False``) of a mapping, one line per item
    (``indent``), ending in a newline; non-finite numbers become null and are
    listed under ``"non_finite"`` with what they were (``jsonable``)."""
    nf: dict = {}
    clean = jsonable(data, non_finite=nf)
    if nf:
        clean["non_finite"] = nf
    return json.dumps(clean, indent=indent, allow_nan=False) + "\n"
