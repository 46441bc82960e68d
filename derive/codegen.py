"""C kernels from the derived equations, through jinja2 templates.

Input is the plain-data form of :class:`derive.lagrange.Equations` (what
``generated/<structure>_equations.json`` holds), so the runtime can emit a
kernel for a custom effect set without SymPy.  The logic that turns a record
into a contraction lives here; the layout of the C files lives in
``derive/templates``.

Contraction strategy (the cheapest exact one for each array):

* arrays of rank <= 2 are stored dense (``J^rank`` doubles) and contracted
  directly: ``O(J^2)``;
* arrays of rank 3 and 4 are stored through their Legendre factorization
  ``A_{IJ} = sum_b n_b F^b_I G^b_J`` (``derive.coefficients.factors``): each
  side is contracted with its vectors first (a *partial*, shared by every
  term of the function that needs it), then the two sides are paired over
  ``b``: ``O(P J^2)`` instead of ``O(J^4)``.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import jinja2

from . import quadrature as Q

TEMPLATES = Path(__file__).with_name("templates")

#: C names of the function arguments for each generalized-coordinate vector.
VEC = {"q": "q", "qd": "qd", "qdd": "qdd"}

#: What each kernel function evaluates: (destination, output, shape[, leading
#: dimension]) per derived-record destination (see derive.lagrange.Equations).
#: Scalar outputs are local doubles, vector outputs scratch arrays of length J
#: that the template scatters; matrix outputs are written in place.
LAYOUT = {
    "free_mass_forces": [("M00", "M00", "scalar"), ("M0n", "M0n", "vector"),
                         ("Mmn", "M + (J + 1) + 1", "matrix", "J + 1"),
                         ("R0", "R0", "scalar"), ("Rm", "Rm", "vector")],
    "prescribed_mass_forces": [("Mm0", "Mm0", "vector"), ("Mmn", "M", "matrix", "J"), ("Rm", "Rm", "vector")],
    "hub_torque": [("M00", "M00", "scalar"), ("M0n", "M0n", "vector"), ("R0", "R0", "scalar")],
    "free_jacobian": [("dr0_dq", "dr0_dq", "vector"), ("dr0_dqd", "dr0_dqd", "vector"),
                      ("dr0_dOmega", "dr0_dOmega", "scalar"), ("drm_dOmega", "drm_dOmega", "vector"),
                      ("drm_dq", "Jq + J", "matrix", "J"), ("drm_dqd", "Jv + (J + 1) + 1", "matrix", "J + 1")],
    "prescribed_jacobian": [("drm_dq", "Jq", "matrix", "J"), ("drm_dqd", "Jqd", "matrix", "J")],
    "kinetic_energy": [("T", "E", "scalar")],
    "strain_energy": [("U", "E", "scalar")],
    "hub_momentum": [("p_theta", "E", "scalar")],
}
FUNCTIONS = {fn: tuple(item[0] for item in items) for fn, items in LAYOUT.items()}


def env() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)),
                              keep_trailing_newline=True, trim_blocks=True,
                              lstrip_blocks=True, undefined=jinja2.StrictUndefined)


@dataclass
class _Body:
    """Statements of one C function, with partial contractions shared."""

    data: dict
    partials: dict = field(default_factory=dict)   # name -> (size expr, C statement)
    temps: dict = field(default_factory=dict)      # name -> size expr
    lines: list = field(default_factory=list)
    fields: set = field(default_factory=set)       # struct arrays the code reads
    cost: list = field(default_factory=list)       # FMA-count terms (Python expressions)
    tabs: tuple = ()                               # (quadrature scheme only)
    scratch: tuple = ()                            # temps that need no zeroing

    def finish(self):
        pass

    def tensor(self, name):
        return self.data["tensors"][name]

    def side(self, tname: str, side: str, labels: tuple[str, ...]) -> tuple[str, int]:
        """Name of the partial contraction of one side of a factored array,
        and how many free indices it keeps (0: per-b scalar, 1: per-b vector,
        2: the dense factor array itself).

        Partials use the separable form ``F[b][i..] = Fx[bx][r..] Fz[bz][s..]``
        (two small contractions instead of one over ``J``), and a rank-2 side
        contracted with two vectors reuses the one-vector partial of the same
        array: ``sum_ij F[b][i][j] x_i y_j = sum_i x_i (F[b] y)_i``.
        """
        t = self.tensor(tname)
        arr = "F" if (side == "F" or t["same_sides"]) else "G"
        symmetric = t["symmetric_" + arr]
        free = [i for i, l in enumerate(labels) if l in ("m", "n")]
        vecs = [VEC[l] for l in labels if l not in ("m", "n")]
        if len(labels) > 2:
            raise ValueError(f"{tname}: sides of rank {len(labels)} are not supported")
        if not labels or len(free) == len(labels):
            self.fields.add(f"{tname}_{arr}")
            return f"s->{tname}_{arr}", len(labels)
        if len(labels) == 1:
            return self._partial(tname, arr, vecs[0], None), 0
        if free:                     # keep one index, contract the other with a vector
            keep = free[0]
            return self._partial(tname, arr, vecs[0], keep if not symmetric else 0), 1
        x, y = vecs
        if symmetric and x == "q":   # contract with the q partial, which M(q) needs anyway
            x, y = y, x
        kept = self._partial(tname, arr, y, 0)
        name = f"p_{tname}_{arr}_{x}_{y}"
        if name not in self.partials:
            self.partials[name] = (f"s->P_{tname}", f"side2_from_keep(s->P_{tname}, J, {kept}, {x}, {name});")
            self.cost.append(f"P_{tname}*J")
        return name, 0

    def _partial(self, tname: str, arr: str, vec: str, keep) -> str:
        """``p[b] = sum_i F[b][i] v_i`` (rank 1, keep None) or ``p[b][i] = sum_j
        F[b][i][j] v_j`` (keep 0) / ``sum_j F[b][j][i] v_j`` (keep 1)."""
        P, Px, Pz = f"s->P_{tname}", f"s->Px_{tname}", f"s->Pz_{tname}"
        Fx, Fz = f"s->{tname}_{arr}x", f"s->{tname}_{arr}z"
        self.fields.update({f"{tname}_{arr}x", f"{tname}_{arr}z"})
        tmp = self.temp(f"tmp_{tname}", f"{Pz} * J")
        if keep is None:
            name = f"p_{tname}_{arr}_{vec}"
            stmt = f"side1_sep({Px}, {Pz}, s->Nx, s->Ny, {Fx}, {Fz}, {vec}, {tmp}, {name});"
            size = P
            cost = f"Pz_{tname}*J + P_{tname}*Nx"
        else:
            name = f"p_{tname}_{arr}_x_{vec}" if keep == 0 else f"p_{tname}_{arr}_{vec}_x"
            stmt = f"side2_keep_sep({Px}, {Pz}, s->Nx, s->Ny, {Fx}, {Fz}, {keep}, {vec}, {tmp}, {name});"
            size = f"{P} * J"
            cost = f"Pz_{tname}*J*Ny + P_{tname}*Nx*J"
        if name not in self.partials:
            self.partials[name] = (size, stmt)
            self.cost.append(cost)
        return name

    def temp(self, name: str, size="J") -> str:
        self.temps[name] = size
        return name

    def emit(self, rec: dict, dest: str, out: str, shape: str, ld: str = "J"):
        """Append the contribution of one record to ``out``.

        shape: "scalar" (``out`` is a double lvalue), "vector" (length J),
        "matrix" (J x J with leading dimension ``ld``, rows m, columns n).
        """
        c = rec["ccode"]
        note = f"/* {rec['effect']}: {rec['coef']} * {rec['tensor'] or '1'}[{','.join(rec['slots'])}] */"
        self.lines.append(note)
        if rec["tensor"] is None:
            self.lines.append(f"{out} += {c};")
            return
        t = self.tensor(rec["tensor"])
        slots = tuple(rec["slots"])
        if t["storage"] == "dense":
            self.lines.append(self._dense(rec["tensor"], slots, c, out, shape, ld))
            self.cost.append("J" if len(slots) == 1 else "J*J")
        else:
            self.lines.append(self._factored(rec["tensor"], t, slots, c, out, shape, ld))
            P = f"P_{rec['tensor']}"
            self.cost.append({"scalar": f"2*{P}", "vector": f"{P}*J", "matrix": f"{P}*J*J"}[shape])

    def _dense(self, tname, slots, c, out, shape, ld):
        self.fields.add(tname)
        A = f"s->{tname}"
        vecs = [VEC.get(l) for l in slots]
        if len(slots) == 1:
            return (f"{out} += ({c}) * dot(J, {A}, {vecs[0]});" if shape == "scalar"
                    else f"axpy(J, {c}, {A}, {out});")
        if shape == "scalar":
            return f"{out} += ({c}) * bilinear(J, {A}, {vecs[0]}, {vecs[1]});"
        if shape == "vector":
            if slots[0] in ("m", "n"):
                return f"gemv_add(J, {c}, {A}, {vecs[1]}, {out});"
            return f"gemv_t_add(J, {c}, {A}, {vecs[0]}, {out});"
        transpose = 0 if slots == ("m", "n") else 1
        return f"mat_add(J, {c}, {A}, {transpose}, {out}, {ld});"

    def _factored(self, tname, t, slots, c, out, shape, ld):
        rF = t["rank_F"]
        f_lab, g_lab = slots[:rF], slots[rF:]
        pf, kf = self.side(tname, "F", f_lab)
        pg, kg = self.side(tname, "G", g_lab)
        P, nb = f"s->P_{tname}", f"s->{tname}_norm"
        self.fields.add(f"{tname}_norm")
        if shape == "scalar":
            return f"{out} += ({c}) * pair_ss({P}, {nb}, {pf}, {pg});"
        if shape == "vector":
            if kf == 0:
                return f"pair_sv_add({P}, J, {c}, {nb}, {pf}, {pg}, {out});"
            return f"pair_sv_add({P}, J, {c}, {nb}, {pg}, {pf}, {out});"
        # matrix: rows carry m, columns n
        if kf == 1 and kg == 1:
            rows, cols = (pf, pg) if "m" in f_lab else (pg, pf)
            return f"pair_vv_add({P}, J, {c}, {nb}, {rows}, {cols}, {out}, {ld});"
        s_side, m_side, m_lab = (pf, pg, g_lab) if kf == 0 else (pg, pf, f_lab)
        transpose = 0 if tuple(m_lab) == ("m", "n") else 1
        return f"pair_sm_add({P}, J, {c}, {nb}, {s_side}, {m_side}, {transpose}, {out}, {ld});"


def _records(data: dict, dest: str, effects) -> list[dict]:
    return [r for r in data["records"].get(dest, []) if r["effect"] in effects]


SCHEMES = ("legendre", "quadrature")


def _function_bodies(data: dict, effects, scheme: str = "legendre", tables=None) -> dict:
    """C statements of every kernel function for one effect set (see LAYOUT)."""
    bodies = {}
    for fn, items in LAYOUT.items():
        b = _Body(data) if scheme == "legendre" else Q.QuadBody(data, tables)
        scalars = sorted({out for _, out, shape, *_ in items if shape == "scalar"})
        if scalars:
            b.lines.append("double " + ", ".join(f"{x} = 0.0" for x in scalars) + ";")
        for dest, out, shape, *ld in items:
            if shape == "vector":
                b.temp(out)
            for r in _records(data, dest, effects):
                b.emit(r, dest, out, shape, *ld)
        b.finish()
        bodies[fn] = b
    if tables is not None:
        for b in bodies.values():
            b.tabs = tuple((name, tables.recipes[[r["name"] for r in tables.recipes].index(name)]["index"])
                           for name in sorted(b.locals))
    return bodies


def _work_size(sizes) -> str:
    """C expression for the total of scratch sizes, equal terms counted once."""
    from collections import Counter
    terms = [f"{n} * (size_t)({size})" if n > 1 else f"(size_t)({size})"
             for size, n in sorted(Counter(sizes).items())]
    return " + ".join(terms) or "0"


def variant_id(data: dict, effects) -> str:
    """``zero``/``foac``/``hoc`` for the standard sets, else ``fx<hash>``."""
    effects = tuple(e for e in data["effects"] if e in set(effects))
    for order, std in data["orders"].items():
        if set(std) == set(effects):
            return order
    return "fx" + hashlib.sha256(",".join(effects).encode()).hexdigest()[:10]


def tensors_used(data: dict, effects) -> list[str]:
    used = {r["tensor"] for dest in data["records"] for r in _records(data, dest, effects)}
    return [t for t in data["tensors"] if t in used]


def _constant(data: dict, dest: str, effects) -> bool:
    """Whether a block of the mass matrix is a constant of the model (no state,
    no hub speed in any of its records): then it is factored once at model build."""
    return all(all(sl in ("m", "n") for sl in r["slots"]) and all(not t["mono"] for t in r["terms"])
               for r in _records(data, dest, effects))


def render_variant(data: dict, effects) -> dict[str, str]:
    """C source and metadata of one effect-set variant: ``{filename: text}``."""
    effects = tuple(e for e in data["effects"] if e in set(effects))
    if "exact" in data:
        return _render_exact_variant(data, effects)
    return _render_polynomial_variant(data, effects)


def _exact_sums(data: dict, effects) -> dict:
    """C expressions of the exact order's point-wise densities summed over ``effects``
    (``"0.0"`` where no effect contributes)."""
    ex = data["exact"]
    chosen = [ex["effects"][e] for e in effects if e in ex["effects"]]

    def total(get):
        parts = [get(c) for c in chosen]
        parts = [p for p in parts if p not in ("0", "0.0")]
        return " + ".join(f"({p})" for p in parts) or "0.0"
    F = ex["fields"]
    return {"T": total(lambda c: c["T"]), "p": total(lambda c: c["p"]), "M00": total(lambda c: c["M00"]),
            "R0": total(lambda c: c["R0"]),
            "M0": {a: total(lambda c, a=a: c["M0"][a]) for a in F},
            "Rq": {a: total(lambda c, a=a: c["Rq"][a]) for a in F},
            "Mq": {a: {b: total(lambda c, a=a, b=b: c["Mq"][a][b]) for b in F} for a in F}}


def _render_exact_variant(data: dict, effects) -> dict[str, str]:
    """An exact-order variant: the polynomial records (bending, hub inertia, ...) as a
    variant of their own (``<prefix>_poly``) and the exact kinematics
    (``templates/exact.c.j2``) added to them in the public functions."""
    vid = variant_id(data, effects)
    prefix = f"{data['structure']}_{vid}"
    exact_effects = tuple(e for e in effects if e in data["exact"]["effects"])
    poly_effects = tuple(e for e in effects if e not in data["exact"]["effects"])
    poly = _render_polynomial_variant(data, poly_effects, prefix=f"{prefix}_poly", include=prefix)
    src = poly[f"{prefix}_poly.c"] + env().get_template("exact.c.j2").render(
        structure=data["structure"], prefix=prefix, poly=f"{prefix}_poly", effects=exact_effects,
        poly_effects=poly_effects, fields=data["exact"]["fields"], integrands=data["exact"]["integrands"],
        sums=_exact_sums(data, exact_effects),
        param_decl="const double " + ", ".join(f"{p} = s->{p}" for p in data["params"]) + ";",
        param_void=" ".join(f"(void){p};" for p in data["params"]))
    header = (env().get_template("variant.h.j2").render(structure=data["structure"], prefix=f"{prefix}_poly",
                                                         generator=data["generator"])
              + env().get_template("variant.h.j2").render(structure=data["structure"], prefix=prefix,
                                                           generator=data["generator"], exact=True))
    meta = json.loads(poly[f"{prefix}_poly.json"])
    meta.update(variant=vid, effects=list(effects), prefix=prefix, poly_prefix=f"{prefix}_poly",
                exact={"effects": list(exact_effects), "tables": EXACT_TABLES},
                constant_mass={"Mmn": False, "M0n": False})     # the exact mass depends on the state
    return {f"{prefix}.c": src, f"{prefix}.h": header, f"{prefix}.json": json.dumps(meta, indent=1, sort_keys=True) + "\n"}


#: The tables of the exact terms, in ``s->xtab`` order (``templates/exact.c.j2``).
EXACT_TABLES = ["W", "S", "w", "XP", "YZ", "he"]


def _render_polynomial_variant(data: dict, effects, prefix: str | None = None,
                               include: str | None = None) -> dict[str, str]:
    """C source and metadata of a variant of the polynomial records: ``{filename: text}``
    (``prefix``/``include``: another name for its functions and the header it includes,
    for the polynomial part of an exact variant)."""
    vid = variant_id(data, effects)
    prefix = prefix or f"{data['structure']}_{vid}"
    tables = Q.Tables()
    schemes = {"legendre": _function_bodies(data, effects),
               "quadrature": _function_bodies(data, effects, "quadrature", tables)}
    work = {sch: {fn: _work_size([size for size, _ in b.partials.values()] + list(b.temps.values()))
                  for fn, b in bodies.items()} for sch, bodies in schemes.items()}
    src = env().get_template("variant.c.j2").render(
        structure=data["structure"], prefix=prefix, header=include or prefix, effects=effects,
        param_decl="const double " + ", ".join(f"{p} = s->{p}" for p in data["params"]) + ";",
        param_void=" ".join(f"(void){p};" for p in data["params"]),
        schemes=schemes, work=work, generator=data["generator"],
        tensors=tensors_used(data, effects))
    bodies = schemes["legendre"]
    header = env().get_template("variant.h.j2").render(
        structure=data["structure"], prefix=prefix, generator=data["generator"])
    meta = {"structure": data["structure"], "variant": vid, "effects": list(effects),
            "tensors": tensors_used(data, effects), "functions": list(FUNCTIONS),
            "prefix": prefix, "fields": sorted(set().union(*(b.fields for b in bodies.values()))),
            "schemes": {sch: {"ops": {fn: " + ".join(b.cost) or "0" for fn, b in bs.items()}}
                        for sch, bs in schemes.items()},
            "constant_mass": {dest: _constant(data, dest, effects) for dest in ("Mmn", "M0n")},
            "quadrature": {"tensors": [t for t in tensors_used(data, effects)
                                       if data["tensors"][t]["storage"] == "factors"],
                           "tables": tables.recipes}}
    return {f"{prefix}.c": src, f"{prefix}.h": header, f"{prefix}.json": json.dumps(meta, indent=1, sort_keys=True) + "\n"}


def render_header(data: dict) -> str:
    return env().get_template("model.h.j2").render(
        structure=data["structure"], params=data["params"], tensors=data["tensors"],
        functions=FUNCTIONS, generator=data["generator"], exact="exact" in data)


def render_cdef(data: dict, prefixes, motions=("free", "prescribed")) -> str:
    """Declarations for cffi's ``ffi.cdef`` (no preprocessor lines)."""
    return env().get_template("cdef.h.j2").render(
        structure=data["structure"], params=data["params"], tensors=data["tensors"],
        prefixes=prefixes, motions=motions, exact="exact" in data)


# -- lane-batched kernels (the ensemble integrator, runtime/native/csrc/ensemble.c) -----------------

#: The per-lane values of a lane kernel's statements (GCC vectors of K doubles): a
#: power of one of them is written as products (``lane_powi``), a declared scalar
#: accumulator starts as the zero vector; everything else is the one-lane text.
LANE_SCALARS = ("Omega", "tau")


def _lane_line(line: str) -> str:
    """One statement of a one-lane kernel as the lane kernel's (``templates/lanes.c.j2``)."""
    import re
    names = "|".join(LANE_SCALARS)
    line = re.sub(rf"\bpow\(({names}), (\d+)\)", r"lane_powi(\1, \2)", line)
    if line.startswith("double ") and line.endswith(";"):
        decls = [d.split("=")[0].strip() for d in line[len("double "):-1].split(",")]
        return "lane_t " + ", ".join(f"{d} = LZERO" for d in decls) + ";"
    return line.replace("NULL", "((const double *)0)")


def render_lanes(data: dict, effects) -> dict[str, str]:
    """The lane-batched free-hub mass matrix and forces of one effect set of a polynomial
    structure (the quadrature scheme's statements, ``templates/lanes.c.j2``):
    ``{<prefix>_lanes.c: text}``; functions ``<prefix>_lanes_free_mass_forces`` and
    ``<prefix>_lanes_work_size``."""
    if "exact" in data:
        raise ValueError("the exact order has no lane-batched kernel")
    effects = tuple(e for e in data["effects"] if e in set(effects))
    prefix = f"{data['structure']}_{variant_id(data, effects)}"
    tables = Q.Tables()
    body = _function_bodies(data, effects, "quadrature", tables)["free_mass_forces"]
    work = _work_size([size for size, _ in body.partials.values()] + list(body.temps.values()))
    src = env().get_template("lanes.c.j2").render(
        structure=data["structure"], prefix=prefix, generator=data["generator"], body=body, work=work,
        lines=[_lane_line(line) for line in body.lines],
        param_decl="const double " + ", ".join(f"{p} = s->{p}" for p in data["params"]) + ";",
        param_void=" ".join(f"(void){p};" for p in data["params"]))
    if any(f"pow({n}," in src for n in LANE_SCALARS):
        raise ValueError(f"{prefix}: a power of a lane value the lane kernel cannot write")
    return {f"{prefix}_lanes.c": src}


def render_lanes_header(generator: str) -> str:
    """``contract_lanes.h``: the contractions of the lane kernels."""
    return env().get_template("contract_lanes.h.j2").render(generator=generator)
