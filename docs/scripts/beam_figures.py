"""The figures of docs/beam.md (plate versus beam, the Kane spin-up, the rotating beam's frequencies).

    python docs/scripts/beam_figures.py [FIGURE_DIR]     # default docs/figures

Runs the shipped scenes fig5_plate, fig5_beam and beam_kane_{zero,foac,hoc} and
writes beam_fig5.png, beam_fig5_mu0.png, beam_kane.png and beam_modal.png in the
house style (page width, 300 dpi).
"""
from __future__ import annotations

import sys

from runtime.plumbing.resources import scenes_dir
from runtime.studies.compare import write_doc_figures


def main(argv=None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    for path in write_doc_figures(args[0] if args else "docs/figures", scenes_dir()):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
