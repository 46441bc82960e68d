"""``python -m runtime.cli.prebuild``: compile what the shipped scenes run into the
cache, so that first use does not: every time scene's kernel variant as its
model builds it (the contraction scheme chosen for its mode count, compiled
for that size; ``ROTPLATE_SPECIALIZE=0``: the size-generic module), and the
modal eigensolver (``runtime/native/csrc/eigen.c``); ``tools/test.sh`` runs it
before the tests.  Other mode counts compile on first use."""
from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

from ..native import build
from ..plumbing.threads import usable_cores


def _one(job) -> str:
    if job == "eigen":
        t0 = time.perf_counter()
        build.build_csrc("eigen")
        return f"modal eigensolver ready ({time.perf_counter() - t0:.2f} s)"
    from ..scene.scene import load_scene
    from ..transient.simulate import model_for
    t0 = time.perf_counter()
    m = model_for(load_scene(job))            # the model (and module) the scene's run builds
    size = f"{m.Nx}x{m.Ny}" + (" compiled for the size" if m.specialized else "")
    return (f"{m.variant.prefix:18s} {m.motion:10s} {size} {m.scheme} ready "
            f"({time.perf_counter() - t0:.2f} s)")


def _scene_jobs() -> list:
    """The shipped time scenes (their models' modules are what first use would compile)."""
    from ..plumbing.resources import scenes_dir
    from ..scene.scene import load_scene
    jobs = []
    for path in sorted(scenes_dir().glob("*.toml")):
        try:
            sc = load_scene(path)
        except Exception:  # noqa: BLE001 (a scene that does not load is not prebuilt)
            continue
        if sc.kind == "time":
            jobs.append(str(path))
    return jobs


def main() -> None:
    jobs = ["eigen"] + _scene_jobs()
    workers = max(1, min(len(jobs), usable_cores()))
    with ProcessPoolExecutor(workers) as pool:      # independent builds: use every core
        for line in pool.map(_one, jobs):
            print(line)


if __name__ == "__main__":
    main()
