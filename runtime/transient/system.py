"""The C system of one time-domain run: state layout, right-hand side, Jacobian, endings.

:class:`System` binds a scene's compiled model (:class:`runtime.native.kernels.Model`)
and drive law to the generic C system context (``csrc/system.h``) and the work
quadrature (``csrc/work.h``), and says in words why a run ended when the C
integrator stops early (:meth:`System.ending`).

State vectors (J modes): free hub ``y = [theta, q (J), Omega, qd (J)]``;
prescribed ``Omega(t)``: ``y = [q (J), qd (J)]``; units rad, m, rad/s, m/s.
Not safe to share between threads: the context owns scratch buffers.
"""
from __future__ import annotations

import numpy as np

from ..native.kernels import Model
from ..scene.scene import Scene
from ..scene.sections import MIN_STEP_REL
from .drive import Drive

__all__ = ["System", "DIVERGENCE_LENGTHS"]

#: A run is stopped as diverged when |w_tip| exceeds this many body lengths:
#: no bounded motion gets there (a polynomial order is far outside its
#: validity long before, which the ``model_error`` check reports).
DIVERGENCE_LENGTHS = 10.0


class System:
    """The C system context (``system_ctx``) of one scene."""

    def __init__(self, scene: Scene, model: Model):
        self.scene, self.model = scene, model
        ffi, lib = model.ffi, model.lib
        self.ffi, self.lib = ffi, lib
        self.drive = Drive(scene.motion, model.module)
        J = model.J
        self.J = J
        self.prescribed = scene.motion.prescribed
        self.n = 2 * J if self.prescribed else 2 * (J + 1)
        self._M = np.zeros((J + 1) ** 2)
        self._Q = np.zeros(J + 1)
        self._tip = np.ascontiguousarray(model.tip_shape())
        c = ffi.new("system_ctx *")
        lib.system_bind(c)
        c.model = model.struct
        c.J = J
        c.drive = self.drive.struct[0]
        c.M = ffi.cast("double *", self._M.ctypes.data)
        c.Q = ffi.cast("double *", self._Q.ctypes.data)
        c.tip = ffi.cast("const double *", self._tip.ctypes.data)
        c.max_tip = DIVERGENCE_LENGTHS * scene.body.length
        c.fail_pivot = -1
        self.ctx = c
        # the work of the hub torque and the energy damping takes out, integrated
        # with the motion (csrc/work.h): the state is [y, V, D]
        w = ffi.new("work_ctx *")
        lib.work_bind(w)
        w.system = c
        C = model.damping_matrix()
        self._C = np.ascontiguousarray(C, dtype=float) if np.any(C) else None
        w.damping = ffi.cast("const double *", self._C.ctypes.data) if self._C is not None else ffi.NULL
        self.wctx = w
        self._dydt = np.zeros(self.n)
        self._dwdt = np.zeros(self.n + 2)
        if not self.prescribed:
            M = model.mass_matrix(self.initial_state()[1:J + 1])
            self._hub0 = M[0, 0] - M[0, 1:] @ np.linalg.solve(M[1:, 1:], M[1:, 0])

    def initial_state(self) -> np.ndarray:
        m = self.scene.motion
        J = self.J
        q0 = np.asarray(m.q0 or np.zeros(J), dtype=float)
        qd0 = np.asarray(m.qd0 or np.zeros(J), dtype=float)
        if self.prescribed:
            return np.concatenate([q0, qd0])
        return np.concatenate([[m.theta0], q0, [m.Omega0], qd0])

    def rhs(self, t: float, y: np.ndarray) -> tuple[int, np.ndarray]:
        y = np.ascontiguousarray(y, dtype=float)
        code = self.lib.system_rhs(self.ctx, float(t), self.ffi.cast("const double *", y.ctypes.data),
                                   self.ffi.cast("double *", self._dydt.ctypes.data))
        return code, self._dydt.copy()

    def rhs_with_work(self, t: float, y: np.ndarray) -> tuple[int, np.ndarray]:
        """``f(t, [y, V, D]) = [f(t, y), V', D']``: the state and the quadratures of
        ``csrc/work.h``: ``V' = tau Omega`` for a free hub, ``H Omegadot`` under a
        prescribed Omega(t) (:meth:`work` turns V into the work), and the
        dissipation ``D' = qd^T C qd`` of structural damping (0 without it)."""
        y = np.ascontiguousarray(y, dtype=float)
        code = self.lib.work_rhs(self.wctx, float(t), self.ffi.cast("const double *", y.ctypes.data),
                                 self.ffi.cast("double *", self._dwdt.ctypes.data))
        return code, self._dwdt.copy()

    def jacobian_with_work(self, t: float, y: np.ndarray) -> tuple[int, np.ndarray]:
        """Jacobian of :meth:`rhs_with_work`: the system's, and for a free hub the
        exact work row ``d(tau Omega)/dOmega = tau``; under a prescribed Omega(t) the
        work row is left 0 (V feeds back into nothing, so the Newton iterations of the
        implicit methods still converge; only V's own iterate lags one iteration)."""
        code, jac = self.jacobian(t, y[:self.n])
        full = np.zeros((self.n + 2, self.n + 2))
        full[:self.n, :self.n] = jac
        if not self.prescribed:
            value = self.drive(np.array([float(t)]))[0][0]
            full[self.n, self.J + 1] = value
        if self._C is not None:                         # d(qd^T C qd)/dqd
            v0 = self.n // 2
            full[self.n + 1, v0 + (0 if self.prescribed else 1):self.n] = \
                (self._C + self._C.T) @ y[v0 + (0 if self.prescribed else 1):self.n]
        return code, full

    def work(self, V: np.ndarray, Omega: np.ndarray, H: np.ndarray) -> np.ndarray:
        """The work ``W(t) = int_0^t tau Omega dt`` [J] from the quadrature V: ``V``
        itself for a free hub; ``Omega H - Omega(0) H(0) - V`` under a prescribed
        Omega(t) (``tau = dH/dt``, integrated by parts; ``csrc/work.h``)."""
        if not self.prescribed or V.size == 0:
            return np.array(V, dtype=float)
        return Omega * H - Omega[0] * H[0] - V

    def jacobian(self, t: float, y: np.ndarray) -> tuple[int, np.ndarray]:
        """Analytic Jacobian df/dy (n x n) from the derived residual Jacobian."""
        y = np.ascontiguousarray(y, dtype=float)
        jac = np.empty((self.n, self.n))
        code = self.lib.system_jacobian(self.ctx, float(t), self.ffi.cast("const double *", y.ctypes.data),
                                        self.ffi.cast("double *", jac.ctypes.data))
        return code, jac

    def split(self, Y: np.ndarray):
        """(theta-or-None, q, Omega-or-None, qd) columns of states ``Y``."""
        J = self.J
        if self.prescribed:
            return None, Y[:, :J], None, Y[:, J:]
        return Y[:, 0], Y[:, 1:J + 1], Y[:, J + 1], Y[:, J + 2:]

    def mass_diagnosis(self, y: np.ndarray) -> str | None:
        """Why the mass matrix at state ``y`` is (nearly) singular, or None if it is not."""
        q = y[:self.J] if self.prescribed else y[1:self.J + 1]
        M = self.model.mass_matrix(q)
        if not np.all(np.isfinite(M)):
            return None
        eig = np.linalg.eigvalsh(M)
        if eig[0] > 1e-9 * eig[-1]:
            return None
        text = f"mass matrix singular to working precision (min/max eigenvalue {eig[0] / eig[-1]:.2g})"
        if not self.prescribed:
            hub = M[0, 0] - M[0, 1:] @ np.linalg.solve(M[1:, 1:], M[1:, 0])
            text += f": the effective hub inertia fell to {hub:.3g} kg m^2 (from {self._hub0:.3g})"
        return text

    def ending(self, status: int, code: int, t: float, y: np.ndarray | None = None) -> tuple[str, str]:
        """(status word, message) of a run that stopped with an ode.h ``status``."""
        a = self.scene.body.length
        if status == self.lib.ODE_RHS_FAILED and code == 1:
            return "diverged", (f"mass matrix no longer positive definite at t = {t:.6g} s "
                                f"(pivot {self.ctx.fail_pivot}): the model has left its domain")
        if status == self.lib.ODE_CHECK_FAILED:
            return "diverged", (f"tip deflection grew beyond {DIVERGENCE_LENGTHS:g} body lengths "
                                f"(|w| > {DIVERGENCE_LENGTHS * a:g} m) at t = {t:.6g} s: the solution is unbounded")
        why = self.mass_diagnosis(y) if y is not None else None
        if why:
            return "diverged", f"{why} at t = {t:.6g} s: the model has left its domain"
        if status == self.lib.ODE_NONFINITE:
            return "diverged", f"state became non-finite at t = {t:.6g} s: the solution is unbounded"
        if status == self.lib.ODE_STEP_COLLAPSE:
            tip = self.tip_of(y) if y is not None else 0.0
            floor = MIN_STEP_REL * max(abs(t), self.scene.time.t_end)
            if abs(tip) > a:
                return "diverged", (f"step size collapsed below {floor:.2g} s at t = {t:.6g} s with the tip "
                                    f"deflection at {abs(tip):.3g} m, beyond the body length {a:g} m: "
                                    "the solution blows up there")
            return "failed", (f"step size collapsed below {floor:.2g} s at t = {t:.6g} s while the model "
                              "stayed in its domain: the problem is too stiff for an explicit method "
                              "there (try radau or bdf) or the drive is not smooth enough")
        if status == self.lib.ODE_MAX_STEPS:
            return "stopped", (f"step budget of {self.scene.integrator.max_steps} step attempts "
                               f"(integrator.max_steps) used up at t = {t:.6g} s")
        return "failed", f"integration failed at t = {t:.6g} s (status {status}, code {code})"

    def tip_of(self, y: np.ndarray) -> float:
        q = y[:self.J] if self.prescribed else y[1:self.J + 1]
        return float(q @ self._tip)
