"""``python -m derive [OUTDIR]``: derive the equations and write the C kernels.

Writes, for each structure, ``<s>_equations.json`` (the derived terms),
``<s>_model.h`` (the coefficient-array struct), ``<s>_cdef.h`` (cffi
declarations) and, for the paper's structures, one ``<s>_<order>.c`` +
``.json`` per model order (the exact structures ``plate_exact``, ``beam_exact``:
their one order, ``exact``), plus the shared ``contract.h``.  The extended
structures (``plate_ext``, ``beam_ext``: setting angle, tip body, damping) have
no standard variant: a scene asks for its own effect set, rendered by the
runtime from the same equations.  The output is deterministic.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

try:
    import sympy  # noqa: F401
except ImportError:
    print("error: the derivation needs SymPy, which an installed runtime does not: "
          "pip install 'rotplate[derive]' (the runtime itself reads the emitted generated/ files)",
          file=sys.stderr)
    sys.exit(2)

from . import codegen, exact, export, field, lagrange

STRUCTURES = {"plate": field.plate, "beam": field.beam,
              "plate_ext": field.plate_ext, "beam_ext": field.beam_ext,
              "plate_exact": exact.plate_exact, "beam_exact": exact.beam_exact}
#: Structures whose model-order variants are written to generated/.
STANDARD_VARIANTS = ("plate", "beam", "plate_exact", "beam_exact")


def build(structure_name: str) -> dict[str, str]:
    """All files of one structure: ``{filename: text}``."""
    eqs = lagrange.derive(STRUCTURES[structure_name]())
    block = None
    if structure_name in exact.EXACT_STRUCTURES:
        _, mass, area = exact.EXACT_STRUCTURES[structure_name]
        block = exact.to_data(mass, area)
    data = export.to_data(eqs, exact=block)
    files = {f"{structure_name}_equations.json": json.dumps(data, indent=1) + "\n",
             f"{structure_name}_model.h": codegen.render_header(data)}
    prefixes = []
    for order, effects in data["orders"].items():
        if structure_name not in STANDARD_VARIANTS:
            break
        variant = codegen.render_variant(data, effects)
        files.update(variant)
        # the lane-batched kernel of the ensemble integrator, where a one-point run solves by
        # Cholesky as the lanes do (a constant modal mass is solved by blocks: never in lanes)
        meta = json.loads(variant[f"{structure_name}_{order}.json"])
        if "exact" not in data and not meta["constant_mass"].get("Mmn"):
            files.update(codegen.render_lanes(data, effects))
        prefixes.append(f"{structure_name}_{order}")
    files[f"{structure_name}_cdef.h"] = codegen.render_cdef(data, prefixes)
    return files


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0] if argv else Path(__file__).resolve().parent.parent / "generated")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    files = {"contract.h": codegen.env().get_template("contract.h.j2").render(generator=export.GENERATOR),
             "contract_lanes.h": codegen.render_lanes_header(export.GENERATOR)}
    for name in STRUCTURES:
        files.update(build(name))
    for fname, text in sorted(files.items()):
        (out / fname).write_text(text)
    print(f"derive: wrote {len(files)} files to {out} in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
