"""The quadrature contraction scheme: the kernels' logic (``derive/codegen.py``
holds the Legendre scheme, ``derive/templates/quadrature.h.j2`` the C
primitives this module calls).

Every factored array is a pairing ``A_{IJ} = int int F_I G_J`` of two
polynomial kernels, so a tensor-product Gauss rule with enough points is
exact: ``A_{IJ} = sum_p W_p F_I(p) G_J(p)``.  Contracting the sides with
their vectors *at the points* and pairing there costs far less than the
Legendre factorization, because a kernel's 1-D factor is often an outer
product in one direction: ``HX_{(r,s),(r',s')}(xi, zeta) = hx_{rr'}(xi)
y_s(zeta) y_s'(zeta)`` (the running integral acts in xi only), so ``(HX v)``
at a point is ``y_s(zeta_h) U_r(xi_g, zeta_h)`` and the quartic mass term
``sum_p W_p (HX q)_m (HX q)_n`` becomes ``sum_h (W_h y y^T) (x) X_h`` with
``X_h = sum_g W_g U U^T`` (``Nx x Nx``): ``O(P Nx^2 + nq_z J^2)`` instead of
``O(P J^2)``.  Where no such structure exists the scheme falls back to dense
values at the points (still exact).

Dense arrays (rank <= 2) are *fused*: records of one function that contract
the same way and carry the same power of the run-time scalars
(``Omega``, ``Omegadot``) are summed into one array at model build
(``sum_i c_i(params) A_i``), so e.g. the whole stiffness
``(K_B + Omega^2 (C - M)) q`` is two matrix-vector products.

Layout at the points (``G x H`` grid, ``p = g H + h``, ``P = G H``): a
scalar field is ``f[p]``; a vector field over the modes ``j = r Ny + s`` is
kept in one of four forms:

* ``z``: ``V_p[(r,s)] = a[s][h] U[r][p]`` (outer factor in zeta),
* ``x``: ``V_p[(r,s)] = a[r][g] U[s][p]`` (outer factor in xi),
* ``b``: ``V_p[(r,s)] = ax[r][g] az[s][h] f[p]`` (outer in both; ``f`` may be 1),
* ``d``: dense ``U[j][p]``.

Tables (values of the kernels' 1-D factors at the nodes, weights, fused
arrays) are listed in the variant's metadata with a recipe each and filled by
the runtime (``runtime.schemes``); the C reads them as ``s->tab[k]``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from . import kernels as K

VEC = {"q": "q", "qd": "qd", "qdd": "qdd"}
FREE = ("m", "n")
LABEL_ORDER = {"q": 0, "qd": 1, "qdd": 2}


# --------------------------------------------------------------------------
# kernel structure


def _outer(k: tuple, var: str):
    """``(K1, K2)``, rank-1 kernels with ``k``'s ``var`` factor equal to
    ``K1_var[i] K2_var[j]``, or ``None`` if that factor is not an outer product."""
    tag = k[0]
    if tag == "mul":
        r1, r2 = K.rank(k[1]), K.rank(k[2])
        if r1 == 1 and r2 == 1:
            return k[1], k[2]
        if r1 == 0 and r2 == 2:
            o = _outer(k[2], var)
            return (K.mul(k[1], o[0]), o[1]) if o else None
        if r1 == 2 and r2 == 0:
            o = _outer(k[1], var)
            return (K.mul(k[2], o[0]), o[1]) if o else None
        return None
    if tag in ("d", "rint"):
        return None if k[1] == var else _outer(k[2], var)
    if tag == "rint_from":                          # int_c^var: like rint
        return None if k[1] == var else _outer(k[3], var)
    if tag == "at":                                 # a field at var = c: its factors at c
        if k[1] != var:
            return _outer(k[3], var)
        o = _outer(k[3], var)
        return (("at", k[1], k[2], o[0]), ("at", k[1], k[2], o[1])) if o else None
    return None


def strip(k: tuple, var: str) -> tuple:
    """A kernel with the same ``var`` factor, without the operations that act in
    the other direction (so equal factors get one table)."""
    tag = k[0]
    if tag == "mono":
        return K.mono(k[1], 0) if var == "xi" else K.mono(0, k[2])
    if tag in ("d", "rint"):
        return (tag, k[1], strip(k[2], var)) if k[1] == var else strip(k[2], var)
    if tag in ("rint_from", "at"):
        return (tag, k[1], k[2], strip(k[3], var)) if k[1] == var else strip(k[3], var)
    if tag == "mul":
        return K.mul(strip(k[1], var), strip(k[2], var))
    return k


def kernel_form(k: tuple) -> dict:
    """Structure of a side kernel: rank, and per direction ``"outer"`` (with the
    factor kernels) or ``"full"``."""
    r = K.rank(k)
    if r == 1:
        return {"rank": 1}
    if r != 2:
        raise ValueError(f"kernel {K.name(k)}: sides of rank {r} are not supported")
    out = {"rank": 2, "symmetric": (1, 0) in K.symmetries(k)}
    for d, var in (("x", "xi"), ("z", "zeta")):
        o = _outer(k, var)
        out[d] = "full" if o is None else "outer"
        out[d + "_factors"] = o
    return out


# --------------------------------------------------------------------------
# tables


@dataclass
class Tables:
    """Tables of one variant (shared by its functions), in ``s->tab`` order."""

    recipes: list = field(default_factory=list)
    names: dict = field(default_factory=dict)       # key -> C name

    def get(self, key: tuple, recipe: dict, cname: str) -> str:
        if key not in self.names:
            self.names[key] = cname
            self.recipes.append(dict(recipe, name=cname, index=len(self.recipes)))
        return self.names[key]

    def weights(self) -> str:
        return self.get(("W",), {"kind": "weights"}, "tW")

    def factor(self, kernel: tuple, label: str, d: str, expand: bool) -> str:
        """1-D factor of a rank-1 kernel at the nodes of direction ``d``:
        ``[i][k]`` (``expand``: ``[i][p]``, repeated over the other direction)."""
        name = f"t{d}{'P' if expand else ''}_{label}"
        return self.get(("factor", K.kernel_to_json(kernel).__repr__(), d, expand),
                        {"kind": "factor", "kernel": K.kernel_to_json(kernel), "dir": d, "expand": expand},
                        _cident(name))

    def full(self, kernel: tuple, label: str, d: str, expand: bool) -> str:
        """1-D factor of a rank-2 kernel: ``[i][i'][k]`` (``expand``: ``[i][i'][p]``)."""
        name = f"t{d}{'P' if expand else ''}_{label}"
        return self.get(("full", repr(K.kernel_to_json(kernel)), d, expand),
                        {"kind": "full", "kernel": K.kernel_to_json(kernel), "dir": d, "expand": expand},
                        _cident(name))

    def fused(self, terms: list, rank: int, label: str) -> str:
        key = ("fused", rank, tuple(tuple(t) for t in terms))
        return self.get(key, {"kind": "fused", "rank": rank, "terms": terms}, _cident(f"tf{len(self.recipes)}_{label}"))


def _cident(s: str) -> str:
    return "".join(c if c.isalnum() or c == "_" else "_" for c in s)


# --------------------------------------------------------------------------
# one function body


@dataclass
class Field:
    kind: str                 # "s" scalar, "z", "x", "b", "d" vector, "k" matrix kernel
    U: str = ""               # s: f[p]; z/x: U[i][p]; d: U[j][p]; b: f[p] or "" (1)
    a: str = ""               # z: a[s][h]; x: a[r][g]; b: ax[r][g]
    az: str = ""              # b: az[s][h]
    aP: str = ""              # b: ax expanded [r][p]
    azP: str = ""             # b: az expanded [s][p]
    kernel: tuple = ()        # k: the kernel; trans: index order swapped
    trans: int = 0


class QuadBody:
    """Statements of one C function in the quadrature scheme (same interface
    as ``derive.codegen._Body``: ``partials``, ``temps``, ``lines``, ``cost``)."""

    def __init__(self, data: dict, tables: Tables):
        self.data, self.tables = data, tables
        self.partials: dict = {}      # name -> (size expr, C statement)
        self.temps: dict = {}
        self.lines: list = []
        self.fields: set = set()
        self.cost: list = []          # FMA-count terms (Python expressions)
        self.locals: dict = {}        # C name -> table index
        self._keeps: dict = {}
        self._fused: dict = {}        # (out, shape, pattern, mono, ld) -> terms
        self.scratch: set = set()     # temps written before they are read (no memset)
        self._vgroups: dict = {}      # (out, vector field) -> (field, [(c, scalar field)])
        self._kgroups: dict = {}      # (out, kernel, trans, ld) -> (field, [(c, scalar field)])
        self._scratch = False

    # -- names -----------------------------------------------------------
    def _factor(self, kernel, label, d, expand):
        k = strip(kernel, "xi" if d == "x" else "zeta")
        return self._use(self.tables.factor(k, self._label(k), d, expand))

    def _full(self, kernel, label, d, expand):
        k = strip(kernel, "xi" if d == "x" else "zeta")
        return self._use(self.tables.full(k, self._label(k), d, expand))

    def _use(self, name):
        self.locals[name] = True
        return name

    def _W(self):
        return self._use(self.tables.weights())

    def _partial(self, name, size, stmt, cost):
        if name not in self.partials:
            self.partials[name] = (size, stmt)
            self.cost.append(cost)
        return name

    def temp(self, name, size="J"):
        self.temps[name] = size
        return name

    def _scr(self):
        """Per-record scratch (fw, then a tmp of the largest size any pairing needs)."""
        self._scratch = True
        self.scratch.update({"qs_fw", "qs_tmp"})
        self.temps["qs_fw"] = "NQX * NQZ"
        self.temps["qs_tmp"] = ("(NX * NX * NQZ > NY * NY * NQX ? NX * NX * NQZ "
                                ": NY * NY * NQX) + J")
        return "qs_fw", "qs_tmp"

    def _label(self, kernel):
        for t in self.data["tensors"].values():
            for side in ("F", "G"):
                if K.kernel_from_json(t[side]) == kernel:
                    return t[side + "_name"]
        return K.name(kernel)

    # -- contractions of a vector with a 1-D table --------------------------
    def _zc(self, vec, table):
        """tP[r][p] = sum_s v[r,s] table[s][h]."""
        return self._partial(f"zc_{vec}_{table}", "NX * P",
                             f"q_zc(NX, NY, NQX, NQZ, {table}, {vec}, zc_{vec}_{table});",
                             "Nx*Ny*H")

    def _xc(self, vec, table):
        """tP[s][p] = sum_r v[r,s] table[r][g]."""
        return self._partial(f"xc_{vec}_{table}", "NY * P",
                             f"q_xc(NX, NY, NQX, NQZ, {table}, {vec}, xc_{vec}_{table});",
                             "Nx*Ny*G")

    def _scalar_field(self, xP, ztab, vec):
        """f[p] = sum_r xP[r][p] sum_s v[r,s] ztab[s][h] (a rank-1 kernel's field)."""
        t = self._zc(vec, ztab)
        name = f"f_{vec}_{xP}_{ztab}"
        return self._partial(name, "P", f"q_field(NX, P, {xP}, {t}, {name});", "Nx*P")

    # -- sides -------------------------------------------------------------
    def side(self, kernel: tuple, labels: tuple) -> Field:
        form = kernel_form(kernel)
        lab = self._label(kernel)
        vecs = [VEC[l] for l in labels if l not in FREE]
        if form["rank"] == 1:
            xP = self._factor(kernel, lab, "x", True)
            if labels[0] in FREE:
                return Field("b", "", self._factor(kernel, lab, "x", False), self._factor(kernel, lab, "z", False),
                             xP, self._factor(kernel, lab, "z", True))
            return Field("s", self._scalar_field(xP, self._factor(kernel, lab, "z", False), vecs[0]))
        free = [i for i, l in enumerate(labels) if l in FREE]
        if len(free) == 2:
            return Field("k", kernel=kernel, trans=0 if labels == ("m", "n") or labels[0] == "m" else 1)
        if len(free) == 1:
            return self._keep(kernel, form, lab, free[0], vecs[0])
        return self._scalar2(kernel, form, lab, vecs[0], vecs[1])

    def _keep(self, kernel, form, lab, keep: int, vec: str) -> Field:
        """``(K v)`` with index ``keep`` free, at the points."""
        if form["symmetric"]:
            keep = 0
        key = (lab, keep, vec)
        if key in self._keeps:
            return self._keeps[key]
        free_i, con_i = (0, 1) if keep == 0 else (1, 0)
        fx, fz = form["x"], form["z"]
        name = f"k_{lab}_{keep}_{vec}"
        if fx == "full" and fz == "outer":
            fac = form["z_factors"]
            t = self._zc(vec, self._factor(fac[con_i], self._label(fac[con_i]), "z", False))
            Kx = self._full(kernel, lab, "x", False)
            self._partial(name, "NX * P", f"q_keep_x(NX, NQX, NQZ, {Kx}, {keep}, {t}, {name});", "Nx*Nx*P")
            f = Field("z", name, self._factor(fac[free_i], self._label(fac[free_i]), "z", False))
        elif fx == "outer" and fz == "full":
            fac = form["x_factors"]
            t = self._xc(vec, self._factor(fac[con_i], self._label(fac[con_i]), "x", False))
            Kz = self._full(kernel, lab, "z", False)
            self._partial(name, "NY * P", f"q_keep_z(NY, NQX, NQZ, {Kz}, {keep}, {t}, {name});", "Ny*Ny*P")
            f = Field("x", name, self._factor(fac[free_i], self._label(fac[free_i]), "x", False))
        elif fx == "outer" and fz == "outer":
            fxa, fza = form["x_factors"], form["z_factors"]
            xP = self._factor(fxa[con_i], self._label(fxa[con_i]), "x", True)
            f0 = self._scalar_field(xP, self._factor(fza[con_i], self._label(fza[con_i]), "z", False), vec)
            f = Field("b", f0, self._factor(fxa[free_i], self._label(fxa[free_i]), "x", False),
                      self._factor(fza[free_i], self._label(fza[free_i]), "z", False),
                      self._factor(fxa[free_i], self._label(fxa[free_i]), "x", True),
                      self._factor(fza[free_i], self._label(fza[free_i]), "z", True))
        else:
            KxP, KzP = self._full(kernel, lab, "x", True), self._full(kernel, lab, "z", True)
            tmp = self.temp(f"kt_{lab}", "NX * NY * P")
            self.scratch.add(tmp)
            self._partial(name, "J * P", f"q_keep_dense(NX, NY, P, {KxP}, {KzP}, {keep}, {vec}, {tmp}, {name});",
                          "(Nx*Ny*Ny + Nx*Nx*Ny)*P")
            f = Field("d", name)
        self._keeps[key] = f
        return f

    def _contract(self, f: Field, vec: str) -> str:
        """Scalar field ``sum_j v_j V_p[j]`` of a vector field."""
        name = f"c_{f.U or f.a}_{vec}"
        if f.kind == "z":
            t = self._zc(vec, f.a)
            return self._partial(name, "P", f"q_field(NX, P, {t}, {f.U}, {name});", "Nx*P")
        if f.kind == "x":
            t = self._xc(vec, f.a)
            return self._partial(name, "P", f"q_field(NY, P, {t}, {f.U}, {name});", "Ny*P")
        if f.kind == "b":
            g = self._scalar_field(f.aP, f.az, vec)
            if not f.U:
                return g
            return self._partial(name, "P", f"q_mul(P, {f.U}, {g}, {name});", "P")
        return self._partial(name, "P", f"q_dotv(J, P, {vec}, {f.U}, {name});", "J*P")

    def _scalar2(self, kernel, form, lab, v0, v1) -> Field:
        """``v0^T K(p) v1`` at the points, from a keep that exists if possible."""
        sym = form["symmetric"]
        options = [(0, v1, v0), (1, v0, v1)]
        if sym:
            options = [(0, v1, v0), (0, v0, v1)]
        for keep, kv, other in options:
            if (lab, keep, kv) in self._keeps:
                return Field("s", self._contract(self._keeps[(lab, keep, kv)], other))
        if sym and "q" in (v0, v1):          # the q keep is the one M(q) needs anyway
            kv = "q"
            other = v1 if v0 == "q" else v0
            return Field("s", self._contract(self._keep(kernel, form, lab, 0, kv), other))
        return Field("s", self._contract(self._keep(kernel, form, lab, 0, v1), v0))

    # -- records -----------------------------------------------------------
    def emit(self, rec: dict, dest: str, out: str, shape: str, ld: str = "J"):
        note = f"/* {rec['effect']}: {rec['coef']} * {rec['tensor'] or '1'}[{','.join(rec['slots'])}] */"
        if rec["tensor"] is None:
            self.lines.append(note)
            self.lines.append(f"{out} += {rec['ccode']};")
            return
        t = self.data["tensors"][rec["tensor"]]
        if t["storage"] == "dense":
            self._fuse(rec, t, out, shape, ld)
            return
        self.lines.append(note)
        self._factored(rec, t, out, shape, ld)

    def _factored(self, rec, t, out, shape, ld):
        c = rec["ccode"]
        slots = tuple(rec["slots"])
        rF = t["rank_F"]
        F, G = K.kernel_from_json(t["F"]), K.kernel_from_json(t["G"])
        sf, sg = self.side(F, slots[:rF]), self.side(G, slots[rF:])
        W = self._W()
        if shape == "scalar":
            self.lines.append(f"{out} += ({c}) * q_ss(P, {W}, {sf.U}, {sg.U});")
            self.cost.append("2*P")
            return
        if shape == "vector":
            s, v = (sf, sg) if sf.kind == "s" else (sg, sf)
            self._vector(c, W, s, v, out)
            return
        # matrix: rows carry m, columns n
        if sf.kind == "s" or sg.kind == "s":
            s, k = (sf, sg) if sf.kind == "s" else (sg, sf)
            self._scalar_matrix(c, W, s, k, out, ld)
            return
        rows, cols = (sf, sg) if "m" in slots[:rF] else (sg, sf)
        self._vv(c, W, rows, cols, out, ld)

    def _vector(self, c, W, s: Field, v: Field, out):
        """Collected: pairings with the same vector field are summed over their
        scalar fields first (``sum_i c_i f_i``), then paired once (``finish``)."""
        key = (out, v.kind, v.U, v.a, v.az)
        self._vgroups.setdefault(key, (v, []))[1].append((c, s.U))

    def _wsum(self, W, fields, extra, fw):
        """C loop ``fw[p] = W[p] extra[p] sum_i c_i f_i[p]``."""
        terms = " + ".join(f"({c}) * {f}[p]" for c, f in fields)
        scale = f"{W}[p] * {extra}[p]" if extra else f"{W}[p]"
        self.cost.append(f"{len(fields) + 1}*P")
        return f"for (int p = 0; p < P; ++p) {fw}[p] = {scale} * ({terms});"

    def _emit_vector(self, W, v: Field, fields, out):
        fw, tmp = self._scr()
        c = "1.0"
        if v.kind == "b":
            self.lines.append(self._wsum(W, fields, v.U, fw))
            self.lines.append(f"q_vb(NX, NY, NQX, NQZ, {c}, {fw}, {v.a}, {v.az}, {tmp}, {out});")
            self.cost += ["Nx*P + J*H"]
            return
        self.lines.append(self._wsum(W, fields, "", fw))
        if v.kind == "z":
            self.lines.append(f"q_vz(NX, NY, NQX, NQZ, {c}, {fw}, {v.U}, {v.a}, {tmp}, {out});")
            self.cost += ["Nx*P + J*H"]
        elif v.kind == "x":
            self.lines.append(f"q_vx(NX, NY, NQX, NQZ, {c}, {fw}, {v.U}, {v.a}, {tmp}, {out});")
            self.cost += ["Ny*P + J*G"]
        else:
            self.lines.append(f"q_vd(J, P, {c}, {fw}, {v.U}, {out});")
            self.cost += ["J*P"]

    def _as_z(self, f: Field) -> Field:
        """A ``b`` field in ``z`` form (``U[r][p] = f[p] ax[r][g]``)."""
        if f.kind != "b":
            return f
        if not f.U:
            return Field("z", f.aP, f.az)
        name = f"bz_{f.U}_{f.aP}"
        self._partial(name, "NX * P", f"q_scale_rows(NX, P, {f.U}, {f.aP}, {name});", "Nx*P")
        return Field("z", name, f.az)

    def _as_x(self, f: Field) -> Field:
        if f.kind != "b":
            return f
        if not f.U:
            return Field("x", f.azP, f.a)
        name = f"bx_{f.U}_{f.azP}"
        self._partial(name, "NY * P", f"q_scale_rows(NY, P, {f.U}, {f.azP}, {name});", "Ny*P")
        return Field("x", name, f.a)

    def _dense(self, f: Field, tag: str) -> str:
        if f.kind == "d":
            return f.U
        name = self.temp(f"qd_{tag}", "J * P")
        self.scratch.add(name)
        if f.kind == "z":
            self.lines.append(f"q_dense_z(NX, NY, NQX, NQZ, {f.U}, {f.a}, {name});")
        elif f.kind == "x":
            self.lines.append(f"q_dense_x(NX, NY, NQX, NQZ, {f.U}, {f.a}, {name});")
        else:
            self.lines.append(f"q_dense_b(NX, NY, NQX, NQZ, {f.U or 'NULL'}, {f.a}, {f.az}, {name});")
        self.cost.append("J*P")
        return name

    def _vv(self, c, W, rows: Field, cols: Field, out, ld):
        fw, tmp = self._scr()
        r, k = rows, cols
        if "b" in (r.kind, k.kind):
            other = k.kind if r.kind == "b" else r.kind
            conv = self._as_x if other == "x" else self._as_z
            r, k = conv(r), conv(k)
        sym = int(r.U == k.U and r.a == k.a)
        if r.kind == k.kind == "z":
            self.lines.append(f"q_xz(NX, NQX, NQZ, {W}, {r.U}, {k.U}, {sym}, {tmp});")
            self.lines.append(f"q_kronz(NX, NY, NQZ, {c}, {tmp}, {r.a}, {k.a}, NULL, 0, {sym}, {out}, {ld});")
            self.cost += [f"Nx*Nx*P/{1 + sym}", f"J*J*H/{1 + sym}"]
        elif r.kind == k.kind == "x":
            self.lines.append(f"q_xx(NY, NQX, NQZ, {W}, {r.U}, {k.U}, {sym}, {tmp});")
            self.lines.append(f"q_kronx(NX, NY, NQX, {c}, {tmp}, {r.a}, {k.a}, NULL, 0, {sym}, {out}, {ld});")
            self.cost += [f"Ny*Ny*P/{1 + sym}", f"J*J*G/{1 + sym}"]
        else:
            d1, d2 = self._dense(r, "r"), self._dense(k, "c")
            self.lines.append(f"q_rankp(J, P, {c}, {W}, {d1}, {d2}, {out}, {ld});")
            self.cost.append("J*J*P")

    def _scalar_matrix(self, c, W, s: Field, k: Field, out, ld):
        """Collected like the vector pairings (``finish``)."""
        key = (out, repr(k.kernel), k.trans, ld)
        self._kgroups.setdefault(key, (k, []))[1].append((c, s.U))

    def _emit_scalar_matrix(self, W, k: Field, fields, out, ld):
        """``sum_p W f(p) K(p)_{mn}`` for a rank-2 kernel with both indices free."""
        fw, tmp = self._scr()
        c = "1.0"
        kernel = k.kernel
        form = kernel_form(kernel)
        lab = self._label(kernel)
        i0, i1 = (1, 0) if k.trans else (0, 1)
        self.lines.append(self._wsum(W, fields, "", fw))
        if form["x"] == "full":
            KP = self._full(kernel, lab, "x", True)
            self.lines.append(f"q_kz(NX, NQX, NQZ, {fw}, {KP}, {k.trans}, {tmp});")
            self.cost.append("Nx*Nx*P")
            if form["z"] == "outer":
                fa = form["z_factors"]
                a = self._factor(fa[i0], self._label(fa[i0]), "z", False)
                b = self._factor(fa[i1], self._label(fa[i1]), "z", False)
                self.lines.append(f"q_kronz(NX, NY, NQZ, {c}, {tmp}, {a}, {b}, NULL, 0, 0, {out}, {ld});")
            else:
                Kz = self._full(kernel, lab, "z", False)
                self.lines.append(f"q_kronz(NX, NY, NQZ, {c}, {tmp}, NULL, NULL, {Kz}, {k.trans}, 0, {out}, {ld});")
            self.cost.append("J*J*H")
            return
        fa = form["x_factors"]
        if form["z"] == "full":
            KP = self._full(kernel, lab, "z", True)
            self.lines.append(f"q_kx(NY, NQX, NQZ, {fw}, {KP}, {k.trans}, {tmp});")
            a = self._factor(fa[i0], self._label(fa[i0]), "x", False)
            b = self._factor(fa[i1], self._label(fa[i1]), "x", False)
            self.lines.append(f"q_kronx(NX, NY, NQX, {c}, {tmp}, {a}, {b}, NULL, 0, 0, {out}, {ld});")
            self.cost += ["Ny*Ny*P", "J*J*G"]
            return
        # outer in both directions
        aP = self._factor(fa[i0], self._label(fa[i0]), "x", True)
        bP = self._factor(fa[i1], self._label(fa[i1]), "x", True)
        fz = form["z_factors"]
        az = self._factor(fz[i0], self._label(fz[i0]), "z", False)
        bz = self._factor(fz[i1], self._label(fz[i1]), "z", False)
        self.lines.append(f"q_xz(NX, NQX, NQZ, {fw}, {aP}, {bP}, 0, {tmp});")
        self.lines.append(f"q_kronz(NX, NY, NQZ, {c}, {tmp}, {az}, {bz}, NULL, 0, 0, {out}, {ld});")
        self.cost += ["Nx*Nx*P", "J*J*H"]

    # -- fused dense records -----------------------------------------------------
    def _fuse(self, rec, t, out, shape, ld):
        slots = tuple(rec["slots"])
        rank = len(slots)
        trans = 0
        if rank == 2:
            if shape == "matrix":
                pattern, trans = ("mat",), int(slots != ("m", "n"))
            elif shape == "vector":
                if slots[0] in FREE:
                    pattern = ("gemv", slots[1])
                else:
                    pattern, trans = ("gemv", slots[0]), 1
            else:
                v0, v1 = slots
                if LABEL_ORDER[v0] > LABEL_ORDER[v1]:
                    v0, v1, trans = v1, v0, 1
                pattern = ("bil", v0, v1)
        elif rank == 1:
            pattern = ("vec",) if shape == "vector" else ("dot", slots[0])
        else:
            pattern = ("const",)
        for term in rec["terms"]:
            key = (out, shape, pattern, term["mono"], ld)
            self._fused.setdefault(key, []).append([rec["tensor"], trans, term["coef"]])

    def finish(self):
        """Emit the collected pairings and the fused dense groups (after the
        records have been seen)."""
        if self._vgroups or self._kgroups:
            W = self._W()
            self.lines.append("/* pairings collected per vector field / kernel */")
            for (out, *_), (v, fields) in self._vgroups.items():
                self._emit_vector(W, v, fields, out)
            for (out, _, _, ld), (k, fields) in self._kgroups.items():
                self._emit_scalar_matrix(W, k, fields, out, ld)
        lines = []
        for (out, shape, pattern, mono, ld), terms in self._fused.items():
            label = "_".join(["mono" if not mono else mono.replace("*", "")] + list(pattern))
            rank = {"mat": 2, "gemv": 2, "bil": 2, "vec": 1, "dot": 1, "const": 0}[pattern[0]]
            tab = self._use(self.tables.fused(terms, rank, label))
            m = mono or "1.0"
            what = " + ".join(f"({c}) {tn}{'^T' if tr else ''}" for tn, tr, c in terms)
            lines.append(f"/* fused: {mono or '1'} * [{what}][{','.join(pattern[1:]) or pattern[0]}] */")
            kind = pattern[0]
            if kind == "mat":
                lines.append(f"mat_add(J, {m}, {tab}, 0, {out}, {ld});")
                self.cost.append("J*J")
            elif kind == "gemv":
                lines.append(f"gemv_add(J, {m}, {tab}, {VEC[pattern[1]]}, {out});")
                self.cost.append("J*J")
            elif kind == "bil":
                lines.append(f"{out} += ({m}) * bilinear(J, {tab}, {VEC[pattern[1]]}, {VEC[pattern[2]]});")
                self.cost.append("J*J")
            elif kind == "vec":
                lines.append(f"axpy(J, {m}, {tab}, {out});")
                self.cost.append("J")
            elif kind == "dot":
                lines.append(f"{out} += ({m}) * dot(J, {tab}, {VEC[pattern[1]]});")
                self.cost.append("J")
            else:
                lines.append(f"{out} += ({m}) * {tab}[0];")
        k = 1 if self.lines and self.lines[0].startswith("double ") else 0   # after the scalar declarations
        self.lines = self.lines[:k] + lines + self.lines[k:]
