"""Free vibration of the spinning plate and frequency veering (docs/physics.md section 3, docs/modal.md).

A sweep over the dimensionless spin ``gamma`` solves the exact pencil of
:mod:`runtime.vibration.pencil` at every spin, tracks the loci by their mode shapes
(MAC), and finds and classifies the veering events (:mod:`runtime.vibration.veering`).

Public API
----------
``modal(scene)``                             -> :class:`ModalResult` (loci, shapes, events)
``spin_analysis(problem, gamma, n_freq, ...)`` -> :class:`ModalResult` without a scene
``modal_dimensional(plate, hub, Omega, Nx, Ny)`` the same in SI units (rad/s)
``convergence_table(...)``                   Rayleigh-Ritz convergence in the mode count.
``sweep_footprint(scene)``                    the memory (and files) a sweep's results take, estimated.
The pencil itself (``modal_problem``, ``ModalProblem``, ``StandardPencil``, the
eigensolvers) is re-exported from :mod:`runtime.vibration.pencil`; the result files are
written by :mod:`runtime.vibration.output`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.configuration import EXTENSION_PARTS
from ..scene.scene import Scene, validated
from ..transient.simulate import Footprint, check_memory
from .pencil import (ORDER, STRUCTURE, ModalProblem, Spectrum, StandardPencil,  # noqa: F401
                     evaluate_w, lowest_eigenpairs, lowest_eigenpairs_numpy, modal_problem,
                     mode_parity_names, naive_eigenvalues, reference_eigenvalues)

__all__ = ["StandardPencil", "ModalProblem", "Spectrum", "ModalResult", "modal_problem", "modal",
           "spin_analysis", "sweep_footprint", "check_sweep_size", "modal_dimensional", "lowest_eigenpairs", "lowest_eigenpairs_numpy",
           "naive_eigenvalues", "reference_eigenvalues", "convergence_table",
           "format_convergence_table", "evaluate_w", "mode_parity_names"]


# ---------------------------------------------------------------------------
# Sweep result
# ---------------------------------------------------------------------------


@dataclass
class ModalResult:
    """Frequency loci, mode shapes and veering events of one sweep.

    gamma (G,) the user's spins; Omega (G,) [rad/s] and T_star [s] when the
    input was dimensional (else None); n_freq; track: "mac" | "sorted" (what
    ``frequencies`` returns).

    Sorted loci: ``omega_sorted`` (G, n) ascending at each spin, eigenvectors
    ``Y_sorted`` (G, J, n) in the M-orthonormal coordinates, ``parity_sorted``.
    MAC-tracked loci: locus i starts as sorted mode i at gamma[0] and follows
    its shape: ``omega_tracked``, ``Y_tracked``, ``parity_tracked``,
    ``tracked_index`` (G, n) its 0-based sorted position (may exceed n - 1),
    ``track_quality`` (G, n) the smallest step MAC since the previous point.
    Shapes as basis coefficients: :meth:`shapes` (theta = T y, M-normalized).

    events: :class:`runtime.vibration.veering.VeeringEvent` list; chains and
    interacting (transitive veering); refined: the adaptively refined sorted
    sweep (:class:`runtime.vibration.veering.SpinGrid`); ``tracked_refined``: the
    tracked loci as columns of ``refined``; notes: warnings.

    problem: the pencil solved (:class:`runtime.vibration.pencil.ModalProblem`);
    ``name`` and ``scene``: the scene's (None for a problem swept directly);
    ``timings`` [s] of the stages; with structural damping ``damped_sorted`` and
    ``damped_tracked``: damping ratios and damped frequencies of the modes
    (:class:`runtime.vibration.pencil_ext.DampedModes`), else None.
    """

    problem: ModalProblem
    gamma: np.ndarray
    n_freq: int
    track: str
    omega_sorted: np.ndarray
    Y_sorted: np.ndarray
    parity_sorted: np.ndarray
    omega_tracked: np.ndarray
    Y_tracked: np.ndarray
    parity_tracked: np.ndarray
    tracked_index: np.ndarray
    track_quality: np.ndarray
    events: list
    chains: list
    interacting: list
    refined: object
    Omega: np.ndarray | None = None
    T_star: float | None = None
    name: str = "modal"
    scene: object = None
    notes: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    #: tracked loci as columns of ``refined`` (G_refined, n)
    tracked_refined: np.ndarray | None = None
    #: with structural damping: damping ratios and damped frequencies of the sorted
    #: and of the tracked modes (:class:`runtime.vibration.pencil_ext.DampedModes`), else None
    damped_sorted: object = None
    damped_tracked: object = None

    # -- display ----------------------------------------------------------
    def _lines(self) -> list[str]:
        p, g, n = self.problem, self.gamma, self.n_freq
        spins = f"{g.size} spin{'s' if g.size != 1 else ''}, gamma {g[0]:g} .. {g[-1]:g}"
        if self.Omega is not None and self.Omega.size:
            spins += f" (Omega {self.Omega[0]:g} .. {self.Omega[-1]:g} rad/s)"
        model = (f"{getattr(p, 'order', '?')} model, {p.Nx}x{p.Ny} modes, sigma {p.sigma:g}, "
                 f"delta {p.delta:g}, mu {p.mu:g}")
        if getattr(p, "prestress", "fibre") != "fibre":
            model += f", {p.prestress} prestress"
        if self.T_star is not None:
            model += f"; T* = {self.T_star:.4g} s"
        om = self.omega_sorted
        freq = f"{n} frequencies ({self.track} tracking)"
        if om.size:
            ends = [(1, om[0, 0], om[-1, 0])] + ([(n, om[0, n - 1], om[-1, n - 1])] if n > 1 else [])
            freq += ": " + ", ".join(f"omega_{k} {a:.4g} -> {b:.4g}" for k, a, b in ends)
            if self.T_star is not None:
                hz = om[[0, -1], 0] / self.T_star / (2 * np.pi)
                freq += f" (f_1 {hz[0]:.4g} -> {hz[1]:.4g} Hz)"
        kinds = [("abrupt", sum(e.kind == "abrupt" for e in self.events)),
                 ("mild", sum(e.kind == "mild" for e in self.events)),
                 ("exact crossing", sum(bool(e.crossing) for e in self.events))]
        events = (f"{len(self.events)} veering event{'s' if len(self.events) != 1 else ''}"
                  + (" (" + ", ".join(f"{c} {k}{'s' if k.endswith('crossing') and c > 1 else ''}"
                                      for k, c in kinds if c) + ")" if self.events else "")
                  + f", {len(self.chains)} chain{'s' if len(self.chains) != 1 else ''}")
        lines = [f"{self.name}: {spins}", model, freq, events]
        if self.scene is not None:
            lines.append(f"output folder {self.scene.output.dir} (the scene's output.dir)")
        lines += [str(x) for x in self.notes[:2]]
        if len(self.notes) > 2:
            lines.append(f"... {len(self.notes) - 2} more notes")
        return lines

    def __repr__(self) -> str:
        """The sweep in a few lines: spins, model, frequency range, events, where its files go."""
        first, *rest = self._lines()
        return "<ModalResult " + first + ("\n  " + "\n  ".join(rest) if rest else "") + ">"

    def _repr_html_(self) -> str:
        """The same summary, for notebooks."""
        from html import escape
        first, *rest = self._lines()
        return f"<div><b>{escape(first)}</b><br>" + "<br>".join(escape(x) for x in rest) + "</div>"

    # -- frequencies ------------------------------------------------------
    @property
    def frequencies(self) -> np.ndarray:
        """Dimensionless frequencies (G, n): MAC-tracked or sorted, per ``track``."""
        return self.omega_tracked if self.track == "mac" else self.omega_sorted

    def dimensional(self, omega: np.ndarray) -> np.ndarray:
        """``nu = omega / T*`` [rad/s] (dimensional input only).

        Parameters
        ----------
        omega : array_like
            Dimensionless frequencies ``omega = nu T*`` [-], any shape (e.g.
            :attr:`frequencies`, (G, n)).

        Returns
        -------
        ndarray
            ``nu`` [rad/s], the shape of ``omega``.
        """
        if self.T_star is None:
            raise ValueError("the sweep is dimensionless: no plate, no T*")
        return np.asarray(omega) / self.T_star

    # -- shapes -----------------------------------------------------------
    def shapes(self, tracked: bool | None = None) -> np.ndarray:
        """Basis coefficients (G, J, n) of the sorted (or tracked) mode shapes,
        ``theta^T Mbar theta = 1``; ``w = sum_j theta_j psi_j``.

        Parameters
        ----------
        tracked : bool, optional
            The MAC-tracked loci (True) or the sorted ones (False); default: per
            ``track``.

        Returns
        -------
        ndarray, shape (G, J, n)
            ``theta`` [-] per spin, basis function (``J = Nx Ny``) and mode.
        """
        tracked = (self.track == "mac") if tracked is None else tracked
        return self.problem.theta(self.Y_tracked if tracked else self.Y_sorted)

    def mode_vector(self, mode: int, gamma: float, tracked: bool = False) -> np.ndarray:
        """Orthonormal-coordinate eigenvector of 1-based ``mode`` at any spin: the
        ``mode``-th sorted one, or (tracked) the one continuing tracked locus ``mode``
        (best MAC with the tracked shape at the nearest refined-grid point before it).

        Parameters
        ----------
        mode : int
            1-based mode (sorted position, or tracked locus).
        gamma : float
            Dimensionless spin ``gamma = Omega T*`` [-].
        tracked : bool
            Follow tracked locus ``mode`` instead of taking the ``mode``-th sorted one.

        Returns
        -------
        ndarray, shape (J,)
            The eigenvector ``y`` [-] in the M-orthonormal coordinates (``theta = T y``).
        """
        p = self.problem
        if not tracked:
            return p.solve(gamma, mode).Y[:, mode - 1]
        P = self.refined.Y.shape[2]
        sp = p.solve(gamma, P)
        g = self.refined.gamma
        i = max(int(np.searchsorted(g, gamma, side="right")) - 1, 0)
        y0 = self.refined.Y[i][:, self.tracked_refined[i, mode - 1]]
        return sp.Y[:, int(np.argmax((sp.Y.T @ y0) ** 2))]

    def mode_shape(self, mode: int, gamma: float, tracked: bool = False) -> np.ndarray:
        """Basis coefficients theta (J,) of a mode at any spin (see :meth:`mode_vector`).

        Parameters
        ----------
        mode : int
            1-based mode (sorted position, or tracked locus).
        gamma : float
            Dimensionless spin ``gamma = Omega T*`` [-].
        tracked : bool
            Follow tracked locus ``mode`` instead of taking the ``mode``-th sorted one.

        Returns
        -------
        ndarray, shape (J,)
            ``theta`` [-], ``theta^T Mbar theta = 1``; ``w = sum_j theta_j psi_j``.
        """
        return self.problem.theta(self.mode_vector(mode, gamma, tracked))

    def w(self, mode: int, gamma: float, xi, zeta, tracked: bool = False) -> np.ndarray:
        """Deflection of a mode on the grid xi x zeta, shape (len(zeta), len(xi)).

        Parameters
        ----------
        mode : int
            1-based mode (sorted position, or tracked locus).
        gamma : float
            Dimensionless spin ``gamma = Omega T*`` [-].
        xi : array_like, shape (nxi,)
            Points along the span, ``x / a`` [-] in [0, 1].
        zeta : array_like, shape (nzeta,)
            Points across the width, ``y / b`` [-] in [0, 1].
        tracked : bool
            Follow tracked locus ``mode`` instead of taking the ``mode``-th sorted one.

        Returns
        -------
        ndarray, shape (nzeta, nxi)
            ``w(xi, zeta)`` [-] of the M-normalized shape (:meth:`mode_shape`), as
            for ``numpy.meshgrid(xi, zeta)``.
        """
        p = self.problem
        return evaluate_w(self.mode_shape(mode, gamma, tracked), p.Nx, p.Ny, xi, zeta)

    def nodal_lines(self, mode: int, gamma: float, tracked: bool = False, n: int = 120):
        """Zero contours of w of a mode at a spin: list of (m, 2) arrays of (xi, zeta).
        The clamped edge xi = 0 (where w vanishes identically) is excluded; an
        even ``n`` keeps the centre line zeta = 1/2 between grid rows, so the nodal
        line of an antisymmetric mode is found exactly there.

        Parameters
        ----------
        mode : int
            1-based mode (sorted position, or tracked locus).
        gamma : float
            Dimensionless spin ``gamma = Omega T*`` [-].
        tracked : bool
            Follow tracked locus ``mode`` instead of taking the ``mode``-th sorted one.
        n : int
            Grid points along each of xi and zeta (an n x n grid).

        Returns
        -------
        list of ndarray, shape (m, 2)
            One array per line, its points ``(xi, zeta)`` [-].
        """
        import contourpy
        xi = np.linspace(1.0 / n, 1.0, n)      # w = 0 on the clamped edge xi = 0: not a nodal line
        zeta = np.linspace(0.0, 1.0, n)
        W = self.w(mode, gamma, xi, zeta, tracked)
        W = W / np.max(np.abs(W))
        gen = contourpy.contour_generator(xi, zeta, W, line_type="Separate")
        return [np.asarray(seg) for seg in gen.lines(0.0)]

    # -- summaries --------------------------------------------------------
    def frequency_table(self, max_rows: int = 12, digits: int = 4) -> str:
        """Markdown table of the sorted frequencies: one row per spin (at most
        ``max_rows``, evenly spaced over the sweep, first and last included), the
        dimensionless omega_k and, for a dimensional sweep, Omega [rad/s and rpm]
        and nu_k / (2 pi) [Hz]; ``digits`` decimals.

        Parameters
        ----------
        max_rows : int
            Most spins shown.
        digits : int
            Decimals of the frequencies.

        Returns
        -------
        str
            The Markdown table.
        """
        G = self.gamma.size
        rows = list(range(G)) if G <= max_rows else sorted(
            {int(round(x)) for x in np.linspace(0, G - 1, max_rows)})
        n = self.n_freq
        head = ["gamma"] + (["Omega [rad/s]", "[rpm]"] if self.Omega is not None else [])
        head += [f"omega_{k + 1}" for k in range(n)]
        dim = self.T_star is not None and self.Omega is not None
        if dim:
            head += [f"f_{k + 1} [Hz]" for k in range(n)]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for i in rows:
            cells = [f"{self.gamma[i]:.6g}"]
            if self.Omega is not None:
                cells += [f"{self.Omega[i]:.6g}", f"{self.Omega[i] * 30.0 / np.pi:.6g}"]
            cells += [f"{w:.{digits}f}" for w in self.omega_sorted[i, :n]]
            if dim:
                cells += [f"{w / self.T_star / (2 * np.pi):.{digits}f}" for w in self.omega_sorted[i, :n]]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def event_table(self) -> str:
        """Markdown table of the events."""
        rows = ["| modes | gamma | omega_k | omega_k+1 | gap | rel. gap | width w | class | crossing |",
                "|---|---|---|---|---|---|---|---|---|"]
        for e in self.events:
            rows.append(f"| {e.modes[0]}-{e.modes[1]} | {e.gamma:.4f} | {e.omega[0]:.4f} | "
                        f"{e.omega[1]:.4f} | {e.gap:.3g} | {e.rel_gap:.3g} | "
                        f"{e.exchange_width:.3g} | {e.kind} | {'yes' if e.crossing else 'no'} |")
        return "\n".join(rows)

    def summary(self) -> dict:
        """JSON-ready description: model, criterion, events, chains."""
        from . import veering as V
        p = self.problem
        return {
            "name": self.name,
            "model": {"Nx": p.Nx, "Ny": p.Ny, "J": p.J, "sigma": p.sigma, "delta": p.delta,
                      "mu": p.mu, "order": p.order, "T_star": self.T_star,
                      **({"prestress": p.prestress} if p.prestress != "fibre" else {})},
            "sweep": {"gamma_min": float(self.gamma[0]), "gamma_max": float(self.gamma[-1]),
                      "n_gamma": int(self.gamma.size), "n_refined": int(self.refined.gamma.size),
                      "n_freq": self.n_freq, "track": self.track},
            "criterion": {"abrupt_if": "rel_gap < REL_GAP_ABRUPT and exchange_width < "
                                       "WIDTH_ABRUPT * gamma, or crossing",
                          "REL_GAP_ABRUPT": V.REL_GAP_ABRUPT, "WIDTH_ABRUPT": V.WIDTH_ABRUPT,
                          "EXCHANGE_MIN": V.EXCHANGE_MIN, "MAC_REFINE": V.MAC_REFINE},
            "events": [e.to_dict() for e in self.events],
            "chains": [c.to_dict() for c in self.chains],
            "interacting_chains": [c.to_dict() for c in self.interacting],
            "notes": list(self.notes),
            **self._extension_summary(),
        }

    def _extension_summary(self) -> dict:
        """Setting angle, tip, damping and the damping ratios at the first and last spin."""
        p, out = self.problem, {}
        if p.setting_angle:
            out["setting_angle_deg"] = p.setting_angle
        sc = self.scene
        for key in EXTENSION_PARTS:
            part = getattr(sc, key) if sc is not None else None
            if part is not None:
                out[key] = dict(vars(part))
        if self.damped_sorted is not None:
            z = self.damped_sorted.zeta
            clean = lambda row: [float(x) if np.isfinite(x) else None for x in row]  # noqa: E731
            out["damping_ratio_sorted"] = {"gamma": [float(self.gamma[0]), float(self.gamma[-1])],
                                           "zeta": [clean(z[0]), clean(z[-1])]}
        return out


def spin_analysis(problem: ModalProblem, gamma, n_freq: int = 8, track: str = "mac", *,
                Omega=None, T_star: float | None = None, name: str = "modal", scene=None,
                refine: bool = True, detect: bool = True) -> ModalResult:
    """Sweep the spins ``gamma``: sorted and MAC-tracked loci of the ``n_freq``
    lowest frequencies with shapes, veering events and chains."""
    import time

    from . import veering as V
    t0 = time.perf_counter()
    g = np.asarray(gamma, dtype=float)
    if g.ndim != 1 or g.size == 0 or np.any(np.diff(g) <= 0):
        raise ValueError("gamma must be a non-empty, strictly increasing 1-D sequence")
    n = min(int(n_freq), problem.J)
    P = min(problem.J, n + 4)
    sw = V.spin_grid(problem, g, P, n, refine=refine)
    t1 = time.perf_counter()
    idx, q = V.track(sw, n)
    t2 = time.perf_counter()
    on = sw.on_grid
    rows = np.flatnonzero(on)
    # tracked loci on the user grid; step quality = worst refined step since the last user point
    qmin = np.minimum.reduceat(q, rows, axis=0) if rows.size else q
    qmin = np.vstack([np.ones((1, n)), qmin[1:]]) if qmin.shape[0] else qmin
    lam_t = np.take_along_axis(sw.lam, idx, axis=1)
    par_t = np.take_along_axis(sw.parity, idx, axis=1)
    Y_t = np.take_along_axis(sw.Y, idx[:, None, :], axis=2)
    # tracked shapes keep a continuous sign along the locus
    d = (Y_t[:-1] * Y_t[1:]).sum(axis=1)
    Y_t[1:] *= np.cumprod(np.where(d < 0, -1.0, 1.0), axis=0)[:, None, :]
    if on.all():
        pick = slice(None)
    else:
        pick = on
    events = V.detect_events(problem, sw, n) if detect else []
    chains = V.find_chains(events)
    inter = V.interacting_chains(chains)
    t3 = time.perf_counter()
    notes = []
    if np.any(q < 0.5):
        notes.append(f"MAC tracking ambiguous at {int(np.sum(np.any(q < 0.5, axis=1)))} step(s) "
                     "(a tracked shape changed by more than MAC 0.5 in one refined step)")
    if P < problem.J and np.any(idx >= P - 1):
        notes.append("a tracked locus reached the top of the eigenpair pool; its tracking "
                     "beyond that point is approximate")
    bad = [x for x in sw.gamma.tolist() if x in problem.indefinite]
    if bad:
        notes.append(f"A(gamma) not positive definite at {len(bad)} spin(s) (first "
                     f"{bad[0]:g}): plain eigh used there")
    res = ModalResult(
        problem=problem, gamma=g, n_freq=n, track=track,
        omega_sorted=np.sqrt(np.maximum(sw.lam[pick, :n], 0.0)), Y_sorted=sw.Y[pick, :, :n],
        parity_sorted=sw.parity[pick, :n],
        omega_tracked=np.sqrt(np.maximum(lam_t[pick], 0.0)), Y_tracked=Y_t[pick],
        parity_tracked=par_t[pick], tracked_index=idx[pick], track_quality=qmin,
        events=events, chains=chains, interacting=inter, refined=sw,
        Omega=None if Omega is None else np.asarray(Omega, dtype=float), T_star=T_star,
        name=name, scene=scene, notes=notes,
        timings={"sweep": t1 - t0, "track": t2 - t1, "events": t3 - t2}, tracked_refined=idx)
    return res


def modal(scene, *, refine: bool = True, detect: bool = True) -> ModalResult:
    """Free vibration over the spins of a modal scene: frequencies, mode shapes, veering.

    Parameters
    ----------
    scene : Scene
        A ``kind = "modal"`` scene: dimensionless (``sigma``, ``mu``, ``delta``,
        ``gamma``) or dimensional (a ``[plate]`` in SI and spins ``Omega`` [rad/s],
        ``gamma = Omega T*`` with ``T* = sqrt(rho h a^4 / D)``).
    refine : bool
        Refine the spin grid where a mode shape changes fast (veering), so that
        tracking and the events are resolved.
    detect : bool
        Find and classify the veering events.

    Returns
    -------
    ModalResult
        Sorted and MAC-tracked dimensionless frequencies ``omega = nu T*``
        (spins, n_freq), shapes, veering events and chains; with damping the
        damping ratios.

    Raises
    ------
    SceneError
        The scene is not a valid modal scene (it is validated again: one edited
        with ``dataclasses.replace`` cannot reach the eigensolver unchecked), or
        its results would need more than ``MAX_RESULT_MEMORY``
        (:func:`sweep_footprint`; the message names the fields to reduce).
    """
    if not isinstance(scene, Scene) or scene.kind != "modal":
        raise ValueError(f"expected a modal scene (kind = \"modal\"), got {scene!r:.80}")
    scene = validated(scene)
    check_sweep_size(scene)
    md = scene.modal
    config = scene.configuration
    extended = config.is_extended
    if extended:                         # setting angle, tip body, damping: runtime.vibration.pencil_ext
        from .pencil_ext import extended_problem
        problem = extended_problem(config, scene.modes.Nx, scene.modes.Ny, md.sigma, md.delta, md.mu, scene.effects)
    else:
        problem = modal_problem(scene.modes.Nx, scene.modes.Ny, md.sigma, md.delta, md.mu,
                                prestress=md.prestress)
    T_star = scene.plate.T_star if scene.plate is not None else None
    res = spin_analysis(problem, md.gamma, md.n_freq, md.track, Omega=md.Omega, T_star=T_star,
                      name=scene.name, scene=scene, refine=refine, detect=detect)
    if extended and problem.Cd is not None:
        add_damping(res)
    return res


def sweep_footprint(scene: Scene, files: bool = False) -> Footprint:
    """Estimated memory (and, with ``files``, the loci CSV files) of a modal scene's
    sweep: per spin the stacked pencils of the eigensolver (J^2 / 2), the
    eigenvector pools and tracked shapes (J P, P = n_freq + 4) and the tracking's
    MAC matrices (P^2).  An upper estimate: the peaks measured are 0.75 to 0.95
    of it; spins the refinement adds at veerings come on top."""
    J, n = scene.modes.J, scene.modal.n_freq
    P = min(J, n + 4)
    spins = len(scene.modal.gamma)
    memory = spins * 8 * (J * J / 2 + 1.25 * J * P + 1.5 * P * P + 8 * n)
    written = 0.0
    if files and scene.output.csv:
        dimensional = scene.plate is not None
        damped = scene.damping is not None
        per_spin = (2 + 2 * dimensional) + n * (6 + 4 * dimensional + 4 * damped)   # both loci files (nu in rad/s and Hz)
        written = spins * 20.0 * per_spin            # "%.15g" and a comma
        memory += 3 * written                        # the text, its copy, its bytes
    return Footprint(float(memory), float(written))


def check_sweep_size(scene: Scene, files: bool = False) -> None:
    """Refuse a sweep whose :func:`sweep_footprint` is beyond ``MAX_RESULT_MEMORY``
    (a SceneError naming the spins, ``modal.n_freq`` and the modes)."""
    m = scene.modes
    check_memory(sweep_footprint(scene, files), scene, "modal.gamma",
                 f"has {len(scene.modal.gamma)} spins: with {m.Nx}x{m.Ny} modes and modal.n_freq = "
                 f"{scene.modal.n_freq} the sweep",
                 "use fewer spins (modal.gamma, gamma_range or Omega; or split the sweep into several scenes), "
                 "a smaller modal.n_freq or fewer modes (modes.Nx, modes.Ny)")


def add_damping(res: ModalResult) -> None:
    """Damping ratios of the sorted and tracked modes from the quadratic eigenproblem
    (``runtime.vibration.pencil_ext.damping_ratios``), stored on ``res``."""
    from .pencil_ext import damping_ratios
    p = res.problem
    res.damped_sorted = damping_ratios(p, p.Cd, res.gamma, res.Y_sorted)
    res.damped_tracked = damping_ratios(p, p.Cd, res.gamma, res.Y_tracked)


def modal_dimensional(plate, hub, Omega, Nx: int, Ny: int, n_freq: int = 8,
                      track: str = "mac", **kw) -> ModalResult:
    """Sweep in SI units: ``plate`` (runtime.scene.scene.Plate), ``hub`` (R [m]), spins
    ``Omega`` [rad/s].  Uses sigma = a/b, delta = R/a, gamma = Omega T*; the
    frequencies in rad/s are ``result.dimensional(result.frequencies)``."""
    T = plate.T_star
    problem = modal_problem(Nx, Ny, plate.a / plate.b, hub.R / plate.a, plate.mu)
    Om = np.asarray(Omega, dtype=float)
    return spin_analysis(problem, Om * T, n_freq, track, Omega=Om, T_star=T, **kw)


# ---------------------------------------------------------------------------
# Rayleigh-Ritz convergence in the mode count
# ---------------------------------------------------------------------------


def convergence_table(sizes, sigma: float = 1.0, delta: float = 0.0, mu: float = 0.3,
                      gamma: float = 0.0, n: int = 8) -> list[tuple[int, int, np.ndarray]]:
    """``[(Nx, Ny, omega[:n]), ...]`` for the given mode counts.  Nested bases
    (Nx and Ny not decreasing) give Rayleigh-Ritz upper bounds: every omega_i
    decreases monotonically down the table."""
    out = []
    for Nx, Ny in sizes:
        p = modal_problem(Nx, Ny, sigma, delta, mu)
        out.append((Nx, Ny, p.solve(gamma, n).omega))
    return out


def format_convergence_table(rows, digits: int = 6) -> str:
    n = max(len(r[2]) for r in rows)
    head = "| Nx x Ny | " + " | ".join(f"omega_{i + 1}" for i in range(n)) + " |"
    sep = "|---" * (n + 1) + "|"
    body = [f"| {nx} x {ny} | " + " | ".join(f"{v:.{digits}f}" for v in w) + " |"
            for nx, ny, w in rows]
    return "\n".join([head, sep] + body)
