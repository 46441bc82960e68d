"""Frequency loci through the spin, mode tracking and veering events (docs/physics.md sections 3-4).

Everything here works on eigenvectors in the M-orthonormal coordinates of
``runtime.vibration.modal.ModalProblem`` (``theta = T y``), where the mass-weighted
modal assurance criterion is a plain squared dot product:

    MAC(a, b) = (theta_a^T Mbar theta_b)^2 / (theta_a^T Mbar theta_a  theta_b^T Mbar theta_b)
              = (y_a . y_b)^2                       (unit y).

(The unweighted MAC of basis coefficients would depend on the non-orthogonal
Chebyshev basis; the mass-weighted one is a property of the mode shapes.)

Steps
-----
1. :func:`sweep` solves the user's gamma grid and refines it adaptively: an
   interval is bisected while one of the n lowest sorted shapes has no partner
   at the other end (best MAC < ``MAC_REFINE``: it rotated too much to be
   followed), or the loci were reordered by more than swaps of neighbours
   (several events in one interval), down to ``H_MIN`` (relative).  Each event
   then sits alone in its interval, where it is found as a swap of two
   neighbouring shapes or a gap minimum and polished (Brent / exact root), so
   abrupt veerings and crossings are not missed however coarse the grid.
2. :func:`track` follows each locus by its shape: at each step the tracked
   shapes are matched to the new eigenvectors by maximum total MAC
   (Hungarian assignment, ``scipy.optimize.linear_sum_assignment``).
3. :func:`detect_events`: a veering event is a pair of adjacent SORTED loci
   (k, k+1) that approach and turn away (an interior minimum of the gap
   ``omega_{k+1} - omega_k``, or a swap of the two shapes between neighbouring
   grid points) AND whose shapes are exchanged across it (exchange index >=
   ``EXCHANGE_MIN``).  The closest approach is polished: exact root of the
   difference of the two parity-block eigenvalues for opposite parities,
   else Brent's method on the gap (plus a MAC bisection inside a swap
   interval).  Each event gets its class, ``mild`` or ``abrupt`` (criterion
   below), and a ``crossing`` flag.
4. :func:`find_chains`: transitive veering, one mode shape handed along three
   or more loci by consecutive events.

Mild or abrupt
--------------
Near an event the pair behaves like two coupled modes; the mixing angle of the
pair's shapes turns by 90 degrees over the event.  Two numbers describe it:

* the relative gap ``g = (omega_{k+1} - omega_k) / mean`` at closest approach;
* the exchange width ``w = 1 / rho_max`` [gamma units], ``rho_max`` the peak
  rotation rate of the pair's shapes ``d(angle)/d gamma``: analytically
  ``|y_{k+1}^T (dA/dgamma) y_k| / (lam_{k+1} - lam_k)`` (eigenvector
  perturbation), and by finite differences over +-h (which sees a jump).  For
  two coupled modes the angle goes from 13 to 77 degrees within
  ``gamma* +- w``; a discontinuous swap has ``w = 0``.

An event is ABRUPT when ``g < REL_GAP_ABRUPT`` (1 %: on a plot of the loci
the two curves touch) AND ``w < WIDTH_ABRUPT * gamma*`` (2 %: a 2 % change of
the spin swaps the shapes, i.e. at the paper's step 0.1 the swap looks
instantaneous); otherwise it is MILD.  See docs/modal.md for the numbers of
the paper's cases: its mild veerings sit 5-30x above the thresholds, its
abrupt ones at gap ~1e-16 and w = 0, so the class does not hinge on them.

``crossing`` is True when the two modes have opposite parity about the
centre line zeta = 1/2 (bending-like vs torsion-like): no term of the model
couples them, so the tracked loci cross exactly (gap 0 up to rounding) and the
sorted shapes swap discontinuously.  Such an event is always abrupt.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, linear_sum_assignment, minimize_scalar

__all__ = ["SpinGrid", "VeeringEvent", "VeeringChain", "spin_grid", "track", "detect_events",
           "find_chains", "interacting_chains", "mac_matrix",
           "MAC_REFINE", "H_MIN", "REL_GAP_ABRUPT", "WIDTH_ABRUPT", "EXCHANGE_MIN"]

#: Bisect an interval while some sorted shape has no partner with MAC >= this across it.
MAC_REFINE = 0.9
#: Smallest refined interval, relative to 1 + |gamma|.
H_MIN = 1e-9
#: Cap on refinement points added to one sweep.
MAX_REFINE_POINTS = 20000
#: Abrupt: relative gap below this ...
REL_GAP_ABRUPT = 0.01
#: ... and exchange width below this fraction of gamma*.
WIDTH_ABRUPT = 0.02
#: Minimum exchange index of an event (1 = shapes fully exchanged).
EXCHANGE_MIN = 0.5
#: Finite-difference half step for the rotation rate, relative to 1 + gamma*.
H_FD = 1e-6


def mac_matrix(Ya: np.ndarray, Yb: np.ndarray) -> np.ndarray:
    """``MAC[i, j]`` between the columns of Ya and Yb (orthonormal coordinates)."""
    return (Ya.T @ Yb) ** 2


# ---------------------------------------------------------------------------
# The spin grid with adaptive refinement
# ---------------------------------------------------------------------------


@dataclass
class SpinGrid:
    """Sorted eigenpairs on a (refined) gamma grid.

    gamma (G,) increasing; lam (G, P) = omega^2 ascending; Y (G, J, P) unit
    eigenvectors (signs aligned with the previous point); parity (G, P);
    on_grid (G,) True at the user's grid points."""

    gamma: np.ndarray
    lam: np.ndarray
    Y: np.ndarray
    parity: np.ndarray
    on_grid: np.ndarray

    @property
    def omega(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.lam, 0.0))

    def user(self) -> "SpinGrid":
        """The rows at the user's grid points."""
        m = self.on_grid
        return SpinGrid(self.gamma[m], self.lam[m], self.Y[m], self.parity[m], self.on_grid[m])


def _needs_refinement(Y: np.ndarray, n: int, mac_min: float) -> np.ndarray:
    """Per interval (G-1,): True if one of the n lowest sorted shapes at its left end
    has no shape at its right end with MAC >= mac_min (it rotated too much to be
    followed: a veering narrower than the step, or several at once), or if the
    shapes are reordered by more than disjoint swaps of neighbours (several
    crossings in one interval).  A single crossing of uncoupled modes is a pure
    swap of neighbours and needs no refinement: it is polished exactly later."""
    D = np.matmul(np.swapaxes(Y[:-1, :, :n], 1, 2), Y[1:]) ** 2    # (G-1, n, P)
    lost = D.max(axis=2).min(axis=1) < mac_min
    p = D.argmax(axis=2)                                          # partner of k
    k = np.arange(n)
    d = p - k
    far = np.any(np.abs(d) > 1, axis=1)
    up = d == 1                                                   # k -> k+1 needs k+1 -> k
    nxt = np.concatenate([p[:, 1:], np.full((p.shape[0], 1), n)], axis=1)
    broken = np.any(up & (nxt != k) & (k < n - 1), axis=1)
    down = d == -1                                                # k -> k-1 needs k-1 -> k
    prv = np.concatenate([np.full((p.shape[0], 1), -1), p[:, :-1]], axis=1)
    broken |= np.any(down & (prv != k), axis=1)
    return lost | far | broken


def _align_signs(Y: np.ndarray) -> np.ndarray:
    """Flip the columns (in place) so that each has a positive dot product with the
    same column at the previous point (continuous shapes along a sorted locus);
    vectorized as a cumulative product of the step signs."""
    d = (Y[:-1] * Y[1:]).sum(axis=1)
    s = np.cumprod(np.where(d < 0, -1.0, 1.0), axis=0)
    Y[1:] *= s[:, None, :]
    return Y


def _fix_first(Y0: np.ndarray) -> np.ndarray:
    """Deterministic signs at the first point: largest coordinate positive."""
    i = np.argmax(np.abs(Y0), axis=0)
    return Y0 * np.where(Y0[i, np.arange(Y0.shape[1])] < 0, -1.0, 1.0)


def spin_grid(problem, gamma, n_pool: int, n_check: int, refine: bool = True,
          mac_min: float = MAC_REFINE, h_min: float = H_MIN) -> SpinGrid:
    """Solve the grid ``gamma`` (n_pool lowest modes) and refine it: an interval is
    bisected while :func:`_needs_refinement` says so (a shape among the n_check
    lowest rotated too much to be followed, or the loci were reordered by more
    than swaps of neighbours), down to ``h_min`` (relative)."""
    g = np.asarray(gamma, dtype=float)
    lam, Y, par = problem.solve_many(g, n_pool, fix_signs=False)
    Y[0] = _fix_first(Y[0])
    on = np.ones(g.size, dtype=bool)
    added = 0
    while refine and g.size > 1:
        width = np.diff(g)
        bad = np.flatnonzero(_needs_refinement(Y, n_check, mac_min)
                             & (width > h_min * (1.0 + np.abs(g[:-1]))))
        if bad.size == 0 or added >= MAX_REFINE_POINTS:
            break
        mid = 0.5 * (g[bad] + g[bad + 1])
        l2, Y2, p2 = problem.solve_many(mid, n_pool, fix_signs=False)
        g = np.insert(g, bad + 1, mid)
        lam = np.insert(lam, bad + 1, l2, axis=0)
        Y = np.insert(Y, bad + 1, Y2, axis=0)
        par = np.insert(par, bad + 1, p2, axis=0)
        on = np.insert(on, bad + 1, False)
        added += mid.size
    return SpinGrid(g, lam, _align_signs(Y), par, on)


# ---------------------------------------------------------------------------
# MAC tracking
# ---------------------------------------------------------------------------


def track(sw: SpinGrid, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Follow the n lowest shapes of the first point through the sweep by MAC.

    Returns (index (G, n): column of ``sw`` each tracked locus occupies at each
    point; quality (G, n): MAC between the tracked shape and its predecessor,
    1 at the first point).  The tracked shape is the eigenvector itself, so
    through a mild veering it deforms continuously; through a crossing it keeps
    its shape while the sorted order changes.  Each step takes the best-MAC
    partner of every tracked shape when that is unambiguous (distinct partners,
    all MAC >= 0.5), else the maximum-total-MAC assignment."""
    G, J, P = sw.Y.shape
    n = min(n, P)
    D = np.matmul(np.swapaxes(sw.Y[:-1], 1, 2), sw.Y[1:]) ** 2      # (G-1, P, P)
    best_a = D.argmax(axis=2)
    ok_a = D.max(axis=2) >= 0.5
    # steps where every pool shape has a distinct partner with MAC >= 0.5
    clean = (ok_a.all(axis=1) & (np.sort(best_a, axis=1) == np.arange(P)).all(axis=1)).tolist()
    best, ok = best_a.tolist(), ok_a.tolist()
    cur = list(range(n))
    rows_out = [cur]
    for i in range(G - 1):
        b = best[i]
        if clean[i]:
            cur = [b[r] for r in cur]
        else:
            cand = [b[r] for r in cur]
            if len(set(cand)) == n and all(ok[i][r] for r in cur):
                cur = cand
            else:
                rows, cols = linear_sum_assignment(-D[i][np.asarray(cur)])
                cur = cols[np.argsort(rows)].tolist()
        rows_out.append(cur)
    index = np.asarray(rows_out, dtype=int)
    quality = np.ones((G, n))
    if G > 1:
        gi = np.arange(G - 1)[:, None]
        quality[1:] = D[gi, index[:-1], index[1:]]
    return index, quality


# ---------------------------------------------------------------------------
# Events
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class VeeringEvent:
    """Two adjacent sorted loci that approach and turn away, exchanging shapes.

    modes: 1-based sorted mode numbers (k, k+1) at the closest approach;
    gamma: spin of closest approach; gap = omega_{k+1} - omega_k there;
    omega: the two frequencies; rel_gap = gap / their mean;
    exchange_width: w [gamma] (0: discontinuous); rotation_rate = 1 / w;
    exchange: exchange index in [0, 1]; kind: "mild" | "abrupt";
    crossing: opposite parities (exact crossing of uncoupled modes);
    parity: parities (+1 symmetric, -1 antisymmetric about zeta = 1/2, 0 unknown)
    of the lower and upper mode just below gamma (before a crossing);
    grid_interval: the user-grid points bracketing gamma;
    swapped_on_grid: the sorted shapes at those two points are exchanged.
    """

    modes: tuple[int, int]
    gamma: float
    gap: float
    omega: tuple[float, float]
    rel_gap: float
    exchange_width: float
    rotation_rate: float
    exchange: float
    kind: str
    crossing: bool
    parity: tuple[int, int]
    grid_interval: tuple[float, float]
    swapped_on_grid: bool

    def to_dict(self) -> dict:
        return {
            "modes": list(self.modes), "gamma": self.gamma, "gap": self.gap,
            "omega": list(self.omega), "rel_gap": self.rel_gap,
            "exchange_width": self.exchange_width if math.isfinite(self.exchange_width) else None,
            "rotation_rate": self.rotation_rate if math.isfinite(self.rotation_rate) else None,
            "exchange": self.exchange, "kind": self.kind,
            "crossing": self.crossing, "parity": list(self.parity),
            "grid_interval": list(self.grid_interval), "swapped_on_grid": self.swapped_on_grid,
        }


def _gap_function(problem, k: int):
    def gap(x: float) -> float:
        w = np.sqrt(np.maximum(problem.solve_many([x], k + 2)[0][0], 0.0))
        return float(w[k + 1] - w[k])
    return gap


def _minimize_gap(problem, k: int, lo: float, hi: float, guess: float, guess_gap: float) -> float:
    f = _gap_function(problem, k)
    res = minimize_scalar(f, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-13 * (1.0 + abs(hi))})
    return float(res.x) if res.fun <= guess_gap else float(guess)


def _swap_point(problem, k: int, lo: float, hi: float) -> float:
    """Bisection for the spin where sorted shape k stops resembling sorted shape k
    at ``lo`` (MAC 1/2): the centre of a swap of neighbours inside [lo, hi] (the
    exact crossing of uncoupled modes; the 45-degree point of a narrow veering)."""
    y0 = problem.solve(lo, k + 2).Y[:, k]
    a, b = lo, hi
    for _ in range(80):
        m = 0.5 * (a + b)
        if m <= a or m >= b:
            break
        if float(problem.solve(m, k + 2).Y[:, k] @ y0) ** 2 >= 0.5:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


def _crossing_point(problem, k: int, lo: float, hi: float) -> float | None:
    """Exact crossing of sorted modes k, k+1 of opposite parity in [lo, hi]: the root
    of the difference of their two (continuous) parity-block eigenvalues."""
    sp = problem.solve(lo, k + 2)
    p1, p2 = int(sp.parity[k]), int(sp.parity[k + 1])
    if p1 == p2 or 0 in (p1, p2):
        return None
    i1 = int(np.count_nonzero(sp.parity[:k] == p1))
    i2 = int(np.count_nonzero(sp.parity[:k + 1] == p2))
    b1, b2 = problem.block_of_parity(p1), problem.block_of_parity(p2)

    def d(x: float) -> float:
        return float(problem.block_spectrum(x, b1, i1 + 1)[0][i1]
                     - problem.block_spectrum(x, b2, i2 + 1)[0][i2])

    fl, fh = d(lo), d(hi)
    if fl == 0.0:
        return lo
    if fh == 0.0:
        return hi
    if fl * fh > 0:
        return None
    return float(brentq(d, lo, hi, xtol=1e-15 * (1.0 + abs(hi)), rtol=4 * np.finfo(float).eps))


def _block_exchange(problem, k: int, sp, g_lo: float, g_hi: float, w: float, h: float) -> float:
    """Exchange index of a same-parity pair: within its parity block (so that
    crossings with the other parity do not interfere), the block-sorted shapes
    i, i+1 at gamma* - d and gamma* + d, d = max(2 w, h) clipped to the sweep:
    sqrt(MAC(lower before, upper after) MAC(upper before, lower after))."""
    b = problem.block_of_parity(int(sp.parity[k]))
    g = sp.gamma
    lam_b, _ = problem.block_spectrum(g, b, problem.J)
    i = int(np.argmin(np.abs(lam_b - sp.lam[k])))
    d = max(2.0 * w, h) if math.isfinite(w) else g_hi - g_lo
    gl, gr = max(g_lo, g - d), min(g_hi, g + d)
    if i + 1 >= lam_b.size or gr <= gl:
        return 0.0
    _, YL = problem.block_spectrum(gl, b, i + 2)
    _, YR = problem.block_spectrum(gr, b, i + 2)
    m = mac_matrix(YL[:, i:i + 2], YR[:, i:i + 2])
    return float(math.sqrt(m[0, 1] * m[1, 0]))


def _classify(rel_gap: float, width: float, gamma: float, crossing: bool,
              rel_gap_abrupt: float, width_abrupt: float) -> str:
    if crossing or (rel_gap < rel_gap_abrupt and width < width_abrupt * gamma):
        return "abrupt"
    return "mild"


def detect_events(problem, sw: SpinGrid, n: int, *, rel_gap_abrupt: float = REL_GAP_ABRUPT,
                  width_abrupt: float = WIDTH_ABRUPT, exchange_min: float = EXCHANGE_MIN
                  ) -> list[VeeringEvent]:
    """Veering events among the n lowest sorted loci of a (refined) sweep.

    Candidates are (a) grid intervals across which sorted shapes k and k+1 are
    exchanged (MAC > 0.5 both ways): polished to the exact crossing when the two
    have opposite parity, else to the gap minimum inside the interval; and (b)
    interior local minima of the gap ``omega_{k+1} - omega_k`` on the grid,
    polished by Brent's method.  A candidate is an event if its exchange index
    reaches ``exchange_min``."""
    g, om = sw.gamma, sw.omega
    if g.size < 2:
        return []
    g_lo, g_hi = float(g[0]), float(g[-1])
    user = g[sw.on_grid]
    found: list[VeeringEvent] = []

    def add(k: int, gs: float):
        if any(e.modes[0] == k + 1 and abs(e.gamma - gs) < 1e-6 * (1 + gs) for e in found):
            return
        ev = _event(problem, k, gs, g_lo, g_hi, user, rel_gap_abrupt, width_abrupt)
        if ev is not None and ev.exchange >= exchange_min:
            found.append(ev)

    for k in range(min(n, om.shape[1]) - 1):
        gap = om[:, k + 1] - om[:, k]
        # (a) exchanges between neighbours
        a = np.einsum("gj,gj->g", sw.Y[:-1, :, k], sw.Y[1:, :, k + 1]) ** 2
        b = np.einsum("gj,gj->g", sw.Y[:-1, :, k + 1], sw.Y[1:, :, k]) ** 2
        for i in np.flatnonzero((a > 0.5) & (b > 0.5)):
            lo, hi = float(g[i]), float(g[i + 1])
            gs = _crossing_point(problem, k, lo, hi)
            if gs is None:
                j = i if gap[i] <= gap[i + 1] else i + 1
                gb = _minimize_gap(problem, k, lo, hi, g[j], gap[j])
                gw = _swap_point(problem, k, lo, hi)
                f = _gap_function(problem, k)
                gs = gw if f(gw) <= f(gb) else gb
            add(k, gs)
        # (b) interior local minima of the gap
        if g.size >= 3:
            cands = np.flatnonzero((gap[1:-1] < gap[:-2]) & (gap[1:-1] <= gap[2:])) + 1
            for i in cands:
                if any(e.modes[0] == k + 1 and g[i - 1] <= e.gamma <= g[i + 1] for e in found):
                    continue
                gs = _minimize_gap(problem, k, float(g[i - 1]), float(g[i + 1]), g[i], gap[i])
                add(k, gs)
    found.sort(key=lambda e: (e.gamma, e.modes))
    return found


def _event(problem, k, gs, g_lo, g_hi, user, rel_gap_abrupt, width_abrupt):
    """Measure a candidate closest approach of sorted modes k, k+1 at gs."""
    sp = problem.solve(gs, k + 2)
    om = np.sqrt(np.maximum(sp.lam, 0.0))
    gap = float(om[k + 1] - om[k])
    mean = 0.5 * float(om[k] + om[k + 1])
    rel = gap / mean if mean > 0 else math.inf
    h = H_FD * (1.0 + gs)
    lo, hi = max(g_lo, gs - h), min(g_hi, gs + h)
    spL, spR = problem.solve(lo, k + 2), problem.solve(hi, k + 2)
    m = mac_matrix(spL.Y[:, k:k + 2], spR.Y[:, k:k + 2])
    swap = math.sqrt(m[0, 1] * m[1, 0])
    p_lo, p_hi = (int(x) for x in spL.parity[k:k + 2])
    crossing = bool(p_lo != p_hi and p_lo != 0 and p_hi != 0)
    if crossing:
        # uncoupled modes: the sorted shapes jump, the exchange has zero width
        rho, width, exchange = math.inf, 0.0, swap
    else:
        theta = math.asin(math.sqrt(min(1.0, m[0, 1])))
        rho_fd = theta / (hi - lo) if hi > lo else 0.0
        dA = 2.0 * gs * problem.A2
        dl = float(sp.lam[k + 1] - sp.lam[k])
        num = abs(float(sp.Y[:, k + 1] @ dA @ sp.Y[:, k]))
        rho_a = num / dl if dl > 0 else math.inf
        rho = max(rho_a, rho_fd)
        width = 1.0 / rho if rho > 0 else math.inf
        exchange = _block_exchange(problem, k, sp, g_lo, g_hi, width, h)
    # user-grid bracket and whether the sorted shapes are exchanged across it
    j = int(np.searchsorted(user, gs, side="right"))
    ga = float(user[max(j - 1, 0)])
    gb = float(user[min(j, user.size - 1)])
    Ya, Yb = problem.solve(ga, k + 2).Y, problem.solve(gb, k + 2).Y
    mg = mac_matrix(Ya[:, k:k + 2], Yb[:, k:k + 2])
    swapped = bool(mg[0, 1] > 0.5 and mg[1, 0] > 0.5)
    kind = _classify(rel, width, gs, crossing, rel_gap_abrupt, width_abrupt)
    return VeeringEvent(modes=(k + 1, k + 2), gamma=gs, gap=gap,
                        omega=(float(om[k]), float(om[k + 1])), rel_gap=rel,
                        exchange_width=width, rotation_rate=rho, exchange=exchange, kind=kind,
                        crossing=crossing, parity=(p_lo, p_hi),
                        grid_interval=(ga, gb), swapped_on_grid=swapped)


# ---------------------------------------------------------------------------
# Transitive chains
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class VeeringChain:
    """One mode shape handed along >= 3 sorted loci by consecutive events.

    modes: the sorted loci the carried shape occupies, in gamma order (e.g.
    (6, 5, 4)); direction: "down" or "up"; events: the events in gamma order;
    gamma_range: (first, last) event spin; interacting: every pair of
    consecutive events overlaps (|gamma_i - gamma_j| < w_i + w_j, the exchange
    regions gamma* +- w touch), i.e. the veerings happen "at once"."""

    modes: tuple[int, ...]
    direction: str
    events: tuple[VeeringEvent, ...]
    interacting: bool

    @property
    def gamma_range(self) -> tuple[float, float]:
        return (self.events[0].gamma, self.events[-1].gamma)

    def to_dict(self) -> dict:
        return {"modes": list(self.modes), "direction": self.direction,
                "gamma_range": list(self.gamma_range), "interacting": self.interacting,
                "events": [{"modes": list(e.modes), "gamma": e.gamma, "kind": e.kind,
                            "crossing": e.crossing} for e in self.events]}


def _overlap(a: VeeringEvent, b: VeeringEvent) -> bool:
    wa = a.exchange_width if math.isfinite(a.exchange_width) else 0.0
    wb = b.exchange_width if math.isfinite(b.exchange_width) else 0.0
    return abs(b.gamma - a.gamma) < wa + wb


def _links(events: list[VeeringEvent], direction: str) -> dict[int, int]:
    """Event i -> the next event j that takes the shape leaving i further in ``direction``.

    At event (k, k+1) the shape from locus k+1 leaves on locus k ("down") and the
    shape from k leaves on k+1 ("up").  It is handed on if the next event on that
    locus (in gamma) moves it the same way again: (k-1, k) for down, (k+1, k+2) for up."""
    out = {}
    for i, e in enumerate(events):
        locus = e.modes[0] if direction == "down" else e.modes[1]
        for j in range(i + 1, len(events)):
            f = events[j]
            if locus in f.modes:
                moves_on = (f.modes[1] == locus) if direction == "down" else (f.modes[0] == locus)
                if moves_on:
                    out[i] = j
                break
    return out


def find_chains(events: list[VeeringEvent]) -> list[VeeringChain]:
    """Maximal transitive chains (>= 2 events, >= 3 loci), both directions."""
    events = sorted(events, key=lambda e: e.gamma)
    chains = []
    for direction in ("down", "up"):
        nxt = _links(events, direction)
        has_prev = set(nxt.values())
        for start in range(len(events)):
            if start in has_prev or start not in nxt:
                continue
            seq = [start]
            while seq[-1] in nxt:
                seq.append(nxt[seq[-1]])
            evs = tuple(events[i] for i in seq)
            if direction == "down":
                modes = (evs[0].modes[1],) + tuple(e.modes[0] for e in evs)
            else:
                modes = (evs[0].modes[0],) + tuple(e.modes[1] for e in evs)
            inter = all(_overlap(a, b) for a, b in zip(evs, evs[1:]))
            chains.append(VeeringChain(modes, direction, evs, inter))
    chains.sort(key=lambda c: (c.gamma_range[0], c.direction))
    return chains


def interacting_chains(chains: list[VeeringChain]) -> list[VeeringChain]:
    """Maximal sub-chains (>= 2 events) whose consecutive events overlap: the
    paper's "mild and abrupt veering at once in a small spin range"."""
    out = []
    for c in chains:
        run = [c.events[0]]
        for a, b in zip(c.events, c.events[1:]):
            if _overlap(a, b):
                run.append(b)
                continue
            if len(run) >= 2:
                out.append(_sub(c, run))
            run = [b]
        if len(run) >= 2:
            out.append(_sub(c, run))
    return out


def _sub(c: VeeringChain, run: list[VeeringEvent]) -> VeeringChain:
    if c.direction == "down":
        modes = (run[0].modes[1],) + tuple(e.modes[0] for e in run)
    else:
        modes = (run[0].modes[0],) + tuple(e.modes[1] for e in run)
    return VeeringChain(modes, c.direction, tuple(run), True)
