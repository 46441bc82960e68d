"""The free-vibration pencil of the extended plate: setting angle, tip body, damping.

Same construction as :class:`runtime.vibration.pencil.ModalProblem` (docs/modal.md): the
linear records of the derived equations (here ``generated/plate_ext_equations.json``,
the effects of the scene), every coefficient array in its exact separable form,
congruence-transformed in rationals by the exact factorization of the plate's
own mass ``Mbar = Mx (x) My`` and rounded once.  What the extensions add:

* ``Omega^2`` terms of the setting angle (spin softening ``cos^2 beta``, the
  in-width stiffening ``sin^2 beta``) are ordinary stiffness terms of the pencil
  ``(A0 + gamma^2 A2) y = omega^2 y``;
* the tip body adds a low-rank mass ``E`` (the tip's ``psi psi`` at the point,
  and its slopes' for the rotary inertia): in the plate's M-orthonormal
  coordinates the mass is ``I + E``, whose eigenvalues are >= 1 (a
  well-conditioned Cholesky ``L L^T`` in floats), and the standard matrices are
  ``L^-1 A L^-T`` (``theta = T L^-T y``);
* damping gives ``Cd`` (same transformation): the damped free vibration is the
  quadratic eigenproblem ``(lam^2 I + lam Cd + A(gamma)) y = 0``, solved by
  :func:`damping_ratios` for the damping ratio and damped frequency of each
  undamped mode.

The reflection symmetry about the centre line survives (the tip is on it;
damping is proportional to the plate's own mass and stiffness), so symmetric
and antisymmetric modes are still solved separately.

The pencil is dimensionless as in docs/physics.md section 3 (``T* = sqrt(rho h a^4 / D)``):
the tip's mass and moment enter as ``m_t / (rho h a b)`` and ``I_t / (rho h a^3 b)``,
the damping as ``c_M T*`` and ``c_K / T*``.
"""
from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..model.configuration import Configuration, extension_defaults
from ..model.equations import equations
from .pencil import (StandardPencil, _as_fraction, _congruence, _dimensionless_values,
                     _exact_spin_polynomial, _factor_matrices, _mass_orthonormalizers,
                     _scaled_float, _add_stiffness_terms, _plate_mass)

__all__ = ["ExtendedModalProblem", "extended_problem", "damping_ratios", "DampedModes"]

STRUCTURE = "plate_ext"


def _selected(data: dict, effects: set):
    recs = data["records"]
    linear = lambda r, kinds: r["effect"] in effects and r["tensor"] is not None and \
        sorted(r["slots"]) in kinds  # noqa: E731
    mass = [r for r in recs["Mmn"] if linear(r, (["m", "n"],))]
    stiff = [r for r in recs["Rm"] if linear(r, (["m", "q"],))]
    damp = [r for r in recs["Rm"] if linear(r, (["m", "qd"],))]
    return mass, stiff, damp


class ExtendedModalProblem(StandardPencil):
    """:class:`runtime.vibration.pencil.ModalProblem` of the extended plate (module doc).

    Nx, Ny, sigma, delta, mu as there; ``effects`` of the scene (foac level);
    ``extension``: the dimensionless extension parameters (exact Fractions, from
    :meth:`runtime.model.configuration.Configuration.dimensionless_values`: e.g.
    the tip's ``m_t / (rho h a b)``, ``c_M T*``, ``cos beta``); ``setting_angle``
    [deg] is recorded for the summaries.
    Attributes as ModalProblem plus ``Cd`` (J x J, damping in the standard
    coordinates, or None) and ``E`` (the tip's extra mass in the plate's
    M-orthonormal coordinates, or None)."""

    def __init__(self, Nx: int, Ny: int, sigma=1.0, delta=0.0, mu=0.3, effects=(), extension=None,
                 setting_angle=0.0, order: str = "foac"):
        self.Nx, self.Ny, self.J = int(Nx), int(Ny), int(Nx) * int(Ny)
        self.sigma, self.delta, self.mu, self.order = float(sigma), float(delta), float(mu), order
        self.setting_angle = float(setting_angle)
        self.effects = tuple(effects)
        s = _as_fraction(sigma)
        values = _dimensionless_values(s, _as_fraction(delta), _as_fraction(mu))
        values.update(extension_defaults_exact())
        values.update(extension or {})
        data = equations(STRUCTURE)
        mass, stiff, damp = _selected(data, set(self.effects))
        terms = {"M": [], "Mx": [], 0: [], 2: [], "C": []}
        for dest, recs in (("M", mass), ("K", stiff), ("C", damp)):
            for r in recs:
                poly = _exact_spin_polynomial(r["coef"], values)
                transpose = tuple(r["slots"]) not in (("m", "n"), ("m", "q"), ("m", "qd"))
                ax, ay = _factor_matrices(data["tensors"][r["tensor"]], self.Nx, self.Ny, transpose)
                if dest in ("M", "C"):
                    if set(poly) - {0}:
                        raise AssertionError(f"spin-dependent {dest} term: {r}")
                    if dest == "M":
                        key = "M" if r["tensor"] == "psi_psi" else "Mx"
                    else:
                        key = "C"
                    terms[key].append((poly.get(0, Fraction(0)) * s, ax, ay))
                    continue
                _add_stiffness_terms(terms, poly, s, ax, ay, r)
        Mx, My = _plate_mass(terms)
        self.terms0, self.terms2, self.mass = terms[0], terms[2], (Mx, My)
        Uxi, dx, Uyi, dy, self.Tx, self.Ty = _mass_orthonormalizers(Mx, My)

        def assemble(tlist):
            out = np.zeros((self.J, self.J))
            for c, ax, ay in tlist:
                out += float(c) * np.kron(_scaled_float(_congruence(Uxi, ax), dx),
                                          _scaled_float(_congruence(Uyi, ay), dy))
            return (out + out.T) / 2

        A0, A2 = assemble(self.terms0), assemble(self.terms2)
        Cd = assemble(terms["C"]) if terms["C"] else None
        self.E = assemble(terms["Mx"]) if terms["Mx"] else None
        self._Linv = None
        if self.E is not None:
            L = np.linalg.cholesky(np.eye(self.J) + self.E)
            Li = np.linalg.inv(L)
            self._Linv = Li
            A0, A2 = (Li @ A @ Li.T for A in (A0, A2))
            A0, A2 = (A0 + A0.T) / 2, (A2 + A2.T) / 2
            if Cd is not None:
                Cd = Li @ Cd @ Li.T
                Cd = (Cd + Cd.T) / 2
        self.Cd = Cd
        parity = np.array([1 if j % self.Ny % 2 == 0 else -1 for j in range(self.J)])
        super().__init__(A0, A2, parity)

    @property
    def T(self) -> np.ndarray:
        """``theta = T y``: standard coordinates to basis coefficients."""
        T = np.kron(self.Tx, self.Ty)
        return T if self._Linv is None else T @ self._Linv.T

    def theta(self, Y: np.ndarray) -> np.ndarray:
        """Basis coefficients ``theta = T y`` of shapes ``Y`` (..., J, k), normalized to
        unit modal mass (plate and tip)."""
        Y = np.asarray(Y, dtype=float)
        vec = Y.ndim == 1
        if vec:
            Y = Y[:, None]
        if self._Linv is not None:
            Y = np.einsum("ji,...jk->...ik", self._Linv, Y)      # L^-T Y
        Yr = Y.reshape(Y.shape[:-2] + (self.Nx, self.Ny, Y.shape[-1]))
        out = np.einsum("ra,sb,...abk->...rsk", self.Tx, self.Ty, Yr).reshape(Y.shape)
        return out[:, 0] if vec else out

    def __repr__(self) -> str:
        return (f"ExtendedModalProblem(Nx={self.Nx}, Ny={self.Ny}, sigma={self.sigma}, delta={self.delta}, "
                f"mu={self.mu}, setting_angle={self.setting_angle})")


def extended_problem(config: Configuration, Nx: int, Ny: int, sigma: float, delta: float, mu: float,
                     effects) -> ExtendedModalProblem:
    """The pencil of an extended configuration (:attr:`Configuration.is_extended`):
    its body is a plate (dimensional, or the unit plate of a dimensionless scene)."""
    return ExtendedModalProblem(Nx, Ny, sigma, delta, mu, effects=effects, extension=config.dimensionless_values(),
                                setting_angle=config.hub.setting_angle)


def extension_defaults_exact() -> dict:
    """Every extension parameter at the value that asks for nothing, as Fractions."""
    return {k: Fraction(v) for k, v in extension_defaults().items()}


@dataclass(frozen=True)
class DampedModes:
    """Damped free vibration of each undamped mode at each spin: ``zeta`` (G, n)
    damping ratio ``-Re(lam) / |lam|`` (>= 1: overdamped, from its real pair),
    ``omega_d`` (G, n) damped frequency ``Im(lam)``, ``omega_n`` (G, n) ``|lam|``
    (dimensionless like omega), ``mac`` (G, n) how well the damped mode's shape
    matches the undamped one (1 = same shape)."""

    zeta: np.ndarray
    omega_d: np.ndarray
    omega_n: np.ndarray
    mac: np.ndarray


def damping_ratios(problem: StandardPencil, Cd: np.ndarray, gammas, Y: np.ndarray) -> DampedModes:
    """Quadratic eigenproblem ``(lam^2 I + lam Cd + A(gamma)) y = 0`` at each spin,
    each of the undamped modes ``Y`` (G, J, n) (orthonormal coordinates) matched
    to the damped eigenvector whose displacement part is closest to it (MAC)."""
    g = np.atleast_1d(np.asarray(gammas, dtype=float))
    G, J, n = Y.shape
    zeta, wd, wn, mac = (np.full((G, n), np.nan) for _ in range(4))
    Z, I = np.zeros((J, J)), np.eye(J)
    for k, gk in enumerate(g):
        A = problem.matrix(gk)
        lam, V = np.linalg.eig(np.block([[Z, I], [-A, -Cd]]))
        X = V[:J]
        X = X / np.linalg.norm(X, axis=0)
        fit = np.abs(Y[k].T @ X) ** 2                       # (n, 2J) MAC with unit vectors
        for i in range(n):
            order = np.argsort(-fit[i])
            j = order[0]
            mac[k, i] = fit[i, j]
            if abs(lam[j].imag) > 1e-12 * abs(lam[j]):
                wn[k, i] = abs(lam[j])
                wd[k, i] = abs(lam[j].imag)
                zeta[k, i] = -lam[j].real / abs(lam[j])
            else:                                            # overdamped: a real pair
                pair = [m for m in order[1:] if abs(lam[m].imag) <= 1e-12 * abs(lam[m])][:1]
                if pair:
                    l1, l2 = lam[j].real, lam[pair[0]].real
                    wn[k, i] = np.sqrt(l1 * l2)
                    wd[k, i] = 0.0
                    zeta[k, i] = -(l1 + l2) / (2 * wn[k, i])
    return DampedModes(zeta, wd, wn, mac)
