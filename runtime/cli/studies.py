"""The study commands ``rotplate cost``, ``compare`` and ``paper`` (``sweep``: :mod:`.sweep`).

Each turns its options into plain values, checks the output folder before
any work, calls the study (:mod:`runtime.studies`), writes its report and
prints what it found; the exit status is 0, or ``128 + N`` after stop signal N.
"""
from __future__ import annotations

import sys
from pathlib import Path

from ..io.outdir import output_problem, path_problem
from ..plumbing.errors import UsageError
from ..plumbing.signals import Interrupted, StopFlag, exit_status, signal_name, stop_requests
from .common import ready_cache, scene_of, output_folder


def _log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------
# cost


def cmd_cost(args) -> int:
    """``rotplate cost SCENE [--out DIR] [--tolerance TOL] [--output peak|rms] [--quick]
    [--jobs N] [--repeats N]``: the ladder's files (:meth:`CostReport.write`) as one
    set, the table and the advice."""
    from ..studies.cost.study import cost

    scene = scene_of(args, "time", "`cost`")
    out = output_folder(args, scene, default=Path(f"{scene.output.dir}_cost"))
    ready_cache()
    flag = StopFlag()
    with stop_requests(flag):      # from here on a stop signal only sets the flag: it is handled once
        try:
            report = cost(scene, tolerance=args.tolerance, output=args.output, quick=args.quick,
                          ladder=_ladder(args),
                          repeats=args.repeats, jobs=args.jobs, log=_log, stop=flag)
        except Interrupted as err:
            return _stopped("cost", err)
        files = report.write(out)              # a stop signal meanwhile: the set is completed first
        _print_cost(report, files, out)
    signum = report.stop_signal or flag.signum
    if signum is None:
        return 0
    print(f"rotplate cost: stopped by {signal_name(signum)}: "
          + ("the ladder is incomplete; " if report.stop_signal is not None else "")
          + f"the runs that finished are in {out}", file=sys.stderr)
    return exit_status(signum)


def _ladder(args):
    """The ladder ``--quick`` and ``--orders`` ask for (None: the study's default)."""
    if args.orders is None:
        return None
    import dataclasses

    from ..studies.cost.ladder import Ladder
    return dataclasses.replace(Ladder.quick() if args.quick else Ladder.default(), orders=args.orders)


def _print_cost(report, files: list, out: Path) -> None:
    """The ladder's table, the compile time, the advice and the scaling exponents."""
    from ..studies.cost.ladder import OUTPUTS
    m = report.machine
    print(f"{report.scene.name}: cost ladder ({len(report.ladder_runs)} configurations, {report.elapsed:.0f} s) on "
          f"{m['cpu']}, {m['cores']} cores; wall = median integration time of up to {report.repeats} runs; "
          f"median CPU share {report.cpu_share:.2f}")
    if report.timing_warning:
        print(report.timing_warning, file=sys.stderr)
    print(report.table())
    print()
    if report.advice is not None:
        print("advice: " + report.advice.text())
    else:
        print("cheapest configuration per tolerance (error + reference uncertainty <= tolerance):")
        for output_ in OUTPUTS:
            for t in (1e-2, 1e-3, 1e-4, 1e-6):
                print("  " + report.cheapest(t, output_).text())
    if report.scaling:
        ex = report.scaling.exponents
        print("rhs time ~ J^p: " + ", ".join(f"{o} p = {e['rhs_time']:.2f}" for o, e in ex.items()))
    print(f"wrote {len(files)} files to {out}")


def _stopped(command: str, err: Interrupted) -> int:
    """One line on a study stopped before it had anything to write; ``128 + N``."""
    print(f"rotplate {command}: {err}", file=sys.stderr)
    return exit_status(err.signum)


# ---------------------------------------------------------------------------
# compare


def cmd_compare(args) -> int:
    """``rotplate compare SCENE ... [--example NAME ...] [--orders O,O,...] [--set K=V ...] [--out DIR]
    [--title T]``: checks every scene and the output folder before any work, runs the scenes
    (each in every order of ``--orders``), writes the comparison as one set, prints the runs and
    the differences."""
    from ..plumbing.resources import example_path
    from ..scene.scene import load_scene, parse_assignments
    from ..studies.compare import compare_scenes, in_order
    from ..transient.simulate import simulate

    changes = parse_assignments(list(args.changes or []))
    paths = list(args.scenes or [])
    for name in args.examples or []:
        try:
            paths.append(example_path(name))
        except KeyError:
            raise UsageError(f"--example {name!r} is not a shipped scene; `rotplate examples` lists them") from None
    orders = tuple(args.orders or ())
    if len(paths) * max(len(orders), 1) < 2:
        raise UsageError("`compare` needs at least two time scenes (files or --example NAME), "
                         "or one scene and --orders with two or more orders")
    scenes = [load_scene(p, kind="time", command="`compare`", changes=changes) for p in paths]
    if orders:
        scenes = [in_order(sc, o) for sc in scenes for o in orders]
    default = Path("out") / ("compare_" + "_".join(sc.name for sc in scenes))[:200]
    out, what = (Path(args.out), f"--out {args.out}") if args.out is not None else \
        (default, f"default output folder {default}")
    why = output_problem(out)
    if why:
        raise UsageError(f"{what} {why}")
    ready_cache()
    flag = StopFlag()
    with stop_requests(flag):
        results = []
        for sc in scenes:
            results.append(simulate(sc, stop=flag))
            if flag:
                break
        cmp = compare_scenes(scenes[:len(results)], results)
        files = cmp.write(out, title=args.title, stop=flag)
    for res in results:
        peak, t_peak = res.peak_tip
        where = "|w(a, b/2)|" if res.scene.body.structure == "plate" else "|w(L)|"
        print(f"{res.scene.name}: {res.status}" + (f" - {res.message}" if res.message else ""))
        print(f"  model {res.scene.order}, {res.scene.modes.Nx}x{res.scene.modes.Ny} modes; "
              f"peak {where} = {peak:.5g} m at t = {t_peak:.4g} s")
        for w in res.warnings:
            print(f"  {w}")
    for d in cmp.differences():
        print(f"{d['scene']} against {d['against']}: peak ratio {d['peak_ratio']:.4g}, largest tip difference "
              f"{d['max_tip_difference_m']:.3g} m over t in [0, {d['common_interval_s'][1]:.4g}] s")
    print(f"wrote {len(files)} files to {out}")
    return exit_status(flag.signum) if flag else 0


# ---------------------------------------------------------------------------
# paper


def cmd_paper(args) -> int:
    """``rotplate paper [--out DIR] [--quick] [--jobs N] [--format F] [--dpi N] [--docs FILE.md]``."""
    from ..io.provenance import command_line
    from ..studies.paper.report import paper_report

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
    ready_cache()
    flag = StopFlag()
    with stop_requests(flag):      # from here on a stop signal only sets the flag: it is handled once
        try:
            report = paper_report(quick=args.quick, jobs=args.jobs, fmt=args.format, dpi=args.dpi,
                                  log=_log, command=command_line(), stop=flag)
        except Interrupted as err:
            return _stopped("paper", err)
        files = report.write(out)              # a stop signal meanwhile: the sets are completed first
        if args.docs:
            md = Path(args.docs)
            report.write_docs(md, md.parent / "figures" / "paper")
            print(f"wrote {md} and its figures in {md.parent / 'figures' / 'paper'}")
        judged = [r for r in report.rows if r.agrees is not None]
        print(f"paper: {sum(bool(r.agrees) for r in judged)} of {len(judged)} comparisons agree "
              f"({report.made['wall_time_s']:.1f} s)")
        for r in report.disagreements:
            print(f"  does not agree: {r.section} {r.item}: paper {r.paper}, rotplate {r.rotplate}")
        print(f"wrote {len(files)} files to {out} (report.md)")
    if not flag:
        return 0
    print(f"rotplate paper: stopped by {flag.name} while writing the report (it was completed first)",
          file=sys.stderr)
    return exit_status(flag.signum)
