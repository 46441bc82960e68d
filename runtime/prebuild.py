"""``python -m runtime.prebuild``: compile the standard kernel variants (every
structure and model order, both motions), the variants of the shipped time
scenes compiled for their mode counts (what ``runtime.simulate`` uses), and
the modal eigensolver (``runtime/csrc/eigen.c``) into the cache, so that
first use does not; ``tools/test.sh`` runs it before the tests."""
from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

from derive.effects import ORDERS, effects_of_order

from . import build
from .threads import usable_cores


def _one(job) -> str:
    if job == "eigen":
        t0 = time.perf_counter()
        build.build_csrc("eigen")
        return f"modal eigensolver ready ({time.perf_counter() - t0:.2f} s)"
    structure, order, motion, *sizes = job
    present = set(build.equations(structure)["effects"])
    effects = tuple(e for e in effects_of_order(order) if e in present) if isinstance(order, str) else order
    t0 = time.perf_counter()
    build.build(structure, effects, motion, tuple(sizes) or None)
    if isinstance(order, str):
        label = order
    else:
        from derive import codegen
        label = codegen.variant_id(build.equations(structure), effects)
    at = f" {sizes[0]}x{sizes[1]}" if sizes else ""
    return f"{structure} {label:4s} {motion:10s}{at} ready ({time.perf_counter() - t0:.2f} s)"


def _scene_jobs() -> list:
    """(structure, effects, motion, Nx, Ny, nqx, nqz) of the shipped time scenes
    whose models are compiled for their mode count."""
    from . import schemes
    from .resources import scenes_dir
    from .scene import load_scene
    jobs = set()
    for path in sorted(scenes_dir().glob("*.toml")):
        try:
            sc = load_scene(path)
        except Exception:  # noqa: BLE001 (a scene that does not load is not prebuilt)
            continue
        if getattr(sc, "kind", None) != "time":
            continue
        st = sc.body.structure
        data = build.equations(st)
        effects = tuple(e for e in data["effects"] if e in set(sc.effects))
        motion = "prescribed" if sc.motion.prescribed else "free"
        meta = build.variant_metadata(st, effects)
        nx, ny = sc.modes.Nx, sc.modes.Ny
        if schemes.choose(data, meta, nx, ny, motion) == "quadrature" and schemes.specialize():
            jobs.add((st, effects, motion, nx, ny) + schemes.grid(data, meta, nx, ny))
    return sorted(jobs)


def main() -> None:
    jobs = [(s, o, m) for s in ("plate", "beam") for o in ORDERS for m in build.MOTIONS] + ["eigen"]
    jobs += _scene_jobs()
    workers = max(1, min(len(jobs), usable_cores()))
    with ProcessPoolExecutor(workers) as pool:      # independent builds: use every core
        for line in pool.map(_one, jobs):
            print(line)


if __name__ == "__main__":
    main()
