"""Steps every command shares: the scene of the options, the output folder, the kernel cache."""
from __future__ import annotations

import sys
from pathlib import Path

from ..io.outdir import output_problem
from ..plumbing.errors import UsageError
from ..plumbing.signals import StopFlag, exit_status
from ..scene.scene import load_scene, parse_assignments

__all__ = ["scene_of", "scene_path", "output_folder", "ready_cache", "say_interrupted"]


def scene_of(args, kind: str | None, command: str):
    """The scene of ``args`` (file or --example), with --set applied and validated."""
    changes = parse_assignments(getattr(args, "changes", []))
    return load_scene(scene_path(args, command), kind=kind, command=command, changes=changes)


def scene_path(args, command: str, positional: str = "scene"):
    """The scene file of ``args``: the positional file or a shipped --example."""
    example = getattr(args, "example", None)
    path = getattr(args, positional)
    if (path is None) == (example is None):
        raise UsageError(f"{command} needs exactly one of a scene file or --example NAME")
    if example is not None:
        from ..plumbing.resources import example_path, example_scenes
        try:
            path = example_path(example)
        except KeyError:
            import difflib
            close = difflib.get_close_matches(example, list(example_scenes()), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else "; `rotplate examples` lists them"
            raise UsageError(f"--example {example!r} is not a shipped scene{hint}") from None
    return path


def output_folder(args, scene, default: Path | None = None) -> Path:
    """The output folder, checked before any work (exit 2 when unusable)."""
    if getattr(args, "out", None) is not None:
        out, what = Path(args.out), f"--out {args.out}"
    else:
        out, what = (default or Path(scene.output.dir)), f"{scene.source}: output.dir = {default or scene.output.dir}"
    why = output_problem(out)
    if why:
        raise UsageError(f"{what} {why}")
    return out


def ready_cache() -> None:
    """Resolve the kernel cache now (a warning and a private cache when unusable)."""
    from ..native.cache import cache_dir
    cache_dir()


def say_interrupted(flag: StopFlag, what: str) -> int:
    print(f"{what}: stopped by {flag.name}", file=sys.stderr)
    return exit_status(flag.signum)
