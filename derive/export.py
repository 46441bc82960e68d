"""Plain-data form of the derived equations (``generated/<structure>_equations.json``).

Everything the code generator and the runtime need, without SymPy: the
arrays (kernels as nested lists, storage), and every record with its
coefficient both as SymPy text and as C code.
"""
from __future__ import annotations

import sympy as sp

from . import effects as FX
from . import kernels as K
from .field import Omega, Omegadot
from .lagrange import Equations

GENERATOR = "python -m derive (rotplate)"


def _label(eqs: Equations, k: tuple) -> str:
    from .lagrange import _kernel_label
    return _kernel_label(eqs.structure, k)


def _effect_info(e: FX.Effect) -> dict:
    info = {"order": e.order, "description": e.description, "symbol": e.symbol, "core": e.core}
    if e.family is not None:             # extension effects only: the paper's data stay as they are
        info.update(family=e.family, energy=e.energy)
    return info


#: Scalars a kernel function receives at run time (everything else in a
#: coefficient is a parameter of the model, fixed at model build).
RUNTIME = (Omega, Omegadot)


def _runtime_terms(coef) -> list[dict]:
    """A coefficient as a polynomial in the run-time scalars: one entry per
    monomial, ``{"powers": [k_Omega, k_Omegadot], "mono": C product or "",
    "coef": parameter-only SymPy text, "ccode": its C code}``.  The code
    generator folds the parameter parts of records that contract the same
    way into one array at model build (``derive.codegen``, fused dense terms)."""
    out = []
    for powers, c in sorted(sp.Poly(sp.expand(coef), *RUNTIME).terms()):
        c = sp.factor(c)
        mono = "*".join([str(s) for s, k in zip(RUNTIME, powers) for _ in range(k)])
        out.append({"powers": list(powers), "mono": mono, "coef": str(c), "ccode": sp.ccode(c)})
    return out


def to_data(eqs: Equations, exact: dict | None = None) -> dict:
    """Plain data of the derived equations; ``exact``: the exact order's block
    (``derive.exact.to_data``) of an exact structure, whose effects join the
    structure's and whose only model order is ``exact``."""
    st = eqs.structure
    tensors = {}
    for name, t in eqs.tensors.items():
        tensors[name] = {
            "F": K.kernel_to_json(t.F), "G": K.kernel_to_json(t.G),
            "F_name": _label(eqs, t.F), "G_name": _label(eqs, t.G),
            "rank": t.rank, "rank_F": K.rank(t.F), "rank_G": K.rank(t.G),
            "storage": "dense" if t.rank <= 2 else "factors",
            "same_sides": t.F == t.G,
            "symmetric_F": (1, 0) in K.symmetries(t.F) if K.rank(t.F) == 2 else False,
            "symmetric_G": (1, 0) in K.symmetries(t.G) if K.rank(t.G) == 2 else False,
        }
    records = {
        dest: [{"effect": r.effect, "coef": str(r.coef), "ccode": sp.ccode(r.coef),
                "tensor": r.tensor.name if r.tensor else None, "slots": list(r.slots),
                "terms": _runtime_terms(r.coef)}
               for r in recs]
        for dest, recs in sorted(eqs.records.items())
    }
    present = [e for e in FX.EFFECTS if e in eqs.effect_orders or (exact and e in exact["effects"])]
    if exact:
        orders = {o: [e for e in FX.effects_of_order(o) if e in present] for o in FX.OWN_STRUCTURE}
    else:
        orders = {o: [e for e in FX.effects_of_order(o) if e in present] for o in FX.ORDERS
                  if o not in FX.OWN_STRUCTURE}
    data = {
        "structure": st.name,
        "generator": GENERATOR,
        "params": [str(p) for p in st.params],
        "effects": {e: _effect_info(FX.EFFECTS[e]) for e in present},
        "orders": orders,
        "tensors": tensors,
        "records": records,
    }
    if exact:
        data["exact"] = exact
    return data
