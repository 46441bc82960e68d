"""rotplate runtime: compiled kernels, scenes, simulation and modal analysis.

Library entry points::

    import runtime
    scene = runtime.load_scene("scenes/torque60_hoc.toml")
    result = runtime.simulate(scene)            # time domain
    modes = runtime.modal(runtime.load_scene("scenes/fig6_veering.toml"))   # frequencies, veering
    report = runtime.cost(scene)                # what accuracy costs in time
    study = runtime.sweep("scenes/sweep_validity_map.toml")   # a parameter study, on Dask
    model = runtime.build_model(runtime.Plate(...), runtime.Hub(), Nx=3, Ny=4, order="hoc")
    model = runtime.build_model(runtime.Plate(...), runtime.Hub(setting_angle=90.0), Nx=3, Ny=4,
                                tip=runtime.Tip(mass=0.2), damping=runtime.Damping(1e-3, 0.05))
"""
from __future__ import annotations

import types

from .threads import limit_blas_threads

limit_blas_threads()

from ._version import __version__  # noqa: E402
from .errors import KernelBuildError, SceneError, SimulationError  # noqa: E402
from .model import Model, build_model, coefficient_arrays, tip_shape  # noqa: E402
from .scene import Beam, Damping, Hub, Plate, Scene, Tip, load_scene, scene_from_dict  # noqa: E402
from .simulate import Result, simulate  # noqa: E402




class _CallableModule(types.ModuleType):
    """A submodule that is also its main function, so that both
    ``runtime.modal(scene)`` and ``runtime.modal.modal_sweep(...)`` work
    (a plain function of the same name would be shadowed by the submodule)."""

    def __call__(self, *args, **kw):
        return getattr(self, self.__name__.rsplit(".", 1)[1])(*args, **kw)


from . import cost, modal, sweep  # noqa: E402

for _module in (cost, modal, sweep):
    _module.__class__ = _CallableModule

__all__ = ["__version__", "Beam", "Damping", "Hub", "KernelBuildError", "Model", "Plate", "Result", "Scene", "SceneError",
           "SimulationError", "build_model", "coefficient_arrays", "cost", "load_scene", "modal",
           "scene_from_dict", "simulate", "sweep", "Tip", "tip_shape"]
