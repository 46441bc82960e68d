"""A compiled kernel variant bound to one configuration and mode count.

``build_model`` picks the variant for an effect set (a model order or an
explicit list), compiles it on first use (:mod:`runtime.native.build`), computes the
exact coefficient arrays the variant uses (:mod:`runtime.model.coefficients`) and fills
the C model struct.  The methods evaluate the generated kernels; they are the
reference point for tests and for the NumPy-free fast path in
``runtime.transient``.

State conventions (SI units, J = Nx Ny modes): ``q`` [m] and ``qd`` [m/s]
are 1-D arrays of length J with ``w(x, y) = sum_j psi_j(x/a, y/b) q_j``;
``Omega`` [rad/s] is the hub speed, ``tau`` [N m] the hub torque.

Threads: the kernels write scratch memory the C model struct points to
(``work``, and ``xwork`` of the exact order), and cffi releases the GIL while
they run.  A :class:`Model` therefore gives every thread its own copy of the
struct with its own scratch (:attr:`Model.struct`), made on the thread's
first use; the coefficient arrays and tables stay shared (they are only read).
"""
from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from derive.effects import EFFECTS, OWN_STRUCTURE

from ..model.coefficients import coefficient_arrays, damping_matrix, tip_shape
from ..model.configuration import Configuration, check_modes
from ..model.equations import equations, variant_id, variant_metadata
from . import build as _build
from . import exact as _exact
from . import schemes as _schemes

MOTIONS = ("free", "prescribed")


@dataclass(frozen=True)
class Variant:
    structure: str
    effects: tuple[str, ...]
    motion: str

    @property
    def id(self) -> str:
        return variant_id(self.structure, self.effects)

    @property
    def prefix(self) -> str:
        return f"{self.structure}_{self.id}"


class Model:
    """The generated kernels of one variant, compiled, with their coefficient arrays filled in.

    Parameters
    ----------
    configuration : Configuration
        Body, hub, tip body and damping (SI units).
    Nx, Ny : int
        Assumed modes along x and y (``J = Nx Ny``).
    effects : sequence of str
        The effect set the kernels evaluate (``derive.effects.EFFECTS`` names).
    motion : {"free", "prescribed"}
        A hub with its equation of motion, or a prescribed ``Omega(t)``.
    extended : bool, optional
        Force the extended structure.
    scheme : {"legendre", "quadrature"}, optional
        Force a contraction scheme (default: fewer operations at this mode count).
    solver : {"block", "cholesky"}, optional
        How the right-hand side solves ``M vdot = Q`` (default ``block``: a constant
        modal mass block factored once).
    specialize : bool, optional
        Compile the quadrature scheme for this mode count.

    Use :func:`build_model`, which resolves the effects of a model order.  The
    methods evaluate the kernels in SI units (``q`` [m], ``qd`` [m/s], ``Omega``
    [rad/s]).  A Model may be shared between threads: each thread evaluates
    with its own scratch memory (:attr:`struct`), so concurrent runs of one
    model give the results they give one at a time.

    Raises
    ------
    SceneError
        ``Nx`` or ``Ny`` outside what a scene's [modes] section accepts
        (integers in 1..MAX_MODES; ``Ny = 1`` for a beam).
    """

    def __init__(self, configuration: Configuration, Nx: int, Ny: int, effects, motion: str,
                 extended: bool | None = None, scheme: str | None = None, solver: str | None = None,
                 specialize: bool | None = None):
        if not isinstance(configuration, Configuration):
            raise TypeError(f"expected a runtime.Configuration, got {type(configuration).__name__}")
        Nx, Ny = check_modes(configuration.body, Nx, Ny, "runtime.Model")
        effects = _known_effects(effects)
        # an effect set with effects of an order that has structures of its own (exact) selects them
        own = sorted({EFFECTS[e].order for e in effects if EFFECTS[e].order in OWN_STRUCTURE})
        self.order = own[0] if own else None
        structure = configuration.structure(extended, self.order)
        if motion not in MOTIONS:
            raise ValueError(f"motion must be one of {MOTIONS}, not {motion!r}")
        data = equations(structure)
        self.effects = tuple(e for e in data["effects"] if e in set(effects))
        self.configuration = configuration
        self.body, self.hub, self.Nx, self.Ny, self.J = configuration.body, configuration.hub, Nx, Ny, Nx * Ny
        self.structure = structure
        self.variant = Variant(structure, self.effects, motion)
        self.motion = motion
        meta = variant_metadata(structure, self.effects)
        # the tensors the variant reads, as derive.codegen.tensors_used wrote them into its metadata
        self.tensors = tuple(meta["tensors"])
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
        values = configuration.values(extended, self.order)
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
        self.exact_grid = None
        self._exact_work_size = 0
        if "exact" in meta:
            self._bind_exact(s, values)
        self._fn = {name: getattr(self.lib, f"{self.variant.prefix}_{name}")
                    for name in ("kinetic_energy", "strain_energy", "hub_momentum", "work_size")}
        if motion == "free":
            self._fn["mass_forces"] = getattr(self.lib, f"{self.variant.prefix}_free_mass_forces")
        else:
            self._fn["mass_forces"] = getattr(self.lib, f"{self.variant.prefix}_prescribed_mass_forces")
            self._fn["hub_torque"] = getattr(self.lib, f"{self.variant.prefix}_hub_torque")
        self._work_size = max(1, int(self._fn["work_size"](s)))
        self._scratch_lock = threading.Lock()
        # thread id -> (struct, its scratch arrays), kept while the model lives: a struct
        # handed to a C context stays valid after its thread ends (a new thread that gets
        # the same id takes it over); _local finds the calling thread's without a lock
        self._scratch = {threading.get_ident(): self._with_scratch(s)}
        self._local = threading.local()
        self._local.struct = s
        self.n = self.J + 1 if motion == "free" else self.J
        self._C = None
        if solver not in (None, "block", "cholesky"):
            raise ValueError(f"solver must be 'block' or 'cholesky', not {solver!r}")
        self.solver = "cholesky"
        if solver != "cholesky":
            self._factor_constant_mass(meta.get("constant_mass", {}))

    def _bind_exact(self, s, values: dict) -> None:
        """The exact order's grid, tables and scratch (:mod:`runtime.native.exact`)."""
        g = _exact.grid(self.Nx, self.Ny, self.structure)
        self.exact_grid = g
        s.xe, s.xn, s.xg, s.xh = g.xe, g.xn, g.xg, g.xh
        tables = _exact.tables(self.Nx, self.Ny, values, g, self.structure)
        tab = self.ffi.new("const double *[]", len(tables))
        for k, arr in enumerate(tables):
            tab[k] = self._ptr(arr)
        self._keep.append(tab)
        s.xtab = tab
        self._exact_work_size = max(1, int(getattr(self.lib, f"{self.variant.prefix}_exact_work_size")(s)))
        self._tip_nodes = _exact.tip_nodes(self.Nx, self.Ny, values, g)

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
        s = self.struct
        s.mass_L = self._ptr(self._mass_L)
        if self.motion == "free" and constant.get("M0n"):
            self._mass_x = np.ascontiguousarray(np.linalg.solve(block, M[1:, 0]))
            s.mass_x = self._ptr(self._mass_x)
            s.mass_sxs = float(M[0, 1:] @ self._mass_x)

    # -- scratch memory per thread ------------------------------------------
    @property
    def struct(self):
        """The C model struct (``<structure>_model *``) of the calling thread: the
        model's values and shared coefficient arrays, with scratch memory of its own."""
        try:
            return self._local.struct
        except AttributeError:
            return self._thread_struct()

    def _thread_struct(self):
        """The struct of a thread that has none yet: a copy of the model's first
        struct with fresh scratch (or the one a finished thread of the same id left)."""
        ident = threading.get_ident()
        with self._scratch_lock:
            if ident not in self._scratch:
                first = next(iter(self._scratch.values()))[0]
                self._scratch[ident] = self._with_scratch(self.ffi.new(f"{self.structure}_model *", first[0]))
            s = self._scratch[ident][0]
        self._local.struct = s
        return s

    def _with_scratch(self, s) -> tuple:
        """``(s, buffers)`` with ``s.work`` (and ``s.xwork``) pointing at new zeroed buffers."""
        work = np.zeros(self._work_size)
        s.work = self.ffi.cast("double *", work.ctypes.data)
        buffers = [work]
        if self._exact_work_size:
            xwork = np.zeros(self._exact_work_size)
            s.xwork = self.ffi.cast("double *", xwork.ctypes.data)
            buffers.append(xwork)
        return s, buffers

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
        # the array's own memory (C-contiguous: _vec or np.empty), as ``x.ctypes.data`` would
        # give it, without building a ctypes object: a fifth of the time per call, which the
        # observables pay three times per output sample
        return self.ffi.from_buffer("double[]", x)

    # -- public API -------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """Generalized mass matrix [SI]: (J+1, J+1) hub first (free), or the
        (J, J) modal block (prescribed).

        Parameters
        ----------
        q : ndarray, shape (J,)
            Generalized coordinates [m] (``J = Nx Ny``).

        Returns
        -------
        ndarray, shape (J+1, J+1) or (J, J)
            ``M(q)``, symmetric: hub entry [kg m^2], hub-mode coupling [kg m],
            modal block [kg].
        """
        return self.mass_and_forces(q, np.zeros(self.J), 0.0, 0.0)[0]

    def generalized_forces(self, q, qd, Omega: float, drive: float = 0.0) -> np.ndarray:
        """Free hub: ``Q`` (J+1) with ``drive = tau`` [N m].  Prescribed:
        ``Q2 - M21 Omegadot`` (J) with ``drive = Omegadot`` [rad/s^2].

        Parameters
        ----------
        q : ndarray, shape (J,)
            Generalized coordinates [m] (``J = Nx Ny``).
        qd : ndarray, shape (J,)
            Their rates [m/s].
        Omega : float
            Hub spin [rad/s].
        drive : float
            The hub torque ``tau`` [N m] (free) or the spin acceleration
            ``Omegadot`` [rad/s^2] (prescribed).

        Returns
        -------
        ndarray, shape (J+1,) or (J,)
            Right-hand side of ``M vdot = Q``: hub row [N m] first (free), modal
            rows [N].
        """
        return self.mass_and_forces(q, qd, Omega, drive)[1]

    def mass_and_forces(self, q, qd, Omega: float, drive: float):
        q, qd = self._vec(q), self._vec(qd)
        M = np.empty((self.n, self.n))
        Q = np.empty(self.n)
        self._fn["mass_forces"](self.struct, self._dp(q), self._dp(qd), float(Omega), float(drive),
                                self._dp(M), self._dp(Q))
        return M, Q

    def hub_torque(self, q, qd, qdd, Omega: float, Omegadot: float) -> float:
        """Drive torque [N m] a prescribed ``Omega(t)`` needs (prescribed variant).

        Parameters
        ----------
        q : ndarray, shape (J,)
            Generalized coordinates [m] (``J = Nx Ny``).
        qd : ndarray, shape (J,)
            Their rates [m/s].
        qdd : ndarray, shape (J,)
            Their accelerations [m/s^2].
        Omega : float
            Hub spin [rad/s].
        Omegadot : float
            Hub spin acceleration [rad/s^2].

        Returns
        -------
        float
            The hub torque ``tau`` [N m].
        """
        if self.motion != "prescribed":
            raise AttributeError("hub_torque belongs to the prescribed-motion variant")
        q, qd, qdd = self._vec(q), self._vec(qd), self._vec(qdd)
        return self._fn["hub_torque"](self.struct, self._dp(q), self._dp(qd), self._dp(qdd),
                                      float(Omega), float(Omegadot))

    def kinetic_energy(self, q, qd, Omega: float) -> float:
        """Kinetic energy T [J] of hub and body.

        Parameters
        ----------
        q : ndarray, shape (J,)
            Generalized coordinates [m] (``J = Nx Ny``).
        qd : ndarray, shape (J,)
            Their rates [m/s].
        Omega : float
            Hub spin [rad/s].

        Returns
        -------
        float
            ``T`` [J].
        """
        q, qd = self._vec(q), self._vec(qd)
        return self._fn["kinetic_energy"](self.struct, self._dp(q), self._dp(qd), float(Omega))

    def strain_energy(self, q) -> float:
        """Bending strain energy U [J].

        Parameters
        ----------
        q : ndarray, shape (J,)
            Generalized coordinates [m] (``J = Nx Ny``).

        Returns
        -------
        float
            ``U`` [J].
        """
        q = self._vec(q)
        return self._fn["strain_energy"](self.struct, self._dp(q))

    def hub_momentum(self, q, qd, Omega: float) -> float:
        """Hub angular momentum ``dT/dOmega`` [kg m^2/s].

        Parameters
        ----------
        q : ndarray, shape (J,)
            Generalized coordinates [m] (``J = Nx Ny``).
        qd : ndarray, shape (J,)
            Their rates [m/s].
        Omega : float
            Hub spin [rad/s].

        Returns
        -------
        float
            ``H = dT/dOmega`` [kg m^2/s].
        """
        q, qd = self._vec(q), self._vec(qd)
        return self._fn["hub_momentum"](self.struct, self._dp(q), self._dp(qd), float(Omega))

    def tip_shape(self) -> np.ndarray:
        """``psi_j`` at the tip midpoint (J,): the tip deflection to first order is ``tip_shape @ q`` [m]."""
        return tip_shape(self.Nx, self.Ny)

    def tip_deflection(self, q) -> np.ndarray:
        """The deflection of the tip midpoint [m] at the states ``q`` ((n, J) or (J,)):
        ``w(a, b/2) = psi(a, b/2) . q`` for the polynomial orders, the exact
        ``Z(a, b/2) = int_0^a sin(phi)`` for the exact order.

        Parameters
        ----------
        q : ndarray, shape (n, J) or (J,)
            Generalized coordinates [m] of ``n`` states (or of one).

        Returns
        -------
        ndarray, shape (n,), or float
            Tip-midpoint deflection [m] of each state (a float for one state).
        """
        q = np.asarray(q, dtype=float)
        if self.exact_grid is None:
            return q @ self.tip_shape()
        chi, w = self._tip_nodes
        return np.sin(q @ chi) @ w

    def kernel_info(self) -> dict:
        """Which compiled kernel this model runs: variant, effects, motion, module, flags."""
        return {"variant": self.variant.prefix, "variant_id": self.variant.id, "motion": self.motion,
                "effects": list(self.effects), "module": self.module.__name__,
                "cflags": list(_build.CFLAGS)}

    # -- structural damping (extended structures) -------------------------
    def damping_matrix(self) -> np.ndarray:
        """``C`` (J x J) of the Rayleigh dissipation ``R = 1/2 qd^T C qd``: the generalized
        damping forces are ``-C qd`` (zero without damping effects)."""
        if self._C is None:
            self._C = damping_matrix(self.structure, self.effects, self.values, self.Nx, self.Ny)
        return self._C

    def dissipation(self, qd) -> float:
        """Rayleigh dissipation function ``R(qd)`` [W / 2]: the power lost is ``2 R``.

        Parameters
        ----------
        qd : ndarray, shape (J,)
            Rates of the generalized coordinates [m/s] (``J = Nx Ny``).

        Returns
        -------
        float
            ``R = 1/2 qd^T C qd`` [W], half the power lost (zero without
            damping effects).
        """
        qd = self._vec(qd)
        return 0.5 * float(qd @ self.damping_matrix() @ qd)


def build_model(configuration: Configuration, Nx: int, Ny: int, order: str = "hoc", motion: str = "free",
                effects=None, extended: bool | None = None, scheme: str | None = None,
                solver: str | None = None, specialize: bool | None = None) -> Model:
    """The compiled kernels of a model order (or an explicit effect set) for one configuration.

    Parameters
    ----------
    configuration : Configuration
        The body (a :class:`Plate`, or a :class:`Beam` with ``Ny = 1``) on its hub,
        with its tip body and damping; with an extension part the extended
        structure and, by default, the order's effects of the families asked
        for, without those that vanish (:meth:`Configuration.resolve`).
    Nx, Ny : int
        Assumed modes along x and y (``J = Nx Ny``).
    order : {"zero", "foac", "hoc"}
        Model order, when ``effects`` is not given.
    motion : {"free", "prescribed"}
        ``free``: the hub has an equation of motion (torque-driven or free);
        ``prescribed``: ``Omega(t)`` is given, no hub equation.
    effects : sequence of str, optional
        An explicit effect set (``derive.effects.EFFECTS`` names).
    extended : bool, optional
        Force the extended structure (True) or the paper's (False).
    scheme : {"legendre", "quadrature"}, optional
        Force a contraction scheme (:mod:`runtime.native.schemes`); default: the
        one with fewer operations.
    solver : {"block", "cholesky"}, optional
        ``cholesky`` factors the whole mass matrix at every right-hand side even
        where its modal block is constant (default ``block``: factored once).
    specialize : bool, optional
        Compile the quadrature scheme for this mode count (default: yes, unless
        ``ROTPLATE_SPECIALIZE=0``); the size-generic module serves every count.

    Returns
    -------
    Model
        The bound kernels (``mass_matrix``, ``generalized_forces``, energies, ...).

    Raises
    ------
    SceneError
        ``Nx`` or ``Ny`` outside what a scene's [modes] section accepts
        (integers in 1..MAX_MODES; ``Ny = 1`` for a beam).
    """
    if not isinstance(configuration, Configuration):
        raise TypeError(f"expected a runtime.Configuration, got {type(configuration).__name__}")
    Nx, Ny = check_modes(configuration.body, Nx, Ny, "runtime.build_model")
    if effects is None:
        effects = configuration.resolve(order, extended=extended).effects
    return Model(configuration, Nx, Ny, tuple(effects), motion, extended=extended,
                 scheme=scheme, solver=solver, specialize=specialize)


def _known_effects(effects) -> tuple[str, ...]:
    """``effects`` as a tuple, every name one of ``derive.effects.EFFECTS`` (else a ValueError)."""
    if isinstance(effects, str):
        raise TypeError("effects must be a sequence of effect names, not one string")
    names = tuple(effects)
    for name in names:
        if name not in EFFECTS:
            import difflib  # only to suggest a name for a misspelt one
            close = difflib.get_close_matches(str(name), list(EFFECTS), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; known effects: {', '.join(EFFECTS)}"
            raise ValueError(f"{name!r} is not a known effect{hint}")
    return names
