"""The scene commands: ``rotplate run``, ``explain``, ``modes``, ``examples``, ``cache``."""
from __future__ import annotations

from pathlib import Path

from ..plumbing.errors import UsageError
from ..plumbing.signals import StopFlag, exit_status, stop_requests
from .common import output_folder, ready_cache, say_interrupted, scene_of



def cmd_run(args) -> int:
    from ..transient.output import write_result
    from ..io.provenance import command_line
    from ..transient.simulate import check_run_size, model_for, simulate

    if args.check_modes:
        args.changes = list(args.changes) + ["model.check_modes=true"]
    scene = scene_of(args, "time", "`run`")
    out = output_folder(args, scene)
    check_run_size(scene, files=True)           # before anything is compiled or written
    ready_cache()
    model = model_for(scene)                    # compiling: a signal here just stops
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
    if "mode_truncation" not in res.checks:
        print("  note: mode truncation not checked (`rotplate run --check-modes` runs the next richer basis; "
              "`rotplate cost` measures the mode ladder)")
    measured = _measured_costs(scene, res)
    if measured:
        print(f"  note: {measured}")
    print(f"  wrote {len(files)} files to {out}")
    if flag.count > during_run:
        say_interrupted(flag, "while writing the results (the set was completed first)")
    return exit_status(flag.signum) if flag else 0


def _measured_costs(scene, res) -> str | None:
    """What an earlier cost ladder of this scene (its default folder) measured about
    explicit against implicit methods, when the run's steps were stability-limited."""
    if not res.diagnostics.get("stiffness", {}).get("stability_limited"):
        return None
    from ..studies.cost.report import measured_method_costs
    return measured_method_costs(scene, Path(f"{scene.output.dir}_cost") / "cost.json")


def _extension_lines(scene) -> list[str]:
    """What ``explain`` says about a scene's extensions: the structure, the parts
    and the effects of its families that vanish for it (not compiled)."""
    config = scene.configuration
    if not config.is_extended:
        return []
    res = config.resolve(scene.order)
    out = [f"extensions: {', '.join(res.families)} (structure {res.structure}, docs/physics.md section 7)"]
    out += [f"  {line}" for line in config.describe()]
    if scene.kind == "modal":
        out.append("  effects of the pencil: " + ", ".join(scene.effects))
    if res.dropped:
        out.append("  vanishing for this scene (every term zero: not generated, compiled or evaluated): "
                   + ", ".join(res.dropped))
    return out


def cmd_explain(args) -> int:
    from ..model.equations import equations, variant_metadata
    from ..native.kernels import Variant

    scene = scene_of(args, None, "`explain`")
    explain_lines = _extension_lines
    if scene.kind != "time":
        print(f"{scene.name}: modal scene; linearized {scene.order} model (free vibration at constant spin)")
        for line in explain_lines(scene):
            print(line)
        return 0
    structure = scene.configuration.structure()
    data = equations(structure)
    motion = "prescribed" if scene.motion.prescribed else "free"
    meta = variant_metadata(structure, scene.effects)
    v = Variant(structure, scene.effects, motion)
    hub = {"speed": f"{scene.motion.type}: the hub speed Omega(t) is prescribed, no hub equation",
           "torque": f"{scene.motion.type}: a torque drives the hub, its equation is integrated",
           "free": f"{scene.motion.type}: no torque on the hub, its equation is integrated"}[scene.motion.drive]
    print(f"{scene.name}: kernel variant {v.prefix} ({hub})")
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
    from ..vibration.modal import check_sweep_size, modal
    from ..vibration.output import write_modal_outputs

    scene = scene_of(args, "modal", "`modes`")
    out = output_folder(args, scene)
    check_sweep_size(scene, files=True)         # before anything is compiled or written
    ready_cache()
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
        return say_interrupted(flag, "while writing the results (the set was completed first)")
    return 0


def cmd_examples(args) -> int:
    from ..plumbing.resources import example_scenes
    from ..scene.scene import load_scene as _load

    found = example_scenes()
    if args.copy:
        dest = Path(args.copy)
        from ..io.outdir import path_problem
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
    from ..scene.reader import read_toml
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
    from ..native.cache import cache_info, clear_cache
    if args.action == "info":
        print(cache_info().text())
        return 0
    done = clear_cache()
    kept = (f"; kept {done.kept} entries that a running build is using (clear again when it is done)"
            if done.kept else "")
    print(f"removed {done.removed} cache entries ({done.bytes / 1e6:.1f} MB) from {cache_info().path}{kept}")
    return 0
