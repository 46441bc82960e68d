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
import importlib
import sys

from .._version import __version__
from ..plumbing.errors import KernelBuildError, SceneError, UsageError
from ..plumbing.threads import limit_blas_threads
from ..plumbing.signals import Interrupted, exit_status, raise_on_stop, signal_name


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


def _orders(text: str) -> tuple[str, ...]:
    """argparse type: a comma-separated list of model orders, each once."""
    from derive.effects import ORDERS
    orders = tuple(o.strip() for o in text.split(",") if o.strip())
    bad = [o for o in orders if o not in ORDERS]
    if not orders or bad or len(set(orders)) != len(orders):
        raise argparse.ArgumentTypeError(f"expected distinct model orders from {', '.join(ORDERS)} "
                                         f"separated by commas, got {text!r}")
    return orders


def _dpi(text: str) -> int:
    """argparse type: a PNG resolution in the range a scene's [output] dpi accepts."""
    from ..plots.figures import MAX_DPI, MIN_DPI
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
    run.add_argument("--check-modes", action="store_true",
                     help="also run the next richer basis and state the mode truncation (model.check_modes)")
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
    cost.add_argument("--orders", type=_orders, metavar="ORDER,ORDER,...",
                      help="the model orders of the ladder (default: zero, foac, hoc, exact); the richest is the "
                           "reference")
    cost.add_argument("--repeats", type=_positive_int, default=3,
                      help="timed runs per configuration; the median is reported (default 3)")
    sw = sub.add_parser("sweep", help="a parameter study: a base scene over axes of its fields, on Dask")
    sw.add_argument("sweep", nargs="?", help="sweep scene file (TOML, kind = \"sweep\"), e.g. an earlier sweep's "
                                             "DIR/scene.toml to resume it")
    sw.add_argument("--example", metavar="NAME", help="a shipped sweep by name (see `rotplate examples`)")
    sw.add_argument("--out", help="output directory: new, empty or an earlier sweep's (default: the sweep's "
                                  "output.dir); rerunning resumes it")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 (workers started with "
                            "`dask worker`); waits at most Dask's connect timeout (distributed.comm.timeouts.connect)")
    where.add_argument("--workers", type=_positive_int, metavar="N",
                       help="start a local Dask cluster of N worker processes (default and at most: the usable cores)")
    sw.add_argument("--dashboard", metavar="HOST:PORT",
                    help="where the local cluster's Dask dashboard listens (default 127.0.0.1:0: this machine only, "
                         "a free port; shown when bokeh is installed)")
    sw.add_argument("--set", dest="changes", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="change a value of the sweep (sweep.*, output.*) or of its base scene (any other section)")
    sw.add_argument("--max-points", type=_positive_int, metavar="N",
                    help="allow up to N points, at most 10000000 (default: sweep.max_points)")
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
    cmp.add_argument("--orders", type=_orders, metavar="ORDER,ORDER,...",
                     help="run every scene in each of these model orders (zero, foac, hoc, exact), "
                          "e.g. --orders hoc,exact: one scene is then enough")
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


#: command -> (module of runtime.cli, function): imported when the command runs, so that
#: ``rotplate --version``, ``--help`` and a bad option import no command's dependencies
COMMANDS = {"run": ("scenes", "cmd_run"), "explain": ("scenes", "cmd_explain"), "modes": ("scenes", "cmd_modes"),
            "cost": ("studies", "cmd_cost"), "sweep": ("sweep", "cmd_sweep"), "compare": ("studies", "cmd_compare"),
            "paper": ("studies", "cmd_paper"), "examples": ("scenes", "cmd_examples"),
            "cache": ("scenes", "cmd_cache")}


def command(name: str):
    """The function of a command (``cmd_run`` for ``run``), its module imported now."""
    module, function = COMMANDS[name]
    return getattr(importlib.import_module(f"{__package__}.{module}"), function)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from ..io.outdir import OutputError  # after the parser: --version and --help need none of it
    limit_blas_threads()          # small dense problems: threads only add overhead (runtime.plumbing.threads)
    try:
        with raise_on_stop():
            return command(args.command)(args)
    except (SceneError, UsageError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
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
