"""What a time-domain run reports at its output samples: energies, momentum, torque, work, tip.

:func:`observables` evaluates the compiled model's energies ``T``, ``U``, the hub
momentum ``H = dT/dOmega``, the hub torque (applied, or the one a prescribed
``Omega(t)`` needs) and the tip deflection at every output sample, and turns
the work quadrature the integrator carried into the work of the hub torque;
:func:`add_dissipation` adds what structural damping took out.
"""
from __future__ import annotations

import numpy as np

from ..native.kernels import Model
from ..plumbing.signals import StopFlag
from .result import Result
from .system import System

__all__ = ["observables", "add_dissipation"]


def observables(system: System, t: np.ndarray, Y: np.ndarray, V: np.ndarray,
                 stop: StopFlag) -> tuple[Result, bool]:
    """Energies, momentum, torque, work and tip deflection at the samples (``V``: the
    work quadrature the integrator carried along, :meth:`System.work`); stops early
    (returning ``complete = False`` and the samples done) when a stop signal arrives
    while they are computed (one that stopped the integration does not cut them short)."""
    model, scene = system.model, system.scene
    theta, q, Omega, qd = system.split(Y)
    n = t.size
    value, rate, integral = system.drive(t) if n else (np.zeros(0),) * 3
    if system.prescribed:
        theta, Omega = integral + scene.motion.theta0, value
    tau = np.empty(n) if system.prescribed else value
    T, U, H = np.empty(n), np.empty(n), np.empty(n)
    done, seen = n, stop.count
    for k in range(n):
        if k % 256 == 0 and stop.count > seen:
            done = k
            break
        if system.prescribed:
            code, d = system.rhs(t[k], Y[k])
            tau[k] = model.hub_torque(q[k], qd[k], d[system.J:], value[k], rate[k]) if code == 0 else np.nan
        T[k] = model.kinetic_energy(q[k], qd[k], Omega[k])
        U[k] = model.strain_energy(q[k])
        H[k] = model.hub_momentum(q[k], qd[k], Omega[k])
    s = slice(0, done)
    power = tau[s] * Omega[s]
    res = Result(scene, "ok", "", t[s], theta[s], Omega[s], q[s], qd[s], tip=model.tip_deflection(q[s]),
                 T=T[s], U=U[s], E=T[s] + U[s], H=H[s], tau=tau[s], power=power,
                 work=system.work(V[s], Omega[s], H[s]))
    return res, done == n


def add_dissipation(res: Result, model: Model, D: np.ndarray) -> None:
    """Structural damping: the power ``2 R(qd) = qd^T C qd`` the Rayleigh function
    takes out of ``T + U`` at the samples (``Result.dissipation``) and its
    integral as the integrator carried it along (``Result.dissipated``,
    ``csrc/work.h``); nothing without damping."""
    C = model.damping_matrix()
    if not np.any(C):
        return
    res.dissipation = np.einsum("ki,ij,kj->k", res.qd, C, res.qd)
    res.dissipated = np.array(D, dtype=float)
