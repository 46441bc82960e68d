"""The physics checks of a time-domain run, and how stiff its steps were.

* :func:`physics_checks`: the power balance ``E(t) - E(0) = W(t) - D(t)``
  always, and while the hub turns freely the drift of ``T + U`` (or that it
  never increases, with damping) and of the hub angular momentum; each a
  relative residual against ``CHECK_FACTOR`` times the run's rtol;
* :func:`model_error`: the model order's error at the run's deflection,
  estimated from the law measured against the exact order;
* :func:`stiffness_diagnosis`: whether the explicit steps were set by the
  stability limit of the highest assumed mode rather than by the tolerance.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..native.kernels import Model
from .integrate import EXPLICIT_STABILITY
from .result import Result

__all__ = ["physics_checks", "power_balance_check", "model_error", "ErrorLaw", "stiffness_diagnosis", "CHECK_FACTOR",
           "STABILITY_LIMIT", "MODEL_ERROR_LAW", "MODEL_ERROR_WARN", "MODEL_ERROR_INVALID"]

#: Physics checks are flagged when the relative residual exceeds this many rtol.
CHECK_FACTOR = 1e4


class ErrorLaw(NamedTuple):
    """How far an order's peak tip deflection is from the exact order's: about
    ``c r^2``, with ``c`` in ``[lo, hi]`` over the calibration cases and at most
    ``floor`` where ``r`` is small.  ``variable``: what ``r`` is, ``"deflection"``
    (``peak / L``: the orders that truncate the geometry) or ``"spin"``
    (``Omega_max / omega_1``: the order without centrifugal stiffening)."""

    variable: str
    c: float
    lo: float
    hi: float
    floor: float


#: The model error of the polynomial orders, measured against the exact order
#: (``python docs/scripts/model_error_law.py`` -> docs/figures/model_error/law.json:
#: 29 torque-pulse and spin-up cases of the paper's plate, its equivalent beam and
#: Kane's beam at the same modes and tolerance; docs/physics.md section 2.2).
#: tests/test_exact.py checks that these numbers are that file's, rounded outwards.
MODEL_ERROR_LAW = {"hoc": ErrorLaw("deflection", 1.0, 0.7, 1.35, 1e-3),
                   "foac": ErrorLaw("deflection", 0.32, 0.18, 0.57, 8e-4),
                   "zero": ErrorLaw("spin", 0.34, 0.0067, 1.6, 0.015)}
#: A run whose estimated model error of the peak (the upper one) exceeds this is warned ...
MODEL_ERROR_WARN = 0.01
#: ... and one whose estimate (median c) exceeds this ends as "invalid": far outside its order.
MODEL_ERROR_INVALID = 0.5


def model_error(res: Result, order: str, length: float, first_frequency: float | None = None,
                families: tuple[str, ...] = ()) -> dict:
    """The estimated model error of the run's peak tip deflection against the exact order.

    Parameters
    ----------
    res : Result
        The run (its peak tip deflection [m] and hub speeds [rad/s]).
    order : str
        Its model order; the exact order has no model error along the span.
    length : float
        Body length L [m].
    first_frequency : float, optional
        The body's first natural frequency at rest omega_1 [rad/s]; needed by the
        orders whose law is in the spin (``zero``).
    families : tuple of str
        The configuration's extension families (setting angle, tip body,
        damping): the law was measured without them (the exact order has none
        yet), so with any of them the error is not estimated, and said so.

    Returns
    -------
    dict
        ``value`` (the median estimate ``c r^2``), ``upper`` (``max(hi r^2, floor)``),
        ``passed`` (``upper`` at most ``MODEL_ERROR_WARN``), ``r`` and its meaning,
        and a message that names the order that would be right when it fails.
    """
    peak, t_peak = res.peak_tip
    ratio = peak / length if np.isfinite(peak) else math.inf
    if order not in MODEL_ERROR_LAW:
        return {"value": 0.0, "bound": MODEL_ERROR_WARN, "passed": True, "upper": 0.0, "peak_over_length": ratio,
                "message": f"model error: none along the span (order {order}: inextensible fibres, exact "
                           "rotation and foreshortening; width bending and twist to first order)"}
    if families:
        return {"value": float("nan"), "bound": MODEL_ERROR_WARN, "passed": True, "upper": float("nan"),
                "peak_over_length": ratio,
                "message": f"model error: not estimated with {', '.join(families)} (the exact order has no such "
                           "terms yet, so the law was measured without them)"}
    law = MODEL_ERROR_LAW[order]
    if law.variable == "spin":
        Om = float(np.max(np.abs(res.Omega))) if res.Omega.size else 0.0
        r = Om / first_frequency if first_frequency else math.inf
        what = f"Omega_max / omega_1 = {r:.3g} (no centrifugal stiffening)"
    else:
        r = ratio
        what = f"w/L = {r:.3g}"
    est, upper = law.c * r ** 2, max(law.hi * r ** 2, law.floor)
    passed = bool(np.isfinite(upper) and upper <= MODEL_ERROR_WARN)
    msg = (f"model error of the peak ({order}): about {_pct(est)} (up to {_pct(upper)}; c r^2 with {what}, "
           f"c = {law.c:g} [{law.lo:g}, {law.hi:g}] measured against the exact order)")
    if not passed:
        msg = (f"WARNING {msg} exceeds {MODEL_ERROR_WARN:.0%} at t = {t_peak:.4g} s: "
               "order exact is right here")
    return {"value": float(est), "bound": MODEL_ERROR_WARN, "passed": passed, "upper": float(upper),
            "r": float(r), "variable": law.variable, "peak_over_length": float(ratio), "law": list(law),
            "message": msg}


def _pct(x: float) -> str:
    return f"{100 * x:.2g} %" if math.isfinite(x) else "unbounded"


#: Largest |h lambda| on the imaginary axis for which the explicit methods are
#: stable (the highest assumed mode is an undamped oscillation, lambda = i omega).
STABILITY_LIMIT = {m: radius for m, (_, radius) in EXPLICIT_STABILITY.items()}


def stiffness_diagnosis(model: Model, res: Result, method: str = "dop853") -> dict:
    """Is the explicit integrator's step set by stability rather than accuracy?

    Compares the mean accepted step ``h`` with the period of the highest
    assumed mode (linearized at q = 0 and the largest spin of the run): with
    ``h * omega_max`` above 1 the steps are within a small factor of the
    explicit stability limit (``STABILITY_LIMIT``, about 3.3 for DOPRI5 and 6
    for DOP853): the mode count, more than the tolerance, sets the number of
    steps.  Only that is measured here.  Whether an implicit method would be
    cheaper is not: its steps are longer but each costs a Jacobian, a
    factorization and Newton iterations in Python (``rotplate cost`` times
    both); the message says so instead of guessing.
    """
    from ..model.linear import linear_model

    lm = linear_model(model.configuration, model.Nx, model.Ny, order="foac")
    Om = float(np.max(np.abs(res.Omega))) if res.Omega.size else 0.0
    omega_max = float(np.sqrt(max(lm.eigenvalues(Om)[-1], 0.0)))
    h = res.t_stop / res.nstep
    ratio = h * omega_max
    limit = STABILITY_LIMIT.get(method, STABILITY_LIMIT["dop853"])
    floor = res.t_stop * omega_max / limit          # fewest steps stability allows
    limited = ratio > 1.0
    if limited:
        msg = (f"explicit steps are near the stability limit of the highest assumed mode: mean step "
               f"{h:.3g} s x {omega_max:.4g} rad/s = {ratio:.2g} ({method} is stable up to about {limit:g}; "
               f"{res.nstep} steps where stability alone needs {floor:.0f}): the mode count, more than rtol, "
               "sets the cost, and fewer modes cost fewer steps; whether radau/bdf would be cheaper is "
               "not measured by a run (`rotplate cost` times them)")
    else:
        msg = f"explicit steps resolve the highest mode (h*omega = {ratio:.2g}): the tolerance sets the steps"
    return {"omega_max": omega_max, "mean_step": h, "h_omega_max": ratio, "stability_limit": limit,
            "stability_floor_steps": floor, "stability_limited": limited, "message": msg}


def _dissipated(res: Result) -> np.ndarray:
    """Energy taken out by structural damping up to each output time (0 without it)."""
    d = res.dissipated
    return d if d is not None else np.zeros_like(res.E)


def _energy_decay_check(E: np.ndarray, free_from: float, bound: float) -> dict:
    """With damping and a free hub, ``T + U`` never increases: largest rise between
    output samples, relative to the largest ``E`` of the free phase."""
    rise = float(np.max(np.diff(E), initial=0.0))
    return _check(f"energy never increases while the hub turns freely with damping (t >= {free_from:g} s)",
                  _relative(max(rise, 0.0), np.max(np.abs(E))), bound)


def physics_checks(res: Result, free_from: float | None, rtol: float) -> dict:
    """Energy, momentum and power-balance checks of a computed trajectory.

    * power balance (always): ``E(t) - E(0) = W(t) - D(t)``, ``W = int_0^t tau
      Omega dt`` the work of the hub torque and ``D = int_0^t 2 R dt`` the
      energy structural damping took out (0 without it), both as the
      integrator carried them along (``res.work``, ``res.dissipated``: more
      states, integrated by the same steps as the motion, so the residual does
      not depend on the output grid); the largest residual over the samples
      relative to ``max(max |E|, max |W|, max |D|)``, a scale that does not
      vanish when no work is done (free rotation: the check is then the
      energy drift over the whole run);
    * while the hub turns freely (``t >= free_from``): relative drift of
      ``T + U`` (with damping: that ``T + U`` never increases) and of the hub
      angular momentum ``dT/dOmega``.

    A check fails when its residual exceeds ``CHECK_FACTOR * rtol``.
    """
    checks = {}
    if res.t.size < 2:
        return checks
    damped = res.dissipated is not None
    checks["power_balance"] = power_balance_check(res.t, res.E, res.work, rtol,
                                                  res.dissipated if damped else None)
    if free_from is not None and res.t[-1] > free_from:
        sel = res.t >= free_from - 1e-12
        E, H = res.E[sel], res.H[sel]
        bound = CHECK_FACTOR * rtol
        if not damped:
            checks["energy_drift"] = _check(f"energy drift while the hub turns freely (t >= {free_from:g} s)",
                                            _relative(np.max(np.abs(E - E[0])), np.max(np.abs(E))), bound)
        else:
            checks["energy_decay"] = _energy_decay_check(E, free_from, bound)
        # relative to the largest momentum of the run: a full sine pulse returns H to ~0
        checks["momentum_drift"] = _check(f"angular momentum drift while the hub turns freely (t >= {free_from:g} s)",
                                          _relative(np.max(np.abs(H - H[0])), np.max(np.abs(res.H))), bound)
    return checks


def power_balance_check(t: np.ndarray, E: np.ndarray, work: np.ndarray, rtol: float,
                        dissipated: np.ndarray | None = None) -> dict:
    """``E(t) - E(0) = W(t) - D(t)`` at the samples (``D``: energy taken out by
    damping, None: none): the largest residual relative to ``max(max |E|, max |W|,
    max |D|)``, judged against ``CHECK_FACTOR * rtol``."""
    D = np.zeros_like(E) if dissipated is None else np.asarray(dissipated)
    resid = np.max(np.abs(E - E[0] - work + D))
    scale = max(float(np.max(np.abs(E))), float(np.max(np.abs(work))), float(np.max(np.abs(D))))
    what = "power balance E(t) - E(0) = int tau Omega dt" + (" - int 2 R dt" if dissipated is not None else "")
    c = _check(what, _relative(resid, scale), CHECK_FACTOR * rtol)
    c["scale"] = scale
    return c


def _relative(change: float, scale: float) -> float:
    """``change / scale``; 0 when nothing changes at all (a plate at rest has no
    energy to drift), inf when something changes against a zero scale."""
    if change == 0.0:
        return 0.0
    return float(change / scale) if scale > 0.0 else math.inf


def _check(what: str, value: float, bound: float) -> dict:
    value = float(value)
    passed = bool(math.isfinite(value) and value <= bound)
    msg = f"{what}: relative residual {value:.3g} (bound {bound:.3g})"
    return {"value": value, "bound": bound, "passed": passed, "message": msg if passed else "WARNING " + msg}
