"""rotplate runtime: scenes, compiled kernels, simulation, modal analysis and studies.

``import runtime`` is the library's entry point.  It loads nothing but this
list: each name is imported from its stage package on first use, so the
import is fast and changes nothing in the process (no threads pinned, no
environment variables set)::

    import runtime
    scene = runtime.load_scene(example="torque60_hoc")    # or a path to a TOML file
    result = runtime.simulate(scene)                       # time domain: runtime.Result
    modes = runtime.modal(runtime.load_scene(example="fig6_veering"))   # frequencies, veering
    report = runtime.cost(scene)                           # what accuracy costs in time
    study = runtime.sweep(runtime.example_path("sweep_validity_map"))   # a parameter study, on Dask

The stages, bottom to top (each imports only the ones below it; see
``docs/extending.md``): ``plumbing``, ``io``, ``model``, ``native``, ``scene``,
``plots``, ``transient``, ``vibration``, ``studies``, ``cli``.
"""
from __future__ import annotations

import importlib

from ._version import __version__

#: public name -> (module, attribute)
_EXPORTS = {
    # scenes: study descriptions, validated
    "Scene": ("runtime.scene.scene", "Scene"),
    "load_scene": ("runtime.scene.scene", "load_scene"),
    "scene_from_dict": ("runtime.scene.scene", "scene_from_dict"),
    "SweepScene": ("runtime.scene.sweep", "SweepScene"),
    "load_sweep": ("runtime.scene.sweep", "load_sweep"),
    "example_path": ("runtime.plumbing.resources", "example_path"),
    "example_scenes": ("runtime.plumbing.resources", "example_scenes"),
    # the physical system
    "Plate": ("runtime.model.parts", "Plate"),
    "Beam": ("runtime.model.parts", "Beam"),
    "Hub": ("runtime.model.parts", "Hub"),
    "Tip": ("runtime.model.parts", "Tip"),
    "Damping": ("runtime.model.parts", "Damping"),
    "Configuration": ("runtime.model.configuration", "Configuration"),
    # models: compiled kernels and the linearized model
    "Model": ("runtime.native.kernels", "Model"),
    "build_model": ("runtime.native.kernels", "build_model"),
    "LinearModel": ("runtime.model.linear", "LinearModel"),
    "linear_model": ("runtime.model.linear", "linear_model"),
    "coefficient_arrays": ("runtime.model.coefficients", "coefficient_arrays"),
    "tip_shape": ("runtime.model.coefficients", "tip_shape"),
    # analyses and studies
    "simulate": ("runtime.transient.simulate", "simulate"),
    "simulate_many": ("runtime.transient.ensemble", "simulate_many"),
    "Result": ("runtime.transient.result", "Result"),
    "write_result": ("runtime.transient.output", "write_result"),
    "modal": ("runtime.vibration.modal", "modal"),
    "ModalResult": ("runtime.vibration.modal", "ModalResult"),
    "cost": ("runtime.studies.cost.study", "cost"),
    "CostReport": ("runtime.studies.cost.report", "CostReport"),
    "sweep": ("runtime.studies.sweep", "sweep"),
    "SweepResult": ("runtime.studies.sweep", "SweepResult"),
    "compare_scenes": ("runtime.studies.compare", "compare_scenes"),
    "Comparison": ("runtime.studies.compare", "Comparison"),
    "paper_report": ("runtime.studies.paper.report", "paper_report"),
    "PaperReport": ("runtime.studies.paper.report", "PaperReport"),
    # errors and process settings
    "SceneError": ("runtime.plumbing.errors", "SceneError"),
    "KernelBuildError": ("runtime.plumbing.errors", "KernelBuildError"),
    "limit_blas_threads": ("runtime.plumbing.threads", "limit_blas_threads"),
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    try:
        module, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'runtime' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
