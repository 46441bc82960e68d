"""Lagrange's equations of the second kind, in index (tensor) form.

The kinetic and strain energies of a :class:`derive.field.Structure` are
expanded into monomials of the field symbols; each monomial, with its modal
form substituted, becomes ``coef * A[i, j, ..] * q[i] * qd[j] ...`` where
``A`` is a coefficient array: the pairing integral of two kernels (see
``derive.coefficients``).  The indices are SymPy dummies, so the derivation
is the same for every mode count ``J``.

Lagrange's equations are then taken with SymPy's own differentiation of
indexed objects (``d q[i] / d q[m] = KroneckerDelta(i, m)``), with the
deltas contracted, for the hub angle ``theta`` (cyclic) and the modal
coordinates ``q_m``:

    d/dt dT/dOmega          = tau
    d/dt dT/dqd_m - dT/dq_m + dU/dq_m = 0

Every resulting term is a :class:`Record`: a coefficient, an array and a label
for each array index (``m`` row, ``n`` column, ``q``/``qd`` contracted with
that vector), canonical under the array's index symmetries, tagged with the
physical effect of the energy monomial it came from.  Terms with ``Omegadot``
or ``qdd`` form the mass matrix ``M(q)``; the rest the generalized forces
``Q`` (``M vdot = Q`` with ``v = (Omega, qd)``).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import sympy as sp

from . import effects as FX
from . import kernels as K
from .field import Omega, Omegadot, J_oh, Structure, q, qd, qdd, xi, zeta

#: Order in which index labels are sorted when records are made canonical.
LABEL_ORDER = {"m": 0, "n": 1, "q": 2, "qd": 3, "qdd": 4}
M_IDX, N_IDX = sp.symbols("m n", integer=True)
VARS = {"q": q, "qd": qd, "qdd": qdd}


@dataclass(frozen=True)
class Tensor:
    """A coefficient array ``int_0^1 int_0^1 F_I G_J dxi dzeta``."""

    name: str
    F: tuple
    G: tuple

    @property
    def rank(self) -> int:
        return K.rank(self.F) + K.rank(self.G)

    @property
    def symmetries(self) -> list[tuple[int, ...]]:
        return K.symmetries(K.mul(self.F, self.G))


@dataclass(frozen=True)
class Record:
    """``coef * sum A[slots]`` with each slot contracted with a vector or free.

    tensor is ``None`` for a term without mode indices (``coef`` alone).
    """

    effect: str
    coef: sp.Expr
    tensor: Tensor | None
    slots: tuple[str, ...] = ()

    @property
    def free(self) -> tuple[str, ...]:
        return tuple(s for s in self.slots if s in ("m", "n"))


@dataclass
class Equations:
    """All derived terms of one structure, keyed by destination.

    Destinations: ``T``, ``U`` (energies), ``Rdiss`` (the Rayleigh dissipation
    function, extended fields only), ``p_theta`` (hub momentum
    dT/dOmega), ``M00``, ``M0n``, ``Mm0``, ``Mmn`` (mass matrix blocks),
    ``R0``, ``Rm`` (the remaining terms of the theta and q equations, so that
    ``Q0 = tau - R0`` and ``Qm = -Rm``), and the Jacobian of the residuals
    ``r = M vdot - Q + (tau, 0)`` at given accelerations (``Omegadot``, ``qdd``):
    ``dr0_dq``, ``dr0_dqd`` (vectors over ``n``), ``dr0_dOmega``, and
    ``drm_dq``, ``drm_dqd`` (matrices ``m, n``), ``drm_dOmega``.
    """

    structure: Structure
    tensors: dict[str, Tensor] = field(default_factory=dict)
    records: dict[str, list[Record]] = field(default_factory=dict)
    effect_orders: dict[str, str] = field(default_factory=dict)

    def select(self, dest: str, effects) -> list[Record]:
        return [r for r in self.records.get(dest, []) if r.effect in effects]


# --------------------------------------------------------------------------
# energies in index form


def _kernel_label(structure: Structure, k: tuple) -> str:
    if k in structure.kernel_names:
        return structure.kernel_names[k]
    if k[0] == "mono":
        return K.name(k).replace("*", "_")
    if k[0] == "mul":
        return _kernel_label(structure, k[1]) + "_" + _kernel_label(structure, k[2])
    raise KeyError(f"give kernel {K.name(k)} a short name in the structure's kernel_names")


def _monomials(expr: sp.Expr, fields, markers=()) -> list[tuple[sp.Expr, tuple, tuple]]:
    """Split an energy density into (coefficient, field-factor tuple, marker
    tuple) monomials; the markers (``cb``, ``sb``) stay in the coefficient."""
    syms = list(fields)
    out = []
    for term in sp.Add.make_args(sp.expand(expr)):
        if term == 0:                        # an energy with no terms (the exact beam's polynomial T)
            continue
        powers = sp.Poly(term, *syms).monoms()[0] if term.free_symbols & set(syms) else (0,) * len(syms)
        factors = tuple(s for s, p in zip(syms, powers) for _ in range(p))
        coef = sp.simplify(term / sp.Mul(*factors))
        mpow = coef.as_powers_dict()
        marks = tuple(str(m) for m in markers for _ in range(int(mpow.get(m, 0))))
        out.append((coef, factors, marks))
    return out


def _deformation_order(fields, factors) -> str:
    foreshortening = any(fields[f].deformation_order > 1 for f in factors)
    total = sum(fields[f].deformation_order for f in factors)
    if not foreshortening:
        return "zero"
    return "foac" if total <= 2 else "hoc"


class _Indexer:
    """Fresh dummy indices i0, i1, ... shared by all terms of a derivation."""

    def __init__(self):
        self._count = itertools.count()

    def fresh(self) -> sp.Symbol:
        return sp.Symbol(f"i{next(self._count)}", integer=True)


def _energy_in_index_form(eqs: Equations, density: sp.Expr, indexer: _Indexer, energy: str = "T",
                          fields=None, area=None, prefix: tuple = ()):
    """Per effect: the energy as a SymPy expression in indexed arrays.

    ``density`` is per unit reference area (``area`` the structure's area
    element) for the body itself; a point body gives its energy with its own
    point-evaluated ``fields``, ``area = 1`` and its name as the signature
    ``prefix``.  ``energy``: "T", "U" or "R" (Rayleigh dissipation)."""
    st = eqs.structure
    fields = st.fields if fields is None else fields
    area = st.area_element if area is None else area
    by_effect: dict[str, sp.Expr] = {}
    for coef, factors, marks in _monomials(density, fields, st.markers):
        signature = prefix + marks + tuple(str(f) for f in factors)
        effect = FX.effect_of_signature(signature, energy)
        order = _deformation_order(fields, factors)
        if order != effect.order:
            raise AssertionError(f"effect {effect.name}: catalog says {effect.order}, "
                                 f"the field gives {order} for {factors}")
        eqs.effect_orders[effect.name] = effect.order
        weight = sp.Poly(coef, xi, zeta)
        modal = [fields[f] for f in factors]
        for (pxz, wcoef) in weight.terms():
            for combo in itertools.product(*(m.terms for m in modal)):
                c = wcoef * area * sp.Mul(*(t.coef for t in combo))
                kers = [t.kernel for t in combo]
                vars_ = [t.vars for t in combo]
                by_effect[effect.name] = by_effect.get(effect.name, 0) + \
                    _integral(eqs, c, K.mono(*pxz), kers, vars_, indexer)
    return by_effect


def _integral(eqs, c, weight, kers, vars_, indexer):
    """``c * int weight * prod(kers)`` contracted with its vectors, as SymPy."""
    if not kers:
        px, pz = weight[1], weight[2]
        return c / ((px + 1) * (pz + 1))
    if len(kers) == 1:
        F, G, vf, vg = weight, kers[0], (), vars_[0]
    else:
        order = sorted(range(len(kers)), key=lambda k: (K.rank(kers[k]), K.name(kers[k])))
        kers = [kers[k] for k in order]
        vars_ = [vars_[k] for k in order]
        F, vf = kers[0], vars_[0]
        if weight != K.mono(0, 0):
            F = K.mul(weight, F)
        G, vg = kers[1], vars_[1]
        for k, v in zip(kers[2:], vars_[2:]):
            G, vg = K.mul(G, k), vg + v
    name = _kernel_label(eqs.structure, F) + "_" + _kernel_label(eqs.structure, G)
    tensor = eqs.tensors.setdefault(name, Tensor(name, F, G))
    if tensor != Tensor(name, F, G):
        raise AssertionError(f"two different arrays named {name}")
    idx = [indexer.fresh() for _ in vf + vg]
    arr = sp.IndexedBase(name)
    return c * arr[tuple(idx)] * sp.Mul(*(VARS[v][i] for v, i in zip(vf + vg, idx)))


# --------------------------------------------------------------------------
# index-form calculus


def _contract(expr: sp.Expr, free=(M_IDX, N_IDX)) -> sp.Expr:
    """Contract Kronecker deltas: ``sum_i A[i] delta(i, m) = A[m]``."""
    out = 0
    for term in sp.Add.make_args(sp.expand(expr)):
        while True:
            deltas = [f for f in sp.Mul.make_args(term) if isinstance(f, sp.KroneckerDelta)]
            if not deltas:
                break
            dlt = deltas[0]
            i, j = dlt.args
            rest = term / dlt
            if i not in free:
                term = rest.xreplace({i: j})
            elif j not in free:
                term = rest.xreplace({j: i})
            else:
                raise AssertionError(f"delta of two free indices in {term}")
        out += term
    return out


def _diff(expr: sp.Expr, var) -> sp.Expr:
    return _contract(sp.diff(expr, var))


def _ddt(expr: sp.Expr, indexer: _Indexer) -> sp.Expr:
    """Total time derivative: Omega -> Omegadot, q -> qd, qd -> qdd."""
    n = indexer.fresh()
    return sp.diff(expr, Omega) * Omegadot + _contract(
        sp.diff(expr, q[n]) * qd[n] + sp.diff(expr, qd[n]) * qdd[n], free=(M_IDX, N_IDX))


def _records(expr: sp.Expr, effect: str, eqs: Equations, split: bool = True) -> dict[str, list[Record]]:
    """Sort the terms of an equation (or energy) into records by kind:
    ``acc_Omega`` (has Omegadot), ``acc_q`` (has qdd[n]), ``rest``.

    With ``split=False`` (Jacobians) nothing is split off: ``Omegadot`` stays
    in the coefficient, ``qdd`` is a contracted vector like ``q``, and the
    free index ``n`` is the column of the derivative."""
    out: dict[str, list[Record]] = {}
    for term in sp.Add.make_args(sp.expand(expr)):
        if term == 0:
            continue
        kind = "rest"
        if split and term.has(Omegadot):
            kind, term = "acc_Omega", term / Omegadot
        tensor, index_of, scalars = None, {}, []
        for f in sp.Mul.make_args(term):
            if isinstance(f, sp.Indexed) and str(f.base) in eqs.tensors:
                tensor = f
            elif isinstance(f, sp.Indexed):
                index_of[f.indices[0]] = str(f.base)
            else:
                scalars.append(f)
        coef = sp.Mul(*scalars)
        if tensor is None:
            out.setdefault(kind, []).append(Record(effect, coef, None, ()))
            continue
        slots = []
        for i in tensor.indices:
            if i == M_IDX:
                slots.append("m")
            elif i == N_IDX and not split:
                slots.append("n")
            elif index_of.get(i) == "qdd" and split:
                slots.append("n")
                kind = "acc_q"
            else:
                slots.append(index_of[i])
        out.setdefault(kind, []).append(Record(effect, coef, eqs.tensors[str(tensor.base)], tuple(slots)))
    return out


def canonical(rec: Record) -> Record:
    """Same record with its slot labels in the canonical order of its symmetry group."""
    if rec.tensor is None:
        return rec
    best = min((tuple(rec.slots[p] for p in perm) for perm in rec.tensor.symmetries),
               key=lambda s: tuple(LABEL_ORDER[x] for x in s))
    return Record(rec.effect, rec.coef, rec.tensor, best)


def merge(records: list[Record]) -> list[Record]:
    """Canonicalize and sum records that contract the same array the same way."""
    acc: dict[tuple, sp.Expr] = {}
    keep: dict[tuple, Record] = {}
    for r in map(canonical, records):
        key = (r.effect, r.tensor.name if r.tensor else "", r.slots)
        acc[key] = acc.get(key, 0) + r.coef
        keep[key] = r
    out = []
    for key, coef in acc.items():
        coef = sp.factor(sp.simplify(coef))
        if coef != 0:
            r = keep[key]
            out.append(Record(r.effect, coef, r.tensor, r.slots))
    return sorted(out, key=lambda r: (list(FX.EFFECTS).index(r.effect),
                                      r.tensor.name if r.tensor else "", r.slots))


# --------------------------------------------------------------------------


def derive(structure: Structure) -> Equations:
    """Energies, hub momentum, mass matrix and force terms of all effects."""
    eqs = Equations(structure)
    indexer = _Indexer()
    kinetic = _energy_in_index_form(eqs, structure.kinetic_density, indexer)
    for point in structure.points:
        _add(kinetic, _energy_in_index_form(eqs, point.kinetic, indexer, "T", point.fields, 1, (point.name,)))
    kinetic["hub_inertia"] = J_oh * Omega**2 / 2
    eqs.effect_orders["hub_inertia"] = "zero"
    strain = _energy_in_index_form(eqs, structure.strain_density, indexer, "U")
    dissipation = _energy_in_index_form(eqs, structure.dissipation_density, indexer, "R") \
        if structure.dissipation_density != 0 else {}
    for point in structure.points:
        if point.dissipation != 0:
            _add(dissipation, _energy_in_index_form(eqs, point.dissipation, indexer, "R",
                                                    point.fields, 1, (point.name,)))

    dest: dict[str, list[Record]] = {}

    def put(name, recs):
        dest.setdefault(name, []).extend(recs)

    def jacobian(residual, row, effect):
        for var, name in ((q[N_IDX], "q"), (qd[N_IDX], "qd")):
            for recs in _records(_diff(residual, var), effect, eqs, split=False).values():
                put(f"d{row}_d{name}", recs)
        for recs in _records(sp.diff(residual, Omega), effect, eqs, split=False).values():
            put(f"d{row}_dOmega", recs)

    for effect, T in kinetic.items():
        for kind, recs in _records(T, effect, eqs).items():
            put("T", recs)
        p_theta = sp.diff(T, Omega)
        for recs in _records(p_theta, effect, eqs).values():
            put("p_theta", recs)
        theta_eq = _ddt(p_theta, indexer)
        q_eq = _ddt(_diff(T, qd[M_IDX]), indexer) - _diff(T, q[M_IDX])
        for kind, recs in _records(theta_eq, effect, eqs).items():
            put({"acc_Omega": "M00", "acc_q": "M0n", "rest": "R0"}[kind], recs)
        for kind, recs in _records(q_eq, effect, eqs).items():
            put({"acc_Omega": "Mm0", "acc_q": "Mmn", "rest": "Rm"}[kind], recs)
        jacobian(theta_eq, "r0", effect)
        jacobian(q_eq, "rm", effect)
    for effect, U in strain.items():
        for recs in _records(U, effect, eqs).values():
            put("U", recs)
        q_eq = _diff(U, q[M_IDX])
        for recs in _records(q_eq, effect, eqs).values():
            put("Rm", recs)
        jacobian(q_eq, "rm", effect)
    # Rayleigh dissipation R(qd): its own destination (the power balance) and
    # the generalized forces -dR/dqd in the q rows
    for effect, Rd in dissipation.items():
        for recs in _records(Rd, effect, eqs).values():
            put("Rdiss", recs)
        q_eq = _diff(Rd, qd[M_IDX])
        for recs in _records(q_eq, effect, eqs).values():
            put("Rm", recs)
        jacobian(q_eq, "rm", effect)

    eqs.records = {k: merge(v) for k, v in dest.items()}
    _check_symmetry(eqs)
    return eqs


def _add(into: dict, more: dict) -> None:
    for k, v in more.items():
        into[k] = into.get(k, 0) + v


def _check_symmetry(eqs: Equations) -> None:
    """The mass matrix is a Hessian, so ``M0n`` must equal ``Mm0`` term by term."""
    def key(rs, swap):
        return sorted((r.effect, r.tensor.name if r.tensor else "",
                       tuple({"n": "m", "m": "n"}.get(s, s) for s in r.slots) if swap else r.slots,
                       sp.srepr(r.coef)) for r in rs)
    a = key(eqs.records.get("M0n", []), True)
    b = key([canonical(r) for r in eqs.records.get("Mm0", [])], False)
    a = sorted((e, t, canonical(Record(e, 0, eqs.tensors.get(t), s)).slots if t else s, c)
               for e, t, s, c in a)
    if a != b:
        raise AssertionError(f"mass matrix is not symmetric:\n{a}\n{b}")
