"""Drive laws: the prescribed hub speed ``Omega(t)`` or the hub torque ``tau(t)``.

The laws are evaluated in C (``runtime/native/csrc/system.c: motion_eval``) by the
integrator's right-hand side; this module fills the C ``motion`` struct from a
scene and evaluates the same C code for outputs, so there is one definition.
Tables are interpolated by a C2 cubic spline (SciPy's ``CubicSpline``,
not-a-knot) and held at their end values outside the table.
"""
from __future__ import annotations

import numpy as np

from ..scene.scene import Motion

TYPES = {"free": 0, "constant_speed": 1, "constant_torque": 1, "spinup": 2, "ramp": 3,
         "torque_pulse": 4, "speed_table": 5, "torque_table": 5}


class Drive:
    """C ``motion`` struct of one scene, kept alive with its table arrays."""

    def __init__(self, motion: Motion, module):
        self.motion, self.ffi, self.lib = motion, module.ffi, module.lib
        self.struct = self.ffi.new("motion *")
        self._keep = []
        m, s = motion, self.struct
        s.type = TYPES[m.type]
        params = {
            "constant_speed": (m.Omega,), "constant_torque": (m.tau,),
            "spinup": (m.Omega_s, m.T), "ramp": (m.Omega0, m.Omega1, m.T),
            "torque_pulse": (m.tau0, m.T),
        }.get(m.type, ())
        for i, p in enumerate(params):
            s.p[i] = float(p)
        if m.type.endswith("_table"):
            from scipy.interpolate import CubicSpline   # a second of import time: only for tables
            x = np.asarray(m.table_t, dtype=float)
            spline = CubicSpline(x, np.asarray(m.table_values, dtype=float))
            c = np.ascontiguousarray(spline.c, dtype=float)       # (4, n-1)
            self._keep += [x, c]
            s.n = x.size
            s.x = self.ffi.cast("const double *", x.ctypes.data)
            s.c = self.ffi.cast("const double *", c.ctypes.data)

    @property
    def free_from(self) -> float | None:
        """Time from which the hub turns freely (no torque), or ``None``."""
        m = self.motion
        if m.type == "free":
            return 0.0
        if m.type == "torque_pulse":
            return m.T
        if m.type == "constant_torque" and m.tau == 0.0:
            return 0.0
        return None

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(value, rate, integral from 0) at the times ``t`` (array)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((3, t.size))
        v, dv, iv = self.ffi.new("double *"), self.ffi.new("double *"), self.ffi.new("double *")
        for k, tk in enumerate(t):
            self.lib.motion_eval(self.struct, tk, v, dv, iv)
            out[:, k] = v[0], dv[0], iv[0]
        return out[0], out[1], out[2]
