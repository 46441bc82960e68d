"""A compiled kernel variant bound to one body (plate or beam), hub and mode count.

``build_model`` picks the variant for an effect set (a model order or an
explicit list), compiles it on first use (``runtime.build``), computes the
exact coefficient arrays the variant uses (``derive.coefficients``) and fills
the C model struct.  The methods evaluate the generated kernels; they are the
reference point for tests and for the NumPy-free fast path in
``runtime.simulate``.

State conventions (SI units, J = Nx Ny modes): ``q`` [m] and ``qd`` [m/s]
are 1-D arrays of length J with ``w(x, y) = sum_j psi_j(x/a, y/b) q_j``;
``Omega`` [rad/s] is the hub speed, ``tau`` [N m] the hub torque.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from derive import basis as B
from derive import coefficients as C
from derive.kernels import kernel_from_json

from . import build as _build
from . import schemes as _schemes
from .scene import Hub

MOTIONS = ("free", "prescribed")


@lru_cache(maxsize=64)
def coefficient_arrays(structure: str, tensors: tuple[str, ...], nx: int, ny: int) -> dict:
    """Float arrays of the named coefficient arrays, as the C struct wants them.

    Dense arrays (rank <= 2) by name; factored arrays as ``P_<name>``,
    ``Px_<name>``, ``Pz_<name>``, ``<name>_norm``, ``<name>_F`` (dense
    factor), ``<name>_Fx``, ``<name>_Fz`` (separable factors), and the same
    for ``G`` when the sides differ.
    """
    data = _build.equations(structure)
    out = {}
    for name in tensors:
        t = data["tensors"][name]
        F, G = kernel_from_json(t["F"]), kernel_from_json(t["G"])
        if t["storage"] == "dense":
            out[name] = np.ascontiguousarray(C.dense(F, G, nx, ny), dtype=float)
            continue
        f = C.factors(F, G, nx, ny)
        out[f"P_{name}"], out[f"Px_{name}"], out[f"Pz_{name}"] = int(f["norm"].size), f["px"], f["pz"]
        out[f"{name}_norm"] = f["norm"]
        for side in ("F",) if t["same_sides"] else ("F", "G"):
            for part in ("", "x", "z"):
                out[f"{name}_{side}{part}"] = np.ascontiguousarray(f[side + part])
    return out


def tip_shape(nx: int, ny: int, xi: float = 1.0, zeta: float = 0.5) -> np.ndarray:
    """``psi_j(xi, zeta)``: the deflection at a point is ``tip_shape @ q`` [m]."""
    basis = B.ClampedChebyshevBasis()
    X = [B.evaluate(p, xi) for p in basis.x_functions(nx)]
    Y = [B.evaluate(p, zeta) for p in basis.y_functions(ny)]
    return np.array([X[r] * Y[s] for r in range(nx) for s in range(ny)])


@dataclass(frozen=True)
class Variant:
    structure: str
    effects: tuple[str, ...]
    motion: str

    @property
    def id(self) -> str:
        from derive import codegen
        return codegen.variant_id(_build.equations(self.structure), self.effects)

    @property
    def prefix(self) -> str:
        return f"{self.structure}_{self.id}"


class Model:
    """Generated kernels of one variant with their coefficient arrays filled in."""

    def __init__(self, body, hub: Hub, Nx: int, Ny: int, effects, motion: str, tip=None, damping=None,
                 extended: bool | None = None, scheme: str | None = None, solver: str | None = None,
                 specialize: bool | None = None):
        from . import extensions as X
        structure = X.structure_of(body, hub, tip, damping, extended)
        if motion not in MOTIONS:
            raise ValueError(f"motion must be one of {MOTIONS}, not {motion!r}")
        data = _build.equations(structure)
        self.effects = tuple(e for e in data["effects"] if e in set(effects))
        self.body, self.hub, self.Nx, self.Ny, self.J = body, hub, Nx, Ny, Nx * Ny
        self.tip, self.damping, self.structure = tip, damping, structure
        self.variant = Variant(structure, self.effects, motion)
        self.motion = motion
        from derive import codegen
        self.tensors = tuple(codegen.tensors_used(data, self.effects))
        meta = _build.variant_metadata(structure, self.effects)
        self.scheme = _schemes.choose(data, meta, Nx, Ny, motion, scheme)
        grid = _schemes.grid(data, meta, Nx, Ny)
        self.specialized = self.scheme == "quadrature" and _schemes.specialize(specialize)
        sizes = (Nx, Ny) + grid if self.specialized else None
        self.module = _build.build(structure, self.effects, motion, sizes, self.scheme)
        self.ffi, self.lib = self.module.ffi, self.module.lib
        if sizes:
            sz = self.ffi.new("int[4]")
            if not getattr(self.lib, f"{self.variant.prefix}_compiled_sizes")(sz) or tuple(sz) != sizes:
                raise RuntimeError(f"kernel module compiled for sizes {tuple(sz)}, not {sizes}")
        self._keep = []
        s = self.ffi.new(f"{structure}_model *")
        s.J, s.Nx, s.Ny = self.J, Nx, Ny
        values = X.parameter_values(body, hub, tip, damping, extended)
        self.values = values
        for p in data["params"]:
            setattr(s, p, values[p])
        s.scheme = _schemes.CODES[self.scheme]
        if self.scheme == "legendre":
            self._arrays = coefficient_arrays(structure, self.tensors, Nx, Ny)
            fields = set(meta["fields"])
            for name, arr in self._arrays.items():
                if isinstance(arr, int):
                    setattr(s, name, arr)
                elif name in fields:          # arrays the variant's code reads; others stay NULL
                    setattr(s, name, self._ptr(arr))
        else:
            s.nqx, s.nqz = grid
            self._tables = _schemes.tables(data, meta, Nx, Ny, values, s.nqx, s.nqz)
            tab = self.ffi.new("const double *[]", max(1, len(self._tables)))
            for k, arr in enumerate(self._tables):
                tab[k] = self._ptr(arr)
            self._keep.append(tab)
            s.tab = tab
        self.struct = s
        self._fn = {name: getattr(self.lib, f"{self.variant.prefix}_{name}")
                    for name in ("kinetic_energy", "strain_energy", "hub_momentum", "work_size")}
        if motion == "free":
            self._fn["mass_forces"] = getattr(self.lib, f"{self.variant.prefix}_free_mass_forces")
        else:
            self._fn["mass_forces"] = getattr(self.lib, f"{self.variant.prefix}_prescribed_mass_forces")
            self._fn["hub_torque"] = getattr(self.lib, f"{self.variant.prefix}_hub_torque")
        self.work = np.zeros(max(1, int(self._fn["work_size"](s))))
        s.work = self.ffi.cast("double *", self.work.ctypes.data)
        self.n = self.J + 1 if motion == "free" else self.J
        if solver not in (None, "block", "cholesky"):
            raise ValueError(f"solver must be 'block' or 'cholesky', not {solver!r}")
        self.solver = "cholesky"
        if solver != "cholesky":
            self._factor_constant_mass(meta.get("constant_mass", {}))

    def _factor_constant_mass(self, constant: dict) -> None:
        """Factor a constant modal mass block once (``zero``, ``foac``): the
        right-hand side then solves by block elimination on the hub row
        (``linalg.c: block_solve_hub``), the hub pivot being the effective hub
        inertia, instead of a Cholesky factorization per call."""
        if not constant.get("Mmn"):
            return
        M = self.mass_matrix(np.zeros(self.J))
        block = M[1:, 1:] if self.motion == "free" else M
        self._mass_L = np.ascontiguousarray(np.linalg.cholesky(block))
        self.solver = "block"
        self.struct.mass_L = self._ptr(self._mass_L)
        if self.motion == "free" and constant.get("M0n"):
            self._mass_x = np.ascontiguousarray(np.linalg.solve(block, M[1:, 0]))
            self.struct.mass_x = self._ptr(self._mass_x)
            self.struct.mass_sxs = float(M[0, 1:] @ self._mass_x)

    # -- plumbing --------------------------------------------------------
    def _ptr(self, arr: np.ndarray):
        arr = np.ascontiguousarray(arr, dtype=float)
        self._keep.append(arr)
        return self.ffi.cast("const double *", arr.ctypes.data)

    def _vec(self, x, n=None) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        if x.shape != ((n or self.J),):
            raise ValueError(f"expected a vector of length {n or self.J}, got shape {x.shape}")
        return x

    def _dp(self, x: np.ndarray):
        return self.ffi.cast("double *", x.ctypes.data)

    # -- public API -------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """Generalized mass matrix [SI]: (J+1, J+1) hub first (free), or the
        (J, J) modal block (prescribed)."""
        return self.mass_and_forces(q, np.zeros(self.J), 0.0, 0.0)[0]

    def generalized_forces(self, q, qd, Omega: float, drive: float = 0.0) -> np.ndarray:
        """Free hub: ``Q`` (J+1) with ``drive = tau`` [N m].  Prescribed:
        ``Q2 - M21 Omegadot`` (J) with ``drive = Omegadot`` [rad/s^2]."""
        return self.mass_and_forces(q, qd, Omega, drive)[1]

    def mass_and_forces(self, q, qd, Omega: float, drive: float):
        q, qd = self._vec(q), self._vec(qd)
        M = np.empty((self.n, self.n))
        Q = np.empty(self.n)
        self._fn["mass_forces"](self.struct, self._dp(q), self._dp(qd), float(Omega), float(drive),
                                self._dp(M), self._dp(Q))
        return M, Q

    def hub_torque(self, q, qd, qdd, Omega: float, Omegadot: float) -> float:
        """Drive torque [N m] a prescribed ``Omega(t)`` needs (prescribed variant)."""
        if self.motion != "prescribed":
            raise AttributeError("hub_torque belongs to the prescribed-motion variant")
        q, qd, qdd = self._vec(q), self._vec(qd), self._vec(qdd)
        return self._fn["hub_torque"](self.struct, self._dp(q), self._dp(qd), self._dp(qdd),
                                      float(Omega), float(Omegadot))

    def kinetic_energy(self, q, qd, Omega: float) -> float:
        """Kinetic energy T [J] of hub and body."""
        q, qd = self._vec(q), self._vec(qd)
        return self._fn["kinetic_energy"](self.struct, self._dp(q), self._dp(qd), float(Omega))

    def strain_energy(self, q) -> float:
        """Bending strain energy U [J]."""
        q = self._vec(q)
        return self._fn["strain_energy"](self.struct, self._dp(q))

    def hub_momentum(self, q, qd, Omega: float) -> float:
        """Hub angular momentum ``dT/dOmega`` [kg m^2/s]."""
        q, qd = self._vec(q), self._vec(qd)
        return self._fn["hub_momentum"](self.struct, self._dp(q), self._dp(qd), float(Omega))

    def tip_shape(self) -> np.ndarray:
        return tip_shape(self.Nx, self.Ny)

    def kernel_info(self) -> dict:
        """Which compiled kernel this model runs: variant, effects, motion, module, flags."""
        return {"variant": self.variant.prefix, "variant_id": self.variant.id, "motion": self.motion,
                "effects": list(self.effects), "module": self.module.__name__,
                "cflags": list(_build.CFLAGS)}

    # -- structural damping (extended structures) -------------------------
    def damping_matrix(self) -> np.ndarray:
        """``C`` (J x J) of the Rayleigh dissipation ``R = 1/2 qd^T C qd``: the generalized
        damping forces are ``-C qd`` (zero without damping effects)."""
        if not hasattr(self, "_C"):
            self._C = damping_matrix(self.structure, self.effects, self.values, self.Nx, self.Ny)
        return self._C

    def dissipation(self, qd) -> float:
        """Rayleigh dissipation function ``R(qd)`` [W / 2]: the power lost is ``2 R``."""
        qd = self._vec(qd)
        return 0.5 * float(qd @ self.damping_matrix() @ qd)


def damping_matrix(structure: str, effects, values: dict, Nx: int, Ny: int) -> np.ndarray:
    """``C`` of ``R = 1/2 qd^T C qd`` from the derived ``Rdiss`` records of ``effects``."""
    from .coefs import evaluate
    data = _build.equations(structure)
    recs = [r for r in data["records"].get("Rdiss", []) if r["effect"] in set(effects)]
    J = Nx * Ny
    C = np.zeros((J, J))
    arrays = coefficient_arrays(structure, tuple(sorted({r["tensor"] for r in recs})), Nx, Ny)
    for r in recs:                       # R = sum coef * A[qd, qd]
        A = arrays[r["tensor"]]
        C += evaluate(r["coef"], values) * (A + A.T)
    return C


def build_model(body, hub: Hub, Nx: int, Ny: int, order: str = "hoc", motion: str = "free",
                effects=None, tip=None, damping=None, extended: bool | None = None,
                scheme: str | None = None, solver: str | None = None,
                specialize: bool | None = None) -> Model:
    """Kernels of a model order (or an explicit effect set) for one body
    (a :class:`Plate`, or a :class:`Beam` with ``Ny = 1``); with a setting angle
    (``hub.setting_angle``), a ``tip`` or ``damping`` (runtime.scene_sections),
    the extended structure and, by default, the order's effects of the families
    asked for, without those that vanish (``runtime.extensions``).  ``scheme``
    (``"legendre"`` or ``"quadrature"``, see ``runtime.schemes``) forces a
    contraction scheme; by default the one with fewer operations is used.
    ``solver="cholesky"`` factors the whole mass matrix at every right-hand
    side even where its modal block is constant (default: that block is
    factored once, ``"block"``).  ``specialize`` compiles the quadrature
    scheme for this mode count (default: yes, ``ROTPLATE_SPECIALIZE=0`` says
    no; the size-generic module is shared by every mode count)."""
    if body.structure == "beam" and Ny != 1:
        raise ValueError("a beam has one mode family: use Ny = 1")
    if effects is None:
        from .extensions import resolve
        effects = resolve(order, body, hub, tip, damping, extended=extended).effects
    return Model(body, hub, Nx, Ny, tuple(effects), motion, tip=tip, damping=damping, extended=extended,
                 scheme=scheme, solver=solver, specialize=specialize)
