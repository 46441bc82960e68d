"""Command line: ``python -m runtime {run,explain,modes,cost} SCENE [--out DIR]``.

Exit codes: 0 done (a diverged or interrupted run is a result: its status is
printed and saved), 2 bad input (one readable message naming the field),
1 a kernel could not be built.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import KernelBuildError, SceneError
from .scene import cli_error_exit, load_scene


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (argparse turns the ValueError into exit 2)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {n}")
    return n


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m runtime",
                                description="Simulate, analyse and cost rotating-plate scenes.")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="simulate a time-domain scene and write its results")
    run.add_argument("scene", help="scene file (TOML)")
    run.add_argument("--out", help="output directory (default: the scene's output.dir)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    ex = sub.add_parser("explain", help="show the effects, kernel variant and coefficient arrays a scene uses")
    ex.add_argument("scene")
    modes = sub.add_parser("modes", help="modal analysis / veering sweep of a modal scene")
    modes.add_argument("scene")
    modes.add_argument("--out", help="output directory (default: the scene's output.dir)")
    cost = sub.add_parser("cost", help="what each step up in fidelity buys in accuracy and costs in time")
    cost.add_argument("scene")
    cost.add_argument("--out", help="output directory (default: <scene output.dir>/cost)")
    cost.add_argument("--tolerance", type=float, help="relative error to meet: print the cheapest configuration")
    cost.add_argument("--output", choices=("peak", "rms"), default="peak",
                      help="error measure for --tolerance: peak tip deflection or RMS tip history")
    cost.add_argument("--quick", action="store_true",
                      help="a small ladder (1-2 minutes on the paper's scenes, instead of 10-15)")
    cost.add_argument("--jobs", type=_positive_int, default=None,
                      help="configurations run at a time (default: min(2, cores); 1 = strictly one at a time)")
    cost.add_argument("--repeats", type=_positive_int, default=3,
                      help="timed runs per configuration; the median is reported (default 3)")
    return p


def _out_dir(scene, arg) -> Path:
    return Path(arg) if arg else Path(scene.output.dir)


def cmd_run(args) -> int:
    from .output import write_result
    from .simulate import simulate

    scene = load_scene(args.scene, kind="time", command="`run`")
    out = _out_dir(scene, args.out)
    res = simulate(scene, progress=not args.quiet)
    files = write_result(res, out, csv=scene.output.csv, plots=scene.output.plots)
    peak, t_peak = res.peak_tip
    print(f"{scene.name}: {res.status}" + (f" - {res.message}" if res.message else ""))
    print(f"  model {scene.order}, {scene.modes.Nx}x{scene.modes.Ny} modes, {scene.integrator.method} "
          f"rtol={scene.integrator.rtol:g}; simulated {res.t_stop:g} of {scene.time.t_end:g} s")
    where = "|w(a, b/2)|" if scene.body.structure == "plate" else "|w(L)|"
    print(f"  peak tip deflection {where} = {peak:.5g} m at t = {t_peak:.4g} s")
    print(f"  wall time {res.wall_time:.3g} s, {res.nfev} right-hand-side evaluations")
    for c in res.checks.values():
        print(f"  {c['message']}")
    for d in res.diagnostics.values():
        print(f"  note: {d['message']}")
    print(f"  wrote {len(files)} files to {out}")
    return 0


def cmd_explain(args) -> int:
    from . import build as _build
    from .model import Variant

    scene = load_scene(args.scene)
    if scene.kind != "time":
        print(f"{scene.name}: modal scene; linearized {scene.order} model (SPEC section 3)")
        return 0
    structure = scene.body.structure
    data = _build.equations(structure)
    motion = "prescribed" if scene.motion.prescribed else "free"
    meta = _build.variant_metadata(structure, scene.effects)
    v = Variant(structure, scene.effects, motion)
    print(f"{scene.name}: kernel variant {v.prefix} ({motion} motion"
          + ("; no hub equation: Omega(t) is prescribed" if motion == "prescribed" else "; hub equation integrated") + ")")
    print("effects evaluated:")
    for e in scene.effects:
        info = data["effects"][e]
        print(f"  {e:28s} [{info['order']}] {info['description']}")
    left = [e for e in data["effects"] if e not in scene.effects]
    if left:
        print("effects not generated, compiled or evaluated: " + ", ".join(left))
    print("coefficient arrays:")
    for name in meta["tensors"]:
        t = data["tensors"][name]
        measure = "dxi dzeta" if structure == "plate" else "dxi"
        print(f"  {name:16s} int {t['F_name']} * {t['G_name']} {measure}  (rank {t['rank']}, {t['storage']})")
    return 0


def cmd_modes(args) -> int:
    from .modal import modal
    from .modal_output import write_modal_outputs

    scene = load_scene(args.scene, kind="modal", command="`modes`")
    out = _out_dir(scene, args.out)
    res = modal(scene)
    files = write_modal_outputs(res, out)
    print(f"{scene.name}: modal sweep over {len(scene.modal.gamma)} values of gamma, "
          f"{scene.modes.Nx}x{scene.modes.Ny} modes")
    print(res.event_table())
    print(f"  wrote {len(files)} files to {out}")
    return 0


def cmd_cost(args) -> int:
    from .cost import cli_cost
    return cli_cost(args)


COMMANDS = {"run": cmd_run, "explain": cmd_explain, "modes": cmd_modes, "cost": cmd_cost}


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except SceneError as err:
        return cli_error_exit(err)
    except KernelBuildError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
