"""Linearized equations about the undeformed state at constant spin (docs/physics.md section 3).

For constant ``Omega`` the modal equations linearized about ``q = qd = 0``
are ``M qdd + (K0 + Omega^2 K2) q = 0``.  The matrices are assembled from the
derived records (``generated/<s>_equations.json``) and the same coefficient
arrays the time-domain kernels use: the mass block ``Mmn`` terms without
state vectors give ``M``; the ``Rm`` terms linear in ``q`` give the stiffness,
split by their power of ``Omega``.  Gyroscopic terms (linear in ``qd``) are
absent for this plate: the deflection is in the plane of rotation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from derive.effects import effects_of_order

from . import build as _build
from .coefs import spin_polynomial
from .model import coefficient_arrays
from .scene import Hub, Plate


@dataclass(frozen=True)
class LinearModel:
    """``M qdd + (K0 + Omega^2 K2) q = 0`` (SI units, J x J, symmetric)."""

    M: np.ndarray
    K0: np.ndarray
    K2: np.ndarray

    def stiffness(self, Omega: float) -> np.ndarray:
        return self.K0 + Omega**2 * self.K2


def _matrix(rec: dict, arrays: dict) -> np.ndarray:
    A = arrays[rec["tensor"]]
    return A if tuple(rec["slots"]) in (("m", "n"), ("m", "q")) else A.T


def linear_model(body, hub: Hub, Nx: int, Ny: int, order: str = "foac") -> LinearModel:
    """Linearized free-vibration matrices of a model order for a plate or beam."""
    structure = body.structure
    data = _build.equations(structure)
    effects = set(effects_of_order(order))
    values = dict(body.kernel_parameters(), R=hub.R, J_oh=hub.J_oh)
    linear = lambda r: r["effect"] in effects and r["tensor"] is not None and \
        sorted(r["slots"]) in (["m", "n"], ["m", "q"])  # noqa: E731
    mass = [r for r in data["records"]["Mmn"] if linear(r)]
    stiff = [r for r in data["records"]["Rm"] if linear(r)]
    tensors = tuple(sorted({r["tensor"] for r in mass + stiff}))
    arrays = coefficient_arrays(structure, tensors, Nx, Ny)
    J = Nx * Ny
    M, K0, K2 = np.zeros((J, J)), np.zeros((J, J)), np.zeros((J, J))
    for r in mass:
        M += spin_polynomial(r["coef"], values).get(0, 0.0) * _matrix(r, arrays)
    for r in stiff:
        poly = spin_polynomial(r["coef"], values)
        if 1 in poly:
            raise AssertionError(f"stiffness term odd in Omega: {r}")
        K0 += poly.get(0, 0.0) * _matrix(r, arrays)
        K2 += poly.get(2, 0.0) * _matrix(r, arrays)
    sym = lambda A: (A + A.T) / 2  # noqa: E731  (exact up to rounding)
    return LinearModel(sym(M), sym(K0), sym(K2))


def dimensionless_model(Nx: int, Ny: int, sigma: float, delta: float, mu: float,
                        order: str = "foac") -> LinearModel:
    """``(KBbar + gamma^2 (Cbar - Mbar)) theta = omega^2 Mbar theta`` of docs/physics.md section 3:
    returns ``M = Mbar``, ``K0 = KBbar``, ``K2 = Cbar - Mbar`` (with ``K(gamma) =
    K0 + gamma^2 K2``).  Obtained from the dimensional model with ``a = 1``,
    ``b = 1/sigma``, ``R = delta`` and ``rho h = D = 1``, so that ``T* = 1``
    and the factor ``rho h a b = D b / a^3 = 1/sigma`` is divided out."""
    plate = Plate(a=1.0, b=1.0 / sigma, h=1.0, rho=1.0, E=12.0 * (1 - mu**2), mu=mu)
    lm = linear_model(plate, Hub(R=delta, J_oh=0.0), Nx, Ny, order)
    s = sigma
    return LinearModel(lm.M * s, lm.K0 * s, lm.K2 * s)
