"""Campbell diagram of a modal sweep: tracked frequency curves named by mode family,
engine-order lines and their crossings (docs/modal.md section 9).

Public API
----------
``campbell(result, n_max=None)``   -> :class:`CampbellData` of a :class:`~runtime.vibration.modal.ModalResult`
``sweep_campbell(sweep)``          -> :class:`CampbellData` of a sweep over ``modal.Omega`` (or None)
``mode_families(problem, Y)``      width index, chordwise rank and name of mode shapes
``family_name(width, rank)``       e.g. ``family_name(2, 1) == "1st twist"``

Families.  A shape ``w = sum_j theta_j X_r(xi) Y_s(zeta)`` is written in the
mass-orthonormal separable functions ``phi_r(xi) chi_s(zeta)`` (Gram-Schmidt
of the basis in its own order, ``theta = (Tx (x) Ty) z``): ``chi_1`` is uniform
across the width, ``chi_2`` linear, ``chi_3`` quadratic (shifted Legendre
polynomials).  ``sum_r z_rs^2`` is the share of the modal mass in width shape
``s`` (the shares add up to 1); the dominant ``s`` names the family:

    s = 1  chordwise bending     (no nodal line along the span)
    s = 2  twist                 (one: the centre line)
    s = 3  width bending         (two)
    s >= 4 width mode s          (s - 1)

and the rank within the family is one more than the number of nodal lines
across the span of the shape's part in that width shape,
``g(xi) = sum_r z_rs phi_r(xi)`` (zeros of ``g`` on ``0 < xi <= 1``).

Curves.  The MAC-tracked loci of the sweep on its refined grid, with
``DENSE_POINTS`` even spins added (each curve continued by MAC from the
refined point before), so that a curve is smooth however few spins the scene
lists.

Crossings.  Engine order ``n`` excites at ``n`` times the rotation frequency,
``nu = n Omega``, i.e. ``omega = n gamma`` in the dimensionless frequencies
(``f [Hz] = n rpm / 60``).  A crossing of a tracked curve with that line is
bracketed on that grid and solved by Brent's method on the curve itself: at
every trial spin the pencil is solved and the curve's eigenvalue picked by
MAC with its shape at the bracket's start, so the crossings do not depend on
the scene's spins.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, linear_sum_assignment

from derive import basis as B

__all__ = ["CampbellData", "Curve", "Crossing", "campbell", "sweep_campbell", "mode_families",
           "family_name", "WIDTH_FAMILIES", "MAX_ORDER", "TOP_MARGIN", "DENSE_POINTS"]

#: Family of the dominant width shape s (1-based); s >= 4 is "width mode s".
WIDTH_FAMILIES = {1: "chordwise bending", 2: "twist", 3: "width bending"}
#: Highest engine order drawn by default, whatever the speed range.
MAX_ORDER = 12
#: The frequency axis ends this factor above the highest curve.
TOP_MARGIN = 1.05
#: Evenly spaced spins added to the refined grid, so that a curve is drawn smooth
#: however few spins the scene lists.
DENSE_POINTS = 240
#: Points along 0 < xi <= 1 where the chordwise nodal lines are counted.
_NODE_GRID = 240


@dataclass(frozen=True, eq=False)
class Curve:
    """One MAC-tracked frequency curve.

    mode: 1-based number, its sorted position at the first spin; frequency
    (G,) [Hz, or dimensionless omega] at the spins of :attr:`CampbellData.speed`;
    families (G,): family name at each spin; width (G,): the dominant width
    index s there (1 chordwise bending, 2 twist, 3 width bending, ...)."""

    mode: int
    frequency: np.ndarray
    families: tuple[str, ...]
    width: np.ndarray

    @property
    def family(self) -> str:
        """The family at the first spin (the curve's name)."""
        return self.families[0]

    @property
    def label(self) -> str:
        """``"3: 2nd chordwise bending"``; a curve whose shape turns into another
        family (a mild veering) names both: ``"... -> 1st width bending"``."""
        end = self.families[-1]
        return f"{self.mode}: {self.family}" + (f" -> {end}" if end != self.family else "")


@dataclass(frozen=True)
class Crossing:
    """A tracked curve meets the engine-order line ``order`` P.

    speed [rpm, or gamma] and frequency [Hz, or omega] (``frequency = order *
    speed / 60``, or ``order * gamma``); gamma, omega: the same point
    dimensionless; mode: the curve's number; family: its family there."""

    order: int
    mode: int
    family: str
    speed: float
    frequency: float
    gamma: float
    omega: float


@dataclass(frozen=True, eq=False)
class CampbellData:
    """Everything a Campbell diagram shows, in its units.

    speed (G,): the spins of the refined sweep and ``DENSE_POINTS`` even ones [rpm,
    or gamma when the sweep is dimensionless]; on_grid (G,): True at the scene's
    own spins; curves: the MAC-tracked :class:`Curve` list; orders: the engine
    orders 1..n_max; lines: ``(order, speed (2,), frequency (2,))`` of each line
    inside the frame; crossings: :class:`Crossing` list by speed; frequency_top:
    top of the frequency axis; dimensional: speed in rpm and frequency in Hz; title."""

    speed: np.ndarray
    on_grid: np.ndarray
    curves: tuple[Curve, ...]
    orders: tuple[int, ...]
    lines: tuple[tuple[int, np.ndarray, np.ndarray], ...]
    crossings: tuple[Crossing, ...]
    frequency_top: float
    dimensional: bool
    title: str

    @property
    def families(self) -> tuple[str, ...]:
        """The family of each curve at the first spin."""
        return tuple(c.family for c in self.curves)

    @property
    def speed_label(self) -> str:
        return "speed [rpm]" if self.dimensional else "dimensionless spin gamma = Omega T*"

    @property
    def frequency_label(self) -> str:
        return "natural frequency [Hz]" if self.dimensional else "dimensionless frequency omega"


# ---------------------------------------------------------------------------
# Families


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def family_name(width: int, rank: int) -> str:
    """Name of a family member: dominant width shape ``width`` (1-based s), ``rank``
    (1-based, one more than its nodal lines across the span): ``"2nd chordwise bending"``."""
    return f"{_ordinal(int(rank))} {WIDTH_FAMILIES.get(int(width), f'width mode {int(width)}')}"


def _chordwise_functions(problem, xi: np.ndarray) -> np.ndarray:
    """``phi_r(xi)`` (len(xi), Nx): the mass-orthonormal chordwise functions ``X Tx``."""
    xs = B.ClampedChebyshevBasis().x_functions(problem.Nx)
    X = np.stack([B.evaluate(p, xi) for p in xs], axis=1)
    return X @ problem.Tx


def mode_families(problem, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Family of each shape.

    Parameters
    ----------
    problem : ModalProblem or ExtendedModalProblem
        The pencil the shapes belong to (``Nx``, ``Ny``, ``Tx``, ``Ty``, ``theta``).
    Y : ndarray (..., J, k)
        Shapes in the problem's coordinates (``problem.theta(Y)`` are basis coefficients).

    Returns
    -------
    width : ndarray of int (..., k)
        Dominant width shape s (1-based): the largest mass share ``sum_r z_rs^2``.
    rank : ndarray of int (..., k)
        One more than the nodal lines across the span of ``sum_r z_rs phi_r(xi)``.
    names : ndarray of str (..., k)
        :func:`family_name` of the two.
    """
    Nx, Ny = problem.Nx, problem.Ny
    theta = problem.theta(np.asarray(Y, dtype=float))
    Th = theta.reshape(theta.shape[:-2] + (Nx, Ny, theta.shape[-1]))
    Z = np.einsum("ra,sb,...abk->...rsk", np.linalg.inv(problem.Tx), np.linalg.inv(problem.Ty), Th)
    share = np.sum(Z * Z, axis=-3)                                  # (..., Ny, k)
    width = np.argmax(share, axis=-2)                               # 0-based s, (..., k)
    zs = np.take_along_axis(Z, width[..., None, None, :], axis=-2)[..., 0, :]     # (..., Nx, k)
    xi = np.linspace(1.0 / _NODE_GRID, 1.0, _NODE_GRID)
    g = np.einsum("xr,...rk->...kx", _chordwise_functions(problem, xi), zs)   # ~ xi^2 at the root
    rank = 1 + np.count_nonzero(g[..., 1:] * g[..., :-1] < 0.0, axis=-1)
    names = np.vectorize(family_name, otypes=[object])(width + 1, rank)
    return width + 1, rank, names


# ---------------------------------------------------------------------------
# The diagram


def campbell(result, n_max: int | None = None) -> CampbellData:
    """The Campbell diagram of a modal sweep.

    Parameters
    ----------
    result : ModalResult
        A sweep over at least two spins; dimensional (``Omega`` and ``T_star``)
        for rpm and Hz, else in gamma and omega.
    n_max : int, optional
        Highest engine order.  Default: the first order whose line leaves the
        frame through its top (every lower line ends on the right edge, a
        steeper one would only add crossings near zero speed), at most
        ``MAX_ORDER``.

    Returns
    -------
    CampbellData
        The MAC-tracked curves on the refined spin grid and ``DENSE_POINTS`` even
        spins (smooth however few spins the scene lists), named by family; the
        engine-order lines 1..n_max; their crossings with every curve inside
        the frame, polished to the root of ``omega_k(gamma) = n gamma``.
    """
    sw = result.refined
    if sw.gamma.size < 2 or sw.gamma[-1] <= 0.0:
        raise ValueError("a Campbell diagram needs a sweep over at least two spins above zero")
    dimensional = result.Omega is not None and result.T_star is not None
    to_speed = 30.0 / math.pi / result.T_star if dimensional else 1.0       # gamma -> rpm
    to_freq = 1.0 / (2.0 * math.pi * result.T_star) if dimensional else 1.0  # omega -> Hz
    slope = 1.0 / 60.0 if dimensional else 1.0                               # per order: Hz per rpm
    gamma, omega, Y, on_grid = _dense_loci(result.problem, sw, result.tracked_refined)
    width, _, names = mode_families(result.problem, Y)
    curves = tuple(Curve(k + 1, omega[:, k] * to_freq, tuple(names[:, k]), width[:, k])
                   for k in range(omega.shape[1]))
    speed = gamma * to_speed
    top = TOP_MARGIN * float(np.max(omega)) * to_freq
    if n_max is None:
        n_max = min(MAX_ORDER, max(1, math.ceil(top / (slope * speed[-1]))))
    orders = tuple(range(1, int(n_max) + 1))
    lines = tuple(_order_line(n, speed[0], speed[-1], slope, top) for n in orders)
    pool = sw.Y.shape[2]
    found = [(k, *c) for n in orders for k in range(omega.shape[1])
             for c in _crossings(result.problem, gamma, omega[:, k], Y[:, :, k], n, pool)]
    crossings = tuple(sorted((Crossing(n, k + 1, _family_of(result.problem, y), g * to_speed, w * to_freq, g, w)
                              for k, n, g, w, y in found), key=lambda c: (c.speed, c.order, c.mode)))
    p = result.problem
    title = (f"{result.name}: Campbell diagram (sigma = {p.sigma:g}, delta = {p.delta:g}, "
             f"{p.Nx} x {p.Ny} modes)")
    return CampbellData(speed, on_grid, curves, orders, lines, crossings, top, dimensional, title)


def _dense_loci(problem, sw, idx: np.ndarray):
    """The tracked loci on the refined grid plus ``DENSE_POINTS`` even spins:
    (gamma (G,), omega (G, n), Y (G, J, n), on_grid (G,)).  At an added spin each
    curve takes the eigenvector of best MAC with its shape at the refined point
    before it (one-to-one; refinement keeps every step above MAC 0.9)."""
    gamma, on_grid = sw.gamma, sw.on_grid
    lam = np.take_along_axis(sw.lam, idx, axis=1)
    Y = np.take_along_axis(sw.Y, idx[:, None, :], axis=2)
    extra = np.setdiff1d(np.linspace(gamma[0], gamma[-1], DENSE_POINTS), gamma)
    if extra.size:
        lam_x, Y_x, _ = problem.solve_many(extra, sw.Y.shape[2])
        ref = Y[np.searchsorted(gamma, extra, side="right") - 1]                # (E, J, n)
        pick = np.array([_assign(Y_x[e], ref[e]) for e in range(extra.size)], dtype=int)
        gamma = np.concatenate([gamma, extra])
        lam = np.concatenate([lam, np.take_along_axis(lam_x, pick, axis=1)])
        Y = np.concatenate([Y, np.take_along_axis(Y_x, pick[:, None, :], axis=2)])
        on_grid = np.concatenate([on_grid, np.zeros(extra.size, dtype=bool)])
    order = np.argsort(gamma, kind="stable")
    return gamma[order], np.sqrt(np.maximum(lam[order], 0.0)), Y[order], on_grid[order]


def _assign(Y: np.ndarray, ref: np.ndarray) -> list[int]:
    """Column of ``Y`` (J, P) for each shape of ``ref`` (J, n): maximum total MAC."""
    rows, cols = linear_sum_assignment(-((ref.T @ Y) ** 2))
    return cols[np.argsort(rows)].tolist()


def _family_of(problem, y: np.ndarray) -> str:
    """Family name of one shape ``y`` (J,)."""
    return str(mode_families(problem, y[:, None])[2][0])


def _order_line(n: int, s0: float, s1: float, slope: float, top: float):
    """The part of the line ``f = n slope s`` inside [s0, s1] x [0, top]."""
    end = min(s1, top / (n * slope))
    s = np.array([s0, end])
    return n, s, n * slope * s


def _crossings(problem, gamma: np.ndarray, omega: np.ndarray, Y: np.ndarray, n: int, pool: int):
    """``(n, gamma, omega, y)`` where a tracked curve (frequencies ``omega`` (G,), shapes
    ``Y`` (G, J)) meets ``omega = n gamma``; y: its shape there.  The root is polished on
    the pencil's eigenpairs (``pool`` of them), the curve picked by MAC at each trial."""
    d = omega - n * gamma
    out = [(float(gamma[i]), float(omega[i]), Y[i]) for i in np.flatnonzero(d == 0.0)]
    for i in np.flatnonzero(d[:-1] * d[1:] < 0.0):

        def pick(x, y0=Y[i]):
            sp = problem.solve(x, pool)
            j = int(np.argmax((sp.Y.T @ y0) ** 2))
            return math.sqrt(max(float(sp.lam[j]), 0.0)), sp.Y[:, j]

        gs = brentq(lambda x: pick(x)[0] - n * x, float(gamma[i]), float(gamma[i + 1]), xtol=1e-14, rtol=1e-15)
        out.append((gs, *pick(gs)))
    return [(n, g, w, y) for g, w, y in out]


def sweep_campbell(sweep) -> CampbellData | None:
    """The Campbell diagram of a sweep of a dimensional modal scene over
    ``modal.Omega`` alone (one spin per point): one modal sweep over all the
    swept spins, tracked and named as :func:`campbell` does; None for any other
    sweep (or fewer than two spins)."""
    from .modal import modal
    if sweep.base.kind != "modal" or [a.field for a in sweep.axes] != ["modal.Omega"]:
        return None
    spins = sorted({float(v) for v in sweep.axes[0].values})
    if len(spins) < 2 or sweep.base.plate is None:
        return None
    return campbell(modal(sweep.base.replace({"modal.Omega": spins}), detect=False))
