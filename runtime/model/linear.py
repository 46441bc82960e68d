"""Linearized equations about the undeformed state at constant spin (docs/physics.md section 3).

For constant ``Omega`` the modal equations linearized about ``q = qd = 0``
are ``M qdd + (K0 + Omega^2 K2) q = 0``.  The matrices are assembled from the
derived records (``generated/<s>_equations.json``) and the same coefficient
arrays the time-domain kernels use: the mass block ``Mmn`` terms without
state vectors give ``M``; the ``Rm`` terms linear in ``q`` give the stiffness,
split by their power of ``Omega``.  Gyroscopic terms (linear in ``qd``) are
absent: the deflection ``w`` is the only elastic field (the in-plane motion
is the foreshortening it drags along), and the one Coriolis term of second
order, ``2 Omega sin(beta) ((R+x) v_c_t - y u_c_t)`` of a set plate, is a time
derivative at constant spin.

With the extensions (``runtime.model.configuration``): the tip body adds to ``M`` and
``K2``; structural damping gives ``C`` (the ``Rm`` terms linear in ``qd``,
``M qdd + C qd + K q = 0``); a setting angle strictly between 0 and 90 degrees
gives the constant centrifugal twisting force ``Omega^2 F2`` (``M qdd + K q =
Omega^2 F2``), which moves the equilibrium but not the linear frequencies.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .coefficients import coefficient_arrays
from derive.effects import OWN_STRUCTURE

from .configuration import PRESTRESSES, Configuration
from .equations import equations, spin_polynomial
from .parts import Hub, unit_plate


@dataclass(frozen=True)
class LinearModel:
    """``M qdd + C qd + (K0 + Omega^2 K2) q = Omega^2 F2`` (SI units, J x J, symmetric;
    ``C`` and ``F2`` are None without damping or centrifugal twist)."""

    M: np.ndarray
    K0: np.ndarray
    K2: np.ndarray
    C: np.ndarray | None = None
    F2: np.ndarray | None = None

    def stiffness(self, Omega: float) -> np.ndarray:
        """``K(Omega) = K0 + Omega^2 K2`` (J x J) at a constant spin [rad/s].

        Parameters
        ----------
        Omega : float
            Hub spin [rad/s].

        Returns
        -------
        ndarray, shape (J, J)
            The stiffness [N/m], symmetric (``J = Nx Ny``).
        """
        return self.K0 + Omega**2 * self.K2

    def eigenvalues(self, Omega: float) -> np.ndarray:
        """``nu^2`` (J,) ascending, of ``K(Omega) theta = nu^2 M theta`` [rad^2/s^2];
        negative where the spin has made the model unstable (no damping).

        Reduced with the Cholesky factor of ``M`` (``L^-1 K L^-T``, as LAPACK's
        ``sygv`` does) in NumPy alone: a run that only needs its highest
        frequency does not import SciPy's linear algebra.

        Parameters
        ----------
        Omega : float
            Hub spin [rad/s].

        Returns
        -------
        ndarray, shape (J,)
            ``nu^2`` [rad^2/s^2], ascending.
        """
        L = np.linalg.cholesky(self.M)
        A = np.linalg.solve(L, np.linalg.solve(L, self.stiffness(Omega)).T)
        return np.linalg.eigvalsh(0.5 * (A + A.T))

    def frequencies(self, Omega: float) -> np.ndarray:
        """Undamped natural frequencies ``nu`` (J,) [rad/s] at a constant spin,
        ascending; ``-sqrt(-nu^2)`` where ``nu^2 < 0`` (divergence).

        Parameters
        ----------
        Omega : float
            Hub spin [rad/s].

        Returns
        -------
        ndarray, shape (J,)
            ``nu`` [rad/s], ascending.
        """
        ev = self.eigenvalues(Omega)
        return np.sign(ev) * np.sqrt(np.abs(ev))


def _matrix(rec: dict, arrays: dict) -> np.ndarray:
    A = arrays[rec["tensor"]]
    return A if tuple(rec["slots"]) in (("m", "n"), ("m", "q"), ("m", "qd")) else A.T


def linear_model(configuration: Configuration, Nx: int, Ny: int, order: str = "foac", effects=None,
                 extended: bool | None = None, prestress: str = "fibre") -> LinearModel:
    """Linearized free-vibration matrices of a model order (or an effect set).

    Parameters
    ----------
    configuration : Configuration
        Body, hub, tip body and damping (SI units).
    Nx, Ny : int
        Assumed modes (``J = Nx Ny``).
    order : {"zero", "foac", "hoc", "exact"}
        Model order (linearized about ``q = 0``, ``foac``, ``hoc`` and ``exact`` agree:
        the exact order is linearized through the ``foac`` records).
    effects : sequence of str, optional
        An explicit effect set instead of the order's.
    extended : bool, optional
        Force the extended structure.
    prestress : {"fibre", "plane_stress"}
        The centrifugal prestress of the geometric stiffness: the paper's
        fibre-wise field, or the consistent plane-stress field of the clamped
        plate (:mod:`runtime.model.prestress`; the paper's plate only).

    Returns
    -------
    LinearModel
        ``M``, ``K0``, ``K2`` (J x J) [kg, N/m, kg], ``C`` with damping, ``F2`` with a
        centrifugal twist.
    """
    if prestress not in PRESTRESSES:
        raise ValueError(f"prestress must be one of {PRESTRESSES}, not {prestress!r}")
    if order in OWN_STRUCTURE:                   # the exact order agrees with foac to second order
        order = "foac"
    res = configuration.resolve(order, effects=effects, extended=extended)
    structure, values = res.structure, res.values
    consistent = prestress == "plane_stress"
    if consistent and structure != "plate":
        raise ValueError("the plane-stress prestress is derived for the paper's plate only (no beam, "
                         f"setting angle, tip body or damping); this configuration is {structure}")
    data = equations(structure)
    effects = set(res.effects)
    linear = lambda r: r["effect"] in effects and r["tensor"] is not None and \
        sorted(r["slots"]) in (["m", "n"], ["m", "q"])  # noqa: E731
    mass = [r for r in data["records"]["Mmn"] if linear(r)]
    stiff = [r for r in data["records"]["Rm"] if linear(r)
             and not (consistent and r["effect"] == "centrifugal_stiffening")]
    damp = [r for r in data["records"]["Rm"] if r["effect"] in effects and r["tensor"] is not None
            and sorted(r["slots"]) == ["m", "qd"]]
    force = [r for r in data["records"]["Rm"] if r["effect"] in effects and r["tensor"] is not None
             and r["slots"] == ["m"]]
    if any(data["effects"][r["effect"]].get("energy") != "R" for r in damp):
        raise AssertionError("a linear term in qd that is not damping (gyroscopic) in the linear model")
    tensors = tuple(sorted({r["tensor"] for r in mass + stiff + damp + force}))
    arrays = coefficient_arrays(structure, tensors, Nx, Ny)
    J = Nx * Ny
    M, K0, K2 = np.zeros((J, J)), np.zeros((J, J)), np.zeros((J, J))
    C = np.zeros((J, J)) if damp else None
    F2 = np.zeros(J) if force else None
    for r in damp:
        C += spin_polynomial(r["coef"], values).get(0, 0.0) * _matrix(r, arrays)
    for r in force:
        poly = spin_polynomial(r["coef"], values)
        if set(poly) - {2}:
            raise AssertionError(f"a constant force that is not centrifugal: {r}")
        F2 -= poly.get(2, 0.0) * arrays[r["tensor"]]
    for r in mass:
        M += spin_polynomial(r["coef"], values).get(0, 0.0) * _matrix(r, arrays)
    for r in stiff:
        poly = spin_polynomial(r["coef"], values)
        if 1 in poly:
            raise AssertionError(f"stiffness term odd in Omega: {r}")
        K0 += poly.get(0, 0.0) * _matrix(r, arrays)
        K2 += poly.get(2, 0.0) * _matrix(r, arrays)
    if consistent:
        from .prestress import geometric_stiffness_si
        pl, hub = configuration.body, configuration.hub
        K2 += geometric_stiffness_si(pl.a, pl.b, pl.h, pl.rho, pl.E, pl.mu, hub.R, Nx, Ny)
    sym = lambda A: (A + A.T) / 2  # noqa: E731  (exact up to rounding)
    return LinearModel(sym(M), sym(K0), sym(K2), None if C is None else sym(C), F2)


def dimensionless_model(Nx: int, Ny: int, sigma: float, delta: float, mu: float,
                        order: str = "foac") -> LinearModel:
    """``(KBbar + gamma^2 (Cbar - Mbar)) theta = omega^2 Mbar theta`` of docs/physics.md section 3:
    returns ``M = Mbar``, ``K0 = KBbar``, ``K2 = Cbar - Mbar`` (with ``K(gamma) =
    K0 + gamma^2 K2``).  Obtained from the dimensional model with ``a = 1``,
    ``b = 1/sigma``, ``R = delta`` and ``rho h = D = 1``, so that ``T* = 1``
    and the factor ``rho h a b = D b / a^3 = 1/sigma`` is divided out."""
    lm = linear_model(Configuration(unit_plate(sigma, mu), Hub(R=delta, J_oh=0.0)), Nx, Ny, order)
    s = sigma
    return LinearModel(lm.M * s, lm.K0 * s, lm.K2 * s)
