"""Command line: ``rotplate {run,explain,modes,cost,sweep,compare,paper,examples,cache} ...`` (also ``python -m runtime``).

Exit statuses:

* 0    done; a diverged, failed, stopped or interrupted *run* is a result
       (status, time and cause printed and saved with the trajectory so far),
       except that a run ended by a signal exits with that signal's status;
* 2    bad input, found before any work: an invalid scene or ``--set`` value,
       an unusable output folder, a bad option (one line naming it);
* 1    a kernel could not be built (no C compiler, a compiler error, no usable
       kernel cache);
* 74   results could not be written (e.g. a full disk); the previous results
       in the output folder are unchanged;
* 75   another process held the output folder's lock for too long (the new
       results are kept beside it);
* 128 + N  ended by signal N (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP), after
       saving what was computed.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._version import __version__
from .errors import KernelBuildError, SceneError, UsageError
from .outdir import OutputError, output_problem, path_problem
from .scene import cli_error_exit, load_scene, parse_assignments
from .signals import Interrupted, StopFlag, exit_status, raise_on_stop, signal_name, stop_requests


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (argparse turns the error into exit 2)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {n}")
    return n


def _relative_tolerance(text: str) -> float:
    """argparse type: a relative error in (0, 1)."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), got {text!r}") from None
    if not 0.0 < x < 1.0:
        raise argparse.ArgumentTypeError(f"expected a relative error in (0, 1), e.g. 1e-3, got {text}")
    return x


def _dpi(text: str) -> int:
    """argparse type: a PNG resolution in the range a scene's [output] dpi accepts."""
    from .figures import MAX_DPI, MIN_DPI
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer in {MIN_DPI}..{MAX_DPI}, got {text!r}") from None
    if not MIN_DPI <= n <= MAX_DPI:
        raise argparse.ArgumentTypeError(f"expected an integer in {MIN_DPI}..{MAX_DPI}, got {n}")
    return n


class _Parser(argparse.ArgumentParser):
    def error(self, message):        # one line and exit 2, as for every other bad input
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _scene_arguments(p, kind_help: str, example: bool = True) -> None:
    p.add_argument("scene", nargs="?", help=f"{kind_help} scene file (TOML)")
    if example:
        p.add_argument("--example", metavar="NAME", help="a shipped scene by name (see `rotplate examples`)")
    p.add_argument("--set", dest="changes", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="change one scene value, validated like the file (repeatable), "
                        "e.g. --set motion.tau0=30 --set model.order=foac; an empty value removes the key")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="rotplate", description="Simulate, analyse and cost rotating-plate scenes.")
    p.add_argument("--version", action="version", version=f"rotplate {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="simulate a time-domain scene and write its results")
    _scene_arguments(run, "time-domain")
    run.add_argument("--out", help="output directory (default: the scene's output.dir)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    ex = sub.add_parser("explain", help="show the effects, kernel variant and coefficient arrays a scene uses")
    _scene_arguments(ex, "any")
    modes = sub.add_parser("modes", help="modal analysis / veering sweep of a modal scene")
    _scene_arguments(modes, "modal")
    modes.add_argument("--out", help="output directory (default: the scene's output.dir)")
    cost = sub.add_parser("cost", help="what each step up in fidelity buys in accuracy and costs in time")
    _scene_arguments(cost, "time-domain")
    cost.add_argument("--out", help="output directory (default: <scene output.dir>_cost)")
    cost.add_argument("--tolerance", type=_relative_tolerance,
                      help="relative error to meet, in (0, 1): print the cheapest configuration")
    cost.add_argument("--output", choices=("peak", "rms"), default="peak",
                      help="error measure for --tolerance: peak tip deflection or RMS tip history")
    cost.add_argument("--quick", action="store_true",
                      help="a small ladder (1-2 minutes on the paper's scenes, instead of 10-15)")
    cost.add_argument("--jobs", type=_positive_int, default=None,
                      help="configurations run at a time (default: min(2, cores); 1 = strictly one at a time)")
    cost.add_argument("--repeats", type=_positive_int, default=3,
                      help="timed runs per configuration; the median is reported (default 3)")
    sw = sub.add_parser("sweep", help="a parameter study: a base scene over axes of its fields, on Dask")
    sw.add_argument("sweep", nargs="?", help="sweep scene file (TOML, kind = \"sweep\")")
    sw.add_argument("--example", metavar="NAME", help="a shipped sweep by name (see `rotplate examples`)")
    sw.add_argument("--out", help="output directory (default: the sweep's output.dir); rerunning resumes it")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 (workers started with `dask worker`)")
    where.add_argument("--workers", type=_positive_int, metavar="N",
                       help="start a local Dask cluster of N worker processes (default: one per usable core)")
    sw.add_argument("--set", dest="changes", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="change a value of the sweep (sweep.*, output.*) or of its base scene (any other section)")
    sw.add_argument("--max-points", type=_positive_int, metavar="N", help="allow up to N points (default: sweep.max_points)")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    cmp = sub.add_parser("compare", help="run time scenes and overlay their tip deflections (model orders, "
                                         "plate and beam, parameter sets)")
    cmp.add_argument("scenes", nargs="*", metavar="SCENE", help="time-domain scene files (TOML)")
    cmp.add_argument("--example", dest="examples", action="append", default=[], metavar="NAME",
                     help="a shipped scene by name (repeatable; after the files)")
    cmp.add_argument("--set", dest="changes", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     help="change one value in every scene, validated like the files (repeatable)")
    cmp.add_argument("--out", help="output directory (default: out/compare_<first>_<second>...)")
    cmp.add_argument("--title", help="title of the figure")
    pap = sub.add_parser("paper", help="regenerate the paper's tables and figures beside its published values")
    pap.add_argument("--out", default="out/paper", help="output directory (default: out/paper)")
    pap.add_argument("--quick", action="store_true",
                     help="time scenes cut short after the features the paper quotes (a test of the report)")
    pap.add_argument("--jobs", type=_positive_int, default=None,
                     help="time scenes run at a time (default: min(2, cores))")
    pap.add_argument("--format", choices=("png", "svg", "pdf"), default="png", help="figure format (default png)")
    pap.add_argument("--dpi", type=_dpi, default=300, help="PNG resolution (default 300)")
    pap.add_argument("--docs", metavar="FILE.md",
                     help="also write the report as FILE.md with its figures in figures/paper/ beside it")
    exm = sub.add_parser("examples", help="list the shipped scenes (or copy them into a folder)")
    exm.add_argument("--copy", metavar="DIR", help="copy the shipped scene files into DIR to edit them")
    cache = sub.add_parser("cache", help="the compiled-kernel cache")
    cache.add_argument("action", choices=("info", "clear"), help="info: where and how big; clear: remove kernels")
    return p


# ---------------------------------------------------------------------------
# Shared steps


def _scene(args, kind: str | None, command: str):
    """The scene of ``args`` (file or --example), with --set applied and validated."""
    changes = parse_assignments(getattr(args, "changes", []))
    return load_scene(_scene_path(args, command), kind=kind, command=command, changes=changes)


def _scene_path(args, command: str, positional: str = "scene"):
    """The scene file of ``args``: the positional file or a shipped --example."""
    example = getattr(args, "example", None)
    path = getattr(args, positional)
    if (path is None) == (example is None):
        raise UsageError(f"{command} needs exactly one of a scene file or --example NAME")
    if example is not None:
        from .resources import example_path, example_scenes
        try:
            path = example_path(example)
        except KeyError:
            import difflib
            close = difflib.get_close_matches(example, list(example_scenes()), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else "; `rotplate examples` lists them"
            raise UsageError(f"--example {example!r} is not a shipped scene{hint}") from None
    return path


def _out(args, scene, default: Path | None = None) -> Path:
    """The output folder, checked before any work (exit 2 when unusable)."""
    if getattr(args, "out", None) is not None:
        out, what = Path(args.out), f"--out {args.out}"
    else:
        out, what = (default or Path(scene.output.dir)), f"{scene.source}: output.dir = {default or scene.output.dir}"
    why = output_problem(out)
    if why:
        raise UsageError(f"{what} {why}")
    return out


def _ready_cache() -> None:
    """Resolve the kernel cache now (a warning and a private cache when unusable)."""
    from .cache import cache_dir
    cache_dir()


def _say_interrupted(flag: StopFlag, what: str) -> int:
    print(f"{what}: stopped by {flag.name}", file=sys.stderr)
    return exit_status(flag.signum)


# ---------------------------------------------------------------------------
# Commands


def cmd_run(args) -> int:
    from .output import write_result
    from .provenance import command_line
    from .simulate import _model_for, simulate

    scene = _scene(args, "time", "`run`")
    out = _out(args, scene)
    _ready_cache()
    model = _model_for(scene)                    # compiling: a signal here just stops
    flag = StopFlag()
    with stop_requests(flag):                    # from here on a signal keeps the results
        res = simulate(scene, progress=not args.quiet, model=model, command=command_line(), stop=flag)
        during_run = flag.count
        files = write_result(res, out, csv=scene.output.csv, plots=scene.output.plots,
                             netcdf=scene.output.netcdf, stop=flag)
    peak, t_peak = res.peak_tip
    print(f"{scene.name}: {res.status}" + (f" - {res.message}" if res.message else ""))
    print(f"  model {scene.order}, {scene.modes.Nx}x{scene.modes.Ny} modes, {scene.integrator.method} "
          f"rtol={scene.integrator.rtol:g}; simulated {res.t_stop:g} of {scene.time.t_end:g} s")
    where = "|w(a, b/2)|" if scene.body.structure == "plate" else "|w(L)|"
    print(f"  peak tip deflection {where} = {peak:.5g} m at t = {t_peak:.4g} s")
    print(f"  wall time {res.wall_time:.3g} s, {res.nstep} steps, {res.nfev} right-hand-side evaluations")
    for c in res.checks.values():
        print(f"  {c['message']}")
    for d in res.diagnostics.values():
        print(f"  note: {d['message']}")
    measured = _measured_costs(scene, res)
    if measured:
        print(f"  note: {measured}")
    print(f"  wrote {len(files)} files to {out}")
    if flag.count > during_run:
        _say_interrupted(flag, "while writing the results (the set was completed first)")
    return exit_status(flag.signum) if flag else 0


def _measured_costs(scene, res) -> str | None:
    """What an earlier cost ladder of this scene (its default folder) measured about
    explicit against implicit methods, when the run's steps were stability-limited."""
    if not res.diagnostics.get("stiffness", {}).get("stability_limited"):
        return None
    from .cost_report import measured_method_costs
    return measured_method_costs(scene, Path(f"{scene.output.dir}_cost") / "cost.json")


def cmd_explain(args) -> int:
    from . import build as _build
    from .model import Variant

    from .extensions import explain_lines, structure_of
    scene = _scene(args, None, "`explain`")
    if scene.kind != "time":
        print(f"{scene.name}: modal scene; linearized {scene.order} model (free vibration at constant spin)")
        for line in explain_lines(scene):
            print(line)
        return 0
    structure = structure_of(scene.body, scene.hub, scene.tip, scene.damping)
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
    for line in explain_lines(scene):
        print(line)
    print("coefficient arrays:")
    for name in meta["tensors"]:
        t = data["tensors"][name]
        measure = "dxi dzeta" if structure.startswith("plate") else "dxi"
        print(f"  {name:16s} int {t['F_name']} * {t['G_name']} {measure}  (rank {t['rank']}, {t['storage']})")
    return 0


def cmd_modes(args) -> int:
    from .modal import modal
    from .modal_output import write_modal_outputs

    scene = _scene(args, "modal", "`modes`")
    out = _out(args, scene)
    _ready_cache()
    res = modal(scene)
    flag = StopFlag()
    with stop_requests(flag):
        files = write_modal_outputs(res, out, stop=flag)
    print(f"{scene.name}: modal sweep over {len(scene.modal.gamma)} values of gamma, "
          f"{scene.modes.Nx}x{scene.modes.Ny} modes")
    G = res.gamma.size
    print(f"natural frequencies ({'every spin' if G <= 12 else f'12 of {G} spins; all in loci_sorted.csv'}):")
    print(res.frequency_table())
    if res.events:
        print(f"veering events ({len(res.events)}):")
        print(res.event_table())
    else:
        print(f"no veering events between gamma = {res.gamma[0]:g} and {res.gamma[-1]:g}")
    print(f"  wrote {len(files)} files to {out}")
    if flag:
        return _say_interrupted(flag, "while writing the results (the set was completed first)")
    return 0


def cmd_cost(args) -> int:
    from .cost import cli_cost
    scene = _scene(args, "time", "`cost`")
    out = _out(args, scene, default=Path(f"{scene.output.dir}_cost"))
    _ready_cache()
    return cli_cost(args, scene=scene, out=out)


def cmd_sweep(args) -> int:
    from .sweep import cli_sweep
    args.sweep = _scene_path(args, "`sweep`", positional="sweep")
    _ready_cache()
    return cli_sweep(args)


def cmd_compare(args) -> int:
    from .compare import cli_compare
    return cli_compare(args)


def cmd_paper(args) -> int:
    from .paper import cli_paper
    out = Path(args.out)
    why = output_problem(out)
    if why:
        raise UsageError(f"--out {args.out} {why}")
    if args.docs:
        docs = Path(args.docs)
        figs = docs.parent / "figures" / "paper"
        if docs.is_dir():
            raise UsageError(f"--docs {args.docs} is a directory: give a Markdown file name")
        why = path_problem(docs.parent if str(docs.parent) else Path(".")) or output_problem(figs)
        if why:
            raise UsageError(f"--docs {args.docs}: {why}")
    _ready_cache()
    return cli_paper(args, out)


def cmd_examples(args) -> int:
    from .resources import example_scenes
    from .scene import load_scene as _load

    found = example_scenes()
    if args.copy:
        dest = Path(args.copy)
        from .outdir import path_problem
        why = path_problem(dest)
        if why:
            raise UsageError(f"--copy {args.copy} {why}")
        dest.mkdir(parents=True, exist_ok=True)
        clash = [n for n in found.values() if (dest / n.name).exists()]
        if clash:
            raise UsageError(f"--copy {args.copy}: {clash[0].name} exists there already; choose an empty folder")
        for p in found.values():
            (dest / p.name).write_bytes(p.read_bytes())
        print(f"copied {len(found)} scenes to {dest}")
        return 0
    from .scene_reader import read_toml
    width = max(len(n) for n in found)
    for name, path in found.items():
        head = read_toml(path, str(path)).get("scene", {})
        kind = head.get("kind", "time")
        description = head.get("description", "") if kind == "sweep" else _load(path).description
        print(f"{name:{width}s}  {kind:5s}  {description}")
    print(f"\nrun one with `rotplate run --example NAME` (time), `rotplate modes --example NAME` (modal) or "
          f"`rotplate sweep --example NAME` (sweep); files in {next(iter(found.values())).parent}")
    return 0


def cmd_cache(args) -> int:
    from .cache import cache_info, clear_cache
    if args.action == "info":
        print(cache_info().text())
        return 0
    n, size = clear_cache()
    print(f"removed {n} cache entries ({size / 1e6:.1f} MB) from {cache_info().path}")
    return 0


COMMANDS = {"run": cmd_run, "explain": cmd_explain, "modes": cmd_modes, "cost": cmd_cost,
            "sweep": cmd_sweep, "compare": cmd_compare, "paper": cmd_paper, "examples": cmd_examples, "cache": cmd_cache}


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        with raise_on_stop():
            return COMMANDS[args.command](args)
    except (SceneError, UsageError) as err:
        return cli_error_exit(err)
    except KernelBuildError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except OutputError as err:
        print(f"error: {err}", file=sys.stderr)
        return err.exit_status
    except BrokenPipeError:           # e.g. `rotplate examples | head`: the reader is gone
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + 13
    except (Interrupted, KeyboardInterrupt) as err:
        signum = getattr(err, "signum", 2)
        print(f"rotplate {args.command}: stopped by {signal_name(signum)} before any result was computed; "
              "nothing was written", file=sys.stderr)
        return exit_status(signum)


if __name__ == "__main__":
    sys.exit(main())
